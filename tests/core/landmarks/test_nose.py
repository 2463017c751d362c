"""Nose-tip candidates from a conditional Gaussian (paper, Sec. 2.3 end)."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.landmarks.nose import NoseConfig, NoseModel, nose_candidates


def test_conditional_mean_follows_the_corners_and_candidates_lie_inside(rng):
    # Synthetic faces: nose = midpoint of the mouth corners minus 25 px in y, plus noise.
    corners = rng.normal(100, 10, (5000, 6, 2))
    nose = corners[:, 4:6].mean(1) - [0, 25] + rng.normal(0, 2, (5000, 2))
    joint = np.concatenate([corners.reshape(5000, -1), nose], 1)
    model = NoseModel(joint.mean(0), np.cov(joint, rowvar=False))
    c = corners[0]
    res = nose_candidates(c, model)
    np.testing.assert_allclose(res.mean, c[4:6].mean(0) - [0, 25], atol=0.3)
    np.testing.assert_allclose(res.cov, 4 * np.eye(2), atol=0.5)
    d = res.candidates - res.mean
    assert len(res.candidates) > 0
    assert (np.einsum("ni,ij,nj->n", d, np.linalg.inv(res.cov), d) <= 1.1 ** 2 + 1e-9).all()
    wide = nose_candidates(c, model, NoseConfig(threshold=3.0, grid=1.0))
    assert len(wide.candidates) > len(res.candidates)
    with pytest.raises(InvalidInput):
        nose_candidates(c[:5], model)


def test_candidates_of_a_hand_made_configuration_are_the_grid_inside_the_ellipse():
    # A joint Gaussian whose nose, given the corners, is N(m, diag(15^2, 10^2)).
    cov = np.eye(14) * 4.0
    cov[12, 12], cov[13, 13] = 225.0, 100.0
    model = NoseModel(np.r_[np.zeros(12), 100.0, 120.0], cov)
    res = nose_candidates(np.zeros((6, 2)), model)
    np.testing.assert_allclose(res.mean, [100, 120])
    # Counted here by brute force: grid points (3i, 3j) with (3i/15)^2 + (3j/10)^2 <= 1.1^2.
    i, j = np.meshgrid(np.arange(-10, 11), np.arange(-10, 11))
    expected = int(((3 * i / 15.0) ** 2 + (3 * j / 10.0) ** 2 <= 1.21).sum())
    assert len(res.candidates) == expected and 40 <= expected <= 150
    off = (res.candidates - res.mean) / 3.0
    np.testing.assert_allclose(off, np.round(off), atol=1e-9)          # a 3-px grid
    assert len(np.unique(res.candidates, axis=0)) == len(res.candidates)
    d = res.candidates - res.mean
    assert ((d[:, 0] / 15) ** 2 + (d[:, 1] / 10) ** 2 <= 1.21 + 1e-9).all()


def test_batched_fit_is_the_map_fit_of_core_fitting(model, rng):
    from core.fitting import LandmarkFitConfig, fit_landmarks
    from core.landmarks.nose import fit_five_batched
    from core.landmarks.points import FIT_NAMES
    from core.model.camera import Pose, rotation_from_euler
    ids = [model.landmark_vertices[n] for n in FIT_NAMES]
    pts = []
    for _ in range(4):
        X = model.shape(rng.normal(size=100))[ids]
        pose = Pose(rotation_from_euler(*rng.normal(0, [5, 15, 5])), 4.0, np.array([100, 105.0]))
        pts.append(pose.project(X) + rng.normal(0, 1, (5, 2)))
    c, R, s, t = fit_five_batched(np.array(pts), ids, model, eta=0.09, passes=12)
    for k in range(4):
        ref = fit_landmarks(pts[k], ids, model, LandmarkFitConfig(eta=0.09, passes=12,
                                                                   tolerance=1e-9))
        np.testing.assert_allclose(c[k], ref.identity, atol=1e-5)
        np.testing.assert_allclose(R[k], ref.pose.rotation, atol=1e-6)
        np.testing.assert_allclose(s[k], ref.pose.scale, rtol=1e-6)


def _render(model, cm, vertices, pose, albedo, lighting, size=200):
    """A (size, size, 3) uint8 sRGB picture of the head under SH light, grey around."""
    from core.texture.rendering import rasterize, vertex_normals
    from core.texture.shading import linear_to_srgb, shading
    names = model.material_names
    mat = model.face_material[model.triangle_face]
    tri = model.triangles[np.isin(mat, [names.index("M_Face"), names.index("M_BackHead")])]
    normals = vertex_normals(vertices, model.triangles) @ pose.rotation.T
    colour = albedo * shading(normals, lighting)
    r = rasterize(pose.transform(vertices), tri, size, size, cull_backfaces=True)
    img = np.full((size, size, 3), 0.2)
    m = r.mask
    img[m] = np.einsum("nk,nkc->nc", r.bary[m], colour[tri[r.triangle[m]]])
    return np.round(linear_to_srgb(img) * 255).astype(np.uint8)


def test_the_measure_picks_the_true_nose_of_a_face_rendered_from_the_colour_model(model, rng):
    from core.landmarks.nose import NoseChoiceConfig, choose_nose
    from core.landmarks.points import NAMES
    from core.model.camera import Pose, rotation_from_euler
    from core.model.colour import load_colour_model
    cm = load_colour_model()
    vertices = model.shape()                                  # the mean face
    pose = Pose(rotation_from_euler(3.0, 12.0, 2.0), 9.0, np.array([100.0, 100.0]))
    albedo = cm.head_albedo(model.n_vertices, rng.normal(0, 1, cm.n_modes))
    L = np.zeros((9, 3))
    L[0] = [1.0, 0.95, 0.9]
    L[1], L[2], L[3] = 0.15, 0.2, 0.3                         # from the front, above, beside
    image = _render(model, cm, vertices, pose, np.clip(albedo, 0, 1), L)
    points = pose.project(vertices[[model.landmark_vertices[n] for n in NAMES]])
    truth = points[6]
    g = np.arange(-4, 5) * 3.0
    grid = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    grid = grid[(grid ** 2).sum(1) <= 12.0 ** 2]
    candidates = truth + grid                                  # the truth is among them
    # The measure with the colour residual.  (The paper's ||c_shape||^2 + ||c_colour||^2
    # alone does not pick it here: a nose tip moved sideways or up is a turn of the head to
    # the five points, at almost no shape cost, and a misplaced nose's colours are fitted
    # with no larger coefficients, only worse.)
    choice = choose_nose(image, points[:6], truth + [6.0, -6.0], candidates,
                         NoseChoiceConfig(measure="residual"), model, cm)
    np.testing.assert_allclose(choice.position, truth, atol=1e-9)
    assert choice.chosen < len(candidates)                     # not the decoy added last
    assert len(choice.scores("paper")) == len(candidates) + 1
    bad = NoseChoiceConfig
    with pytest.raises(InvalidInput):
        bad(measure="nearest")
