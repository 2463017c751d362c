"""The HOG probability split by the SVM decision (detector format 6; issue 19, session 15):
at and above the file's ``hog_platt_split`` the four-input sigmoid fitted without the
re-scorer (``platt_hog_high``), below it the re-scorer's; files without it score as before,
HOG_SPLIT replaces the split for a run, and core.training.hog_detector writes it only with
``--platt-split`` and a re-scorer."""

import argparse

import numpy as np
import pytest

from core.detection import hog, hog_proposals
from core.detection.detection import DetectionConfig, Detector
from core.training import hog_detector as hd
from hog_stand_ins import StandInRows

CONFIG = DetectionConfig(proposals="hog", roll_angles=(), mirror=False)
HIGH = (-3.6, 2.5, -0.2, -3.5)
FIVE = (-2.7, 2.3, 0.3, -3.1, -0.8)


def _split(det, rng, split=-0.1):
    """The shipped arrays with a random re-scorer, Platt's five FIVE and the split."""
    T = det.hog_template_
    plain = {k: v for k, v in det.arrays.items() if k != "hog_floor"}
    arrays = dict(plain, hog_rescore_w=rng.normal(0, 0.05, (2, T, T, hog.BINS))
                  .astype(np.float32), hog_rescore_b=np.float32(0.3),
                  platt_hog=np.array(FIVE, np.float32),
                  platt_hog_high=np.array(HIGH, np.float32), hog_platt_split=np.float32(split))
    return Detector(arrays, det.meta)


def _sigmoid(theta, d, n, r, s=None):
    a, b, c, D = theta[:4]
    z = a * d + b + c * np.log(n) + D * r + (0.0 if s is None else theta[4] * s)
    return 1 / (1 + np.exp(z))


@pytest.fixture
def rows(rng):
    d = rng.normal(-0.2, 0.6, 200)
    return (d, rng.integers(1, 9, 200).astype(float), rng.normal(0.8, 0.3, 200),
            rng.normal(0, 2, 200))


def test_the_four_input_sigmoid_at_and_above_the_split_only(det, rng, rows):
    split = _split(det, rng)
    d, n, r, s = rows
    assert split.platt_hog_high_ == pytest.approx(HIGH) and split.hog_platt_split_ == \
        pytest.approx(-0.1)
    f32 = lambda t: tuple(float(np.float32(v)) for v in t)
    expected = np.where(d >= float(np.float32(-0.1)), _sigmoid(f32(HIGH), d, n, r),
                        _sigmoid(f32(FIVE), d, n, r, s))
    got = split.hog_probability(d, n, r, s)
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    # Both sides occur, and they differ: the test can fail.
    assert (d >= -0.1).any() and (d < -0.1).any()
    assert not np.allclose(_sigmoid(f32(HIGH), d, n, r), _sigmoid(f32(FIVE), d, n, r, s))


def test_the_constant_replaces_the_split_and_the_rescorer_off_takes_the_four(det, rng, rows,
                                                                             monkeypatch):
    split = _split(det, rng)
    d, n, r, s = rows
    f32 = lambda t: tuple(float(np.float32(v)) for v in t)
    monkeypatch.setattr(hog_proposals, "HOG_SPLIT", np.inf)
    np.testing.assert_allclose(split.hog_probability(d, n, r, s),
                               _sigmoid(f32(FIVE), d, n, r, s), rtol=1e-9)
    monkeypatch.setattr(hog_proposals, "HOG_SPLIT", -np.inf)
    np.testing.assert_allclose(split.hog_probability(d, n, r, s),
                               _sigmoid(f32(HIGH), d, n, r), rtol=1e-9)
    monkeypatch.setattr(hog_proposals, "HOG_SPLIT", None)
    monkeypatch.setattr(hog_proposals, "HOG_RESCORE", False)
    np.testing.assert_allclose(split.hog_probability(d, n, r, s),
                               _sigmoid(f32(HIGH), d, n, r), rtol=1e-9)


def test_a_file_without_the_split_scores_as_before(det, rng, rows):
    split = _split(det, rng)
    without = Detector({k: v for k, v in split.arrays.items()
                        if k not in ("platt_hog_high", "hog_platt_split")}, det.meta)
    assert without.platt_hog_high_ is None and without.hog_platt_split_ is None
    d, n, r, s = rows
    f32 = lambda t: tuple(float(np.float32(v)) for v in t)
    np.testing.assert_allclose(without.hog_probability(d, n, r, s),
                               _sigmoid(f32(FIVE), d, n, r, s), rtol=1e-9)
    assert det.platt_hog_high_ is None or "platt_hog_high" in det.arrays


def test_with_hog_writes_the_split_only_when_given(det):
    base = {k: v for k, v in det.arrays.items() if not k.startswith(("hog_", "platt_hog"))}
    w, b = det.arrays["hog_w"], det.arrays["hog_b"]
    _, plain = hd.with_hog(base, w, b)
    assert "platt_hog_high" not in plain and "hog_platt_split" not in plain
    d2, a2 = hd.with_hog(base, w, b, high=(HIGH, -0.1))
    assert a2["platt_hog_high"].dtype == np.float32 and a2["platt_hog_high"].shape == (4,)
    assert float(a2["hog_platt_split"]) == pytest.approx(-0.1)
    assert d2.platt_hog_high_ == pytest.approx(HIGH)


def test_the_split_is_off_and_named_only_with_a_rescorer():
    assert hd.PLATT_SPLIT is None
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, rescore_c=0.1, rescore_sides="1,2",
                              rescore_copies=25.0, platt_split=None)
    assert "--platt-split" not in hd._command(args, [0, 1])
    on = argparse.Namespace(**{**vars(args), "platt_split": -0.1})
    assert hd._command(on, [0, 1]).endswith(" --rescore-copies 25.0 --platt-split -0.1")
    off = argparse.Namespace(**{**vars(args), "rescore_c": 0.0, "platt_split": -0.1})
    assert "--platt-split" not in hd._command(off, [0, 1])
    with pytest.raises(SystemExit):
        hd.main(["--platt-split", "-0.1"])


def test_platt_rows_carry_their_face_and_fit_hog_platt_fits_them(monkeypatch):
    monkeypatch.setattr(hd, "box_holds", lambda box, corners: box[0] == 0.0)
    rows = [(np.array([0.0, 0.0, 10, 10]), 1.0, 2.0, 0.5),
            (np.array([50.0, 0.0, 10, 10]), 0.5, 1.0, 0.7),
            (np.array([0.0, 50.0, 10, 10]), 0.2, 1.0, 0.9)]
    faces = [(None, np.zeros((68, 2)), None)] * 2
    F, y, owner = hd.platt_rows(StandInRows(rows), faces, CONFIG, every=True)
    assert F.shape == (6, 3) and owner.tolist() == [0, 0, 0, 1, 1, 1]
    np.testing.assert_allclose(F[:3], [[1.0, np.log(2.0), 0.5], [0.5, 0.0, 0.7],
                                       [0.2, 0.0, 0.9]])
    assert y.tolist() == [True, False, True] * 2
    seen = []
    monkeypatch.setattr(hd, "fit_platt_features", lambda F, y: seen.append(F.copy()) or (0,) * 4)
    hd.fit_hog_platt(StandInRows(rows), faces, CONFIG)
    assert seen[0].shape == (4, 3)          # hog_scored's two rows a photo


def test_a_files_inner_grid_runs_unless_the_constant_says_otherwise(det, monkeypatch):
    """The inner search's grid from the file (format 6, ``hog_inner_*``), HOG_INNER False
    off, a grid in HOG_INNER instead of the file's; with_hog writes it only when given."""
    base = {k: v for k, v in det.arrays.items() if not k.startswith(("hog_", "platt_hog"))}
    w, b = det.arrays["hog_w"], det.arrays["hog_b"]
    plain, a0 = hd.with_hog(base, w, b)
    assert not set(hog_proposals.INNER_ARRAYS) & set(a0) and plain.inner_grid() is None
    grid = hog_proposals.INNER_GRID
    inner, a1 = hd.with_hog(base, w, b, inner=grid)
    assert all(a1[k].dtype == np.float32 for k in hog_proposals.INNER_ARRAYS)
    got = inner.inner_grid()
    assert len(got) == 3 and all(np.allclose(g, e, atol=1e-7) for g, e in zip(got, grid))
    monkeypatch.setattr(hog_proposals, "HOG_INNER", False)
    assert inner.inner_grid() is None
    other = ((0.6,), (0.0,), (0.25,))
    monkeypatch.setattr(hog_proposals, "HOG_INNER", other)
    assert inner.inner_grid() == other and plain.inner_grid() == other


def test_inner_is_off_and_named_only_when_on():
    assert hd.INNER is False
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, rescore_c=0.0, inner=False)
    assert "--inner" not in hd._command(args, [0, 1])
    on = argparse.Namespace(**{**vars(args), "inner": True})
    assert hd._command(on, [0, 1]).endswith(" --mined 80000 --inner")
