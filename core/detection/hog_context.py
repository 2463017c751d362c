"""The HOG path's context stage (issue 19, session 19): a linear classifier of what lies
around a small box beside a confident face, against the HOG path's wrong boxes there (ears,
the side of the head, hair, collar), which the SVM rejects (decision < 0) and the filter
response lifts to p >= 0.1, while a real small face beside a big one looks the same to
both (docs/detection.md, session 18).  An ear's box, grown about its centre, holds half a
face beside it and hair; a small face's holds a whole head with shoulders.

Only the faces :func:`gated` names are judged (the beside rule's place,
``hog_proposals.BESIDE_RULE``): a HOG face that is not the first, of final SVM decision
below GATE[2], whose side is at most GATE[0] times that of a more probable face of
probability at least GATE[3] whose centre lies within GATE[1] of that face's sides of its
own.  Such a face whose context score (:meth:`ContextModel.scores`) is below the threshold
is left out (:func:`context_better`); every other face, and the probabilities of those
kept, are as before.  ``core.detection.detection`` applies it to the HOG stage's faces of
an image (its copies' merged in) when ``hog_proposals.HOG_CONTEXT`` is set (True, the
file's threshold, by default since session 19: docs/detection.md).

Features of a face (``core.detection.hog.square_features`` at its angle, (k, T, T,
BINS) float32): the HOG cells of the filter square of a box f times the face's side (same
centre, turned with the face's angle), for each of the file's k factors f
(``sides``); the score is w . features + b (a logistic regression's log-odds of "a face",
trained by ``python -m core.training.hog_context`` on the training people only).
Weights: core/weights/hog_context.npz/.json (``w`` (k, T, T, BINS) float32, ``b`` (),
``sides`` (k,), ``threshold`` () the score below which a gated face is left out, chosen on
the calibration people).  No OpenCV.

The lone-face stage (issue 19, session 20; an option, off by default:
``hog_proposals.HOG_LONE``; its weights are not shipped: ``python -m core.training.hog_lone``
writes core/weights/hog_lone.npz; docs/detection.md, session 20) judges, with the same
classifier form and its own weights (:func:`load_lone`), the faces :func:`lone` names:
those of negative decision beside no confident face, the first face of a face-free photo
among them (lettering, lights, foliage, cloth); :func:`lone_better` leaves out those
scoring below its threshold.  ``core.detection.detection.Detector.detect`` applies it to
the HOG path's own faces (not to the Haar path's HOG second look).
"""

from functools import lru_cache

import numpy as np

from . import hog
from .proposals import Pyramid
from ..io.storage import load_weights

__all__ = ["ContextModel", "load_context", "gated", "context_better", "GATE", "FORMAT",
           "COMMAND", "LONE_GATE", "LONE_COMMAND", "load_lone", "lone", "lone_better"]

#: The faces judged (share, reach, below, confident): as ``hog_proposals.BESIDE_RULE``.
GATE = (0.75, 1.0, 0.0, 0.5)
#: The weights' format version.
FORMAT = 1
#: The command that makes core/weights/hog_context.npz.
COMMAND = "OMP_NUM_THREADS=1 python -m core.training.hog_context"
#: The faces the lone-face stage judges (below, confident, reach): a face of final SVM
#: decision below ``below`` with no more probable face of probability at least
#: ``confident`` whose centre lies within ``reach`` of that face's sides of its own (below
#: chosen on the calibration people among 0, 0.3 and 0.5: docs/detection.md, session 20).
LONE_GATE = (0.0, 0.5, 1.5)
#: The command that makes core/weights/hog_lone.npz.
LONE_COMMAND = "OMP_NUM_THREADS=1 python -m core.training.hog_lone"


class ContextModel:
    """The context classifier of a weights file's arrays: ``w`` (k, T, T, BINS), ``b``,
    ``sides`` (k,) (multiples of the face box side), ``threshold``."""

    def __init__(self, arrays, meta=None):
        self.w_ = np.asarray(arrays["w"], np.float32)
        self.b_ = float(arrays["b"])
        self.sides_ = tuple(float(v) for v in np.atleast_1d(arrays["sides"]))
        self.threshold_ = float(arrays["threshold"])
        self.template_ = int(self.w_.shape[1])
        self.meta = meta or {}

    def features(self, pyramid, found, mirror=False):
        """(m, k, T, T, BINS) float32 features of detections ``found`` (boxes (x, y, w, h),
        original px of ``pyramid``'s image, and angles, degrees); optionally mirrored."""
        out = np.zeros((len(found), len(self.sides_), self.template_, self.template_,
                        hog.BINS), np.float32)
        for i, d in enumerate(found):
            (cx, cy), side = d.center, float(d.box[2])
            for j, f in enumerate(self.sides_):
                out[i, j] = hog.square_features(pyramid, cx, cy, f * side, self.template_,
                                                mirror, d.angle)
        return out

    def scores_of(self, features):
        """Scores (m,) float64 of features (m, k, T, T, BINS): w . features + b."""
        F = np.asarray(features, np.float64).reshape(len(features), -1)
        return F @ self.w_.astype(np.float64).ravel() + self.b_

    def scores(self, grey, found):
        """Context scores (m,) float64 of detections ``found`` in ``grey`` (H, W)."""
        if not len(found):
            return np.zeros(0)
        return self.scores_of(self.features(Pyramid(grey), found))


@lru_cache(maxsize=1)
def load_context():
    """The shipped context classifier (core/weights/hog_context.npz + .json)."""
    return ContextModel(*load_weights("hog_context", {FORMAT}, remake=COMMAND))


@lru_cache(maxsize=1)
def load_lone():
    """The lone-face classifier of core/weights/hog_lone.npz (+ .json; not shipped: made by
    LONE_COMMAND)."""
    return ContextModel(*load_weights("hog_lone", {FORMAT}, remake=LONE_COMMAND))


def gated(found, gate=GATE):
    """(m,) bool of detections ``found`` (best first): which the context stage judges (see
    the module docstring); never the first."""
    share, reach, below, confident = gate
    out = np.zeros(len(found), bool)
    for i, d in enumerate(found):
        if i == 0 or not d.decision < below:
            continue
        (cx, cy), side = d.center, d.box[2]
        out[i] = any(k.score >= confident and k.score >= d.score and side <= share * k.box[2]
                     and np.hypot(cx - k.center[0], cy - k.center[1]) <= reach * k.box[2]
                     for k in found[:i])
    return out


def context_better(found, grey, setting, model=None, gate=GATE):
    """The detections ``found`` (best first) less each :func:`gated` one whose context score
    is below the threshold: ``setting`` None or False: ``found`` as it is (off); True: the
    file's threshold; a number: that threshold.  ``model``: a :class:`ContextModel` (None:
    :func:`load_context`)."""
    return _judged_better(found, grey, setting, gated, gate, model, load_context)


def lone(found, gate=LONE_GATE):
    """(m,) bool of detections ``found`` (best first): which the lone-face stage judges: a
    face of decision below ``gate[0]`` beside no more probable face of probability at least
    ``gate[1]`` (no such face's centre within ``gate[2]`` of its sides of the face's
    centre); the first face whenever its decision is below ``gate[0]``."""
    below, confident, reach = gate
    out = np.zeros(len(found), bool)
    for i, d in enumerate(found):
        if not d.decision < below:
            continue
        (cx, cy) = d.center
        out[i] = not any(k.score >= confident and k.score >= d.score
                         and np.hypot(cx - k.center[0], cy - k.center[1]) <= reach * k.box[2]
                         for k in found[:i])
    return out


def lone_better(found, grey, setting, model=None, gate=LONE_GATE):
    """The detections ``found`` (best first) less each :func:`lone` one whose lone-face score
    is below the threshold: ``setting`` None or False: ``found`` as it is (off); True: the
    file's threshold (core/weights/hog_lone.json); a number: that threshold.  ``model``: a
    :class:`ContextModel` (None: :func:`load_lone`)."""
    return _judged_better(found, grey, setting, lone, gate, model, load_lone)


def _judged_better(found, grey, setting, judge, gate, model, load):
    """``found`` less each detection ``judge(found, gate)`` names whose score by ``model``
    (None: ``load()``) is below the threshold ``setting`` says (None or False: off; True:
    the model's file's; a number: that); the rest in their order."""
    if setting is None or setting is False or not found:
        return found
    judged = judge(found, gate)
    if not judged.any():
        return found
    model = model or load()
    t = model.threshold_ if setting is True else float(setting)
    idx = np.nonzero(judged)[0]
    s = model.scores(grey, [found[i] for i in idx])
    drop = {int(i) for i, v in zip(idx, s) if v < t}
    return [d for i, d in enumerate(found) if i not in drop]
