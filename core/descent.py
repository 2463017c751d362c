"""Supervised descent on the corners and the nose tip: learned linear steps after Eq. 1 (beyond the paper).

The configuration chosen by Eq. 1 (``core.configuration``) is a plausible set of six blob
pixels, but each blob point was judged by a 31x31 window alone, and the nose tip of
``core.nose`` is the conditional-Gaussian mean given the corners, which never looks at the
image.  This stage looks again at the crop around all the points and moves them together,
the way the Supervised Descent Method does (Xiong and De la Torre, CVPR 2013): at the
current points x_k it reads a descriptor phi(x_k) of the image and steps

    x_{k+1} = x_k + W_k phi(x_k) + b_k,

with W_k and b_k learned by ridge regression from training crops whose points were
displaced from the annotation (a random similarity transform, a common shift and per-point
noise, a quarter of them much further; ``core.training.descent``), each step trained on
where the previous ones leave those samples.  One linear map for all coordinates: the step
of one point may use what the others see.

Two models are shipped: "corners" moves the six corners (features of the six); "nose" then
moves only the nose tip, starting from the conditional mean, with the six descended corners
held fixed (features of all seven).  The corners get their own model because adding the
nose to their features made them 2% worse on held-out people.

Descriptor: per point and per step a 4 x 4 grid of cells (cell side c_k crop px, at two
scales c and c/2) around the point; per cell eight orientation bins of the crop's gradient
(unsigned, magnitude-weighted, soft-assigned to the two nearest bins), averaged over the
cell; each point's histogram L2-normalised, clipped at 0.2 and normalised again (as SIFT
does).  Then the shape itself: the points minus their mean, over SHAPE_SCALE px, so a step
can tell an implausible shape.  F = P x (2 x 4 x 4 x 8 + 2).  The cells shrink from step to
step (coarse to fine).

Coordinates: crop pixels of the 200x200 reference frame, x right, y down, integer pixel
centres (``core.crop``).  Plain numpy.
"""

from dataclasses import dataclass

import numpy as np

from .imageops import bilinear_sample
from .storage import WEIGHTS_DIR, load_weights

__all__ = ["BINS", "GRID", "MODELS", "DescentConfig", "DescentModel", "DescentResult",
           "descriptors", "descend", "load_descent_models", "WEIGHTS_NAME", "WEIGHTS_VERSION"]

WEIGHTS_NAME = "descent"
WEIGHTS_VERSION = 1
REMAKE = "python -m core.training.descent"
#: The shipped models: name -> indices (into core.landmarks.NAMES) of the points it moves.
MODELS = {"corners": (0, 1, 2, 3, 4, 5), "nose": (6,)}

#: Orientation bins over 0..pi (unsigned gradient direction).
BINS = 8
#: Cells per side of each corner's descriptor grid.
GRID = 4
#: Each corner's histogram is clipped at this value after the first normalisation.
CLIP = 0.2
#: The shape part of the descriptor: point coordinates minus their mean, over this (px).
SHAPE_SCALE = 50.0


@dataclass(frozen=True)
class DescentConfig:
    """How many of the learned steps to take (None: all of them; 0: the stage is off)."""

    steps: int = None


@dataclass(frozen=True, eq=False)
class DescentModel:
    """The learned steps over P points: cells (k,) the coarse cell side of each step, crop
    px (its second scale is half of it); moves: indices of the points the steps move
    (M of the P); weights (k, F, 2M) float32; offsets (k, 2M) float32 (crop px, x and y of
    each moved point)."""

    cells: tuple
    moves: tuple
    weights: np.ndarray
    offsets: np.ndarray


@dataclass(frozen=True, eq=False)
class DescentResult:
    """positions: (P, 2) crop px after the last step; path: (steps + 1, P, 2), the start
    and every step's points."""

    positions: np.ndarray
    path: np.ndarray


def _orientation_channels(grey):
    """(H, W, BINS) float32: gradient magnitude soft-assigned to orientation bins."""
    gy, gx = np.gradient(np.asarray(grey, np.float32))
    mag = np.hypot(gx, gy)
    b = (np.arctan2(gy, gx) % np.pi) * (BINS / np.pi)
    b0 = np.floor(b)
    w1 = (b - b0).ravel()
    b0 = b0.astype(np.int64).ravel() % BINS
    h, w = mag.shape
    mag = mag.ravel()
    pixel = np.arange(h * w)
    ch = np.zeros((h * w, BINS), np.float32)
    ch[pixel, b0] = mag * (1 - w1)
    ch[pixel, (b0 + 1) % BINS] += mag * w1
    return ch.reshape(h, w, BINS)


def _cell_means(channels, cell):
    """Mean of each channel over the cell x cell square around every pixel (borders
    clipped: the square's part inside the image, over the full area)."""
    h, w = channels.shape[:2]
    c = np.pad(channels, ((1, 0), (1, 0), (0, 0))).cumsum(0).cumsum(1)
    lo = np.arange(max(h, w)) - cell // 2
    ys, ye = np.clip(lo[:h], 0, h), np.clip(lo[:h] + cell, 0, h)
    xs, xe = np.clip(lo[:w], 0, w), np.clip(lo[:w] + cell, 0, w)
    s = c[ye][:, xe] - c[ys][:, xe] - c[ye][:, xs] + c[ys][:, xs]
    return s / np.float32(cell * cell)


class _Descriptor:
    """The cell-mean maps of one crop, cached per cell size."""

    def __init__(self, grey):
        self.channels = _orientation_channels(grey)
        self.maps = {}

    def __call__(self, shapes, cell):
        """shapes (m, P, 2) crop px -> (m, F) float32: the appearance at cells ``cell``
        and ``cell // 2``, then the shape (centred, over SHAPE_SCALE)."""
        shapes = np.asarray(shapes, np.float32)
        parts = []
        for c in (cell, max(cell // 2, 1)):
            if c not in self.maps:
                self.maps[c] = _cell_means(self.channels, c)
            o = (np.arange(GRID, dtype=np.float32) - (GRID - 1) / 2) * c
            ox, oy = np.meshgrid(o, o)
            x = shapes[..., 0, None] + ox.ravel()
            y = shapes[..., 1, None] + oy.ravel()
            d = bilinear_sample(self.maps[c], x, y).reshape(*shapes.shape[:2], -1)
            d /= np.linalg.norm(d, axis=-1, keepdims=True) + 1e-3
            np.minimum(d, CLIP, out=d)
            d /= np.linalg.norm(d, axis=-1, keepdims=True) + 1e-3
            parts.append(d)
        parts.append((shapes - shapes.mean(axis=1, keepdims=True)) / SHAPE_SCALE)
        return np.concatenate(parts, axis=-1).reshape(len(shapes), -1)


def descriptors(grey, shapes, cell):
    """Descriptors (m, F) float32 of one grey crop (200, 200) at point sets shapes
    (m, P, 2) crop px, with coarse cell side ``cell`` px (training uses this too)."""
    return _Descriptor(grey)(shapes, cell)


def descend(grey, points, model, config=DescentConfig()):
    """Move ``model.moves`` of the points (P, 2) crop px by the learned steps of ``model``
    on the grey crop (200, 200); returns a DescentResult (the other points stay)."""
    points = np.asarray(points, np.float64).reshape(-1, 2)
    steps = len(model.cells) if config.steps is None else min(config.steps, len(model.cells))
    moves = list(model.moves)
    describe = _Descriptor(grey)
    path = [points]
    for k in range(steps):
        phi = describe(path[-1][None], model.cells[k])[0]
        nxt = path[-1].copy()
        nxt[moves] += (phi @ model.weights[k] + model.offsets[k]).reshape(-1, 2)
        path.append(nxt)
    return DescentResult(path[-1], np.array(path))


def load_descent_models(directory=None):
    """Read descent.npz/.json: {name: DescentModel} for the names of MODELS.  Raises
    MissingModelFile / InvalidModelFile."""
    a, _ = load_weights(WEIGHTS_NAME, {WEIGHTS_VERSION}, directory or WEIGHTS_DIR, REMAKE)
    return {name: DescentModel(tuple(int(c) for c in a[f"{name}_cells"]),
                               tuple(int(i) for i in a[f"{name}_moves"]),
                               a[f"{name}_weights"].astype(np.float32),
                               a[f"{name}_offsets"].astype(np.float32))
            for name in MODELS}
