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
``independent_cm^2``, shared by the pairs, times a factor ``ratio_weight``:

    E_I = (ratio_weight n_eff / n_pairs) sum_ij rho(||r_ij|| / ratio_sigma)

Its Jacobian is the difference of the two vertices' rows of d log I - d log m, built from the
colour term's per-vertex derivatives (``_Problem.appearance``).

Coordinates: model cm (y up, +z front); colours linear RGB.  Plain numpy.
"""

import numpy as np

#: Added to linear intensities before the log (keeps dark pixels' logs finite).
EPS = 0.02


#: The lips' points (iBUG 68) for ``ratio_lips_cm``.
_LIPS = tuple(range(48, 68))


def ratio_pairs(model, samples, pair_cm, per_sample, lips_cm=0.0):
    """(m,2) int64 indices into samples (n,) model vertices of the pairs: each sample with its
    ``per_sample`` nearest others whose distance on the mean face lies in ``pair_cm`` (lo,
    hi) cm, every unordered pair once; samples within ``lips_cm`` of the lips' points in
    none (0: no such rule)."""
    X = model.mean[np.asarray(samples, np.int64)].astype(np.float64)
    return _pairs(X, pair_cm, per_sample, _near_lips(model, X, lips_cm))


def _near_lips(model, X, lips_cm):
    if not lips_cm > 0:
        return np.zeros(len(X), bool)
    lips = model.mean[model.landmarks68[list(_LIPS)]].astype(np.float64)
    return np.sqrt(((X[:, None] - lips[None]) ** 2).sum(-1)).min(1) < lips_cm


def _pairs(X, pair_cm, per_sample, out):
    """The pairs among positions X (n,3) (``ratio_pairs``), none with a vertex where out."""
    if len(X) < 2:
        return np.zeros((0, 2), np.int64)
    lo, hi = pair_cm
    d = np.sqrt(((X[:, None, :] - X[None, :, :]) ** 2).sum(-1))
    d[(d < lo) | (d > hi)] = np.inf
    d[out] = np.inf
    d[:, out] = np.inf
    k = min(per_sample, len(X) - 1)
    nearest = np.argpartition(d, k - 1, axis=1)[:, :k] if k < len(X) else np.argsort(d, 1)
    rows = np.repeat(np.arange(len(X)), nearest.shape[1])
    cols = nearest.reshape(-1)
    ok = np.isfinite(d[rows, cols])
    pairs = np.sort(np.stack([rows[ok], cols[ok]], 1), axis=1)
    return np.unique(pairs, axis=0) if len(pairs) else np.zeros((0, 2), np.int64)


def ratio_spread(problem, st, fixed, level):
    """The pair residuals' robust spread (log intensity, per channel) at state st: their
    norms' median over that of a 3-vector of unit normal channels (1.538)."""
    X = fixed["mean"] + fixed["B"] @ st.c + fixed["D"] @ st.e
    colour, modelled, _, _ = problem.appearance(st, fixed, level, X, None, False)
    eps = _model_eps(colour, modelled, None, None, problem.config)[0]
    logs = np.log(np.maximum(colour, 0.0) + EPS) - np.log(np.maximum(modelled, 0.0) + eps)
    i, j = fixed["ratio_pairs"].T
    if not len(i):
        return 0.0
    return float(np.median(np.linalg.norm(logs[i] - logs[j], axis=1)) / 1.538)


def _model_eps(colour, modelled, dI, dm, cfg):
    """The offset (3,) added to the modelled intensities before the log, and its derivative
    (3,P) (None when not asked or fixed): ``EPS``, or with ``ratio_relative_eps`` EPS times
    the modelled over the photo's mean intensity per channel, which makes the term exactly
    blind to a per-channel gain on the light (with a fixed EPS a gain changes the modelled
    log differences of dark channels: a knob the fit would turn instead of the shape)."""
    if not cfg.ratio_relative_eps:
        return EPS, None
    M = np.maximum(modelled.mean(0), 1e-6)
    P = np.maximum(colour.mean(0), 1e-6)
    eps = EPS * M / P
    if dm is None:
        return eps, None
    d_eps = EPS * dm.mean(0) / P[:, None]
    if cfg.ratio_photo_gradient:
        d_eps -= (eps / P)[:, None] * dI.mean(0)
    return eps, d_eps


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
    eps, d_eps = _model_eps(colour, modelled, dI, dm, cfg)
    lim = np.maximum(modelled, 0.0) + eps
    i, j = pairs[:, 0], pairs[:, 1]
    logs = np.log(lit) - np.log(lim)                                     # (n,3)
    resid = (logs[i] - logs[j]) / problem.ratio_sigma                       # (m,3)
    wv, rho = robust(np.linalg.norm(resid, axis=1), cfg.huber, cfg.outlier)
    scale = cfg.ratio_weight * problem.n_eff / max(len(pairs), 1)
    Jm = None
    if jacobian:
        d = -(dm if d_eps is None else dm + d_eps[None]) / lim[:, :, None]   # d logs (n,3,P)
        if cfg.ratio_photo_gradient:
            d += dI / lit[:, :, None]
        Jm = -((d[i] - d[j]) / problem.ratio_sigma).reshape(resid.size, -1)
    return resid.reshape(-1), np.repeat(wv * scale, 3), Jm, float(rho.sum() * scale)
