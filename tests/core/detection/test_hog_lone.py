"""The HOG path's lone-face stage (``core.detection.hog_context.lone``, ``lone_better``,
``hog_proposals.HOG_LONE``): only a weak face beside no confident one is judged (the first
face included); a hand-made case goes the way the weights say (a box it must drop, one it
must keep); off, the faces are exactly as without it; the detector applies it to the HOG
path's own faces, never to the Haar path's HOG second look."""

from dataclasses import replace

import numpy as np
import pytest

from core.detection import hog, hog_context, hog_proposals
from core.detection.detection import Detection, DetectionConfig
from core.detection.hog_context import ContextModel, lone, lone_better

GATE = (0.5, 0.5, 1.5)      # a looser decision bound than the shipped gate's, for the cases


def test_the_shipped_gate_judges_only_negative_decisions():
    assert hog_context.LONE_GATE == (0.0, 0.5, 1.5)
    assert lone([_face(100, 100, 100, 0.6, -0.01), _face(300, 100, 100, 0.4, 0.01)]).tolist() \
        == [True, False]


def _face(x, y, side, p, d, angle=0.0):
    return Detection((float(x), float(y), float(side), float(side)), p, d, angle=angle)


def _picture(rng, shape=(200, 260)):
    """A grey picture: a bright oval with dark eyes and a mouth at the left, a striped
    patch (a texture) at the right, and noise."""
    H, W = shape
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    img = 60 + 120 * np.exp(-(((x - 80) / 35) ** 2 + ((y - 100) / 45) ** 2))
    for ex in (66, 94):
        img -= 70 * np.exp(-(((x - ex) / 6) ** 2 + ((y - 90) / 4) ** 2))
    img -= 60 * np.exp(-(((x - 80) / 12) ** 2 + ((y - 122) / 4) ** 2))
    stripes = (x > 180) & (x < 240) & (y > 60) & (y < 140)
    img += np.where(stripes, 50 * np.sign(np.sin(x / 2.0)), 0.0)
    return (img + rng.normal(0, 3, img.shape)).astype(np.float32)


def _model(rng, bias=0.0, threshold=0.0):
    T = hog.TEMPLATE
    return ContextModel({"w": rng.normal(0, 1, (2, T, T, hog.BINS)).astype(np.float32),
                         "b": np.float32(bias), "sides": np.array((1.0, 2.0)),
                         "threshold": np.float32(threshold)})


def test_the_gate_names_weak_faces_beside_no_confident_one():
    first = _face(100, 100, 100, 0.6, 0.2)              # the first, weak: judged
    assert lone([first], GATE).tolist() == [True]
    assert lone([_face(100, 100, 100, 0.6, 0.7)], GATE).tolist() == [False]   # d >= 0.5
    confident = _face(100, 100, 100, 0.99, 1.2)
    names = [_face(200, 130, 40, 0.2, -0.4),            # within 1.5 sides of it: not lone
             _face(330, 130, 40, 0.2, -0.4),            # 2.3 sides away: lone
             _face(330, 130, 40, 0.2, 0.6)]             # lone but a decision above 0.5
    assert lone([confident] + names, GATE).tolist() == [False, False, True, False]
    # beside a face of p < 0.5 a weak face is still lone
    assert lone([_face(100, 100, 100, 0.4, 0.2), names[0]], GATE).tolist() == [True, True]


def test_off_or_a_threshold_nothing_is_under_leaves_the_faces_as_they_are():
    rng = np.random.default_rng(3)
    grey = _picture(rng)
    found = [_face(30, 40, 110, 0.45, -0.1), _face(180, 60, 60, 0.3, -0.4)]   # both lone
    model = _model(rng)
    assert lone_better(found, grey, None, model) is found
    assert lone_better(found, grey, False, model) is found
    assert lone_better(found, grey, -np.inf, model) == found
    assert lone_better(found, grey, np.inf, model) == []
    strong = [_face(30, 40, 110, 0.99, 1.5)]          # not judged: never left out
    assert lone_better(strong, grey, np.inf, model) == strong


def test_a_box_it_must_drop_and_one_it_must_keep():
    rng = np.random.default_rng(4)
    grey = _picture(rng)
    face, texture = _face(25, 45, 110, 0.6, -0.1), _face(180, 70, 60, 0.3, -0.4)
    model = _model(rng)
    s_face, s_tex = model.scores(grey, [face, texture])
    assert abs(s_face - s_tex) > 1e-3
    # a threshold between the two scores keeps the higher-scoring box and drops the other
    t = (s_face + s_tex) / 2
    keep, drop = (face, texture) if s_face > s_tex else (texture, face)
    m = ContextModel({"w": model.w_, "b": np.float32(model.b_), "sides": np.array((1.0, 2.0)),
                      "threshold": np.float32(t)})
    assert lone_better([face, texture], grey, True, m) == [keep]
    assert drop not in lone_better([face, texture], grey, True, m)


def test_shipped_weights_decide_a_hand_made_case_by_their_threshold():
    try:
        model = hog_context.load_lone()
    except Exception:
        pytest.skip("no core/weights/hog_lone.npz")
    rng = np.random.default_rng(5)
    grey = _picture(rng)
    texture = _face(180, 70, 60, 0.3, -0.4)
    s = float(model.scores(grey, [texture])[0])
    assert lone_better([texture], grey, True) == ([texture] if s >= model.threshold_ else [])
    assert lone_better([texture], grey, s - 1e-6) == [texture]
    assert lone_better([texture], grey, s + 1e-6) == []


def test_the_detector_applies_it_to_the_hog_path_only(det, monkeypatch):
    rng = np.random.default_rng(7)
    grey = _picture(rng)
    weak = _face(25, 45, 110, 0.75, -0.1)
    # the Haar search finds nothing (so the second look runs), the HOG search the weak face
    monkeypatch.setattr(type(det), "_search",
                        lambda self, g, c, f: [] if self.proposals(c) == "haar" else [weak])
    monkeypatch.setattr(type(det), "_search_copies", lambda self, g, c, f: [])
    refuse = _model(rng, bias=-1e6)            # scores every face far below 0
    monkeypatch.setattr(hog_context, "load_lone", lambda: refuse)
    # the HOG path without its own second look (default since session 25: "hog_below")
    hog_cfg = DetectionConfig(proposals="hog", roll_angles=(), mirror=False,
                              second_look_after=("haar",))
    monkeypatch.setattr(hog_proposals, "HOG_LONE", None)
    assert det.detect(grey, hog_cfg) == [weak]
    monkeypatch.setattr(hog_proposals, "HOG_LONE", True)
    assert det.detect(grey, hog_cfg) == []
    # with it, the look (here the same stub search, p 0.75 >= 0.7) is not judged either
    assert det.detect(grey, replace(hog_cfg, second_look_after=("haar", "hog_below"))) == [weak]
    if det.haar_rule_ is not None:
        # the Haar path's HOG second look (p 0.75 >= 0.7) is never judged
        haar = DetectionConfig(proposals="haar", roll_angles=(), mirror=False, second_look=0.7)
        assert det.detect(grey, haar) == [weak]
        assert det.detect(grey, DetectionConfig(proposals="haar", roll_angles=(), mirror=False,
                                                second_look=None)) == []


def test_off_the_real_hog_search_gives_the_boxes_it_gave_before(det, monkeypatch):
    rng = np.random.default_rng(8)
    grey = _picture(rng, (240, 300))
    config = DetectionConfig(proposals="hog", threshold=0.0)
    model = _model(rng)
    monkeypatch.setattr(hog_context, "load_lone", lambda: model)
    monkeypatch.setattr(hog_proposals, "HOG_LONE", None)
    off = det.detect(grey, config)
    assert lone(off).any()                                      # the case judges a face
    monkeypatch.setattr(hog_proposals, "HOG_LONE", -np.inf)    # judged, nothing left out
    assert det.detect(grey, config) == off
    monkeypatch.setattr(hog_proposals, "HOG_LONE", 0.0)
    on = det.detect(grey, config)
    judged = lone(off)
    s = dict(zip(np.nonzero(judged)[0], model.scores(grey, [d for d, j in zip(off, judged)
                                                            if j])))
    assert on == [d for i, d in enumerate(off) if not (i in s and s[i] < 0.0)]
