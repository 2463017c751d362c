"""Eye and mouth corners by arrays of kernel ridge regressors (paper, Section 2.2 and 2.4).

For each of the six corners (:data:`CORNERS`) an array of 12 x 12 = 144 kernel ridge
regressors predicts the corner's position in the 200x200 crop.  Regressor (i, j) sees one
k x k window of the crop downscaled by s, the windows' centres evenly spaced on a 12 x 12
grid; each window is intensity-normalised (minus its mean, over its standard deviation).
The 144 predictions of a corner vote in 1-pixel bins and the fullest bin wins.

All six corners of one window share one solve (12 outputs: x and y of each corner), so the
learned state is, per window, one (N, 12) block of dual coefficients over the N downscaled
training crops, which are stored once (every window is cut from them).

Coordinates: crop pixels of the 200x200 reference frame, x right, y down, pixel centres at
integer coordinates (``core.detection.crop``).  Prediction is plain numpy: for each window,
``mean + K(x, X_train) @ dual_coef`` with ``K(a, b) = exp(-gamma * |a - b|^2)``.

Deviations from the paper, said plainly: the winning bin's position is the mean of the votes
that fell into it (the paper: the bin itself), ties between equally full bins go to the one
with most votes in its 3x3 neighbourhood.  Training crops are the detector's
(``core.training.corner_data.build_crops``).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import InvalidInput
from .points import CORNERS, NAMES

__all__ = ["RegressionConfig", "RegressionModel", "RegressionResult",
           "regress_corners"]

GRID = 12


@dataclass(frozen=True)
class RegressionConfig:
    """How the 144 votes of a corner become one position."""

    #: "bin": the paper's fullest 1-pixel bin; "median": the per-axis median of the votes.
    vote: str = "bin"
    #: Bin width in crop pixels (paper: 1).
    bin_size: float = 1.0

    def __post_init__(self):
        if self.vote not in ("bin", "median"):
            raise InvalidInput(f"RegressionConfig.vote must be 'bin' or 'median', not "
                               f"{self.vote!r}.")
        if not self.bin_size > 0:
            raise InvalidInput(f"RegressionConfig.bin_size must be positive crop px; got "
                               f"{self.bin_size}.")


@dataclass(frozen=True, eq=False)
class RegressionModel:
    """Learned state of the six regressor arrays (one kernel ridge solve per window).

    images: (N, S, S) float32, the N training crops downscaled to S = round(200 * scale)
        (grey, 0..255); prediction reads the windows from them (:attr:`kernel_terms`).
    dual_coef: (144, N, 12) float32, per window the dual coefficients for the 12 outputs
        (x, y of each corner of CORNERS, crop pixels, minus ``target_mean``).
    target_mean: (12,) float64, mean training target (crop pixels).
    gamma: Gaussian kernel width (1 / intensity-normalised unit squared); window: k;
    scale: s, the downscaling factor of the 200x200 crop before cutting windows.
    """

    images: np.ndarray
    dual_coef: np.ndarray
    target_mean: np.ndarray
    gamma: float
    window: int
    scale: float
    crop_size: int = 200

    @property
    def small_size(self):
        return self.images.shape[1]

    @cached_property
    def offsets(self):
        """(12,) int top-left offsets of the windows along each axis of the small image."""
        return window_offsets(self.small_size, self.window)

    @cached_property
    def centres(self):
        """(144, 2) window centres in crop pixels (x, y), row-major over the grid."""
        c = (self.offsets + (self.window - 1) / 2 + 0.5) * (self.crop_size / self.small_size) - 0.5
        X, Y = np.meshgrid(c, c)
        return np.stack([X.ravel(), Y.ravel()], axis=1)

    @cached_property
    def window_pixels(self):
        """(144, k*k) int flat indices into an (S, S) small image of each window's pixels,
        row-major over the grid and within the window (the order of :func:`windows`)."""
        k, size = self.window, self.small_size
        rows = self.offsets[:, None, None, None] + np.arange(k)[None, None, :, None]
        cols = self.offsets[None, :, None, None] + np.arange(k)[None, None, None, :]
        return (rows * size + cols).reshape(GRID * GRID, k * k)

    @cached_property
    def kernel_terms(self):
        """What the kernel needs of the normalised training windows, without cutting them.

        The windows are a fixed grid of k x k patches of the stored images, so the dot
        product of a normalised training window ``(a - mean_a) / max(sd_a, 1)`` with a
        vector x is ``(a . x - mean_a * sum(x)) / max(sd_a, 1)``, where ``a . x``
        is x placed at the window's pixels times the whole small image (one matrix product
        for all windows, :func:`predict_windows`); their means and deviations come from box
        sums.  Equals the (144, N, k*k) float32 windows of :func:`windows` to float32
        rounding, without their N * 144 * k*k floats.

        Returns images (N, S*S) float32, each small image minus its mean grey (so that the
        products stay small beside their rounding); mean (144, N) float32, the windows' means
        of those; scale (144, N) float32, 1 / max(sd, 1) (:func:`normalise`'s floor); sq
        (144, N) float32, the normalised windows' squared norms.
        """
        small = np.asarray(self.images, np.float64)
        small = small - small.mean(axis=(1, 2), keepdims=True)
        n = self.window ** 2
        mean = _box_sums(small, self.offsets, self.window) / n
        var = np.maximum(_box_sums(small * small, self.offsets, self.window) / n - mean ** 2, 0)
        scale = 1 / np.maximum(np.sqrt(var), 1.0)
        terms = small.reshape(len(small), -1), mean, scale, n * var * scale ** 2
        return tuple(np.ascontiguousarray(t, np.float32) for t in terms)


def _box_sums(small, offsets, k):
    """(N, S, S) -> (144, N) sums over the k x k windows (row-major grid), as two matrix
    products with the (12, S) 0/1 matrix of which pixels each window row/column covers."""
    n, size, _ = small.shape
    pixels = np.arange(size)
    cover = ((pixels >= offsets[:, None]) & (pixels < offsets[:, None] + k)).astype(small.dtype)
    columns = (small.reshape(n * size, size) @ cover.T).reshape(n, size, GRID)   # [n, y, j]
    return (cover @ columns).reshape(n, GRID * GRID).T                           # [i*12+j, n]


def window_offsets(small_size, k):
    """Top-left offsets of the 12 evenly spaced k-wide windows along a small_size axis."""
    if small_size < k:
        raise InvalidInput(f"A {k}x{k} window does not fit a {small_size}-pixel image.")
    return np.round(np.linspace(0, small_size - k, GRID)).astype(np.int64)


def downscale(grey, size):
    """(..., H, W) float images -> (..., size, size) by exact area averaging."""
    grey = np.asarray(grey, np.float32)
    return _area_matrix(grey.shape[-2], size) @ grey @ _area_matrix(grey.shape[-1], size).T


def _area_matrix(n, m):
    """(m, n) weights averaging the n source pixels each of the m target pixels covers."""
    edges = np.linspace(0, n, m + 1)
    lo, hi = edges[:-1, None], edges[1:, None]
    j = np.arange(n)[None, :]
    overlap = np.clip(np.minimum(hi, j + 1) - np.maximum(lo, j), 0, None)
    return (overlap / overlap.sum(axis=1, keepdims=True)).astype(np.float32)


def normalise(patches, floor=1.0):
    """Minus each row's mean, over its standard deviation (at least ``floor`` grey levels,
    so flat windows such as an occluding white rectangle become ~0, not noise)."""
    patches = np.asarray(patches, np.float32)
    mean = patches.mean(axis=-1, keepdims=True)
    std = patches.std(axis=-1, keepdims=True)
    return (patches - mean) / np.maximum(std, floor)


def windows(small, offsets, k):
    """(N, S, S) or (S, S) small images -> (144, N, k*k) normalised windows, row-major grid."""
    small = np.asarray(small, np.float32)
    if small.ndim == 2:
        small = small[None]
    view = np.lib.stride_tricks.sliding_window_view(small, (k, k), axis=(1, 2))
    w = view[:, offsets][:, :, offsets]                      # (N, 12, 12, k, k)
    w = w.reshape(small.shape[0], GRID * GRID, k * k).transpose(1, 0, 2)
    return normalise(w)


def rbf(sq_a, sq_b, dot, gamma):
    """Gaussian kernel from squared norms and dot products: exp(-gamma |a - b|^2)."""
    return np.exp(-gamma * np.maximum(sq_a + sq_b - 2 * dot, 0))


def predict_windows(model, grey):
    """(200, 200) grey crop -> (144, 6, 2) predictions of every window for every corner.

    The kernel's dot products come from the stored small images through
    :attr:`RegressionModel.kernel_terms` (equal, to float32 rounding, to those of the
    normalised training windows).
    """
    x = windows(downscale(grey, model.small_size), model.offsets, model.window)[:, 0]  # (144,d)
    images, mean, scale, train_sq = model.kernel_terms
    placed = np.zeros((GRID * GRID, images.shape[1]), np.float32)          # (144, S*S)
    placed[np.arange(GRID * GRID)[:, None], model.window_pixels] = x
    dot = (placed @ images.T - mean * x.sum(axis=1, keepdims=True)) * scale  # (144, N)
    k = rbf(train_sq, np.einsum("wd,wd->w", x, x)[:, None], dot, model.gamma)
    out = np.einsum("wn,wno->wo", k, np.asarray(model.dual_coef, np.float32)) + model.target_mean
    return out.reshape(GRID * GRID, len(CORNERS), 2)


def vote(predictions, bin_size=1.0):
    """(V, 2) votes in crop pixels -> (x, y) of the fullest bin, and its vote count.

    Bins are bin_size squares centred on multiples of bin_size.  Ties go to the bin with
    most votes in its 3x3 neighbourhood, then to the first in row-major order; the position
    returned is the mean of the votes inside the winning bin.
    """
    p = np.asarray(predictions, np.float64)
    cells = np.floor(p / bin_size + 0.5).astype(np.int64)
    lo = cells.min(axis=0) - 1
    idx = cells - lo
    shape = tuple(idx.max(axis=0) + 2)
    counts = np.zeros(shape[::-1], np.int64)                 # [y, x]
    np.add.at(counts, (idx[:, 1], idx[:, 0]), 1)
    padded = np.pad(counts, 1)
    hood = sum(padded[1 + dy:1 + dy + shape[1], 1 + dx:1 + dx + shape[0]]
               for dy in (-1, 0, 1) for dx in (-1, 0, 1))
    score = counts * (len(p) * 9 + 1) + hood
    best = np.unravel_index(np.argmax(score), score.shape)
    inside = (idx[:, 1] == best[0]) & (idx[:, 0] == best[1])
    return p[inside].mean(axis=0), int(counts[best])


@dataclass(frozen=True, eq=False)
class RegressionResult:
    """positions: (6, 2) float64 crop pixels in CORNERS order; votes: (6,) int, the size of
    each winning bin; predictions: (144, 6, 2) every regressor's estimate; centres: (144, 2)
    the window centres in crop pixels (for display)."""

    positions: np.ndarray
    votes: np.ndarray
    predictions: np.ndarray
    centres: np.ndarray


def regress_corners(grey, model, config=RegressionConfig()):
    """The six corners of a (200, 200) grey crop (float or uint8, 0..255), Section 2.2.

    Returns a :class:`RegressionResult` in crop pixels.
    """
    grey = np.asarray(grey)
    if grey.shape != (model.crop_size, model.crop_size):
        raise InvalidInput(f"Corner regression needs a {model.crop_size}x{model.crop_size} "
                           f"grey crop (core.detection.crop.crop_square); got shape {grey.shape}.")
    pred = predict_windows(model, grey)
    if config.vote == "median":
        pos = np.median(pred, axis=0)
        votes = np.full(len(CORNERS), GRID * GRID)
    else:
        pos, votes = zip(*(vote(pred[:, c], config.bin_size) for c in range(len(CORNERS))))
        pos, votes = np.array(pos), np.array(votes)
    return RegressionResult(np.asarray(pos, np.float64), np.asarray(votes), pred, model.centres)
