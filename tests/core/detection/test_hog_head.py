"""Head-part negatives of the HOG training (core.training.hog_detector.head_negatives,
``--head``): the squares lie on the ears / sides of the head beyond the jaw's ends and on the
hair above, at the face box's size, away from the face box; off by default."""

import argparse

import numpy as np
import pytest

from core.detection import hog
from core.detection.proposals import box_overlap
from core.training import hog_detector as hd
from core.training.detector_common import CORNERS
from core.training.face_boxes import box_holds


@pytest.fixture(scope="module")
def faces():
    from core.training.datasets import faces68, person_split
    from core.training.detector_common import load_faces
    train, _ = person_split(faces68())
    fit, _ = person_split(train, validation_fraction=0.15, salt="likeness-calibration")
    return load_faces(fit[:12])


def test_the_squares_lie_on_the_head_beyond_the_face(faces):
    feats, squares, owner, kinds = hd.head_negatives(faces, np.random.default_rng(0), 6,
                                                     windows=True)
    assert feats.shape == (len(squares), hog.TEMPLATE, hog.TEMPLATE, hog.BINS)
    assert len(squares) >= 0.8 * 6 * len(faces)
    assert set(kinds.tolist()) == {0, 1, 2}
    for (cx, cy, s), f, kind in zip(squares, owner, kinds):
        grey, p68, window = faces[f]
        x, y, side = hd.face_box(window)
        sq = [cx - s / 2, cy - s / 2, s, s]
        # the face box's size, away from it as the mining's negatives are
        assert 1 / 1.15 - 1e-9 <= s / side <= 1.15 + 1e-9
        assert box_overlap(np.r_[x, y, side, side], [sq])[0][0] < 0.3
        assert not box_holds(sq, p68[CORNERS])
        assert 0 <= cx < grey.shape[1] and 0 <= cy < grey.shape[0]
        across = (p68[16] - p68[0]) / np.linalg.norm(p68[16] - p68[0])
        down = np.array([-across[1], across[0]])
        c = np.array([cx, cy])
        if kind == 0:      # beyond point 0's jaw end, outward, and not above it
            assert np.dot(c - p68[0], -across) >= 0.1 * side - 1e-6
            assert -1e-6 <= np.dot(c - p68[0], down) <= 0.3 * side + 1e-6
        elif kind == 1:
            assert np.dot(c - p68[16], across) >= 0.1 * side - 1e-6
            assert -1e-6 <= np.dot(c - p68[16], down) <= 0.3 * side + 1e-6
        else:              # above the face box's centre by more than half a side
            assert np.dot(c - [x + side / 2, y + side / 2], -down) >= 0.55 * side - 1e-6


def test_seeded(faces):
    a = hd.head_negatives(faces[:4], np.random.default_rng(5), 3)
    b = hd.head_negatives(faces[:4], np.random.default_rng(5), 3)
    c = hd.head_negatives(faces[:4], np.random.default_rng(6), 3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_the_features_are_those_of_the_square(faces):
    """Each square's features are patch_features of it (either way round)."""
    from core.detection.proposals import Pyramid
    feats, squares, owner, _ = hd.head_negatives(faces[:2], np.random.default_rng(1), 3,
                                                 windows=True)
    for F, (cx, cy, s), f in zip(feats, squares, owner):
        pyr = Pyramid(faces[f][0])
        ways = [hd.patch_features(pyr, cx, cy, s, mirror=m) for m in (False, True)]
        assert any(np.array_equal(F, w) for w in ways)


def test_off_by_default_and_named_in_the_command_only_when_on(monkeypatch):
    assert hd.HEAD == 0
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, head=0)
    assert "--head" not in hd._command(args, [0, 1])
    assert hd._command(argparse.Namespace(**{**vars(args), "head": 6}), [0, 1]).endswith(
        " --mined 80000 --head 6")

    def refuse(*a, **k):
        raise AssertionError("head_negatives called with head 0")

    monkeypatch.setattr(hd, "head_negatives", refuse)
    stop = RuntimeError("stop after the negatives")

    def fit_filters(pos, neg, seed, C):
        raise stop

    monkeypatch.setattr(hd, "fit_filters", fit_filters)
    monkeypatch.setattr(hd, "positives", lambda *a, **k: {"frontal": np.zeros((1, 1))})
    monkeypatch.setattr(hd, "random_negatives", lambda *a, **k: np.zeros((0, hog.TEMPLATE,
                                                                          hog.TEMPLATE, hog.BINS)))
    monkeypatch.setattr(hd, "cbcl19", lambda: {"train_nonfaces": np.zeros((300, 19, 19))})
    monkeypatch.setattr(hd, "displaced_negatives", lambda *a, **k: np.zeros(
        (0, hog.TEMPLATE, hog.TEMPLATE, hog.BINS)))
    with pytest.raises(RuntimeError):
        hd.train_filters([], {}, quick=True, say=lambda *a: None)
    with pytest.raises(AssertionError):
        hd.train_filters([], {}, quick=True, say=lambda *a: None, head=3)


def test_the_ear_squares_are_ear_sized_beyond_the_jaw_ends(faces):
    feats, squares, owner, kinds = hd.ear_negatives(faces, np.random.default_rng(0), 4,
                                                    windows=True)
    assert feats.shape == (len(squares), hog.TEMPLATE, hog.TEMPLATE, hog.BINS)
    assert len(squares) >= 0.8 * 4 * len(faces) and set(kinds.tolist()) == {0, 1}
    for (cx, cy, s), f, kind in zip(squares, owner, kinds):
        grey, p68, window = faces[f]
        side = hd.face_box(window)[2]
        assert 0.2 - 1e-9 <= s / side <= 0.5 + 1e-9
        assert not box_holds([cx - s / 2, cy - s / 2, s, s], p68[CORNERS])
        across = (p68[16] - p68[0]) / np.linalg.norm(p68[16] - p68[0])
        down = np.array([-across[1], across[0]])
        end = p68[16 if kind else 0]
        out = np.dot([cx, cy] - end, across if kind else -across)
        assert 0.05 * side - 1e-6 <= out <= 0.35 * side + 1e-6
        assert -0.1 * side - 1e-6 <= np.dot([cx, cy] - end, down) <= 0.3 * side + 1e-6


def test_ears_off_by_default_and_named_only_when_on():
    assert hd.EARS == 0
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, head=0, ears=0)
    assert "--ears" not in hd._command(args, [0, 1])
    assert hd._command(argparse.Namespace(**{**vars(args), "ears": 8}), [0, 1]).endswith(
        " --mined 80000 --ears 8")
