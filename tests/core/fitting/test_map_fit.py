"""The MAP fit of Section 4: Eq. 22 against least squares, and synthetic round trips."""

import numpy as np
import pytest
from scipy.optimize import least_squares

from core.model.camera import Pose, rodrigues, rotation_from_euler
from core.fitting import LandmarkFitConfig, fit_landmarks, map_solve
from core.landmarks.points import FIT_NAMES


def test_map_solve_tends_to_least_squares(rng):
    Q = rng.standard_normal((40, 12))
    y = rng.standard_normal(40)
    ls = np.linalg.lstsq(Q, y, rcond=None)[0]
    assert np.allclose(map_solve(Q, y, 1e-12), ls, atol=1e-8)
    # Underdetermined: the limit is the minimum-norm solution.
    Q2 = rng.standard_normal((10, 30))
    y2 = rng.standard_normal(10)
    assert np.allclose(map_solve(Q2, y2, 1e-12), np.linalg.pinv(Q2) @ y2, atol=1e-6)
    # And it is the ridge solution for eta > 0.
    eta = 0.7
    ridge = np.linalg.solve(Q.T @ Q + eta * np.eye(12), Q.T @ y)
    assert np.allclose(map_solve(Q, y, eta), ridge)


def _synthetic(model, rng, K=100):
    c = rng.standard_normal(K)
    R = rotation_from_euler(*rng.uniform([-15, -30, -10], [15, 30, 10]))
    pose = Pose(R, rng.uniform(4, 12), rng.uniform(200, 400, 2))
    return c, pose, model.shape(c)


def test_fit_with_eta_to_zero_equals_nonlinear_least_squares(model, rng):
    """68 points, 30 modes: with eta -> 0 the MAP fit reaches the least-squares optimum
    that a general solver (scipy) finds for pose + coefficients."""
    K = 30
    c, pose, S = _synthetic(model, rng, K)
    idx = model.landmarks68
    q = pose.project(S[idx]) + rng.normal(0, 1.0, (68, 2))    # noisy: a real optimum
    fit = fit_landmarks(q, idx, model, LandmarkFitConfig(eta=1e-10, n_identity=K, passes=30))
    X0 = model.mean[idx].astype(float)
    B = model.identity[:K, idx].astype(float)

    def residual(p):
        P = Pose(rodrigues(p[:3]), p[3], p[4:6])
        return (P.project(X0 + np.tensordot(p[6:], B, 1)) - q).ravel()

    # The general solver starts frontal with the mean shape, as the MAP fit does.
    start = np.concatenate([[0, 0, 0], [pose.scale], pose.translation, np.zeros(K)])
    ref = least_squares(residual, start, method="lm", xtol=1e-12, ftol=1e-12)
    rms_ref = np.sqrt((ref.fun.reshape(-1, 2) ** 2).sum(1).mean())
    assert fit.residual_px == pytest.approx(rms_ref, rel=1e-4)
    assert np.allclose(model.shape(fit.identity)[idx], model.shape(ref.x[6:])[idx], atol=1e-3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_round_trip_68_points(model, seed):
    rng = np.random.default_rng(seed)
    c, pose, S = _synthetic(model, rng)
    idx = model.landmarks68
    q = pose.project(S[idx])
    fit = fit_landmarks(q, idx, model, LandmarkFitConfig(eta=1e-4))
    assert fit.residual_px < 0.5
    # How close the shape is on the face region, in mm (reported; must beat the mean face).
    face = model.region_vertices("narrow_face")
    err = np.linalg.norm(model.shape(fit.identity)[face] - S[face], axis=1).mean() * 10
    err_mean = np.linalg.norm(model.mean[face] - S[face], axis=1).mean() * 10
    print(f"seed {seed}: fitted shape {err:.2f} mm from the truth (mean face {err_mean:.2f} mm)")
    assert err < err_mean
    angle = np.degrees(np.arccos(np.clip((np.trace(fit.pose.rotation.T @ pose.rotation) - 1) / 2, -1, 1)))
    assert angle < 3.0


def test_five_points_fit(model, rng):
    c, pose, S = _synthetic(model, rng)
    ids = [model.landmark_vertices[n] for n in FIT_NAMES]
    q = pose.project(S[ids])
    fit = fit_landmarks(q, ids, model)
    assert fit.residual_px < 0.05 * pose.scale * 9          # under 5% of the eye distance
    assert np.isfinite(fit.mahalanobis) and fit.passes >= 2
    # The stronger the prior, the smaller ||c||.
    loose = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=1e-3))
    tight = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=10.0))
    assert tight.mahalanobis < loose.mahalanobis


def test_box_qp_matches_a_bounded_least_squares_solver(rng):
    """The expression weights' solver: min ||A x - b||^2 + 2 l.x over 0 <= x <= 1, against
    scipy's bounded solver on a problem with weights at both bounds and inside."""
    from scipy.optimize import minimize
    from core.fitting.map_fit import _box_qp
    A = rng.standard_normal((60, 12)) @ np.diag(np.linspace(0.2, 3.0, 12))
    b = A @ np.array([-1, 0, 0.3, 0.7, 1.5, 2, 0.5, 0.1, -0.4, 0.9, 0.2, 0.6]) + 0.1 * rng.standard_normal(60)
    lin = np.full(12, 0.5)
    x = _box_qp(A.T @ A, A.T @ b - lin, np.zeros(12))
    ref = minimize(lambda z: ((A @ z - b) ** 2).sum() / 2 + lin @ z, np.full(12, 0.5),
                   jac=lambda z: A.T @ (A @ z - b) + lin, bounds=[(0, 1)] * 12,
                   method="L-BFGS-B", options=dict(ftol=1e-15, gtol=1e-12, maxiter=10000)).x
    assert np.allclose(x, ref, atol=1e-5)
    assert (x == 0).any() and (x == 1).any() and ((x > 0) & (x < 1)).any()


def _inner_ids(model):
    from core.landmarks.points import POINTS
    return model.landmarks68[list(POINTS)]


def test_expression_round_trip(model, rng):
    """51 exact points of a smiling face with the jaw a little open: the fit finds the two
    shapes' weights and explains the points far better than the identity alone can."""
    from dataclasses import replace
    from core.fitting import OBSERVABLE_EXPRESSIONS
    c, pose, _ = _synthetic(model, rng)
    names = list(model.expression_names)
    e = np.zeros(len(names))
    e[names.index("mouthSmile_L")] = e[names.index("mouthSmile_R")] = 0.6
    e[names.index("jawOpen")] = 0.4
    ids = _inner_ids(model)
    q = pose.project(model.shape(c, e)[ids])
    base = LandmarkFitConfig(eta=0.01)
    plain = fit_landmarks(q, ids, model, base)
    fit = fit_landmarks(q, ids, model, replace(base, expressions=OBSERVABLE_EXPRESSIONS))
    assert np.allclose(plain.expression, 0)
    for name in ("mouthSmile_L", "mouthSmile_R", "jawOpen"):
        assert abs(fit.expression[names.index(name)] - e[names.index(name)]) < 0.15, name
    others = [i for i, n in enumerate(names) if e[i] == 0]
    assert fit.expression[others].sum() < 0.3
    assert fit.residual_px < 0.5 * plain.residual_px
    assert np.all((fit.expression >= 0) & (fit.expression <= 1))


def test_a_neutral_face_keeps_a_neutral_expression(model):
    """Noisy points (2.6 px per coordinate at 8.5 px/cm, the automatic points' scatter) of
    neutral faces: the sparse prior leaves nearly every weight at exactly 0."""
    from dataclasses import replace
    from core.fitting import OBSERVABLE_EXPRESSIONS
    ids = _inner_ids(model)
    cfg = LandmarkFitConfig(eta=0.36, expressions=OBSERVABLE_EXPRESSIONS)
    totals, zeros = [], []
    for seed in range(5):
        rng = np.random.default_rng(seed)
        c, _, S = _synthetic(model, rng)
        pose = Pose(rotation_from_euler(*rng.uniform([-10, -20, -5], [10, 20, 5])), 8.5,
                    np.array([100.0, 105.0]))
        q = pose.project(S[ids]) + rng.normal(0, 2.6, (len(ids), 2))
        fit = fit_landmarks(q, ids, model, cfg)
        totals.append(fit.expression.sum())
        zeros.append(np.mean(fit.expression[[model.expression_names.index(n)
                                              for n in OBSERVABLE_EXPRESSIONS]] == 0))
    print("summed weights", np.round(totals, 3), "share at 0", np.round(zeros, 2))
    assert np.mean(totals) < 0.3 and np.mean(zeros) > 0.8, (totals, zeros)


# -- the outline and each point's noise ---------------------------------------------------

def _true_outline(model, X, pose):
    """The 17 outline points of shape X (N,3) seen by pose: its occluding contour's vertices
    nearest the fixed outline vertices' projections (as the synthetic faces make them)."""
    from core.fitting.outline import outline_vertices
    from core.texture.rendering import vertex_normals
    normals = vertex_normals(X, model.triangles)
    ids = outline_vertices(pose.project(X[model.landmarks68[:17]]), X, normals, pose, model)
    return pose.project(X[ids])


def _wide_jaw(model, inner_ids, K=100):
    """Identity coefficients (K,) of a face whose jaw is wider or narrower than the mean's
    while its 51 inner points barely move: the identity direction of least inner-point motion
    (x, y) per sideways motion of the fixed outline vertices (a generalised eigenvector), at
    ||c|| = 2."""
    import scipy.linalg
    Bi = model.identity[:K, inner_ids, :2].reshape(K, -1).astype(np.float64)
    Bj = model.identity[:K, model.landmarks68[:17], :1].reshape(K, -1).astype(np.float64)
    _, vectors = scipy.linalg.eigh(Bi @ Bi.T + 1e-6 * np.eye(K), Bj @ Bj.T + 1e-6 * np.eye(K))
    c = vectors[:, 0]
    return 2.0 * c / np.linalg.norm(c)


def test_equal_point_variances_give_exactly_todays_fit(model, rng):
    """Per-point variances all 1, and an outline given to a fit whose outline is off, change
    nothing: bit for bit the paper's fit (with the expressions)."""
    from dataclasses import replace
    from core.fitting import OBSERVABLE_EXPRESSIONS
    c, pose, S = _synthetic(model, rng)
    ids = _inner_ids(model)
    q = pose.project(S[ids]) + rng.normal(0, 1.0, (len(ids), 2))
    base = LandmarkFitConfig(eta=0.36, expressions=OBSERVABLE_EXPRESSIONS)
    plain = fit_landmarks(q, ids, model, base)
    ones = fit_landmarks(q, ids, model, replace(base, point_variance=(1.0,) * len(ids)),
                         outline=_true_outline(model, S, pose))
    assert np.array_equal(plain.identity, ones.identity)
    assert np.array_equal(plain.expression, ones.expression)
    assert np.array_equal(plain.pose.rotation, ones.pose.rotation)
    assert plain.passes == ones.passes and ones.outline is None


def test_a_point_of_large_variance_is_followed_less(model, rng):
    """One point displaced by 15 px: the fit follows it less when its variance is large."""
    from dataclasses import replace
    c, pose, S = _synthetic(model, rng)
    ids = _inner_ids(model)
    q = pose.project(S[ids])
    q[10] += [15.0, 0.0]
    base = LandmarkFitConfig(eta=0.01)
    v = np.ones(len(ids))
    v[10] = 25.0
    equal = fit_landmarks(q, ids, model, base)
    loose = fit_landmarks(q, ids, model, replace(base, point_variance=tuple(v)))
    assert (np.linalg.norm(loose.projected[10] - q[10])
            > np.linalg.norm(equal.projected[10] - q[10]) + 3.0)


@pytest.mark.parametrize("yaw", [0.0, 30.0])
def test_the_outline_pulls_the_width_the_inner_points_cannot(model, yaw):
    """A face whose jaw differs from the mean's while its inner points hardly do, turned by
    ``yaw``: the inner points alone leave the jaw near the mean's; with the outline matched
    to the occluding contour each pass, the fitted contour lands on the true projected
    contour and the jaw's shape comes closer to the truth than without it."""
    from dataclasses import replace
    ids = _inner_ids(model)
    c = _wide_jaw(model, ids)
    S = model.shape(c).astype(np.float64)
    pose = Pose(rotation_from_euler(5.0, yaw, 3.0), 9.0, np.array([320.0, 240.0]))
    q = pose.project(S[ids])
    outline = _true_outline(model, S, pose)
    base = LandmarkFitConfig(eta=0.09)
    inner = fit_landmarks(q, ids, model, base)
    fit = fit_landmarks(q, ids, model, replace(base, outline="dynamic"), outline=outline)
    X = model.shape(fit.identity).astype(np.float64)
    fitted_contour = fit.pose.project(X[fit.outline])
    contour_px = np.linalg.norm(fitted_contour - outline, axis=1).mean()
    inner_contour = _true_outline(model, model.shape(inner.identity).astype(np.float64),
                                  inner.pose)
    inner_px = np.linalg.norm(inner_contour - outline, axis=1).mean()
    from core.fitting.outline import outline_candidates
    jaw = np.unique(np.concatenate(outline_candidates(model)))      # the jaw's stretches
    err = lambda cc: np.linalg.norm(model.shape(cc).astype(np.float64)[jaw] - S[jaw],
                                    axis=1).mean()
    width = lambda p: np.linalg.norm(p[14] - p[2]) - np.linalg.norm(outline[14] - outline[2])
    print(f"yaw {yaw}: contour {contour_px:.2f} px with the outline, {inner_px:.2f} without; "
          f"jaw {err(fit.identity):.3f} / {err(inner.identity):.3f} cm; width error "
          f"{width(fitted_contour):+.1f} / {width(inner_contour):+.1f} px")
    assert contour_px < 0.5 and contour_px < 0.3 * inner_px and fit.outline_px < 0.5
    assert err(fit.identity) < 0.7 * err(inner.identity)
    assert abs(width(fitted_contour)) < 0.5 * abs(width(inner_contour))


def test_fixed_outline_uses_the_models_outline_vertices(model, rng):
    from dataclasses import replace
    c, pose, S = _synthetic(model, rng)
    ids = _inner_ids(model)
    q = pose.project(S[ids])
    outline = pose.project(S[model.landmarks68[:17]])
    fit = fit_landmarks(q, ids, model, replace(LandmarkFitConfig(eta=1e-3), outline="fixed"),
                        outline=outline)
    assert np.array_equal(fit.outline, model.landmarks68[:17])
    assert fit.outline_px < 0.5


def test_outline_and_variance_settings_are_checked(model):
    from core.errors import InvalidInput
    with pytest.raises(InvalidInput, match="outline is one of"):
        LandmarkFitConfig(outline="silhouette")
    with pytest.raises(InvalidInput, match="relative variances"):
        LandmarkFitConfig(point_variance=(1.0, 0.0))
    with pytest.raises(InvalidInput, match="one entry per outline point"):
        LandmarkFitConfig(outline_variance=(1.0,) * 5)
    ids = _inner_ids(model)
    with pytest.raises(InvalidInput, match="entries for 51 points"):
        fit_landmarks(np.zeros((51, 2)), ids, model, LandmarkFitConfig(point_variance=(1.0,) * 5))
    with pytest.raises(InvalidInput, match="17 jaw-line points"):
        fit_landmarks(np.zeros((51, 2)), ids, model, LandmarkFitConfig(outline="dynamic"),
                      outline=np.zeros((16, 2)))


def test_huber_outline_lets_a_far_point_pull_less(model):
    """Three outline points put 5 cm off the face (as a descent may on a turned face's far
    side): with Huber's norm the other points' contour stays nearer the truth, and the far
    points are followed less."""
    from dataclasses import replace
    ids = _inner_ids(model)
    S = model.shape(_wide_jaw(model, ids)).astype(np.float64)
    pose = Pose(rotation_from_euler(0.0, 20.0, 0.0), 9.0, np.array([320.0, 240.0]))
    q = pose.project(S[ids])
    truth = _true_outline(model, S, pose)
    outline = truth.copy()
    outline[13:16, 0] += 5.0 * 9.0
    base = LandmarkFitConfig(eta=0.09, outline="dynamic")
    others, far = [], []
    for cfg in (base, replace(base, outline_huber=0.3)):
        fit = fit_landmarks(q, ids, model, cfg, outline=outline)
        d = np.linalg.norm(fit.pose.project(model.shape(fit.identity).astype(np.float64)
                                            [fit.outline]) - truth, axis=1)
        others.append(np.r_[d[:13], d[16:]].mean())
        far.append(d[13:16].mean())
    print("contour error at the other points, plain / Huber:", np.round(others, 2),
          "at the far ones:", np.round(far, 2))
    assert others[1] < 0.8 * others[0] and far[1] < far[0]


def test_the_measured_variances_are_shipped():
    from core.fitting.map_fit import measured_variance
    inner, outline = measured_variance()
    assert len(inner) == 51 and len(outline) == 17
    assert np.mean(inner) == pytest.approx(1.0, abs=1e-3)
    assert all(v > 0 for v in inner + outline)
    LandmarkFitConfig(point_variance=inner, outline_variance=outline)   # a valid config


# -- the outline's rule, its camera and its cost (issue 15, session 14) -------------------

def _outline_case(model, seed):
    """A synthetic face turned up to 30 degrees, its 51 inner points with 1.5 px of noise and
    its outline on the true contour with 4 px of noise and a 1 cm push outwards on the
    subject's left jaw (points 10-14: a detector's miss); (q, ids, outline)."""
    rng = np.random.default_rng(seed)
    c, pose, S = _synthetic(model, rng)
    ids = _inner_ids(model)
    q = pose.project(S[ids]) + rng.normal(0, 1.5, (len(ids), 2))
    outline = _true_outline(model, S.astype(np.float64), pose) + rng.normal(0, 4.0, (17, 2))
    centre = outline.mean(0)
    push = outline[10:15] - centre
    outline[10:15] += pose.scale * push / np.linalg.norm(push, axis=1, keepdims=True)
    return q, ids, outline


def _demo_case(model):
    """make demo's photo's annotated points (smoke eos_lfpw image_0010.pts): (q, ids, outline)."""
    from conftest import SMOKE
    from core.landmarks.points import POINTS, read_pts
    p68 = np.asarray(read_pts(SMOKE / "eos_lfpw" / "image_0010.pts"), np.float64)[:, :2]
    return p68[list(POINTS)], _inner_ids(model), p68[:17]


@pytest.mark.parametrize("match", ["contour", "edge"])
@pytest.mark.parametrize("camera", [True, False])
def test_the_outline_fit_never_raises_its_own_cost(model, match, camera):
    """fit_cost (the outline's rule re-matched at the state) of the outline fit is never
    above the converged 51-point fit's, its start, on synthetic faces and on make demo's
    photo (where the contour rule matched from the second pass on, with the camera from the
    inner points, ended at 8.07 against the 51-point fit's 7.71)."""
    from dataclasses import replace
    from core.fitting import OBSERVABLE_EXPRESSIONS
    from core.fitting.map_fit import fit_cost
    base = LandmarkFitConfig(eta=0.36, expressions=OBSERVABLE_EXPRESSIONS)
    cfg = replace(base, outline="dynamic", outline_match=match, outline_pose=camera)
    for case in [_outline_case(model, seed) for seed in range(3)] + [_demo_case(model)]:
        q, ids, outline = case
        fit = fit_landmarks(q, ids, model, cfg, outline=outline)
        inner = fit_landmarks(q, ids, model, base)
        assert (fit_cost(fit, q, ids, model, cfg, outline)
                <= fit_cost(inner, q, ids, model, cfg, outline) + 1e-9)


def test_fit_cost_is_what_the_fit_minimises(model, rng):
    """Without the outline the converged fit's cost is a minimum: moving the identity or the
    camera a little raises it."""
    from dataclasses import replace
    from core.fitting.map_fit import fit_cost
    c, pose, S = _synthetic(model, rng)
    ids = _inner_ids(model)
    q = pose.project(S[ids]) + rng.normal(0, 1.5, (len(ids), 2))
    cfg = LandmarkFitConfig(eta=0.36, passes=30)
    fit = fit_landmarks(q, ids, model, cfg)
    own = fit_cost(fit, q, ids, model, cfg)
    for k in range(3):
        d = np.zeros_like(fit.identity)
        d[k] = 0.05
        assert fit_cost(replace(fit, identity=fit.identity + d), q, ids, model, cfg) > own
    moved = Pose(fit.pose.rotation, fit.pose.scale, fit.pose.translation + [1.0, 0.0])
    assert fit_cost(replace(fit, pose=moved), q, ids, model, cfg) > own


def test_the_camera_can_be_the_inner_points_alone(model):
    """The whole outline pushed 3 cm sideways: with ``outline_pose`` (the default) the camera
    follows it part way; without, the camera stays where the inner points put it, and the
    fitted inner points stay nearer their own."""
    from dataclasses import replace
    q, ids, outline = _outline_case(model, 0)
    base = LandmarkFitConfig(eta=0.36, outline="dynamic", outline_match="edge")
    inner = fit_landmarks(q, ids, model, replace(base, outline="off"))
    pushed = outline + [3.0 * inner.pose.scale, 0.0]
    moves = fit_landmarks(q, ids, model, base, outline=pushed)
    stays = fit_landmarks(q, ids, model, replace(base, outline_pose=False), outline=pushed)
    shift = lambda f: abs(f.pose.translation[0] - inner.pose.translation[0]) / inner.pose.scale
    print(f"camera shift cm: outline moves it {shift(moves):.2f}, inner points alone "
          f"{shift(stays):.2f}; inner px {moves.residual_px:.2f} / {stays.residual_px:.2f}")
    assert shift(moves) > 0.3 and shift(stays) < 0.5 * shift(moves)
    assert stays.residual_px < moves.residual_px


def test_the_new_outline_settings_are_checked():
    from core.errors import InvalidInput
    with pytest.raises(InvalidInput, match="outline_match is one of"):
        LandmarkFitConfig(outline_match="nearest")
    with pytest.raises(InvalidInput, match="outline_pose is True or False"):
        LandmarkFitConfig(outline_pose=1)
    with pytest.raises(InvalidInput, match="outline_beneath"):
        LandmarkFitConfig(outline_beneath=-1.0)
