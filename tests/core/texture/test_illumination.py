"""The light estimated from mirror pairs of skin points, and divided out (core.texture.illumination)."""

import numpy as np

from core.texture.illumination import (IlluminationConfig, Lighting, correct_colours,
                                       correction_factors, fit_lighting, to_linear, to_srgb,
                                       trust)
from core.texture.relighting import FittedLighting


def _pairs(rng, n=2000):
    """Camera-space unit normals of points on the subject's right (n, 3), their mirror
    images', and a symmetric albedo per pair (n, 3) in linear light."""
    v = rng.normal(size=(n, 3)) * [0.6, 0.5, 1.0]
    v[:, 2] = np.abs(v[:, 2]) + 0.3
    v[:, 0] = -np.abs(v[:, 0])
    normals = v / np.linalg.norm(v, axis=1, keepdims=True)
    mirror = normals * [-1, 1, 1]
    albedo = rng.uniform(0.15, 0.6, (n, 1)) * [1.0, 0.75, 0.6]
    return normals, mirror, albedo


def _photo(albedo, normals, light, ambient, tint=(1.0, 1.0, 1.0)):
    """sRGB colours of white ambient + a directed light of colour ``tint`` (clamped
    cosine)."""
    light = np.asarray(light, float) / np.linalg.norm(light)
    s = ambient + (1 - ambient) * np.clip(normals @ light, 0, None)[:, None] * np.asarray(tint)
    return to_srgb(albedo * s)


def test_a_side_light_is_found_and_divided_out():
    rng = np.random.default_rng(0)
    n, m, albedo = _pairs(rng)
    light = (-0.8, 0.2, 0.6)                    # from the subject's right (camera -x)
    c, cm = _photo(albedo, n, light, 0.3), _photo(albedo, m, light, 0.3)
    c, cm = c + rng.normal(0, 1.0, c.shape), cm + rng.normal(0, 1.0, cm.shape)
    lighting = fit_lighting(c, n, cm, m)
    assert lighting.direction[0] < -0.7 and lighting.directional_share > 0.25
    before = np.abs(to_linear(c) / to_linear(cm) - 1).mean()
    fixed, fixed_m = correct_colours(c, n, lighting), correct_colours(cm, m, lighting)
    after = np.abs(to_linear(fixed) / to_linear(fixed_m) - 1).mean()
    assert before > 0.5 and after < 0.25 * before   # the two halves of the face agree again


def test_a_coloured_light_is_corrected_per_channel():
    rng = np.random.default_rng(1)
    n, m, albedo = _pairs(rng)
    warm = (1.0, 0.8, 0.55)
    c, cm = (_photo(albedo, x, (-0.6, 0.3, 0.75), 0.3, warm) for x in (n, m))
    lighting = fit_lighting(c, n, cm, m)
    b = lighting.coefficients[:, 1]
    assert b[0] < b[1] < b[2] < 0            # the warm light's red changes most across the face
    ratio = to_linear(correct_colours(c, n, lighting)) / to_linear(correct_colours(cm, m, lighting))
    assert np.all(np.abs(np.median(ratio, axis=0) - 1) < 0.08)


def test_flat_light_changes_nothing():
    rng = np.random.default_rng(2)
    n, m, albedo = _pairs(rng)
    c, cm = to_srgb(albedo), to_srgb(albedo)
    lighting = fit_lighting(c, n, cm, m)
    assert lighting.directional_share < 0.02
    assert np.abs(correct_colours(c, n, lighting) - c).max() < 2.0


def test_the_light_stays_in_front_of_the_face():
    # Points darker the more they face the camera would need a light from behind (b_z < 0);
    # the fit keeps b_z >= 0 instead.
    rng = np.random.default_rng(3)
    n, m, albedo = _pairs(rng)
    n = np.array(n)
    m = n * [-1, 1, 1]
    m[:, 2] *= 0.8                             # the mirror points seen more obliquely
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    shade = lambda x: 1.2 - 0.8 * x[:, 2]      # noqa: E731  brighter when oblique
    c, cm = to_srgb(albedo * shade(n)[:, None]), to_srgb(albedo * shade(m)[:, None])
    lighting = fit_lighting(c, n, cm, m)
    assert np.all(lighting.coefficients[:, 3] >= 0)


def test_too_few_points_or_correction_off_leave_the_colours():
    rng = np.random.default_rng(4)
    n, m, albedo = _pairs(rng, 50)
    c = _photo(albedo, n, (-0.8, 0.2, 0.6), 0.3)
    cm = _photo(albedo, m, (-0.8, 0.2, 0.6), 0.3)
    assert fit_lighting(c, n, cm, m, config=IlluminationConfig(min_points=200)) is None
    assert np.array_equal(correct_colours(c, n, None), c)
    lighting = fit_lighting(c, n, cm, m, config=IlluminationConfig(min_points=10))
    off = IlluminationConfig(correct=False)
    assert np.array_equal(correct_colours(c, n, lighting, off), c)
    # The deepest shadow is lifted at most 1 / min_shading times (linear light).
    lifted = to_linear(correct_colours(c, n, lighting)) / np.maximum(to_linear(c), 1e-9)
    assert lifted.max() <= 1 / IlluminationConfig().min_shading + 1e-6


def test_the_float32_correction_factors_are_correct_colours():
    # The texture multiplies its (3,n) float32 colours by correction_factors: the same
    # division in linear light as correct_colours (float64), for the mirror-pair light and
    # for any light with a shading method (the analysis-by-synthesis fit's), floor included.
    rng = np.random.default_rng(5)
    n, m, albedo = _pairs(rng)
    c = _photo(albedo, n, (-0.8, 0.2, 0.6), 0.2)
    cm = _photo(albedo, m, (-0.8, 0.2, 0.6), 0.2)
    sh = np.zeros((9, 3))
    sh[0], sh[1], sh[3] = 1.0, -0.7, 0.3
    for lighting in (fit_lighting(c, n, cm, m), FittedLighting(sh, np.ones(3), 100)):
        want = correct_colours(c, n, lighting)
        factors = correction_factors(lighting, np.ascontiguousarray(n.T, np.float32))
        assert factors.dtype == np.float32 and factors.shape == (3, len(n))
        got = np.clip(c.T.astype(np.float32) * factors, 0, 255).T
        assert np.abs(got - want).max() < 0.01
        assert factors.max() <= (1 / IlluminationConfig().min_shading) ** (1 / 2.2) + 1e-5
    off = correction_factors(lighting, n.T.astype(np.float32), IlluminationConfig(correct=False))
    assert np.array_equal(off, np.ones((3, len(n)), np.float32))


def test_deep_shadow_is_not_trusted_and_the_rest_is():
    # A light from camera -x: relative shading 1 - 0.9 x.  Facing it (x = -0.6: 1.54) and
    # squarely (1.0) a colour counts fully; facing away (x = +0.9: 0.19) it is below
    # dark_shading 0.25 and counts not at all; at x = +0.6 (0.46, above the floor 0.4) fully;
    # at x = +0.75 (0.325, halfway between 0.25 and 0.4) half, by the smooth step.
    lighting = Lighting(np.array([[1.0, -0.9, 0.0, 0.0]] * 3), 500)
    x = np.array([-0.6, 0.0, 0.6, 0.75, 0.9])
    normals = np.stack([x, np.zeros(5), np.sqrt(1 - x ** 2)]).astype(np.float32)
    t = trust(lighting, normals, IlluminationConfig(dark_shading=0.25))
    assert t.dtype == np.float32 and t.shape == (5,)
    np.testing.assert_allclose(t, [1, 1, 1, 0.5, 0], atol=1e-5)
    # Off (the default), without a light or without correction: every colour counts.
    for lighting_, config in ((lighting, IlluminationConfig()),
                              (None, IlluminationConfig(dark_shading=0.25)),
                              (lighting, IlluminationConfig(correct=False, dark_shading=0.25))):
        assert np.array_equal(trust(lighting_, normals, config), np.ones(5, np.float32))
