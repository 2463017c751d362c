"""The texture's light from the analysis-by-synthesis fit."""

import numpy as np

from core.texture.illumination import Lighting, correct_colours
from core.texture.relighting import AboveFrontLight, FittedLighting, fitted_lighting
from core.texture.shading import linear_to_srgb, sh_basis


class _Fit:                                    # the fields of a SynthesisFit it reads
    def __init__(self, lighting, n):
        self.lighting, self.samples = lighting, np.arange(n)


def test_a_side_light_is_divided_out_per_channel():
    rng = np.random.default_rng(0)
    n = rng.normal(0, 1, (500, 3))
    n[:, 2] = np.abs(n[:, 2]) + 0.3
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    L = np.zeros((9, 3))
    L[0] = [0.9, 0.8, 0.7]                     # ambient per channel (the gains stay)
    L[1] = [0.3, 0.1, 0.0]                     # a warm light from the right
    albedo = np.array([0.5, 0.35, 0.3])
    photo = 255 * linear_to_srgb(albedo * (sh_basis(n) @ L))
    light = fitted_lighting(_Fit(L, len(n)), n)
    assert isinstance(light, FittedLighting) and light.direction[0] > 0.99
    out = correct_colours(photo, n, light)
    # What is left is the same colour everywhere (to the 2.2 gamma's approximation of sRGB).
    assert (out.std(0) < 0.03 * out.mean(0)).all()
    assert photo[:, 0].std() > 0.06 * photo[:, 0].mean()       # it was lit unevenly
    assert light.to_dict()["points"] == len(n)


def test_no_light_without_an_image_term():
    assert fitted_lighting(_Fit(np.zeros((9, 3)), 0), np.zeros((0, 3))) is None


def _skin(n_points=800, seed=0):
    """Unit normals of a face-like patch (head axes: z to the front) and a varied albedo."""
    rng = np.random.default_rng(seed)
    n = rng.normal(0, 0.5, (n_points, 3))
    n[:, 2] = np.abs(n[:, 2]) + 0.6
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    albedo = np.array([0.5, 0.35, 0.3]) * rng.uniform(0.8, 1.2, (n_points, 1))
    return n, albedo


def _turn(yaw_degrees):
    a = np.radians(yaw_degrees)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def test_a_light_from_above_is_found_and_its_strength_shrunk_by_the_threshold():
    n_head, albedo = _skin()
    R = _turn(25)                                 # the head turned: b is in the head's axes
    n = n_head @ R.T
    b = np.array([0.0, 0.5, 0.3])                 # from above and in front (head axes)
    colours = albedo * (1 + n_head @ b)[:, None] * [0.9, 0.8, 0.7]
    for threshold in (0.0, 0.2):
        light = AboveFrontLight(colours, albedo, n, R, threshold).completing(None)
        found = light.coefficients[:, 1:] @ R / light.coefficients[:, :1]   # head axes
        keep = 1 - threshold / np.linalg.norm(b[1:])
        np.testing.assert_allclose(found, np.tile(b * keep, (3, 1)), atol=1e-6)
    corrected = correct_colours(255 * linear_to_srgb(colours), n,
                                AboveFrontLight(colours, albedo, n, R, 0.0).completing(None))
    ratio = corrected / (255 * linear_to_srgb(albedo))          # the albedo's pattern left
    assert (ratio.std(0) < 0.03 * ratio.mean(0)).all()


def test_left_and_right_come_from_the_mirror_pairs_and_a_flat_photo_stays_flat():
    n_head, albedo = _skin(seed=1)
    R = _turn(-15)
    n = n_head @ R.T
    # A flat photo, and an albedo (the fit's) darker above: the plain fit reads a light from
    # above into it; the threshold keeps it out.  The mirror pairs' left-right part stays.
    albedo = albedo * (1 - 0.08 * n_head[:, 1:2])
    colours = np.full_like(albedo, 0.3)
    raw = AboveFrontLight(colours, albedo, n, R, 0.0).completing(None)
    assert (raw.coefficients[:, 1:] @ R)[:, 1].min() > 0.05
    left_right = Lighting(np.array([[1.0, *(0.4 * R[:, 0])]] * 3), 500)
    light = AboveFrontLight(colours, albedo, n, R, 0.2).completing(left_right)
    found = light.coefficients[:, 1:] @ R / light.coefficients[:, :1]
    np.testing.assert_allclose(found, [[0.4, 0, 0]] * 3, atol=1e-9)
    flat = AboveFrontLight(colours, albedo, n, R, 0.2).completing(None)
    np.testing.assert_allclose(flat.shading(n), 1.0)


def test_too_few_samples_leave_the_mirror_light():
    n, albedo = _skin(20)
    left_right = Lighting(np.array([[1.0, 0.3, 0.0, 0.0]] * 3), 500)
    light = AboveFrontLight(albedo, albedo, n, np.eye(3), 0.2)
    assert light.completing(left_right) is left_right
