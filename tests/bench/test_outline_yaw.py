"""bench/outline_yaw.py's leave-one-group-out rows: which outline points they leave out."""

import sys

import numpy as np

from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
import outline_yaw  # noqa: E402


def test_the_groups_left_out_follow_the_yaws_sign():
    config = outline_yaw.INNER_FIT
    base = np.array(config.outline_variance)
    for yaw, far, near in ((25.0, range(10, 17), range(7)), (-25.0, range(7), range(10, 17))):
        for group, out in (("far", far), ("near", near), ("chin", range(7, 10))):
            v = np.array(outline_yaw.left_out_variance(config, group, yaw))
            want = base.copy()
            want[list(out)] = outline_yaw.LEFT_OUT
            assert np.array_equal(v, want), (yaw, group)
    rows = outline_yaw.row_configs({"outline_turn": (20.0, 10.0)})
    assert rows["51 points"][0].outline == "off" and rows["51 + outline"][0] == config
    assert rows["option"][0].outline_turn == (20.0, 10.0)


def test_the_jaws_error_is_that_after_the_faces_alignment():
    """A similarity copy of a shape is 0 mm from it at the jaw; a jaw moved by 1 mm alone (the
    face region otherwise the same) is about 1 mm off there."""
    from core.model.camera import rotation_from_euler
    rng = np.random.default_rng(0)
    X = rng.normal(0, 5, (400, 3))
    face, jaw = np.arange(400), np.arange(20)
    Y = 1.3 * X @ rotation_from_euler(10.0, -25.0, 5.0).T + [1.0, -2.0, 3.0]
    assert outline_yaw.jaw_error_mm(Y, X, face, jaw) < 1e-9
    Z = X.copy()
    Z[jaw, 0] += 0.1                                                    # 1 mm, cm units
    assert 0.9 < outline_yaw.jaw_error_mm(Z, X, face, jaw) < 1.0
