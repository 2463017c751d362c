"""Masks on a pixel grid for the segmentation (``core.texture.segmentation``) and the glasses
frames (``core.texture.frames``): a convex hull, inside a polygon, near a polyline, grown,
feathered, reached from the bottom edge.  Coordinates x right, y down, in pixels."""

import numpy as np

from .cut import _box


def _convex_hull(points):
    """(m,2) the convex hull of points (k,2), counter-clockwise (monotone chain)."""
    pts = sorted(map(tuple, np.asarray(points, np.float64)))
    if len(pts) < 3:
        return np.asarray(pts)

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out
    lower, upper = half(pts), half(reversed(pts))
    return np.asarray(lower[:-1] + upper[:-1])


def _inside_polygon(polygon, x, y):
    """Bool mask of the points x, y (any equal shapes) inside a convex polygon (m,2) given in
    either winding."""
    if len(polygon) < 3:
        return np.zeros(np.shape(x), bool)
    inside_pos = np.ones(np.shape(x), bool)
    inside_neg = np.ones(np.shape(x), bool)
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0)):
        cross = (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])
        inside_pos &= cross >= 0
        inside_neg &= cross <= 0
    return inside_pos | inside_neg


def _near_polyline(points, x, y, radius):
    """Bool mask of the points x, y (any equal shapes) within ``radius`` of the polyline
    through points (m,2)."""
    out = np.zeros(np.shape(x), bool)
    for p, q in zip(points[:-1], points[1:]):
        e = q - p
        t = np.clip(((x - p[0]) * e[0] + (y - p[1]) * e[1]) / max(e @ e, 1e-12), 0.0, 1.0)
        out |= np.hypot(x - p[0] - t * e[0], y - p[1] - t * e[1]) < radius
    return out


def _dilate(mask, r):
    """(h,w) bool: ``mask`` grown by a (2r+1)-pixel square."""
    return _box(mask.astype(np.float32), r) > 1e-6


def _feathered(person, radius):
    """(h,w) float32 in [0,1]: 1 inside the person farther than ``radius`` working pixels
    from its edge, falling smoothly to 0 at the edge (a box-blurred mask's inner half)."""
    blurred = _box(person.astype(np.float32), max(int(round(radius)), 1))
    x = np.clip((blurred - 0.5) * 2.0, 0.0, 1.0)
    return (x * x * (3 - 2 * x)).astype(np.float32)


def _reached_from_bottom(mask):
    """(h,w) bool: the pixels of ``mask`` (h,w) bool connected (8-neighbours) through ``mask``
    to its bottom row (OpenCV's connected components where it imports; else grown row band by
    row band until nothing changes)."""
    from ..io.opencv import have_opencv
    if not mask[-1].any():
        return np.zeros_like(mask)
    if have_opencv():
        import cv2
        _, pieces = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
        bottom = np.unique(pieces[-1][mask[-1]])
        return np.isin(pieces, bottom) & mask
    reached = np.zeros_like(mask)
    reached[-1] = mask[-1]
    while True:
        grown = reached.copy()
        grown[:-1] |= reached[1:]
        grown[1:] |= reached[:-1]
        grown[:, :-1] |= grown[:, 1:]
        grown[:, 1:] |= grown[:, :-1]
        grown &= mask
        if (grown == reached).all():
            return reached
        reached = grown
