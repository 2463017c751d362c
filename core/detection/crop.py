"""The 200x200 reference frame of every stage after detection (paper, Section 2.1).

A crop is a square of the original image, given by its centre and side in original pixels,
resampled to ``size`` x ``size``.  The square's placement relative to a detection box is
the detector's rule (``core.detection``); this module only cuts and maps coordinates.

Crop pixel (u, v) = (x - x0) * size / side, (y - y0) * size / side with (x0, y0) the
square's top-left corner: pixel centres at integer coordinates in both frames.  A square
may also be turned by ``angle`` degrees about its centre c (a face whose head is rolled):
(u, v) = R(angle)^T (p - c) * size / side + size / 2, with R(a) = [[cos a, -sin a],
[sin a, cos a]] in image axes (y down: a positive angle turns the crop's x axis towards the
image's +y), so the face stands upright in the crop.  Angle 0 is the formula above.
"""

from dataclasses import dataclass

import numpy as np

from ..io.imageops import bilinear_sample, block_reduce

__all__ = ["FaceCrop", "crop_square", "face_square", "rotation", "REFERENCE_SIZE",
           "SIDE_FACTOR", "CENTRE_SHIFT"]

REFERENCE_SIZE = 200
#: The square the corner models know a face in (``face_square``): its side as a multiple of
#: the face extent (mean of outer-eye distance and eye-to-mouth distance), the median of the
#: detector's crops on faces68 (outer eye corners ~80 px apart in the 200x200 crop) ...
SIDE_FACTOR = 2.72
#: ... and its centre this many extents below the mean of the six corners (negative:
#: above), the median of the detector's crops.
CENTRE_SHIFT = -0.06


def rotation(angle):
    """R(angle) (2, 2) for an angle in degrees, image axes (x right, y down)."""
    a = np.radians(float(angle))
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


@dataclass(frozen=True, eq=False)
class FaceCrop:
    """image (size,size,3) uint8 RGB; origin (x0, y0) and side of the square in original px
    (the top-left corner of the square before it is turned); angle: degrees the square is
    turned about its centre (0: axis-aligned)."""

    image: np.ndarray
    origin: tuple
    side: float
    angle: float = 0.0

    @property
    def size(self):
        return self.image.shape[0]

    @property
    def zoom(self):
        """Crop pixels per original pixel."""
        return self.size / self.side

    @property
    def centre(self):
        """The square's centre (2,) in original px."""
        return np.asarray(self.origin, np.float64) + self.side / 2

    def from_original(self, points):
        """(n,2) original pixels -> (n,2) crop pixels."""
        d = np.asarray(points, np.float64) - self.centre
        return d @ rotation(self.angle) * self.zoom + self.size / 2

    def to_original(self, points):
        """(n,2) crop pixels -> (n,2) original pixels."""
        d = (np.asarray(points, np.float64) - self.size / 2) / self.zoom
        return d @ rotation(self.angle).T + self.centre


def face_square(points, angle=0.0):
    """(centre (2,), side): the square of a face's six corners (>=6, 2) in NAMES order, px,
    as the corner models' training crops frame a face (``SIDE_FACTOR``, ``CENTRE_SHIFT``),
    in the frame turned by ``angle`` degrees (the centre's shift is along the face's up)."""
    p = np.asarray(points, np.float64)[:6]
    eye = np.linalg.norm(p[3] - p[0])
    eye_to_mouth = np.linalg.norm((p[4] + p[5]) / 2 - (p[0] + p[3]) / 2)
    extent = (eye + eye_to_mouth) / 2
    centre = p.mean(axis=0) + rotation(angle) @ np.array([0.0, CENTRE_SHIFT * extent])
    return centre, SIDE_FACTOR * extent


def crop_square(image, center, side, size=REFERENCE_SIZE, angle=0.0):
    """Cut the square of ``side`` px centred at ``center`` = (cx, cy), turned by ``angle``
    degrees about it, and resample it to ``size`` x ``size`` (bilinear, block-averaged first
    when shrinking by 2x or more).  Outside the image the border pixels are repeated."""
    side = float(side)
    origin = (float(center[0]) - side / 2, float(center[1]) - side / 2)
    crop = FaceCrop(np.zeros((size, size, 3), np.uint8), origin, side, float(angle))
    factor = int(side / size) if side >= 2 * size else 1
    src = block_reduce(image, factor) if factor > 1 else image
    # Crop pixel (u, v) samples original p = crop.to_original((u, v)); a block-reduced pixel
    # j is centred at original j * factor + (factor - 1) / 2.
    u, v = np.meshgrid(np.arange(size, dtype=np.float64), np.arange(size, dtype=np.float64))
    if angle == 0:              # the same samples, without the rotation's rounding
        X, Y = origin[0] + u * (side / size), origin[1] + v * (side / size)
    else:
        p = crop.to_original(np.stack([u.ravel(), v.ravel()], 1))
        X, Y = p[:, 0].reshape(size, size), p[:, 1].reshape(size, size)
    out = bilinear_sample(src, (X - (factor - 1) / 2) / factor, (Y - (factor - 1) / 2) / factor)
    return FaceCrop(np.clip(out + 0.5, 0, 255).astype(np.uint8), origin, side, float(angle))
