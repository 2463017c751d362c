"""The most plausible configuration of the six corners (paper, Section 2.3, Eq. 1).

100,000 configurations H are drawn, one pixel from each corner's blob (uniformly), and the
maximiser of

    C(H) = sum_i alpha * log(1 / (1 + exp(-g_i(W_i)))) - M(H)

is kept, with g_i the i-th SVM's output at the drawn pixel and M the Mahalanobis term of a
Gaussian of training configurations.  Normalisation as in the paper: the outer corner of
the paper's "left eye" (the image-left one, cf. its Fig. 2: our ``right_eye_outer``) is the
origin and coordinates are divided by the width of the face box (the crop, 200 px), which
leaves a 10-dimensional vector.  (A Mahalanobis distance does not change under a common
scale, so only the choice of origin matters.)

M(H) is half the squared Mahalanobis distance, the Gaussian's negative log-density up to a
constant, as the paper's derivation (Eq. 2) implies.  Deviations, both chosen by person-wise
cross-validation on training people: alpha = 8 (paper: 4) and the result is the mean of the
20 best distinct configurations drawn (paper: the single maximiser; ``average=1``).
Everything is vectorised over the samples.  Coordinates: crop pixels, x right, y down.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput
from .points import CORNERS

__all__ = ["PlausibilityConfig", "CornerPrior", "PlausibilityResult",
           "choose_configuration", "normalise_configurations"]

#: Index in CORNERS of the corner used as origin (the paper's outer corner of the left eye).
ORIGIN = 0


@dataclass(frozen=True)
class PlausibilityConfig:
    """Sampling and weighting of Eq. 1."""

    #: Number of configurations drawn from the blobs (paper: 100,000).
    samples: int = 100_000
    #: Weight of the SVM log-sigmoid terms against the prior (paper: alpha = 4; 8 by the
    #: person-wise CV of core.training.corners.cv_configuration, 4.68 vs 4.72 px).
    alpha: float = 8.0
    #: Seed of the sampling (results are reproducible).
    seed: int = 0
    #: How many of the best distinct configurations to keep for display.
    keep: int = 20
    #: Width of the face box in crop pixels (the normalisation of Sec. 2.3).
    box_width: float = 200.0
    #: The result is the mean of this many best distinct configurations (1: the maximiser,
    #: as in the paper; 20 by the person-wise CV, 4.93 -> 4.72 px at alpha 4: it averages
    #: away the 1-pixel grid and the sampling noise).
    average: int = 20

    def __post_init__(self):
        for name in ("samples", "keep", "average"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise InvalidInput(f"PlausibilityConfig.{name} must be a whole number >= 1; got "
                                   f"{value!r}.")
        if self.average > self.samples:
            raise InvalidInput("PlausibilityConfig.average cannot exceed the configurations "
                               f"drawn ({self.samples}); got {self.average}.")
        if not (self.alpha >= 0 and self.box_width > 0):
            raise InvalidInput("PlausibilityConfig.alpha must be >= 0 and box_width > 0 crop px; "
                               f"got {self.alpha}, {self.box_width}.")


@dataclass(frozen=True, eq=False)
class CornerPrior:
    """Gaussian of normalised training configurations: mean (10,), cov (10, 10)."""

    mean: np.ndarray
    cov: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "_whiten", np.linalg.inv(np.linalg.cholesky(self.cov)))

    def half_sq_mahalanobis(self, h, box_width=200.0):
        """(n, 6, 2) crop-pixel configurations -> (n,) half squared Mahalanobis distance."""
        z = (normalise_configurations(h, box_width) - self.mean) @ self._whiten.T
        return 0.5 * np.einsum("nd,nd->n", z, z)


def normalise_configurations(h, box_width=200.0):
    """(n, 6, 2) crop px -> (n, 10): the other five corners relative to the origin corner,
    divided by the face box width."""
    h = np.asarray(h, np.float64)
    rel = (h - h[:, ORIGIN:ORIGIN + 1]) / box_width
    return np.delete(rel, ORIGIN, axis=1).reshape(len(h), -1)


def log_sigmoid(g):
    """log(1 / (1 + exp(-g))), stable for large |g|."""
    g = np.asarray(g, np.float64)
    return -np.logaddexp(0.0, -g)


@dataclass(frozen=True, eq=False)
class PlausibilityResult:
    """positions: (6, 2) crop px, the best configuration (or the mean of the
    ``average`` best); score: the best C(H);
    candidates: (k, 6, 2) the best distinct configurations drawn, best first, with
    candidate_scores (k,)."""

    positions: np.ndarray
    score: float
    candidates: np.ndarray
    candidate_scores: np.ndarray


def choose_configuration(blobs, prior, config=PlausibilityConfig()):
    """Eq. 1 over configurations drawn from six blobs.

    blobs: six pairs (points (n_i, 2) crop px, svm_outputs (n_i,)), in CORNERS order
    (``RefinementResult.blob_points``).  Returns a :class:`PlausibilityResult`.
    """
    if len(blobs) != len(CORNERS) or any(len(p) == 0 or len(p) != len(s) for p, s in blobs):
        raise InvalidInput("choose_configuration needs six non-empty blobs of points with one "
                           "SVM output each.")
    rng = np.random.default_rng(config.seed)
    n = int(config.samples)
    picks = [rng.integers(0, len(p), n) for p, _ in blobs]
    h = np.stack([np.asarray(p, np.float64)[i] for (p, _), i in zip(blobs, picks)], axis=1)
    lik = sum(log_sigmoid(np.asarray(s)[i]) for (_, s), i in zip(blobs, picks))
    score = config.alpha * lik - prior.half_sq_mahalanobis(h, config.box_width)
    order = np.argsort(-score, kind="stable")[:20 * max(config.keep, config.average)]
    _, first = np.unique(h[order].reshape(len(order), -1), axis=0, return_index=True)
    best = order[np.sort(first)]
    keep = best[: config.keep]
    positions = h[best[: max(1, config.average)]].mean(axis=0)
    return PlausibilityResult(positions, float(score[best[0]]), h[keep], score[keep])
