"""Nose-tip candidates from the six corners by a conditional Gaussian (paper, Section 2.3 end).

A joint Gaussian of the six corners and the nose tip (14 numbers, crop pixels) is fitted on
training crops; given the corners, the nose tip is Gaussian with the conditional mean and
covariance.  Candidates are the pixels of a regular grid (3 px, paper Sec. 2.4) whose
Mahalanobis distance under the conditional is at most a threshold (paper: 1.1).

The model-based choice among the candidates (paper, Sec. 4) is not built yet: the nose tip
the corner pipeline reports is moved by the learned descent steps of ``core.landmarks.descent`` (which
start it at the same kind of conditional mean, given the corners, and look at the image);
the candidates are kept for display and for that choice.  Coordinates: crop pixels, x right,
y down.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput

__all__ = ["NoseConfig", "NoseModel", "NoseResult", "nose_candidates"]


@dataclass(frozen=True)
class NoseConfig:
    #: Largest Mahalanobis distance of a candidate under the conditional Gaussian (paper: 1.1).
    threshold: float = 1.1
    #: Spacing of the candidate grid in crop pixels (paper: 3).
    grid: float = 3.0


@dataclass(frozen=True, eq=False)
class NoseModel:
    """Joint Gaussian of (six corners, nose tip) in crop pixels: mean (14,), cov (14, 14),
    ordered x, y per point in NAMES order."""

    mean: np.ndarray
    cov: np.ndarray

    def conditional(self, corners):
        """(6, 2) corners -> nose mean (2,) and covariance (2, 2) given them."""
        c = np.asarray(corners, np.float64).ravel()
        m, s = self.mean, self.cov
        gain = np.linalg.solve(s[:12, :12], s[:12, 12:]).T          # (2, 12)
        return m[12:] + gain @ (c - m[:12]), s[12:, 12:] - gain @ s[:12, 12:]


@dataclass(frozen=True, eq=False)
class NoseResult:
    """mean (2,) and cov (2, 2) of the nose tip given the corners; candidates (n, 2) crop px."""

    mean: np.ndarray
    cov: np.ndarray
    candidates: np.ndarray


def nose_candidates(corners, model, config=NoseConfig()):
    """Nose-tip mean and candidates given six corners (6, 2) crop px."""
    corners = np.asarray(corners, np.float64)
    if corners.shape != (6, 2) or not np.all(np.isfinite(corners)):
        raise InvalidInput(f"nose_candidates needs six finite corners (6, 2); got {corners.shape}.")
    mean, cov = model.conditional(corners)
    radius = config.threshold * np.sqrt(np.linalg.eigvalsh(cov).max())
    g = np.arange(-np.ceil(radius / config.grid), np.ceil(radius / config.grid) + 1) * config.grid
    X, Y = np.meshgrid(mean[0] + g, mean[1] + g)
    pts = np.stack([X.ravel(), Y.ravel()], 1)
    d = pts - mean
    inside = np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov), d) <= config.threshold ** 2
    return NoseResult(mean, cov, pts[inside])
