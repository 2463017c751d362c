"""The analysis-by-synthesis anchored to its start (``core.fitting.synthesis_anchor``:
``SynthesisConfig.pose_held``, ``pose_sd_deg``, ``identity_anchor_sd``, ``nose_anchor_sd``,
``jaw_anchor_sd``)
and the colour term's weight by the photo's trust (``image_trust_sigma``)."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import synthesis as S
from core.fitting.synthesis_anchor import Anchor, anchored_regions, lower_face
from core.fitting.synthesis_band import near_nose
from core.model.camera import rodrigues, rotation_log


def test_rotation_log_inverts_rodrigues():
    rng = np.random.default_rng(0)
    for w in [np.zeros(3), np.array([1e-9, 0, 0])] + [rng.normal(0, 0.7, 3) for _ in range(5)]:
        assert np.allclose(rotation_log(rodrigues(w)), w, atol=1e-7)


def test_config_checks_and_defaults_off():
    for bad in (dict(pose_held="yaw"), dict(pose_sd_deg=-1.0), dict(identity_anchor_sd=-1.0),
                dict(nose_anchor_sd=-0.1), dict(nose_anchor_cm=0.0), dict(image_trust_sigma=-1),
                dict(jaw_anchor_sd=-0.1), dict(jaw_anchor_cm=0.0)):
        with pytest.raises(InvalidInput, match=next(iter(bad))):
            S.SynthesisConfig(**bad)
    assert not Anchor.wanted(S.SynthesisConfig())
    assert S.SynthesisConfig().pose_held == "none"


def _fit(model, colour, small_synthesis, **kw):
    face, q, ids, start, small = small_synthesis(model, colour, 13)
    # The start's rotation turned off the truth, so that the fit wants to turn it.
    from dataclasses import replace
    start = replace(start, pose=replace(start.pose, rotation=start.pose.rotation
                                        @ rodrigues([0.0, 0.06, 0.0])))
    return start, S.fit_synthesis(face.image, start, q, ids, model,
                                  S.SynthesisConfig(**small, **kw), colour=colour)


def _angle(a, b):
    return np.degrees(np.linalg.norm(rotation_log(a.T @ b)))


def test_the_pose_held_and_anchored(model, colour, small_synthesis):
    start, free = _fit(model, colour, small_synthesis)
    assert _angle(start.pose.rotation, free.pose.rotation) > 0.5       # it does turn
    _, held = _fit(model, colour, small_synthesis, pose_held="rotation")
    assert np.array_equal(held.pose.rotation, start.pose.rotation)
    assert held.pose.scale != start.pose.scale
    _, camera = _fit(model, colour, small_synthesis, pose_held="camera")
    assert np.array_equal(camera.pose.rotation, start.pose.rotation)
    assert camera.pose.scale == start.pose.scale
    assert np.array_equal(camera.pose.translation, start.pose.translation)
    _, anchored = _fit(model, colour, small_synthesis, pose_sd_deg=0.2)
    turn = _angle(start.pose.rotation, anchored.pose.rotation)
    assert turn < 0.5 * _angle(start.pose.rotation, free.pose.rotation)
    for fit in (held, camera, anchored):
        assert fit.cost <= fit.cost_start


def test_the_identity_and_the_nose_anchored(model, colour, small_synthesis):
    start, free = _fit(model, colour, small_synthesis)
    c0 = np.zeros(model.n_identity)
    c0[:len(start.identity)] = start.identity
    _, anchored = _fit(model, colour, small_synthesis, identity_anchor_sd=0.05)
    assert (np.linalg.norm(anchored.identity - c0)
            < 0.5 * np.linalg.norm(free.identity - c0))
    a, b = model.regions.get("narrow_face", model.regions["face"])
    ids = np.arange(a, b)
    nose = ids[near_nose(model, ids, 1.5)]

    def nose_moved(fit):
        return np.sqrt((np.tensordot(fit.identity - c0, model.identity[:, nose], 1) ** 2)
                       .sum(-1).mean())
    _, held = _fit(model, colour, small_synthesis, nose_anchor_sd=0.005)
    assert nose_moved(held) < 0.5 * nose_moved(free)
    assert held.cost <= held.cost_start and anchored.cost <= anchored.cost_start


def test_the_anchor_cost_matches_its_gauss_newton_terms(model):
    """The cost's gradient at a state off the anchors equals -2 g of ``Anchor.add`` (the fit's
    convention: the step solves H delta = g for a cost whose Hessian is 2 H)."""
    from core.model.camera import Pose
    rng = np.random.default_rng(3)
    K = model.n_identity
    cfg = S.SynthesisConfig(pose_sd_deg=2.0, identity_anchor_sd=0.5, nose_anchor_sd=0.1,
                            jaw_anchor_sd=0.2)
    R0 = rodrigues([0.1, 0.3, -0.05])
    anchor = Anchor(cfg, model, R0, rng.normal(0, 1, K))
    offsets = np.concatenate([[0], np.cumsum([K, 0, 0, 3, 1, 2, 0])])
    st = S._State(anchor.c0 + rng.normal(0, 0.3, K), np.zeros(0), np.zeros(0),
                  Pose(R0 @ rodrigues([0.02, -0.03, 0.01]), 1.0, np.zeros(2)), np.zeros((9, 3)))
    H, g = np.zeros((K + 6, K + 6)), np.zeros(K + 6)
    anchor.add(H, g, st, offsets)
    eps = 1e-6
    for k in list(range(3)) + [K + j for j in range(3)]:
        d = np.zeros(K + 6)
        d[k] = eps
        plus, minus = st.copy(), st.copy()
        if k < K:
            plus.c, minus.c = st.c + d[:K], st.c - d[:K]
        else:
            w = d[K:K + 3]
            plus.pose = Pose(st.pose.rotation @ rodrigues(w), 1.0, np.zeros(2))
            minus.pose = Pose(st.pose.rotation @ rodrigues(-w), 1.0, np.zeros(2))
        grad = (anchor.cost(plus) - anchor.cost(minus)) / (2 * eps)
        assert grad == pytest.approx(-2 * g[k], rel=2e-2, abs=1e-6)


def test_trust_scales_the_weight_down_on_a_noisy_photo(model, colour, small_synthesis):
    face, q, ids, start, small = small_synthesis(model, colour, 13)
    base = dict(small, image_from_start=True)
    plain = S.fit_synthesis(face.image, start, q, ids, model, S.SynthesisConfig(**base),
                            colour=colour)
    high = S.fit_synthesis(face.image, start, q, ids, model,
                           S.SynthesisConfig(**base, image_trust_sigma=1.0), colour=colour)
    assert high.image_weight == pytest.approx(plain.image_weight)       # trusted: unchanged
    low = S.fit_synthesis(face.image, start, q, ids, model,
                          S.SynthesisConfig(**base, image_trust_sigma=0.5 * plain.image_sigma),
                          colour=colour)
    assert low.image_weight < 0.5 * plain.image_weight
    assert low.cost <= low.cost_start
    # The weight acts in the fit: the shape comes out otherwise, and where trusted the same.
    assert not np.allclose(low.identity, plain.identity)
    assert np.array_equal(high.identity, plain.identity)


def test_the_nose_anchor_reach(model):
    """nose_anchor_cm sets which vertices the nose's anchor holds: a wider reach holds more."""
    rng = np.random.default_rng(5)
    c0 = np.zeros(model.n_identity)
    dc = rng.normal(0, 1, model.n_identity)
    costs = []
    for cm in (1.0, 2.5):
        anchor = Anchor(S.SynthesisConfig(nose_anchor_sd=0.1, nose_anchor_cm=cm), model,
                        np.eye(3), c0)
        st = S._State(dc, np.zeros(0), np.zeros(0), None, np.zeros((9, 3)))
        costs.append(anchor.cost(st))
    assert costs[0] > 0 and costs[1] > 0 and costs[0] != costs[1]


def test_the_jaw_region(model):
    """The jaw's region: the chin and the jaw line's vertices in it, the nose's tip and the
    forehead not; a wider reach holds more of the jaw line."""
    L = model.landmarks68
    a, b = model.regions.get("narrow_face", model.regions["face"])
    ids = np.arange(a, b)
    jaw = lower_face(model, ids, 1.5)
    assert lower_face(model, L[[8, 4, 12, 57]], 1.5).all()           # chin, jaw, lower lip
    assert not lower_face(model, L[[30, 27, 19, 24]], 1.5).any()      # nose, brows
    assert 0.1 < jaw.mean() < 0.4
    assert lower_face(model, ids, 2.5).sum() > jaw.sum()
    names = [n for n, _, _ in anchored_regions(S.SynthesisConfig(jaw_anchor_sd=0.1), model)]
    assert names == ["jaw"]


def test_the_regions_sum_and_the_nose_alone_unchanged(model):
    """The anchor's quadratic form is the sum of its regions'; with the nose alone it is the
    nose's form exactly (as before the jaw's region existed)."""
    c0 = np.zeros(model.n_identity)

    def form(ids, sd):
        B = model.identity[:, ids, :].astype(np.float64)
        B = B.reshape(len(B), -1).T
        return B.T @ B / (len(ids) * sd ** 2)
    a, b = model.regions.get("narrow_face", model.regions["face"])
    ids = np.arange(a, b)
    nose = Anchor(S.SynthesisConfig(nose_anchor_sd=0.05), model, np.eye(3), c0)
    assert np.array_equal(nose.regions, form(ids[near_nose(model, ids, 1.5)], 0.05))
    both = Anchor(S.SynthesisConfig(nose_anchor_sd=0.05, jaw_anchor_sd=0.1), model,
                  np.eye(3), c0)
    jaw = form(ids[lower_face(model, ids, 1.5)], 0.1)
    assert np.allclose(both.regions, nose.regions + jaw)
    assert not Anchor.wanted(S.SynthesisConfig(jaw_anchor_sd=0.0))
    assert Anchor.wanted(S.SynthesisConfig(jaw_anchor_sd=0.1))


def test_the_jaw_anchored(model, colour, small_synthesis):
    """On, the jaw's anchor holds the jaw region's shape near the start's and changes the fit;
    the total cost never rises."""
    start, free = _fit(model, colour, small_synthesis)
    c0 = np.zeros(model.n_identity)
    c0[:len(start.identity)] = start.identity
    a, b = model.regions.get("narrow_face", model.regions["face"])
    ids = np.arange(a, b)
    jaw = ids[lower_face(model, ids, 1.5)]

    def jaw_moved(fit):
        return np.sqrt((np.tensordot(fit.identity - c0, model.identity[:, jaw], 1) ** 2)
                       .sum(-1).mean())
    _, held = _fit(model, colour, small_synthesis, jaw_anchor_sd=0.005)
    assert jaw_moved(free) > 0.01
    assert jaw_moved(held) < 0.5 * jaw_moved(free)
    assert not np.allclose(held.identity, free.identity)
    assert held.cost <= held.cost_start
