"""The outline's far side on the occluding contour, the rest on fixed vertices
(``LandmarkFitConfig.outline_far``, ``core.fitting.outline.far_side``), on hand-made poses."""

from dataclasses import replace

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import LandmarkFitConfig, fit_landmarks
from core.fitting.map_fit import fit_cost
from core.fitting.outline import OUTLINE, ContourPatch, far_side, outline_vertices
from core.model.camera import Pose, rotation_from_euler
from core.texture.rendering import vertex_normals


def _inner_ids(model):
    from core.landmarks.points import POINTS
    return model.landmarks68[list(POINTS)]


def _contour_outline(model, X, pose):
    """(17,2) px: the occluding contour's vertices of shape X nearest the fixed outline
    vertices' projections (the outline a photo of X would have on the far side)."""
    ids = outline_vertices(pose.project(X[model.landmarks68[:17]]), X,
                           vertex_normals(X, model.triangles), pose, model)
    return pose.project(X[ids])


@pytest.mark.parametrize("yaw, far", [(40.0, range(10, 17)), (-40.0, range(0, 7))])
def test_the_far_side_gets_contour_vertices_the_near_side_its_fixed(model, yaw, far):
    """The mean face turned by ``yaw``: the far half's points (the side whose fixed vertices
    face away more) are matched to occluding-contour vertices, all others keep their fixed
    vertices; under the threshold every point keeps its fixed vertex."""
    X = model.mean.astype(np.float64)
    N = vertex_normals(X, model.triangles)
    pose = Pose(rotation_from_euler(5.0, yaw, 0.0), 10.0, np.array([320.0, 240.0]))
    fixed = np.array(model.landmarks68[:17], np.int64)
    far = list(far)
    near = [j for j in OUTLINE if j not in far]
    facing = N @ pose.rotation[2]
    assert facing[fixed[far]].mean() < facing[fixed[near]].mean() - 0.3   # far is turned away
    assert list(far_side(pose, 20.0)) == far and far_side(pose, 45.0) == ()
    assert far_side(pose, None) == ()
    points = _contour_outline(model, X, pose)
    patch = ContourPatch(model, 5, [], far=20.0)
    got = patch.match(points, np.zeros(5), np.zeros(0), pose)
    assert np.array_equal(got[near], fixed[near])
    assert (np.abs(facing[got[far]]) < 0.3).all()                        # on the contour
    assert (got[far] != fixed[far]).sum() >= 4
    px = np.linalg.norm(pose.project(X[got[far]]) - points[far], axis=1)
    assert px.max() < 1.0, px
    assert np.array_equal(ContourPatch(model, 5, [], far=45.0).match(
        points, np.zeros(5), np.zeros(0), pose), fixed)


def _face(model, yaw):
    rng = np.random.default_rng(3)
    c = rng.normal(0, 0.7, model.n_identity)
    S = model.shape(c).astype(np.float64)
    pose = Pose(rotation_from_euler(4.0, yaw, 2.0), 9.0, np.array([320.0, 240.0]))
    ids = _inner_ids(model)
    q = pose.project(S[ids]) + rng.normal(0, 0.5, (len(ids), 2))
    return q, ids, _contour_outline(model, S, pose)


def test_under_the_threshold_the_fit_is_the_fixed_fit_exactly(model):
    q, ids, outline = _face(model, 10.0)
    fixed = LandmarkFitConfig(eta=0.36, outline="fixed", outline_variance=(8.0,) * 17)
    a = fit_landmarks(q, ids, model, fixed, outline=outline)
    b = fit_landmarks(q, ids, model, replace(fixed, outline_far=20.0), outline=outline)
    assert np.array_equal(a.identity, b.identity)
    assert np.array_equal(a.pose.rotation, b.pose.rotation)
    assert np.array_equal(a.pose.translation, b.pose.translation)
    assert a.passes == b.passes and np.array_equal(a.outline, b.outline)
    assert np.array_equal(b.outline, model.landmarks68[:17])


def test_a_turned_face_fits_its_far_side_to_the_contour(model):
    """Turned 35 degrees, the outline on the true contour: with ``outline_far`` the far
    side's points end on contour vertices (nearer their points than the fixed ones), the
    chin and near side on their fixed vertices; the fit's own cost is not above the fixed
    fit's under the same rule."""
    q, ids, outline = _face(model, 35.0)
    fixed = LandmarkFitConfig(eta=0.36, outline="fixed", outline_variance=(8.0,) * 17)
    config = replace(fixed, outline_far=20.0)
    a = fit_landmarks(q, ids, model, fixed, outline=outline)
    b = fit_landmarks(q, ids, model, config, outline=outline)
    far, near = list(range(10, 17)), list(range(10))
    assert np.array_equal(b.outline[near], model.landmarks68[near])
    assert (b.outline[far] != model.landmarks68[far]).sum() >= 4
    assert b.outline_px < a.outline_px
    assert fit_cost(b, q, ids, model, config, outline) <= fit_cost(a, q, ids, model, config,
                                                                   outline) + 1e-9


def test_the_threshold_is_checked():
    with pytest.raises(InvalidInput, match="outline_far"):
        LandmarkFitConfig(outline="fixed", outline_far=-1.0)
    with pytest.raises(InvalidInput, match="outline_far"):
        LandmarkFitConfig(outline="fixed", outline_far="20")
