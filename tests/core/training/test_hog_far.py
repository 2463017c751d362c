"""The far pose filter of the HOG stage (``core.training.hog_detector --far-split Y``, an
option, off by default; issue 19, session 20): off, the poses, their mirror flags and the
positives are today's; on, the turned faces of |yaw| >= Y go to a pose of their own, "far",
after the others, mirrored as the turned ones, with the same rows and random draws; the
option shows in the recorded command only when on."""

import argparse

import numpy as np
import pytest

from core.detection.proposals import Pyramid
from core.training import hog_detector as hd

from hog_toy_faces import toy_faces


def _points(offset):
    """68 points with the eyes' outer corners 40 px apart and the nose tip ``offset`` eye
    distances right of their midpoint (the yaw proxy; the eye line level: no roll)."""
    p = np.zeros((68, 2))
    p[36], p[45], p[30] = (40, 50), (80, 50), (60 + 40 * offset, 70)
    return p


@pytest.mark.parametrize("offset, off, on", [
    (0.05, ("frontal", None), ("frontal", None)),
    (-0.05, ("frontal", None), ("frontal", None)),
    (0.2, ("turned", False), ("turned", False)),
    (-0.2, ("turned", True), ("turned", True)),
    (0.4, ("turned", False), ("far", False)),
    (-0.4, ("turned", True), ("far", True)),
])
def test_the_split_by_yaw(offset, off, on):
    p = _points(offset)
    assert hd.yaw(p) == pytest.approx(offset)
    assert hd.pose_of(p) == off                       # today's split: the option off
    assert hd.pose_of(p, far_split=0.0) == off
    assert hd.pose_of(p, far_split=0.25) == on
    # the roll split acts on frontal faces only, the far split on turned ones only
    assert hd.pose_of(p, 8.0, 0.25) == on


def test_the_poses_and_their_mirror_flags():
    names, mirror = hd.poses()
    assert names == ("frontal", "turned") and mirror.tolist() == [0, 1]   # today's file
    names, mirror = hd.poses(far_split=0.25)
    assert names == ("frontal", "turned", "far") and mirror.tolist() == [0, 1, 1]
    names, mirror = hd.poses(8.0)
    assert names == ("frontal", "tilted", "turned") and mirror.tolist() == [0, 1, 1]
    names, mirror = hd.poses(8.0, 0.25)
    assert names == ("frontal", "tilted", "turned", "far") and mirror.tolist() == [0, 1, 1, 1]
    assert mirror.dtype == np.uint8


def _faces(rng, offsets):
    """Toy faces whose nose tips sit ``offsets`` eye distances off the eyes' midpoint."""
    faces = toy_faces(rng, len(offsets))
    for (_, p, _), offset in zip(faces, offsets):
        p[30, 0] = (p[36, 0] + p[45, 0]) / 2 + offset * (p[45, 0] - p[36, 0])
    return faces


def _todays_positives(faces, rng, copies=3):
    """The positives as drawn before the option: turned faces (|yaw| >= 0.1) one way,
    frontal faces with their mirror images."""
    out = {"frontal": [], "turned": []}
    for grey, p68, window in faces:
        pyr = Pyramid(grey)
        x, y, side = hd.face_box(window)
        yw = hd.yaw(p68)
        step = hd.hog.STRIDE * side * hd.hog.CONTEXT / hd.hog.template_side()
        for c in range(copies):
            k = np.exp(rng.uniform(-np.log(1.1), np.log(1.1))) if c else 1.0
            dx, dy = rng.uniform(-1, 1, 2) * step if c else (0.0, 0.0)
            args = (pyr, x + side / 2 + dx, y + side / 2 + dy, side * k)
            if abs(yw) >= 0.1:
                out["turned"].append(hd.patch_features(*args, mirror=yw < 0))
            else:
                out["frontal"] += [hd.patch_features(*args), hd.patch_features(*args,
                                                                              mirror=True)]
    return {k: np.array(v) for k, v in out.items()}


OFFSETS = (0.0, 0.2, -0.15, 0.05, 0.4, -0.45)


def test_off_the_positives_are_todays():
    faces = _faces(np.random.default_rng(5), OFFSETS)
    new = hd.positives(faces, np.random.default_rng(7))
    old = _todays_positives(faces, np.random.default_rng(7))
    assert list(new) == ["frontal", "turned"]
    for pose in old:
        np.testing.assert_array_equal(new[pose], old[pose])
    assert len(new["turned"]) == 4 * 3 and len(new["frontal"]) == 2 * 3 * 2


def test_on_the_far_faces_rows_move_to_their_own_pose():
    faces = _faces(np.random.default_rng(5), OFFSETS)
    off = hd.positives(faces, np.random.default_rng(7))
    on = hd.positives(faces, np.random.default_rng(7), far_split=0.25)
    assert list(on) == ["frontal", "turned", "far"]
    np.testing.assert_array_equal(on["frontal"], off["frontal"])
    # faces 1, 2 are turned, 4, 5 far: the same rows (the same draws), split in face order
    assert len(on["turned"]) == 2 * 3 and len(on["far"]) == 2 * 3
    np.testing.assert_array_equal(np.concatenate([on["turned"], on["far"]]), off["turned"])


def test_the_option_shows_in_the_command_only_when_on():
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, far_split=0.0)
    shipped = ("python -m core.training.hog_detector --seeds 0,1 --C 0.01 --displaced 4 "
               "--rounds 3 --roll-split 0.0 --mined 80000")
    assert hd._command(args, [0, 1]) == shipped
    on = argparse.Namespace(**{**vars(args), "far_split": 0.25})
    assert hd._command(on, [0, 1]) == shipped + " --far-split 0.25"
    # the parser's default is off
    assert hd.FAR_SPLIT == 0.0
