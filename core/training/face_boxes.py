"""Detector boxes of the annotated training faces: what the pipeline crops at run time.

Stages trained on the 200x200 reference frame (corners, nose) must see the crops that
``core.detection.crop_face`` makes from the shipped detector's boxes.  For each annotated
face this finds the most confident detection whose box contains the annotated eye and mouth
corners and is at most three times their extent (:func:`box_holds`), and
caches the boxes outside the repository (the images are research-use only).
"""

import hashlib
import json
from pathlib import Path

import numpy as np

from ..detection import DetectionConfig, detect_faces
from ..io.images import read_image
from ..landmarks.points import NAMES

__all__ = ["box_holds", "matching_detection", "face_boxes"]

CACHE = Path("/tmp/likeness_face_boxes")


def box_holds(box, points):
    """Whether a detection box (x, y, w, h), original px, counts as finding the face whose
    annotated eye and mouth corners are ``points`` (n, 2): it contains them all (edges
    included) and its longer side is at most three times their extent (the larger side of
    their bounding box).  The rule of every detection rate here (bench/detection.py, the
    detector's calibration in core.training.detector, the tests)."""
    p = np.asarray(points, np.float64)
    lo, hi = p.min(0), p.max(0)
    x, y, w, h = box
    return bool(x <= lo[0] and y <= lo[1] and x + w >= hi[0] and y + h >= hi[1]
                and max(w, h) <= 3 * max(hi - lo))


def matching_detection(detections, points):
    """The first (most confident) detection whose box holds the six corners (the first six
    rows of points (n>=6, 2); :func:`box_holds`), or None."""
    six = np.asarray(points, np.float64)[:6]
    return next((d for d in detections if box_holds(d.box, six)), None)


def face_boxes(records, config=DetectionConfig(roll_angles=(), mirror=False, second_look=None),
               progress=None):
    """(n, 4) float boxes (x, y, w, h) in original px, NaN where the detector missed the face
    (upright search: the stages after it are trained on the faces' own roll; without the HOG
    second look, so that the shipped corner stages' training crops stay those they were made
    from: with it, 9 of faces68's 2,337 training photos would gain a HOG box).

    Cached per image and annotated face, for the shipped detector weights and ``config``."""
    from ..io.storage import WEIGHTS_DIR
    weights = hashlib.sha256((WEIGHTS_DIR / "detector.npz").read_bytes()).hexdigest()[:12]
    key = hashlib.sha256((weights + repr(config)).encode()).hexdigest()[:16]
    cache = CACHE / f"{key}.json"
    known = json.loads(cache.read_text()) if cache.is_file() else {}
    boxes = np.full((len(records), 4), np.nan)
    for i, rec in enumerate(records):
        pts = np.array([rec.points[n] for n in NAMES[:6]])
        name = f"{rec.image}|{pts[0, 0]:.1f},{pts[0, 1]:.1f}"
        if name not in known:
            d = matching_detection(detect_faces(read_image(rec.image), config), pts)
            known[name] = None if d is None else [float(v) for v in d.box]
        if known[name] is not None:
            boxes[i] = known[name]
        if progress is not None and i % 200 == 0:
            progress(i / len(records), f"detector boxes {i}/{len(records)}")
    CACHE.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps(known))
    return boxes
