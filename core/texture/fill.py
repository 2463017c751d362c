"""The texture's fills (``core.texture.extraction``): pull-push interpolation of a tile's
unseen texels towards a prior, the face's skin tone, what a skin tile tends to where the
photo does not show it (skin, or hair on the back of the head) and the irises' colours.

Colours are sRGB 0..255 (float while weighted, (S,S,3) uint8 tiles); material colours
(r,g,b,a) in [0,1].
"""

import numpy as np

from .photo import _put_rows


def pull_push(colour, weight, levels=None):
    """Fill (H,W,C) ``colour`` where (H,W) ``weight`` in [0,1] is low, by pull-push.

    Weights are pooled down a pyramid (clipped at 1) and colours pushed back up with
    bilinear upsampling: a smooth membrane that keeps the known texels.  Float32 (H,W,C).
    """
    c = np.asarray(colour, np.float32) * weight[..., None]
    w = np.asarray(weight, np.float32)
    pyramid = [(c, w)]
    while min(c.shape[:2]) > 1 and (levels is None or len(pyramid) <= levels):
        h, wd = c.shape[0] // 2 * 2, c.shape[1] // 2 * 2
        c, w = _pooled(c, h, wd), _pooled(w, h, wd)
        scale = np.where(w > 1, 1 / np.maximum(w, 1e-12), 1.0)
        c *= scale[..., None]
        w = np.minimum(w, 1.0)
        pyramid.append((c, w))
    c, w = pyramid[-1]
    filled = c / np.maximum(w, 1e-12)[..., None]
    for c, w in reversed(pyramid[:-1]):
        filled = _upsample2(filled, w.shape)        # c + (1 - w) up, in place
        filled *= (1 - w)[..., None]
        filled += c
    return filled


def _pooled(a, h, w):
    """The sums of 2x2 blocks of (h,w,...) ``a`` (h, w even), a new array."""
    out = np.add(a[0:h:2, 0:w:2], a[1:h:2, 0:w:2])
    out += a[0:h:2, 1:w:2]
    out += a[1:h:2, 1:w:2]
    return out


def _upsample2(a, shape):
    """Bilinear 2x upsampling of (h,w,C) to ``shape`` (2h or 2h+1, ...), edges repeated."""
    return _upsample_axis(_upsample_axis(a, shape[0], 0), shape[1], 1)


def _upsample_axis(a, n, ax):
    """``a`` doubled along axis ``ax`` (0 or 1) to length n (2m or 2m + 1): each sample
    0.75 of itself and 0.25 of its neighbour on that side (the edge its own), the last one
    repeated for an odd n.  The even and odd samples are made whole and interleaved once."""
    m = a.shape[ax]

    def at(index):
        return (slice(None),) * ax + (index,)
    near, quarter = np.multiply(a, 0.75), np.multiply(a, 0.25)
    even, odd = np.empty_like(a), np.empty_like(a)
    np.add(near[at(slice(1, None))], quarter[at(slice(None, -1))], out=even[at(slice(1, None))])
    np.add(near[at(slice(0, 1))], quarter[at(slice(0, 1))], out=even[at(slice(0, 1))])
    np.add(near[at(slice(None, -1))], quarter[at(slice(1, None))], out=odd[at(slice(None, -1))])
    np.add(near[at(slice(-1, None))], quarter[at(slice(-1, None))], out=odd[at(slice(-1, None))])
    out = np.stack([even, odd], axis=ax + 1).reshape(a.shape[:ax] + (2 * m,) + a.shape[ax + 1:])
    if n > 2 * m:
        out = np.concatenate([out, out[at(slice(2 * m - 1, 2 * m))]], axis=ax)
    return out


def _skin_tone(weight, colour, skin, config):
    """The face's skin tone (3,) float sRGB: the median colour of the face texels seen at
    least ``config.well_seen`` in the cheek and nose mask ``skin`` (n,); weight (n,) and
    weighted colour (n,3) as ``_blend`` gives them; ``config.fallback_skin`` if none is."""
    good = (weight > config.well_seen) & skin
    if not good.any():
        return np.asarray(config.fallback_skin, np.float64)
    return np.median(colour[good] / weight[good, None], axis=0)


def _skin_and_hair(surface, name, weight, skin, hair, config):
    """What a skin tile's texels tend to where the photo does not show them: base (n,3) sRGB
    and its prior weight (n,).  The skin tone (3,) everywhere at ``config.prior_weight``;
    on the ears (``_ear_area``) the skin tone in proportion to how little they are seen
    (1 - weight (n,)), so an ear seen edge-on or under hair is the face's own skin; on the
    back of the head, the hair colour ``hair`` (3,) (None: not seen) over the scalp
    (``surface.scalp``, ``core.texture.skin._scalp_share``), fading to the skin tone towards the neck."""
    n = len(weight)
    base = np.broadcast_to(np.asarray(skin, np.float32), (n, 3)).copy()
    prior = np.full(n, config.prior_weight, np.float32)
    if name == "M_Face":
        ear = surface.ear
        prior[ear] = np.maximum(prior[ear], 1.0 - weight[ear])
    elif name == "M_BackHead" and hair is not None:
        share = surface.scalp[:, None]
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
    covered = np.flatnonzero(mask)                  # row-major, as mask orders the texels
    _put_rows(full.reshape(-1, 3), covered,
              (colour + prior[:, None] * base) / (weight + prior)[:, None])
    weights.reshape(-1)[covered] = np.minimum(weight + prior, 1.0)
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
