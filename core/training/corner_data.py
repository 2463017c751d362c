"""Training crops for the corner stages: the 200x200 reference frame cut around annotated faces.

The crops are the pipeline's own: the shipped detector's box of each face
(``core.training.face_boxes``) through the crop rule of ``core.detection.crop_face``, so the
regressors and classifiers learn the placement and the scale noise of the detector they will
see at run time.  Where the detector misses a training face (about 1% of faces68),
:func:`reference_square` stands in: a square from the annotated points with the detector
crop's median geometry relative to the points (measured on faces68: side 2.72 face extents,
centre 0.06 extents above the mean of the six corners; detector scatter about that: 7.5% in
side, 0.05 extents in position).

Points are original image pixels (x right, y down) in, crop pixels out.
"""

from pathlib import Path
import hashlib

import numpy as np

from ..detection.crop import CENTRE_SHIFT, REFERENCE_SIZE, SIDE_FACTOR, crop_square, face_square
from ..io.images import read_image
from ..io.imageops import to_grey
from ..landmarks.points import NAMES

__all__ = ["reference_square", "detector_square", "MIRROR", "SIDE_FACTOR", "CENTRE_SHIFT", "FACES68_OFFSET",
           "build_crops", "mirror_crops", "square_points"]

#: Extra jitter of detector squares in training (augmentation on top of the detector's own
#: scatter): position as a share of the side, scale.
DETECTOR_JITTER = (0.02, 0.05)
#: faces68 points sit ~1 px right and 0.5 px low of other annotators' (data README): this
#: offset (original px) moves them to the common convention before training.
FACES68_OFFSET = np.array([-1.0, -0.5])
#: Index permutation of the seven NAMES under a horizontal flip (right <-> left).
MIRROR = (3, 2, 1, 0, 5, 4, 6)


def reference_square(points, rng=None, position_jitter=0.05, scale_jitter=0.10):
    """A square (centre (2,), side) in original px that imitates a face detection box.

    points: (>=6, 2) original px, the six corners first in NAMES order.  With ``rng`` the
    centre moves uniformly by up to ``position_jitter`` x side in x and y and the side
    scales by up to ``scale_jitter`` (so the regressors learn to tolerate a detector).
    """
    centre, side = face_square(points)      # SIDE_FACTOR, CENTRE_SHIFT of core.detection.crop
    if rng is not None:
        centre = centre + rng.uniform(-position_jitter, position_jitter, 2) * side
        side = side * (1 + rng.uniform(-scale_jitter, scale_jitter))
    return centre, side


def mirror_crops(grey, points, mirror=MIRROR):
    """Flip crops (n, S, S) and their crop-pixel points (n, K, 2) horizontally; ``mirror``:
    where each point goes (the seven NAMES: MIRROR; all 68: core.landmarks.points.IBUG68_MIRROR)."""
    size = grey.shape[-1]
    flipped = points[:, list(mirror)].copy()
    flipped[..., 0] = size - 1 - flipped[..., 0]
    return grey[:, :, ::-1].copy(), flipped


def detector_square(box, rng=None, jitter=DETECTOR_JITTER):
    """The square (centre (2,), side) of ``core.detection.crop_face`` for a box (x, y, w, h),
    optionally jittered by up to jitter = (position share of the side, scale)."""
    from ..detection.detection import load_detector
    cx, cy, k = load_detector().crop_rule_
    x, y, w, _ = box
    centre, side = np.array([x + cx * w, y + cy * w]), k * w
    if rng is not None:
        centre = centre + rng.uniform(-jitter[0], jitter[0], 2) * side
        side = side * (1 + rng.uniform(-jitter[1], jitter[1]))
    return centre, side


def build_crops(records, rng=None, offset=None, cache_dir="/tmp/likeness_corner_crops",
                tag=""):
    """Cut every record's detector crop (its :func:`reference_square` where the detector
    misses the face): (grey (n,200,200) uint8, points (n,7,2) crop px, squares (n,3) = cx,
    cy, side in original px).  ``offset`` (2,) is added to the points first.  Cached on disk
    outside the repository (the images are research-use only)."""
    from ..io.storage import WEIGHTS_DIR
    from .face_boxes import face_boxes
    boxes = face_boxes(records)
    detector = hashlib.sha256((WEIGHTS_DIR / "detector.json").read_bytes()).hexdigest()
    key = hashlib.sha256((tag + repr([str(r.image) for r in records]) + repr(offset)
                          + repr(rng is not None) + detector + repr(SIDE_FACTOR)
                          + repr(DETECTOR_JITTER)).encode()).hexdigest()[:16]
    cache = Path(cache_dir) / f"{key}.npz"
    if cache.is_file():
        with np.load(cache) as d:
            return d["grey"], d["points"], d["squares"]
    grey = np.empty((len(records), REFERENCE_SIZE, REFERENCE_SIZE), np.uint8)
    points = np.empty((len(records), len(NAMES), 2))
    squares = np.empty((len(records), 3))
    for i, rec in enumerate(records):
        pts = np.array([rec.points[n] for n in NAMES], np.float64)
        if offset is not None:
            pts = pts + offset
        if np.isnan(boxes[i, 0]):
            centre, side = reference_square(pts, rng)
        else:
            centre, side = detector_square(boxes[i], rng)
        crop = crop_square(read_image(rec.image), centre, side)
        grey[i] = np.clip(to_grey(crop.image) + 0.5, 0, 255).astype(np.uint8)
        points[i] = crop.from_original(pts)
        squares[i] = (*centre, side)
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache, grey=grey, points=points, squares=squares)
    return grey, points, squares


def square_points(points, squares, size=REFERENCE_SIZE):
    """Original px (n, K, 2) -> crop px in each face's square (n, 3) = cx, cy, side."""
    squares = np.asarray(squares, np.float64)
    origin = squares[:, None, :2] - squares[:, None, 2:] / 2
    return (np.asarray(points, np.float64) - origin) * (size / squares[:, None, 2:])


def cover_eye(grey, corners, eye, value=255):
    """A copy of crop(s) with one eye under a white rectangle (paper, Fig. 1).

    grey: (S, S) or (n, S, S); corners: (6, 2) or (n, 6, 2) crop px; eye: 0 for the
    image-left eye (corners 0, 1), 1 for the image-right one (corners 2, 3).  The rectangle
    spans the eye's corners plus 8 px on each side and 28 px in height.
    """
    grey = np.array(grey, copy=True)
    single = grey.ndim == 2
    g, c = (grey[None], np.asarray(corners)[None]) if single else (grey, np.asarray(corners))
    idx = [0, 1] if eye == 0 else [2, 3]
    for img, pts in zip(g, c):
        x0, x1 = pts[idx, 0].min() - 8, pts[idx, 0].max() + 8
        yc = pts[idx, 1].mean()
        img[max(int(yc - 14), 0):max(int(yc + 14), 0), max(int(x0), 0):max(int(x1), 0)] = value
    return g[0] if single else g
