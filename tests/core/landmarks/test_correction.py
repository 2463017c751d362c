"""The run-time move of the found points to dlib's convention (core.landmarks.correction), on
hand-made points, and once through locate_in_image with the shipped weights."""

from types import SimpleNamespace

import numpy as np
import pytest

from core.detection.crop import crop_square
from core.errors import InvalidInput
from core.landmarks.correction import (CONVENTION_NAMES, CORRECTIONS, FACES68_MINUS_DLIB,
                                       LEARNED, correction_offsets, corrected,
                                       corrected_result)
from core.landmarks.descent import DescentResult
from core.landmarks.locating import CornerConfig, CornerResult, locate_in_image
from core.landmarks.points import IBUG68_MIRROR, NAMES, POINTS


def _points(angle_deg=0.0, scale=1.0, shift=(0.0, 0.0), seed=0):
    """51 hand-made inner points (POINTS order): outer eye corners (rows 0 and 3) 100 px
    apart on a line turned by angle_deg, the others scattered about them."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(-50, 150, (len(POINTS), 2))
    p[0], p[3] = (0.0, 0.0), (100.0, 0.0)
    a = np.radians(angle_deg)
    rot = scale * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return p @ rot.T + shift


def test_none_moves_nothing_and_each_correction_moves_only_its_points():
    p = _points(30.0, 1.5, (7.0, -3.0))
    np.testing.assert_array_equal(corrected(p, "none"), p)
    for name, ibug in CORRECTIONS.items():
        moved = np.linalg.norm(corrected(p, name) - p, axis=1) > 1e-9
        expected = np.array([i in ibug and np.any(FACES68_MINUS_DLIB[i] != LEARNED[i])
                             for i in POINTS])
        np.testing.assert_array_equal(moved, expected, err_msg=name)
    assert CORRECTIONS["dlib-corners"] == (36, 39, 42, 45, 48, 54)
    assert set(CORRECTIONS["dlib-seven"]) == set(CORRECTIONS["dlib-corners"]) | {30}
    assert set(CONVENTION_NAMES) == set(CORRECTIONS)


def test_a_point_moves_by_minus_its_offset_in_the_face_s_own_frame():
    """The inner corner of the subject's right eye (row 1, iBUG 39), in an upright face with
    eye distance 100 px and in the same face turned 90 degrees and scaled by 2: moved by
    minus (faces68 - dlib - what training already moved) times the eye distance."""
    o = FACES68_MINUS_DLIB[39] - LEARNED[39]
    up = _points()
    np.testing.assert_allclose(corrected(up, "dlib-corners")[1] - up[1], -100 * o, atol=1e-9)
    turned = _points(90.0, 2.0, (30.0, -7.0))
    # The eye axis now points down the image (+y), "down the face" to -x.
    np.testing.assert_allclose(corrected(turned, "dlib-corners")[1] - turned[1],
                               [200 * o[1], -200 * o[0]], atol=1e-9)
    np.testing.assert_allclose(correction_offsets("dlib-inner"),
                               (FACES68_MINUS_DLIB - LEARNED)[list(POINTS)], atol=0)


def test_the_table_is_mirror_symmetric_and_a_habit_not_a_new_face():
    t = FACES68_MINUS_DLIB
    np.testing.assert_allclose(t[list(IBUG68_MIRROR)] * [-1, 1], t, atol=1e-12)
    assert np.abs(t).max() < 0.1
    # What the session-21 run found: faces68 marks the eye corners further out and higher,
    # the mouth corners and the nose tip lower than dlib does.
    assert t[36, 0] < 0 and t[39, 0] < 0 and t[36, 1] < 0 and t[39, 1] < 0
    assert t[48, 1] > 0 and t[30, 1] > 0


def test_corrected_result_moves_points_positions_and_original_px_alike():
    p = _points(10.0, 0.8, (50.0, 60.0), seed=3)
    outline = np.random.default_rng(4).uniform(0, 200, (17, 2))
    crop = SimpleNamespace(to_original=lambda x: np.asarray(x) * 2.0 + 5.0)
    found = CornerResult(p[:7].copy(), crop.to_original(p[:7]), None, None, None,
                         DescentResult(p.copy(), p[None].copy(), outline.copy()), None)
    out = corrected_result(crop, found, "dlib-seven")
    kept = corrected_result(crop, found, "dlib-seven", keep_nose=True)
    want = corrected(p, "dlib-seven")
    np.testing.assert_allclose(out.descent.positions, want, atol=1e-12)
    np.testing.assert_allclose(out.points, want[:7], atol=1e-12)
    np.testing.assert_allclose(out.points_original, want[:7] * 2.0 + 5.0, atol=1e-12)
    np.testing.assert_array_equal(out.descent.outline, outline)
    assert np.linalg.norm(out.points[6] - p[6]) > 0.5          # the nose moved ...
    np.testing.assert_array_equal(kept.points[6], p[6])        # ... unless it is kept
    np.testing.assert_allclose(kept.points[:6], want[:6], atol=1e-12)
    assert corrected_result(crop, found, "none") is found


def test_corner_config_refuses_an_unknown_correction():
    with pytest.raises(InvalidInput, match="correction"):
        CornerConfig(correction="dlib")
    assert CornerConfig().correction == "none"


def test_locate_in_image_applies_the_correction_last():
    """On a synthetic image (a grey gradient with a bright oval; what the networks find does
    not matter): the corrected run's points are the plain run's, moved."""
    yy, xx = np.mgrid[0:240, 0:240]
    image = np.clip(60 + 0.5 * xx + 100 * (((xx - 120) / 70.0) ** 2 + ((yy - 125) / 90.0) ** 2
                                           < 1), 0, 255).astype(np.uint8)
    image = np.repeat(image[..., None], 3, axis=2)
    crop = crop_square(image, np.array([120.0, 120.0]), 220.0)
    _, plain = locate_in_image(image, crop, CornerConfig())
    _, moved = locate_in_image(image, crop, CornerConfig(correction="dlib-seven"))
    want = corrected(plain.descent.positions, "dlib-seven")
    np.testing.assert_allclose(moved.descent.positions, want, atol=1e-9)
    np.testing.assert_allclose(moved.points, want[:len(NAMES)], atol=1e-9)
    np.testing.assert_allclose(moved.descent.outline, plain.descent.outline, atol=0)
