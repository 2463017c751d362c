"""The landmark convention: faces68's annotation moved to the model's (iBUG) convention, on
hand-made points."""

import numpy as np

from core.landmarks.descent import to_convention
from core.landmarks.points import IBUG68_MIRROR, POINTS
from core.training.convention import (APPLIED, FACES68_FROM_IBUG, MEASURED_OFFSETS,
                                      from_eye_frame, symmetrise, to_eye_frame,
                                      to_model_convention)


def _face(angle_deg=0.0, scale=1.0, shift=(0.0, 0.0), seed=0):
    """68 hand-made points: outer eye corners 100 px apart on a line turned by angle_deg,
    the others scattered about them; returned with the similarity used."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(-50, 150, (68, 2))
    p[36], p[45] = (0.0, 0.0), (100.0, 0.0)
    a = np.radians(angle_deg)
    rot = scale * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return p @ rot.T + shift, rot, np.asarray(shift, float)


def test_an_offset_moves_the_point_along_the_face_s_own_axes():
    """Point 39 annotated 2% of the eye distance further out (image left along the eye
    axis, towards the subject's right ear) and 1% low: moved back by exactly that, in a
    face turned 90 degrees and scaled by 2 (eye distance 200 px)."""
    offsets = np.zeros((68, 2))
    offsets[39] = (-0.02, 0.01)
    upright, _, _ = _face()
    moved = to_model_convention(upright, offsets)
    np.testing.assert_allclose(moved[39] - upright[39], [2.0, -1.0], atol=1e-12)
    np.testing.assert_array_equal(np.delete(moved, 39, 0), np.delete(upright, 39, 0))
    turned, _, _ = _face(90.0, 2.0, (30.0, -7.0))
    moved = to_model_convention(turned, offsets)
    # The eye axis now points down the image (+y) and "down the face" points to -x.
    np.testing.assert_allclose(moved[39] - turned[39], [2.0, 4.0], atol=1e-9)


def test_the_correction_commutes_with_a_similarity():
    offsets = np.random.default_rng(1).normal(0, 0.02, (68, 2))
    p, _, _ = _face()
    q, rot, shift = _face(-33.0, 0.7, (12.0, 40.0))
    np.testing.assert_allclose(to_model_convention(q, offsets),
                               to_model_convention(p, offsets) @ rot.T + shift, atol=1e-9)
    # Batches of faces are corrected face by face.
    both = to_model_convention(np.stack([p, q]), offsets)
    np.testing.assert_allclose(both[1], to_model_convention(q, offsets), atol=1e-12)


def test_eye_frame_round_trip():
    p, _, _ = _face(21.0, 1.3, (5.0, 5.0))
    delta = np.random.default_rng(2).normal(0, 3, (68, 2))
    np.testing.assert_allclose(from_eye_frame(to_eye_frame(delta, p), p), delta, atol=1e-12)


def test_symmetrise_keeps_the_mirror_symmetric_part():
    rng = np.random.default_rng(3)
    o = rng.normal(0, 0.02, (68, 2))
    s = symmetrise(o)
    mirror = list(IBUG68_MIRROR)
    np.testing.assert_allclose(s[mirror] * [-1, 1], s, atol=1e-15)     # symmetric
    np.testing.assert_allclose(symmetrise(s), s, atol=1e-15)            # a projection
    # The inner eye corners pushed outwards on both eyes (39 to image left, 42 to image
    # right) is symmetric and stays; a common shift to the right is not and goes.
    o = np.zeros((68, 2))
    o[39, 0], o[42, 0] = -0.02, 0.02
    np.testing.assert_allclose(symmetrise(o), o, atol=1e-15)
    np.testing.assert_allclose(symmetrise(np.tile([0.01, 0.0], (68, 1)))[:, 0], 0, atol=1e-15)


def test_the_shipped_table_is_symmetric_and_small():
    for table in (FACES68_FROM_IBUG, MEASURED_OFFSETS):
        assert table.shape == (68, 2)
        np.testing.assert_allclose(symmetrise(table), table, atol=1e-12)
        assert np.abs(table).max() < 0.1      # a habit of annotators, not a new face
    # Applied: the measured offsets at APPLIED, nothing elsewhere; the inner eye corners
    # move inwards (the finding: faces68 marks them further out).
    np.testing.assert_array_equal(FACES68_FROM_IBUG[list(APPLIED)], MEASURED_OFFSETS[list(APPLIED)])
    assert not np.delete(FACES68_FROM_IBUG, list(APPLIED), 0).any()
    assert FACES68_FROM_IBUG[39, 0] < 0 < FACES68_FROM_IBUG[42, 0]


def test_the_run_time_correction_equals_the_training_one_on_the_inner_points():
    """core.landmarks.descent.to_convention (the run-time correction on the 51 points, eye
    frame from their own outer corners) does what to_model_convention does on all 68."""
    offsets = np.random.default_rng(4).normal(0, 0.03, (68, 2))
    p, _, _ = _face(12.0, 0.8, (3.0, 9.0), seed=5)
    np.testing.assert_allclose(to_convention(p[list(POINTS)], offsets[list(POINTS)]),
                               to_model_convention(p, offsets)[list(POINTS)], atol=1e-12)
