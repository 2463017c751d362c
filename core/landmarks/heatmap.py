"""A whole-face heatmap network for the 68 points (beyond the paper; an option, off by default).

Where the corner stages and the networks after them look at local evidence around each point,
this network sees the whole face crop at once.  Input: the grey 200x200 crop of
``locate_in_image``'s last pass (``core.detection.crop``'s reference frame), area-averaged to
N x N px (``downsampled``: an exact box filter, ``CROP / N`` crop px per input pixel; N the
weights file's ``network.input``, ``HeatmapModel.input_side``; ``INPUT`` = 80 for files that
predate the field's use) and normalised to zero mean over its standard deviation plus 2.55.  The network (numpy
``forward``, NHWC): an encoder of ``len(channels)`` stages, each two 3x3 convolutions with
ReLU, the first ``len(channels) - 1`` followed by 2x2 max pooling; a decoder of
``network.up`` stages, each a nearest-neighbour 2x upsampling, the encoder's map of that size
concatenated (skip connection) and one 3x3 convolution with ReLU; a 1x1 convolution to one
heatmap of logits per point (``POINTS68``: the iBUG 68 in their own order), ``heat`` x
``heat`` cells (N halved once per pooling the decoder does not undo).  A soft-argmax reads each
heatmap (softmax over its cells, the expected cell centre) as a sub-pixel point in crop px
(``soft_argmax``); with ``HeatmapConfig.window`` W the softmax is taken over the W x W cells
around the map's highest cell only (a local read, cut at the map's edge); its spread (the root of the
softmax's mean squared distance from that point, crop px) says how sure it is.  With
``HeatmapConfig.mirror`` the crop flipped left to right is read too, its heatmaps swapped to
their mirror partners (``IBUG68_MIRROR``), and the two sets of points averaged.

How the pipeline may use it (``CornerConfig.heatmap``, off by default): after the corner
network and before the outline network, the named points (``HeatmapConfig.points``: the seven,
or all 51 inner ones) move to ``blend`` of the way from where they stand to the network's
points (blend 1: the network's points alone; ``refined_by_heatmap``); or, with
``HeatmapConfig.start``, the last pass's descent starts from the network's six corners instead
of the paper stages' and the corner network follows as usual
(``core.landmarks.locating.started_by_heatmap``).

Trained off-line (``python -m core.training.heatmap``, PyTorch, training only) on faces68's
training people less the calibration people, the annotation in the model's convention, with
the corner stages' augmentation; stored as plain arrays (``heatmap.npz`` + ``.json``).
Coordinates: crop px of the 200x200 frame, x right, y down, integer pixel centres.
"""

from dataclasses import dataclass, replace
from functools import lru_cache
import time

import numpy as np

from ..errors import InvalidInput, InvalidModelFile
from ..io.storage import WEIGHTS_DIR, load_weights
from .cnn import conv3x3, max_pool, normalised
from .points import IBUG68_MIRROR, POINTS

__all__ = ["HeatmapConfig", "HeatmapModel", "HeatmapResult", "load_heatmap_model",
           "locate_heatmap", "refined_by_heatmap", "moved_by_heatmap", "downsampled", "normalised",
           "forward", "soft_argmax", "WEIGHTS_NAME", "WEIGHTS_VERSION", "CROP", "INPUT"]

WEIGHTS_NAME = "heatmap"
WEIGHTS_VERSION = 1
REMAKE = "python -m core.training.heatmap"
#: Side of the crop it reads (crop px), and the network's input side (px) of a weights file
#: whose json does not name one.
CROP, INPUT = 200, 80
#: The points, their heatmap channels' order: the iBUG 68.
POINTS68 = tuple(range(68))


@dataclass(frozen=True)
class HeatmapConfig:
    """enabled: run the network on ``locate_in_image``'s last pass (after the corner network);
    blend: the share of the way each point moves to the network's point (1: the network's
    point alone; 0.5: halfway); points: which points move, 7 (the six corners and the nose
    tip) or 51 (every inner point; the outline is never moved); mirror: also read the crop
    flipped and average; weights_dir: directory of heatmap.npz/.json (None: core/weights);
    start: instead of moving the points, run the last pass's descent again from the network's
    six corners, before the corner network (``core.landmarks.locating.started_by_heatmap``;
    blend and points then unused); window: 0 reads each heatmap by the soft-argmax over all
    its cells, an odd W >= 3 over the W x W cells around its highest cell only."""

    enabled: bool = False
    blend: float = 0.5
    points: int = 7
    mirror: bool = True
    weights_dir: str = None
    start: bool = False
    window: int = 0

    def __post_init__(self):
        if not all(isinstance(v, bool) for v in (self.enabled, self.mirror, self.start)):
            raise InvalidInput(f"HeatmapConfig.enabled, .mirror and .start are True or False; "
                               f"got {self.enabled!r}, {self.mirror!r} and {self.start!r}.")
        if not 0.0 <= float(self.blend) <= 1.0:
            raise InvalidInput(f"HeatmapConfig.blend is a share from 0 to 1; got {self.blend!r}.")
        if self.points not in (7, 51):
            raise InvalidInput(f"HeatmapConfig.points is 7 (the named points) or 51 (every "
                               f"inner point); got {self.points!r}.")
        if (isinstance(self.window, bool) or not isinstance(self.window, int)
                or not (self.window == 0 or (self.window >= 3 and self.window % 2 == 1))):
            raise InvalidInput(f"HeatmapConfig.window is 0 (the whole map) or an odd number of "
                               f"cells from 3 (a local read); got {self.window!r}.")


@dataclass(frozen=True, eq=False)
class HeatmapModel:
    """The network's arrays: encoder, a tuple per stage of two (weights (Cout, Cin, 3, 3),
    bias (Cout,)); decoder, one (weights, bias) per up stage (Cin = the stage below's
    channels + the skip's); head, (weights (68, C, 1, 1), bias (68,)); meta: the json;
    input_side: the network's input side, px (the json's ``network.input``)."""

    encoder: tuple
    decoder: tuple
    head: tuple
    meta: dict
    input_side: int = INPUT

    @property
    def heat(self):
        """Heatmap side, cells."""
        return self.input_side // 2 ** (len(self.encoder) - 1 - len(self.decoder))


@dataclass(frozen=True, eq=False)
class HeatmapResult:
    """points: (68, 2) crop px, iBUG order; spread: (68,) crop px, each heatmap's root mean
    squared distance from its point (the mirror read's averaged in)."""

    points: np.ndarray
    spread: np.ndarray


@lru_cache(maxsize=4)
def _area_matrix(n_in, n_out):
    """(n_out, n_in) float32: output pixel u the mean of input [u f, (u + 1) f), f = n_in /
    n_out, partial pixels weighted by their overlap (an exact box filter)."""
    f = n_in / n_out
    edges = np.arange(n_out + 1) * f
    lo, hi = edges[:-1, None], edges[1:, None]
    x = np.arange(n_in)[None]
    overlap = np.clip(np.minimum(hi, x + 1) - np.maximum(lo, x), 0, None)
    return (overlap / f).astype(np.float32)


def downsampled(grey, side=INPUT):
    """Grey crops (n, S, S) or (S, S) in [0, 255] -> (n, side, side) float32, box-filtered."""
    g = np.asarray(grey, np.float32)
    g = g[None] if g.ndim == 2 else g
    a = _area_matrix(g.shape[-1], side)
    return np.einsum("ux,nyx,vy->nvu", a, g, a, optimize=True).astype(np.float32)


def forward(model, images):
    """The network on normalised inputs (n, N, N) float32 (N = ``model.input_side``):
    heatmap logits (n, 68, heat, heat), as PyTorch computes them in training."""
    x = np.asarray(images, np.float32)[..., None]
    skips = []
    for i, stage in enumerate(model.encoder):
        for w, b in stage:
            x = conv3x3(x, w, b)
        if i < len(model.encoder) - 1:
            skips.append(x)
            x = max_pool(x)
    for w, b in model.decoder:
        x = np.repeat(np.repeat(x, 2, axis=1), 2, axis=2)
        x = conv3x3(np.concatenate([x, skips.pop()], axis=-1), w, b)
    w, b = model.head                                    # a 1x1 convolution, no ReLU
    n, h, wd, c = x.shape
    out = x.reshape(n * h * wd, c) @ w.reshape(len(w), -1).T + b
    return out.reshape(n, h, wd, -1).transpose(0, 3, 1, 2)


def soft_argmax(logits, crop=CROP, window=0):
    """Heatmap logits (n, K, H, W) -> points (n, K, 2) crop px and spread (n, K) crop px:
    the softmax over each map's cells, the expected cell centre, mapped to the crop (cell v
    covers input pixels [s v, s (v + 1)), s = N / W; input pixel u covers crop
    [u f, (u + 1) f), f = crop / N; so cell v covers crop [v crop / W, (v + 1) crop / W)).
    With an odd ``window`` W: the softmax over the W x W cells centred on each map's highest
    cell only (those inside the map), the other cells left out."""
    z = np.asarray(logits, np.float64)
    n, k, h, w = z.shape
    if window:
        r, c = np.divmod(z.reshape(n, k, h * w).argmax(axis=-1), w)
        half = window // 2
        inside = ((np.abs(np.arange(h)[:, None] - r[..., None, None]) <= half)
                  & (np.abs(np.arange(w) - c[..., None, None]) <= half))
        z = np.where(inside, z, -np.inf)
    z = z.reshape(n, k, h * w)
    p = np.exp(z - z.max(axis=-1, keepdims=True))
    p /= p.sum(axis=-1, keepdims=True)
    cx = (np.arange(w) + 0.5) * crop / w - 0.5          # cell centres, crop px
    cy = (np.arange(h) + 0.5) * crop / h - 0.5
    gx, gy = np.tile(cx, h), np.repeat(cy, w)
    x, y = p @ gx, p @ gy
    spread = np.sqrt(np.maximum(p @ gx ** 2 - x ** 2 + p @ gy ** 2 - y ** 2, 0))
    return np.stack([x, y], axis=-1), spread


def locate_heatmap(grey, model, mirror=True, window=0):
    """The 68 points of one grey crop (CROP, CROP) [0, 255]: a HeatmapResult (iBUG order,
    crop px); with ``mirror`` averaged with the crop flipped left to right read the same;
    ``window``: ``soft_argmax``'s (0: the whole map)."""
    g = np.asarray(grey, np.float32)
    if g.shape != (CROP, CROP):
        raise InvalidInput(f"locate_heatmap needs a grey {CROP}x{CROP} crop; got {g.shape}.")
    x = downsampled(g, model.input_side)
    if mirror:
        x = np.concatenate([x, x[:, :, ::-1]])
    pts, spread = soft_argmax(forward(model, normalised(x)), window=window)
    if mirror:
        back = pts[1][list(IBUG68_MIRROR)].copy()
        back[:, 0] = CROP - 1 - back[:, 0]
        return HeatmapResult((pts[0] + back) / 2,
                             (spread[0] + spread[1][list(IBUG68_MIRROR)]) / 2)
    return HeatmapResult(pts[0], spread[0])


def refined_by_heatmap(crop, found, model, config=HeatmapConfig(), keep_nose=False):
    """A CornerResult (``core.landmarks.locating``) of ``crop`` with its first
    ``config.points`` inner points moved by the network (:func:`moved_by_heatmap` of its
    :func:`locate_heatmap` read); its seconds added as "heatmap"."""
    from ..io.imageops import to_grey
    t = time.perf_counter()
    heat = locate_heatmap(to_grey(crop.image), model, config.mirror, config.window).points
    found = moved_by_heatmap(crop, found, heat, config, keep_nose)
    return replace(found, timings=found.timings + (("heatmap", time.perf_counter() - t),))


def moved_by_heatmap(crop, found, heat, config=HeatmapConfig(), keep_nose=False):
    """``found`` (a CornerResult of ``crop``) with its first ``config.points`` inner points
    (``POINTS`` order) moved ``config.blend`` of the way to the network's points ``heat``
    ((68, 2) crop px, iBUG order), in ``points``, ``points_original`` and
    ``descent.positions`` alike (the nose tip, ``POINTS`` row 6, stays where it is with
    ``keep_nose``)."""
    k = config.points
    positions = found.descent.positions.copy()
    keep = positions[6].copy()
    positions[:k] = (1 - config.blend) * positions[:k] + config.blend * heat[list(POINTS[:k])]
    if keep_nose:
        positions[6] = keep
    points = positions[:len(found.points)]
    return replace(found, points=points, points_original=crop.to_original(points),
                   descent=replace(found.descent, positions=positions))


def _pair(a, name):
    return a[name + "_weight"].astype(np.float32), a[name + "_bias"].astype(np.float32)


@lru_cache(maxsize=4)
def load_heatmap_model(directory=None):
    """Read heatmap.npz/.json (cached) as a HeatmapModel.  Raises MissingModelFile,
    UnsupportedVersion or InvalidModelFile (also when the arrays do not make the layout its
    json names, or its input side does not halve evenly at every pooling)."""
    a, meta = load_weights(WEIGHTS_NAME, {WEIGHTS_VERSION}, directory or WEIGHTS_DIR, REMAKE)
    net = meta.get("network", {})
    bad = InvalidModelFile(f"heatmap.npz does not hold the network its json describes (an "
                           f"encoder-decoder on N x N grey crops, N a multiple of 2 per "
                           f"pooling, 68 heatmaps). Rebuild it with `{REMAKE}`.")
    try:
        side, stages, up = int(net.get("input", INPUT)), len(net["channels"]), int(net["up"])
        if (int(net["points"]) != len(POINTS68) or side < 2 ** stages
                or side % 2 ** (stages - 1)):
            raise bad
        encoder = tuple((_pair(a, f"enc{i}a"), _pair(a, f"enc{i}b")) for i in range(stages))
        decoder = tuple(_pair(a, f"dec{j}") for j in range(up))
        head = _pair(a, "head")
    except (KeyError, TypeError, ValueError):
        raise bad from None
    cin = 1
    for (wa, ba), (wb, bb) in encoder:
        if wa.shape[1:] != (cin, 3, 3) or wb.shape[1:] != (len(wa), 3, 3) or len(ba) != len(wa):
            raise bad
        cin = len(wb)
    for j, (w, b) in enumerate(decoder):
        skip = len(encoder[stages - 2 - j][1][0])
        if w.shape[1:] != (cin + skip, 3, 3) or len(b) != len(w):
            raise bad
        cin = len(w)
    if head[0].shape != (len(POINTS68), cin, 1, 1) or not 0 <= up < stages:
        raise bad
    model = HeatmapModel(encoder, decoder, head, meta, side)
    if int(net.get("heat", model.heat)) != model.heat:
        raise bad
    return model
