"""Nose-tip candidates from a conditional Gaussian (paper, Sec. 2.3 end)."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.landmarks.nose import NoseConfig, NoseModel, nose_candidates


def test_conditional_mean_follows_the_corners_and_candidates_lie_inside(rng):
    # Synthetic faces: nose = midpoint of the mouth corners minus 25 px in y, plus noise.
    corners = rng.normal(100, 10, (5000, 6, 2))
    nose = corners[:, 4:6].mean(1) - [0, 25] + rng.normal(0, 2, (5000, 2))
    joint = np.concatenate([corners.reshape(5000, -1), nose], 1)
    model = NoseModel(joint.mean(0), np.cov(joint, rowvar=False))
    c = corners[0]
    res = nose_candidates(c, model)
    np.testing.assert_allclose(res.mean, c[4:6].mean(0) - [0, 25], atol=0.3)
    np.testing.assert_allclose(res.cov, 4 * np.eye(2), atol=0.5)
    d = res.candidates - res.mean
    assert len(res.candidates) > 0
    assert (np.einsum("ni,ij,nj->n", d, np.linalg.inv(res.cov), d) <= 1.1 ** 2 + 1e-9).all()
    wide = nose_candidates(c, model, NoseConfig(threshold=3.0, grid=1.0))
    assert len(wide.candidates) > len(res.candidates)
    with pytest.raises(InvalidInput):
        nose_candidates(c[:5], model)
