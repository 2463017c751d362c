"""The person's texture, taken from the photo into the model's UV layout, with the photo's
lighting divided out (paper, Section 5, last sentence; the light is estimated on the face's
skin, ``core.texture.illumination``).

For every texel of a material tile (``M_Face`` in u in [0,1), ``M_BackHead`` in [1,2)) we
know its 3D point on the fitted mesh.  A texel takes the photo's colour where that point
faces the camera and is not hidden (a z-buffer of the fitted head in the image); where the
photo does not see it, the colour of its mirror point across the face's symmetry plane
(x -> -x in model space) when that one is seen; what neither sees is filled by pull-push
interpolation towards a smooth skin tone, so no holes or hard seams remain.  Observed and
filled colours are blended by how squarely the surface faces the camera, to hide the
transitions.  Every colour taken from the photo is divided by the estimated shading at the
normal of the point it was seen at (``TextureConfig.illumination``), so a mirrored colour
from the lit side is not copied into the shadowed one as it is.

Below the eyes (outside the mouth) and beside them, the head's skin is skin: where the
fitted head reaches past the face in the photo (onto the background beside the jaw and the
ears, a collar) the colour seen there is not the person's.  So there a colour counts only as
far as its chromaticity (log R/G, log B/G: independent of how bright the light is) is not
cooler than the coolest of the cheeks and nose of the same photo (``_skin_likeness``;
``skin_check``): blue, green or grey backgrounds and white clothes are not taken, and the
mirror point or the fill (the skin tone) takes their place; warmer colours (skin in
shadow, a blush), dark pixels (their chromaticity is noise) and skin-coloured ones (stubble)
are kept.  A background as warm as skin (orange, wood) cannot be told apart this way.

Before any of that, the photo is segmented (``core.texture.segmentation``, seeded by the
head's z-buffer silhouette and the face's inner points): a texel counts only as far as its
photo pixel is the person's (skin or hair; not background, clothing or an occluder), so the
mirror point or the fill takes the place of the rest.  The ears take skin pixels only, and
the face's skin tone as far as they are not seen well; the back of the head fills towards
the hair colour seen above the brows, fading to the skin tone towards the neck, and so do
the face tile's temples and scalp where the photo does not show them, as far as it shows
hair near them (``TextureConfig.scalp_hair``).  Where a
texel and its mirror point are both seen, the better-seen one takes over within a narrow
band (``TextureConfig.seam_power``).

The face tile and the back of the head's tile meet at a seam on the scalp, the temples and
the neck, and each tile is filled on its own; the finished face tile's colour at the seam
(the photo's hair at the side of the head, or the face tile's fill) is carried across onto
the back of the head and fades into that tile's fill (the hair colour, the skin tone) over
``TextureConfig.seam_fade_cm`` of the surface (``core.texture.seam``), so it does not end in a
hard edge at the seam.

Images are (H,W,3) uint8 RGB, y down; UV v is up; texel (i, j) of a tile covers
u in [j/S, (j+1)/S) + tile, v in [1-(i+1)/S, 1-i/S).
"""

from dataclasses import dataclass
from numbers import Integral

import numpy as np

from ..errors import InvalidInput
from .fill import _fill, _iris_colours, _skin_and_hair, _skin_tone, pull_push
from .illumination import IlluminationConfig, fit_lighting
from .photo import OCCLUDERS, _photo, _spans  # noqa: F401 (OCCLUDERS importable from here)
from .seam import across_seam, own_share
from .segmentation import SegmentationConfig
from .rendering import vertex_normals
from .skin import _check_skin, _lighting_area, _skin_area, _skin_reference
from .texels import _surface, _texel_area, _texel_places, texel_map  # noqa: F401 (importable)

__all__ = ["TextureConfig", "TextureResult", "extract_texture", "pull_push"]

#: Materials whose colour comes from the photo, each with its own image (its UV tile).
#: The eyeballs' outer shells (sclera) take the photo too: that is where the iris shows.
TEXTURED = ("M_Face", "M_BackHead", "M_ScleraLeft", "M_ScleraRight")
EYES = ("M_ScleraLeft", "M_ScleraRight")
#: Materials whose skin the skin check covers (``_checked_area``).
SKIN_CHECKED = ("M_Face", "M_BackHead")
#: The face's mirror symmetry in model space (x -> -x).
FLIP = np.array([-1.0, 1.0, 1.0])
#: Plain colours (sRGB in [0,1], alpha) of the parts the photo cannot texture.  The
#: transparent helper shells and the eyelash cards (a flat colour would draw a band around
#: the eyes) are invisible.
DEFAULT_COLORS = {
    "M_GumsTongue": (0.62, 0.30, 0.30, 1.0), "M_Teeth": (0.86, 0.82, 0.74, 1.0),
    "M_ScleraLeft": (0.86, 0.84, 0.80, 1.0), "M_ScleraRight": (0.86, 0.84, 0.80, 1.0),
    "M_IrisLeft": (0.30, 0.20, 0.12, 1.0), "M_IrisRight": (0.30, 0.20, 0.12, 1.0),
    "M_LacrimalFluid": (1.0, 1.0, 1.0, 0.0), "M_EyeBlend": (1.0, 1.0, 1.0, 0.0),
    "M_EyeOcclusion": (0.0, 0.0, 0.0, 0.0), "M_EyeLashes": (0.05, 0.04, 0.03, 0.0),
}


@dataclass(frozen=True)
class TextureConfig:
    """How the photo's colours are taken into the UV tiles (``extract_texture``).

    size: texels per side of the face and head tiles; eye_size: of each eyeball's tile;
    min_cos: surfaces seen more obliquely than this cosine (of the normal with the view
    direction) are not taken from the photo; full_cos: from this cosine on the photo is
    trusted fully; depth_tolerance: cm a point may lie behind the z-buffer and still count
    as seen; zbuffer_pixels: the z-buffer's resolution, in pixels across the head;
    zbuffer_head_cm: the head's extent in cm that ``zbuffer_pixels`` span (the z-buffer is
    never finer than the photo); mirror: take what the photo does not see from the mirror
    point across the face's symmetry plane; illumination: the light divided out
    (``core.texture.illumination``).

    skin_check: below and beside the eyes, colours cooler than the coolest 5% of the cheeks
    and nose by more than this many spreads (``skin_spread`` at least, in log chromaticity)
    count less, not at all from twice it (None: every colour counts; ``_skin_likeness``);
    skin_min_texels: fewer well-seen cheek and nose texels than this and the skin check is
    off for the photo.  well_seen: the weight in (0, 1] (photo and mirror together) from
    which a face texel counts in the skin tone (the median colour of the cheeks and nose);
    fallback_skin: the skin tone, sRGB 0..255, when no texel is that well seen;
    prior_weight: the weight in (0, 1) of the skin tone (the eyes' plain colour on their
    tiles) added to every texel before the fill, so that far from what the photo shows the
    fill tends to it.  iris_min_vertices: fewer well-seen iris vertices than this and the
    iris keeps its plain colour (``DEFAULT_COLORS``).  seam_power: where a texel and its
    mirror point are both seen, each colour counts as its share to this power (``_blend``;
    1: the texel's weight and the rest for the mirror point).  seam_fade_cm: over this many
    cm of the back of the head (on the mean head) the face tile's colour at the seam between
    the two tiles fades into the back's fill (``core.texture.seam``; 0: the tiles are filled
    apart).  scalp_hair: the face tile's temples and scalp, where the photo does not show
    them, take the hair colour as far as it shows hair near them (``fill._skin_and_hair``;
    False: the skin tone).  segmentation: which photo pixels are the person's
    (``core.texture.segmentation``); only those are taken (``enabled`` False: all)."""

    size: int = 1024
    eye_size: int = 256
    min_cos: float = 0.15
    full_cos: float = 0.55
    depth_tolerance: float = 0.6
    zbuffer_pixels: int = 640
    zbuffer_head_cm: float = 25.0
    mirror: bool = True
    illumination: IlluminationConfig = IlluminationConfig()
    skin_check: float = 2.0
    skin_spread: float = 0.04
    skin_min_texels: int = 50
    well_seen: float = 0.9
    fallback_skin: tuple = (180.0, 140.0, 120.0)
    prior_weight: float = 0.01
    iris_min_vertices: int = 5
    seam_power: float = 4.0
    seam_fade_cm: float = 3.0
    scalp_hair: bool = True
    segmentation: SegmentationConfig = SegmentationConfig()

    def __post_init__(self):
        for name in ("size", "eye_size", "zbuffer_pixels", "skin_min_texels",
                     "iris_min_vertices"):
            value = getattr(self, name)
            if not (isinstance(value, Integral) and not isinstance(value, bool) and value >= 1):
                raise InvalidInput(f"texture {name} must be a whole number >= 1; got {value!r}.")
        if not 0.0 <= self.min_cos < self.full_cos <= 1.0:
            raise InvalidInput("texture min_cos and full_cos must be cosines with "
                               f"0 <= min_cos < full_cos <= 1; got {self.min_cos}, "
                               f"{self.full_cos}.")
        if not self.depth_tolerance >= 0.0:
            raise InvalidInput("texture depth_tolerance must be >= 0 cm; got "
                               f"{self.depth_tolerance}.")
        if not self.zbuffer_head_cm > 0.0:
            raise InvalidInput("texture zbuffer_head_cm must be > 0 cm; got "
                               f"{self.zbuffer_head_cm}.")
        if not isinstance(self.segmentation, SegmentationConfig):
            raise InvalidInput("texture segmentation must be a SegmentationConfig; got "
                               f"{type(self.segmentation).__name__}.")
        if not isinstance(self.illumination, IlluminationConfig):
            raise InvalidInput("texture illumination must be an IlluminationConfig; got "
                               f"{type(self.illumination).__name__}.")
        if self.skin_check is not None and not self.skin_check > 0.0:
            raise InvalidInput("texture skin_check must be > 0 spreads, or None to keep every "
                               f"colour; got {self.skin_check}.")
        if not self.skin_spread > 0.0:
            raise InvalidInput(f"texture skin_spread must be > 0; got {self.skin_spread}.")
        if not 0.0 < self.well_seen <= 1.0:
            raise InvalidInput(f"texture well_seen must be in (0, 1]; got {self.well_seen}.")
        skin = np.asarray(self.fallback_skin, np.float64)
        if skin.shape != (3,) or not np.all((skin >= 0) & (skin <= 255)):
            raise InvalidInput("texture fallback_skin must be three sRGB values in 0..255; "
                               f"got {self.fallback_skin!r}.")
        if not self.seam_power >= 1.0:
            raise InvalidInput("texture seam_power must be >= 1 (1 averages a texel and its "
                               f"mirror point by weight); got {self.seam_power}.")
        if not self.seam_fade_cm >= 0.0:
            raise InvalidInput("texture seam_fade_cm must be >= 0 cm (0: the face and back "
                               f"tiles are filled apart); got {self.seam_fade_cm}.")
        if not 0.0 < self.prior_weight < 1.0:
            raise InvalidInput("texture prior_weight must be in (0, 1) (0 would leave unseen "
                               f"texels undefined); got {self.prior_weight}.")


@dataclass(frozen=True, eq=False)
class TextureResult:
    """textures: material -> (S,S,3) uint8; coverage: material -> share of texels seen
    (directly or mirrored); material_colors: material -> (r,g,b,a); skin (3,) uint8;
    lighting: the ``core.texture.illumination.Lighting`` divided out (None: not estimated);
    segmentation: the photo's ``core.texture.segmentation.Segmentation`` (None: not
    segmented, or the photo is blank)."""

    textures: dict
    coverage: dict
    material_colors: dict
    skin: np.ndarray
    lighting: object = None
    segmentation: object = None


def extract_texture(image, vertices, pose, model, config=TextureConfig(), points=None,
                    lighting=None):
    """Texture tiles for the fitted head (see the module's docstring for the rule).

    image (H,W,3) uint8 RGB, y down; vertices (N,3) cm, model axes (the fitted shape); pose
    the ``core.model.camera.Pose`` of the fit (model cm -> image px); points: the face's
    inner points found in or given for the photo (k,2) px (the 51 of
    ``core.landmarks.points.POINTS``), the certain face of the segmentation (None: the
    fitted head's own inner landmarks, projected); lighting: the light to divide out, any
    object with ``shading(camera normals (n,3)) -> relative shading (n,3)`` and ``to_dict``
    (``core.texture.relighting.FittedLighting``, the analysis-by-synthesis fit's; None: the
    mirror-pair light estimated here, ``core.texture.illumination``).  The face tile is looked at first, by
    name: its cheeks and nose give the light, the skin check's reference and the skin tone
    used by every tile.
    """
    photo = _photo(image, vertices, pose, model, config, points)
    normals = vertex_normals(vertices, model.triangles)
    head = _Head.of(vertices, normals, pose)
    surfaces = {name: _surface(model, name, config.eye_size if name in EYES else config.size)
                for name in TEXTURED}
    face = surfaces["M_Face"]
    face_screen, face_normals = head.at(face)
    face_weight, face_colour = photo.seen(face_screen, face_normals, skin_only=face.ear)
    face_seen = (face_weight.copy(), photo.hair_seen(face_screen, face_weight, face.scalp > 0))
    face_skin = _texel_area(model, "M_Face", config.size, _skin_area)
    # Hook for the analysis-by-synthesis fit: its light, when given, is the one divided out.
    # A light with ``completing`` (relighting.AboveFrontLight) takes the left-right part.
    completing = getattr(lighting, "completing", None)
    if lighting is None or completing is not None or not config.illumination.correct:
        own = _face_lighting(photo, head, face, face_weight, face_colour, face_normals,
                             model, config)
        lighting = completing(own) if completing and config.illumination.correct else own
    photo.trust(face_screen, face_normals, lighting, face_weight)
    face_colour = photo.corrected(face_colour, face_normals, lighting)
    del face_screen, face_normals
    skin_chroma = _skin_reference(face_colour[:, face_skin & (face_weight > 0.5)].T, config)

    tiles = {}
    for name, surface in surfaces.items():
        if name == "M_Face":
            observed = (face_weight, face_colour)
        else:
            observed = photo.seen(*head.at(surface), lighting,
                                  surface.ear if surface.ear.any() else None)
        checked = skin_chroma is not None and name in SKIN_CHECKED
        tiles[name] = _blend(photo, head, surface, *observed, lighting,
                             skin_chroma if checked else None, config)

    skin = _skin_tone(*tiles["M_Face"], face_skin, config)
    hair = None if photo.segmentation is None else photo.segmentation.hair
    textures, coverage = {}, {}
    for name, (weight, colour) in tiles.items():
        coverage[name] = float((weight > 0.5).sum() / max(surfaces[name].mask.sum(), 1))
        if name in EYES:
            base, prior = np.asarray(DEFAULT_COLORS[name][:3]) * 255, config.prior_weight
        else:
            base, prior = _skin_and_hair(surfaces[name], name, weight, skin, hair, config,
                                         face_seen if name == "M_Face" else None)
            if name == "M_BackHead" and config.seam_fade_cm > 0:
                base, prior = across_seam(model, textures["M_Face"], surfaces[name],
                                           weight, base, prior, config)
        textures[name] = _fill(surfaces[name].mask, weight, colour, base, config, prior)
    colors = dict(DEFAULT_COLORS, **_iris_colours(photo, head, model, lighting, config))
    return TextureResult(textures, coverage, colors, np.clip(skin, 0, 255).astype(np.uint8),
                         lighting, photo.segmentation)


@dataclass(frozen=True, eq=False)
class _Head:
    """The fitted head as the photo's camera sees it, per vertex: rows (12,N) float32, the
    screen x px, y px, depth cm (``Pose.transform``) and the camera-space unit normal of
    each vertex (rows 0-5), then the same of its mirror point across the face's symmetry
    plane (x -> -x in model space; rows 6-11).  The screen position of a point inside a
    triangle is its barycentric mix of the corners' (the camera is affine), so texels are
    projected by interpolation (``at``)."""

    rows: np.ndarray

    @classmethod
    def of(cls, vertices, normals, pose):
        """From vertices and unit vertex normals (N,3), model axes, and the fit's pose."""
        rows = np.empty((12, len(vertices)), np.float32)
        for k, flip in enumerate((1.0, FLIP)):
            rows[6 * k:6 * k + 3] = pose.transform(vertices * flip).T
            rows[6 * k + 3:6 * k + 6] = pose.rotation @ (normals * flip).T
        return cls(rows)

    def vertices(self, index):
        """screen (3,m) and normals (3,m) of vertices ``index`` (m,)."""
        rows = np.take(self.rows[:6], index, axis=1)
        return rows[:3], rows[3:]

    def at(self, surface, index=None, mirrored=False):
        """screen (3,m) and unit camera-space normals (3,m) float32 of a ``_Surface``'s
        covered texels (``index`` (m,) of them; None: all), or of their mirror points."""
        rows = self.rows[6:] if mirrored else self.rows[:6]
        m = surface.corners.shape[1] if index is None else len(index)
        out = np.empty((6, m), np.float32)
        for part in _spans(m):
            if index is None:
                corners, bary = surface.corners[:, part], surface.bary[:, part]
            else:
                corners = np.take(surface.corners, index[part], axis=1)
                bary = np.take(surface.bary, index[part], axis=1)
            o = out[:, part]
            for d in range(6):
                v = rows[d]
                np.multiply(bary[0], np.take(v, corners[0]), out=o[d])
                o[d] += bary[1] * np.take(v, corners[1])
                o[d] += bary[2] * np.take(v, corners[2])
            normals = o[3:]
            length = np.sqrt(np.maximum(np.einsum("dn,dn->n", normals, normals),
                                        np.float32(1e-24)))
            normals /= length
        return out[:3], out[3:]


def _face_lighting(photo, head, face, weight, colour, normals, model, config):
    """The photo's ``Lighting`` from the face's skin texels the photo sees squarely (weight
    (n,) > 0.5, ``_lighting_area``) paired with their mirror points seen as squarely (colour
    (3,n) as seen, uncorrected; normals (3,n) camera space); None when correction is off or
    too few pairs remain."""
    if not config.illumination.correct:
        return None
    fit = np.flatnonzero(_texel_area(model, "M_Face", len(face.mask), _lighting_area)
                         & (weight > 0.5))
    mirror_screen, mirror_normals = head.at(face, fit, mirrored=True)
    w_f, c_f = photo.seen(mirror_screen, mirror_normals)
    pair = np.flatnonzero(w_f > 0.5)
    fit = fit[pair]
    return fit_lighting(np.take(colour, fit, axis=1).T, np.take(normals, fit, axis=1).T,
                        np.take(c_f, pair, axis=1).T, np.take(mirror_normals, pair, axis=1).T,
                        weight[fit] * w_f[pair], config.illumination)


def _blend(photo, head, surface, weight, colour, lighting, skin_chroma, config):
    """A tile's weight (n,) and weighted colour (3,n): its texels as the photo sees them
    (weight, colour (3,n)), where that is less than fully the mirror points for the rest;
    colours cooler than ``skin_chroma`` count less where the skin check covers (None: no
    check).

    Where both a texel and its mirror point are seen, the texel's own colour comes first:
    it has its weight w and the mirror point what is left of it, (1 - w) w_mirror (the
    weight of either being seen, w + (1 - w) w_mirror, is the texel's); the two shares are
    raised to the power ``config.seam_power`` before they are normalised, so across the seam
    of a turned face the better-seen side takes over within a narrow band instead of the two
    being averaged (a ghost), and a texel the photo sees well keeps its own colour (its
    light and its marks), however well its mirror point is seen."""
    checked = surface.checked if skin_chroma is not None else None
    if checked is not None:
        _check_skin(weight, colour, checked, skin_chroma, config)
    out = colour * weight
    need = np.flatnonzero(weight < 1)
    if not config.mirror or not len(need):
        return weight, out
    ear = np.take(surface.ear, need)
    w_m, c_m = photo.seen(*head.at(surface, need, mirrored=True), lighting,
                          ear if ear.any() else None)
    if checked is not None:
        _check_skin(w_m, c_m, np.take(checked, need), skin_chroma, config)
    w_d = weight[need]
    total = w_d + (1 - w_d) * w_m
    weight = weight.copy()
    weight[need] = total
    mirrored = w_m > 0
    alone = np.flatnonzero(mirrored & (w_d == 0))      # only the mirror point is seen
    at = need[alone]
    for c in range(3):
        out[c][at] = total[alone] * c_m[c][alone]
    both = np.flatnonzero(mirrored & (w_d > 0))
    if len(both):
        share = own_share(w_d[both], w_m[both], config.seam_power)
        at = need[both]
        t = total[both]
        for c in range(3):
            own, other = colour[c][at], c_m[c][both]
            out[c][at] = t * (other + share * (own - other))
    return weight, out
