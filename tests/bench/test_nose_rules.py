"""bench/nose_rules.py's rules on a hand-made mesh and pose: the fixed vertex, the most
forward vertex after the pose (tilted), and its soft version."""

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import nose_rules  # noqa: E402


def hand_made():
    """A ridge of five vertices along y (cm) bulging forward in z like a nose's profile, the
    mean face's tip at vertex 2; one far vertex (outside every radius) in front of all."""
    mean = np.array([[0, 1.0, 1.0], [0, 0.5, 1.8], [0, 0.0, 2.0], [0, -0.5, 1.8],
                     [0, -1.0, 1.0], [0, 5.0, 9.0]])
    model = SimpleNamespace(mean=mean, landmarks68=np.full(68, 2))
    return model, mean


def transformed(X, pitch_deg, scale=10.0, shift=(100.0, 100.0)):
    """Pose.transform of X under a pitch about the x axis: (N, 3) x px, y px, depth cm."""
    a = np.radians(pitch_deg)
    R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    RX = X @ R.T
    return np.c_[scale * RX[:, 0] + shift[0], -scale * RX[:, 1] + shift[1], RX[:, 2]]


def data(model, X, pitches):
    T = np.stack([transformed(X, p) for p in pitches])
    return dict(T=T, hood=np.arange(len(X)), scale=np.full(len(pitches), 10.0),
                shift=np.tile([100.0, 100.0], (len(pitches), 1)))


def test_the_most_forward_vertex_slides_with_the_view_and_the_tilt():
    model, X = hand_made()
    # pitch 0: vertex 2 is nearest the camera; pitched by -40 deg about x (depth gains
    # sin(-40) y: the lower part turned towards the camera) vertex 3 is, by +40 vertex 1
    d = data(model, X, [0.0, -40.0, 40.0])
    p = nose_rules.view_point(d, model, radius=2.0)
    np.testing.assert_allclose(p, d["T"][[0, 1, 2], [2, 3, 1], :2])
    # tilted towards the camera's down, frontal: the lower vertex 3 wins
    np.testing.assert_allclose(nose_rules.view_point(d, model, 2.0, tilt=-45)[0],
                               d["T"][0, 3, :2])
    # the far vertex lies outside the radius and never wins
    assert not np.allclose(p, d["T"][:, 5, :2])
    # the fixed rule does not slide
    np.testing.assert_allclose(nose_rules.fixed_point(d, 2), d["T"][:, 2, :2])


def test_the_soft_rule_tends_to_the_hard_one_and_stays_among_the_vertices():
    model, X = hand_made()
    d = data(model, X, [0.0, 25.0])
    hard = nose_rules.view_point(d, model, 2.0)
    np.testing.assert_allclose(nose_rules.view_point(d, model, 2.0, tau=1e-4), hard, atol=1e-6)
    soft = nose_rules.view_point(d, model, 2.0, tau=1.0)
    ys = d["T"][:, :5, 1]
    assert np.all((soft[:, 1] > ys.min(1)) & (soft[:, 1] < ys.max(1)))
    assert not np.allclose(soft, hard)
