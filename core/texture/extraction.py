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
the hair colour seen above the brows, fading to the skin tone towards the neck.  Where a
texel and its mirror point are both seen, the better-seen one takes over within a narrow
band (``TextureConfig.seam_power``).

Images are (H,W,3) uint8 RGB, y down; UV v is up; texel (i, j) of a tile covers
u in [j/S, (j+1)/S) + tile, v in [1-(i+1)/S, 1-i/S).
"""

from dataclasses import dataclass
from numbers import Integral

import numpy as np

from ..errors import InvalidInput
from .illumination import IlluminationConfig, correct_colours, fit_lighting
from .segmentation import SKIN, BlankPhoto, SegmentationConfig, segment_photo
from .rendering import rasterize, vertex_normals

__all__ = ["TextureConfig", "TextureResult", "extract_texture", "pull_push"]

#: Materials whose colour comes from the photo, each with its own image (its UV tile).
#: The eyeballs' outer shells (sclera) take the photo too: that is where the iris shows.
TEXTURED = ("M_Face", "M_BackHead", "M_ScleraLeft", "M_ScleraRight")
EYES = ("M_ScleraLeft", "M_ScleraRight")
#: Materials whose skin the skin check covers (``_checked_area``).
SKIN_CHECKED = ("M_Face", "M_BackHead")
#: Parts that hide what lies behind them in the photo (transparent helper meshes do not).
OCCLUDERS = ("M_Face", "M_BackHead", "M_Teeth", "M_GumsTongue", "M_ScleraLeft",
             "M_IrisLeft", "M_ScleraRight", "M_IrisRight")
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
    1: the texel's weight and the rest for the mirror point).  segmentation: which photo pixels are the person's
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


def pull_push(colour, weight, levels=None):
    """Fill (H,W,C) ``colour`` where (H,W) ``weight`` in [0,1] is low, by pull-push.

    Weights are pooled down a pyramid (clipped at 1) and colours pushed back up with
    bilinear upsampling: a smooth membrane that keeps the known texels.  Float32 (H,W,C).
    """
    c = colour.astype(np.float32) * weight[..., None]
    w = weight.astype(np.float32)
    pyramid = [(c, w)]
    while min(c.shape[:2]) > 1 and (levels is None or len(pyramid) <= levels):
        h, wd = c.shape[0] // 2 * 2, c.shape[1] // 2 * 2
        c = c[0:h:2, 0:wd:2] + c[1:h:2, 0:wd:2] + c[0:h:2, 1:wd:2] + c[1:h:2, 1:wd:2]
        w = w[0:h:2, 0:wd:2] + w[1:h:2, 0:wd:2] + w[0:h:2, 1:wd:2] + w[1:h:2, 1:wd:2]
        scale = np.where(w > 1, 1 / np.maximum(w, 1e-12), 1.0)
        c, w = c * scale[..., None], np.minimum(w, 1.0)
        pyramid.append((c, w))
    c, w = pyramid[-1]
    filled = c / np.maximum(w, 1e-12)[..., None]
    for c, w in reversed(pyramid[:-1]):
        up = _upsample2(filled, w.shape)
        filled = c + (1 - w)[..., None] * up
    return filled


def _upsample2(a, shape):
    """Bilinear 2x upsampling of (h,w,C) to ``shape`` (2h or 2h+1, ...), edges repeated."""
    def axis(a, n, ax):
        prev = np.concatenate([a.take([0], ax), a.take(np.arange(a.shape[ax] - 1), ax)], ax)
        nxt = np.concatenate([a.take(np.arange(1, a.shape[ax]), ax), a.take([-1], ax)], ax)
        even, odd = 0.75 * a + 0.25 * prev, 0.75 * a + 0.25 * nxt
        out = np.stack([even, odd], ax + 1).reshape(a.shape[:ax] + (-1,) + a.shape[ax + 1:])
        if out.shape[ax] < n:                       # odd size: repeat the last row
            out = np.concatenate([out, out.take([-1], ax)], ax)
        return out
    return axis(axis(a, shape[0], 0), shape[1], 1)


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _skin_area(points, model):
    """Mask of mean-shape points (n,3) on the cheeks and nose: between eye and mouth height,
    within the outer eye corners, excluding the eyes themselves."""
    lv = model.landmark_vertices
    mean = model.mean
    eye_y = mean[[lv["right_eye_outer"], lv["left_eye_outer"]], 1].mean()
    mouth_y = mean[[lv["mouth_right"], lv["mouth_left"]], 1].mean()
    half = abs(mean[lv["left_eye_outer"], 0])
    x, y = points[:, 0], points[:, 1]
    return (y < eye_y - 0.25 * (eye_y - mouth_y)) & (y > mouth_y + 0.2 * (eye_y - mouth_y)) \
        & (np.abs(x) < 1.05 * half) & (points[:, 2] > mean[:, 2].max() - 6.0)


def _lighting_area(points, model):
    """Mask of mean-shape points (n,3) whose colour is skin on most faces, where a point and
    its mirror image are most alike: the cheeks and nose of ``_skin_area``, the forehead
    between the brows and the hairline, and the chin (the light is fitted on their pairs)."""
    lv = model.landmarks68
    mean = model.mean
    brow_y = mean[lv[17:27], 1].max()
    chin_y, lip_y = mean[lv[8], 1], mean[lv[57], 1]
    half_brow = abs(mean[lv[19], 0])
    half_mouth = abs(mean[lv[54], 0])
    x, y = points[:, 0], points[:, 1]
    forehead = (y > brow_y + 0.7) & (y < brow_y + 3.5) & (np.abs(x) < 1.05 * half_brow)
    chin = (y < lip_y - 0.8) & (y > chin_y + 0.4) & (np.abs(x) < 0.9 * half_mouth)
    front = points[:, 2] > mean[:, 2].max() - 7.0
    return _skin_area(points, model) | ((forehead | chin) & front)


def _checked_area(points, model, material):
    """Mask of mean-shape points (n,3) of a material whose colour should be skin on every
    face.  M_Face: below the eyes (cheeks, jaw, chin, neck) except the mouth and the
    nostrils, and beside the eyes from a centimetre past their outer corners (temples,
    ears) up to the brows; M_BackHead: below the eyes (the neck)."""
    lv = model.landmarks68
    mean = model.mean
    eye_y = mean[lv[[36, 45]], 1].mean()
    x, y = points[:, 0], points[:, 1]
    if material == "M_BackHead":
        return y < eye_y
    half_mouth = abs(mean[lv[54], 0])
    nose_y, chin_y = mean[lv[33], 1], mean[lv[8], 1]
    brow_y, half_eyes = mean[lv[17:27], 1].max(), abs(mean[lv[45], 0])
    mouth = (np.abs(x) < 1.4 * half_mouth) & (y < nose_y + 0.3) & (y > chin_y + 1.0)
    nose = (np.abs(x) < 0.8 * half_mouth) & (y < eye_y) & (y > nose_y - 0.2)
    beside = (np.abs(x) > half_eyes + 1.0) & (y < brow_y)
    return ((y < eye_y - 0.5) & ~mouth & ~nose) | beside


def _ear_area(points, model):
    """Mask of mean-shape points (n,3) on the ears: beside the jaw's top (iBUG points 0 and
    16) by more than 2.5 mm, from 6.7 cm below it up to the brows, behind the cheek."""
    lv = model.landmarks68
    mean = model.mean
    top = mean[lv[16]]
    brow_y = mean[lv[17:27], 1].max()
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    return (np.abs(x) > top[0] + 0.25) & (y > top[1] - 6.7) & (y < brow_y - 0.75) \
        & (z < top[2] - 1.2)


def _scalp_share(points, model):
    """(n,) in [0,1]: how far mean-shape points (n,3) of the back of the head lie in the
    hair: 1 from 2 cm above the outer eye corners up, falling smoothly to 0 at the mouth's
    height (the neck)."""
    lv = model.landmarks68
    mean = model.mean
    eye_y = mean[lv[[36, 45]], 1].mean()
    mouth_y = mean[lv[[48, 54]], 1].mean()
    return _smoothstep((points[:, 1] - mouth_y) / (eye_y + 2.0 - mouth_y))


def _chroma(colours):
    """(n,3) RGB -> (n,2) log(R/G), log(B/G) (brightness-free), and luma (n,)."""
    c = np.maximum(np.asarray(colours, np.float64), 1.0)
    return (np.stack([np.log(c[:, 0] / c[:, 1]), np.log(c[:, 2] / c[:, 1])], 1),
            c @ np.array([0.2126, 0.7152, 0.0722]))


def _skin_likeness(colours, skin, config):
    """Weight factor in [0,1] per colour (n,3) from how much cooler it is than the coolest
    of the face's skin (``skin`` from ``_skin_chroma``): less red or more blue, relative to
    green, than 95% of the cheeks and nose, in units of their spread; 1 within
    ``config.skin_check`` of that, 0 from twice it.  Warmer colours (skin in shadow, lips,
    a blush) keep 1, and so do colours darker than a quarter of the skin's luma (their
    chromaticity is noise)."""
    coolest, spread, luma = skin
    ch, y = _chroma(colours)
    cooler = np.stack([np.minimum(ch[:, 0] - coolest[0], 0),
                       np.maximum(ch[:, 1] - coolest[1], 0)], 1) / spread
    d = np.linalg.norm(cooler, axis=1)
    k = config.skin_check
    return np.where(y < 0.25 * luma, 1.0, _smoothstep((2 * k - d) / k))


def _skin_chroma(colours, config):
    """The coolest chromaticity of skin colours (n,3): (the 5th percentile of log R/G and
    the 95th of log B/G (2,), their spread (2,): 1.4826 x the median absolute deviation,
    floored at ``config.skin_spread``, and the median luma), over the colours not darker
    than a quarter of the median luma (a shadow's chromaticity is noise)."""
    ch, y = _chroma(colours)
    ch = ch[y >= 0.25 * np.median(y)]
    spread = np.maximum(1.4826 * np.median(np.abs(ch - np.median(ch, axis=0)), axis=0),
                        config.skin_spread)
    coolest = np.array([np.percentile(ch[:, 0], 5), np.percentile(ch[:, 1], 95)])
    return coolest, spread, float(np.median(y))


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
    surfaces = {name: _surface(model, name, vertices, normals,
                               config.eye_size if name in EYES else config.size)
                for name in TEXTURED}
    face = surfaces["M_Face"]
    face_weight, face_colour = photo.seen(face.points, face.normals, skin_only=face.ear)
    face_skin = _skin_area(face.on_mean, model)
    # Hook for the analysis-by-synthesis fit: its light, when given, is the one divided out.
    if lighting is None or not config.illumination.correct:
        lighting = _face_lighting(photo, face, face_weight, face_colour, model, config)
    face_colour = photo.corrected(face_colour, face.normals, face_weight, lighting)
    skin_chroma = _skin_reference(face_colour[face_skin & (face_weight > 0.5)], config)

    tiles = {}
    for name, surface in surfaces.items():
        observed = ((face_weight, face_colour) if name == "M_Face"
                    else photo.seen(surface.points, surface.normals, lighting, surface.ear))
        checked = skin_chroma is not None and name in SKIN_CHECKED
        tiles[name] = _blend(photo, surface, *observed, lighting,
                             skin_chroma if checked else None, config)

    skin = _skin_tone(*tiles["M_Face"], face_skin, config)
    hair = None if photo.segmentation is None else photo.segmentation.hair
    textures, coverage = {}, {}
    for name, (weight, colour) in tiles.items():
        coverage[name] = float((weight > 0.5).sum() / max(surfaces[name].mask.sum(), 1))
        if name in EYES:
            base, prior = np.asarray(DEFAULT_COLORS[name][:3]) * 255, config.prior_weight
        else:
            base, prior = _skin_and_hair(surfaces[name], name, weight, skin, hair, model,
                                         config)
        textures[name] = _fill(surfaces[name].mask, weight, colour, base, config, prior)
    colors = dict(DEFAULT_COLORS, **_iris_colours(photo, vertices, normals, model, lighting,
                                                 config))
    return TextureResult(textures, coverage, colors, np.clip(skin, 0, 255).astype(np.uint8),
                         lighting, photo.segmentation)


@dataclass(frozen=True, eq=False)
class _Photo:
    """The photo as the fitted head sees it: image (H,W,3) uint8 and its channels as planes
    (3, H*W) float32; the fit's pose; depth (h,w) float32, the z-buffer of the head's
    occluding parts (``OCCLUDERS``) at ``zoom`` times the photo's resolution (-inf where
    empty); segmentation: the photo's ``Segmentation`` (None: every pixel counts)."""

    image: np.ndarray
    planes: np.ndarray
    pose: object
    depth: np.ndarray
    zoom: float
    config: TextureConfig
    segmentation: object = None

    def seen(self, points, normals, lighting=None, skin_only=None):
        """Weight (n,) in [0,1] that the photo shows each point (n,3) with unit normal (n,3),
        model axes, and its colour (n,3) float32 sRGB 0..255 there (with ``lighting``'s
        shading divided out when given; 0 where the weight is 0).  Only the points facing
        the camera more than ``config.min_cos`` are projected and looked up; the weight is
        the segmentation's ``keep`` there (0 on background, clothing, occluders), and where
        ``skin_only`` (n,) bool, 0 unless the photo shows skin there (hair over an ear)."""
        config, pose, zoom = self.config, self.pose, self.zoom
        h, w = self.image.shape[:2]
        zh, zw = self.depth.shape
        weight = np.zeros(len(points), np.float32)
        colour = np.zeros((len(points), 3), np.float32)
        cos = normals @ pose.rotation[2].astype(np.float32)
        front = np.flatnonzero(cos > config.min_cos)
        s = pose.transform(points[front])
        zx = np.clip(np.round((s[:, 0] + 0.5) * zoom - 0.5).astype(np.int64), 0, zw - 1)
        zy = np.clip(np.round((s[:, 1] + 0.5) * zoom - 0.5).astype(np.int64), 0, zh - 1)
        inside = (s[:, 0] >= 0) & (s[:, 0] <= w - 1) & (s[:, 1] >= 0) & (s[:, 1] <= h - 1)
        visible = inside & (s[:, 2] >= self.depth[zy, zx] - config.depth_tolerance)
        some, s = front[visible], s[visible]
        weight[some] = _smoothstep((cos[some] - config.min_cos)
                                   / (config.full_cos - config.min_cos))
        if self.segmentation is not None:
            weight[some] *= self.segmentation.keep_at(s[:, 0], s[:, 1])
            if skin_only is not None:
                only = skin_only[some]
                weight[some[only]] *= self.segmentation.labels_at(s[only, 0],
                                                                  s[only, 1]) == SKIN
        colour[some] = self.sample(s[:, 0], s[:, 1])
        return weight, self.corrected(colour, normals, weight, lighting)

    def sample(self, x, y):
        """(n,3) float32: the photo bilinearly at pixel coordinates x, y (n,) inside it
        (pixel centres at integers), one channel at a time from ``planes``."""
        h, w = self.image.shape[:2]
        x = np.asarray(x, np.float32)
        y = np.asarray(y, np.float32)
        x0 = np.minimum(x.astype(np.int32), max(w - 2, 0))
        y0 = np.minimum(y.astype(np.int32), max(h - 2, 0))
        fx, fy = x - x0, y - y0
        i = y0 * w + x0
        dx, dy = (1 if w > 1 else 0), (w if h > 1 else 0)
        out = np.empty((len(x), 3), np.float32)
        for c, plane in enumerate(self.planes):
            a, b = plane[i], plane[i + dx]
            top = a + fx * (b - a)
            a, b = plane[i + dy], plane[i + dy + dx]
            bottom = a + fx * (b - a)
            out[:, c] = top + fy * (bottom - top)
        return out

    def corrected(self, colour, normals, weight, lighting):
        """``colour`` (n,3) with ``lighting``'s shading at the (model-axes) normals (n,3)
        divided out where ``weight`` (n,) > 0, in place; unchanged when lighting is None."""
        if lighting is not None:
            some = weight > 0
            colour[some] = correct_colours(colour[some], normals[some] @ self.pose.rotation.T,
                                           lighting, self.config.illumination)
        return colour


def _photo(image, vertices, pose, model, config, points=None):
    """The ``_Photo`` of image (H,W,3) uint8 and the head's vertices (N,3) cm in ``pose``: its
    z-buffer has ``config.zbuffer_pixels`` across ``config.zbuffer_head_cm`` of the head, at
    most the photo's own resolution; its segmentation (``_segmentation``) seeded by the
    z-buffer's silhouette and the face's inner points (k,2) px (None: the fitted ones)."""
    h, w = image.shape[:2]
    names = model.material_names
    tri = model.triangles
    tri_mat = model.face_material[model.triangle_face]
    zoom = min(1.0, config.zbuffer_pixels / max(pose.scale * config.zbuffer_head_cm, 1.0))
    zs = pose.transform(vertices)
    zs[:, :2] = (zs[:, :2] + 0.5) * zoom - 0.5
    occ = np.isin(tri_mat, [names.index(n) for n in OCCLUDERS])
    zw, zh = max(int(np.ceil(w * zoom)), 1), max(int(np.ceil(h * zoom)), 1)
    depth = rasterize(zs, tri[occ], zw, zh).depth
    planes = np.ascontiguousarray(np.moveaxis(np.asarray(image), 2, 0).reshape(3, -1),
                                  np.float32)
    segmentation = _segmentation(image, depth, vertices, pose, model, config, points)
    return _Photo(image, planes, pose, depth, zoom, config, segmentation)


def _segmentation(image, depth, vertices, pose, model, config, points):
    """The photo's ``Segmentation`` (``core.texture.segmentation.segment_photo``): the head's
    silhouette from the z-buffer ``depth`` (h,w); the certain face the convex hull of
    ``points`` (k,2) px (or, when None, of the fitted head's 51 inner landmarks) and of the
    fitted head's jaw-line landmarks pulled in by ``jaw_inset``; the head's up from the
    pose.  None when segmentation is off or the photo is blank."""
    if not config.segmentation.enabled:
        return None
    inner = (pose.project(vertices[model.landmarks68[17:68]]) if points is None
             else np.asarray(points, np.float64))
    centre = inner.mean(axis=0)
    jaw = pose.project(vertices[model.landmarks68[:17]])
    face = np.concatenate([inner, centre + (1.0 - config.segmentation.jaw_inset)
                           * (jaw - centre)])
    up = (pose.rotation[0, 1], -pose.rotation[1, 1])
    try:
        return segment_photo(image, np.isfinite(depth), face, config.segmentation, up)
    except BlankPhoto:
        return None


@dataclass(frozen=True, eq=False)
class _Surface:
    """A material's covered texels (``texel_map``): mask (S,S) bool of its tile; for the n
    covered texels their points (n,3) cm and unit normals (n,3) on the fitted head, their
    points on the mean head (n,3), the mask (n,) of those the skin check covers and that
    (n,) of the ears (``_ear_area``; M_Face only)."""

    mask: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    on_mean: np.ndarray
    checked: np.ndarray
    ear: np.ndarray


def _surface(model, name, vertices, normals, size):
    """The ``_Surface`` of material ``name`` on the fitted head, vertices and vertex normals
    (N,3), in a tile of ``size`` texels."""
    mask, corners, bary = _texel_corners(model, name, size)
    points = _interpolate(corners, bary, vertices)
    at = _interpolate(corners, bary, normals)
    at /= np.maximum(np.sqrt(np.einsum("nd,nd->n", at, at)), 1e-12)[:, None]
    on_mean, checked = _texel_places(model, name, size)
    key = ("texel_ears", name, size)
    if key not in model.cache:
        model.cache[key] = (_ear_area(on_mean, model) if name == "M_Face"
                            else np.zeros(len(on_mean), bool))
    return _Surface(mask, points, at, on_mean, checked, model.cache[key])


def _texel_corners(model, material, size):
    """``texel_map`` as mask (S,S), the corner vertices (3,n) int32 and the barycentric
    weights (3,n) float32 of each covered texel (row-wise, for ``_interpolate``); cached."""
    key = ("texel_corners", material, size)
    if key not in model.cache:
        mask, triangle, bary = texel_map(model, material, size)
        model.cache[key] = (mask, np.ascontiguousarray(model.triangles[triangle].T, np.int32),
                            np.ascontiguousarray(bary.T, np.float32))
    return model.cache[key]


def _interpolate(corners, bary, values):
    """(n,3) float32: per-vertex ``values`` (N,3) interpolated at the texels of corners and
    bary (3,n) (``_texel_corners``), one coordinate at a time (a third of the memory
    traffic of gathering (n,3,3))."""
    columns = np.ascontiguousarray(np.asarray(values, np.float32).T)
    out = np.empty((corners.shape[1], 3), np.float32)
    for d in range(3):
        v = columns[d]
        out[:, d] = bary[0] * v[corners[0]] + bary[1] * v[corners[1]] + bary[2] * v[corners[2]]
    return out


def _face_lighting(photo, face, weight, colour, model, config):
    """The photo's ``Lighting`` from the face's skin texels the photo sees squarely (weight
    (n,) > 0.5, ``_lighting_area``) paired with their mirror points seen as squarely (colour
    (n,3) as seen, uncorrected); None when correction is off or too few pairs remain."""
    if not config.illumination.correct:
        return None
    rotation = photo.pose.rotation
    fit = np.flatnonzero(_lighting_area(face.on_mean, model) & (weight > 0.5))
    w_f, c_f = photo.seen(face.points[fit] * FLIP, face.normals[fit] * FLIP)
    pair = w_f > 0.5
    fit, w_f, c_f = fit[pair], w_f[pair], c_f[pair]
    normals = face.normals[fit]
    return fit_lighting(colour[fit], normals @ rotation.T, c_f, (normals * FLIP) @ rotation.T,
                        weight[fit] * w_f, config.illumination)


def _skin_reference(colours, config):
    """The skin check's reference (``_skin_chroma``) from the well-seen cheek and nose
    colours (n,3); None when the check is off or fewer than ``config.skin_min_texels``."""
    if config.skin_check is None or len(colours) < config.skin_min_texels:
        return None
    return _skin_chroma(colours, config)


def _blend(photo, surface, weight, colour, lighting, skin_chroma, config):
    """A tile's weight (n,) and weighted colour (n,3): its texels as the photo sees them
    (weight, colour), where that is less than fully the mirror points for the rest; colours
    cooler than ``skin_chroma`` count less where the skin check covers (None: no check).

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
    out = weight[:, None] * colour
    need = np.flatnonzero(weight < 1)
    if not config.mirror or not len(need):
        return weight, out
    w_m, c_m = photo.seen(surface.points[need] * FLIP, surface.normals[need] * FLIP, lighting,
                          surface.ear[need])
    if checked is not None:
        _check_skin(w_m, c_m, checked[need], skin_chroma, config)
    w_d = weight[need]
    total = w_d + (1 - w_d) * w_m
    weight = weight.copy()
    weight[need] = total
    mirrored = w_m > 0
    alone = mirrored & (w_d == 0)                      # only the mirror point is seen
    out[need[alone]] = total[alone, None] * c_m[alone]
    both = np.flatnonzero(mirrored & (w_d > 0))
    if len(both):
        share = own_share(w_d[both], w_m[both], config.seam_power)[:, None]
        at = need[both]
        out[at] = total[both, None] * (share * colour[at] + (1 - share) * c_m[both])
    return weight, out


def own_share(weight, mirror_weight, power):
    """The share (n,) of a texel's own colour where it and its mirror point are both seen
    (weights (n,) in (0, 1]): w^p / (w^p + ((1 - w) w_mirror)^p) (``_blend``)."""
    a = np.power(weight, power)
    b = np.power((1 - weight) * mirror_weight, power)
    return a / np.maximum(a + b, 1e-12)


def _check_skin(weight, colour, checked, skin_chroma, config):
    """``weight`` (n,) times ``_skin_likeness`` of ``colour`` (n,3) where ``checked`` (n,)
    and the weight is > 0, in place."""
    some = np.flatnonzero(checked & (weight > 0))
    if len(some):
        weight[some] *= _skin_likeness(colour[some], skin_chroma, config)


def _skin_tone(weight, colour, skin, config):
    """The face's skin tone (3,) float sRGB: the median colour of the face texels seen at
    least ``config.well_seen`` in the cheek and nose mask ``skin`` (n,); weight (n,) and
    weighted colour (n,3) as ``_blend`` gives them; ``config.fallback_skin`` if none is."""
    good = (weight > config.well_seen) & skin
    if not good.any():
        return np.asarray(config.fallback_skin, np.float64)
    return np.median(colour[good] / weight[good, None], axis=0)


def _skin_and_hair(surface, name, weight, skin, hair, model, config):
    """What a skin tile's texels tend to where the photo does not show them: base (n,3) sRGB
    and its prior weight (n,).  The skin tone (3,) everywhere at ``config.prior_weight``;
    on the ears (``_ear_area``) the skin tone in proportion to how little they are seen
    (1 - weight (n,)), so an ear seen edge-on or under hair is the face's own skin; on the
    back of the head, the hair colour ``hair`` (3,) (None: not seen) over the scalp
    (``_scalp_share``), fading to the skin tone towards the neck."""
    n = len(weight)
    base = np.broadcast_to(np.asarray(skin, np.float32), (n, 3)).copy()
    prior = np.full(n, config.prior_weight, np.float32)
    if name == "M_Face":
        ear = surface.ear
        prior[ear] = np.maximum(prior[ear], 1.0 - weight[ear])
    elif name == "M_BackHead" and hair is not None:
        share = _scalp_share(surface.on_mean, model).astype(np.float32)[:, None]
        base = (1 - share) * base + share * np.asarray(hair, np.float32)
    return base, prior


def _fill(mask, weight, colour, base, config, prior=None):
    """The (S,S,3) uint8 tile of a material's covered texels (``mask`` (S,S)), their weight
    (n,) and weighted colour (n,3), with the rest pulled and pushed towards ``base`` sRGB,
    (3,) or per covered texel (n,3): a prior of it everywhere (weight ``prior``, a number
    or (n,); None: ``config.prior_weight``; the uncovered texels take the mean base at that
    weight), so far from what the photo shows the fill converges to it instead of to
    whatever lies at the silhouette."""
    S = mask.shape[0]
    prior = config.prior_weight if prior is None else prior
    prior = np.broadcast_to(np.asarray(prior, np.float32), weight.shape)
    base = np.broadcast_to(np.asarray(base, np.float32), colour.shape)
    full = np.empty((S, S, 3), np.float32)
    full[:] = base.mean(axis=0) if len(base) else 0.0
    weights = np.full((S, S), config.prior_weight, np.float32)
    full[mask] = (colour + prior[:, None] * base) / (weight + prior)[:, None]
    weights[mask] = np.minimum(weight + prior, 1.0)
    filled = pull_push(full, weights)
    filled += 0.5
    return np.clip(filled, 0, 255, out=filled).astype(np.uint8)


def _iris_colours(photo, vertices, normals, model, lighting, config):
    """Material -> (r,g,b,1) in [0,1] for each iris the photo shows: the median colour of
    its well-seen vertices (at least ``config.iris_min_vertices``)."""
    tri = model.triangles
    tri_mat = model.face_material[model.triangle_face]
    colours = {}
    for iris in ("M_IrisLeft", "M_IrisRight"):
        verts = np.unique(tri[tri_mat == model.material_names.index(iris)])
        wv, cv = photo.seen(vertices[verts], normals[verts], lighting)
        if (wv > 0.5).sum() >= config.iris_min_vertices:
            rgb = np.median(cv[wv > 0.5], axis=0) / 255.0
            colours[iris] = (*[float(x) for x in rgb], 1.0)
    return colours
