"""Glasses frames as occluders (``core.texture.segmentation``'s OCCLUDER class): thin
structures darker than the skin either side of them around the eyes, kept only when one
crosses the bridge of the nose.  Needs OpenCV (the segmentation asks only where it imports)."""

import numpy as np

from .masks import _convex_hull, _dilate, _inside_polygon, _near_polyline

__all__ = ["glasses_frames"]


def glasses_frames(small, eyes, config):
    """(h,w) bool: glasses frames on the working image small (h,w,3) uint8, from the brows'
    and eyes' points (22,2) on its grid (``segment_photo``'s eyes).  Around the eyes (within
    one eye distance d, between the eyes' centres, of their midpoint across, from 0.45 d
    above their line to 0.55 d below), away from the eyes and the brows themselves (0.1 d
    of their points), what is darker than the skin either side of it by
    ``frame_contrast`` levels and thinner than ``frame_width`` d (the black-hat of the
    luma: its closing by a square of that radius less the luma) is a frame where its
    connected piece reaches ``frame_length`` d, when one such piece crosses the bridge of
    the nose (within 0.1 d of the eyes' midpoint across, from 0.3 d above their line to
    0.15 d below) and reaches on towards both eyes (0.25 d either side; none does: no
    glasses); the frame pieces grown by one pixel (their edge mixes frame and skin)."""
    import cv2
    h, w = small.shape[:2]
    right, left = eyes[10:16].mean(axis=0), eyes[16:22].mean(axis=0)
    d = float(np.linalg.norm(left - right))
    if d < 4.0:
        return np.zeros((h, w), bool)
    u = (left - right) / d
    v = np.array([-u[1], u[0]])                                   # down the face
    mid = (left + right) / 2
    gy, gx = np.mgrid[0:h, 0:w].astype(np.float32)
    a = ((gx - mid[0]) * u[0] + (gy - mid[1]) * u[1]) / d
    b = ((gx - mid[0]) * v[0] + (gy - mid[1]) * v[1]) / d
    region = (np.abs(a) < 1.0) & (b > -0.45) & (b < 0.55)
    features = np.zeros((h, w), bool)
    for eye in (eyes[10:16], eyes[16:22]):
        features |= _inside_polygon(_convex_hull(eye), gx, gy)
        features |= _near_polyline(np.vstack([eye, eye[:1]]), gx, gy, 0.1 * d)
    for brow in (eyes[0:5], eyes[5:10]):
        features |= _near_polyline(brow, gx, gy, 0.1 * d)
    luma = small.astype(np.float32) @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    r = max(int(round(config.frame_width * d)), 1)
    square = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
    dark = cv2.morphologyEx(luma, cv2.MORPH_CLOSE, square, borderType=cv2.BORDER_REPLICATE) \
        - luma
    candidate = (region & ~features & (dark > config.frame_contrast)).astype(np.uint8)
    _, pieces, stats, _ = cv2.connectedComponentsWithStats(candidate, connectivity=8)
    reach = np.hypot(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    long = reach >= config.frame_length * d
    long[0] = False                                               # the rest
    # Glasses have a bridge: a long piece crosses the nose between the eyes, where a face
    # alone has no thin dark line (brows, lids, folds and shadows lie elsewhere).
    bridge = (np.abs(a) < 0.1) & (b > -0.3) & (b < 0.15)
    if not any(long[k] and a[pieces == k].min() < -0.25 and a[pieces == k].max() > 0.25
               for k in np.unique(pieces[bridge])):
        return np.zeros((h, w), bool)
    return _dilate(long[pieces], 1)
