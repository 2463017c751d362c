"""The outline moved onto the photo's colour steps (core.landmarks.jaw_edges)."""

from dataclasses import dataclass

import numpy as np
import pytest

from core.detection.crop import FaceCrop
from core.errors import InvalidInput
from core.landmarks.descent import DescentResult
from core.landmarks.jaw_edges import JawEdgeConfig, jaw_steps, refine_jaw, refined_jaw

IOD = 100.0                     # the eye distance of the hand-made faces, px


#: Pixels x < 200 are skin, the rest background: with integer pixel centres (bilinear
#: reading), the colour is halfway at x = 199.5.
EDGE = 199.5


def _edge_image(rng, edge_x=200.0, size=400, noise=3.0):
    """Skin on pixels x < edge_x, a grey background from there on, with noise."""
    x = np.arange(size)[None, :, None]
    skin, background = np.array([200.0, 150.0, 120.0]), np.array([90.0, 90.0, 95.0])
    img = np.where(x < edge_x, skin, background) * np.ones((size, size, 3))
    return np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)


def _vertical_line(x, size=400):
    """17 points on the vertical line at x, bottom to top: their outward normal is +x."""
    return np.stack([np.full(17, float(x)), np.linspace(330, 70, 17)], 1)


def test_a_point_moves_onto_the_edge(rng):
    img = _edge_image(rng)
    for start in (194.0, 205.0):
        moved = refine_jaw(img, _vertical_line(start), IOD, JawEdgeConfig(enabled=True))
        assert np.abs(moved[:, 0] - EDGE).max() <= 0.5, moved[:, 0]
        np.testing.assert_allclose(moved[:, 1], _vertical_line(start)[:, 1])   # across only


def test_no_edge_no_move(rng):
    img = np.clip(150 + rng.normal(0, 8, (400, 400, 3)), 0, 255).astype(np.uint8)
    line = _vertical_line(197.0)
    np.testing.assert_array_equal(refine_jaw(img, line, IOD, JawEdgeConfig(enabled=True)), line)


def test_beyond_the_reach_or_under_the_gate_no_move(rng):
    img = _edge_image(rng)
    line = _vertical_line(185.0)                     # 15 px = 0.15 iod from the edge
    np.testing.assert_array_equal(refine_jaw(img, line, IOD, JawEdgeConfig(reach=0.08)), line)
    faint = _edge_image(rng, noise=0.0) // 40 + 100  # a step of 2-3 levels
    near = _vertical_line(196.0)
    np.testing.assert_array_equal(refine_jaw(faint, near, IOD, JawEdgeConfig(gate=3.0)), near)


def test_gain_takes_a_share_of_the_move(rng):
    img = _edge_image(rng)
    moved = refine_jaw(img, _vertical_line(196.0), IOD, JawEdgeConfig(gain=0.5))
    assert np.abs(moved[:, 0] - (196.0 + EDGE) / 2).max() <= 0.3


def test_steps_score_highest_at_the_edge(rng):
    splits, scores, valid, normals = jaw_steps(_edge_image(rng), _vertical_line(197.0), IOD)
    assert valid.all()
    np.testing.assert_allclose(normals, [[1.0, 0.0]] * 17, atol=1e-12)
    assert np.abs(splits[scores.argmax(1)] - (EDGE - 197.0)).max() <= 0.5


def test_windows_that_leave_the_photo_are_not_scored(rng):
    """A step 2 px inside the photo's border: its outer window would leave the photo, so the
    line beside it stays (the same step well inside is found, above)."""
    img = _edge_image(rng, edge_x=398.0)
    line = _vertical_line(394.0)
    splits, scores, valid, _ = jaw_steps(img, line, IOD)
    assert not valid[:, splits > 397.5 - 394.0 - 0.5].any()
    np.testing.assert_array_equal(refine_jaw(img, line, IOD, JawEdgeConfig()), line)


def test_config_is_validated():
    for bad in (dict(reach=0.0), dict(gain=1.5), dict(gate=-1.0), dict(enabled=1)):
        with pytest.raises(InvalidInput):
            JawEdgeConfig(**bad)


@dataclass(frozen=True)
class _Found:
    descent: DescentResult
    timings: tuple = ()


def test_refined_jaw_works_in_the_original_photo(rng):
    """Through a turned, scaled crop: the outline moves onto the photo's edge, in crop px."""
    img = _edge_image(rng)
    crop = FaceCrop(np.zeros((200, 200, 3), np.uint8), (60.0, 40.0), 300.0, 10.0)
    eyes = np.array([[150.0, 150.0], [150.0 + IOD, 150.0]])
    inner = np.zeros((51, 2))
    inner[[0, 3]] = eyes
    found = _Found(DescentResult(crop.from_original(inner), None,
                                 crop.from_original(_vertical_line(196.0))))
    out = refined_jaw(img, crop, found, JawEdgeConfig(enabled=True))
    assert np.abs(crop.to_original(out.descent.outline)[:, 0] - EDGE).max() <= 0.5
    assert [name for name, _ in out.timings] == ["jaw_edges"]
    np.testing.assert_array_equal(out.descent.positions, found.descent.positions)
    none = _Found(DescentResult(found.descent.positions, None, None))
    assert refined_jaw(img, crop, none) is none
