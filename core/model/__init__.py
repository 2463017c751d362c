"""The morphable model (ICT Face Model Light) and the camera."""
