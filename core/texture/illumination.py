"""The photo's lighting, estimated on the fitted face and divided out of its colours (paper,
Section 5, last sentence: "we extract the person's true texture from the image and correct
for illumination").

The paper takes the illumination from its analysis-by-synthesis fit (ambient and one
directed light, Phong, with the model's texture space).  The ICT model has no texture
space, so the light is estimated here from the photo alone, on the shape fitted to the
points, from mirror pairs: a skin point p of the face and its mirror image p' across the
face's symmetry plane are taken to have the same albedo rho (per colour channel), so in
linear light (sRGB decoded with gamma 2.2)

    I(p) / I(p') = s(n) / s(n'),    s(n) = 1 + b . n

with n, n' the camera-space normals of p and p' and s the shading of ambient plus distant
light to first order (the first four spherical harmonics, ambient scaled to 1).  The albedo
drops out, however it varies over the face (brows, lips, stubble, a darker forehead), which
is what defeats the usual constant-albedo fit: tried first, on renders of the james scan
under a flat light it found a strong light from below (the scan's forehead is darker than
its cheeks).  The price: a light that shades both halves alike (from straight above or in
front) hardly shows in a pair; such light, and cast shadows, stay in the texture, and it is
the left-right shading (the one that mirroring would copy into the hidden side and that a
Blender light would double) that is taken out.  The equations
i (1 + b . n') = i' (1 + b . n) are solved for b by least squares with a small ridge, robustly
(iteratively reweighted on the luminance: moles, a parting, a one-sided beard or wrong
normals are outliers), and with b_z >= 0 (a light from behind cannot light a face that faces
the camera); each channel then gets its own b on the kept pairs (coloured light, coloured
shadows).  The corrected colour is the observed one over the shading relative to its median
over the pairs, per channel (the face's overall colour and brightness stay those of the
photo), with the relative shading floored at ``min_shading`` (deep shadow holds too little
signal to be lifted further).

Coordinates: normals in camera space (x right, y up, z towards the viewer), unit length;
colours (n, 3) sRGB 0..255 float.  Plain numpy.
"""

from dataclasses import dataclass
from numbers import Integral

import numpy as np

from ..errors import InvalidInput

__all__ = ["IlluminationConfig", "Lighting", "fit_lighting", "correct_colours",
           "correction_factors", "trusting", "trust"]

GAMMA = 2.2


@dataclass(frozen=True)
class IlluminationConfig:
    """correct: divide the estimated shading out of the texture (False: the photo's lighting
    stays baked in); min_shading: the least relative shading divided out (0.4: a point is
    brightened at most 2.5 times, linear light); min_points: fewer well-seen skin pairs than
    this and the photo is left as it is; iterations: of the robust reweighting;
    outlier_scale: pairs whose log albedo ratio lies beyond this many robust sigmas get no
    weight; ridge: on b, relative to the mean squared intensity (keeps the components a
    pair barely sees, b_y and, facing the camera, b_z, near 0); dark_shading: a point whose
    relative shading (the channels' mean) lies at or below this counts as not seen at all,
    one at ``min_shading`` or above fully, smoothly between (``trust``): deep shadow, which
    the floor cannot lift, gives way to its mirror point or the fill instead of staying
    dark and off-colour in the texture (0: off, every point counts as the photo shows
    it)."""

    correct: bool = True
    min_shading: float = 0.4
    dark_shading: float = 0.0
    min_points: int = 200
    iterations: int = 8
    outlier_scale: float = 2.5
    ridge: float = 0.05

    def __post_init__(self):
        if not isinstance(self.correct, bool):
            raise InvalidInput("illumination correct must be true or false; got "
                               f"{self.correct!r}.")
        if not 0.0 < self.min_shading <= 1.0:
            raise InvalidInput("illumination min_shading must be in (0, 1] (1: nothing is "
                               f"brightened); got {self.min_shading}.")
        for name in ("min_points", "iterations"):
            value = getattr(self, name)
            if not (isinstance(value, Integral) and not isinstance(value, bool) and value >= 1):
                raise InvalidInput(f"illumination {name} must be a whole number >= 1; got "
                                   f"{value!r}.")
        if not self.outlier_scale > 0.0:
            raise InvalidInput("illumination outlier_scale must be > 0 robust sigmas; got "
                               f"{self.outlier_scale}.")
        if not self.ridge >= 0.0:
            raise InvalidInput(f"illumination ridge must be >= 0; got {self.ridge}.")
        if not 0.0 <= self.dark_shading < self.min_shading:
            raise InvalidInput("illumination dark_shading must be in [0, min_shading) (0: "
                               f"off); got {self.dark_shading}.")


@dataclass(frozen=True, eq=False)
class Lighting:
    """coefficients (3, 4): per channel (r, g, b) the relative shading a + b . n as
    (a, b_x, b_y, b_z), scaled so its median over the fitted pairs is 1; points: how many
    pairs the fit kept (weight > 0)."""

    coefficients: np.ndarray
    points: int

    def shading(self, normals):
        """Relative shading (n, 3) of camera-space normals (n, 3) (1 = the face's median)."""
        n = np.asarray(normals, np.float64)
        return self.coefficients[:, 0] + n @ self.coefficients[:, 1:].T

    @property
    def direction(self):
        """Unit vector (3,) towards the light (camera space; the channels' mean), or zeros."""
        b = self.coefficients[:, 1:].mean(axis=0)
        norm = np.linalg.norm(b)
        return b / norm if norm > 0 else b

    @property
    def directional_share(self):
        """|b| / (a + |b|) of the channels' mean: 0 for flat light, near 1 for one hard
        light."""
        c = self.coefficients.mean(axis=0)
        b = np.linalg.norm(c[1:])
        return float(b / max(c[0] + b, 1e-12))

    def to_dict(self):
        return {"direction_camera": [round(float(x), 4) for x in self.direction],
                "directional_share": round(self.directional_share, 4),
                "coefficients_rgb": np.round(self.coefficients, 5).tolist(),
                "points": int(self.points),
                "convention": "relative shading of channel c = a + b . n, n a camera-space "
                              "unit normal (x right, y up, z to the viewer); linear light"}


def to_linear(colours):
    return (np.clip(np.asarray(colours, np.float64), 0, 255) / 255.0) ** GAMMA


def to_srgb(linear):
    return 255.0 * np.clip(linear, 0, None) ** (1 / GAMMA)


def fit_lighting(colours, normals, mirror_colours, mirror_normals, weights=None,
                 config=IlluminationConfig()):
    """The shading of skin points, from mirror pairs: colours (n, 3) sRGB 0..255 observed at
    points with camera-space unit normals (n, 3), and the same of each point's mirror image
    across the face's symmetry plane (mirror_colours, mirror_normals (n, 3)); weights (n,)
    in [0, 1], how squarely the photo sees both.  Returns a Lighting, or None when fewer
    than ``config.min_points`` pairs carry weight."""
    c, cm = (np.asarray(a, np.float64) for a in (colours, mirror_colours))
    n, nm = (np.asarray(a, np.float64) for a in (normals, mirror_normals))
    w0 = np.ones(len(c)) if weights is None else np.asarray(weights, np.float64)
    keep = w0 > 0
    if keep.sum() < config.min_points:
        return None
    lin, lin_m = to_linear(c[keep]), to_linear(cm[keep])
    n, nm, w0 = n[keep], nm[keep], w0[keep]
    cols = [0, 1, 2]
    ridge = config.ridge * np.eye(3)

    def solve(i, im, w):
        # i (a + b.n_m) = i_m (a + b.n) with a = 1:  (i n_m - i_m n) . b = i_m - i;
        # b_z >= 0 (the light in front of the face), else refitted with b_z = 0.
        design = i[:, None] * nm[:, cols] - im[:, None] * n[:, cols]
        sw = w / max(w.sum(), 1e-12)
        a = (design * sw[:, None]).T @ design
        rhs = (design * sw[:, None]).T @ (im - i)
        scale = np.mean(i[w > 0] ** 2) if (w > 0).any() else 1.0
        b = np.linalg.solve(a + ridge * scale, rhs)
        if b[2] < 0:
            sub = np.linalg.solve((a + ridge * scale)[:2, :2], rhs[:2])
            b = np.array([sub[0], sub[1], 0.0])
        return b

    luma = np.array([0.2126, 0.7152, 0.0722])
    y, ym = lin @ luma, lin_m @ luma
    robust = np.ones(len(y))
    for _ in range(config.iterations):
        b = solve(y, ym, w0 * robust)
        s, sm = 1 + n[:, cols] @ b, 1 + nm[:, cols] @ b
        # Residual of the albedo ratio (1 for a symmetric face), in log.
        rel = np.log(np.maximum(y * sm, 1e-9) / np.maximum(ym * s, 1e-9))
        sigma = 1.4826 * np.median(np.abs(rel[robust > 0])) + 1e-6
        robust = (np.abs(rel) < config.outlier_scale * sigma).astype(np.float64)
    # The luminance fit chooses the pairs; each channel then gets its own b (coloured light).
    w = w0 * robust
    coeffs = np.zeros((3, 4))
    coeffs[:, 0] = 1.0
    for ch in range(3):
        coeffs[ch, 1:] = solve(lin[:, ch], lin_m[:, ch], w)
    both = np.concatenate([n, nm])[np.concatenate([w, w]) > 0]
    median = np.median(coeffs[:, 0] + both @ coeffs[:, 1:].T, axis=0)
    coeffs /= np.maximum(median, 1e-12)[:, None]
    return Lighting(coeffs, int((w > 0).sum()))


def correct_colours(colours, normals, lighting, config=IlluminationConfig()):
    """Colours (n, 3) sRGB 0..255 seen at camera-space normals (n, 3), with the shading of
    ``lighting`` divided out (in linear light; the relative shading floored at
    ``config.min_shading``).  Returns float (n, 3) sRGB 0..255; unchanged when lighting is
    None or config.correct is False."""
    colours = np.asarray(colours, np.float64)
    if lighting is None or not config.correct or len(colours) == 0:
        return colours
    shading = np.maximum(lighting.shading(normals), config.min_shading)
    # to_srgb(to_linear(c) / s) = c * s ** (-1 / GAMMA): one power per shading value
    # (computed in place: the same values without three (n,3) temporaries).
    np.power(shading, -1.0 / GAMMA, out=shading)
    shading *= colours
    return np.clip(shading, 0, 255, out=shading)


def correction_factors(lighting, normals, config=IlluminationConfig()):
    """(3,n) float32: what colours seen at camera-space unit normals (3,n) float32 are
    multiplied by to divide ``lighting``'s shading out (``correct_colours`` in float32, a
    row per channel): the relative shading floored at ``config.min_shading``, to the power
    -1 / ``GAMMA`` (exp and log: float32's own power is slower); ones when correction is
    off.  ``lighting`` is a ``Lighting`` or any object with ``shading((n,3)) -> (n,3)``."""
    if not config.correct:
        return np.ones(normals.shape, np.float32)
    if isinstance(lighting, Lighting):
        c = lighting.coefficients.astype(np.float32)
        s = np.empty(normals.shape, np.float32)
        for ch in range(3):
            s[ch] = c[ch, 0] + c[ch, 1] * normals[0] + c[ch, 2] * normals[1] \
                + c[ch, 3] * normals[2]
    else:
        s = np.ascontiguousarray(lighting.shading(np.asarray(normals, np.float64).T).T,
                                 np.float32)
    np.maximum(s, np.float32(config.min_shading), out=s)
    np.log(s, out=s)
    s *= np.float32(-1.0 / GAMMA)
    return np.exp(s, out=s)


def trusting(lighting, config=IlluminationConfig()):
    """Whether :func:`trust` weighs anything: a light to divide out, correction on and
    ``config.dark_shading`` above 0."""
    return lighting is not None and config.correct and config.dark_shading > 0


def trust(lighting, normals, config=IlluminationConfig()):
    """(n,) float32 in [0, 1]: how far the colour seen at camera-space unit normals (3,n)
    float32 can be trusted once ``lighting``'s shading is divided out: 0 where the relative
    shading (the channels' mean) is at most ``config.dark_shading``, 1 from
    ``config.min_shading`` (the floor, the least shading divided out in full), smoothly
    between.  Ones unless :func:`trusting`.  ``lighting``: any object with
    ``shading((n,3)) -> (n,3)``."""
    if not trusting(lighting, config):
        return np.ones(normals.shape[1], np.float32)
    low, high = config.dark_shading, config.min_shading
    s = lighting.shading(np.asarray(normals, np.float64).T).mean(axis=1)
    x = np.clip((s - low) / (high - low), 0, 1).astype(np.float32)
    return x * x * (3 - 2 * x)
