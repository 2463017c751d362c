"""The texture from the analysis-by-synthesis fit: the photo divided by the fitted shading.

The fit (``core.fitting.synthesis``) explains the face's colours as albedo times
second-order spherical-harmonics shading per channel, s_c(n) = B(n) @ L[:, c]
(``core.texture.shading``), light from any side (above, the front, coloured), the camera's
gains included.  ``FittedLighting`` hands that shading to the texture extraction
(``core.texture.extraction.extract_texture(..., lighting=)``) in the form of
``core.texture.illumination.Lighting``: a relative shading per channel that the observed
colour is divided by in linear light,

    relative_c(n) = s_c(n) / g_c,    g_c = the median of s_c over the face's fitted skin,

so the light's variation over the face is taken out in each channel (from the side, above,
the front; a coloured light's colour shading), while each channel's level, the photo's
exposure and white balance, stays (dividing by the gains g_c as well would recolour every
texture towards the colour model's mean skin, a grey photo included).  The relative shading
is floored by the extraction (``IlluminationConfig.min_shading``), as for the mirror-pair
light.

``AboveFrontLight`` is the other way to use the fit (``texture_light`` without
``texture_light_whole``): only the light's vertical and frontal part comes from it.  Left and
right come from the mirror pairs of ``core.texture.illumination`` (albedo cancels in a
pair); the fit's whole light also takes up whatever its albedo (the colour model's) has
that the photo's skin has not (on a flat grey photo, the mean albedo's darker and redder
places), and dividing it out paints that into the texture.  On the fit's sampled skin,
per channel c, the photo's linear colour I is fitted as

    I = rho_c * (1 + bx_c n_x) * a_c * (1 + by_c n_y + bz_c n_z)

with n in the head's axes (x its left-right, y its up, z its front: the camera-space
normal turned back by the fit's rotation; a mirror pair sees the light along the head's x
whatever the pose) by least squares (rho the fit's albedo, bx the mirror pairs' light
along the head's x, held; the
worst tenth of the points by luminance left out and the fit made again; bz >= 0, a light
in front), and then shrunk towards no light variation: the luminance's (by, bz) loses
``threshold`` of its length, every channel's (by, bz) by the same factor (a group soft
threshold: the prior of a Laplace distribution on the light's strength, whose mode is no
light at all).  An albedo mismatch alone gives a small (by, bz), set to 0, so a flat photo
stays flat; a light from above gives a large one, mostly kept.  Not the default: on real
photos the frontal part bz comes out large (the face's edges darker than its middle: hair,
stubble, the fit's normals at grazing angles, not only light) and dividing it out lifts the
edges into pale or saturated rims; without bz (tried) the light from the side at yaw 20 is
taken out worse than by the mirror pairs alone (docs/accuracy.md).  The result is a
``core.texture.illumination.Lighting`` (a + b . n per channel, camera space, median 1 on
the samples).

Coordinates: camera-space unit normals (x right, y up, z towards the viewer).  Plain numpy.
"""

from dataclasses import dataclass

import numpy as np

from .illumination import Lighting
from .shading import sh_basis, srgb_to_linear

__all__ = ["FittedLighting", "fitted_lighting", "AboveFrontLight", "above_front_light"]

_LUMA = np.array([0.2126, 0.7152, 0.0722])


@dataclass(frozen=True, eq=False)
class FittedLighting:
    """coefficients (9,3): the fit's spherical harmonics per channel (linear RGB); level
    (3,): the per-channel level g_c the shading is relative to; points: how many skin
    vertices the fit sampled."""

    coefficients: np.ndarray
    level: np.ndarray
    points: int

    def shading(self, normals):
        """Relative shading (n,3) at camera-space normals (n,3) (about 1 on the face)."""
        return sh_basis(np.asarray(normals, np.float64)) @ self.coefficients / self.level

    @property
    def direction(self):
        """Unit vector (3,) towards the light's first-order part (channels' mean), or zeros."""
        b = self.coefficients[1:4].mean(axis=1)
        norm = np.linalg.norm(b)
        return b / norm if norm > 0 else b

    @property
    def directional_share(self):
        """|first order| / (ambient + |first order|) of the channels' mean."""
        c = self.coefficients.mean(axis=1)
        b = np.linalg.norm(c[1:4])
        return float(b / max(abs(c[0]) + b, 1e-12))

    def to_dict(self):
        return {"direction_camera": [round(float(x), 4) for x in self.direction],
                "directional_share": round(self.directional_share, 4),
                "spherical_harmonics_rgb": np.round(self.coefficients, 5).tolist(),
                "level_rgb": np.round(self.level, 5).tolist(), "points": int(self.points),
                "source": "analysis-by-synthesis",
                "convention": "shading of channel c = B(n) @ L[:, c], B = [1, x, y, z, xy, xz, "
                              "yz, x^2-y^2, 3z^2-1] of a camera-space unit normal n (x right, "
                              "y up, z to the viewer); linear light; relative = shading / "
                              "level per channel"}


def fitted_lighting(fit, normals):
    """The ``FittedLighting`` of a ``core.fitting.synthesis.SynthesisFit`` whose sampled skin
    has camera-space normals (n,3); None when the fit had no image term (no light)."""
    if fit is None or len(fit.samples) == 0 or not np.any(fit.lighting):
        return None
    s = sh_basis(np.asarray(normals, np.float64)) @ fit.lighting
    level = np.median(s, axis=0)
    if not np.all(level > 0):
        return None
    return FittedLighting(np.asarray(fit.lighting, np.float64), level, len(fit.samples))


@dataclass(frozen=True, eq=False)
class AboveFrontLight:
    """The fit's evidence for the light from above, below and the front, waiting for the
    left-right part (module docstring): colours (n,3) the photo's linear RGB at the fit's
    sampled skin vertices, albedo (n,3) the fit's linear albedo there, normals (n,3) their
    camera-space unit normals; rotation (3,3) the fit's (camera = rotation @ head axes);
    threshold: the length the luminance's (by, bz) loses (0: the plain least squares)."""

    colours: np.ndarray
    albedo: np.ndarray
    normals: np.ndarray
    rotation: np.ndarray
    threshold: float

    def completing(self, left_right):
        """The ``Lighting`` with ``left_right``'s b_x (a mirror-pair ``Lighting``, or None:
        no left-right part) and this fit's shrunk b_y, b_z; ``left_right`` itself when the
        fit sampled fewer than 50 vertices."""
        rho, obs, R = self.albedo, self.colours, self.rotation
        if len(obs) < 50:
            return left_right
        n = self.normals @ R                                   # head axes
        bx = np.zeros(3) if left_right is None else \
            left_right.coefficients[:, 1:] @ R[:, 0] / left_right.coefficients[:, 0]
        base = rho * (1 + n[:, :1] * bx)                       # (n,3) albedo times left-right
        design = np.stack([np.ones(len(n)), n[:, 1], n[:, 2]], 1)

        def solve(target, shade, keep, cols):
            d = design[keep][:, cols] * shade[keep, None]
            coef = np.linalg.lstsq(d, target[keep], rcond=None)[0]
            out = np.zeros(3)
            out[cols] = coef
            return out

        y, y_shade = obs @ _LUMA, base @ _LUMA
        keep = np.ones(len(n), bool)
        for _ in range(2):
            cols = [0, 1, 2]
            lum = solve(y, y_shade, keep, cols)
            if lum[2] < 0:
                cols = [0, 1]
                lum = solve(y, y_shade, keep, cols)
            err = np.abs(y - y_shade * (design @ lum))
            keep = err <= np.percentile(err, 90)
        b_lum = lum[1:] / max(lum[0], 1e-12)
        length = np.linalg.norm(b_lum)
        factor = max(0.0, 1.0 - self.threshold / length) if length > 0 else 0.0
        coeffs = np.zeros((3, 4))
        coeffs[:, 0], coeffs[:, 1] = 1.0, bx
        for ch in range(3):
            c = solve(obs[:, ch], base[:, ch], keep, cols)
            coeffs[ch, 2:] = factor * c[1:] / max(c[0], 1e-12)
        coeffs[:, 1:] = coeffs[:, 1:] @ R.T                    # to camera space
        median = np.median(coeffs[:, 0] + self.normals @ coeffs[:, 1:].T, axis=0)
        coeffs /= np.maximum(median, 1e-12)[:, None]
        return Lighting(coeffs, int(keep.sum()))


def above_front_light(fit, normals, pixels, screen, rotation, threshold):
    """The ``AboveFrontLight`` of a ``core.fitting.synthesis.SynthesisFit``: normals (n,3)
    camera-space unit normals of its sampled vertices (``fit.samples``), screen (n,2) their
    image positions px (x right, y down), pixels the (H,W,3) uint8 sRGB photo, rotation
    (3,3) the fit's pose's (camera = rotation @ model axes); None when the fit had no
    image term or no albedo."""
    if fit is None or len(fit.samples) == 0 or fit.albedo is None:
        return None
    h, w = pixels.shape[:2]
    xy = np.rint(np.asarray(screen, np.float64)).astype(int)
    inside = (xy[:, 0] >= 0) & (xy[:, 0] < w) & (xy[:, 1] >= 0) & (xy[:, 1] < h)
    xy = xy[inside]
    colours = srgb_to_linear(pixels[xy[:, 1], xy[:, 0]] / 255.0)
    return AboveFrontLight(colours, np.asarray(fit.albedo, np.float64)[fit.samples][inside],
                           np.asarray(normals, np.float64)[inside],
                           np.asarray(rotation, np.float64), float(threshold))
