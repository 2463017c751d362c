"""What the detector's two training commands share (``core.training.detector``, the SVM
cascade, and ``core.training.hog_detector``, the HOG proposal stage; both import this module
and not each other): the face framing (the scan window of an annotated face and the reported
box about it), loading annotated faces, the calibration fits (a proposal stage's rule,
Platt's sigmoid, the calibration sweep), and ``constants``: the HOG path's module constants
set for a block (the trainings search with the context stage off, whatever its run-time
default: its weights are learned on the detector's boxes, not the other way round).

Coordinates: original image pixels, x right, y down, origin top-left.
"""

import ast
import time
from contextlib import contextmanager
from dataclasses import replace

import numpy as np

from ..detection import hog_proposals
from ..detection.detection import HOG_LOOKS, DetectionConfig
from ..detection.scoring import WINDOW
from ..io.images import read_image
from ..io.imageops import to_grey
from ..landmarks.points import IBUG68_CORNERS
from .face_boxes import box_holds

__all__ = ["WINDOW_POINTS", "BOX_RULE", "CORNERS", "log", "key_points", "face_window",
           "load_faces", "fit_proposal_rule", "calibration_sweep", "fit_platt_features",
           "fit_platt", "constants", "constant_setting", "WITHOUT_CONTEXT"]

#: ``constants`` of the trainings' searches: the HOG path as the detector file alone makes it
#: (``core.detection.hog_context``'s stage and ``core.detection.face_cnn``'s verifier off:
#: they are trained on these boxes afterwards).
WITHOUT_CONTEXT = {"HOG_CONTEXT": None, "HOG_CNN": None}

#: Where the eye centres and the mouth centre sit in the 19x19 window (pixel centres 0..18),
#: read off the mean CBCL face (rows 4 and 15; columns 4.5, 14 and 9.25).
WINDOW_POINTS = np.array([[4.5, 4.0], [14.0, 4.0], [9.25, 15.0]])
#: Reported box = scan window scaled by 1.4 about its centre moved 0.1 side down: about
#: brow to chin (the window itself spans brows to just below the mouth).
BOX_RULE = (0.0, 0.1, 1.4)
#: Eye and mouth corners (iBUG 68, 0-based), as an index list.
CORNERS = list(IBUG68_CORNERS)


def log(*args):
    print(f"[{time.strftime('%H:%M:%S')}]", *args, flush=True)


def key_points(p68):
    """(3,2): right eye centre, left eye centre, mouth centre (image px)."""
    p = np.asarray(p68)
    return np.array([(p[36] + p[39]) / 2, (p[42] + p[45]) / 2, (p[48] + p[54]) / 2])


def face_window(p68):
    """The scan window (x0, y0, S) of a face: top-left corner and original px per window px,
    fitting scale + translation from key_points to WINDOW_POINTS (window pixel u has its
    centre at original x0 + (u + 0.5) S - 0.5)."""
    p = key_points(p68)
    pc, tc = p - p.mean(0), WINDOW_POINTS - WINDOW_POINTS.mean(0)
    a = (pc * tc).sum() / (pc * pc).sum()
    c = WINDOW_POINTS.mean(0) - a * p.mean(0)
    S = 1.0 / a
    x0, y0 = 0.5 - (c + 0.5) * S
    return float(x0), float(y0), float(S)


def load_faces(records):
    """[(grey image, p68, face window (x0, y0, side))] for records."""
    out = []
    for r in records:
        grey = to_grey(read_image(r.image))
        x0, y0, S = face_window(r.points68)
        out.append((grey, r.points68, np.array([x0, y0, WINDOW * S])))
    return out


def fit_proposal_rule(faces, boxes):
    """(r, ox, oy): median over faces of face window side / box side and of the window
    centre's offset from the box centre in box sides, for the proposed box nearest the face
    window's centre (of side 0.5..2 times the window's); ``boxes(grey)`` gives a proposal
    stage's boxes (n, 4) (x, y, side, side) of a face's grey image."""
    rule = []
    for grey, _, (x0, y0, side) in faces:
        rects = boxes(grey)
        wc = np.array([x0 + side / 2, y0 + side / 2])
        best = None
        for x, y, hs, _ in np.asarray(rects, np.float64).reshape(-1, 4):
            c = np.array([x + hs / 2, y + hs / 2])
            if 0.5 <= side / hs <= 2 and np.abs(wc - c).max() < hs / 2:
                dist = np.linalg.norm(wc - c)
                if best is None or dist < best[0]:
                    best = (dist, [side / hs, (wc[0] - c[0]) / hs, (wc[1] - c[1]) / hs])
        if best:
            rule.append(best[1])
    return tuple(float(v) for v in np.median(np.array(rule), 0))


def calibration_sweep(det, faces, config, thresholds=(0.1, 0.2, 0.3, 0.5, 0.7)):
    """{threshold: {detection_rate, false_positives_per_image}} on annotated faces."""
    acc = {t: [0, 0] for t in thresholds}
    loose = replace(config, threshold=0.0)
    for grey, p68, _ in faces:
        dets = det.detect(grey, loose)
        ok = [box_holds(dd.box, p68[CORNERS]) for dd in dets]
        for t, a in acc.items():
            a[0] += any(o for o, dd in zip(ok, dets) if dd.score >= t)
            a[1] += sum(1 for o, dd in zip(ok, dets) if not o and dd.score >= t)
    return {str(t): {"detection_rate": round(h / len(faces), 4),
                     "false_positives_per_image": round(f / len(faces), 4)}
            for t, (h, f) in acc.items()}


def fit_platt_features(F, y):
    """Platt's sigmoid p = 1 / (1 + exp(A f0 + B + C f1 + D f2 ...)) on features F (n, k)
    (the decision first), by Newton's method with Platt's (1999) regularised targets.
    Returns (A, B, C, D, ...)."""
    F = np.asarray(F, np.float64).reshape(len(y), -1)
    y = np.asarray(y, np.float64)
    X = np.column_stack([F[:, 0], np.ones(len(y)), F[:, 1:]])
    n1, n0 = y.sum(), len(y) - y.sum()
    t = np.where(y > 0, (n1 + 1) / (n1 + 2), 1 / (n0 + 2))
    theta = np.zeros(X.shape[1])
    theta[1] = np.log((n0 + 1) / (n1 + 1))
    for _ in range(200):
        p = 1 / (1 + np.exp(np.clip(X @ theta, -50, 50)))
        g = X.T @ (t - p)                          # gradient of the negative log-likelihood
        H = (X * (p * (1 - p))[:, None]).T @ X + 1e-9 * np.eye(len(theta))
        step = np.linalg.solve(H, g)
        theta -= step
        if np.abs(step).max() < 1e-10:
            break
    return tuple(float(v) for v in theta)


def fit_platt(F, y):
    """Platt's sigmoid p = 1/(1+exp(A d + C log n + B)) on features F = (d, log n) (n,2)
    (``fit_platt_features``; C = 0 when F is the decision alone).  Returns (A, B, C)."""
    theta = list(fit_platt_features(F, y)) + [0.0, 0.0]
    return theta[0], theta[1], theta[2]


def constant_setting(text):
    """(NAME, value) of a command line's ``NAME=VALUE`` (the value a Python literal), for
    ``--set`` options whose pairs go to :func:`constants`."""
    name, _, value = text.partition("=")
    return name.strip(), ast.literal_eval(value.strip())


def add_hog_look_argument(ap, whose="the HOG path's"):
    """The command lines' ``--hog-second-look [cascade|hog_below|none]`` on ``ap`` (a key of
    ``detection.HOG_LOOKS``, None without the flag; :func:`detection.with_hog_look` applies
    it): the second look after the HOG path (``whose``) where it finds no face of
    ``DetectionConfig.second_look``."""
    ap.add_argument("--hog-second-look", nargs="?", const="cascade", default=None,
                    choices=tuple(HOG_LOOKS),
                    help=f"{whose} second look where the HOG path finds no face of "
                         "DetectionConfig.second_look: the numpy cascade's (the flag alone, "
                         "second_look_after \"hog\"), hog_below: the HOG path's own below "
                         "its filter threshold (second_look_after \"hog_below\", as without "
                         "the flag) or none")


@contextmanager
def constants(settings):
    """``core.detection.hog_proposals``' module constants set to ``settings`` {NAME: value}
    inside the block, restored after it."""
    old = {}
    try:
        for name, value in settings.items():
            if not hasattr(hog_proposals, name):
                raise ValueError(f"core.detection.hog_proposals has no {name}")
            old[name] = getattr(hog_proposals, name)
            setattr(hog_proposals, name, value)
        yield
    finally:
        for name, value in old.items():
            setattr(hog_proposals, name, value)
