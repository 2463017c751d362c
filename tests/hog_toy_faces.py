"""Toy photos for the HOG training tests: a bright oval face, optionally with dark eyes and a
mouth, its 68 points (only the eye corners, nose tip and mouth corners set) and its window."""

import numpy as np


def toy_faces(rng, n, shape=(120, 140), features=True):
    """n (grey (H, W) float32, points68 (68, 2), window (x0, y0, side)) of photos of ``shape``,
    face i centred 4 i px right of the middle; ``features``: dark eyes and mouth drawn."""
    from core.detection.scoring import WINDOW
    from core.training.detector_common import face_window
    H, W = shape
    out = []
    for i in range(n):
        y, x = np.mgrid[0:H, 0:W].astype(np.float64)
        cx, cy = W // 2 + 4 * i, H // 2
        img = 60 + 120 * np.exp(-(((x - cx) / 28) ** 2 + ((y - cy) / 36) ** 2))
        p = np.zeros((68, 2))
        p[36], p[39], p[42], p[45] = (cx - 20, cy - 8), (cx - 8, cy - 8), (cx + 8, cy - 8), \
            (cx + 20, cy - 8)
        p[30], p[48], p[54] = (cx, cy + 6), (cx - 10, cy + 18), (cx + 10, cy + 18)
        if features:
            for a, b in ((36, 39), (42, 45)):
                ex, ey = p[[a, b]].mean(0)
                img -= 70 * np.exp(-(((x - ex) / 5) ** 2 + ((y - ey) / 3) ** 2))
            img -= 60 * np.exp(-(((x - cx) / 10) ** 2 + ((y - cy - 18) / 3) ** 2))
        img += rng.normal(0, 2, img.shape)
        x0, y0, S = face_window(p)
        out.append((img.astype(np.float32), p, np.array([x0, y0, WINDOW * S])))
    return out
