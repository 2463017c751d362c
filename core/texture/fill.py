"""The texture's fills (``core.texture.extraction``): pull-push interpolation of a tile's
unseen texels towards a prior, the face's skin tone, what a skin tile tends to where the
photo does not show it (skin, or hair on the back of the head) and the irises' colours.

Colours are sRGB 0..255 (float while weighted, (S,S,3) uint8 tiles); material colours
(r,g,b,a) in [0,1].
"""

import numpy as np

from ..io.imageops import bilinear_sample


#: Rows of a level pushed at once (``_push``): its temporaries stay small.
BAND = 16


def pull_push(colour, weight, levels=None):
    """Fill (H,W,C) ``colour`` where (H,W) ``weight`` in [0,1] is low, by pull-push.

    Weights are pooled down a pyramid (clipped at 1) and colours pushed back up with
    bilinear upsampling: a smooth membrane that keeps the known texels.  Float32 (H,W,C).
    """
    planar = _pull_push(np.moveaxis(np.asarray(colour, np.float32), -1, 0), weight, levels)
    return np.moveaxis(planar, 0, -1)


def _pull_push(colour, weight, levels=None):
    """``pull_push`` of planar (C,H,W) colours, (C,H,W) float32 out."""
    c = colour * np.asarray(weight, np.float32)
    w = np.asarray(weight, np.float32)
    pyramid = [(c, w)]
    while min(c.shape[1:]) > 1 and (levels is None or len(pyramid) <= levels):
        h, wd = c.shape[1] // 2 * 2, c.shape[2] // 2 * 2
        c, w = _pooled(c, h, wd), _pooled(w, h, wd)
        scale = np.where(w > 1, 1 / np.maximum(w, 1e-12), 1.0)
        c *= scale
        w = np.minimum(w, 1.0)
        pyramid.append((c, w))
    c, w = pyramid[-1]
    filled = c / np.maximum(w, 1e-12)
    for c, w in reversed(pyramid[:-1]):
        filled = _push(filled, c, w)
    return filled


def _pooled(a, h, w):
    """The sums of 2x2 blocks over the last two axes of (..., h, w) ``a`` (h, w even), a
    new array."""
    out = np.add(a[..., 0:h:2, 0:w:2], a[..., 1:h:2, 0:w:2])
    out += a[..., 0:h:2, 1:w:2]
    out += a[..., 1:h:2, 1:w:2]
    return out


def _push(filled, c, w):
    """One level of the push: c + (1 - w) up(filled), c (C,H,W) and w (H,W) the level's
    pooled colour and weight, filled (C,h,w') the coarser level's result and up its
    bilinear doubling (``_doubled``) to (H,W) (2h or 2h + 1 rows, likewise the columns);
    ``BAND`` rows at a time."""
    H, W = w.shape
    padded = np.pad(filled, ((0, 0), (1, 1), (1, 1)), mode="edge")
    near, quarter = np.multiply(padded, 0.75), np.multiply(padded, 0.25)
    out = np.empty_like(c)
    for r0 in range(0, H, BAND):
        r1 = min(r0 + BAND, H)
        rows = _doubled(near, quarter, r0, r1, 1)                  # (C, r1 - r0, w' + 2)
        band = _doubled(np.multiply(rows, 0.75), np.multiply(rows, 0.25), 0, W, 2)
        band *= 1 - w[r0:r1]
        np.add(band, c[:, r0:r1], out=out[:, r0:r1])
    return out


def _doubled(near, quarter, k0, k1, ax):
    """Samples k0..k1-1 of the doubling along axis ``ax`` of an array padded by one
    repeated sample at each end on that axis, given as 0.75 and 0.25 of it (near,
    quarter): sample 2i is 0.75 of sample i plus 0.25 of sample i - 1, sample 2i + 1
    0.75 of it plus 0.25 of sample i + 1 (the edge its own neighbour), in that order;
    past the last odd sample (an odd length) the last one repeats."""
    m = near.shape[ax] - 2

    def at(index):
        return (slice(None),) * ax + (index,)
    shape = list(near.shape)
    shape[ax] = k1 - k0
    out = np.empty(shape, near.dtype)
    last = min(k1, 2 * m)
    e0, e1 = (k0 + 1) // 2, (last + 1) // 2              # even samples 2i, i in [e0, e1)
    o0, o1 = k0 // 2, last // 2                          # odd samples 2i + 1, i in [o0, o1)
    if e1 > e0:
        np.add(near[at(slice(e0 + 1, e1 + 1))], quarter[at(slice(e0, e1))],
               out=out[at(slice(2 * e0 - k0, 2 * e1 - k0, 2))])
    if o1 > o0:
        np.add(near[at(slice(o0 + 1, o1 + 1))], quarter[at(slice(o0 + 2, o1 + 2))],
               out=out[at(slice(2 * o0 + 1 - k0, 2 * o1 + 1 - k0, 2))])
    if k1 > 2 * m:
        np.add(near[at(slice(m, m + 1))], quarter[at(slice(m + 1, m + 2))],
               out=out[at(slice(2 * m - k0, 2 * m + 1 - k0))])
    return out


def _skin_tone(weight, colour, skin, config):
    """The face's skin tone (3,) float sRGB: the median colour of the face texels seen at
    least ``config.well_seen`` in the cheek and nose mask ``skin`` (n,); weight (n,) and
    weighted colour (3,n) as ``_blend`` gives them; ``config.fallback_skin`` if none is."""
    good = np.flatnonzero((weight > config.well_seen) & skin)
    if not len(good):
        return np.asarray(config.fallback_skin, np.float64)
    return np.median(np.take(colour, good, axis=1) / weight[good], axis=1)


def _skin_and_hair(surface, name, weight, skin, hair, config, seen=None):
    """What a skin tile's texels tend to where the photo does not show them: base, (3,) or
    (3,n) sRGB, and its prior weight (n,).  The skin tone (3,) everywhere at
    ``config.prior_weight``; on the ears (``_ear_area``) the skin tone in proportion to how
    little they are seen (1 - weight (n,)), so an ear seen edge-on or under hair is the
    face's own skin; where the tile lies in the hair (``surface.scalp``: the back of the
    head, ``core.texture.skin._scalp_share``, fading to the skin tone towards the neck; on
    the face tile its temples and the scalp above the brows, ``_face_scalp_share``) the hair
    colour ``hair`` (3,) (None: not seen) by that share.  On the face tile only as far as
    the photo shows hair near the texel (``_hair_nearby`` of ``seen``: the face's own weight
    (n,) from the photo and that of its hair, ``_Photo.hair_seen``; None or
    ``config.scalp_hair`` False: not at all), and there as firmly as the texel is not seen
    (prior 1 - weight, as on the ears): a temple whose hair ends where the photo stops
    seeing it goes on in the hair colour, not in the skin tone."""
    n = len(weight)
    base = np.asarray(skin, np.float32)
    prior = np.full(n, config.prior_weight, np.float32)
    if name == "M_Face":
        ear = surface.ear
        prior[ear] = np.maximum(prior[ear], 1.0 - weight[ear])
        if hair is None or seen is None or not config.scalp_hair:
            return base, prior
        region = surface.scalp > 0
        share = surface.scalp * _hair_nearby(surface.mask, seen[0] * region, seen[1], region)
        prior = np.maximum(prior, share * (1.0 - weight))
    elif name == "M_BackHead" and hair is not None:
        share = surface.scalp
    else:
        return base, prior
    hair = np.asarray(hair, np.float32)
    return base[:, None] + share * (hair - base)[:, None], prior


def _hair_nearby(mask, seen, hair, where, cell=8):
    """(n,) float32 in [0,1]: the share of hair among what the photo shows near each covered
    texel of a tile (``mask`` (S,S)) where ``where`` (n,) bool (0 elsewhere): seen (n,), how
    well each texel is seen (0 where it does not count), hair (n,) that weight where it
    shows hair; summed over cells of ``cell`` x ``cell`` texels, the hair's share pulled and
    pushed over the unseen cells (``pull_push``) and read back bilinearly."""
    S = mask.shape[0]
    k = max(-(-S // cell), 1)
    rows, cols = np.divmod(np.flatnonzero(mask), S)
    at = (rows // cell) * k + cols // cell
    sums = [np.bincount(at, weights=v, minlength=k * k).reshape(k, k) for v in (seen, hair)]
    share = _pull_push((sums[1] / np.maximum(sums[0], 1e-6)).astype(np.float32)[None],
                       np.minimum(sums[0], 1.0).astype(np.float32))[0]
    out = np.zeros(len(seen), np.float32)
    some = np.flatnonzero(where)
    out[some] = np.clip(bilinear_sample(share, (cols[some] + 0.5) / cell - 0.5,
                                        (rows[some] + 0.5) / cell - 0.5), 0.0, 1.0)
    return out


def _fill(mask, weight, colour, base, config, prior=None):
    """The (S,S,3) uint8 tile of a material's covered texels (``mask`` (S,S)), their weight
    (n,) and weighted colour (3,n), with the rest pulled and pushed towards ``base`` sRGB,
    (3,) or per covered texel (3,n): a prior of it everywhere (weight ``prior``, a number
    or (n,); None: ``config.prior_weight``; the uncovered texels take the mean base at that
    weight), so far from what the photo shows the fill converges to it instead of to
    whatever lies at the silhouette."""
    S = mask.shape[0]
    prior = config.prior_weight if prior is None else prior
    prior = np.broadcast_to(np.asarray(prior, np.float32), weight.shape)
    base = np.asarray(base, np.float32)
    full = np.empty((3, S * S), np.float32)
    mean = (base if base.ndim == 1 else base.mean(axis=1)) if weight.size else np.zeros(3)
    weights = np.full(S * S, config.prior_weight, np.float32)
    covered = np.flatnonzero(mask)                  # row-major, as mask orders the texels
    total = weight + prior
    for c in range(3):
        full[c] = mean[c]
        full[c][covered] = (colour[c] + prior * base[c]) / total
    weights[covered] = np.minimum(total, 1.0)
    filled = _pull_push(full.reshape(3, S, S), weights.reshape(S, S))
    out = np.empty((S, S, 3), np.uint8)
    for r0 in range(0, S, BAND):
        band = filled[:, r0:r0 + BAND]
        band += 0.5
        np.clip(band, 0, 255, out=band)
        out[r0:r0 + BAND] = np.moveaxis(band, 0, -1)
    return out


def _iris_colours(photo, head, model, lighting, config):
    """Material -> (r,g,b,1) in [0,1] for each iris the photo shows: the median colour of
    its well-seen vertices (at least ``config.iris_min_vertices``); head the ``_Head``
    (``core.texture.extraction``)."""
    tri = model.triangles
    tri_mat = model.face_material[model.triangle_face]
    colours = {}
    for iris in ("M_IrisLeft", "M_IrisRight"):
        verts = np.unique(tri[tri_mat == model.material_names.index(iris)])
        wv, cv = photo.seen(*head.vertices(verts), lighting)
        if (wv > 0.5).sum() >= config.iris_min_vertices:
            rgb = np.median(cv[:, wv > 0.5], axis=1) / 255.0
            colours[iris] = (*[float(x) for x in rgb], 1.0)
    return colours
