"""The 200x200 reference frame of every stage after detection (paper, Section 2.1).

A crop is a square of the original image, given by its centre and side in original pixels,
resampled to ``size`` x ``size``.  The square's placement relative to a detection box is
the detector's rule (``core.detection``); this module only cuts and maps coordinates.

Crop pixel (u, v) = (x - x0) * size / side, (y - y0) * size / side with (x0, y0) the
square's top-left corner: pixel centres at integer coordinates in both frames.
"""

from dataclasses import dataclass

import numpy as np

from .imageops import bilinear_sample, block_reduce

__all__ = ["FaceCrop", "crop_square", "REFERENCE_SIZE"]

REFERENCE_SIZE = 200


@dataclass(frozen=True, eq=False)
class FaceCrop:
    """image (size,size,3) uint8 RGB; origin (x0, y0) and side of the square in original px."""

    image: np.ndarray
    origin: tuple
    side: float

    @property
    def size(self):
        return self.image.shape[0]

    @property
    def zoom(self):
        """Crop pixels per original pixel."""
        return self.size / self.side

    def from_original(self, points):
        """(n,2) original pixels -> (n,2) crop pixels."""
        return (np.asarray(points, np.float64) - np.asarray(self.origin)) * self.zoom

    def to_original(self, points):
        """(n,2) crop pixels -> (n,2) original pixels."""
        return np.asarray(points, np.float64) / self.zoom + np.asarray(self.origin)


def crop_square(image, center, side, size=REFERENCE_SIZE):
    """Cut the square of ``side`` px centred at ``center`` = (cx, cy) and resample it to
    ``size`` x ``size`` (bilinear, block-averaged first when shrinking by 2x or more).
    Outside the image the border pixels are repeated."""
    side = float(side)
    origin = (float(center[0]) - side / 2, float(center[1]) - side / 2)
    factor = int(side / size) if side >= 2 * size else 1
    src = block_reduce(image, factor) if factor > 1 else image
    # Crop pixel u samples original x = x0 + u * side / size; a block-reduced pixel j is
    # centred at original j * factor + (factor - 1) / 2.
    grid = np.arange(size) * (side / size)
    xs = (origin[0] + grid - (factor - 1) / 2) / factor
    ys = (origin[1] + grid - (factor - 1) / 2) / factor
    X, Y = np.meshgrid(xs, ys)
    out = bilinear_sample(src, X, Y)
    crop = np.clip(out + 0.5, 0, 255).astype(np.uint8)
    return FaceCrop(crop, origin, side)
