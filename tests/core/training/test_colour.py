"""The colour model's training pieces on small synthetic data (training itself is not run)."""

import numpy as np

from core.training.colour import _inside, missing_pca


def test_missing_pca_recovers_a_low_rank_matrix_with_30_percent_hidden(rng):
    n, d, k = 300, 120, 5
    X = rng.normal(size=(n, k)) @ (rng.normal(size=(k, d)) * np.linspace(3, 1, k)[:, None])
    X += rng.normal(size=d) * 2                                   # a mean
    mask = rng.random((n, d)) >= 0.3                              # 30% hidden
    mean, comps, sv, completed, rounds = missing_pca(np.where(mask, X, np.nan), mask, k,
                                                      iterations=300, tol=1e-10)
    hidden = ~mask
    err = np.sqrt(((completed - X)[hidden] ** 2).mean()) / X[hidden].std()
    assert err < 1e-3, err
    # The subspace is the true one: X's centred rows lie in the span of the components.
    Z = X - X.mean(0)
    np.testing.assert_allclose(Z - (Z @ comps.T) @ comps, 0, atol=1e-3 * np.abs(Z).max())
    # Filling with column means alone is far off: the test can fail.
    col = np.nanmean(np.where(mask, X, np.nan), 0)
    assert np.sqrt(((col - X)[hidden] ** 2).mean()) / X[hidden].std() > 0.5


def test_point_in_polygon():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert _inside(np.array([[0.5, 0.5], [1.5, 0.5], [-0.1, 0.2]]), square).tolist() == \
        [True, False, False]
