"""A small numpy rasteriser: z-buffer visibility, texture lookup and the preview picture.

Screen coordinates: x right, y down, pixel centres at integers; depth grows towards the
viewer (as ``core.model.camera.Pose.transform`` returns it).  Triangles are (T,3) vertex indices.
No OpenCV: this runs inside Blender too.
"""

from dataclasses import dataclass

import numpy as np

__all__ = ["Raster", "rasterize", "depth_buffer", "vertex_normals",
           "sample_texture", "shade", "visible_vertices", "render_lit"]

_CHUNK = 4_000_000          # candidate (triangle, pixel) pairs handled at once
_ROWS = 16_384              # triangle rows handled at once (depth_buffer)


@dataclass(frozen=True, eq=False)
class Raster:
    """triangle (H,W) int64, -1 where empty; bary (H,W,3) float32; depth (H,W) float32
    (-inf where empty)."""

    triangle: np.ndarray
    bary: np.ndarray
    depth: np.ndarray

    @property
    def mask(self):
        return self.triangle >= 0


def rasterize(screen, triangles, width, height, cull_backfaces=False):
    """Rasterise triangles with a z-buffer.

    screen (N,3): x px, y px, depth (larger is nearer); triangles (T,3) int.
    cull_backfaces: drop triangles wound clockwise on screen (y down), i.e. facing away
    when the mesh is wound counter-clockwise seen from outside.
    """
    best_tri = np.full(height * width, -1, np.int64)
    best_bary = np.zeros((height * width, 3), np.float32)
    depth = np.full(height * width, -np.inf)
    for t, pix, z, b0, b1, b2 in _fragments(screen, triangles, width, height, cull_backfaces):
        # Nearest fragment per pixel: keep the largest depth, then one fragment that has it.
        np.maximum.at(depth, pix, z)
        win = np.flatnonzero(z >= depth[pix])
        wp = pix[win]
        best_tri[wp] = t[win]
        best_bary[wp] = np.stack([b0[win], b1[win], b2[win]], 1)
    return Raster(best_tri.reshape(height, width), best_bary.reshape(height, width, 3),
                  depth.reshape(height, width).astype(np.float32))


def depth_buffer(screen, triangles, width, height):
    """(H,W) float32: the z-buffer of triangles alone, without the triangle and
    barycentric maps: the nearest depth at each pixel centre, -inf where empty.

    screen (N,3): x px, y px, depth (larger is nearer); triangles (T,3) int, either
    winding.  Drawn row by row: each triangle's pixels in a row are the run where its
    three barycentric weights are all >= -1e-9 (an interval, as each is affine along the
    row), and the depth is affine along it too, so only the pixels inside are visited.
    The values are ``rasterize(...).depth``'s up to rounding, except that a pixel centre
    exactly on an edge may fall to the other side of it."""
    screen = np.asarray(screen, np.float64)
    tri = np.asarray(triangles, np.int64)
    depth = np.full(height * width, -np.inf)
    p0, p1, p2 = screen[tri[:, 0]], screen[tri[:, 1]], screen[tri[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    area = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    ys = np.stack([p0[:, 1], p1[:, 1], p2[:, 1]], 1)
    xs = np.stack([p0[:, 0], p1[:, 0], p2[:, 0]], 1)
    y0 = np.maximum(np.ceil(ys.min(1)), 0)
    y1 = np.minimum(np.floor(ys.max(1)), height - 1)
    x0 = np.maximum(np.ceil(xs.min(1)), 0)
    x1 = np.minimum(np.floor(xs.max(1)), width - 1)
    keep = np.flatnonzero((np.abs(area) > 1e-12) & (y1 >= y0) & (x1 >= x0))
    if not len(keep):
        return depth.reshape(height, width).astype(np.float32)
    p0, e1, e2, area = p0[keep], e1[keep], e2[keep], area[keep]
    y0, y1, x0, x1 = y0[keep], y1[keep], x0[keep], x1[keep]
    z = np.stack([p0[:, 2], p0[:, 2] + e1[:, 2], p0[:, 2] + e2[:, 2]], 1)
    # Barycentric weight k at pixel (x, y): a[k] x + c[k] + d[k] y.
    inv = 1.0 / area
    a1, d1 = e2[:, 1] * inv, -e2[:, 0] * inv
    c1 = -(p0[:, 0] * a1 + p0[:, 1] * d1)
    a2, d2 = -e1[:, 1] * inv, e1[:, 0] * inv
    c2 = -(p0[:, 0] * a2 + p0[:, 1] * d2)
    a = np.stack([-(a1 + a2), a1, a2], 1)
    c = np.stack([1.0 - c1 - c2, c1, c2], 1)
    d = np.stack([-(d1 + d2), d1, d2], 1)
    za, zc, zd = (np.einsum("tk,tk->t", q, z) for q in (a, c, d))
    rows = (y1 - y0 + 1).astype(np.int64)
    ends = np.cumsum(rows)
    start = 0
    while start < len(keep):
        stop = max(int(np.searchsorted(ends, (ends[start - 1] if start else 0) + _ROWS,
                                       "right")), start + 1)
        n = rows[start:stop]
        t = np.repeat(np.arange(start, stop), n)
        y = y0[t] + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))
        lo, hi = x0[t].copy(), x1[t].copy()
        for k in range(3):
            ak = a[t, k]
            bound = (-1e-9 - c[t, k] - d[t, k] * y) / np.where(ak == 0, 1.0, ak)
            up = ak > 0
            np.maximum(lo, np.where(up, np.ceil(bound), lo), out=lo)
            np.minimum(hi, np.where(ak < 0, np.floor(bound), hi), out=hi)
            flat = ak == 0
            hi[flat & (c[t, k] + d[t, k] * y < -1e-9)] = -1.0
        count = np.maximum(hi - lo + 1, 0).astype(np.int64)
        r = np.repeat(np.arange(len(t)), count)
        x = lo[r] + (np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count))
        yr = y[r]
        tr = t[r]
        np.maximum.at(depth, (yr * width + x).astype(np.int64),
                      za[tr] * x + zc[tr] + zd[tr] * yr)
        start = stop
    return depth.reshape(height, width).astype(np.float32)


def _fragments(screen, triangles, width, height, cull_backfaces):
    """The triangles' fragments inside the picture, in chunks of at most about ``_CHUNK``
    candidate pixels: (triangle (m,), pixel y * width + x (m,), depth (m,), barycentric
    weights b0, b1, b2 (m,) each) per chunk."""
    screen = np.asarray(screen, np.float64)
    tri = np.asarray(triangles, np.int64)
    p0, p1, p2 = screen[tri[:, 0]], screen[tri[:, 1]], screen[tri[:, 2]]
    # Signed doubled area in a y-down frame; counter-clockwise in y-up is negative here.
    area = (p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1]) - (p2[:, 0] - p0[:, 0]) * (p1[:, 1] - p0[:, 1])
    keep = np.abs(area) > 1e-12
    if cull_backfaces:
        keep &= area < 0
    xs = np.stack([p0[:, 0], p1[:, 0], p2[:, 0]], 1)
    ys = np.stack([p0[:, 1], p1[:, 1], p2[:, 1]], 1)
    x0 = np.maximum(np.ceil(xs.min(1)), 0).astype(np.int64)
    x1 = np.minimum(np.floor(xs.max(1)), width - 1).astype(np.int64)
    y0 = np.maximum(np.ceil(ys.min(1)), 0).astype(np.int64)
    y1 = np.minimum(np.floor(ys.max(1)), height - 1).astype(np.int64)
    keep &= (x1 >= x0) & (y1 >= y0)
    ids = np.flatnonzero(keep)
    bw, bh = (x1 - x0 + 1)[ids], (y1 - y0 + 1)[ids]
    counts = bw * bh
    # Inverse edge matrices for barycentrics: w1, w2 from (p - p0).
    e1x, e1y = (p1 - p0)[:, 0], (p1 - p0)[:, 1]
    e2x, e2y = (p2 - p0)[:, 0], (p2 - p0)[:, 1]
    ends = np.cumsum(counts)
    start = 0
    while start < len(ids):
        stop = int(np.searchsorted(ends, (ends[start - 1] if start else 0) + _CHUNK, "right"))
        stop = max(stop, start + 1)
        sel = ids[start:stop]
        cnt = counts[start:stop]
        t = np.repeat(sel, cnt)
        local = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        w_ = np.repeat(bw[start:stop], cnt)
        px = x0[t] + local % w_
        py = y0[t] + local // w_
        dx, dy = px - p0[t, 0], py - p0[t, 1]
        inv = 1.0 / area[t]
        b1 = (dx * e2y[t] - dy * e2x[t]) * inv
        b2 = (e1x[t] * dy - e1y[t] * dx) * inv
        b0 = 1.0 - b1 - b2
        eps = -1e-9
        inside = (b0 >= eps) & (b1 >= eps) & (b2 >= eps)
        t, px, py, b0, b1, b2 = t[inside], px[inside], py[inside], b0[inside], b1[inside], b2[inside]
        z = b0 * p0[t, 2] + b1 * p1[t, 2] + b2 * p2[t, 2]
        yield t, py * width + px, z, b0, b1, b2
        start = stop


def vertex_normals(vertices, triangles):
    """(N,3) unit area-weighted vertex normals (outward for counter-clockwise triangles)."""
    v = np.asarray(vertices, np.float64)
    t = np.asarray(triangles, np.int64)
    fn = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, t[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def sample_texture(texture, uv):
    """Bilinear lookup of (H,W,3) texture at uv (...,2) in [0,1] (v up): float32 (...,3)."""
    from ..io.imageops import bilinear_sample
    h, w = texture.shape[:2]
    u = (uv[..., 0] % 1.0) * w - 0.5
    v = (1.0 - uv[..., 1] % 1.0) * h - 0.5
    return bilinear_sample(texture, u, v)


def shade(normals, light=(0.3, 0.4, 1.0), ambient=0.35):
    """Lambert + ambient intensity (...,) for view-space normals (...,3)."""
    light = np.asarray(light, np.float64)
    light = light / np.linalg.norm(light)
    return ambient + (1 - ambient) * np.clip(normals @ light, 0, 1)


# ---------------------------------------------------------------------------------------
# Rendering with light: the analysis-by-synthesis fit's image model (core.fitting.synthesis)
# ---------------------------------------------------------------------------------------

def visible_vertices(screen, triangles, width, height, vertex_ids=None, tolerance=0.3,
                     zoom=1.0):
    """(n,) bool: which vertices the z-buffer of ``triangles`` shows (not hidden behind
    another part of the mesh, inside the picture).

    screen (N,3): x px, y px, depth (larger is nearer; the depth in the units of
    ``tolerance``, cm for ``core.model.camera.Pose.transform``); vertex_ids (n,) the
    vertices asked about (None: all N); tolerance: how far behind the nearest surface at
    its pixel a vertex may lie and still count as seen; zoom: the z-buffer's resolution
    relative to the picture's (0.5: half as many pixels across, faster).
    """
    s = np.asarray(screen, np.float64)
    ids = np.arange(len(s)) if vertex_ids is None else np.asarray(vertex_ids, np.int64)
    zs = s.copy()
    zs[:, :2] = (zs[:, :2] + 0.5) * zoom - 0.5
    zw, zh = max(int(np.ceil(width * zoom)), 1), max(int(np.ceil(height * zoom)), 1)
    depth = depth_buffer(zs, triangles, zw, zh)
    p = zs[ids]
    inside = (p[:, 0] >= 0) & (p[:, 0] <= zw - 1) & (p[:, 1] >= 0) & (p[:, 1] <= zh - 1)
    x = np.clip(np.round(p[:, 0]).astype(np.int64), 0, zw - 1)
    y = np.clip(np.round(p[:, 1]).astype(np.int64), 0, zh - 1)
    return inside & (p[:, 2] >= depth[y, x] - tolerance)


def render_lit(screen, triangles, normals, albedo, lighting, width, height, background=0.0):
    """The picture of a mesh of Lambertian albedo under spherical-harmonics light.

    screen (N,3) x px, y px, depth (larger is nearer); triangles (T,3); normals (N,3)
    camera space (x right, y up, z towards the viewer), unit; albedo (N,3) linear RGB;
    lighting (9,3) second-order spherical-harmonics coefficients per channel
    (``core.texture.shading``).  Normals and albedo are interpolated across each triangle
    and the shading is evaluated per pixel, ``albedo * (B(n) @ lighting)``.  Returns
    (image (H,W,3) float64 linear RGB, ``background`` where nothing is drawn; Raster).
    """
    from .shading import shading
    raster = rasterize(screen, triangles, width, height)
    m = raster.mask
    tri = np.asarray(triangles, np.int64)[raster.triangle[m]]
    b = raster.bary[m].astype(np.float64)
    n = np.einsum("nk,nkd->nd", b, np.asarray(normals, np.float64)[tri])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    a = np.einsum("nk,nkd->nd", b, np.asarray(albedo, np.float64)[tri])
    out = np.empty((height, width, 3))
    out[:] = background
    out[m] = a * shading(n, lighting)
    return out, raster
