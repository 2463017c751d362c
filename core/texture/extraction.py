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

Images are (H,W,3) uint8 RGB, y down; UV v is up; texel (i, j) of a tile covers
u in [j/S, (j+1)/S) + tile, v in [1-(i+1)/S, 1-i/S).
"""

from dataclasses import dataclass

import numpy as np

from .illumination import IlluminationConfig, correct_colours, fit_lighting
from ..io.imageops import bilinear_sample
from .rendering import rasterize, vertex_normals

__all__ = ["TextureConfig", "TextureResult", "extract_texture", "pull_push"]

#: Materials whose colour comes from the photo, each with its own image (its UV tile).
#: The eyeballs' outer shells (sclera) take the photo too: that is where the iris shows.
TEXTURED = ("M_Face", "M_BackHead", "M_ScleraLeft", "M_ScleraRight")
EYES = ("M_ScleraLeft", "M_ScleraRight")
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
    """size: texels per side of the face and head tiles; eye_size: of each eyeball; min_cos: surfaces seen more obliquely than this
    cosine are not taken from the photo; full_cos: from this cosine on the photo is trusted
    fully; depth_tolerance: cm a point may lie behind the z-buffer and still count as seen;
    zbuffer_pixels: the z-buffer's resolution, in pixels across the head."""

    size: int = 1024
    eye_size: int = 256
    min_cos: float = 0.15
    full_cos: float = 0.55
    depth_tolerance: float = 0.6
    zbuffer_pixels: int = 640
    mirror: bool = True
    illumination: IlluminationConfig = IlluminationConfig()
    #: Below and beside the eyes, colours cooler than the coolest 5% of the cheeks and nose
    #: by more than this many spreads (``skin_spread`` at least) count less, not at all
    #: from twice it (None: every colour counts; ``_skin_likeness``).
    skin_check: float = 2.0
    skin_spread: float = 0.04


@dataclass(frozen=True, eq=False)
class TextureResult:
    """textures: material -> (S,S,3) uint8; coverage: material -> share of texels seen
    (directly or mirrored); material_colors: material -> (r,g,b,a); skin (3,) uint8;
    lighting: the ``core.texture.illumination.Lighting`` divided out (None: not estimated)."""

    textures: dict
    coverage: dict
    material_colors: dict
    skin: np.ndarray
    lighting: object = None


def pull_push(colour, weight, levels=None):
    """Fill (H,W,C) ``colour`` where (H,W) ``weight`` in [0,1] is low, by pull-push.

    Weights are pooled down a pyramid (clipped at 1) and colours pushed back up with
    bilinear upsampling: a smooth membrane that keeps the known texels.
    """
    c = colour.astype(np.float64) * weight[..., None]
    w = weight.astype(np.float64)
    pyramid = [(c, w)]
    while min(c.shape[:2]) > 1 and (levels is None or len(pyramid) <= levels):
        h, wd = c.shape[0] // 2 * 2, c.shape[1] // 2 * 2
        c = c[:h, :wd].reshape(h // 2, 2, wd // 2, 2, -1).sum((1, 3))
        w = w[:h, :wd].reshape(h // 2, 2, wd // 2, 2).sum((1, 3))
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


def extract_texture(image, vertices, pose, model, config=TextureConfig()):
    """Texture tiles for the fitted head.

    image (H,W,3) uint8; vertices (N,3) cm, model axes (the fitted shape); pose the
    ``core.model.camera.Pose`` of the fit (model cm -> image px).
    """
    h, w = image.shape[:2]
    image = np.asarray(image, np.float32)
    names = model.material_names
    tri = model.triangles
    tri_mat = model.face_material[model.triangle_face]
    normals = vertex_normals(vertices, tri)

    # Z-buffer of the head in the image, at a resolution set by the head's size.
    zoom = min(1.0, config.zbuffer_pixels / max(pose.scale * 25.0, 1.0))
    screen = pose.transform(vertices)
    zs = screen.copy()
    zs[:, :2] = (zs[:, :2] + 0.5) * zoom - 0.5
    occ = np.isin(tri_mat, [names.index(n) for n in OCCLUDERS])
    zw, zh = max(int(np.ceil(w * zoom)), 1), max(int(np.ceil(h * zoom)), 1)
    zbuf = rasterize(zs, tri[occ], zw, zh).depth

    lighting = None

    def seen(points, normals_):
        """Weight in [0,1] that the photo shows each point, and its colour there (with the
        shading divided out once ``lighting`` is known)."""
        s = pose.transform(points)
        cos = normals_ @ pose.rotation[2]
        zx = np.clip(np.round((s[:, 0] + 0.5) * zoom - 0.5).astype(np.int64), 0, zw - 1)
        zy = np.clip(np.round((s[:, 1] + 0.5) * zoom - 0.5).astype(np.int64), 0, zh - 1)
        inside = (s[:, 0] >= 0) & (s[:, 0] <= w - 1) & (s[:, 1] >= 0) & (s[:, 1] <= h - 1)
        visible = inside & (s[:, 2] >= zbuf[zy, zx] - config.depth_tolerance)
        weight = _smoothstep((cos - config.min_cos) / (config.full_cos - config.min_cos))
        weight = np.where(visible, weight, 0.0)
        colour = np.zeros((len(points), 3), np.float32)
        some = weight > 0
        colour[some] = bilinear_sample(image, s[some, 0], s[some, 1])
        if lighting is not None:
            colour[some] = correct_colours(colour[some], normals_[some] @ pose.rotation.T,
                                           lighting, config.illumination)
        return weight, colour

    tiles = {}
    skin_chroma = None                       # the face's skin chromaticity (_skin_chroma)
    for name in TEXTURED:
        S = config.eye_size if name in EYES else config.size
        m, t, b = texel_map(model, name, S)
        corners = tri[t]
        P = np.einsum("nk,nkd->nd", b, vertices[corners])
        N = np.einsum("nk,nkd->nd", b, normals[corners])
        N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-12)
        on_mean, skin_place = _texel_places(model, name, S)
        if name == "M_Face":
            skin_area = _skin_area(on_mean, model)
        w_o, c_o = seen(P, N)
        if name == "M_Face" and config.illumination.correct:
            # The light, from the skin the photo sees squarely; then this tile's colours
            # corrected, and every later one as it is seen.
            fit = np.flatnonzero(_lighting_area(on_mean, model) & (w_o > 0.5))
            w_f, c_f = seen(P[fit] * FLIP, N[fit] * FLIP)
            pair = w_f > 0.5
            fit, w_f, c_f = fit[pair], w_f[pair], c_f[pair]
            lighting = fit_lighting(c_o[fit], N[fit] @ pose.rotation.T, c_f,
                                    (N[fit] * FLIP) @ pose.rotation.T, w_o[fit] * w_f,
                                    config.illumination)
            if lighting is not None:
                some = w_o > 0
                c_o[some] = correct_colours(c_o[some], N[some] @ pose.rotation.T, lighting,
                                            config.illumination)
        if name == "M_Face" and config.skin_check is not None:
            sure = skin_area & (w_o > 0.5)
            skin_chroma = _skin_chroma(c_o[sure], config) if sure.sum() >= 50 else None
        checked = (skin_place if skin_chroma is not None and name in ("M_Face", "M_BackHead")
                   else np.zeros(len(P), bool))
        if checked.any():
            w_o[checked] *= _skin_likeness(c_o[checked], skin_chroma, config)
        w_m, c_m = np.zeros_like(w_o), np.zeros_like(c_o)
        need = w_o < 1
        if config.mirror and need.any():
            w_m[need], c_m[need] = seen(P[need] * FLIP, N[need] * FLIP)
            mc = checked[need]
            if mc.any():
                w_m[np.flatnonzero(need)[mc]] *= _skin_likeness(c_m[need][mc], skin_chroma,
                                                                config)
            w_m *= 1 - w_o
        tiles[name] = (m, w_o + w_m, (w_o[:, None] * c_o + w_m[:, None] * c_m))
        if name == "M_Face":
            face_seen = (w_o + w_m) > 0.9

    # Skin tone: the median colour of well-seen cheek and nose texels (no hair, no eyes).
    m, wt, num = tiles["M_Face"]
    good = face_seen & skin_area
    skin = np.median(num[good] / wt[good, None], axis=0) if good.any() else np.array([180., 140, 120])

    textures, coverage = {}, {}
    for name, (m, wt, num) in tiles.items():
        S = m.shape[0]
        base = np.asarray(DEFAULT_COLORS[name][:3]) * 255 if name in EYES else skin
        colour = np.zeros((S, S, 3))
        weight = np.zeros((S, S))
        colour[m] = num / np.maximum(wt, 1e-12)[:, None]
        weight[m] = wt
        # A weak skin-tone prior everywhere: far from what the photo shows, the fill
        # converges to the skin tone instead of to whatever lies at the silhouette.
        prior = 0.01
        colour = (colour * weight[..., None] + prior * base) / (weight + prior)[..., None]
        weight = np.minimum(weight + prior, 1.0)
        filled = pull_push(colour, weight)
        textures[name] = np.clip(filled + 0.5, 0, 255).astype(np.uint8)
        coverage[name] = float((wt > 0.5).sum() / max(m.sum(), 1))

    colors = dict(DEFAULT_COLORS)
    # Eye colour from the photo: the median colour of the seen iris vertices.
    for iris in ("M_IrisLeft", "M_IrisRight"):
        k = names.index(iris)
        verts = np.unique(tri[tri_mat == k])
        wv, cv = seen(vertices[verts], normals[verts])
        if (wv > 0.5).sum() >= 5:
            rgb = np.median(cv[wv > 0.5], axis=0) / 255.0
            colors[iris] = (*[float(x) for x in rgb], 1.0)
    return TextureResult(textures, coverage, colors, np.clip(skin, 0, 255).astype(np.uint8),
                         lighting)
