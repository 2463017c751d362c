"""The HOG path's beside rule (``hog_proposals.HOG_BESIDE``): a face of a negative SVM decision,
smaller than a more probable confident face and close beside it, is left out of the HOG
stage's faces (an ear, the hair, a collar); the most probable face never is, other stages
are untouched, and off (None) the faces are as without it."""

import numpy as np
import pytest

from core.detection import hog_proposals
from core.detection.detection import Detection, DetectionConfig, _beside_better

RULE = (0.75, 1.0, 0.0, 0.5)


def _face(x, y, side, p, d):
    return Detection((float(x), float(y), float(side), float(side)), p, d)


def test_a_small_weak_box_beside_a_confident_face_is_left_out():
    face = _face(100, 100, 100, 0.99, 1.2)
    ear = _face(200, 130, 40, 0.2, -0.4)          # centre 0.95 face sides from the face's
    assert _beside_better([face, ear], RULE) == [face]
    assert _beside_better([face, ear], None) == [face, ear]


@pytest.mark.parametrize("other, why", [
    (_face(200, 130, 40, 0.2, 0.05), "its SVM decision is positive"),
    (_face(260, 130, 40, 0.2, -0.4), "it lies more than one face side away"),
    (_face(180, 110, 80, 0.2, -0.4), "it is more than 0.75 of the face's side"),
])
def test_a_box_the_rule_does_not_name_stays(other, why):
    face = _face(100, 100, 100, 0.99, 1.2)
    assert _beside_better([face, other], RULE) == [face, other], why


def test_only_a_confident_face_leaves_others_out_and_the_best_always_stays():
    weak = _face(100, 100, 100, 0.4, -0.1)        # under the rule's 0.5
    ear = _face(200, 130, 40, 0.2, -0.4)
    assert _beside_better([weak, ear], RULE) == [weak, ear]
    # the most probable face stays whatever its decision and size
    small_best = _face(200, 130, 40, 0.9, -0.4)
    big = _face(100, 100, 100, 0.8, 1.0)
    assert _beside_better([small_best, big], RULE) == [small_best, big]
    # a face left out does not leave out others in its turn: only kept faces count
    face = _face(100, 100, 100, 0.99, 1.2)
    ear2 = _face(210, 150, 20, 0.15, -0.6)
    assert _beside_better([face, ear, ear2], RULE) == [face]


def _image(rng):
    """A 160x200 grey picture with a bright oval face-like blob (not a real face: the rule is
    checked on whatever detections the HOG path returns for it)."""
    y, x = np.mgrid[0:160, 0:200]
    blob = np.exp(-(((x - 90) / 30.0) ** 2 + ((y - 80) / 40.0) ** 2))
    return (60 + 150 * blob + rng.normal(0, 4, blob.shape)).clip(0, 255)


def test_the_detector_applies_it_to_the_hog_stage_only(det, monkeypatch):
    rng = np.random.default_rng(18)
    grey = _image(rng)
    face = _face(40, 30, 100, 0.99, 1.2)
    ear = _face(140, 60, 40, 0.2, -0.4)
    monkeypatch.setattr(type(det), "_search", lambda self, g, c, f: [face, ear])
    monkeypatch.setattr(type(det), "_search_copies", lambda self, g, c, f: [])
    hog = DetectionConfig(proposals="hog", roll_angles=(), mirror=False)
    monkeypatch.setattr(hog_proposals, "HOG_CONTEXT", None)    # the context stage apart
    monkeypatch.setattr(hog_proposals, "HOG_BESIDE", None)
    assert det.detect(grey, hog) == [face, ear]
    monkeypatch.setattr(hog_proposals, "HOG_BESIDE", RULE)
    assert det.detect(grey, hog) == [face]
    # with the copies the merged faces are judged (the copies' own faces among them)
    copy_ear = _face(-5, 60, 40, 0.6, -0.2)
    monkeypatch.setattr(type(det), "_search", lambda self, g, c, f: [_face(40, 30, 100, 0.8,
                                                                              1.0)])
    monkeypatch.setattr(type(det), "_search_copies", lambda self, g, c, f: [copy_ear])
    got = det.detect(grey, DetectionConfig(proposals="hog"))
    assert [d.box for d in got] == [(40.0, 30.0, 100.0, 100.0)]
    if det.haar_rule_ is not None:
        monkeypatch.setattr(type(det), "_search", lambda self, g, c, f: [face, ear])
        monkeypatch.setattr(type(det), "_search_copies", lambda self, g, c, f: [])
        haar = DetectionConfig(proposals="haar", roll_angles=(), mirror=False,
                               second_look=None)
        assert det.detect(grey, haar) == [face, ear]


def test_the_shipped_default_and_the_rule_tried(det):
    assert hog_proposals.BESIDE_RULE == RULE
    assert hog_proposals.HOG_BESIDE in (None, RULE)
