"""The HOG response threshold's margin (core.training.hog_detector --threshold-margin,
issue 19, session 16): the threshold is the RECALL quantile of the calibration faces' best
responses less the margin (0 by default: the quantile, as before), and the command names
the margin only when it is not the default."""

import argparse

import numpy as np
import pytest

from core.training import hog_detector as hd


class _Stop(Exception):
    pass


def _threshold(monkeypatch, best, margin):
    """The threshold ``calibrate`` gives faces whose best holding box responds ``best``."""
    faces = [(None, np.zeros((68, 2)), np.array([0.0, 0.0, 10.0])) for _ in best]
    responses = iter(best)

    def scan(det, grey, config, min_response):
        box = np.array([[0.0, 0.0, 14.0, 14.0]])
        return [(None, None, box, np.array([next(responses)]))]

    seen = []

    def with_hog(base, w, b, t=-1.0, *args, **kw):
        seen.append(t)
        return None, {}

    def fit_rule(det, faces, config):
        raise _Stop

    monkeypatch.setattr(hd, "scan", scan)
    monkeypatch.setattr(hd, "with_hog", with_hog)
    monkeypatch.setattr(hd, "box_holds", lambda box, corners: True)
    monkeypatch.setattr(hd, "box_overlap", lambda a, b: np.ones((1, len(b))))
    monkeypatch.setattr(hd, "fit_rule", fit_rule)
    with pytest.raises(_Stop):
        hd.calibrate(None, None, faces, {}, say=lambda *a: None, threshold_margin=margin)
    return seen[-1]


def test_the_threshold_is_the_quantile_less_the_margin(monkeypatch, rng):
    best = rng.normal(1.0, 0.3, 400)
    quantile = float(np.quantile(best, 1 - hd.RECALL))
    assert _threshold(monkeypatch, best, 0.0) == pytest.approx(quantile, abs=1e-12)
    assert _threshold(monkeypatch, best, 0.08) == pytest.approx(quantile - 0.08, abs=1e-12)


def test_the_margin_is_off_and_named_only_when_not_the_default():
    assert hd.THRESHOLD_MARGIN == 0.0
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, rescore_c=0.0,
                              threshold_margin=0.0)
    assert "--threshold-margin" not in hd._command(args, [0, 1])
    on = argparse.Namespace(**{**vars(args), "threshold_margin": 0.08})
    assert hd._command(on, [0, 1]).endswith(" --mined 80000 --threshold-margin 0.08")


def test_the_file_threshold_lies_below_and_the_rest_is_fitted_at_the_calibrated(monkeypatch,
                                                                                  rng):
    """--propose-below: every fit (the rule, Platt) sees the calibrated threshold, the file
    (the last detector made, whose sweep is reported) the threshold less the margin."""
    best = rng.normal(1.0, 0.3, 50)
    faces = [(None, np.zeros((68, 2)), np.array([0.0, 0.0, 10.0])) for _ in best]
    responses = iter(best)
    box = np.array([[0.0, 0.0, 14.0, 14.0]])
    monkeypatch.setattr(hd, "scan", lambda det, grey, config, m: [
        (None, None, box, np.array([next(responses)]))])
    made, fitted = [], []
    monkeypatch.setattr(hd, "with_hog", lambda base, w, b, t=-1.0, *a, **kw:
                        made.append(t) or (("det", t), {"hog_t": t}))
    monkeypatch.setattr(hd, "box_holds", lambda box, corners: True)
    monkeypatch.setattr(hd, "box_overlap", lambda a, b: np.ones((1, len(b))))
    monkeypatch.setattr(hd, "fit_rule", lambda det, f, c: fitted.append(det[1]) or (0.8, 0, 0))
    monkeypatch.setattr(hd, "fit_hog_platt", lambda det, f, c, **kw:
                        fitted.append(det[1]) or (-1.0, 0.0, 0.0, 0.0))
    monkeypatch.setattr(hd, "decision_floor", lambda *a, **kw: None)
    swept = []
    monkeypatch.setattr(hd, "calibration_sweep", lambda det, f, c: swept.append(det[1]) or {})
    arrays, metrics = hd.calibrate(None, None, faces, {}, say=lambda *a: None,
                                   propose_below=0.08)
    t = float(np.quantile(best, 1 - hd.RECALL))
    assert fitted == [pytest.approx(t)] * 2
    assert arrays["hog_t"] == pytest.approx(t - 0.08) and swept == [pytest.approx(t - 0.08)]
    assert metrics["threshold"] == pytest.approx(t)
    assert metrics["file_threshold"] == pytest.approx(t - 0.08)
    assert hd.PROPOSE_BELOW == 0.0
    args = argparse.Namespace(quick=False, seed=0, C=0.01, displaced=4, rounds=3,
                              roll_split=0.0, mined=80000, rescore_c=0.0, propose_below=0.0)
    assert "--propose-below" not in hd._command(args, [0, 1])
    on = argparse.Namespace(**{**vars(args), "propose_below": 0.08})
    assert hd._command(on, [0, 1]).endswith(" --mined 80000 --propose-below 0.08")
