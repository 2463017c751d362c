"""Linear light and second-order spherical-harmonics shading (core.texture.shading)."""

import numpy as np

from core.texture.shading import (fit_lighting_sh, gains, linear_to_srgb, sh_basis, shading,
                                  srgb_to_linear)


def _normals(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2])                    # facing the camera
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_srgb_round_trip_and_known_values():
    x = np.linspace(0, 1, 101)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(x)), x, atol=1e-12)
    assert abs(srgb_to_linear(0.5) - 0.21404) < 1e-4          # the sRGB curve, not gamma 2.2
    assert srgb_to_linear(0.04) == 0.04 / 12.92


def test_basis_is_the_nine_harmonics():
    n = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(sh_basis(n), [[1, 0, 0, 1, 0, 0, 0, 0, 2],
                                             [1, 1, 0, 0, 0, 0, 0, 1, -1]])


def test_fit_recovers_light_and_gains_per_channel(rng):
    n = _normals(rng, 2000)
    albedo = rng.uniform(0.2, 0.8, (2000, 3))
    L = rng.normal(0, 0.1, (9, 3))
    L[0] = [1.2, 1.0, 0.7]                       # the camera's gains
    L[3] += 0.4                                  # a light from the front
    colours = albedo * shading(n, L)
    fit = fit_lighting_sh(colours, albedo, n, ridge=0.0)
    np.testing.assert_allclose(fit, L, atol=1e-8)
    np.testing.assert_allclose(gains(fit), [1.2, 1.0, 0.7], atol=1e-8)
    # Left-out points do not count; a batch axis solves each item alone.
    w = np.ones(2000)
    w[:500] = 0
    bad = colours.copy()
    bad[:500] = 5.0
    np.testing.assert_allclose(fit_lighting_sh(bad, albedo, n, w, ridge=0.0), L, atol=1e-8)
    both = fit_lighting_sh(np.stack([colours, 2 * colours]), np.stack([albedo, albedo]),
                           np.stack([n, n]), ridge=0.0)
    np.testing.assert_allclose(both[1], 2 * L, atol=1e-8)
