"""Small numpy image operations shared by the stages (no OpenCV: runs inside Blender)."""

import numpy as np

__all__ = ["bilinear_sample", "to_grey", "block_reduce"]


def to_grey(image):
    """(H,W,3) uint8 RGB -> (H,W) float32 luma in [0,255] (Rec. 601 weights)."""
    image = np.asarray(image)
    if image.ndim == 2:
        return image.astype(np.float32)
    return image[..., :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)


def bilinear_sample(image, x, y):
    """Sample image (H,W) or (H,W,C) at float pixel coordinates x, y (any equal shapes).

    Pixel centres are at integer coordinates; outside the image the border is repeated.
    Returns float32 of shape x.shape (+ (C,)).  Pass a float32 image to avoid a conversion
    per call.
    """
    image = np.asarray(image)
    h, w = image.shape[:2]
    flat = image.reshape(h * w, -1)
    if flat.dtype != np.float32:
        flat = flat.astype(np.float32)
    x = np.clip(np.asarray(x, np.float32), 0, w - 1)
    y = np.clip(np.asarray(y, np.float32), 0, h - 1)
    x0 = np.minimum(x.astype(np.int64), max(w - 2, 0))
    y0 = np.minimum(y.astype(np.int64), max(h - 2, 0))
    fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    dx = 1 if w > 1 else 0
    dy = w if h > 1 else 0
    i = y0 * w + x0
    if image.ndim == 2:     # one channel: the same products on 1-d gathers (faster)
        flat, fx, fy = flat[:, 0], fx[..., 0], fy[..., 0]
        top = flat[i] * (1 - fx) + flat[i + dx] * fx
        bottom = flat[i + dy] * (1 - fx) + flat[i + dy + dx] * fx
        return top * (1 - fy) + bottom * fy
    top = flat[i] * (1 - fx) + flat[i + dx] * fx
    bottom = flat[i + dy] * (1 - fx) + flat[i + dy + dx] * fx
    out = top * (1 - fy) + bottom * fy
    return out if image.ndim == 3 else out[..., 0]


def block_reduce(image, factor):
    """Average non-overlapping factor x factor blocks (anti-aliasing before downsampling)."""
    if factor <= 1:
        return np.asarray(image, np.float32)
    h, w = image.shape[:2]
    h2, w2 = h // factor, w // factor
    img = np.asarray(image, np.float32)[:h2 * factor, :w2 * factor]
    if factor == 2 and img.ndim == 2 and w2 >= 2:
        # the pyramid's step: the pairs' sums added as numpy 1.26's mean adds them where a
        # row holds two blocks or more (equal to it bit for bit on every shape of
        # tests/core/io/test_imageops_reduce.py), without its reduction
        out = img[0::2, 0::2] + img[0::2, 1::2]
        out += img[1::2, 0::2] + img[1::2, 1::2]
        out /= np.float32(4)
        return out
    shape = (h2, factor, w2, factor) + img.shape[2:]
    return img.reshape(shape).mean(axis=(1, 3))
