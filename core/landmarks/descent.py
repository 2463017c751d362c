"""Supervised descent on the face's inner points: learned linear steps after Eq. 1 (beyond the paper).

The configuration chosen by Eq. 1 (``core.landmarks.plausibility``) is a plausible set of six blob
pixels, but each blob point was judged by a 31x31 window alone, and the nose tip of
``core.landmarks.nose`` is the conditional-Gaussian mean given the corners, which never looks at the
image.  This stage looks again at the crop around the points and moves them together, the
way the Supervised Descent Method does (Xiong and De la Torre, CVPR 2013): at the current
points x_k it reads a descriptor phi(x_k) of the image and steps

    x_{k+1} = x_k + W_k phi(x_k) + b_k,

with W_k and b_k learned by ridge regression from training crops whose points were
displaced from the annotation (a random similarity transform, a common shift and per-point
noise, a quarter of them much further; ``core.training.descent``), each step trained on
where the previous ones leave those samples.  One linear map for all coordinates: the step
of one point may use what the others see.

The points (``POINTS``): the seven named points of ``core.landmarks.points`` and, with them, every
other inner point of the iBUG 68 annotation (brows, nose, eyelids, lips; not the jaw line),
51 in all.  Only the seven are reported; the others are there because they are evidence
(a lip line tells where the mouth corners can be, the nostrils where the tip is).  The six
corners start where Eq. 1 put them, the other 45 at their conditional-Gaussian mean given
the six (``PointPrior``, fitted on the training annotation).  Measured on held-out training
people (``python -m core.training.descent --cv``): the six corners 3.43 -> 3.33 px and the
nose tip 4.63 -> 3.76 px against the earlier design of two models (the six corners alone,
then the nose tip alone).

The outline (``OUTLINE``, the 17 jaw-line points, weights version 3): after the inner
points, a second set of learned steps of the same kind moves the jaw line, started at its
conditional-Gaussian mean given the 51 inner points where the descent left them
(``OutlinePrior``); its descriptor is the same, over the 17 points.  The outline is an
addition: ``DescentResult.positions`` stay the 51 inner points, ``DescentResult.outline``
holds the jaw line (None with version-2 weights, which have no outline).

Convention: the weights' metadata names the convention their points follow (``convention``;
``core.training.convention``: the iBUG / 300-W convention of the model's landmark vertices).
The shipped steps (version 4) were trained on the annotation moved to that convention, so
they find it directly.  Steps trained on faces68's annotation as it is (version 2, and
version 3's inner steps) find faces68's annotators' habit; version-3 weights then carry a
correction (``correction``, per inner point an offset in the face's own eye frame, units of
the outer-eye-corner distance, ``to_convention``) that moves the found points to the model's
convention.  The outline is not corrected (its offset was not measurable).

Descriptor: per point and per step a 4 x 4 grid of cells (cell side c_k crop px, at two
scales c and c/2) around the point; per cell eight orientation bins of the crop's gradient
(unsigned, magnitude-weighted, soft-assigned to the two nearest bins), averaged over the
cell; each point's histogram L2-normalised, clipped at 0.2 and normalised again (as SIFT
does).  Then the shape itself: the points minus their mean, over SHAPE_SCALE px, so a step
can tell an implausible shape.  F = P x (2 x 4 x 4 x 8 + 2).  The cells shrink from step to
step (coarse to fine).

Coordinates: crop pixels of the 200x200 reference frame, x right, y down, integer pixel
centres (``core.detection.crop``).  Plain numpy.
"""

from dataclasses import dataclass, replace

import numpy as np

from ..errors import InvalidInput, InvalidModelFile
from ..io.imageops import bilinear_sample
from .points import NAMES, OUTLINE, POINTS
from ..io.storage import WEIGHTS_DIR, load_weights

__all__ = ["BINS", "GRID", "DescentConfig", "DescentModel", "DescentResult",
           "PointPrior", "OutlinePrior", "FaceDescent", "to_convention", "descriptors", "descend", "load_descent_model",
           "WEIGHTS_NAME", "WEIGHTS_VERSION"]

WEIGHTS_NAME = "descent"
WEIGHTS_VERSION = 4
#: Versions this Likeness reads: 2 (the inner points only), 3 (and the outline), 4 (the
#: same with the steps' weights as int8 per feature row, ``dequantised``).
READABLE_VERSIONS = {2, 3, 4}
REMAKE = "python -m core.training.descent"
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
    """How many of the learned steps to take (``steps``; None: all of them; 0: the stage is
    off), and how many times more the last step taken is taken again on the inner points
    (``repeat_last``; 0: each step once, as trained).  A learned step, a ridge regression,
    falls short of the remaining displacement; taking it again from where it left the
    points closes part of the rest (the outline's steps are taken once each)."""

    steps: int = None
    repeat_last: int = 1

    def __post_init__(self):
        if self.steps is not None and not (isinstance(self.steps, int) and self.steps >= 0):
            raise InvalidInput("DescentConfig.steps is a number of steps, 0 or more (None: all "
                               f"of them); got {self.steps!r}.")
        if not (isinstance(self.repeat_last, int) and 0 <= self.repeat_last <= 5):
            raise InvalidInput("DescentConfig.repeat_last is how many times more the last step "
                               f"is taken, 0 to 5; got {self.repeat_last!r}.")


@dataclass(frozen=True, eq=False)
class DescentModel:
    """The learned steps over P points: cells (k,) the coarse cell side of each step, crop
    px (its second scale is half of it); weights (k, F, 2P) float32; offsets (k, 2P)
    float32 (crop px, x and y of each point)."""

    cells: tuple
    weights: np.ndarray
    offsets: np.ndarray


@dataclass(frozen=True, eq=False)
class PointPrior:
    """Joint Gaussian of the P points (crop px): mean (P, 2), and gain (2 (P - 6), 12), the
    map from the six corners' deviation from their mean (x, y per point) to the conditional
    mean of the other points."""

    mean: np.ndarray
    gain: np.ndarray

    def start(self, corners):
        """Six corners (..., 6, 2) -> all P points (..., P, 2): the corners as given, the
        others at their conditional mean."""
        corners = np.asarray(corners, np.float64)
        d = (corners - self.mean[:6]).reshape(*corners.shape[:-2], 12)
        others = self.mean[6:] + (d @ self.gain.T).reshape(*corners.shape[:-2], -1, 2)
        return np.concatenate([corners, others], axis=-2)


@dataclass(frozen=True, eq=False)
class OutlinePrior:
    """Joint Gaussian of the inner points and the outline (crop px): inner_mean (P, 2) of the
    P inner points (``POINTS``), mean (Q, 2) of the Q outline points (``OUTLINE``), and gain
    (2Q, 2P), the map from the inner points' deviation from their mean to the outline's
    conditional mean."""

    inner_mean: np.ndarray
    mean: np.ndarray
    gain: np.ndarray

    def start(self, inner):
        """Inner points (..., P, 2) -> the outline's conditional mean (..., Q, 2)."""
        inner = np.asarray(inner, np.float64)
        d = (inner - self.inner_mean).reshape(*inner.shape[:-2], -1)
        return self.mean + (d @ self.gain.T).reshape(*inner.shape[:-2], -1, 2)


@dataclass(frozen=True, eq=False)
class DescentResult:
    """positions: (P, 2) crop px after the last step (the inner points, ``POINTS`` order);
    path: (steps taken + 1, P, 2), the start and every step's points; outline: (Q, 2) crop px,
    the jaw line in ``OUTLINE`` order after its own steps (None when the weights have no
    outline).  A stage that changes ``positions`` should keep the outline
    (``dataclasses.replace(result, positions=...)``)."""

    positions: np.ndarray
    path: np.ndarray
    outline: np.ndarray = None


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


def to_convention(points, offsets, right_outer=0, left_outer=3):
    """Points (..., K, 2) image or crop px moved by minus ``offsets`` (K, 2): per point, x
    along the unit eye axis u (from row ``right_outer`` to row ``left_outer``, the outer eye
    corners; 0 and 3 in ``POINTS`` order) and y along v = (-u_y, u_x) (down the face), in
    units of that outer-eye-corner distance.  Commutes with any similarity transform."""
    p = np.asarray(points, np.float64)
    axis = p[..., left_outer, :] - p[..., right_outer, :]
    d = np.linalg.norm(axis, axis=-1)
    u = axis / d[..., None]
    v = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    o = np.asarray(offsets, np.float64)
    return p - d[..., None, None] * (o[..., :1] * u[..., None, :] + o[..., 1:] * v[..., None, :])


def descend(grey, points, model, config=DescentConfig(), describe=None):
    """Move the points (P, 2) crop px by the learned steps of ``model`` on the grey crop
    (200, 200), the last one ``config.repeat_last`` times more; returns a DescentResult (no
    outline; its path has one entry per step taken).  ``describe``: the crop's cached
    descriptor maps, when another descent on the same crop made them."""
    points = np.asarray(points, np.float64).reshape(-1, 2)
    steps = len(model.cells) if config.steps is None else min(config.steps, len(model.cells))
    describe = describe or _Descriptor(grey)
    path = [points]
    order = list(range(steps)) + [steps - 1] * (config.repeat_last if steps else 0)
    for k in order:
        phi = describe(path[-1][None], model.cells[k])[0]
        path.append(path[-1] + (phi @ model.weights[k] + model.offsets[k]).reshape(-1, 2))
    return DescentResult(path[-1], np.array(path))


@dataclass(frozen=True, eq=False)
class FaceDescent:
    """The shipped stage: steps over the points ``POINTS`` and the prior their start comes
    from; with version-3 weights also the outline's steps (``OUTLINE``) and its prior, and
    the correction (P, 2) eye-frame units (``to_convention``) that moves the found inner
    points to ``convention``, the name of the convention they follow (the weights'
    metadata; None: no correction).  The outline starts from the uncorrected inner points
    (as it was trained)."""

    steps: DescentModel
    prior: PointPrior
    outline_steps: DescentModel = None
    outline_prior: OutlinePrior = None
    convention: str = "faces68"
    correction: np.ndarray = None

    def run(self, grey, corners, config=DescentConfig()):
        """From six corners (6, 2) crop px on the grey crop: a DescentResult over all the
        inner points (the first seven in NAMES order) and, with an outline model, the jaw
        line after as many of its steps as the config takes."""
        corners = np.asarray(corners, np.float64)
        if corners.shape != (6, 2) or not np.all(np.isfinite(corners)):
            raise InvalidInput(f"The descent needs six finite corners (6, 2); got "
                               f"{corners.shape}.")
        describe = _Descriptor(grey)
        inner = descend(grey, self.prior.start(corners), self.steps, config, describe)
        positions = inner.positions
        if self.correction is not None and (config.steps is None or config.steps > 0):
            positions = to_convention(positions, self.correction)
        if self.outline_steps is None:
            return DescentResult(positions, inner.path)
        start = self.outline_prior.start(inner.positions)
        outline = descend(grey, start, self.outline_steps, replace(config, repeat_last=0),
                          describe)
        return DescentResult(positions, inner.path, outline.positions)


def dequantised(arrays, key):
    """The step weights ``arrays[key]`` as float32: stored as float16 (versions 2, 3), or as
    int8 with one scale per feature row in ``arrays[key + "_scale"]`` (version 4; weights
    (k, F, 2P) = int8 (k, F, 2P) x scale (k, F, 1))."""
    w = arrays[key].astype(np.float32)
    scale = arrays.get(key + "_scale")
    if scale is None:
        return w
    if scale.shape != w.shape[:-1]:
        raise InvalidModelFile(f"descent.npz's {key}_scale does not fit {key}. Rebuild it "
                               f"with `{REMAKE}`.")
    return w * scale[..., None].astype(np.float32)


def load_descent_model(directory=None):
    """Read descent.npz/.json as a FaceDescent.  Raises MissingModelFile, UnsupportedVersion,
    or InvalidModelFile (also when the file's points are not ``POINTS``)."""
    a, meta = load_weights(WEIGHTS_NAME, READABLE_VERSIONS, directory or WEIGHTS_DIR, REMAKE)
    if tuple(int(i) for i in a["ibug"]) != POINTS:
        raise InvalidModelFile(f"descent.npz was trained for other points than this Likeness "
                               f"uses (core.landmarks.descent.POINTS). Rebuild it with `{REMAKE}`.")
    steps = DescentModel(tuple(int(c) for c in a["cells"]), dequantised(a, "weights"),
                         a["offsets"].astype(np.float32))
    prior = PointPrior(a["prior_mean"], a["prior_gain"])
    if int(meta["format_version"]) < 3:
        return FaceDescent(steps, prior)
    if tuple(int(i) for i in a["outline_ibug"]) != OUTLINE:
        raise InvalidModelFile(f"descent.npz's outline is not the points this Likeness uses "
                               f"(core.landmarks.points.OUTLINE). Rebuild it with `{REMAKE}`.")
    outline = DescentModel(tuple(int(c) for c in a["outline_cells"]),
                           dequantised(a, "outline_weights"),
                           a["outline_offsets"].astype(np.float32))
    correction = a.get("convention_correction")
    if correction is not None and correction.shape != (len(POINTS), 2):
        raise InvalidModelFile(f"descent.npz's convention correction is not one offset per "
                               f"point. Rebuild it with `{REMAKE}`.")
    return FaceDescent(steps, prior, outline,
                       OutlinePrior(a["prior_mean"], a["outline_mean"], a["outline_gain"]),
                       str(meta.get("convention", "faces68")), correction)
