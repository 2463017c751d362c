"""The seam between the face tile and the back of the head's tile (``core.texture.extraction``):
the face tile's finished colour carried across it, fading into the back's fill over
``TextureConfig.seam_fade_cm`` of the mean head, so the two tiles meet without a hard edge;
and the share of a texel's own colour against its mirror point's where both are seen
(``own_share``: the seam down a turned face, ``TextureConfig.seam_power``).
Model cm, texture (S,S,3) uint8 with v up."""

import numpy as np

__all__ = ["tile_seam", "across_seam", "own_share"]


def tile_seam(model, fade_cm):
    """The seam between the face tile and the back of the head's (``across_seam``): its
    vertices (k,) int64, their face-tile UVs (k,2), and per back-of-the-head vertex (m,)
    int64 within ``fade_cm`` of the seam on the mean head its nearest seam vertex (m,) int64
    (into the k) and its distance (m,) cm; cached on the model."""
    key = ("texture_seam", fade_cm)
    if key not in model.cache:
        names, tri = model.material_names, model.triangles
        tri_mat = model.face_material[model.triangle_face]
        on_face = tri_mat == names.index("M_Face")
        back = np.unique(tri[tri_mat == names.index("M_BackHead")])
        corner_vertex = tri[on_face].ravel()
        seam = np.intersect1d(np.unique(corner_vertex), back)
        first = np.unique(corner_vertex, return_index=True)
        seam_uv = model.uv[model.triangle_uvs[on_face].ravel()[
            first[1][np.searchsorted(first[0], seam)]]]
        d2 = ((model.mean[back, None, :] - model.mean[None, seam, :]) ** 2).sum(-1)
        nearest = d2.argmin(axis=1)
        distance = np.sqrt(d2[np.arange(len(back)), nearest])
        near = distance < fade_cm
        model.cache[key] = (seam, seam_uv, back[near], nearest[near], distance[near])
    return model.cache[key]


def across_seam(model, face_texture, surface, weight, base, prior, config):
    """The back of the head's fill base (3,n) and prior weight (n,) with the face tile's
    colour carried across the seam between the two tiles: a back-of-the-head vertex within
    ``config.seam_fade_cm`` of the seam (on the mean head) takes its nearest seam vertex's
    colour in the finished face tile ``face_texture`` (S,S,3) uint8 (the photo's where it
    sees the seam, else the face tile's fill) at a weight a of one minus a smoothstep of its
    distance over ``seam_fade_cm``; texels interpolate their triangle's corners.  a sets the
    base to (1 - a) base + a face colour and the prior to at least a (1 - weight) (weight
    (n,) the texels' own from the photo, which keeps what the photo sees there), so the
    face tile's colour does not end at the seam in a hard edge but fades into the back's
    fill (the hair colour, the skin tone towards the neck) over a few cm."""
    seam, seam_uv, near, nearest, distance = tile_seam(model, config.seam_fade_cm)
    if not len(near):
        return base, prior
    S = face_texture.shape[0]
    j = np.clip(np.floor(seam_uv[:, 0] % 1.0 * S), 0, S - 1).astype(np.int64)
    i = np.clip(np.floor((1.0 - seam_uv[:, 1]) * S), 0, S - 1).astype(np.int64)
    seam_colour = face_texture[i, j].astype(np.float32)                  # (k,3)
    x = np.clip(distance / config.seam_fade_cm, 0.0, 1.0)
    a_v = np.zeros(len(model.mean), np.float32)
    a_v[near] = 1.0 - x * x * (3 - 2 * x)
    c_v = np.zeros((3, len(model.mean)), np.float32)
    c_v[:, near] = (a_v[near, None] * seam_colour[nearest]).T
    a = np.zeros(len(weight), np.float32)
    ac = np.zeros((3, len(weight)), np.float32)
    for k in range(3):
        corner, bary = surface.corners[k], surface.bary[k]
        a += bary * np.take(a_v, corner)
        for c in range(3):
            ac[c] += bary * np.take(c_v[c], corner)
    base = np.asarray(base, np.float32).reshape(3, -1) * (1.0 - a) + ac
    prior = np.maximum(prior, a * (1.0 - weight))
    return base, prior


def own_share(weight, mirror_weight, power):
    """The share (n,) of a texel's own colour where it and its mirror point are both seen
    (weights (n,) in (0, 1]): w^p / (w^p + ((1 - w) w_mirror)^p) (the texture's blend,
    ``core.texture.extraction``)."""
    a = np.power(weight, power)
    b = np.power((1 - weight) * mirror_weight, power)
    return a / np.maximum(a + b, 1e-12)
