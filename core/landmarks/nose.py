"""Nose-tip candidates from the six corners by a conditional Gaussian (paper, Section 2.3 end).

A joint Gaussian of the six corners and the nose tip (14 numbers, crop pixels) is fitted on
training crops; given the corners, the nose tip is Gaussian with the conditional mean and
covariance.  Candidates are the pixels of a regular grid (3 px, paper Sec. 2.4) whose
Mahalanobis distance under the conditional is at most a threshold (paper: 1.1).

The model-based choice among the candidates (paper, Sec. 4, ``choose_nose``): for each
candidate (and the learned descent's own estimate, ``core.landmarks.descent``) the MAP fit
of shape and pose to the five points with that nose tip (Eq. 22, all candidates at once as
array operations, ``fit_five_batched``), then the MAP colour fit of the fitted nose's
vertices under the colour model with the photo's light and gains
(``core.model.colour.fit_colour``); the measure (``NoseChoiceConfig.measure``) picks the
candidate: the paper's least ||c_shape||^2 + ||c_colour||^2, that plus the colour residual,
the shape term alone, or the descent's estimate as it is (the candidates only scored).
Coordinates: crop pixels, x right, y down.
"""

import time
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput
from ..io.imageops import bilinear_sample
from ..model.colour import fit_colour, load_colour_model
from ..model.morphable_model import load_model
from ..texture.shading import srgb_to_linear
from .points import FIT_NAMES, NAMES

__all__ = ["NoseConfig", "NoseModel", "NoseResult", "nose_candidates", "NoseChoiceConfig",
           "NoseChoice", "choose_nose", "fit_five_batched", "MEASURES"]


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
    """mean (2,) and cov (2, 2) of the nose tip given the corners; candidates (n, 2) crop px;
    choice: the candidates scored by the model (``choose_nose``), when that ran."""

    mean: np.ndarray
    cov: np.ndarray
    candidates: np.ndarray
    choice: "NoseChoice" = None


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


# ---------------------------------------------------------------------------------------
# The model-based choice among the candidates (paper, Section 4).

#: What picks the nose tip: "descent" (the learned descent's estimate, the candidates only
#: scored), "shape" (the least ||c_shape||^2), "paper" (the least ||c_shape||^2 +
#: ||c_colour||^2, Section 4) or "residual" (the paper's plus the colour fit's residual).
MEASURES = ("descent", "shape", "paper", "residual")


@dataclass(frozen=True)
class NoseChoiceConfig:
    """measure: one of MEASURES; eta: sigma_N^2 of the five points in cm^2 (the MAP fit's,
    ``core.fitting.LandmarkFitConfig``); passes: linearisation passes of the batched fit;
    colour_modes: modes of the colour model fitted (None: all); min_cos: nose vertices seen
    more obliquely than this cosine are left out of the colour fit (there is no z-buffer:
    the nose's front faces the camera), and only the vertices every candidate sees count
    (``min_common``); colour_rounds: light / coefficient rounds."""

    measure: str = "descent"
    eta: float = 0.09
    passes: int = 5
    colour_modes: int = None
    min_cos: float = 0.35
    colour_rounds: int = 2
    #: Fewer nose vertices than this seen by every candidate and each candidate's colour
    #: fit uses the vertices it sees itself.
    min_common: int = 100
    #: The vertices of the colour fit: "nose" (the paper's nose region) or "centre" (the
    #: nose with the cheeks beside it and the upper lip, from eye to mouth height).
    region: str = "nose"

    def __post_init__(self):
        if self.measure not in MEASURES:
            raise InvalidInput(f"NoseChoiceConfig.measure must be one of {', '.join(MEASURES)}; "
                               f"got {self.measure!r}.")
        if self.region not in ("nose", "centre"):
            raise InvalidInput(f"NoseChoiceConfig.region must be 'nose' or 'centre'; got "
                               f"{self.region!r}.")
        if self.eta <= 0 or self.passes < 1 or not 0 <= self.min_cos < 1:
            raise InvalidInput("NoseChoiceConfig needs eta > 0, passes >= 1 and 0 <= min_cos < 1.")


@dataclass(frozen=True, eq=False)
class NoseChoice:
    """The candidates scored.  candidates (n,2) crop px (the grid's, then the descent's
    estimate last); shape (n,) ||c_shape||^2 of the MAP fit to the five points with the
    candidate as nose tip; colour (n,) ||c_colour||^2 of the MAP colour fit of the nose
    region; residual (n,) that fit's residual (sum of squared residuals over the noise
    variance); seen (n,) nose vertices the colour fit used; measure and chosen (index);
    seconds: (shape term, colour term) for all candidates."""

    candidates: np.ndarray
    shape: np.ndarray
    colour: np.ndarray
    residual: np.ndarray
    seen: np.ndarray
    measure: str
    chosen: int
    seconds: tuple = (0.0, 0.0)

    def scores(self, measure=None):
        """(n,) the score of each candidate under a measure (lower is better)."""
        measure = measure or self.measure
        if measure == "shape":
            return self.shape
        if measure == "paper":
            return self.shape + self.colour
        if measure == "residual":
            return self.shape + self.colour + self.residual
        out = np.full(len(self.candidates), np.inf)   # "descent": its own estimate
        out[-1] = 0.0
        return out

    @property
    def position(self):
        return self.candidates[self.chosen]


_J = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])     # model (y up) -> image (y down)


def _rodrigues(w):
    """(B,3) axis-angle -> (B,3,3) rotations."""
    theta = np.sqrt((w * w).sum(1))
    k = w / np.maximum(theta, 1e-12)[:, None]
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K = K - np.transpose(K, (0, 2, 1))
    st, ct = np.sin(theta)[:, None, None], (1 - np.cos(theta))[:, None, None]
    # K @ K = k k^T - I for a unit axis.
    return np.eye(3) * np.cos(theta)[:, None, None] + st * K + ct * k[:, :, None] * k[:, None, :]


def fit_five_batched(points, vertex_ids, model, eta=0.09, passes=5, n_identity=100):
    """The MAP fit of identity and pose (Eq. 20-22, ``core.fitting.fit_landmarks`` without
    expressions) to B sets of points at once, as array operations.

    points (B,n,2) px of model vertices vertex_ids (n,).  Returns identity (B,K),
    rotation (B,3,3), scale (B,) px/cm, translation (B,2) px."""
    q = np.asarray(points, np.float64)
    Bn, n = q.shape[:2]
    ids = np.asarray(vertex_ids, np.int64)
    K = min(n_identity, model.n_identity)
    X0 = model.mean[ids].astype(np.float64)                                   # (n,3)
    Bm = np.transpose(model.identity[:K, ids, :].astype(np.float64), (1, 2, 0))  # (n,3,K)
    Bflat = np.transpose(Bm, (1, 0, 2)).reshape(3, n * K)
    # Start: frontal, least-squares scale and shift (as fit_landmarks starts).
    x2 = X0 @ _J.T
    dx = x2 - x2.mean(0)
    dq = q - q.mean(1, keepdims=True)
    s = np.abs((dx * dq).sum((1, 2)) / max((dx * dx).sum(), 1e-12))
    s = np.where(s > 0, s, 1.0)
    t = q.mean(1) - s[:, None] * x2.mean(0)
    R = np.tile(np.eye(3), (Bn, 1, 1))
    c = np.zeros((Bn, K))
    for _ in range(passes):
        JR = _J @ R                                                            # (B,2,3)
        X = X0 + (c @ Bm.reshape(3 * n, K).T).reshape(Bn, n, 3)              # (B,n,3)
        # Rows ordered (image axis, point): x of every point, then y.
        Q = (JR @ Bflat).reshape(Bn, 2 * n, K)                                # / s below
        y = np.transpose((q - (np.einsum("nj,bij->bni", X0, JR) * s[:, None, None] + t[:, None]))
                         / s[:, None, None], (0, 2, 1)).reshape(Bn, 2 * n)
        S = np.zeros((Bn, n, 3, 3))
        S[..., 0, 1], S[..., 0, 2] = X[..., 2], -X[..., 1]
        S[..., 1, 0], S[..., 1, 2] = -X[..., 2], X[..., 0]
        S[..., 2, 0], S[..., 2, 1] = X[..., 1], -X[..., 0]
        P = np.empty((Bn, n, 2, 6))
        P[..., 0:3] = np.einsum("bij,bnjk->bnik", JR, S)
        P[..., 3] = np.einsum("bnj,bij->bni", X, JR) / s[:, None, None]
        P[..., 4:6] = np.eye(2) / s[:, None, None, None]
        P = np.transpose(P, (0, 2, 1, 3)).reshape(Bn, 2 * n, 6)
        Pt = np.transpose(P, (0, 2, 1))
        Pp = np.linalg.solve(Pt @ P, Pt)                                       # (B,6,2n)
        M = np.eye(2 * n) - P @ Pp
        MQ, My = M @ Q, np.einsum("bij,bj->bi", M, y)
        # Eq. 22, c = (A^T A + eta I)^-1 A^T y, as A^T (A A^T + eta I)^-1 y (2n x 2n).
        G = MQ @ np.transpose(MQ, (0, 2, 1)) + eta * np.eye(2 * n)
        c = (np.transpose(MQ, (0, 2, 1)) @ np.linalg.solve(G, My[..., None]))[..., 0]
        p = (Pp @ (y - (Q @ c[..., None])[..., 0])[..., None])[..., 0]
        R = R @ _rodrigues(p[:, :3])
        s = s + p[:, 3]
        t = t + p[:, 4:6]
    return c, R, s, t


def _nose_region(model, colour_model, region="nose"):
    """Vertices of the colour fit (model vertex ids (m,), their rows in the colour model)
    and the triangles around them (for normals).  "nose": the mean shape's nose from the
    root (landmark 27) to 0.7 cm below the nostrils' base (33), 1.6 times as wide as the
    nostrils (31-35); "centre": that and the cheeks and upper lip within 0.8 of the outer
    eye corners' half distance, from 0.8 cm below the eye corners to 0.3 cm above the mouth
    corners.  Cached on the model."""
    key = ("nose_region", id(colour_model), region)
    if key not in model.cache:
        M, L = model.mean, model.mean[model.landmarks68]
        ids = colour_model.vertices
        P = M[ids]
        half = 1.6 * abs(L[35, 0] - L[31, 0]) / 2
        keep = ((np.abs(P[:, 0]) < half) & (P[:, 1] < L[27, 1]) & (P[:, 1] > L[33, 1] - 0.7)
                & (P[:, 2] > L[33, 2] - 2.5))
        if region == "centre":
            keep |= ((np.abs(P[:, 0]) < 0.8 * abs(L[45, 0])) & (P[:, 1] < L[45, 1] - 0.8)
                     & (P[:, 1] > L[54, 1] + 0.3))
        sel = ids[keep]
        tri = model.triangles
        near = tri[np.isin(tri, sel).any(1)]
        used = np.unique(near)
        local = np.searchsorted(used, near)
        at = np.searchsorted(used, sel)
        model.cache[key] = (sel, colour_model.rows(sel), used, local, at)
    return model.cache[key]


def choose_nose(crop_image, corners, descent_nose, candidates, config=NoseChoiceConfig(),
                model=None, colour_model=None):
    """Score each nose-tip candidate by the morphable model (paper, Section 4) and pick one.

    crop_image (S,S,3) uint8 the face crop; corners (6,2) crop px (NAMES order);
    descent_nose (2,) the descent's nose tip; candidates (n,2) crop px
    (``nose_candidates``).  For every candidate (and the descent's estimate, added last):
    the MAP fit of shape and pose to the five points (outer eye corners, mouth corners,
    the candidate; Eq. 22, batched), then the MAP colour fit (``core.model.colour.fit_colour``:
    light, gains and colour coefficients) of the nose region's vertices that face the
    camera, at the colours of the crop where the fitted nose lies.  ``config.measure``
    picks the lowest score.  model / colour_model: default ones when None.
    Returns a NoseChoice.
    """
    corners = np.asarray(corners, np.float64)
    cand = np.concatenate([np.asarray(candidates, np.float64).reshape(-1, 2),
                           np.asarray(descent_nose, np.float64).reshape(1, 2)])
    if corners.shape != (6, 2) or not np.isfinite(corners).all() or not np.isfinite(cand).all():
        raise InvalidInput("choose_nose needs six finite corners (6, 2) and finite candidates.")
    model = model or load_model()
    colour_model = colour_model or load_colour_model()
    t0 = time.perf_counter()
    five = np.zeros((len(cand), 5, 2))
    for j, name in enumerate(FIT_NAMES):
        if name == "nose_tip":
            five[:, j] = cand
        else:
            five[:, j] = corners[NAMES.index(name)]
    ids = [model.landmark_vertices[n] for n in FIT_NAMES]
    c, R, s, t = fit_five_batched(five, ids, model, config.eta, config.passes)
    shape_term = (c * c).sum(1)
    t1 = time.perf_counter()

    sel, rows, used, local, at = _nose_region(model, colour_model, config.region)
    K = c.shape[1]
    nu = len(used)
    X = (model.mean[used].astype(np.float64).reshape(1, -1)
         + c @ model.identity[:K, used].astype(np.float64).reshape(K, -1)).reshape(-1, nu, 3)
    e1, e2 = X[:, local[:, 1]] - X[:, local[:, 0]], X[:, local[:, 2]] - X[:, local[:, 0]]
    fn = np.stack([e1[..., 1] * e2[..., 2] - e1[..., 2] * e2[..., 1],
                   e1[..., 2] * e2[..., 0] - e1[..., 0] * e2[..., 2],
                   e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]], -1)   # (B,T,3)
    # Area-weighted vertex normals (as core.texture.rendering.vertex_normals), batched.
    flat = (np.arange(len(cand))[:, None] * nu + local.T[:, None, :]).reshape(3, -1)
    N = np.stack([sum(np.bincount(flat[k], fn[..., d].ravel(), len(cand) * nu)
                      for k in range(3)) for d in range(3)], -1).reshape(len(cand), nu, 3)
    N = N[:, at]
    N /= np.maximum(np.linalg.norm(N, axis=-1, keepdims=True), 1e-12)
    Rt = np.transpose(R, (0, 2, 1))
    Ncam = N @ Rt                                                            # R @ n
    Xr = X[:, at] @ Rt
    xs = s[:, None] * Xr[..., 0] + t[:, None, 0]
    ys = -s[:, None] * Xr[..., 1] + t[:, None, 1]
    h, w = crop_image.shape[:2]
    seen = ((Ncam[..., 2] >= config.min_cos) & (xs >= 0) & (xs <= w - 1)
            & (ys >= 0) & (ys <= h - 1))
    # The same vertices for every candidate (those all of them see), so that the colour
    # terms compare fits to as many colours; each its own where too few are common.
    common = seen.all(0)
    if common.sum() >= config.min_common:
        seen = np.broadcast_to(common, seen.shape)
    img = np.asarray(crop_image, np.float32)
    colours = srgb_to_linear(bilinear_sample(img, xs.ravel(), ys.ravel()).reshape(
        len(cand), len(sel), 3) / 255.0)
    fit = fit_colour(colours, Ncam, seen.astype(np.float64), rows, colour_model,
                     config.colour_modes, config.colour_rounds)
    t2 = time.perf_counter()
    choice = NoseChoice(cand, shape_term, fit.mahalanobis, fit.residual, seen.sum(1),
                        config.measure, -1, (t1 - t0, t2 - t1))
    chosen = int(np.argmin(choice.scores()))
    return NoseChoice(cand, shape_term, fit.mahalanobis, fit.residual, seen.sum(1),
                      config.measure, chosen, (t1 - t0, t2 - t1))
