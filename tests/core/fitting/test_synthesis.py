"""Analysis-by-synthesis (Eq. 25): the cost's analytic gradient, synthetic round trips, the
never-worse rule and the outline's dynamic correspondence."""

import numpy as np
import pytest

from core.errors import Cancelled, InvalidInput
from core.fitting import OBSERVABLE_EXPRESSIONS, LandmarkFit, LandmarkFitConfig, fit_landmarks
from core.fitting import synthesis as S
from core.fitting.outline import outline_vertices
from core.fitting.synthetic import similarity_error_mm, synthetic_face
from core.landmarks import points as lm
from core.model.camera import Pose
from core.texture.rendering import vertex_normals
from core.texture.shading import sh_basis, srgb_to_linear

SMALL = dict(samples=300, blur_cm=(0.2, 0.0), iterations=(3, 3), point_weights=(1.0, 0.5),
             appearance_iterations=2, image_weight=3000.0)


def _face(model, colour, seed, **kw):
    return synthetic_face(model, colour, np.random.default_rng(seed), **kw)


def _inner(model, face):
    inner = list(lm.POINTS)
    return face.points68[inner], model.landmarks68[inner]


def test_config_is_validated():
    with pytest.raises(InvalidInput, match="iterations"):
        S.SynthesisConfig(blur_cm=(0.3, 0.0), iterations=(3,), point_weights=(1.0, 0.5))
    with pytest.raises(InvalidInput, match="huber"):
        S.SynthesisConfig(huber=6.0, outlier=5.0)
    with pytest.raises(InvalidInput, match="samples"):
        S.SynthesisConfig(samples=10)
    with pytest.raises(InvalidInput, match="light_threshold"):
        S.SynthesisConfig(light_threshold=-0.1)
    with pytest.raises(InvalidInput, match="texture_light_whole"):
        S.SynthesisConfig(texture_light_whole=1)
    with pytest.raises(InvalidInput, match="occlusion"):
        S.SynthesisConfig(occlusion="on")
    with pytest.raises(InvalidInput, match="occlusion_shape"):
        S.SynthesisConfig(occlusion_shape="own")


@pytest.mark.parametrize("occlusion", ["off", "ambient", "transfer", "relative"])
def test_analytic_gradient_matches_finite_differences(model, colour, away_from_truth,
                                                      occlusion):
    face = _face(model, colour, 5)
    q, ids = _inner(model, face)
    names = list(model.expression_names)
    chosen = [names.index(n) for n in OBSERVABLE_EXPRESSIONS]
    cfg = S.SynthesisConfig(samples=200, occlusion=occlusion)
    problem = S._Problem(model, colour, q, ids, face.points68[:17], cfg, chosen, 640, 480,
                         face.pose.scale)
    st, level, fixed = away_from_truth(problem, face, len(chosen))
    blocks, prior = problem.terms(st, fixed, level)
    _, g = S._normal_equations(problem, st, blocks)
    gradient = -2.0 * g                            # g is minus half the cost's gradient
    o = problem.offsets
    check = [0, 7, 63, o[1], o[1] + 9, o[3], o[3] + 1, o[3] + 2, o[4], o[5], o[5] + 1, o[6],
             o[6] + 4, o[6] + 13, o[6] + 26]
    if problem.Kb:
        check += [o[2], o[2] + problem.Kb - 1]
    for k in check:
        eps = 1e-4 if k == o[4] else 1e-5
        d = np.zeros(o[-1])
        d[k] = eps
        up = problem.cost(S._step(problem, st, d), fixed, level)
        down = problem.cost(S._step(problem, st, -d), fixed, level)
        numeric = (up - down) / (2 * eps)
        assert numeric == pytest.approx(gradient[k], rel=2e-3, abs=1e-3 * np.abs(gradient).max()), k


def _relative_shading(lighting, normals):
    """(n,3) the shading of ``lighting`` at camera normals, over its median per channel."""
    shade = sh_basis(normals) @ lighting
    return shade / np.median(shade, 0)


def test_round_trip_recovers_pose_and_light(model, colour):
    """From the landmark fit to noisy points, the camera comes closer to the truth and the
    light is found: its shading of the face within a few percent of the true one's."""
    face = _face(model, colour, 11, point_noise=1.0)
    q, ids = _inner(model, face)
    p = face.pose
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    fit = S.fit_synthesis(face.image, start, q, ids, model, S.SynthesisConfig(), colour=colour)

    def angle(R):
        return np.degrees(np.arccos(np.clip((np.trace(R.T @ p.rotation) - 1) / 2, -1, 1)))

    assert angle(start.pose.rotation) > 1.8
    assert angle(fit.pose.rotation) < 1.5
    shift = np.linalg.norm(fit.pose.translation - p.translation)
    assert shift < 0.6 * np.linalg.norm(start.pose.translation - p.translation)
    skin = S.skin_vertices(model)
    normals = vertex_normals(face.vertices, model.triangles)[skin] @ p.rotation.T
    normals = normals[normals[:, 2] > 0.3]
    error = np.abs(_relative_shading(fit.lighting, normals)
                   - _relative_shading(face.lighting, normals))
    print(angle(start.pose.rotation), angle(fit.pose.rotation), shift, np.percentile(error, 90))
    assert np.percentile(error, 90) < 0.05
    assert fit.photometric_rms < 0.02


def test_the_fit_improves_on_the_landmark_fit(model, colour):
    face = _face(model, colour, 21)
    q, ids = _inner(model, face)
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    fit = S.fit_synthesis(face.image, start, q, ids, model, S.SynthesisConfig(**SMALL),
                          colour=colour)
    region = model.region_vertices("face")
    before = np.median(similarity_error_mm(model.shape(start.identity, start.expression),
                                           face.vertices, region))
    after = np.median(similarity_error_mm(model.shape(fit.identity, fit.expression),
                                          face.vertices, region))
    assert after < 0.9 * before
    assert fit.cost < fit.cost_start


def test_the_light_alone_keeps_the_shape_and_finds_the_light(model, colour):
    """shape=False: the identity, expression and camera are the landmark fit's exactly; the
    light's shading of the face is found (within a few percent of the true one's, as the
    whole fit finds it) and the cost does not rise."""
    face = _face(model, colour, 11, point_noise=1.0)
    q, ids = _inner(model, face)
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    fit = S.fit_synthesis(face.image, start, q, ids, model,
                          S.SynthesisConfig(shape=False, appearance_iterations=3), colour=colour)
    np.testing.assert_array_equal(fit.identity[:len(start.identity)], start.identity)
    assert not np.any(fit.identity[len(start.identity):])
    np.testing.assert_array_equal(fit.expression, start.expression)
    np.testing.assert_array_equal(fit.pose.rotation, start.pose.rotation)
    np.testing.assert_array_equal(fit.pose.translation, start.pose.translation)
    assert fit.iterations == 3 and fit.cost <= fit.cost_start
    skin = S.skin_vertices(model)
    normals = vertex_normals(face.vertices, model.triangles)[skin] @ face.pose.rotation.T
    normals = normals[normals[:, 2] > 0.3]
    error = np.abs(_relative_shading(fit.lighting, normals)
                   - _relative_shading(face.lighting, normals))
    assert np.percentile(error, 90) < 0.05
    with pytest.raises(InvalidInput, match="image term"):
        S.SynthesisConfig(shape=False, image=False)


def _independent_cost(model, colour, image, q, ids, fitted, config):
    """The total cost E of a state, measured by a fresh problem (not the fit's own)."""
    names = list(model.expression_names)
    chosen = [names.index(n) for n in OBSERVABLE_EXPRESSIONS]
    problem = S._Problem(model, colour, q, ids, None, config, chosen, image.shape[1],
                         image.shape[0], fitted[0].pose.scale)
    problem.e0 = fitted[0].e
    level = S._Level(srgb_to_linear(image / 255.0).astype(np.float32), np.zeros(2),
                     config.blur_cm[-1] * fitted[0].pose.scale)
    costs = []
    for st in fitted:
        fixed = problem.refresh(st, config.point_weights[-1])
        costs.append(problem.cost(st, fixed, level))
    return costs


@pytest.mark.parametrize("photo", ["face", "noise"])
def test_never_a_worse_total_cost(model, colour, photo):
    face = _face(model, colour, 31)
    q, ids = _inner(model, face)
    image = face.image
    if photo == "noise":                          # a photo the model cannot explain at all
        image = np.random.default_rng(0).integers(0, 256, image.shape).astype(np.uint8)
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    config = S.SynthesisConfig(**SMALL)
    fit = S.fit_synthesis(image, start, q, ids, model, config, colour=colour)
    assert fit.cost <= fit.cost_start
    names = list(model.expression_names)
    chosen = [names.index(n) for n in OBSERVABLE_EXPRESSIONS]
    c0 = np.zeros(model.n_identity)
    c0[:len(start.identity)] = start.identity
    # The reported cost is the total cost E of the returned state, measured afresh.
    begin = S._State(c0, start.expression[chosen], np.zeros(len(fit.colour)), start.pose,
                     np.zeros((9, 3)))
    end = S._State(fit.identity, fit.expression[chosen], fit.colour, fit.pose, fit.lighting)
    assert _independent_cost(model, colour, image, q, ids, [begin, end], config)[1] == \
        pytest.approx(fit.cost, rel=1e-6)


@pytest.mark.parametrize("shape", ["mean", "level"])
def test_never_a_worse_total_cost_with_the_occlusion(model, colour, shape):
    face = _face(model, colour, 31, occlusion=True)
    q, ids = _inner(model, face)
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    config = S.SynthesisConfig(**SMALL, occlusion="transfer", occlusion_shape=shape,
                               occlusion_directions=16)
    fit = S.fit_synthesis(face.image, start, q, ids, model, config, colour=colour)
    assert fit.cost <= fit.cost_start and fit.accepted > 0


def test_cancel_and_progress_every_iteration(model, colour):
    face = _face(model, colour, 41)
    q, ids = _inner(model, face)
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    seen = []
    S.fit_synthesis(face.image, start, q, ids, model, S.SynthesisConfig(**SMALL),
                    colour=colour, progress=lambda f, m: seen.append(f))
    assert len(seen) == 2 + 3 + 3 and seen[-1] == pytest.approx(1.0)
    calls = []
    with pytest.raises(Cancelled):
        S.fit_synthesis(face.image, start, q, ids, model, S.SynthesisConfig(**SMALL),
                        colour=colour, cancel=lambda: calls.append(1) or len(calls) > 2)


def test_outline_follows_the_occluding_contour(model):
    """Turned left and right, the outline points land on different vertices: the silhouette,
    not fixed places on the skin; and an outline given from the truth's contour is matched
    to vertices projecting within a pixel or two of it."""
    X = model.mean.astype(np.float64)
    normals = vertex_normals(X, model.triangles)
    chosen = {}
    for yaw in (-25.0, 25.0):
        from core.model.camera import rotation_from_euler
        pose = Pose(rotation_from_euler(0.0, yaw, 0.0), 20.0, np.array([320.0, 240.0]))
        fixed = pose.project(X[model.landmarks68[:17]])
        ids = outline_vertices(fixed, X, normals, pose, model)
        # On the contour: the normals are about perpendicular to the view.
        assert np.abs(normals[ids] @ pose.rotation[2]).max() < 0.3
        chosen[yaw] = ids
        again = outline_vertices(pose.project(X[ids]), X, normals, pose, model)
        assert np.abs(pose.project(X[again]) - pose.project(X[ids])).max() < 1e-6
    assert (chosen[-25.0] != chosen[25.0]).sum() >= 8


def test_the_light_from_above_and_the_front_is_found_on_a_render(model, colour):
    """relighting.AboveFrontLight on the light-only fit of a model face rendered under a
    light from above and the front (first order, per channel): its part along the head's
    up axis (relative to the ambient, the channels' mean) is found within 0.05, along its
    front axis within 0.1 (facing the camera that part is nearly the ambient); the
    threshold 0 here (the plain least squares); the left-right part is not its."""
    from core.fitting.synthetic import _DRAWN
    from core.texture.relighting import above_front_light
    from core.texture.rendering import render_lit
    from core.texture.shading import linear_to_srgb
    face = _face(model, colour, 11, point_noise=1.0)
    R0 = face.pose.rotation
    L = np.zeros((9, 3))
    L[0] = [0.8, 0.75, 0.7]
    L[1:4] = np.outer(R0 @ [0.0, 0.4, 0.25], L[0])             # head axes: up and front
    keep = np.zeros(model.n_vertices, bool)
    for name in _DRAWN:
        keep[model.region_vertices(name)] = True
    tri = model.triangles[keep[model.triangles].all(1)]
    h, w = face.image.shape[:2]
    linear, raster = render_lit(face.pose.transform(face.vertices), tri,
                                vertex_normals(face.vertices, tri) @ R0.T, face.albedo, L, w, h,
                                background=0.0)
    image = np.clip(linear_to_srgb(np.where(raster.mask[..., None], linear, 0.2)) * 255 + 0.5,
                    0, 255).astype(np.uint8)
    q, ids = _inner(model, face)
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    fit = S.fit_synthesis(image, start, q, ids, model,
                          S.SynthesisConfig(shape=False, appearance_iterations=3), colour=colour)
    X = model.shape(fit.identity, fit.expression)
    R = fit.pose.rotation
    normals = vertex_normals(X, model.triangles)[fit.samples] @ R.T
    light = above_front_light(fit, normals, image, fit.pose.project(X[fit.samples]), R,
                              0.0).completing(None)
    found = (light.coefficients[:, 1:] @ R / light.coefficients[:, :1]).mean(0)
    assert abs(found[1] - 0.4) < 0.05 and abs(found[2] - 0.25) < 0.1
    assert abs(found[0]) < 1e-9                                 # left-right: not its part


def test_a_face_rendered_with_occlusion_is_explained_better_with_it(model, colour):
    # The same face with and without the head's occlusion in its picture (the generator
    # draws nothing more for it); the light alone fitted at the true shape: with the
    # occlusion's transfer in the fit's shading the photometric residual is lower where
    # the head hides a tenth of the sky or more (elsewhere both are the picture's noise).
    from core.model.occlusion import load_occlusion
    plain = _face(model, colour, 4)
    face = _face(model, colour, 4, occlusion=True)
    assert np.array_equal(plain.vertices, face.vertices)
    assert (face.image.astype(int) - plain.image <= 6).all()       # darker, up to noise
    q, ids = _inner(model, face)
    start = LandmarkFit(face.identity, face.pose, 0.0, 0.0, 0, q, face.expression)
    rms = {}                                   # median residual norm: hidden, open
    for mode in ("off", "transfer"):
        cfg = S.SynthesisConfig(enabled=True, shape=False, samples=600, occlusion=mode,
                                appearance_iterations=3)
        fit = S.fit_synthesis(face.image, start, q, ids, model, cfg, colour=colour)
        hidden = load_occlusion(model).ambient[fit.samples] < 0.9
        assert hidden.sum() > 30
        norm = np.linalg.norm(fit.residuals, axis=1)
        rms[mode] = np.median(norm[hidden]), np.median(norm[~hidden])
    assert rms["transfer"][0] < 0.8 * rms["off"][0]
    assert rms["transfer"][1] < 1.05 * rms["off"][1]
