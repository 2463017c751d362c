"""The analysis-by-synthesis image term in the gradient domain (``SynthesisConfig.image_term``
"ratio"): what shading does not confound with albedo.

For pairs (i, j) of sampled visible skin vertices lying ``pair_cm`` apart on the mean face,
the residual per channel is the difference of log photo intensity against the difference of
log modelled intensity (albedo a times shading S):

    r_ij = [log(I_i + eps) - log(I_j + eps)] - [log(m_i + eps) - log(m_j + eps)],  m = a S

A per-channel gain and an albedo error that varies slowly across the face cancel in the
difference; what remains is the change of shading across the surface, that is of the
normals: shape.  An albedo edge between the two (the lip line, a brow, stubble, a mole) is an
outlier of the truncated Huber norm (``synthesis_cost.robust``, in ``ratio_sigma``s, with the
colour term's corners), not a shape cue.  Its weight is the number of effectively
independent residuals the photo holds: the visible skin's area (cm^2 on the start's
surface, foreshortened by the view) over the residuals' correlation area
``independent_cm^2``, shared by the pairs:

    E_I = (n_eff / n_pairs) sum_ij rho(||r_ij|| / ratio_sigma)

Its Jacobian is the difference of the two vertices' rows of d log I - d log m, built from the
colour term's per-vertex derivatives (``_Problem.appearance``).

Coordinates: model cm (y up, +z front); colours linear RGB.  Plain numpy.
"""

import numpy as np

#: Added to linear intensities before the log (keeps dark pixels' logs finite).
EPS = 0.02


def ratio_pairs(positions, pair_cm, per_sample):
    """(m,2) int64 local indices of the pairs among samples at ``positions`` (n,3) cm: each
    sample with its ``per_sample`` nearest others whose distance lies in ``pair_cm`` (lo, hi),
    every unordered pair once."""
    X = np.asarray(positions, np.float64)
    if len(X) < 2:
        return np.zeros((0, 2), np.int64)
    lo, hi = pair_cm
    d = np.sqrt(((X[:, None, :] - X[None, :, :]) ** 2).sum(-1))
    d[(d < lo) | (d > hi)] = np.inf
    k = min(per_sample, len(X) - 1)
    nearest = np.argpartition(d, k - 1, axis=1)[:, :k] if k < len(X) else np.argsort(d, 1)
    rows = np.repeat(np.arange(len(X)), nearest.shape[1])
    cols = nearest.reshape(-1)
    ok = np.isfinite(d[rows, cols])
    pairs = np.sort(np.stack([rows[ok], cols[ok]], 1), axis=1)
    return np.unique(pairs, axis=0) if len(pairs) else np.zeros((0, 2), np.int64)


def independent_residuals(area_cm2, independent_cm):
    """How many effectively independent residuals a visible skin area (cm^2) holds."""
    return max(float(area_cm2) / independent_cm ** 2, 1.0)


def ratio_block(problem, st, fixed, level, X, JR, jacobian):
    """The gradient-domain image term's block (r (3m,), weight (3m,), J (3m,P) or None,
    robust cost), as ``_Problem.terms`` takes it."""
    from .synthesis_cost import robust          # (synthesis_cost imports this module)
    cfg = problem.config
    pairs = fixed["ratio_pairs"]
    colour, modelled, dI, dm = problem.appearance(st, fixed, level, X, JR, jacobian)
    lit = np.maximum(colour, 0.0) + EPS
    lim = np.maximum(modelled, 0.0) + EPS
    i, j = pairs[:, 0], pairs[:, 1]
    logs = np.log(lit) - np.log(lim)                                     # (n,3)
    resid = (logs[i] - logs[j]) / cfg.ratio_sigma                        # (m,3)
    wv, rho = robust(np.linalg.norm(resid, axis=1), cfg.huber, cfg.outlier)
    scale = problem.n_eff / max(len(pairs), 1)
    Jm = None
    if jacobian:
        d = dI / lit[:, :, None] - dm / lim[:, :, None]                  # d logs (n,3,P)
        Jm = -((d[i] - d[j]) / cfg.ratio_sigma).reshape(resid.size, -1)
    return resid.reshape(-1), np.repeat(wv * scale, 3), Jm, float(rho.sum() * scale)
