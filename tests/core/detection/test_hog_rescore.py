"""The HOG path's re-scorer (detector format 5; issue 19, session 14): the features of a box's
filter square are what the filter sees at that place, the re-scorer reads the box's square and
the square RESCORE_CONTEXT times as large, Platt's E term takes its score, files without it
score as before, and core.training.hog_detector fits it on the path's own proposals."""

import argparse

import numpy as np
import pytest

from conftest import SMOKE
from core.detection import hog, hog_proposals
from core.detection.detection import DetectionConfig, Detector
from core.detection.proposals import Pyramid
from core.io.images import read_image
from core.training import hog_detector as hd
from hog_stand_ins import StandInRows

CONFIG = DetectionConfig(proposals="hog", roll_angles=(), mirror=False)
RESCORER = ("hog_rescore_w", "hog_rescore_b")


def _without_rescorer(det):
    """The detector's arrays as a format 4 file holds them: no re-scorer, Platt's four."""
    plain = {k: v for k, v in det.arrays.items() if k not in RESCORER}
    plain["platt_hog"] = np.asarray(det.arrays["platt_hog"])[:4]
    return Detector(plain, det.meta)


def _with_rescorer(det, rng, E=-0.8):
    T = det.hog_template_
    arrays = dict(det.arrays, hog_rescore_w=rng.normal(0, 0.05, (2, T, T, hog.BINS))
                  .astype(np.float32), hog_rescore_b=np.float32(0.3),
                  platt_hog=np.r_[np.asarray(det.arrays["platt_hog"])[:4], E].astype(np.float32))
    return Detector(arrays, det.meta)


def test_square_features_are_the_filters_view_at_its_anchor(rng):
    """At one original px per level px the square's features are the level's own features
    at the anchor where the filter's square lies (the margin holds every block they need),
    so a filter's response there is the weights times them."""
    grey = (rng.uniform(0, 255, (160, 200)) * np.linspace(0.5, 1, 200)).astype(np.float32)
    T = hog.TEMPLATE
    box = hog.template_side(T) / hog.CONTEXT            # s = 1: the level is the image
    cx, cy = 100.0, 84.0
    got = hog.square_features(Pyramid(grey), cx, cy, box)
    F = hog.hog_features(grey)
    k = hog.CELL // hog.STRIDE
    i, j = int(cy - hog.template_side(T) / 2) // hog.STRIDE, int(cx - hog.template_side(T) / 2) // hog.STRIDE
    np.testing.assert_allclose(got, F[i:i + T * k:k, j:j + T * k:k], atol=1e-6)
    W = rng.normal(0, 1, (1, T, T, hog.BINS)).astype(np.float32)
    R = hog.responses(F, W, np.zeros(1, np.float32))[0]
    assert abs(R[i, j] - float((W[0] * got).sum())) < 1e-3
    # Mirrored: the mirrored patch's features.
    assert not np.allclose(hog.square_features(Pyramid(grey), cx, cy, box, mirror=True), got)


def test_the_rescorers_features_are_the_box_and_the_larger_square(det):
    grey = read_image(SMOKE / "eos_lfpw" / "image_0010.png")[..., 1].astype(np.float32)
    pyramid = Pyramid(grey)
    boxes = [(120.0, 90.0, 80.0, 80.0), (10.0, 20.0, 40.0, 40.0)]
    F = det.hog_features_of(pyramid, boxes)
    T = det.hog_template_
    assert F.shape == (2, 2, T, T, hog.BINS) and F.dtype == np.float32
    for f, (x, y, side, _) in zip(F, boxes):
        np.testing.assert_array_equal(f[0], hog.square_features(pyramid, x + side / 2,
                                                                 y + side / 2, side, T))
        np.testing.assert_array_equal(f[1], hog.square_features(
            pyramid, x + side / 2, y + side / 2, hog_proposals.RESCORE_CONTEXT * side, T))


def test_probability_takes_the_rescorers_score(det, rng, monkeypatch):
    d, n = rng.normal(-0.3, 0.6, 100), rng.integers(1, 9, 100).astype(float)
    r, s = rng.normal(0.8, 0.3, 100), rng.normal(0, 2, 100)
    plain = {k: v for k, v in det.arrays.items() if k != "hog_floor"}
    with_e = _with_rescorer(Detector(plain, det.meta), rng)
    a, b, c = with_e.platt_hog_
    D, E = with_e.platt_hog_response_, with_e.platt_hog_rescore_
    assert E == pytest.approx(-0.8)
    z = a * d + b + c * np.log(n) + D * r
    np.testing.assert_allclose(with_e.hog_probability(d, n, r, s), 1 / (1 + np.exp(z + E * s)),
                               rtol=1e-6)
    # HOG_RESCORE off: the E term is left out, as without a re-scorer.
    monkeypatch.setattr(hog_proposals, "HOG_RESCORE", False)
    np.testing.assert_allclose(with_e.hog_probability(d, n, r, s), 1 / (1 + np.exp(z)),
                               rtol=1e-6)
    grey = rng.uniform(0, 255, (50, 60)).astype(np.float32)
    assert not with_e.hog_rescores(Pyramid(grey), [(5.0, 5.0, 30.0, 30.0)]).any()


def test_scored_proposals_are_the_candidates_with_their_probability(det, rng):
    image = read_image(SMOKE / "eos_lfpw" / "image_0010.png")
    grey = image[..., 1].astype(np.float32)
    rescored = _with_rescorer(det, rng)
    cands = rescored.hog_candidates(grey, CONFIG)
    assert cands and all(len(c) == 5 for c in cands)
    pyramid = Pyramid(grey)
    np.testing.assert_allclose([c[4] for c in cands],
                               rescored.hog_rescores(pyramid, [c[0] for c in cands]), rtol=1e-6)
    expected = hog_proposals._outside_better(
        [(box, d, n, r, float(rescored.hog_probability(d, n, r, q))) for box, d, n, r, q in cands])
    got = rescored.hog_scored(grey, CONFIG)
    assert len(got) == len(expected)
    for g, e in zip(got, expected):
        np.testing.assert_array_equal(g[0], e[0])
        assert g[1:] == e[1:]


def test_a_file_without_the_rescorer_scores_as_before(det):
    """A format 4 file: every candidate's score is 0 and the probability is Platt's four
    terms (E unused)."""
    old = _without_rescorer(det)
    assert old.hog_rescore_ is None and old.platt_hog_rescore_ == 0.0
    grey = read_image(SMOKE / "eos_lfpw" / "image_0010.png")[..., 1].astype(np.float32)
    cands = old.hog_candidates(grey, CONFIG)
    assert cands and all(c[4] == 0.0 for c in cands)
    a, b, c = old.platt_hog_
    for box, d, n, r, p in old.hog_scored(grey, CONFIG):
        assert p == pytest.approx(1 / (1 + np.exp(a * d + b + c * np.log(n)
                                                  + old.platt_hog_response_ * r)), abs=1e-9) \
            or p == 0.0


def test_fit_rescorer_ranks_its_own_training_proposals(det):
    """Fitted on the path's proposals of a few training people's photos, the re-scorer's
    score ranks their faces above the other boxes, and a second fit gives the same arrays."""
    from core.training.datasets import calibration_split
    from core.training.detector_common import load_faces
    faces = load_faces(calibration_split()[0][:40:2])
    old = _without_rescorer(det)
    X, y, owner = hd.proposal_rows(old, faces, CONFIG)
    assert len(X) == len(y) == len(owner) and y.any() and (~y).any()
    w, b, info = hd.fit_rescorer(old, faces, CONFIG, C=0.1)
    assert w.shape == (2, old.hog_template_, old.hog_template_, hog.BINS)
    assert info == {"C": 0.1, "sides": [1.0, 2.0], "proposals": len(y), "faces": int(y.sum())}
    s = X.reshape(len(X), -1) @ w.ravel() + b
    assert s[y].mean() > s[~y].mean() + 1.0
    w2, b2, _ = hd.fit_rescorer(old, faces, CONFIG, C=0.1)
    np.testing.assert_array_equal(w, w2)
    assert b == b2


def test_with_hog_writes_the_rescorer_only_when_given(det):
    base = {k: v for k, v in det.arrays.items() if not k.startswith(("hog_", "platt_hog"))}
    w, b = det.arrays["hog_w"], det.arrays["hog_b"]
    d0, a0 = hd.with_hog(base, w, b)
    assert not set(RESCORER) & set(a0) and d0.hog_rescore_ is None
    T = w.shape[1]
    d1, a1 = hd.with_hog(base, w, b, rescore=(np.ones((2, T, T, hog.BINS)), 0.5))
    assert a1["hog_rescore_w"].dtype == np.float32 and float(a1["hog_rescore_b"]) == 0.5
    assert d1.hog_rescore_ is not None


def test_the_rescorer_and_platt_all_are_options_named_only_when_on():
    assert hd.RESCORE_C == 0.0 and hd.PLATT_ALL is False          # off by default
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, rescore_c=0.0, platt_all=False)
    assert "--rescore-c" not in hd._command(args, [0, 1])
    assert "--platt-all" not in hd._command(args, [0, 1])
    on = argparse.Namespace(**{**vars(args), "rescore_c": 0.1})
    assert hd._command(on, [0, 1]).endswith(" --mined 80000 --rescore-c 0.1")
    every = argparse.Namespace(**{**vars(args), "platt_all": True})
    assert hd._command(every, [0, 1]).endswith(" --mined 80000 --platt-all")


def test_platt_all_fits_on_every_scored_proposal(monkeypatch):
    """fit_hog_platt's rows: with ``every`` all candidates, else hog_scored's (as the
    shipped files were fitted)."""
    seen = []
    monkeypatch.setattr(hd, "fit_platt_features", lambda F, y: seen.append(len(F)) or (0,) * 4)
    monkeypatch.setattr(hd, "box_holds", lambda box, corners: False)
    rows = [(np.array([0.0, 0.0, 10, 10]), 1.0, 1.0, 0.5),
            (np.array([50.0, 0.0, 10, 10]), 0.5, 1.0, 0.5),
            (np.array([0.0, 50.0, 10, 10]), 0.2, 1.0, 0.5)]
    faces = [(None, np.zeros((68, 2)), None)]
    hd.fit_hog_platt(StandInRows(rows), faces, CONFIG)
    hd.fit_hog_platt(StandInRows(rows), faces, CONFIG, every=True)
    assert seen == [2, 3]


def test_the_rescorers_squares_are_the_files_or_the_default(det, rng):
    base = {k: v for k, v in det.arrays.items() if not k.startswith(("hog_", "platt_hog"))}
    w, b = det.arrays["hog_w"], det.arrays["hog_b"]
    T = w.shape[1]
    d2, a2 = hd.with_hog(base, w, b, rescore=(np.ones((2, T, T, hog.BINS)), 0.5, (1.0, 2.0)))
    assert "hog_rescore_sides" not in a2 and d2.hog_rescore_sides_ == (1.0, 2.0)
    d1, a1 = hd.with_hog(base, w, b, rescore=(np.ones((1, T, T, hog.BINS)), 0.5, (1.0,)))
    assert a1["hog_rescore_sides"].tolist() == [1.0] and d1.hog_rescore_sides_ == (1.0,)
    grey = rng.uniform(0, 255, (120, 160)).astype(np.float32)
    pyramid = Pyramid(grey)
    boxes = [(30.0, 20.0, 60.0, 60.0)]
    F1 = d1.hog_features_of(pyramid, boxes)
    assert F1.shape == (1, 1, T, T, hog.BINS)
    np.testing.assert_array_equal(F1[0, 0], d2.hog_features_of(pyramid, boxes)[0, 0])
    np.testing.assert_allclose(d1.hog_rescores(pyramid, boxes), F1.sum() + 0.5, rtol=1e-5)


def test_the_squares_are_named_in_the_command_only_when_not_the_default():
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, rescore_c=0.1, rescore_sides="1,2")
    assert hd._command(args, [0, 1]).endswith(" --rescore-c 0.1")
    one = argparse.Namespace(**{**vars(args), "rescore_sides": "1"})
    assert hd._command(one, [0, 1]).endswith(" --rescore-c 0.1 --rescore-sides 1")
    off = argparse.Namespace(**{**vars(args), "rescore_c": 0.0, "rescore_sides": "1"})
    assert "--rescore" not in hd._command(off, [0, 1])


def test_turned_view_carries_the_points_onto_the_canvas(rng):
    grey = rng.uniform(0, 50, (90, 130)).astype(np.float32)
    grey[30, 40] = 1000.0
    for angle in (-8.0, 6.0):
        canvas, (q,) = hd.turned_view(grey, [(40.0, 30.0)], angle)
        y, x = np.unravel_index(np.argmax(canvas), canvas.shape)
        assert canvas.shape != grey.shape and np.hypot(x - q[0], y - q[1]) <= 1.0


def test_copy_view_is_the_detectors_copy_that_turns_a_rolled_photo_back(rng):
    """copy_view rolls the photo by ``roll`` on a black canvas and takes the detector's copy
    of that sign (-30 / +30): two points level in the photo end within the copy's residual
    5 degrees of level, carried where the bright pixels are, with the rolled photo's
    smallest face."""
    grey = rng.uniform(0, 50, (120, 140)).astype(np.float32)
    grey[60, 40] = grey[60, 100] = 1000.0
    config = DetectionConfig(proposals="hog", roll_angles=(), mirror=False)
    for roll in (25.0, -25.0):
        canvas, q, cfg = hd.copy_view(grey, [(40.0, 60.0), (100.0, 60.0)], roll, config)
        tilt = np.degrees(np.arctan2(q[1, 1] - q[0, 1], q[1, 0] - q[0, 0]))
        assert abs(abs(tilt) - 5.0) < 0.5
        for x, y in q:
            near = canvas[int(round(y)) - 1:int(round(y)) + 2, int(round(x)) - 1:int(round(x)) + 2]
            assert near.max() > 200.0
        rolled, _ = hd.rolled_view(grey, [(40.0, 60.0)], roll)
        assert cfg.min_face_fraction == 0.0
        assert cfg.min_face == max(config.min_face, config.min_face_fraction * min(rolled.shape))
        assert canvas.shape[0] > rolled.shape[0] > grey.shape[0]


def test_platt_copies_adds_every_proposal_of_the_copies(monkeypatch):
    """fit_hog_platt with ``copies``: the photo's rows as before, and every candidate of each
    photo's copy (copy_view, rolled +copies and -copies in turn)."""
    seen, rolls = [], []
    monkeypatch.setattr(hd, "fit_platt_features", lambda F, y: seen.append(len(F)) or (0,) * 4)
    monkeypatch.setattr(hd, "box_holds", lambda box, corners: False)
    monkeypatch.setattr(hd, "copy_view", lambda g, p, roll, c: rolls.append(roll) or (g, p, c))
    rows = [(np.array([0.0, 0.0, 10, 10]), 1.0, 1.0, 0.5),
            (np.array([50.0, 0.0, 10, 10]), 0.5, 1.0, 0.5),
            (np.array([0.0, 50.0, 10, 10]), 0.2, 1.0, 0.5)]
    faces = [(None, np.zeros((68, 2)), None)] * 2
    hd.fit_hog_platt(StandInRows(rows), faces, CONFIG)
    hd.fit_hog_platt(StandInRows(rows), faces, CONFIG, copies=25.0)
    assert seen == [4, 4 + 6] and rolls == [25.0, -25.0]


def test_the_copies_options_are_off_and_named_only_when_on():
    assert hd.RESCORE_COPIES == 0.0 and hd.PLATT_COPIES == 0.0
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, rescore_c=0.1, rescore_sides="1,2",
                              rescore_copies=0.0, platt_copies=0.0)
    assert hd._command(args, [0, 1]).endswith(" --rescore-c 0.1")
    on = argparse.Namespace(**{**vars(args), "rescore_copies": 25.0, "platt_copies": 25.0})
    assert hd._command(on, [0, 1]).endswith(
        " --rescore-c 0.1 --rescore-copies 25.0 --platt-copies 25.0")
    off = argparse.Namespace(**{**vars(args), "rescore_c": 0.0, "rescore_copies": 25.0})
    assert "--rescore" not in hd._command(off, [0, 1])
