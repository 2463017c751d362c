"""The colour model: its file format and the MAP colour fit with light (core.model.colour)."""

import numpy as np
import pytest

from core.errors import UnsupportedVersion
from core.io.storage import save_weights
from core.model.colour import (WEIGHTS_NAME, WEIGHTS_VERSION, ColourModel, fit_colour,
                               load_colour_model)
from core.texture.shading import shading


def _arrays(rng, V=50, K=4):
    return {"vertices": np.arange(10, 10 + V, dtype=np.int32),
            "mean": rng.uniform(0.1, 0.5, (V, 3)).astype(np.float16),
            "modes": rng.normal(0, 1 / np.sqrt(3 * V), (K, V, 3)).astype(np.float16),
            "mode_sd": np.linspace(0.3, 0.1, K).astype(np.float32),
            "noise_variance": np.float32(1e-4), "skin": np.array([0.3, 0.2, 0.1], np.float32)}


def _meta(version):
    return {"format_version": version, "data": "synthetic", "command": "test",
            "metrics": {}}


def test_loader_reads_its_version_and_refuses_an_unknown_one(tmp_path, rng):
    good, bad = tmp_path / "good", tmp_path / "bad"
    arrays = _arrays(rng)
    save_weights(WEIGHTS_NAME, arrays, _meta(WEIGHTS_VERSION), good)
    save_weights(WEIGHTS_NAME, arrays, _meta(WEIGHTS_VERSION + 1), bad)
    cm = load_colour_model(good)
    assert cm.n_modes == 4 and cm.vertices[0] == 10
    np.testing.assert_allclose(cm.modes[1], arrays["modes"][1].astype(np.float32) * 0.3 * 2 / 3
                               + arrays["modes"][1].astype(np.float32) * 0.1 / 3, rtol=1e-5)
    head = cm.head_albedo(100)
    np.testing.assert_allclose(head[:10], np.tile(arrays["skin"], (10, 1)))
    np.testing.assert_allclose(head[10:60], cm.mean, rtol=1e-6)
    assert cm.rows([10, 59, 5, 60]).tolist() == [0, 49, -1, -1]
    with pytest.raises(UnsupportedVersion, match="retrain"):
        load_colour_model(bad)


def test_fit_recovers_coefficients_under_coloured_light(rng):
    V, K = 400, 3
    modes = np.linalg.qr(rng.normal(size=(3 * V, K)))[0].T.reshape(K, V, 3) * 0.05 * np.sqrt(3 * V) / 10
    cm = ColourModel(np.arange(V), rng.uniform(0.2, 0.5, (V, 3)).astype(np.float32),
                     modes.astype(np.float32), 1e-8, np.ones(3, np.float32))
    b_true = np.array([[1.5, -0.5, 0.8], [-1.0, 1.0, 0.0]])
    n = rng.normal(size=(2, V, 3))
    n[..., 2] = np.abs(n[..., 2]) + 0.5
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    L = np.zeros((2, 9, 3))
    L[:, 0] = [[1.1, 1.0, 0.8], [0.6, 0.7, 0.9]]
    L[:, 1] = [[0.3, 0.25, 0.2], [-0.2, -0.2, -0.1]]
    colours = np.stack([cm.albedo(b_true[i]) * shading(n[i], L[i]) for i in range(2)])
    fit = fit_colour(colours, n, np.ones((2, V)), np.arange(V), cm, rounds=8)
    np.testing.assert_allclose(fit.coefficients, b_true, atol=0.05)
    np.testing.assert_allclose(fit.lighting[:, 0], L[:, 0], rtol=0.05)
    np.testing.assert_allclose(fit.mahalanobis, (fit.coefficients ** 2).sum(1))
