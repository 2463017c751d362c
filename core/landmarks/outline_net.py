"""A small convolutional network that moves the face's outline across the jaw line (beyond the
paper).

The descent (``core.landmarks.descent``) finds the 17 jaw-line points (``OUTLINE``) less well
than the inner ones, and its error lies mostly across the line (the face's edge), not along
it.  After the descent, each outline point gets a patch of the crop read in the jaw line's own
frame: the patch's x axis the line's outward normal at the point, taken from its neighbours
(``line_frames``), its y axis along the line; ``PATCH`` x ``PATCH`` patch pixels of
``spacing`` crop px each, sampled bilinearly (``core.landmarks.cnn.sample_patches``) and
normalised (``core.landmarks.cnn.normalised``).  The image-left points (the subject's right
side, ``MIRRORED``) are read with the patch's rows reversed, which makes each of them look as
its mirror partner on the other side does: one network serves both sides, with one kind of
point per mirror pair (``KIND``: 9 kinds, 0 at the ears to 8 at the chin).  The network (the
corner network's layout, ``core.landmarks.cnn.forward``: 3x3 convolutions with ReLU and 2x2
max pooling, a hidden layer, one (across, along) pair per kind) predicts the annotation's
offset from the patch centre in the patch's frame; the point moves by ``blend`` times its
across part (and its along part with ``OutlineNetConfig.along``), ``iterations`` times, each
time in the frames of the moved line.

Trained off-line (``python -m core.training.outline_net``, PyTorch, a training-only package)
on faces68's training people from starts displaced as the descent's outline errors are, under
photometric augmentation; stored as plain arrays (``outline_net.npz`` + ``.json``); prediction
is numpy.  Coordinates: crop pixels of the 200x200 reference frame, x right, y down, integer
pixel centres (``core.detection.crop``).
"""

from dataclasses import dataclass, replace
from functools import lru_cache
import time

import numpy as np

from ..errors import InvalidInput, InvalidModelFile
from ..io.imageops import to_grey
from ..io.storage import WEIGHTS_DIR, load_weights
from .cnn import CnnModel, forward, normalised, sample_patches

__all__ = ["OutlineNetConfig", "OutlineNetResult", "refine_outline", "refined_outline",
           "load_outline_model",
           "line_frames", "outline_patches", "KIND", "MIRRORED", "PATCH", "SPACING",
           "WEIGHTS_NAME", "WEIGHTS_VERSION"]

WEIGHTS_NAME = "outline_net"
WEIGHTS_VERSION = 1
REMAKE = "python -m core.training.outline_net"
#: Patch side, patch px.
PATCH = 32
#: Crop px per patch px (the patch covers PATCH * SPACING crop px).
SPACING = 1.5
#: Kind of each outline point: its mirror pair (0: the ears' ends, 8: the chin).
KIND = tuple(min(j, 16 - j) for j in range(17))
#: The points read with the patch's rows reversed (the image-left side, OUTLINE 0-7).
MIRRORED = tuple(j < 8 for j in range(17))


@dataclass(frozen=True)
class OutlineNetConfig:
    """enabled: run the network on the descent's outline (``core.landmarks.locating.
    locate_in_image``, its last pass); iterations: patches read and points moved, each in the
    frames of the line the last left; blend: share of the predicted offset taken; along: also
    move the points along the line (False: across it only); weights_dir: directory of
    outline_net.npz/.json (None: core/weights)."""

    enabled: bool = True
    iterations: int = 1
    blend: float = 0.75
    along: bool = False
    weights_dir: str = None

    def __post_init__(self):
        if not isinstance(self.enabled, bool) or not isinstance(self.along, bool):
            raise InvalidInput(f"OutlineNetConfig.enabled and .along are True or False; got "
                               f"{self.enabled!r} and {self.along!r}.")
        if not isinstance(self.iterations, int) or not 1 <= self.iterations <= 5:
            raise InvalidInput(f"OutlineNetConfig.iterations is a whole number from 1 to 5; "
                               f"got {self.iterations!r}.")
        if not 0.0 <= float(self.blend) <= 1.0:
            raise InvalidInput(f"OutlineNetConfig.blend is a share from 0 to 1; got "
                               f"{self.blend!r}.")


@dataclass(frozen=True, eq=False)
class OutlineNetResult:
    """positions: (17, 2) crop px, the outline moved; offsets: (iterations, 17, 2) crop px,
    each iteration's move."""

    positions: np.ndarray
    offsets: np.ndarray


def line_frames(outline):
    """Outline (..., 17, 2) crop px (OUTLINE order, image-left ear over the chin to the
    image-right ear) -> (normals, tangents), each (..., 17, 2) unit vectors: the tangent from
    each point's previous to its next neighbour (one-sided at the ends), the normal the
    tangent turned a quarter clockwise on screen (x right, y down), which points out of the
    face (down at the chin, left at the image-left ear)."""
    p = np.asarray(outline, np.float64)
    t = np.empty_like(p)
    t[..., 1:-1, :] = p[..., 2:, :] - p[..., :-2, :]
    t[..., 0, :] = p[..., 1, :] - p[..., 0, :]
    t[..., -1, :] = p[..., -1, :] - p[..., -2, :]
    t /= np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-9)
    n = np.stack([-t[..., 1], t[..., 0]], axis=-1)
    return n, t


def outline_patches(grey, outline, size=PATCH, spacing=SPACING, angles=None, scales=None):
    """Normalised patches (17, size, size) float32 of a grey crop (H, W) at the outline
    points (17, 2) crop px in their line frames: patch x along the outward normal, patch y
    along minus the tangent (``line_frames``), rows reversed for the MIRRORED points.
    ``angles`` (17,) radians turn each frame further and ``scales`` (17,) multiply its
    spacing (training's jitter; None: none).  Also returns the frames' angles (17,)."""
    n, _ = line_frames(outline)
    a = np.arctan2(n[:, 1], n[:, 0]) + (0 if angles is None else np.asarray(angles))
    s = spacing * (np.ones(len(a)) if scales is None else np.asarray(scales))
    patches = sample_patches(grey, outline, a, s, size)
    flip = np.array(MIRRORED)
    patches[flip] = patches[flip][:, ::-1]
    return normalised(patches), a


def _offsets(model, grey, outline):
    """The network's offsets (17, 2) in the patch frames (across, along), crop px."""
    patches, angles = outline_patches(grey, outline, int(model.meta["network"]["patch"]),
                                      float(model.meta["network"]["spacing"]))
    out = forward(model, patches).reshape(len(outline), -1, 2)
    d = out[np.arange(len(outline)), list(KIND)] * model.scale
    d[np.array(MIRRORED), 1] *= -1                        # rows reversed: along negated
    return d, angles


def refine_outline(grey, outline, model, config=OutlineNetConfig()):
    """Move the outline (17, 2) crop px of a grey crop (200, 200) across the jaw line by the
    network's offsets (``config``: iterations, blend, along): an OutlineNetResult."""
    g = np.asarray(grey, np.float32)
    p = np.array(outline, np.float64)
    if g.ndim != 2 or p.shape != (17, 2):
        raise InvalidInput("refine_outline needs a grey crop (H, W) and 17 outline points.")
    moves = []
    for _ in range(config.iterations):
        d, a = _offsets(model, g, p)
        across = d[:, :1] * np.stack([np.cos(a), np.sin(a)], 1)
        along = d[:, 1:] * np.stack([-np.sin(a), np.cos(a)], 1)
        step = config.blend * (across + along if config.along else across)
        p = p + step
        moves.append(step)
    return OutlineNetResult(p, np.array(moves))


def refined_outline(crop, found, config=OutlineNetConfig()):
    """A ``core.landmarks.locating.CornerResult`` of ``crop`` (a 200x200 FaceCrop) with its
    ``descent.outline`` moved by the network (``refine_outline``); its seconds added as
    "outline_net".  A result without an outline is returned as it is."""
    if found.descent.outline is None:
        return found
    t = time.perf_counter()
    model = load_outline_model(config.weights_dir)
    moved = refine_outline(to_grey(crop.image), found.descent.outline, model, config).positions
    return replace(found, descent=replace(found.descent, outline=moved),
                   timings=found.timings + (("outline_net", time.perf_counter() - t),))


@lru_cache(maxsize=4)
def load_outline_model(directory=None):
    """Read outline_net.npz/.json (cached) as a ``core.landmarks.cnn.CnnModel`` (out: 2 x 9
    rows, (across, along) per KIND, crop px over ``scale``).  Raises MissingModelFile,
    UnsupportedVersion or InvalidModelFile."""
    a, meta = load_weights(WEIGHTS_NAME, {WEIGHTS_VERSION}, directory or WEIGHTS_DIR, REMAKE)
    net = meta.get("network", {})
    convs = tuple((a[f"conv{i}_weight"].astype(np.float32), a[f"conv{i}_bias"].astype(np.float32))
                  for i in range(int(net.get("convs", 0))))
    if (not convs or convs[0][0].shape[1:] != (1, 3, 3) or "spacing" not in net
            or a["out_weight"].shape[0] != 2 * (max(KIND) + 1)):
        raise InvalidModelFile(f"outline_net.npz is not a network of grey patches, 3x3 "
                               f"convolutions and 9 kinds of outline point. Rebuild it with "
                               f"`{REMAKE}`.")
    hidden = (a["hidden_weight"].astype(np.float32), a["hidden_bias"].astype(np.float32))
    out = (a["out_weight"].astype(np.float32), a["out_bias"].astype(np.float32))
    return CnnModel(convs, hidden, out, float(net["scale"]), meta)
