"""The outline's correspondence rules (core.fitting.outline): the jaw line, and the "edge" rule
that keeps the jaw's underside and the neck out, on hand-made poses of the mean face."""

import numpy as np
import pytest

from core.fitting.outline import (OUTLINE, edge_candidates, jaw_line, outline_candidates,
                                  outline_vertices)
from core.model.camera import Pose, rotation_from_euler
from core.texture.rendering import vertex_normals


def _mean(model):
    X = model.mean.astype(np.float64)
    return X, vertex_normals(X, model.triangles)


def _beneath(model, v):
    """How far (cm) vertex v of the mean face lies beneath the jaw line (as edge_candidates
    measures it: beyond the nearest line vertex, along tangent x normal away from the nose
    tip), recomputed here from the mesh."""
    X, N = _mean(model)
    line = jaw_line(model)
    L = X[line]
    k = int(np.argmin(np.linalg.norm(L - X[v], axis=1)))
    t = L[min(k + 1, len(L) - 1)] - L[max(k - 1, 0)]
    away = np.cross(t / np.linalg.norm(t), N[line[k]])
    away /= np.linalg.norm(away)
    away *= np.sign((L[k] - X[model.landmarks68[30]]) @ away)
    return float((X[v] - L[k]) @ away)


def test_the_jaw_line_is_a_mesh_path_through_the_fixed_outline_vertices(model):
    line = jaw_line(model)
    fixed = [int(model.landmarks68[j]) for j in OUTLINE]
    where = [int(np.flatnonzero(line == v)[0]) for v in fixed]
    assert where == sorted(where) and where[0] == 0 and where[-1] == len(line) - 1
    assert len(np.unique(line)) == len(line)
    tri = model.triangles
    edges = {tuple(sorted(e)) for t in tri for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    assert all(tuple(sorted((int(a), int(b)))) in edges for a, b in zip(line[:-1], line[1:]))
    a, b = model.regions["face"]
    assert ((line >= a) & (line < b)).all()


def test_the_edge_candidates_hold_no_neck_vertex(model):
    """No candidate of the chin's stretches lies more than 6 mm below the chin's fixed
    vertex (the plain stretches reach 1 cm below it, where the chin's underside turns into
    the neck), and none of any stretch more than the margin beneath the jaw line."""
    X, _ = _mean(model)
    chin_y = X[model.landmarks68[8], 1]
    for j in (7, 8, 9):
        above, line = edge_candidates(model)[j]
        assert X[np.r_[above, line], 1].min() > chin_y - 0.6
        assert X[outline_candidates(model)[j], 1].min() < chin_y - 0.9    # the plain stretch
    rng = np.random.default_rng(0)
    for j in (0, 4, 8, 12, 16):
        above, _ = edge_candidates(model, beneath=0.5)[j]
        for v in rng.choice(above, 20, replace=False):
            assert _beneath(model, v) < 0.5 + 1e-6


@pytest.mark.parametrize("pitch", [-10.0, 0.0])
def test_a_frontal_chin_gets_no_vertex_beneath_the_jaw(model, pitch):
    """The mean face frontal (pitch -10: seen a little from below), each outline point at
    its fixed vertex's projection: the "edge" rule matches the chin's points to vertices
    that project onto them, none more than the margin beneath the jaw line; the plain
    occluding-contour rule, at pitch -10, takes for the chin a vertex of the chin's underside
    2 cm and more behind it, 10 px off (what moved the fit on make demo's photo)."""
    X, N = _mean(model)
    pose = Pose(rotation_from_euler(pitch, 0.0, 0.0), 10.0, np.array([320.0, 240.0]))
    points = pose.project(X[model.landmarks68[:17]])
    edge = outline_vertices(points, X, N, pose, model, mode="edge")
    px = np.linalg.norm(pose.project(X[edge]) - points, axis=1)
    assert px[6:11].max() < 1.0
    assert max(_beneath(model, v) for v in edge[6:11]) < 1.0 + 1e-6
    if pitch < 0:
        plain = outline_vertices(points, X, N, pose, model)
        assert X[model.landmarks68[8], 2] - X[plain[8], 2] > 2.0
        assert np.linalg.norm(pose.project(X[plain[[8]]]) - points[8]) > 10.0


def test_the_edge_rule_is_the_contour_on_a_turned_faces_far_side(model):
    """Turned 40 degrees, the far side's points on the occluding contour (the plain rule's
    own match of the fixed vertices' projections): the "edge" rule matches them within a
    pixel of the same places."""
    X, N = _mean(model)
    pose = Pose(rotation_from_euler(5.0, 40.0, 0.0), 10.0, np.array([320.0, 240.0]))
    plain = outline_vertices(pose.project(X[model.landmarks68[:17]]), X, N, pose, model)
    far = list(range(9, 17))        # yaw +40 turns the subject's left side away
    assert (np.abs(N[plain[far]] @ pose.rotation[2]) < 0.3).all()
    points = pose.project(X[plain])
    edge = outline_vertices(points, X, N, pose, model, mode="edge")
    px = np.linalg.norm(pose.project(X[edge]) - points, axis=1)
    assert px[far].max() < 1.0, px[far]


def test_an_unknown_rule_is_refused(model):
    X, N = _mean(model)
    pose = Pose(np.eye(3), 10.0, np.zeros(2))
    with pytest.raises(ValueError, match="mode is one of"):
        outline_vertices(np.zeros((17, 2)), X, N, pose, model, mode="silhouette")
