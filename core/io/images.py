"""Reading and writing images: the one place that decodes files (OpenCV), validated once.

Images in the core are (H, W, 3) uint8 RGB arrays, y down, origin top-left.
"""

from pathlib import Path

import numpy as np

from ..errors import InvalidInput, UnreadableImage

__all__ = ["read_image", "write_image", "check_image", "check_image_path", "corrupt_image",
           "MAX_PIXELS", "IMAGE_SUFFIXES"]

#: Largest accepted image (pixels); above this the user is asked to downscale.
MAX_PIXELS = 100_000_000
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".ppm", ".pgm", ".tif", ".tiff", ".webp")


def _cv2():
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise UnreadableImage("OpenCV (opencv-python-headless) is needed to read image files "
                              f"but is not installed ({exc}).")
    return cv2


def check_image_path(path):
    """The rules for an image file, before any decoder sees it: it exists and has a
    supported suffix.  Returns the Path; raises UnreadableImage saying what to do."""
    path = Path(path)
    if not path.is_file():
        raise UnreadableImage(f"The image {path} does not exist.")
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise UnreadableImage(f"{path.name} is not a supported image type (use one of "
                              f"{', '.join(IMAGE_SUFFIXES)}); for a video use the video input.")
    return path


def corrupt_image(path):
    """The error for a file that exists but does not decode."""
    return UnreadableImage(f"{path} could not be decoded: the file is corrupt or not really "
                           "an image.")


def read_image(path):
    """Decode an image file to (H, W, 3) uint8 RGB; grey images are expanded to RGB."""
    path = check_image_path(path)
    cv2 = _cv2()
    data = np.fromfile(str(path), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if image is None:
        raise corrupt_image(path)
    check_image(image)
    return np.ascontiguousarray(image[:, :, ::-1])


def check_image(image):
    """Validate an in-memory image at the public boundary; return it as (H,W,3) uint8."""
    image = np.asarray(image)
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise InvalidInput(f"An image must be (H, W, 3) RGB; got shape {image.shape}.")
    if image.shape[2] == 4:
        image = image[:, :, :3]
    h, w = image.shape[:2]
    if h < 32 or w < 32:
        raise UnreadableImage(f"The image is {w}x{h} pixels; at least 32x32 is needed to "
                              "find a face.")
    if h * w > MAX_PIXELS:
        raise UnreadableImage(f"The image is {w}x{h} pixels, more than the "
                              f"{MAX_PIXELS // 1_000_000} megapixels accepted; downscale it first.")
    if image.dtype != np.uint8:
        if np.issubdtype(image.dtype, np.floating) and image.max(initial=0) <= 1.0:
            image = image * 255.0
        image = np.clip(image, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(image)


def write_image(path, image):
    """Write an (H,W,3) uint8 RGB (or (H,W) grey) image; the format follows the suffix."""
    cv2 = _cv2()
    image = np.asarray(image)
    if image.ndim == 3:
        image = image[:, :, ::-1]
    ok, buf = cv2.imencode(Path(path).suffix or ".png", np.ascontiguousarray(image))
    if not ok:
        raise InvalidInput(f"Could not encode an image for {path}.")
    Path(path).write_bytes(buf.tobytes())
