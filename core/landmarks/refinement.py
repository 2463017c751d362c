"""Refinement of the regressed corners by SVM classification (paper, Section 2.3).

Per corner an RBF SVM classifies a 31x31 window of the 200x200 grey crop as "corner at the
window's reference point" or not.  The reference point sits vertically in the centre and
horizontally 8 pixels from the side away from the eye or mouth (paper, Fig. 2 and Sec. 2.4),
so the window covers the feature itself.  SVMs exist for the image-left corners only (the
paper's "left side": our ``right_eye_outer``, ``right_eye_inner``, ``mouth_right``, as the
subject's right is on the image's left); the other three are found by running them on the
mirrored crop.

The search covers the 19x19 pixels around the regression estimate; the blob of a corner is
every pixel whose SVM output exceeds t (initially 0), t lowered until the blob has at least
r = 25 pixels.

Deviation from the paper: each window is intensity-normalised (as the regressors' windows)
and projected on its first principal axes (64 by default) before the Gaussian kernel; this
keeps the shipped support vectors small and the search fast.  Decision value:
``K(z, support_vectors) @ dual_coef + intercept`` with ``K(a, b) = exp(-gamma |a - b|^2)``.

Coordinates: crop pixels, x right, y down, integer pixel centres.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput
from .points import CORNERS
from .regression import normalise, rbf

__all__ = ["WINDOW", "REFERENCE", "SVM_SOURCE", "RefinementConfig", "ClassifierModel",
           "RefinementResult", "refine_corners"]

#: Side of the classification window in crop pixels (paper: 31).
WINDOW = 31
#: (column, row) of the reference point inside the window, per corner of CORNERS: the
#: window extends 22 px towards the eye (mouth) and 8 px away from it.
REFERENCE = ((8, 15), (22, 15), (8, 15), (22, 15), (8, 15), (22, 15))
#: Per corner of CORNERS: (index of the corner whose SVM is used, mirrored?).
SVM_SOURCE = ((0, False), (1, False), (1, True), (0, True), (4, False), (4, True))


@dataclass(frozen=True)
class RefinementConfig:
    """Search and blob rules of Section 2.3."""

    #: Side of the square searched around the regression estimate, crop px (paper: 19).
    search: int = 19
    #: Initial SVM output threshold t (paper: 0).
    threshold: float = 0.0
    #: Smallest blob, in pixels (paper: r = 25).
    min_blob: int = 25

    def __post_init__(self):
        if not (isinstance(self.search, int) and self.search >= 3):
            raise InvalidInput("RefinementConfig.search is the side of the square searched, at "
                               f"least 3 crop px; got {self.search!r}.")
        if not (isinstance(self.min_blob, int) and self.min_blob >= 1):
            raise InvalidInput(f"RefinementConfig.min_blob must be at least 1 pixel; got "
                               f"{self.min_blob!r}.")


@dataclass(frozen=True, eq=False)
class ClassifierModel:
    """One corner's SVM: mean (961,) and basis (d, 961) float32 project a normalised
    window; support_vectors (m, d) float32, dual_coef (m,) float32, intercept, gamma;
    reference (col, row) of the reference point in the 31x31 window."""

    mean: np.ndarray
    basis: np.ndarray
    support_vectors: np.ndarray
    dual_coef: np.ndarray
    intercept: float
    gamma: float
    reference: tuple

    def decision_function(self, patches):
        """(n, 961) normalised windows -> (n,) float32 SVM outputs."""
        z = (np.asarray(patches, np.float32) - self.mean) @ self.basis.T
        sv = self.support_vectors.astype(np.float32)
        k = rbf(np.einsum("nd,nd->n", z, z)[:, None], np.einsum("md,md->m", sv, sv)[None],
                z @ sv.T, self.gamma)
        return k @ self.dual_coef.astype(np.float32) + self.intercept


def window_patches(grey, xs, ys, reference):
    """(H, W) grey crop, integer reference points xs, ys (n,) -> (n, 961) normalised
    31x31 windows; outside the crop the border is repeated."""
    pad = WINDOW
    g = np.pad(np.asarray(grey, np.float32), pad, mode="edge")
    view = np.lib.stride_tricks.sliding_window_view(g, (WINDOW, WINDOW))
    h, w = np.asarray(grey).shape
    cols = np.clip(np.asarray(xs, np.int64), -pad + reference[0], w - 1) - reference[0] + pad
    rows = np.clip(np.asarray(ys, np.int64), -pad + reference[1], h - 1) - reference[1] + pad
    return normalise(view[rows, cols].reshape(len(cols), -1))


@dataclass(frozen=True, eq=False)
class RefinementResult:
    """Per corner of CORNERS, crop pixels:

    origins: (6, 2) int, (x, y) of the search window's top-left pixel;
    scores: (6, S, S) float32 SVM output at every searched pixel ([row, col]);
    blobs: (6, S, S) bool, the blob pixels; thresholds: (6,) the final t per corner;
    positions: (6, 2) float64, the highest-scoring pixel of each search window.
    """

    origins: np.ndarray
    scores: np.ndarray
    blobs: np.ndarray
    thresholds: np.ndarray
    positions: np.ndarray

    def blob_points(self, corner):
        """(n, 2) crop pixels (x, y) of the blob of corner index ``corner`` and (n,) scores."""
        rows, cols = np.nonzero(self.blobs[corner])
        pts = np.stack([cols, rows], axis=1) + self.origins[corner]
        return pts.astype(np.float64), self.scores[corner][rows, cols]


def blob_mask(scores, threshold=0.0, min_blob=25):
    """Pixels above t, t lowered (to the min_blob-th highest score) until at least
    ``min_blob`` pixels pass.  Returns (mask, t)."""
    scores = np.asarray(scores)
    t = float(threshold)
    if np.count_nonzero(scores > t) < min_blob:
        t = float(np.sort(scores, axis=None)[::-1][min(min_blob, scores.size) - 1])
        return scores >= t, t
    return scores > t, t


def corner_scores(grey, centres, classifiers, search):
    """SVM outputs on the (search x search) pixels around each of the six centres (6, 2).

    Returns (origins (6, 2) int, scores (6, search, search) float32)."""
    grey = np.asarray(grey, np.float32)
    size = grey.shape[1]
    half = search // 2
    offs = np.arange(search) - half
    origins = np.empty((len(CORNERS), 2), np.int64)
    scores = np.empty((len(CORNERS), search, search), np.float32)
    mirrored = grey[:, ::-1]
    for c, (source, flip) in enumerate(SVM_SOURCE):
        cx, cy = np.round(centres[c]).astype(np.int64)
        origins[c] = (cx - half, cy - half)
        X, Y = np.meshgrid(cx + offs, cy + offs)
        image, xs = (mirrored, size - 1 - X) if flip else (grey, X)
        clf = classifiers[source]
        s = clf.decision_function(window_patches(image, xs.ravel(), Y.ravel(), clf.reference))
        scores[c] = s.reshape(search, search)
    return origins, scores


def refine_corners(grey, estimates, classifiers, config=RefinementConfig()):
    """Refine six corner estimates (6, 2) crop px on a (200, 200) grey crop, Section 2.3.

    classifiers: dict corner index (0, 1, 4) -> :class:`ClassifierModel`.
    Returns a :class:`RefinementResult`.
    """
    estimates = np.asarray(estimates, np.float64)
    if estimates.shape != (len(CORNERS), 2) or not np.all(np.isfinite(estimates)):
        raise InvalidInput(f"Refinement needs six finite corner estimates (6, 2) in crop "
                           f"pixels; got shape {estimates.shape}.")
    if config.search < 1 or config.min_blob < 1:
        raise InvalidInput("RefinementConfig.search and min_blob must be at least 1.")
    origins, scores = corner_scores(grey, estimates, classifiers, config.search)
    blobs = np.empty(scores.shape, bool)
    thresholds = np.empty(len(CORNERS))
    positions = np.empty((len(CORNERS), 2))
    for c in range(len(CORNERS)):
        blobs[c], thresholds[c] = blob_mask(scores[c], config.threshold, config.min_blob)
        r, k = np.unravel_index(np.argmax(scores[c]), scores[c].shape)
        positions[c] = origins[c] + (k, r)
    return RefinementResult(origins, scores, blobs, thresholds, positions)
