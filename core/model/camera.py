"""Scaled orthographic camera (paper, Section 4: orthographic projection, rotation, scale).

A model point X (cm, model axes: y up, face along +z) maps to image pixels (x right, y down):

    x = scale * (R @ X)[0] + tx
    y = -scale * (R @ X)[1] + ty
    depth = (R @ X)[2]        (larger is nearer the camera)

``scale`` is pixels per centimetre.  Rotation is stored as a 3x3 matrix; Euler angles
(pitch about x, yaw about y, roll about z, degrees, R = Rz @ Ry @ Rx) are for display.
"""

from dataclasses import dataclass

import numpy as np

__all__ = ["Pose", "rotation_from_euler", "euler_from_rotation", "rodrigues", "rotation_log"]


def rodrigues(w):
    """Rotation matrix of the axis-angle vector w (radians)."""
    w = np.asarray(w, dtype=np.float64)
    theta = np.linalg.norm(w)
    if theta < 1e-12:
        return np.eye(3)
    k = w / theta
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def rotation_log(R):
    """(3,) radians: the axis-angle vector w of rotation R (3,3), R = exp([w]x): the inverse
    of :func:`rodrigues`."""
    cos = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-8:
        return 0.5 * v
    return angle / (2.0 * np.sin(angle)) * v


def rotation_from_euler(pitch, yaw, roll):
    """R = Rz(roll) @ Ry(yaw) @ Rx(pitch), angles in degrees."""
    a, b, c = np.radians([pitch, yaw, roll])
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx


def euler_from_rotation(R):
    """(pitch, yaw, roll) in degrees of R = Rz @ Ry @ Rx."""
    yaw = np.degrees(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    pitch = np.degrees(np.arctan2(R[2, 1], R[2, 2]))
    roll = np.degrees(np.arctan2(R[1, 0], R[0, 0]))
    return float(pitch), float(yaw), float(roll)


@dataclass(frozen=True)
class Pose:
    """rotation (3,3) float64, scale px/cm, translation (2,) px."""

    rotation: np.ndarray
    scale: float
    translation: np.ndarray

    def transform(self, X):
        """(N,3) model cm -> (N,3) columns x px, y px, depth cm (nearer is larger)."""
        RX = np.asarray(X, dtype=np.float64) @ self.rotation.T
        out = np.empty_like(RX)
        out[:, 0] = self.scale * RX[:, 0] + self.translation[0]
        out[:, 1] = -self.scale * RX[:, 1] + self.translation[1]
        out[:, 2] = RX[:, 2]
        return out

    def project(self, X):
        """(N,3) model cm -> (N,2) image pixels."""
        return self.transform(X)[:, :2]

    def view_direction_dot(self, normals):
        """(N,3) model-space normals -> (N,) cosine with the direction towards the camera."""
        return np.asarray(normals) @ self.rotation[2]

    def to_dict(self):
        pitch, yaw, roll = euler_from_rotation(self.rotation)
        return {"rotation": self.rotation.tolist(), "scale_px_per_cm": float(self.scale),
                "translation_px": [float(t) for t in self.translation],
                "euler_deg": {"pitch": pitch, "yaw": yaw, "roll": roll},
                "convention": "x = s*(R X)_x + tx, y = -s*(R X)_y + ty; model cm, y up, +z front"}

    @classmethod
    def from_dict(cls, d):
        return cls(np.asarray(d["rotation"], float), float(d["scale_px_per_cm"]),
                   np.asarray(d["translation_px"], float))
