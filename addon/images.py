"""Photos for the core when OpenCV is not installed (a stock Blender has numpy, not cv2).

The core decodes image files with OpenCV (``core.io.images``).  Blender ships without it, so
when ``cv2`` cannot be imported the add-on decodes the photo with Blender's own image reader
and hands the core an (H, W, 3) uint8 RGB array (row 0 at the top), which
``core.pipeline.reconstruct`` accepts in place of a path and validates (``check_image``).
With OpenCV present the path is passed through and the core decodes it, as in batch runs.
Videos need OpenCV (Blender cannot hand the core a clip's frames): without it a video is
refused with a message that says so and what to do (:func:`video_without_opencv`).

The packaged extension carries OpenCV as a wheel per platform (``blender_manifest.toml``),
which Blender installs when the add-on is enabled; the numpy paths are for a Blender where
that wheel cannot load.
"""


from pathlib import Path

import numpy as np

import bpy

from ..core.detection.video import is_video
from ..core.errors import UnreadableVideo
from ..core.io.images import check_image_path, corrupt_image
from ..core.io.opencv import have_opencv

__all__ = ["have_opencv", "photo_for_core", "video_without_opencv"]


def video_without_opencv(path):
    """The error for a video chosen in a Blender where OpenCV cannot be imported."""
    return UnreadableVideo(
        f"{Path(path).name} is a video, and videos need OpenCV, which this Blender cannot "
        "load. Install the Likeness zip made for your platform (likeness-...-windows_x64, "
        "-linux_x64, -macos_arm64 or -macos_x64.zip: it carries OpenCV) from Edit > "
        "Preferences > Get Extensions > Install from Disk, or save the frame you want as an "
        "image and choose that.")


def photo_for_core(path):
    """What the core is given for the panel's photo or video ``path``: the path itself when
    OpenCV can decode it, else a photo's pixels decoded by Blender.

    Raises UnreadableVideo for a video without OpenCV (:func:`video_without_opencv`) and
    UnreadableImage (the core's messages) for a missing, unsupported or corrupt photo.
    Leaves no image data-block behind.
    """
    if have_opencv():
        return path
    if is_video(path):
        if not Path(path).is_file():
            raise UnreadableVideo(f"The video {path} does not exist.")
        raise video_without_opencv(path)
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
