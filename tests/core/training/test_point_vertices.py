"""Which model vertex each found point means (core.training.point_vertices): the estimate
recovers known vertex shifts on synthetic fits."""

import json

import numpy as np
import pytest

from core.fitting import LandmarkFitConfig
from core.fitting.map_fit import LandmarkFit
from core.landmarks.points import POINTS
from core.landmarks.vertices import measured_vertices
from core.model.camera import Pose, rotation_from_euler
from core.training.point_vertices import (CONVENTION, estimate, leave_one_out,
                                          mirror_vertices,
                                          nearest_vertices, robust_mean, surface_shift,
                                          symmetrise_shift, table_json, write_table)


def _near(model, vertex, offset):
    """The face vertex of the mean face nearest to ``vertex``'s position plus offset (cm)."""
    X = model.mean.astype(np.float64)
    face = np.arange(*model.regions["face"])
    return int(face[np.argmin(np.linalg.norm(X[face] - (X[vertex] + offset), axis=1))])


def test_a_residual_moves_the_vertex_onto_its_neighbour_on_the_surface(model):
    X = model.mean.astype(np.float64)
    ids = model.landmarks68[list(POINTS)]
    k = POINTS.index(19)                                       # a brow point, on flat skin
    w = _near(model, ids[k], [0.25, 0.1, 0.0])
    assert w != ids[k]
    pose = Pose(rotation_from_euler(5.0, 15.0, 0.0), 30.0, np.array([300.0, 250.0]))
    fit = LandmarkFit(np.zeros(model.n_identity), pose, 0.0, 0.0, 1, pose.project(X[ids]),
                      np.zeros(len(model.expression_names)))
    points = pose.project(X[ids])
    points[k] = pose.project(X[w][None])[0]
    d = surface_shift(fit, points, ids, model)
    np.testing.assert_allclose(d[np.arange(len(ids)) != k], 0.0, atol=1e-9)
    assert np.linalg.norm(X[ids[k]] + d[k] - X[w]) < 0.05          # within 0.5 mm of it
    assert nearest_vertices((X[ids] + d)[[k]], model, ids[[k]])[0] == w


def test_the_estimate_finds_displaced_landmark_vertices(model):
    ids = model.landmarks68[list(POINTS)].copy()
    nose, b19, b24 = POINTS.index(30), POINTS.index(19), POINTS.index(24)
    mirror = mirror_vertices(model)
    true = ids.copy()
    true[nose] = _near(model, ids[nose], [0.0, -0.45, -0.1])        # 6 mm down the nose
    true[b19] = _near(model, ids[b19], [0.3, 0.2, 0.0])             # 3 mm, a mirrored pair
    true[b24] = mirror[true[b19]]
    assert true[nose] != ids[nose] and true[b19] != ids[b19] and true[b24] != ids[b24]
    rng = np.random.default_rng(0)
    points = []
    for _ in range(20):
        X = model.shape(rng.normal(0, 0.5, model.n_identity)).astype(np.float64)
        pose = Pose(rotation_from_euler(rng.uniform(-8, 8), rng.uniform(-20, 20),
                                        rng.uniform(-5, 5)), 25.0, np.array([320.0, 240.0]))
        points.append(pose.project(X[true]))
    rounds = estimate(np.array(points), None, model, LandmarkFitConfig(eta=0.36), rounds=4,
                      log=None)
    np.testing.assert_array_equal(rounds[-1]["next"], true)
    np.testing.assert_array_equal(rounds[-1]["next"], rounds[-1]["vertices"])   # settled
    assert 1 < len(rounds) <= 3


def test_robust_mean_trims_outliers_and_skips_nan():
    rng = np.random.default_rng(1)
    s = rng.normal(0.2, 0.05, (50, 2, 3))
    s[0, 0] = 100.0
    s[1, 1] = np.nan
    mean, se, counts = robust_mean(s)
    np.testing.assert_allclose(mean, 0.2, atol=0.03)
    assert list(counts) == [50, 49] and (se > 0).all()


def test_symmetrise_averages_mirror_partners():
    s = np.zeros((len(POINTS), 3))
    s[POINTS.index(19)] = [0.2, 0.1, 0.0]
    s[POINTS.index(30)] = [0.1, -0.3, 0.0]
    sym = symmetrise_shift(s)
    np.testing.assert_allclose(sym[POINTS.index(19)], [0.1, 0.05, 0.0])
    np.testing.assert_allclose(sym[POINTS.index(24)], [-0.1, 0.05, 0.0])
    np.testing.assert_allclose(sym[POINTS.index(30)], [0.0, -0.3, 0.0])


def test_a_vertex_stays_unless_another_is_clearly_nearer(model):
    X = model.mean.astype(np.float64)
    v = int(model.landmarks68[39])                     # an inner eye corner, on a seam
    assert nearest_vertices(X[[v]] + 0.001, model, [v])[0] == v
    assert nearest_vertices(np.full((1, 3), np.nan), model, [v])[0] == v


def test_the_table_names_its_convention_and_reads_back(model, tmp_path):
    ids = model.landmarks68[list(POINTS)]
    new = ids.copy()
    new[POINTS.index(30)] = _near(model, ids[POINTS.index(30)], [0.0, -0.45, -0.1])
    shift = np.zeros((len(POINTS), 3))
    rounds = [{"vertices": ids, "next": new, "shift": shift, "symmetric": shift,
               "se": shift, "counts": np.full(len(POINTS), 5)}]
    table = table_json(model, rounds, "hand-made", "python -m core.training.point_vertices")
    assert table["convention"] == CONVENTION and "faces68" in table["convention"]
    assert table["format"] == "point_vertices" and table["format_version"] == 1
    row = table["per_point"][POINTS.index(30)]
    assert row["vertex"] == new[POINTS.index(30)] and row["moved_mm_length"] > 3
    path = write_table(table, tmp_path / "t.json")
    np.testing.assert_array_equal(measured_vertices(model, path), new)
    assert json.loads(path.read_text())["sha256"] == table["sha256"]


@pytest.mark.parametrize("seed", [0])
def test_mirror_vertices_are_an_involution_on_the_face(model, seed):
    m = mirror_vertices(model)
    face = np.arange(*model.regions["face"])
    ids = model.landmarks68[list(POINTS)]
    assert (m[m[ids]] == ids).all()
    assert (m[face] >= 0).all()


def test_leave_one_out_sees_an_offset_the_fit_absorbs(model):
    ids = model.landmarks68[list(POINTS)]
    X = model.mean.astype(np.float64)
    k = POINTS.index(30)
    pose = Pose(rotation_from_euler(0.0, 10.0, 0.0), 25.0, np.array([320.0, 240.0]))
    points = pose.project(X[ids])
    points[k] += [0.0, 8.0]                                    # the nose tip 8 px lower
    inside, outside = leave_one_out(points[None], None, ids, model,
                                    LandmarkFitConfig(eta=0.36), [k, 0])
    assert inside.shape == outside.shape == (1, 2, 2)
    assert 0 < inside[0, 0, 1] < outside[0, 0, 1] <= 8.5      # the fit takes part of it
    assert abs(outside[0, 1]).max() < 2.0                      # an eye corner: none


def test_the_annotation_in_a_named_convention_moves_the_points_that_convention_moves():
    """annotation_points with a convention name of core.training.convention.CONVENTIONS:
    the same faces, the named points moved (the nose tip up, for "ibug68-dlib-seven"), the
    others and the outline as in the shipped convention; the table records the name."""
    from types import SimpleNamespace
    from core.training.point_vertices import annotation_points
    rng = np.random.default_rng(2)
    p68 = rng.uniform(20, 180, (3, 68, 2))
    p68[:, 36], p68[:, 45] = (60.0, 90.0), (140.0, 92.0)
    records = [SimpleNamespace(points68=p) for p in p68]
    base, base_outline = annotation_points(records)
    moved, outline = annotation_points(records, "ibug68-dlib-seven")
    np.testing.assert_array_equal(outline, base_outline)
    changed = np.abs(moved - base).max(axis=(0, 2)) > 1e-9
    assert set(np.flatnonzero(changed)) == set(range(7))     # POINTS starts with the seven
    assert (moved[:, 6, 1] < base[:, 6, 1] - 3).all()         # the nose tip 5% of 80 px up
    shift = np.zeros((len(POINTS), 3))
    ids = np.arange(len(POINTS))
    rounds = [{"vertices": ids, "next": ids, "shift": shift, "symmetric": shift,
               "se": shift, "counts": np.full(len(POINTS), 5)}]
    model = SimpleNamespace(landmarks68=np.arange(68), mean=np.zeros((68, 3), np.float32))
    table = table_json(model, rounds, "hand-made", "cmd", convention="named")
    assert table["convention"] == "named"
