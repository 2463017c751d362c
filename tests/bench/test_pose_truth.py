"""bench/pose.py's true-pose rows: the james renders' truth follows the render's turn after the
scan's orientation, and the synthetic renders' truth is each face's drawn pose."""

import sys

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
import pose  # noqa: E402
from core.model.camera import rotation_from_euler  # noqa: E402
from core.model.morphable_model import load_model  # noqa: E402
from core.training.datasets import data_dir  # noqa: E402


@pytest.mark.skipif(not (data_dir() / "scans" / "james" / "james.obj").is_file(),
                    reason="the james scan is not here")
def test_james_truth_turns_with_the_render_and_starts_at_the_scans_own_turn():
    model = load_model()
    r0 = pose.scan_rotation(model)
    pitch, yaw, roll = pose.euler_from_rotation(r0)
    # bench/shape.py: "the scan itself faces about 6 degrees to its left"
    assert 3 < yaw < 10 and abs(roll) < 3
    records, truth = pose.james_true_records(model, [0.0, 20.0], backgrounds=("grey",))
    assert truth.shape == (2, 3) and len(records) == 2
    np.testing.assert_allclose(truth[0], [pitch, yaw, roll], atol=1e-9)
    want = pose.euler_from_rotation(rotation_from_euler(0.0, 20.0, 0.0) @ r0)
    np.testing.assert_allclose(truth[1], want, atol=1e-9)
    assert 15 < truth[1, 1] - truth[0, 1] < 25
    # the five given points' fit lands within a few degrees of that truth
    five = [list(pose.NAMES).index(n) for n in pose.FIT_NAMES]
    ids = pose.vertex_table(model, "model")[five]
    for rec, t in zip(records, truth):
        pts = np.array([rec.points[n] for n in pose.FIT_NAMES])
        got = pose.angles(pts, ids, model, pose.LandmarkFitConfig().eta)
        assert abs(got[1] - t[1]) < 4


def test_synthetic_truth_is_the_drawn_pose():
    from core.fitting.synthesis import colour_model_or_standin
    from core.training.cnn import fit_records
    from core.training.synthetic_crops import background_photos, render_face
    records, truth = pose.synthetic_true_records(2, 1000)
    model = load_model()
    r = render_face(model, colour_model_or_standin(model), np.random.default_rng([1000, 1]),
                    photos=background_photos(fit_records(), seed=1000))
    np.testing.assert_allclose(truth[1], pose.euler_from_rotation(r.face.pose.rotation))
    np.testing.assert_allclose(records[1].points68, r.points68)
