"""Files in and out: images, the weights' storage, exports and preview pictures."""
