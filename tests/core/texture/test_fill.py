"""The texture's pull-push fill against a plain reference of the same arithmetic."""

import numpy as np
import pytest

from core.texture.fill import pull_push


def _reference_upsample(a, n, ax):
    # Sample k of the doubled axis: 0.75 of a[k // 2] plus 0.25 of its neighbour on the
    # side of k (the edge its own), in that order; an odd n repeats the last sample.
    a = np.moveaxis(a, ax, 0)
    m = len(a)
    out = np.empty((max(n, 2 * m),) + a.shape[1:], a.dtype)
    for k in range(2 * m):
        i = k // 2
        j = max(i - 1, 0) if k % 2 == 0 else min(i + 1, m - 1)
        out[k] = a[i] * 0.75 + a[j] * 0.25
    out[2 * m:] = out[2 * m - 1]
    return np.moveaxis(out, 0, ax)


def _reference_pull_push(colour, weight):
    c = colour.astype(np.float32) * weight[..., None]
    w = weight.astype(np.float32)
    pyramid = [(c, w)]
    while min(c.shape[:2]) > 1:
        h, wd = c.shape[0] // 2 * 2, c.shape[1] // 2 * 2
        c = c[0:h:2, 0:wd:2] + c[1:h:2, 0:wd:2] + c[0:h:2, 1:wd:2] + c[1:h:2, 1:wd:2]
        w = w[0:h:2, 0:wd:2] + w[1:h:2, 0:wd:2] + w[0:h:2, 1:wd:2] + w[1:h:2, 1:wd:2]
        scale = np.where(w > 1, 1 / np.maximum(w, 1e-12), 1.0)
        c, w = c * scale[..., None], np.minimum(w, 1.0)
        pyramid.append((c, w))
    c, w = pyramid[-1]
    filled = c / np.maximum(w, 1e-12)[..., None]
    for c, w in reversed(pyramid[:-1]):
        up = _reference_upsample(_reference_upsample(filled, w.shape[0], 0), w.shape[1], 1)
        filled = c + (1 - w)[..., None] * up
    return filled


@pytest.mark.parametrize("shape", [(64, 64), (37, 50), (1, 9), (2, 2)])
def test_pull_push_is_the_reference_bit_for_bit(shape):
    rng = np.random.default_rng(3)
    colour = (rng.random(shape + (3,)) * 255).astype(np.float32)
    weight = np.where(rng.random(shape) < 0.4, rng.random(shape), 0.0).astype(np.float32)
    got = pull_push(colour, weight)
    want = _reference_pull_push(colour, weight)
    assert got.dtype == want.dtype == np.float32
    assert np.array_equal(got, want)
    assert np.array_equal(colour, pull_push(colour, np.ones(shape, np.float32)))
