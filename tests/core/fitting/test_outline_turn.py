"""The outline's variance growing with the turn (``LandmarkFitConfig.outline_turn``,
``core.fitting.outline.turn_variance``), on hand-made poses."""

from dataclasses import replace

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import LandmarkFitConfig, fit_landmarks
from core.fitting.map_fit import fit_cost
from core.fitting.outline import OUTLINE, outline_vertices, turn_variance
from core.model.camera import Pose, rotation_from_euler
from core.texture.rendering import vertex_normals

FIXED = LandmarkFitConfig(eta=0.36, outline="fixed", outline_variance=(8.0,) * 17)


def _pose(yaw):
    return Pose(rotation_from_euler(3.0, yaw, -2.0), 9.0, np.array([320.0, 240.0]))


@pytest.mark.parametrize("yaw", [35.0, -35.0])
def test_the_factor_by_hand(yaw):
    """start 20, width 10 at |yaw| 35: 1 + 1.5^2 = 3.25 on the named points, 1 elsewhere;
    the far half is 10-16 for yaw above 0, 0-6 below; the chin 7-9 only in "all"."""
    far = list(range(10, 17)) if yaw > 0 else list(range(7))
    near = list(range(7)) if yaw > 0 else list(range(10, 17))
    pose = _pose(yaw)
    for points, grown in (("far", far), ("near", near), ("sides", far + near),
                          ("all", list(OUTLINE))):
        f = turn_variance(pose, 20.0, 10.0, points)
        expected = np.ones(17)
        expected[grown] = 3.25
        assert np.allclose(f, expected, atol=1e-9), (points, f)
    assert np.array_equal(turn_variance(pose, 40.0, 10.0, "all"), np.ones(17))
    # continuous at the start: just past it the factor is 1 + a tiny square
    assert abs(turn_variance(_pose(20.5 * np.sign(yaw)), 20.0, 10.0)[far].max() - 1.0) < 0.01
    with pytest.raises(ValueError, match="points"):
        turn_variance(pose, 20.0, 10.0, "chin")


def _face(model, yaw):
    from core.landmarks.points import POINTS
    rng = np.random.default_rng(4)
    S = model.shape(rng.normal(0, 0.7, model.n_identity)).astype(np.float64)
    pose = _pose(yaw)
    ids = model.landmarks68[list(POINTS)]
    q = pose.project(S[ids]) + rng.normal(0, 0.5, (len(ids), 2))
    o = outline_vertices(pose.project(S[model.landmarks68[:17]]), S,
                         vertex_normals(S, model.triangles), pose, model)
    outline = pose.project(S[o]) + rng.normal(0, 1.0, (17, 2))
    return q, ids, outline


def test_off_and_under_the_start_the_fit_is_todays_exactly(model):
    """outline_turn () is today's fit; a start above the face's turn changes nothing."""
    q, ids, outline = _face(model, 12.0)
    a = fit_landmarks(q, ids, model, FIXED, outline=outline)
    for config in (replace(FIXED, outline_turn=()),
                   replace(FIXED, outline_turn=(40.0, 10.0), outline_turn_points="all")):
        b = fit_landmarks(q, ids, model, config, outline=outline)
        assert np.array_equal(a.identity, b.identity)
        assert np.array_equal(a.expression, b.expression)
        assert np.array_equal(a.pose.rotation, b.pose.rotation)
        assert np.array_equal(a.pose.translation, b.pose.translation)
        assert a.passes == b.passes
        assert fit_cost(a, q, ids, model, FIXED, outline) == fit_cost(b, q, ids, model,
                                                                      config, outline)


@pytest.mark.parametrize("points", ["far", "near", "all"])
def test_a_turned_face_never_costs_more_than_its_start(model, points):
    """Turned 38 degrees, the rule acting (start 15, width 8): the fit's own cost at its end
    is not above its cost at the start the outline joins from (the 51-point fit's state), nor
    above today's fit's under the rule's cost; and the weighed-down points matter less (the
    fit moves away from today's)."""
    q, ids, outline = _face(model, 38.0)
    config = replace(FIXED, outline_turn=(15.0, 8.0), outline_turn_points=points)
    start = fit_landmarks(q, ids, model, replace(FIXED, outline="off"))
    a = fit_landmarks(q, ids, model, FIXED, outline=outline)
    b = fit_landmarks(q, ids, model, config, outline=outline)
    cost = fit_cost(b, q, ids, model, config, outline)
    assert cost <= fit_cost(start, q, ids, model, config, outline) + 1e-9
    assert cost <= fit_cost(a, q, ids, model, config, outline) + 1e-9
    assert not np.array_equal(a.identity, b.identity)


def test_the_fields_are_checked():
    for bad in ((20.0,), (20.0, 0.0), (-1.0, 5.0), (20.0, "5"), [20.0, 5.0]):
        with pytest.raises(InvalidInput, match="outline_turn"):
            LandmarkFitConfig(outline="fixed", outline_turn=bad)
    with pytest.raises(InvalidInput, match="outline_turn_points"):
        LandmarkFitConfig(outline="fixed", outline_turn=(20.0, 5.0), outline_turn_points="x")
