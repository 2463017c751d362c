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

Coordinates: camera-space unit normals (x right, y up, z towards the viewer).  Plain numpy.
"""

from dataclasses import dataclass

import numpy as np

from .shading import sh_basis

__all__ = ["FittedLighting", "fitted_lighting"]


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
