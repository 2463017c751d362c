"""Photos for the core when OpenCV is not installed (a stock Blender has numpy, not cv2).

The core decodes image files with OpenCV (``core.io.images``).  Blender ships without it, so
when ``cv2`` cannot be imported the add-on decodes the photo with Blender's own image reader
and hands the core an (H, W, 3) uint8 RGB array (row 0 at the top), which
``core.pipeline.reconstruct`` accepts in place of a path and validates (``check_image``).
With OpenCV present the path is passed through and the core decodes it, as in batch runs.
"""


import numpy as np

import bpy

from ..core.io.images import check_image_path, corrupt_image

__all__ = ["have_opencv", "photo_for_core"]


def have_opencv():
    try:
        import cv2  # noqa: F401
    except ImportError:
        return False
    return True


def photo_for_core(path):
    """``path`` itself when OpenCV can decode it, else its pixels decoded by Blender.

    Raises UnreadableImage (the core's messages) for a missing, unsupported or corrupt file.
    Leaves no image data-block behind.
    """
    if have_opencv():
        return path
    path = check_image_path(path)
    corrupt = corrupt_image(path)
    try:
        image = bpy.data.images.load(str(path), check_existing=False)
    except RuntimeError:
        raise corrupt from None
    try:
        image.colorspace_settings.name = "sRGB"  # the stored values, as OpenCV would read them
        w, h = image.size
        if w == 0 or h == 0:
            raise corrupt
        pixels = np.empty(w * h * image.channels, dtype=np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    pixels = pixels.reshape(h, w, -1)[::-1]  # Blender's row 0 is the bottom row
    if pixels.shape[2] < 3:
        pixels = np.repeat(pixels[:, :, :1], 3, axis=2)
    return np.ascontiguousarray(np.clip(pixels[:, :, :3] * 255.0 + 0.5, 0, 255).astype(np.uint8))
