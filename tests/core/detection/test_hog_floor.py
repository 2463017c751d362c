"""The HOG path's floor on the SVM decision (hog_floor): the probability is Platt's above it
and 0 below it, files without it have none, HOG_FLOOR overrides it, and
core.training.hog_detector.decision_floor puts it a margin below the lowest decision of a
face found at p >= FLOOR_AT."""

import argparse

import numpy as np
import pytest

from core.detection import hog_proposals
from core.detection.detection import Detection, DetectionConfig, Detector
from core.training import hog_detector as hd
from core.training.detector_common import CORNERS


def test_probability_is_zero_below_the_floor_only(det, rng):
    d = rng.normal(-0.3, 0.6, 200)
    n = rng.integers(1, 9, 200).astype(float)
    r = rng.normal(0.8, 0.3, 200)
    plain = {k: v for k, v in det.arrays.items() if k != "hog_floor"}
    without = Detector(plain, det.meta)
    assert without.hog_floor_ == -np.inf
    a, b, c = without.platt_hog_
    sigmoid = 1 / (1 + np.exp(a * d + b + c * np.log(n) + without.platt_hog_response_ * r))
    np.testing.assert_allclose(without.hog_probability(d, n, r), sigmoid, rtol=1e-6)
    floored = Detector(dict(plain, hog_floor=np.float32(-0.4)), det.meta)
    p = floored.hog_probability(d, n, r)
    below = d < np.float32(-0.4)
    assert below.any() and (~below).any()
    assert (p[below] == 0).all()
    np.testing.assert_allclose(p[~below], sigmoid[~below], rtol=1e-6)


def test_the_constant_overrides_the_files_floor(det, monkeypatch):
    floored = Detector(dict(det.arrays, hog_floor=np.float32(0.5)), det.meta)
    assert float(floored.hog_probability(0.0, 1, 1.0)) == 0.0
    monkeypatch.setattr(hog_proposals, "HOG_FLOOR", -np.inf)
    assert float(floored.hog_probability(0.0, 1, 1.0)) > 0.0
    monkeypatch.setattr(hog_proposals, "HOG_FLOOR", 0.1)
    assert float(floored.hog_probability(0.0, 1, 1.0)) == 0.0


class _Stub:
    """detect() returns the given detections whatever the image."""

    def __init__(self, found):
        self.found = found

    def detect(self, grey, config):
        assert config.threshold == 0.0
        return self.found


def test_decision_floor_is_the_lowest_found_faces_decision_less_the_margin():
    p68 = np.zeros((68, 2))
    # The six corners spread over (44..56)^2: inside the three face boxes below.
    p68[CORNERS] = [[44, 44], [56, 44], [46, 46], [54, 46], [46, 56], [54, 56]]
    face = [(np.zeros((100, 100)), p68, (40, 40, 20))]
    found = [Detection((40, 40, 20, 20), 0.9, 0.3),
             Detection((35, 35, 30, 30), 0.2, -0.55),       # the face, lowest found decision
             Detection((38, 38, 24, 24), 0.05, -0.9),       # the face, below FLOOR_AT
             Detection((0, 0, 10, 10), 0.4, -0.8)]          # a wrong box (an ear)
    config = DetectionConfig(proposals="hog", roll_angles=(), mirror=False)
    got = hd.decision_floor(_Stub(found), face, config, at=0.1, margin=0.05)
    assert got == pytest.approx(-0.6)
    assert hd.decision_floor(_Stub(found), face, config, at=0.1, margin=-1) is None
    assert hd.decision_floor(_Stub(found[3:]), face, config, at=0.1, margin=0.05) is None


def test_the_margin_is_named_in_the_command_only_when_not_the_default():
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, floor_margin=hd.FLOOR_MARGIN)
    assert "--floor-margin" not in hd._command(args, [0, 1])
    on = argparse.Namespace(**{**vars(args), "floor_margin": 0.05})
    assert hd._command(on, [0, 1]).endswith(" --mined 80000 --floor-margin 0.05")


def test_with_hog_writes_the_floor_only_when_given(det):
    base = {k: v for k, v in det.arrays.items() if not k.startswith(("hog_", "platt_hog"))}
    w, b = det.arrays["hog_w"], det.arrays["hog_b"]
    d0, a0 = hd.with_hog(base, w, b)
    assert "hog_floor" not in a0 and d0.hog_floor_ == -np.inf
    d1, a1 = hd.with_hog(base, w, b, floor=-0.6)
    assert a1["hog_floor"] == np.float32(-0.6) and d1.hog_floor_ == pytest.approx(-0.6)
