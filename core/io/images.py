"""Reading and writing images: the one place that decodes files (OpenCV), validated once.

Images in the core are (H, W, 3) uint8 RGB arrays, y down, origin top-left.

A photo of more than MAX_PIXELS is decoded at a half, a quarter or an eighth of its size
(the smallest reduction that fits; :func:`decode_scale`): a JPEG by OpenCV's reduced
decoding (libjpeg scales while it decodes, so the full-size pixels never exist in memory),
another format decoded whole and then area-averaged.  A decoded pixel covers scale x scale
photo pixels, so a point at (x, y) of the decoded image (pixel centres at whole numbers) is
at scale * (x, y) + (scale - 1) / 2 in the photo's own pixels.
"""

import struct
from pathlib import Path

import numpy as np

from ..errors import InvalidInput, UnreadableImage

__all__ = ["read_image", "write_image", "check_image", "check_image_path", "corrupt_image",
           "image_size", "decode_scale", "MAX_PIXELS", "IMAGE_SUFFIXES"]

#: Largest image the core works on (pixels): an in-memory image above it is refused, a file
#: above it is decoded reduced (module docstring).
MAX_PIXELS = 100_000_000
#: The reductions OpenCV decodes a JPEG at (photo px per decoded px).
REDUCTIONS = (1, 2, 4, 8)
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


def image_size(path):
    """(width, height) in pixels of a JPEG or PNG file from its header (nothing decoded), or
    None for another format or a header that cannot be read."""
    try:
        with open(path, "rb") as f:
            head = f.read(32)
            if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
                return struct.unpack(">II", head[16:24])
            if head[:2] != b"\xff\xd8":
                return None
            f.seek(2)
            while True:                   # JPEG markers up to the frame header (SOFn)
                byte = f.read(1)
                while byte and byte != b"\xff":
                    byte = f.read(1)
                while byte == b"\xff":
                    byte = f.read(1)
                if not byte:
                    return None
                marker = byte[0]
                if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                    continue
                (length,) = struct.unpack(">H", f.read(2))
                if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
                    h, w = struct.unpack(">xHH", f.read(5))
                    return (w, h)
                f.seek(length - 2, 1)
    except (OSError, struct.error):
        return None


def decode_scale(path):
    """The reduction ``read_image`` decodes the file at: 1 (full size), 2, 4 or 8 photo
    pixels per decoded pixel, the smallest that brings it within MAX_PIXELS (1 when the size
    cannot be read from the header)."""
    size = image_size(path)
    if size is None:
        return 1
    return _reduction(*size)


def _reduction(w, h):
    for k in REDUCTIONS:
        if -(-w // k) * -(-h // k) <= MAX_PIXELS:
            return k
    return REDUCTIONS[-1]


def read_image(path):
    """Decode an image file to (H, W, 3) uint8 RGB; grey images are expanded to RGB.  A
    photo of more than MAX_PIXELS is decoded reduced, by ``decode_scale(path)`` (module
    docstring); the decoded image is then ceil(W / scale) x ceil(H / scale)."""
    path = check_image_path(path)
    cv2 = _cv2()
    scale = decode_scale(path)
    flags = {1: cv2.IMREAD_COLOR, 2: cv2.IMREAD_REDUCED_COLOR_2,
             4: cv2.IMREAD_REDUCED_COLOR_4, 8: cv2.IMREAD_REDUCED_COLOR_8}[scale]
    data = np.fromfile(str(path), dtype=np.uint8)
    image = cv2.imdecode(data, flags) if data.size else None
    del data
    if image is None:
        raise corrupt_image(path)
    h, w = image.shape[:2]
    if h * w > MAX_PIXELS:                # a format whose size the header did not give
        k = _reduction(w, h)
        image = cv2.resize(image, (-(-w // k), -(-h // k)), interpolation=cv2.INTER_AREA)
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    check_image(image)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB, dst=image)    # in place: no second copy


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
