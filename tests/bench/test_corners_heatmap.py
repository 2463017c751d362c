"""bench/corners.py's heatmap methods: "heatmap_mix" moves the points as the pipeline's
``refined_by_heatmap`` does (the bench reads the network once per face and reuses it)."""

import sys

import numpy as np

from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
import corners  # noqa: E402
from core.detection.crop import crop_square  # noqa: E402
from core.io.imageops import to_grey  # noqa: E402
from core.io.storage import save_weights  # noqa: E402
from core.landmarks.descent import DescentResult  # noqa: E402
from core.landmarks.heatmap import (HeatmapConfig, load_heatmap_model, locate_heatmap,  # noqa: E402
                                    refined_by_heatmap)
from heatmap_weights import meta, random_arrays  # noqa: E402
from core.landmarks.locating import CornerResult  # noqa: E402


def tiny_weights(directory):
    save_weights("heatmap", random_arrays(), meta(), directory)
    load_heatmap_model.cache_clear()
    return load_heatmap_model(str(directory))


def test_the_bench_mix_is_the_pipelines(tmp_path):
    model = tiny_weights(tmp_path)
    rng = np.random.default_rng(3)
    image = rng.integers(0, 255, (300, 300, 3)).astype(np.uint8)
    crop = crop_square(image, np.array([150.0, 150.0]), 250.0)
    positions = rng.uniform(50, 150, (51, 2))
    found = CornerResult(positions[:7], crop.to_original(positions[:7]), None, None, None,
                         DescentResult(positions, [positions]), None)
    heat = locate_heatmap(to_grey(crop.image), model).points
    for points, blend in ((7, 0.5), (51, 0.3), (7, 1.0)):
        config = HeatmapConfig(enabled=True, blend=blend, points=points)
        a = refined_by_heatmap(crop, found, model, config)
        b = corners.moved_by_heatmap(crop, found, heat, config)
        assert np.allclose(a.descent.positions, b.descent.positions)
        assert np.allclose(a.points_original, b.points_original)
        assert not np.allclose(b.descent.positions[:points], positions[:points])
        assert np.allclose(b.descent.positions[points:], positions[points:])
