"""The scaled orthographic camera (core.model.camera): Euler angles and axis-angle vectors
to rotations and back, and a pose's mapping of model points to pixels and back."""

import numpy as np
import pytest

from core.model.camera import Pose, euler_from_rotation, rodrigues, rotation_from_euler


def _is_rotation(R):
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_euler_angles_round_trip():
    rng = np.random.default_rng(0)
    for pitch, yaw, roll in zip(rng.uniform(-179, 179, 200), rng.uniform(-89, 89, 200),
                                rng.uniform(-179, 179, 200)):
        R = rotation_from_euler(pitch, yaw, roll)
        _is_rotation(R)
        np.testing.assert_allclose(euler_from_rotation(R), (pitch, yaw, roll), atol=1e-9)


def test_each_euler_angle_turns_about_its_axis():
    # Pitch about x, yaw about y, roll about z; R = Rz @ Ry @ Rx (pitch applied first).
    for axis, angles in ((0, (30, 0, 0)), (1, (0, 30, 0)), (2, (0, 0, 30))):
        w = np.zeros(3)
        w[axis] = np.radians(30)
        np.testing.assert_allclose(rotation_from_euler(*angles), rodrigues(w), atol=1e-12)
    composed = rodrigues([0, 0, np.radians(20)]) @ rodrigues([0, np.radians(-40), 0]) \
        @ rodrigues([np.radians(10), 0, 0])
    np.testing.assert_allclose(rotation_from_euler(10, -40, 20), composed, atol=1e-12)
    # A positive yaw turns the face (+z) towards +x.
    assert (rotation_from_euler(0, 30, 0) @ [0, 0, 1])[0] > 0


def test_rodrigues_keeps_its_axis_and_inverts_with_the_opposite_vector():
    rng = np.random.default_rng(1)
    for w in rng.normal(size=(50, 3)) * 1.2:
        R = rodrigues(w)
        _is_rotation(R)
        np.testing.assert_allclose(R @ w, w, atol=1e-12)
        np.testing.assert_allclose(rodrigues(-w), R.T, atol=1e-12)
        # The angle turned is |w|: trace = 1 + 2 cos(theta).
        theta = np.linalg.norm(w)
        assert np.trace(R) == pytest.approx(1 + 2 * np.cos(theta))
    np.testing.assert_array_equal(rodrigues(np.zeros(3)), np.eye(3))


def test_a_pose_maps_model_points_to_pixels_and_back():
    rng = np.random.default_rng(2)
    pose = Pose(rotation_from_euler(12, -25, 5), 11.5, np.array([320.0, 240.0]))
    X = rng.normal(0, 8, (100, 3))
    s = pose.transform(X)
    np.testing.assert_array_equal(pose.project(X), s[:, :2])
    # Inverse of x = s (R X)_x + tx, y = -s (R X)_y + ty, depth = (R X)_z.
    RX = np.stack([(s[:, 0] - 320.0) / 11.5, -(s[:, 1] - 240.0) / 11.5, s[:, 2]], 1)
    np.testing.assert_allclose(RX @ pose.rotation, X, atol=1e-9)


def test_a_pose_has_y_down_pixels_and_nearer_points_deeper():
    pose = Pose(np.eye(3), 10.0, np.array([100.0, 50.0]))
    up, left, front = pose.transform([[0, 1, 0], [1, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(up, [100, 40, 0])            # model y up -> image y smaller
    np.testing.assert_allclose(left, [110, 50, 0])          # the subject's left -> image right
    np.testing.assert_allclose(front, [100, 50, 1])         # towards the camera: larger depth
    assert pose.view_direction_dot([[0, 0, 1], [0, 0, -1]]).tolist() == [1.0, -1.0]


def test_a_pose_survives_its_dictionary():
    pose = Pose(rotation_from_euler(-8, 33, 2), 7.25, np.array([10.5, -3.0]))
    d = pose.to_dict()
    back = Pose.from_dict(d)
    np.testing.assert_array_equal(back.rotation, pose.rotation)
    assert back.scale == pose.scale
    np.testing.assert_array_equal(back.translation, pose.translation)
    assert d["euler_deg"] == pytest.approx({"pitch": -8, "yaw": 33, "roll": 2})
