"""The texture's light from the analysis-by-synthesis fit."""

import numpy as np

from core.texture.illumination import correct_colours
from core.texture.relighting import FittedLighting, fitted_lighting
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
