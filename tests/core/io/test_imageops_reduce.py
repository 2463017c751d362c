"""block_reduce's factor-2 path on a grey image (issue 19, session 26) equals the general
path, numpy's mean of each 2x2 block, bit for bit (the path is taken where a row holds two
blocks or more: numpy sums a single column's blocks in another order)."""

import numpy as np
import pytest

from core.io.imageops import block_reduce


@pytest.mark.parametrize("shape", [(2, 2), (9, 3), (2, 4), (7, 9), (64, 91), (541, 960),
                                   (1080, 1920), (1895, 2203)])
@pytest.mark.parametrize("scale", [1.0, 255.0, 1e4])
def test_factor_two_equals_the_mean_of_each_block(shape, scale):
    rng = np.random.default_rng(shape[0] * shape[1])
    img = (rng.uniform(0, 1, shape) * scale).astype(np.float32)
    h2, w2 = shape[0] // 2, shape[1] // 2
    mean = img[:2 * h2, :2 * w2].reshape(h2, 2, w2, 2).mean(axis=(1, 3))
    out = block_reduce(img, 2)
    assert out.dtype == mean.dtype == np.float32
    assert np.array_equal(out.view(np.int32), mean.view(np.int32))
    assert np.array_equal(block_reduce(img.astype(np.float64), 2), mean)


def test_factor_two_equals_the_mean_on_many_small_shapes():
    rng = np.random.default_rng(0)
    for h in range(2, 24):
        for w in range(2, 24):
            img = (rng.uniform(0, 1e4, (h, w))).astype(np.float32)
            h2, w2 = h // 2, w // 2
            mean = img[:2 * h2, :2 * w2].reshape(h2, 2, w2, 2).mean(axis=(1, 3))
            assert np.array_equal(block_reduce(img, 2).view(np.int32), mean.view(np.int32))
