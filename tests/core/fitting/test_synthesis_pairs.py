"""The gradient-domain image term (``core.fitting.synthesis_pairs``, image_term "ratio"): its
analytic Jacobian against finite differences, its minimum at the true shape of a model face
rendered with light, its indifference to a per-channel gain, and the never-worse rule."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks
from core.fitting import synthesis as S
from core.fitting.synthesis_pairs import ratio_pairs
from core.fitting.synthetic import synthetic_face
from core.landmarks import points as lm
from core.texture.shading import srgb_to_linear

RATIO = dict(image_term="ratio", samples=400)


def _setup(model, colour, seed, config, **kw):
    face = synthetic_face(model, colour, np.random.default_rng(seed), **kw)
    inner = list(lm.POINTS)
    q, ids = face.points68[inner], model.landmarks68[inner]
    names = list(model.expression_names)
    chosen = [names.index(n) for n in OBSERVABLE_EXPRESSIONS]
    h, w = face.image.shape[:2]
    problem = S._Problem(model, colour, q, ids, None, config, chosen, w, h, face.pose.scale)
    return face, q, ids, chosen, problem


def _true_state(model, face, problem, chosen):
    c = np.zeros(problem.K)
    c[:len(face.identity)] = face.identity
    b = np.zeros(problem.Kb)
    if face.colour is not None and len(face.colour):
        b[:] = face.colour[:problem.Kb]
    return S._State(c, face.expression[chosen].copy(), b, face.pose, face.lighting.copy())


def test_config_is_validated():
    with pytest.raises(InvalidInput, match="image_term"):
        S.SynthesisConfig(image_term="edges")
    with pytest.raises(InvalidInput, match="pair_cm"):
        S.SynthesisConfig(pair_cm=(1.0, 0.5))
    with pytest.raises(InvalidInput, match="ratio_sigma"):
        S.SynthesisConfig(ratio_sigma=0.0)
    with pytest.raises(InvalidInput, match="shape_modes"):
        S.SynthesisConfig(shape_modes=-1)
    with pytest.raises(InvalidInput, match="ratio_lips_cm"):
        S.SynthesisConfig(ratio_lips_cm=-1.0)
    with pytest.raises(InvalidInput, match="ratio_weight"):
        S.SynthesisConfig(ratio_weight=0.0)


def test_ratio_weight_scales_the_term_alone(model, colour):
    """ratio_weight multiplies the ratio term's cost and weights; the points' block and the
    prior are the same."""
    face, q, ids, chosen, problem = _setup(model, colour, 5, S.SynthesisConfig(**RATIO))
    heavy = S._Problem(model, colour, q, ids, None, S.SynthesisConfig(ratio_weight=2.5,
                                                                      **RATIO),
                       chosen, face.image.shape[1], face.image.shape[0], face.pose.scale)
    truth = _true_state(model, face, problem, chosen)
    level = S._Level(srgb_to_linear(face.image / 255.0).astype(np.float32), np.zeros(2), 0.0)
    (p1, r1), (p2, r2) = [pr.terms(truth, pr.refresh(truth, 1.0), level, jacobian=False)
                          for pr in (problem, heavy)]
    assert r1 == r2 and p1[-1][3] > 0
    np.testing.assert_allclose(p2[0][1], p1[0][1])
    assert p2[-1][3] == pytest.approx(2.5 * p1[-1][3])
    np.testing.assert_allclose(p2[-1][1], 2.5 * p1[-1][1])


def test_pairs_lie_in_their_distance_band_once_each():
    X = np.random.default_rng(0).uniform(0, 5, (300, 3))
    from core.fitting.synthesis_pairs import _pairs
    pairs = _pairs(X, (0.5, 1.0), 3, np.zeros(len(X), bool))
    d = np.linalg.norm(X[pairs[:, 0]] - X[pairs[:, 1]], axis=1)
    assert len(pairs) > 100 and d.min() >= 0.5 and d.max() <= 1.0
    assert (pairs[:, 0] < pairs[:, 1]).all() and len(np.unique(pairs, axis=0)) == len(pairs)


@pytest.mark.parametrize("relative", [False, True])
def test_analytic_jacobian_matches_finite_differences(model, colour, relative, away_from_truth):
    # (relative: no outlier cut, whose kink a pair's residual lies on within the finite
    # differences' step for the rotation here)
    cfg = S.SynthesisConfig(ratio_relative_eps=relative, outlier=1e3 if relative else 5.0,
                            **RATIO)
    face, q, ids, chosen, problem = _setup(model, colour, 5, cfg)
    st, level, fixed = away_from_truth(problem, face, len(chosen))
    blocks, prior = problem.terms(st, fixed, level)
    assert len(blocks) == 2 and len(fixed["ratio_pairs"]) > 300
    _, g = S._normal_equations(problem, st, blocks)
    gradient = -2.0 * g                            # g is minus half the cost's gradient
    o = problem.offsets
    check = [0, 7, 63, o[1], o[1] + 9, o[3], o[3] + 1, o[3] + 2, o[4], o[5], o[5] + 1, o[6],
             o[6] + 4, o[6] + 13, o[6] + 26]
    if problem.Kb:
        check += [o[2], o[2] + problem.Kb - 1]
    image_only = blocks[1]
    for k in check:
        eps = 1e-4 if k == o[4] else 1e-5
        d = np.zeros(o[-1])
        d[k] = eps
        up = problem.cost(S._step(problem, st, d), fixed, level)
        down = problem.cost(S._step(problem, st, -d), fixed, level)
        numeric = (up - down) / (2 * eps)
        assert numeric == pytest.approx(gradient[k], rel=2e-3,
                                        abs=1e-3 * np.abs(gradient).max()), k
    # The image term itself pulls (not only the points and priors).
    Jm, r, w = image_only[2], image_only[0], image_only[1]
    assert np.abs(Jm.T @ (w * r))[:o[2]].max() > 0.1 * np.abs(gradient[:o[2]]).max()


def test_minimum_at_the_true_shape_and_a_gain_cancels(model, colour):
    """A model face rendered with light: the term is least at the true shape (every identity
    direction tried, both ways, raises it), and a per-channel gain on the photo changes
    nothing (the log differences cancel it; up to the small offset EPS)."""
    cfg = S.SynthesisConfig(**RATIO)
    face, q, ids, chosen, problem = _setup(model, colour, 7, cfg, noise=0.5)
    truth = _true_state(model, face, problem, chosen)
    image = srgb_to_linear(face.image / 255.0).astype(np.float32)
    level = S._Level(image, np.zeros(2), 0.0)
    fixed = problem.refresh(truth, 1.0)

    def ratio_cost(st, lev):
        blocks, _ = problem.terms(st, fixed, lev, jacobian=False)
        return blocks[-1][3]

    at_truth = ratio_cost(truth, level)
    rng = np.random.default_rng(3)
    for _ in range(6):
        direction = rng.normal(0, 1, problem.K)
        direction *= 1.5 / np.linalg.norm(direction)
        for sign in (1, -1):
            moved = truth.copy()
            moved.c = truth.c + sign * direction
            assert ratio_cost(moved, level) > at_truth
    gained = S._Level(image * np.array([1.3, 0.8, 1.1], np.float32), np.zeros(2), 0.0)
    assert ratio_cost(truth, gained) == pytest.approx(at_truth, rel=0.1)
    colour_cost = S._Problem.terms(problem, truth, fixed, gained, False, "colour")[0][-1][3]
    assert colour_cost > 10 * S._Problem.terms(problem, truth, fixed, level, False,
                                               "colour")[0][-1][3]


def test_held_parts_stay_the_start_s(model, colour):
    """shape_modes, shape_expressions and ratio_appearance hold what they say: the identity
    past the first modes, the expression weights, the colour coefficients and the light
    (after the appearance iterations) stay where they start, while the rest moves."""
    cfg = S.SynthesisConfig(samples=300, blur_cm=(0.2, 0.0), iterations=(2, 2),
                            image_term="ratio", shape_modes=5, shape_expressions=False,
                            ratio_appearance=False, appearance_iterations=0,
                            ratio_from_start=True)
    face, q, ids, chosen, _ = _setup(model, colour, 13, cfg)
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    fit = S.fit_synthesis(face.image, start, q, ids, model, cfg, colour=colour)
    assert fit.accepted > 0
    np.testing.assert_array_equal(fit.identity[5:len(start.identity)], start.identity[5:])
    assert np.abs(fit.identity[:5] - start.identity[:5]).max() > 1e-3
    np.testing.assert_array_equal(fit.expression, start.expression)
    assert not np.any(fit.colour)


@pytest.mark.parametrize("photo", ["face", "noise"])
def test_never_a_worse_total_cost(model, colour, photo):
    cfg = S.SynthesisConfig(samples=300, blur_cm=(0.2, 0.0), iterations=(3, 3),
                            image_term="ratio", ratio_from_start=True)
    face, q, ids, chosen, _ = _setup(model, colour, 31, cfg)
    image = face.image
    if photo == "noise":                          # a photo the model cannot explain at all
        image = np.random.default_rng(0).integers(0, 256, image.shape).astype(np.uint8)
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    fit = S.fit_synthesis(image, start, q, ids, model, cfg, colour=colour)
    assert fit.cost <= fit.cost_start
    if photo == "face":
        assert fit.cost < fit.cost_start and fit.accepted > 0


def test_relative_eps_makes_a_light_gain_exactly_blind(model, colour):
    """With ratio_relative_eps a per-channel gain on the light leaves the ratio term's cost
    as it was (a fixed EPS does not: its dark channels' log differences change)."""
    costs = {}
    for relative in (False, True):
        cfg = S.SynthesisConfig(ratio_relative_eps=relative, **RATIO)
        face, q, ids, chosen, problem = _setup(model, colour, 7, cfg, noise=0.5)
        truth = _true_state(model, face, problem, chosen)
        level = S._Level(srgb_to_linear(face.image / 255.0).astype(np.float32), np.zeros(2),
                         0.0)
        fixed = problem.refresh(truth, 1.0)
        gained = truth.copy()
        gained.L = truth.L * np.array([0.3, 1.0, 2.5])[None, :]
        costs[relative] = [problem.terms(st, fixed, level, jacobian=False)[0][-1][3]
                           for st in (truth, gained)]
    assert costs[True][1] == pytest.approx(costs[True][0], rel=1e-9)
    assert abs(costs[False][1] - costs[False][0]) > 1e-3 * costs[False][0]


def test_the_light_is_put_back_at_the_photo_s_level(model, colour):
    """The ratio iterations leave the light's per-channel level free; the fit's last step
    scales it back to the photo's (a model face lit by the true light: a light off by a
    gain of 0.5 / 1 / 2 comes back to it), and with ratio_relative_eps that costs nothing."""
    cfg = S.SynthesisConfig(ratio_relative_eps=True, **RATIO)
    face, q, ids, chosen, problem = _setup(model, colour, 7, cfg, noise=0.5)
    truth = _true_state(model, face, problem, chosen)
    level = S._Level(srgb_to_linear(face.image / 255.0).astype(np.float32), np.zeros(2), 0.0)
    fixed = problem.refresh(truth, 1.0)
    off = truth.copy()
    off.L = truth.L * np.array([0.5, 1.0, 2.0])[None, :]
    cost = problem.cost(off, fixed, level)
    back, back_cost = S._photo_gains(problem, off, fixed, level, cost)
    np.testing.assert_allclose(back.L, truth.L, rtol=0.05, atol=0.05 * np.abs(truth.L).max())
    assert back_cost == pytest.approx(cost, rel=1e-9)
