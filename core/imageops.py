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
    Returns float32 of shape x.shape (+ (C,)).
    """
    image = np.asarray(image)
    h, w = image.shape[:2]
    x = np.clip(np.asarray(x, np.float32), 0, w - 1)
    y = np.clip(np.asarray(y, np.float32), 0, h - 1)
    x0 = np.minimum(np.floor(x).astype(np.int64), w - 2) if w > 1 else np.zeros(x.shape, np.int64)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 2) if h > 1 else np.zeros(y.shape, np.int64)
    fx, fy = x - x0, y - y0
    if image.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    img = image.astype(np.float32, copy=False)
    top = img[y0, x0] * (1 - fx) + img[y0, x1] * fx
    bottom = img[y1, x0] * (1 - fx) + img[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def block_reduce(image, factor):
    """Average non-overlapping factor x factor blocks (anti-aliasing before downsampling)."""
    if factor <= 1:
        return np.asarray(image, np.float32)
    h, w = image.shape[:2]
    h2, w2 = h // factor, w // factor
    img = np.asarray(image, np.float32)[:h2 * factor, :w2 * factor]
    shape = (h2, factor, w2, factor) + img.shape[2:]
    return img.reshape(shape).mean(axis=(1, 3))
