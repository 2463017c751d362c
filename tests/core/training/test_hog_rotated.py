"""Turned positives for the HOG pose filters (``core.training.hog_detector --rotated N
--rotate DEG``, an option): off, the positives are drawn as before (the same random draws,
the same rows); on, each face gives N more rows per copy kind, from the photo turned about
the face box's centre; the option shows in the recorded command only when on."""

import argparse

import numpy as np

from core.detection.proposals import Pyramid
from core.training import hog_detector as hd

from hog_toy_faces import toy_faces


def _faces(rng, n=3):
    return toy_faces(rng, n)


def _old_positives(faces, rng, copies=3):
    """The positives as drawn before the option (frontal faces, mirrored too)."""
    out = []
    for grey, p68, window in faces:
        pyr = Pyramid(grey)
        x, y, side = hd.face_box(window)
        for c in range(copies):
            k = np.exp(rng.uniform(-np.log(1.1), np.log(1.1))) if c else 1.0
            step = hd.hog.STRIDE * side * hd.hog.CONTEXT / hd.hog.template_side()
            dx, dy = rng.uniform(-1, 1, 2) * step if c else (0.0, 0.0)
            args = (pyr, x + side / 2 + dx, y + side / 2 + dy, side * k)
            out += [hd.patch_features(*args), hd.patch_features(*args, mirror=True)]
    return np.array(out)


def test_off_the_positives_are_drawn_as_before():
    faces = _faces(np.random.default_rng(5))
    assert all(hd.pose_of(p)[0] == "frontal" for _, p, _ in faces)
    new = hd.positives(faces, np.random.default_rng(7))
    np.testing.assert_array_equal(new["frontal"], _old_positives(faces, np.random.default_rng(7)))
    assert len(new["turned"]) == 0


def test_on_each_face_gives_more_rows_from_the_turned_photo():
    faces = _faces(np.random.default_rng(5))
    plain = hd.positives(faces, np.random.default_rng(7))["frontal"]
    more = hd.positives(faces, np.random.default_rng(7), rotated=2, rotate=20.0)["frontal"]
    assert len(more) == len(plain) + 2 * 2 * len(faces)
    # the first face's three copies are drawn first and are as before; its turned rows differ
    np.testing.assert_array_equal(more[:6], plain[:6])
    assert not np.allclose(more[6:10], plain[6:10])


def test_turned_about_turns_about_the_given_point():
    rng = np.random.default_rng(3)
    g = rng.uniform(0, 255, (41, 41)).astype(np.float32)
    np.testing.assert_allclose(hd.turned_about(g, 20, 20, 0.0), g, atol=1e-4)
    # 90 degrees anticlockwise on the screen about the centre: numpy's rot90
    np.testing.assert_allclose(hd.turned_about(g, 20, 20, 90.0), np.rot90(g), atol=1e-3)


def test_the_option_shows_in_the_command_only_when_on():
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, rotated=0, rotate=15.0)
    assert "--rotated" not in hd._command(args, [0, 1])
    on = argparse.Namespace(**{**vars(args), "rotated": 2})
    assert hd._command(on, [0, 1]).endswith(" --mined 80000 --rotated 2 --rotate 15.0")
