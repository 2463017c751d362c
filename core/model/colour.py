"""The colour model of faces: a linear space of per-vertex albedo learned from photos.

The paper's morphable model has a texture space beside its shape space (Section 3, Eq. 7);
the ICT model has none, so ``core.training.colour`` learns one from the faces68 training
people's photos, with their light taken out (``core.texture.shading``).  An albedo is

    a = mean + sum_k b_k modes[k],      b_k ~ N(0, 1)

per model vertex of ``vertices`` (the ICT model's face region), in linear RGB; the modes
carry their standard deviations as the ICT identity modes do, so ||b||^2 is the
Mahalanobis distance of the paper's confidence measure.  It holds a mean and modes of many
people only: no photo's pixels.

``fit_colour`` is the MAP fit of b with the photo's light (spherical harmonics of order 2
per channel, which carry the camera's gains) to colours seen at some of those vertices,
batched over many fits at once.  Plain numpy.
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InvalidInput
from ..io.storage import WEIGHTS_DIR, load_weights
from ..texture.shading import fit_lighting_sh, shading

__all__ = ["ColourModel", "ColourFit", "load_colour_model", "fit_colour", "WEIGHTS_NAME",
           "WEIGHTS_VERSION", "REMAKE"]

WEIGHTS_NAME = "colour"
WEIGHTS_VERSION = 1
REMAKE = "OMP_NUM_THREADS=1 python -m core.training.colour"


@dataclass(frozen=True, eq=False)
class ColourModel:
    """vertices (V,) int64 model vertex ids; mean (V,3) float32 linear RGB albedo; modes
    (K,V,3) float32, each scaled by its standard deviation; noise_variance: per channel and
    vertex, the variance of what the modes leave unexplained (albedo units squared);
    skin (3,) linear RGB: the mean albedo's median over the cheeks, for vertices outside
    ``vertices`` (the head and neck)."""

    vertices: np.ndarray
    mean: np.ndarray
    modes: np.ndarray
    noise_variance: float
    skin: np.ndarray
    meta: dict = None

    @property
    def n_modes(self):
        return self.modes.shape[0]

    def albedo(self, coefficients=None):
        """(V,3) linear albedo for coefficients (k,) (k <= K; missing ones are 0)."""
        a = self.mean.astype(np.float64, copy=True)
        if coefficients is not None and len(coefficients):
            b = np.asarray(coefficients, np.float64)
            a += np.tensordot(b, self.modes[:len(b)], 1)
        return a

    def head_albedo(self, n_vertices, coefficients=None):
        """(n_vertices, 3) linear albedo of the whole head: the model's vertices from
        ``albedo``, every other vertex the skin tone."""
        out = np.tile(self.skin.astype(np.float64), (n_vertices, 1))
        out[self.vertices] = self.albedo(coefficients)
        return out

    def rows(self, vertex_ids):
        """Positions in ``vertices`` of model vertex ids (n,); -1 where not in the model."""
        lookup = np.full(int(self.vertices.max()) + 1, -1, np.int64)
        lookup[self.vertices] = np.arange(len(self.vertices))
        ids = np.asarray(vertex_ids, np.int64)
        out = np.full(ids.shape, -1, np.int64)
        ok = (ids >= 0) & (ids < len(lookup))
        out[ok] = lookup[ids[ok]]
        return out


@lru_cache(maxsize=2)
def load_colour_model(directory=None):
    """Read colour.npz/.json (cached).  Raises MissingModelFile, InvalidModelFile or
    UnsupportedVersion (a format version this code does not read)."""
    a, meta = load_weights(WEIGHTS_NAME, {WEIGHTS_VERSION}, directory or WEIGHTS_DIR, REMAKE)
    modes = a["modes"].astype(np.float32) * a["mode_sd"].astype(np.float32)[:, None, None]
    return ColourModel(a["vertices"].astype(np.int64), a["mean"].astype(np.float32), modes,
                       float(a["noise_variance"]), a["skin"].astype(np.float32), meta)


@dataclass(frozen=True, eq=False)
class ColourFit:
    """coefficients (B,k); lighting (B,9,3) (``core.texture.shading``; its first row the
    gains); albedo (B,m,3) fitted linear albedo at the rows; residual (B,): the weighted sum
    of squared albedo-unit residuals over noise_variance; mahalanobis (B,): ||b||^2;
    points (B,): the weight the fit saw."""

    coefficients: np.ndarray
    lighting: np.ndarray
    albedo: np.ndarray
    residual: np.ndarray
    mahalanobis: np.ndarray
    points: np.ndarray


def fit_colour(colours, normals, weights, rows, model, n_modes=None, rounds=3, ridge=1e-2):
    """MAP fit of colour coefficients and light to observed colours, batched.

    colours (B,m,3) linear RGB; normals (B,m,3) camera-space unit normals at the same
    points; weights (B,m) in [0,1] (0: not seen); rows (m,) positions in ``model.vertices``
    of the m points (``ColourModel.rows``); n_modes: how many modes (None: all).  Per round
    the light (9 x 3, with the gains) is solved by least squares against the current albedo,
    then the coefficients b minimise

        sum_i w_i (s_i / g)^2 ||a_i(b) - c_i / s_i||^2 / noise_variance + ||b||^2

    (s the shading, g the gains: residuals in albedo units).  Returns a ColourFit.
    """
    c = np.asarray(colours, np.float64)
    n = np.asarray(normals, np.float64)
    w = np.asarray(weights, np.float64)
    rows = np.asarray(rows, np.int64)
    if c.ndim != 3 or c.shape[-1] != 3 or n.shape != c.shape or w.shape != c.shape[:2] \
            or rows.shape != (c.shape[1],) or rows.min(initial=0) < 0:
        raise InvalidInput("fit_colour needs colours and normals (B, m, 3), weights (B, m) and "
                           "rows (m,) of vertices in the colour model.")
    K = model.n_modes if n_modes is None else min(int(n_modes), model.n_modes)
    B_, m = w.shape
    mu = model.mean[rows].astype(np.float64)                          # (m,3)
    U = np.transpose(model.modes[:K, rows].astype(np.float64), (1, 2, 0)).reshape(3 * m, K)
    b = np.zeros((B_, K))
    sigma2 = model.noise_variance
    for _ in range(rounds):
        a = mu + (b @ U.T).reshape(B_, m, 3)
        L = fit_lighting_sh(c, np.maximum(a, 1e-3), n, w, ridge)
        s = shading(n, L)
        g = np.maximum(np.abs(L[:, 0, :]), 1e-6)[:, None, :]          # (B,1,3)
        ok = s > 0.05 * g
        t = np.where(ok, c / np.where(ok, s, 1.0), 0.0)                 # albedo-unit target
        ww = (w[..., None] * ok * (s / g) ** 2).reshape(B_, 3 * m) / sigma2
        r = (t - mu).reshape(B_, 3 * m)
        if K:
            H = U.T @ (ww[..., None] * U) + np.eye(K)                     # (B,K,K)
            b = np.linalg.solve(H, ((ww * r) @ U)[..., None])[..., 0]
    a = mu + (b @ U.T).reshape(B_, m, 3)
    res = ((a - t).reshape(B_, 3 * m) ** 2 * ww).sum(1)
    return ColourFit(b, L, a, res, (b * b).sum(1), w.sum(1))
