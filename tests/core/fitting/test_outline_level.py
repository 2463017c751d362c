"""The "level" outline rule (``core.fitting.outline.level_vertices``,
``LandmarkFitConfig(outline_match="level")``): each point on the occluding-contour vertex of
its stretch at its fixed vertex's level along the jaw, on the model's mesh and hand-made
poses."""

from dataclasses import replace

import numpy as np
import pytest

from core.fitting import LandmarkFitConfig, fit_landmarks
from core.fitting.map_fit import fit_cost
from core.fitting.outline import (OUTLINE, ContourPatch, fixed_vertices, level_vertices,
                                  outline_candidates, outline_vertices)
from core.model.camera import Pose, rotation_from_euler
from core.texture.rendering import vertex_normals


def _level_and_out(model, X, pose, j):
    """For outline point j: (the unit jaw direction t, the outward normal n) in the image, as
    ``level_vertices`` documents them, and the fixed vertices' projections (17,2)."""
    P = pose.project(X[fixed_vertices(model)])
    t = P[min(j + 1, 16)] - P[max(j - 1, 0)]
    t /= np.linalg.norm(t)
    n = np.array([-t[1], t[0]])
    return t, (n if n @ (P[j] - P.mean(0)) > 0 else -n), P


@pytest.mark.parametrize("yaw, far", [(35.0, range(10, 17)), (-30.0, range(0, 7))])
def test_the_far_side_lies_on_the_contour_at_the_fixed_vertex_level(model, yaw, far):
    """The mean face turned: each far point's vertex is on the contour (|cos| < 0.3), within
    0.5 cm of its fixed vertex's level along the jaw, and the outermost of its stretch's
    contour vertices there; the photo's points play no part."""
    X = model.mean.astype(np.float64)
    N = vertex_normals(X, model.triangles)
    pose = Pose(rotation_from_euler(5.0, yaw, 0.0), 10.0, np.array([320.0, 240.0]))
    got = level_vertices(X, N, pose, model)
    facing = N @ pose.rotation[2]
    fixed = fixed_vertices(model)
    moved = 0
    for j in far:
        assert abs(facing[got[j]]) < 0.3
        t, n, P = _level_and_out(model, X, pose, j)
        d = pose.project(X[[got[j]]])[0] - P[j]
        assert abs(d @ t) / pose.scale <= 0.5
        cand = outline_candidates(model)[j]
        cand = cand[np.abs(facing[cand]) < 0.3]
        dc = pose.project(X[cand]) - P[j]
        strip = np.abs(dc @ t) / pose.scale <= 0.5
        assert d @ n >= (dc[strip] @ n).max() - 1e-9            # the outermost there
        moved += got[j] != fixed[j]
    assert moved >= 5
    rng = np.random.default_rng(0)
    for points in (rng.normal(320, 50, (17, 2)), np.zeros((17, 2))):
        assert np.array_equal(outline_vertices(points, X, N, pose, model, mode="level"), got)


def test_the_patch_matches_the_far_side_at_level_the_rest_fixed(model):
    """``ContourPatch(mode="level", far=20)`` on a shape: the far half equals
    ``level_vertices`` on the whole mesh, every other point its fixed vertex; at 45 degrees'
    threshold all fixed."""
    rng = np.random.default_rng(1)
    c = rng.normal(0, 0.7, 5)
    X = model.shape(np.r_[c, np.zeros(model.n_identity - 5)]).astype(np.float64)
    pose = Pose(rotation_from_euler(-3.0, 33.0, 1.0), 9.0, np.array([300.0, 250.0]))
    want = level_vertices(X, vertex_normals(X, model.triangles), pose, model)
    patch = ContourPatch(model, 5, [], mode="level", far=20.0)
    got = patch.match(np.zeros((17, 2)), c, np.zeros(0), pose)
    far, near = list(range(10, 17)), list(range(10))
    assert np.array_equal(got[far], want[far])
    assert np.array_equal(got[near], fixed_vertices(model)[near])
    assert (got[far] != fixed_vertices(model)[far]).sum() >= 4
    assert np.array_equal(ContourPatch(model, 5, [], mode="level", far=45.0).match(
        np.zeros((17, 2)), c, np.zeros(0), pose), fixed_vertices(model))


def _face(model, yaw):
    """A random face turned by yaw: its inner points (noisy), their vertex ids, and an
    outline on its occluding contour (each fixed vertex's level vertex, projected)."""
    from core.landmarks.points import POINTS
    rng = np.random.default_rng(3)
    S = model.shape(rng.normal(0, 0.7, model.n_identity)).astype(np.float64)
    pose = Pose(rotation_from_euler(4.0, yaw, 2.0), 9.0, np.array([320.0, 240.0]))
    ids = model.landmarks68[list(POINTS)]
    q = pose.project(S[ids]) + rng.normal(0, 0.5, (len(ids), 2))
    level = level_vertices(S, vertex_normals(S, model.triangles), pose, model)
    return q, ids, pose.project(S[level])


def test_under_the_threshold_the_level_fit_is_the_fixed_fit_exactly(model):
    q, ids, outline = _face(model, 10.0)
    fixed = LandmarkFitConfig(eta=0.36, outline="fixed", outline_variance=(8.0,) * 17)
    a = fit_landmarks(q, ids, model, fixed, outline=outline)
    b = fit_landmarks(q, ids, model, replace(fixed, outline_far=20.0, outline_match="level"),
                      outline=outline)
    assert np.array_equal(a.identity, b.identity)
    assert np.array_equal(a.pose.rotation, b.pose.rotation)
    assert np.array_equal(a.pose.translation, b.pose.translation)
    assert a.passes == b.passes and np.array_equal(a.outline, b.outline)
    assert np.array_equal(b.outline, model.landmarks68[:17])


def test_a_turned_face_fits_its_far_side_at_level(model):
    """Turned 35 degrees, the outline on the face's contour at the fixed vertices' levels:
    with ``outline_far`` and the level rule the far side ends on its level vertices of the
    fitted state (nearer their points than the fixed fit's), the chin and near side fixed;
    the fit's cost is not above the fixed fit's under the same rule."""
    q, ids, outline = _face(model, 35.0)
    fixed = LandmarkFitConfig(eta=0.36, outline="fixed", outline_variance=(8.0,) * 17)
    config = replace(fixed, outline_far=20.0, outline_match="level")
    a = fit_landmarks(q, ids, model, fixed, outline=outline)
    b = fit_landmarks(q, ids, model, config, outline=outline)
    far, near = list(range(10, 17)), list(range(10))
    assert np.array_equal(b.outline[near], model.landmarks68[near])
    assert (b.outline[far] != model.landmarks68[far]).sum() >= 4
    X = model.shape(np.r_[b.identity, np.zeros(model.n_identity - len(b.identity))],
                    b.expression).astype(np.float64)
    again = level_vertices(X, vertex_normals(X, model.triangles), b.pose, model)
    assert (again[far] == b.outline[far]).sum() >= 5           # settled on its own rule
    assert b.outline_px < a.outline_px
    assert fit_cost(b, q, ids, model, config, outline) <= fit_cost(a, q, ids, model, config,
                                                                   outline) + 1e-9
    assert len(OUTLINE) == 17
