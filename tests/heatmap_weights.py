"""Random weights of the whole-face heatmap network (core.landmarks.heatmap) for tests: the
arrays of a small network and the metadata its file carries."""

import numpy as np

from core.landmarks.heatmap import CROP, INPUT

CHANNELS, UP = (2, 3, 4, 4), 2


def random_arrays(seed=0, channels=CHANNELS, up=UP):
    rng = np.random.default_rng(seed)
    a, cin = {}, 1
    for i, c in enumerate(channels):
        a[f"enc{i}a_weight"] = rng.normal(0, 0.5, (c, cin, 3, 3)).astype(np.float32)
        a[f"enc{i}a_bias"] = rng.normal(0, 0.1, c).astype(np.float32)
        a[f"enc{i}b_weight"] = rng.normal(0, 0.5, (c, c, 3, 3)).astype(np.float32)
        a[f"enc{i}b_bias"] = rng.normal(0, 0.1, c).astype(np.float32)
        cin = c
    for j in range(up):
        skip = channels[len(channels) - 2 - j]
        a[f"dec{j}_weight"] = rng.normal(0, 0.5, (skip, cin + skip, 3, 3)).astype(np.float32)
        a[f"dec{j}_bias"] = rng.normal(0, 0.1, skip).astype(np.float32)
        cin = skip
    a["head_weight"] = rng.normal(0, 0.5, (68, cin, 1, 1)).astype(np.float32)
    a["head_bias"] = rng.normal(0, 0.1, 68).astype(np.float32)
    return a


def meta(channels=CHANNELS, up=UP, side=INPUT):
    return {"format_version": 1, "data": "random (a test)", "command": "test", "metrics": {},
            "network": {"input": side, "crop": CROP, "channels": list(channels), "up": up,
                        "points": 68}}
