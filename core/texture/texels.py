"""A material's texels in the model's UV layout, what of them does not depend on the photo
(``core.texture.extraction``): which triangle and barycentric weights each texel of a tile lies
on, its point on the model's mean head (cm, model axes) and the areas of ``core.texture.skin``
there; computed once per model, material and size and kept on the model (``model.cache``).

Texel (i, j) of a tile of S texels covers u in [j/S, (j+1)/S) + tile, v in [1-(i+1)/S, 1-i/S)
(v up).
"""

from dataclasses import dataclass

import numpy as np

from .rendering import rasterize
from .skin import _checked_area, _ear_area, _face_scalp_share, _scalp_share

__all__ = ["texel_map"]

def texel_map(model, material, size):
    """Which triangle and barycentric weights each texel of a material's tile lies on.

    Returns mask (S,S) bool, triangle (n,) int64 into ``model.triangles`` and bary (n,3)
    float64 for the covered texels.  It depends on the UV layout only, so it is computed once
    per model, material and size and kept on the model (``model.cache``).
    """
    key = ("texel_map", material, size)
    if key not in model.cache:
        tri_mat = model.face_material[model.triangle_face]
        sel = np.flatnonzero(tri_mat == model.material_names.index(material))
        uv = model.uv[model.triangle_uvs[sel]]                      # (t,3,2)
        tile = np.floor(uv[..., 0].mean()).astype(int)
        uvs = np.zeros((len(model.uv), 3))
        uvs[:, 0] = (model.uv[:, 0] - tile) * size - 0.5
        uvs[:, 1] = (1.0 - model.uv[:, 1]) * size - 0.5
        r = rasterize(uvs, model.triangle_uvs[sel], size, size)
        m = r.mask
        model.cache[key] = (m, sel[r.triangle[m]], r.bary[m].astype(np.float64))
    return model.cache[key]


def _texel_places(model, material, size):
    """Each covered texel's point on the model's mean head (n,3) and the mask of those the
    skin check covers (``_checked_area``); cached on the model like ``texel_map``."""
    key = ("texel_places", material, size)
    if key not in model.cache:
        m, t, b = texel_map(model, material, size)
        on_mean = np.einsum("nk,nkd->nd", b, model.mean[model.triangles[t]])
        model.cache[key] = (on_mean, _checked_area(on_mean, model, material))
    return model.cache[key]


def _texel_area(model, material, size, area):
    """``area(points, model)`` (a mask or share per point, ``core.texture.skin``) of a
    material's covered texels on the mean head (``_texel_places``); cached on the model."""
    key = ("texel_area", area.__name__, material, size)
    if key not in model.cache:
        model.cache[key] = area(_texel_places(model, material, size)[0], model)
    return model.cache[key]


@dataclass(frozen=True, eq=False)
class _Surface:
    """A material's covered texels (``texel_map``), what of them does not depend on the
    photo (kept on the model, ``_surface``): mask (S,S) bool of its tile; corners (3,n)
    int64, the vertices of each covered texel's triangle, and bary (3,n) float32 its
    barycentric weights (row-major texel order, as the mask orders them); the mask (n,) of
    those the skin check covers, that (n,) of the ears (``_ear_area``; M_Face only) and
    their share (n,) float32 of the scalp (``_scalp_share`` on M_BackHead,
    ``_face_scalp_share`` on M_Face, else None), the last three from their points on the
    mean head."""

    mask: np.ndarray
    corners: np.ndarray
    bary: np.ndarray
    checked: np.ndarray
    ear: np.ndarray
    scalp: np.ndarray = None


def _surface(model, name, size):
    """The ``_Surface`` of material ``name`` in a tile of ``size`` texels; cached."""
    key = ("texture_surface", name, size)
    if key not in model.cache:
        mask, triangle, bary = texel_map(model, name, size)
        corners = np.ascontiguousarray(model.triangles[triangle].T, np.int64)
        bary = np.ascontiguousarray(bary.T, np.float32)
        checked = _texel_places(model, name, size)[1]
        ear = (_texel_area(model, name, size, _ear_area) if name == "M_Face"
               else np.zeros(len(checked), bool))
        area = {"M_Face": _face_scalp_share, "M_BackHead": _scalp_share}.get(name)
        scalp = None if area is None else _texel_area(model, name, size, area).astype(np.float32)
        model.cache[key] = _Surface(mask, corners, bary, checked, ear, scalp)
    return model.cache[key]
