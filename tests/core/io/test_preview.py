"""The preview's segmentation panel (core.io.preview.render_segmentation)."""

from types import SimpleNamespace

import numpy as np

from core.io.preview import render_segmentation, with_segmentation
from core.texture.segmentation import CLASS_COLOURS, HAIR, SKIN, Segmentation


def test_the_panel_shows_the_results_own_segmentation():
    """The panel is the result's segmentation (the texture's), its classes' colours over the
    photo at the working grid; no segmentation, no panel."""
    photo = np.full((80, 120, 3), 100, np.uint8)
    labels = np.full((20, 30), SKIN, np.uint8)
    labels[:5] = HAIR
    seg = Segmentation(labels, np.ones((20, 30), np.float32), (20.0, 10.0), 0.5, (80, 120),
                       "numpy", np.zeros(3))
    panel = render_segmentation(SimpleNamespace(segmentation=seg), photo)
    assert panel.shape == (20, 30, 3)
    expect = 0.65 * CLASS_COLOURS[labels] + 0.35 * 100
    assert np.abs(panel - expect).max() <= 0.5 + 1e-4
    assert render_segmentation(SimpleNamespace(segmentation=seg), photo, height=40).shape \
        == (40, 60, 3)
    assert render_segmentation(SimpleNamespace(segmentation=None), photo) is None
    picture = np.zeros((64, 128, 3), np.uint8)
    assert with_segmentation(picture, None, 64) is picture
