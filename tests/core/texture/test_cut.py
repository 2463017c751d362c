"""The segmentation's colour models (core.texture.cut): the graph cut's start."""

import numpy as np
import pytest

from core.texture.cut import _colour_model


def test_the_colour_model_finds_the_colours_it_is_given(rng):
    # 300 dark and 700 light pixels: a mixture in OpenCV's grabCut layout whose weights go
    # to the two colours in proportion, with their means, the same every time.
    pixels = np.concatenate([rng.normal((20, 20, 20), 2, (300, 3)),
                             rng.normal((200, 150, 120), 5, (700, 3))])
    model = _colour_model(pixels)
    assert model.shape == (1, 65)
    np.testing.assert_array_equal(model, _colour_model(pixels))
    weights, means = model[0, :5], model[0, 5:20].reshape(5, 3)
    assert weights.sum() == pytest.approx(1.0)
    dark = np.linalg.norm(means - (20, 20, 20), axis=1) < 10
    light = np.linalg.norm(means - (200, 150, 120), axis=1) < 15
    assert weights[dark].sum() == pytest.approx(0.3, abs=0.01)
    assert weights[light].sum() == pytest.approx(0.7, abs=0.01)
