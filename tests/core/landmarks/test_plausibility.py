"""Choice of the configuration by Eq. 1 (paper, Sec. 2.3)."""

import numpy as np
import pytest

from core.landmarks.plausibility import (PlausibilityConfig, CornerPrior, choose_configuration,
                                log_sigmoid, normalise_configurations)
from core.errors import InvalidInput

MEAN_FACE = np.array([[55, 85], [82, 86], [118, 86], [145, 85], [72, 145], [128, 145]], float)


def prior(rng):
    h = MEAN_FACE + rng.normal(scale=2.0, size=(2000, 6, 2)) + rng.normal(scale=5, size=(2000, 1, 2))
    z = normalise_configurations(h)
    return CornerPrior(z.mean(0), np.cov(z, rowvar=False))


def test_normalisation_puts_the_origin_corner_at_zero():
    z = normalise_configurations(MEAN_FACE[None] + 7)
    assert z.shape == (1, 10)
    np.testing.assert_allclose(z[0, :2], (MEAN_FACE[1] - MEAN_FACE[0]) / 200)


def test_plausible_configuration_beats_implausible_one_with_higher_svm_scores(rng):
    p = prior(rng)
    blobs = []
    for c in range(6):
        good = MEAN_FACE[c]
        bad = good + ([0, -18] if c == 4 else [0, 0])           # a mouth corner far too high
        pts = np.array([good, bad])
        scores = np.array([0.2, 3.0]) if c == 4 else np.array([1.0, 1.0])
        blobs.append((pts, scores))
    res = choose_configuration(blobs, p, PlausibilityConfig(samples=2000, average=1))
    np.testing.assert_allclose(res.positions, MEAN_FACE)
    # ... while without the prior the SVM scores would win.
    lik = PlausibilityConfig(samples=2000, alpha=1e6, average=1)
    assert choose_configuration(blobs, p, lik).positions[4, 1] == MEAN_FACE[4, 1] - 18


def test_svm_scores_decide_among_equally_plausible_pixels(rng):
    p = prior(rng)
    blobs = [(np.array([m, m + [1, 0]]), np.array([-2.0, 2.0])) for m in MEAN_FACE]
    res = choose_configuration(blobs, p, PlausibilityConfig(average=1))
    np.testing.assert_allclose(res.positions, MEAN_FACE + [1, 0])
    assert res.candidates.shape[1:] == (6, 2)
    assert np.all(np.diff(res.candidate_scores) <= 0)


def test_log_sigmoid_is_stable():
    np.testing.assert_allclose(log_sigmoid([-800, 0, 800]), [-800, np.log(0.5), 0], atol=1e-12)


def test_empty_blob_is_refused(rng):
    with pytest.raises(InvalidInput):
        choose_configuration([(np.zeros((0, 2)), np.zeros(0))] * 6, prior(rng))


def test_average_of_the_best_configurations(rng):
    p = prior(rng)
    blobs = [(np.array([m, m + [2, 0]]), np.array([1.0, 1.0])) for m in MEAN_FACE]
    one = choose_configuration(blobs, p, PlausibilityConfig(samples=5000, average=1))
    avg = choose_configuration(blobs, p, PlausibilityConfig(samples=5000, average=3))
    np.testing.assert_allclose(avg.positions, one.candidates[:3].mean(0))
