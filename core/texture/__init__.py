"""Stage 7's texture: rendering, extraction from the photo, illumination correction."""
