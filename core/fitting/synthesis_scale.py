"""The colour image term's scale and weight from the photo itself
(``SynthesisConfig.image_from_start``, ``core.fitting.synthesis``).

E_I of ``core.fitting.synthesis`` is a negative log-likelihood (times two, as the priors
||c||^2 are): the colour residuals r_i (n,3) over the sampled skin, each channel of spread
sigma, counted as N independent residuals,

    E_I = (N / n) sum_i rho(||r_i|| / sigma).

A fixed sigma and N say the same of every photo.  Here both are estimated from the photo at
the fit's start (the point fit's shape and pose, the colour coefficients and light fitted):

- sigma, the residuals' robust spread per channel: the median of ||r_i|| over that of a
  3-vector of unit normal channels (1.538), what neither the colour model nor the light
  explains of this photo at the start;
- N, the count of effectively independent residuals: n over the design effect of blocks of
  ``block_cm`` on the mean face (cm cubes),

      deff = sum_blocks (sum_{i in block} z_i)^2 / sum_i z_i^2,    N = n / max(deff, 1)

  with z the residuals in sigmas (clipped at the robust norm's outlier cut, per channel).
  Independent residuals give deff 1; residuals that share a block's sign (an albedo the
  model does not have, a shadow, a shape error) count as fewer, down to one per block.

So a photo the colour model explains to within its noise (the model's own faces) gets a
small sigma and a large N, a strong image term; one it explains badly (a real face) a large
sigma and a small N, a weak one.  Plain numpy.
"""

import numpy as np

__all__ = ["residual_scale", "design_effect"]

#: The median of the norm of a 3-vector of independent unit normals (chi with 3 degrees).
_CHI3_MEDIAN = 1.538


def design_effect(positions, z, block_cm):
    """The design effect (float >= 1) of residuals z (n,c) at positions (n,3) cm in cubes
    of ``block_cm``: the variance of the blocks' sums over that of independent residuals."""
    key = np.floor(np.asarray(positions, np.float64) / block_cm).astype(np.int64)
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    m = int(inverse.max()) + 1 if len(inverse) else 0
    sums = np.stack([np.bincount(inverse, z[:, k], m) for k in range(z.shape[1])], 1)
    return max(float((sums ** 2).sum() / max((z ** 2).sum(), 1e-12)), 1.0)


def residual_scale(residuals, positions, block_cm, cut):
    """(sigma, n_eff): the robust spread per channel (linear RGB) of colour residuals
    (n,3) and their effectively independent count, blocks of ``block_cm`` (cm) at the
    samples' mean-face positions (n,3); cut: the robust norm's outlier corner, in sigmas
    (the standardised residuals are clipped there before the blocks are summed)."""
    r = np.asarray(residuals, np.float64)
    if len(r) < 2:
        return float("nan"), 1.0
    sigma = float(np.median(np.linalg.norm(r, axis=1)) / _CHI3_MEDIAN)
    sigma = max(sigma, 1e-6)
    z = np.clip(r / sigma, -cut, cut)
    return sigma, len(r) / design_effect(positions, z, block_cm)
