"""A small convolutional network that refines the six corners and the nose tip (beyond the paper).

After the descent (``core.landmarks.descent``) each of the seven named points gets a patch of
the crop around where it stands: ``PATCH`` x ``PATCH`` crop pixels, centred on the point,
sampled bilinearly, each patch normalised to zero mean and unit contrast.  The points of the
subject's right side (the image's left: ``MIRRORED``) are read flipped left to right, so one
network sees every eye corner as a left one: four kinds of point (outer eye corner, inner eye
corner, mouth corner, nose tip, ``KIND``).  The network (three 3x3 convolutions with ReLU, each
followed by 2x2 max pooling, then a hidden layer and one (dx, dy) output pair per kind)
predicts where the point's annotation lies from the patch's centre, crop px; the point moves
by ``CnnConfig.blend`` times that, ``CnnConfig.iterations`` times (each time a new patch at
the moved point).  A file may hold an ensemble: several networks of the same layout trained
from different seeds (``CnnModel.others``), whose offsets are averaged (``CnnConfig.members``
says how many are used).

Trained off-line (``python -m core.training.cnn``, PyTorch, a training-only package) on the
corner stages' training crops with the annotation in the model's convention, from starts
displaced as the descent's errors are, under studio-light and blur/sharpen augmentation; the
network is stored as plain arrays (``cnn.npz`` + ``.json``), and prediction here is numpy:
each convolution an im2col matrix product (``forward``).  Coordinates: crop pixels of the
200x200 reference frame, x right, y down, integer pixel centres (``core.detection.crop``).
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InvalidInput, InvalidModelFile
from ..io.storage import WEIGHTS_DIR, load_weights

__all__ = ["CnnConfig", "CnnModel", "CnnResult", "refine_with_cnn", "load_cnn_model",
           "sample_patches", "normalised", "forward", "conv3x3", "max_pool", "WEIGHTS_NAME",
           "WEIGHTS_VERSION"]

WEIGHTS_NAME = "cnn"
#: Format 2 adds ensemble members (``network.members``; arrays of member j > 0 prefixed
#: ``m{j}_``); format 1 (one network) is still read.
WEIGHTS_VERSION = 2
REMAKE = "python -m core.training.cnn"
#: Patch side, crop px (one patch pixel a crop pixel).
PATCH = 40
#: Kind of each of the seven named points (core.landmarks.points.NAMES): 0 outer eye corner,
#: 1 inner eye corner, 2 mouth corner, 3 nose tip.
KIND = (0, 1, 1, 0, 2, 2, 3)
#: The points read flipped left to right (the subject's right side: NAMES 0, 1, 4).
MIRRORED = (True, True, False, False, True, False, False)


@dataclass(frozen=True)
class CnnConfig:
    """enabled: run the network after the descent (``core.landmarks.locating.locate_in_image``,
    its last pass); iterations: patches read and points moved, each from where the last left
    them; blend: share of the predicted offset taken (1: the network's point; 0.5: halfway
    between it and the descent's); points: how many of the seven named points move (6: the
    corners, 7: the nose tip too); members: how many of the file's ensemble networks
    average their offsets (None: all; 1: its first network alone); weights_dir: directory of
    cnn.npz/.json (None: core/weights)."""

    enabled: bool = True
    iterations: int = 1
    blend: float = 0.5
    points: int = 7
    members: int = None
    weights_dir: str = None

    def __post_init__(self):
        if not isinstance(self.enabled, bool):
            raise InvalidInput(f"CnnConfig.enabled is True or False; got {self.enabled!r}.")
        if not isinstance(self.iterations, int) or not 1 <= self.iterations <= 5:
            raise InvalidInput(f"CnnConfig.iterations is a whole number from 1 to 5; got "
                               f"{self.iterations!r}.")
        if not 0.0 <= float(self.blend) <= 1.0:
            raise InvalidInput(f"CnnConfig.blend is a share from 0 to 1; got {self.blend!r}.")
        if self.points not in (6, 7):
            raise InvalidInput(f"CnnConfig.points is 6 (the corners) or 7 (and the nose tip); "
                               f"got {self.points!r}.")
        if self.members is not None and (not isinstance(self.members, int)
                                         or isinstance(self.members, bool) or self.members < 1):
            raise InvalidInput(f"CnnConfig.members is None (all the file's networks) or a whole "
                               f"number from 1; got {self.members!r}.")


@dataclass(frozen=True, eq=False)
class CnnModel:
    """The network's arrays: convs, a list of (weights (Cout, Cin, 3, 3), bias (Cout,));
    hidden and out, (weights (out, in), bias (out,)); out has 2 x 4 rows, (dx, dy) per KIND,
    crop px over ``scale``; others: the ensemble's further networks (CnnModel each, no others
    of their own), whose offsets ``refine_with_cnn`` averages with this one's."""

    convs: tuple
    hidden: tuple
    out: tuple
    scale: float
    meta: dict
    others: tuple = ()

    @property
    def members(self):
        """The ensemble's networks, this one first (a tuple of CnnModel)."""
        return (self,) + tuple(self.others)


@dataclass(frozen=True, eq=False)
class CnnResult:
    """positions: (K, 2) crop px, the points moved (K = CnnConfig.points; the others not in
    it); offsets: (iterations, K, 2) crop px, each iteration's move."""

    positions: np.ndarray
    offsets: np.ndarray


def sample_patches(grey, centres, angles=None, scales=None, size=PATCH):
    """Bilinear patches (n, size, size) float32 of ``grey`` (H, W) in [0, 255] around centres
    (n, 2) crop px: patch pixel (i, j) reads the crop at centre + R(angle) s (j - c, i - c),
    c = (size - 1) / 2; angles (n,) radians and scales (n,) default to 0 and 1.  Outside the
    crop reads the nearest edge pixel."""
    centres = np.asarray(centres, np.float64)
    n = len(centres)
    g = np.asarray(grey, np.float32)
    c = (size - 1) / 2
    u = np.arange(size) - c
    du, dv = np.meshgrid(u, u)                          # du: x, dv: y of the patch
    a = np.zeros(n) if angles is None else np.asarray(angles, np.float64)
    s = np.ones(n) if scales is None else np.asarray(scales, np.float64)
    cos, sin = (np.cos(a) * s)[:, None, None], (np.sin(a) * s)[:, None, None]
    x = centres[:, 0, None, None] + cos * du - sin * dv
    y = centres[:, 1, None, None] + sin * du + cos * dv
    h, w = g.shape
    x, y = np.clip(x, 0, w - 1), np.clip(y, 0, h - 1)
    x0 = np.minimum(np.floor(x).astype(np.int64), w - 2)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 2)
    fx, fy = (x - x0).astype(np.float32), (y - y0).astype(np.float32)
    top = g[y0, x0] * (1 - fx) + g[y0, x0 + 1] * fx
    bottom = g[y0 + 1, x0] * (1 - fx) + g[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def normalised(patches):
    """Patches (n, S, S) in [0, 255] -> zero mean, over their standard deviation plus 2.55
    (1% of white): (n, S, S) float32."""
    p = np.asarray(patches, np.float32)
    m = p.mean(axis=(1, 2), keepdims=True)
    return (p - m) / (p.std(axis=(1, 2), keepdims=True) + 2.55)


def conv3x3(x, weights, bias):
    """x (n, H, W, Cin) -> ReLU(conv) (n, H, W, Cout): a 3x3 cross-correlation with one pixel
    of zero padding (PyTorch's Conv2d(padding=1)), as an im2col matrix product."""
    n, h, w, cin = x.shape
    p = np.pad(x, ((0, 0), (1, 1), (1, 1), (0, 0)))
    cols = np.lib.stride_tricks.sliding_window_view(p, (3, 3), axis=(1, 2))  # n,H,W,Cin,3,3
    cols = cols.reshape(n * h * w, cin * 9)
    out = cols @ weights.reshape(len(weights), -1).T + bias
    return np.maximum(out, 0).reshape(n, h, w, -1)


def max_pool(x):
    """2x2 max pooling, floor: (n, H, W, C) -> (n, H // 2, W // 2, C)."""
    n, h, w, c = x.shape
    x = x[:, :h // 2 * 2, :w // 2 * 2]
    return x.reshape(n, h // 2, 2, w // 2, 2, c).max(axis=(2, 4))


def forward(model, patches):
    """The network on normalised patches (n, S, S) float32: (n, 8) outputs, (dx, dy) per
    KIND in units of crop px over ``model.scale``, as PyTorch computes it in training."""
    x = np.asarray(patches, np.float32)[..., None]
    for w, b in model.convs:
        x = max_pool(conv3x3(x, w, b))
    x = x.transpose(0, 3, 1, 2).reshape(len(x), -1)       # PyTorch's (C, H, W) flattening
    x = np.maximum(x @ model.hidden[0].T + model.hidden[1], 0)
    return x @ model.out[0].T + model.out[1]


def _offsets(model, grey, points, members=None):
    """The network's offsets (K, 2) crop px for the first K named points (K <= 7): the mean
    over the first ``members`` of the ensemble (None: all) on the same patches."""
    k = len(points)
    patches = sample_patches(grey, points)
    flip = np.array(MIRRORED[:k])
    patches[flip] = patches[flip][:, :, ::-1]
    x = normalised(patches)
    nets = model.members[:members]
    d = np.mean([(forward(m, x).reshape(k, 4, 2)[np.arange(k), list(KIND[:k])] * m.scale)
                 for m in nets], axis=0)
    d[flip, 0] *= -1
    return d


def refine_with_cnn(grey, points, model, config=CnnConfig()):
    """Move the named points (>= K, 2) crop px (NAMES order; K = ``config.points``) in a grey
    crop (200, 200) by the network's offsets, ``config.iterations`` times, each by
    ``config.blend`` of the offset: a CnnResult."""
    g = np.asarray(grey, np.float32)
    if g.ndim != 2:
        raise InvalidInput("refine_with_cnn needs a grey crop (H, W).")
    p = np.array(points, np.float64)[:config.points]
    moves = []
    for _ in range(config.iterations):
        d = config.blend * _offsets(model, g, p, config.members)
        p = p + d
        moves.append(d)
    return CnnResult(p, np.array(moves))


def _member(a, meta, prefix=""):
    """One network's arrays (names ``prefix`` + conv0_weight, ...) as a CnnModel."""
    f = lambda name: a[prefix + name].astype(np.float32)  # noqa: E731
    convs = tuple((f(f"conv{i}_weight"), f(f"conv{i}_bias"))
                  for i in range(int(meta["network"]["convs"])))
    if convs[0][0].shape[1:] != (1, 3, 3) or int(meta["network"]["patch"]) != PATCH:
        raise InvalidModelFile(f"cnn.npz is not a network of {PATCH}x{PATCH} grey patches and "
                               f"3x3 convolutions. Rebuild it with `{REMAKE}`.")
    return CnnModel(convs, (f("hidden_weight"), f("hidden_bias")),
                    (f("out_weight"), f("out_bias")), float(meta["network"]["scale"]), meta)


@lru_cache(maxsize=4)
def load_cnn_model(directory=None):
    """Read cnn.npz/.json (cached), format 1 (one network) or 2 (``network.members``
    networks: the first as the CnnModel, the rest its ``others``).  Raises MissingModelFile,
    UnsupportedVersion or InvalidModelFile."""
    a, meta = load_weights(WEIGHTS_NAME, {1, WEIGHTS_VERSION}, directory or WEIGHTS_DIR, REMAKE)
    n = int(meta["network"].get("members", 1)) if meta["format_version"] >= 2 else 1
    others = tuple(_member(a, meta, f"m{j}_") for j in range(1, n))
    first = _member(a, meta)
    return CnnModel(first.convs, first.hidden, first.out, first.scale, meta, others)
