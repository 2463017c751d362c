"""Linear light and second-order spherical-harmonics shading, per colour channel.

A Lambertian surface of albedo rho (per channel, linear RGB) under distant light of any
shape is shaded, to a close approximation, by the nine spherical harmonics of order <= 2 of
its normal (Ramamoorthi and Hanrahan 2001):

    I_c(n) = rho_c(n) * s_c(n),    s_c(n) = B(n) @ L[:, c]

with B(n) = [1, x, y, z, xy, xz, yz, x^2 - y^2, 3 z^2 - 1] (n = (x, y, z) a unit normal in
camera space: x right, y up, z towards the viewer; the spherical harmonics without their
normalising constants, which the coefficients absorb) and L (9, 3) one set of coefficients
per channel.  L[0, c] is the channel's ambient level, so the camera's white balance and
exposure (a gain per channel) are part of L: the gains are ``L[0]`` (``gains``).

Used by the colour model (``core.model.colour``: the photo's light taken out before learning
and in every fit) and meant for the analysis-by-synthesis fit.  Colours are floats: sRGB in
[0, 1] (``srgb_to_linear`` undoes the sRGB curve, IEC 61966-2-1), linear RGB in [0, 1].
Plain numpy; arrays may carry leading batch axes where said.
"""

import numpy as np

__all__ = ["srgb_to_linear", "linear_to_srgb", "sh_basis", "shading", "fit_lighting_sh",
           "fit_lighting_basis", "sh_rotation", "directions_on_sphere", "gains", "N_SH"]

#: Number of spherical-harmonic terms of order <= 2.
N_SH = 9


def srgb_to_linear(c):
    """sRGB in [0, 1] (any shape) -> linear RGB in [0, 1] (the sRGB curve undone)."""
    c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c):
    """Linear RGB (any shape; clipped to [0, 1]) -> sRGB in [0, 1]."""
    c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def sh_basis(normals):
    """(..., 3) unit normals (camera space) -> (..., 9) the basis B(n) of the module docstring."""
    n = np.asarray(normals, np.float64)
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    return np.stack([np.ones_like(x), x, y, z, x * y, x * z, y * z, x * x - y * y,
                     3 * z * z - 1], -1)


def shading(normals, lighting):
    """(..., n, 3) normals and (..., 9, 3) coefficients -> (..., n, 3) shading per channel."""
    return sh_basis(normals) @ np.asarray(lighting, np.float64)


def gains(lighting):
    """(..., 9, 3) coefficients -> (..., 3) the ambient level of each channel (its gain)."""
    return np.asarray(lighting)[..., 0, :]


def fit_lighting_sh(colours, albedo, normals, weights=None, ridge=1e-3):
    """Least-squares lighting: L (..., 9, 3) minimising, per channel c,

        sum_i w_i (albedo_ic * B(n_i) @ L_c - colour_ic)^2 + ridge * W * ||L_c[1:]||^2

    colours, albedo (..., n, 3) linear RGB; normals (..., n, 3) camera space, unit; weights
    (..., n) >= 0 (None: all 1; 0 leaves a point out); ridge is relative to W, the weighted
    sum of squared albedo, and keeps the terms the normals barely vary in (with a face that
    looks at the camera, the ones in y and z) small.  The ambient term is not damped.
    Leading axes are a batch (one solve per item and channel).
    """
    return fit_lighting_basis(colours, albedo, sh_basis(normals), weights, ridge)


def fit_lighting_basis(colours, albedo, basis, weights=None, ridge=1e-3):
    """``fit_lighting_sh`` with each point's basis row given: basis (..., n, 9), B(n_i) or a
    vertex's occluded transfer (``core.model.occlusion``)."""
    c = np.asarray(colours, np.float64)
    a = np.asarray(albedo, np.float64)
    B = np.asarray(basis, np.float64)                                  # (..., n, 9)
    w = np.ones(c.shape[:-1]) if weights is None else np.asarray(weights, np.float64)
    # Per channel the design is a_c * B: normal equations (..., 3, 9, 9).
    aw = a * a * w[..., None]                                          # (..., n, 3)
    Bt = np.swapaxes(B, -1, -2)[..., None, :, :]                       # (..., 1, 9, n)
    A = Bt @ (np.swapaxes(aw, -1, -2)[..., :, :, None] * B[..., None, :, :])
    r = np.swapaxes(a * c * w[..., None], -1, -2) @ B                  # (..., 3, 9)
    damp = ridge * aw.sum(-2)                                          # (..., 3)
    eye = np.eye(N_SH)
    eye[0, 0] = 0.0
    A = A + damp[..., None, None] * eye + 1e-12 * np.eye(N_SH)
    L = np.linalg.solve(A, r[..., None])[..., 0]                       # (..., 3, 9)
    return np.swapaxes(L, -1, -2)


def sh_rotation(rotation):
    """(9,9) M with B(R n) = M @ B(n) for every unit n: how the basis turns with a rotation
    R (3,3) (block-diagonal by order; exact, fitted on 64 directions)."""
    d = directions_on_sphere(64)
    Bd = sh_basis(d)
    BRd = sh_basis(d @ np.asarray(rotation, np.float64).T)
    return np.linalg.lstsq(Bd, BRd, rcond=None)[0].T


def directions_on_sphere(count):
    """(count,3) unit directions spread near-uniformly over the sphere (Fibonacci)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)
