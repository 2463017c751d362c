"""The HOG path's context stage (``core.detection.hog_context``, ``hog_proposals.HOG_CONTEXT``):
the numpy score equals the trainer's scikit-learn decision on the same features; only a
non-first weak face small beside a confident one is judged; off, the faces are exactly as
without it; the turned square is the upright square of the turned picture; a hand-made face
with a box beside it goes the way the weights say."""

import numpy as np
import pytest

from core.detection import hog, hog_context, hog_proposals
from core.detection.detection import Detection, DetectionConfig
from core.detection.crop import rotation
from core.detection.hog_context import ContextModel, context_better, gated
from core.detection.proposals import Pyramid
from core.io.imageops import bilinear_sample

GATE = (0.75, 1.0, 0.0, 0.5)


def _face(x, y, side, p, d, angle=0.0):
    return Detection((float(x), float(y), float(side), float(side)), p, d, angle=angle)


def _picture(rng, shape=(200, 260)):
    """A grey picture: a big bright oval (the face) with dark eyes and a mouth, and noise."""
    H, W = shape
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    img = 60 + 120 * np.exp(-(((x - 100) / 35) ** 2 + ((y - 100) / 45) ** 2))
    for ex in (86, 114):
        img -= 70 * np.exp(-(((x - ex) / 6) ** 2 + ((y - 90) / 4) ** 2))
    img -= 60 * np.exp(-(((x - 100) / 12) ** 2 + ((y - 122) / 4) ** 2))
    return (img + rng.normal(0, 3, img.shape)).astype(np.float32)


def _model(rng, sides=(1.0, 2.0), threshold=0.0, bias=0.0):
    T = hog.TEMPLATE
    return ContextModel({"w": rng.normal(0, 1, (len(sides), T, T, hog.BINS)).astype(np.float32),
                         "b": np.float32(bias), "sides": np.array(sides),
                         "threshold": np.float32(threshold)})


def test_the_numpy_score_is_the_trainers_decision():
    pytest.importorskip("sklearn")
    from core.training.hog_context import fit_context
    rng = np.random.default_rng(19)
    pictures = [_picture(rng) for _ in range(3)]
    boxes = [_face(60 + 9 * i, 50 + 7 * j, 30 + 6 * (i + j), 0.5, 0.0, angle=(0, 30)[j % 2])
             for i in range(4) for j in range(4)]
    probe = _model(rng)
    X = np.concatenate([probe.features(Pyramid(g), boxes) for g in pictures])
    y = (rng.uniform(size=len(X)) < 0.4).astype(np.int8)
    y[:2] = (0, 1)
    w, b, sk = fit_context(X, y, 1.0)
    model = ContextModel({"w": w, "b": np.float32(b), "sides": np.array((1.0, 2.0)),
                          "threshold": np.float32(0.0)})
    ours = np.concatenate([model.scores(g, boxes) for g in pictures])
    theirs = sk.decision_function(X.reshape(len(X), -1).astype(np.float64))
    assert np.abs(theirs).max() > 0.5        # not a trivial model
    np.testing.assert_allclose(ours, theirs, rtol=1e-4, atol=1e-4)


def test_the_gate_names_only_weak_small_faces_beside_a_confident_one():
    face = _face(100, 100, 100, 0.99, 1.2)
    names = [_face(200, 130, 40, 0.2, -0.4),           # an ear-like box: judged
             _face(200, 130, 40, 0.2, 0.05),           # positive decision
             _face(260, 130, 40, 0.2, -0.4),           # more than one side away
             _face(180, 110, 80, 0.2, -0.4)]           # larger than 0.75 of the face
    assert gated([face] + names, GATE).tolist() == [False, True, False, False, False]
    # only beside a confident face, and never the first
    weak = _face(100, 100, 100, 0.4, -0.1)
    assert not gated([weak, names[0]], GATE).any()
    assert not gated([names[0], face], GATE).any()


def test_off_or_a_threshold_nothing_is_under_leaves_the_faces_as_they_are():
    rng = np.random.default_rng(3)
    grey = _picture(rng)
    found = [_face(50, 40, 100, 0.99, 1.2), _face(150, 80, 40, 0.3, -0.4)]
    model = _model(rng)
    assert context_better(found, grey, None, model) is found
    assert context_better(found, grey, False, model) is found
    assert context_better(found, grey, -np.inf, model) == found
    assert context_better(found, grey, np.inf, model) == found[:1]


def test_a_face_with_a_box_beside_it_goes_the_way_the_weights_say():
    rng = np.random.default_rng(4)
    grey = _picture(rng)
    face, beside = _face(50, 40, 110, 0.98, 1.0), _face(160, 80, 40, 0.35, -0.3)
    model = _model(rng)
    s = float(model.scores(grey, [beside])[0])
    for bias, kept in ((-s + 0.5, True), (-s - 0.5, False)):
        m = ContextModel({"w": model.w_, "b": np.float32(model.b_ + bias),
                          "sides": np.array(model.sides_), "threshold": np.float32(0.0)})
        got = context_better([face, beside], grey, True, m)
        assert got == ([face, beside] if kept else [face])


def test_shipped_weights_decide_a_hand_made_case_by_their_threshold():
    try:
        model = hog_context.load_context()
    except Exception:
        pytest.skip("no core/weights/hog_context.npz")
    rng = np.random.default_rng(5)
    grey = _picture(rng)
    face, beside = _face(50, 40, 110, 0.98, 1.0), _face(160, 80, 40, 0.35, -0.3)
    s = float(model.scores(grey, [beside])[0])
    got = context_better([face, beside], grey, True)
    assert got == ([face, beside] if s >= model.threshold_ else [face])
    assert context_better([face, beside], grey, s - 1e-6) == [face, beside]
    assert context_better([face, beside], grey, s + 1e-6) == [face]


def test_the_turned_square_is_the_upright_square_of_the_turned_picture():
    rng = np.random.default_rng(6)
    up = _picture(rng, (201, 201))
    c, angle = 100.0, 90.0
    R = rotation(angle)
    # the photo holds the upright picture turned by R about (c, c): P(c + R o) = U(c + o)
    v, u = np.mgrid[0:201, 0:201].astype(np.float64)
    o = np.stack([u - c, v - c], -1) @ R            # R^T (q - c)
    photo = bilinear_sample(up, o[..., 0] + c, o[..., 1] + c)
    for cx, cy, side in ((100.0, 100.0, 60.0), (110.0, 92.0, 40.0)):
        a = hog.square_features(Pyramid(up), cx, cy, side)
        # a box's centre (cx, cy) is in edge coordinates (pixel i spans [i, i + 1)): the
        # pixel-centre point (cx - 0.5, cy - 0.5) turns about (c, c)
        q = c + 0.5 + R @ [cx - 0.5 - c, cy - 0.5 - c]
        b = hog.square_features(Pyramid(photo), q[0], q[1], side, angle=angle)
        assert np.abs(b - a).mean() < 1e-3 and np.median(np.abs(b - a)) < 1e-4
        wrong = hog.square_features(Pyramid(photo), q[0], q[1], side, angle=-angle)
        assert np.abs(wrong - a).mean() > 0.01
    np.testing.assert_array_equal(hog.square_features(Pyramid(up), 90, 95, 50, angle=0.0),
                                  hog.square_features(Pyramid(up), 90, 95, 50))


def test_the_detector_applies_it_to_the_hog_stage_only(det, monkeypatch):
    rng = np.random.default_rng(7)
    grey = _picture(rng)
    face, beside = _face(50, 40, 110, 0.98, 1.0), _face(160, 80, 40, 0.35, -0.3)
    monkeypatch.setattr(type(det), "_search", lambda self, g, c, f: [face, beside])
    monkeypatch.setattr(type(det), "_search_copies", lambda self, g, c, f: [])
    refuse = _model(rng, bias=-1e6)            # scores every face far below 0
    monkeypatch.setattr(hog_context, "load_context", lambda: refuse)
    hog_cfg = DetectionConfig(proposals="hog", roll_angles=(), mirror=False)
    monkeypatch.setattr(hog_proposals, "HOG_CONTEXT", None)
    assert det.detect(grey, hog_cfg) == [face, beside]
    monkeypatch.setattr(hog_proposals, "HOG_CONTEXT", True)
    assert det.detect(grey, hog_cfg) == [face]
    if det.haar_rule_ is not None:
        haar = DetectionConfig(proposals="haar", roll_angles=(), mirror=False)
        assert det.detect(grey, haar) == [face, beside]


def test_off_the_real_hog_search_gives_the_boxes_it_gave_before(det, monkeypatch):
    rng = np.random.default_rng(8)
    grey = _picture(rng, (240, 300))
    config = DetectionConfig(proposals="hog", threshold=0.0)
    monkeypatch.setattr(hog_proposals, "HOG_CONTEXT", None)
    off = det.detect(grey, config)
    monkeypatch.setattr(hog_proposals, "HOG_CONTEXT", -np.inf)    # judged, nothing left out
    assert det.detect(grey, config) == off
    try:
        model = hog_context.load_context()
    except Exception:
        pytest.skip("no core/weights/hog_context.npz")
    monkeypatch.setattr(hog_proposals, "HOG_CONTEXT", True)
    on = det.detect(grey, config)
    judged = gated(off)
    s = {i: v for i, v in zip(np.nonzero(judged)[0],
                              model.scores(grey, [d for d, j in zip(off, judged) if j]))}
    assert on == [d for i, d in enumerate(off) if not (i in s and s[i] < model.threshold_)]
