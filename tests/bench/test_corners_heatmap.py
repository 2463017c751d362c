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
from core.landmarks.heatmap import (CROP, INPUT, HeatmapConfig, load_heatmap_model,  # noqa: E402
                                    locate_heatmap, refined_by_heatmap)
from core.landmarks.locating import CornerResult  # noqa: E402


def tiny_weights(directory, channels=(2, 3, 4, 4), up=2, seed=0):
    rng = np.random.default_rng(seed)
    a, cin = {}, 1
    for i, c in enumerate(channels):
        for s, n in (("a", cin), ("b", c)):
            a[f"enc{i}{s}_weight"] = rng.normal(0, 0.5, (c, n, 3, 3)).astype(np.float32)
            a[f"enc{i}{s}_bias"] = rng.normal(0, 0.1, c).astype(np.float32)
        cin = c
    for j in range(up):
        skip = channels[len(channels) - 2 - j]
        a[f"dec{j}_weight"] = rng.normal(0, 0.5, (skip, cin + skip, 3, 3)).astype(np.float32)
        a[f"dec{j}_bias"] = rng.normal(0, 0.1, skip).astype(np.float32)
        cin = skip
    a["head_weight"] = rng.normal(0, 0.5, (68, cin, 1, 1)).astype(np.float32)
    a["head_bias"] = rng.normal(0, 0.1, 68).astype(np.float32)
    save_weights("heatmap", a, {"format_version": 1, "data": "random (a test)", "command": "test",
                                "metrics": {}, "network": {"input": INPUT, "crop": CROP,
                                                           "channels": list(channels), "up": up,
                                                           "points": 68}}, directory)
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
