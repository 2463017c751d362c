"""The preview picture: the fitted mesh over the photo, beside a three-quarter view of the
textured head; when the analysis-by-synthesis fit ran, a second row: the fitted head
rendered with the fitted light and albedo over the photo, and the colour residual.
Rendered by the core's own rasteriser (no Blender needed)."""

import numpy as np

from ..model.camera import Pose, rotation_from_euler
from .imageops import bilinear_sample
from ..model.morphable_model import triangulate
from ..texture.rendering import rasterize, render_lit, sample_texture, shade, vertex_normals
from ..texture.segmentation import CLASS_COLOURS
from ..texture.shading import linear_to_srgb

__all__ = ["render_view", "render_overlay", "render_synthesis", "render_preview",
           "render_segmentation", "with_segmentation"]

#: Helper meshes that are transparent in the model (not drawn).
HIDDEN = ("M_LacrimalFluid", "M_EyeBlend", "M_EyeOcclusion", "M_EyeLashes")
BACKGROUND = np.array([58, 60, 66], np.float32)


def _geometry(result):
    tri = triangulate(result.face_corners, result.face_sizes)
    tuv = triangulate(result.face_corner_uv, result.face_sizes)
    quads = np.flatnonzero(result.face_sizes == 4)
    tri_face = np.concatenate([np.arange(len(result.face_sizes)), quads])
    tri_mat = result.face_material[tri_face]
    hidden = [result.material_names.index(n) for n in HIDDEN if n in result.material_names]
    keep = ~np.isin(tri_mat, hidden)
    return tri[keep], tuv[keep], tri_mat[keep]


def _posed_cm(result):
    """(N,3) float64 cm: the head as the photo shows it (``Reconstruction.posed_vertices``)."""
    return result.posed_vertices().astype(np.float64) * 100.0


def _shade_pixels(result, verts, raster, tri, tuv, tri_mat, rotation, textured=True):
    """(H,W,3) float colour of the covered pixels of a raster of the result's mesh, whose
    vertices are ``verts`` (N,3) cm."""
    normals = vertex_normals(verts, tri) @ rotation.T
    m = raster.mask
    out = np.zeros(raster.triangle.shape + (3,), np.float32)
    t = raster.triangle[m]
    b = raster.bary[m]
    n = np.einsum("nk,nkd->nd", b, normals[tri[t]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
    light = shade(n)[:, None]
    colour = np.full((len(t), 3), 200.0, np.float32)
    if textured:
        mats = tri_mat[t]
        uv = np.einsum("nk,nkd->nd", b, result.uv[tuv[t]])
        for k, name in enumerate(result.material_names):
            sel = mats == k
            if not sel.any():
                continue
            if name in result.textures:
                colour[sel] = sample_texture(result.textures[name].astype(np.float32), uv[sel])
            elif name in result.material_colors:
                colour[sel] = np.asarray(result.material_colors[name][:3], np.float32) * 255
    out[m] = colour * light
    return out


def render_view(result, size=512, yaw=35.0, pitch=-5.0, textured=True):
    """(size,size,3) uint8: the head from a turned camera (degrees; yaw > 0 shows the
    subject's right cheek), framed on the head."""
    verts = _posed_cm(result)
    R = rotation_from_euler(pitch, yaw, 0.0)
    extent = 30.0                                  # cm shown across the picture
    scale = size / extent
    centre = verts.mean(0)
    rc = R @ centre
    pose = Pose(R, scale, np.array([size / 2 - scale * rc[0], size / 2 + scale * rc[1]]))
    tri, tuv, tri_mat = _geometry(result)
    raster = rasterize(pose.transform(verts), tri, size, size)
    colour = _shade_pixels(result, verts, raster, tri, tuv, tri_mat, R, textured)
    out = np.where(raster.mask[..., None], colour, BACKGROUND)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def _disc(canvas, centre, radius, colour):
    h, w = canvas.shape[:2]
    x0, y0 = int(centre[0] - radius - 1), int(centre[1] - radius - 1)
    ys, xs = np.mgrid[max(y0, 0):min(y0 + 2 * radius + 3, h), max(x0, 0):min(x0 + 2 * radius + 3, w)]
    m = (xs - centre[0]) ** 2 + (ys - centre[1]) ** 2 <= radius ** 2
    canvas[ys[m], xs[m]] = colour


def _face_window(result, image, size):
    """The photo around the face (size,size,3) float32, the fit's camera into that window,
    its origin (2,) px in the photo and its zoom (window px per photo px)."""
    pose = result.pose
    pts = np.array(list(result.landmarks.values()))
    lo, hi = pts.min(0), pts.max(0)
    side = max(hi - lo) * 3.2
    centre = (lo + hi) / 2
    origin = centre - side / 2
    zoom = size / side
    grid = origin[None] + np.arange(size)[:, None] / zoom
    X, Y = np.meshgrid(grid[:, 0], grid[:, 1])
    photo = bilinear_sample(image, X, Y)
    view = Pose(pose.rotation, pose.scale * zoom, (pose.translation - origin) * zoom)
    return photo, view, origin, zoom


def render_overlay(result, image, size=512, alpha=0.55):
    """(size,size,3) uint8: the photo around the face with the fitted mesh shaded over it
    (half transparent), the given landmarks in green and the fitted ones in red (the other
    points the shape was fitted to, when there are, as smaller dots)."""
    verts = _posed_cm(result)
    pose = result.pose
    photo, view, origin, zoom = _face_window(result, image, size)
    tri, tuv, tri_mat = _geometry(result)
    face = [result.material_names.index(n) for n in ("M_Face",)]
    sel = np.isin(tri_mat, face)
    raster = rasterize(view.transform(verts), tri[sel], size, size)
    colour = _shade_pixels(result, verts, raster, tri[sel], tuv[sel], tri_mat[sel],
                           pose.rotation, textured=False)
    out = photo.copy()
    m = raster.mask
    out[m] = (1 - alpha) * photo[m] + alpha * colour[m] * np.array([0.75, 0.85, 1.0])
    out = np.clip(out + 0.5, 0, 255).astype(np.uint8)
    r = max(2, size // 160)
    for points, ids in ((result.fit_points, result.fit_vertices),
                        (result.fit_outline, result.fit_outline_vertices)):
        if points is None:
            continue
        fitted = view.project(verts[np.asarray(ids)])
        for p, q in zip(points, fitted):
            _disc(out, (np.asarray(p) - origin) * zoom, max(r - 1, 1), (40, 230, 60))
            _disc(out, q, 1, (240, 40, 40))
    for name, p in result.landmarks.items():
        _disc(out, (np.asarray(p) - origin) * zoom, r + 1, (40, 230, 60))
        v = result.landmark_vertices[name]
        _disc(out, view.project(verts[v][None])[0], r - 1 if r > 2 else 1, (240, 40, 40))
    return out


def render_synthesis(result, image, size=512, scale=60.0):
    """((size,size,3), (size,size,3)) uint8: the head of the analysis-by-synthesis fit
    (``result.synthesis``) rendered with its light and albedo (``core.texture.rendering.
    render_lit``) over the photo around the face; and the residual there, |photo - render|
    per pixel (sRGB levels, the channels' Euclidean norm; black 0, red ``scale``/2, yellow
    ``scale`` and more) over the photo in grey, on the face's skin (``M_Face``)."""
    fit = result.synthesis
    photo, view, _, _ = _face_window(result, image, size)
    verts = _posed_cm(result)
    tri, _, tri_mat = _geometry(result)
    drawn = [result.material_names.index(n) for n in ("M_Face", "M_BackHead")
             if n in result.material_names]
    sel = np.isin(tri_mat, drawn)
    normals = vertex_normals(verts, tri[sel]) @ view.rotation.T
    linear, raster = render_lit(view.transform(verts), tri[sel], normals, fit.albedo,
                                fit.lighting, size, size)
    render = (linear_to_srgb(linear) * 255.0).astype(np.float32)
    m = raster.mask
    over = photo.copy()
    over[m] = render[m]
    face = m & np.isin(tri_mat[sel][np.maximum(raster.triangle, 0)],
                       [result.material_names.index("M_Face")])
    err = np.linalg.norm(photo - render, axis=-1)
    grey = photo.mean(-1, keepdims=True) * 0.5 * np.ones(3, np.float32)
    heat = np.stack([np.clip(err / (scale / 2), 0, 1), np.clip(err / scale * 2 - 1, 0, 1),
                     np.zeros_like(err)], -1) * 255.0
    residual = np.where(face[..., None], heat, grey)
    return (np.clip(over + 0.5, 0, 255).astype(np.uint8),
            np.clip(residual + 0.5, 0, 255).astype(np.uint8))


def render_preview(result, image, size=512):
    """(size, 2*size, 3) uint8: :func:`render_overlay` beside :func:`render_view`; with an
    analysis-by-synthesis fit (``result.synthesis``) (2*size, 2*size, 3): below them
    :func:`render_synthesis`'s render over the photo and its residual."""
    top = np.concatenate([render_overlay(result, image, size), render_view(result, size)], 1)
    fit = getattr(result, "synthesis", None)
    if fit is None or fit.albedo is None:
        return top
    return np.concatenate([top, np.concatenate(render_synthesis(result, image, size), 1)], 0)


def render_segmentation(result, image, height=None):
    """(h,w,3) uint8: the photo's segmentation around the head in its class colours
    (``core.texture.segmentation.CLASS_COLOURS``: background dark grey, skin pink, hair
    brown, clothing blue, occluder magenta), half over the photo, at its working resolution
    or scaled to ``height`` px; None when the result has none (``result.segmentation``:
    the one the texture was taken with; None when segmentation was off or the photo blank).
    image: the photo (H,W,3) uint8 the result was made from."""
    seg = getattr(result, "segmentation", None)
    if seg is None:
        return None
    image = np.asarray(image)
    h, w = image.shape[:2]
    x0, y0 = (int(v) for v in seg.origin)
    lh, lw = seg.labels.shape
    ys = np.clip((np.arange(lh) + 0.5) / seg.scale - 0.5 + y0, 0, h - 1)
    xs = np.clip((np.arange(lw) + 0.5) / seg.scale - 0.5 + x0, 0, w - 1)
    X, Y = np.meshgrid(xs, ys)
    photo = bilinear_sample(image, X, Y)
    panel = 0.65 * CLASS_COLOURS[seg.labels].astype(np.float32) + 0.35 * photo
    if height is not None and height != lh:
        rows = np.minimum((np.arange(height) * lh / height).astype(np.int64), lh - 1)
        width = max(int(round(lw * height / lh)), 1)
        cols = np.minimum((np.arange(width) * lw / width).astype(np.int64), lw - 1)
        panel = panel[rows][:, cols]
    return np.clip(panel + 0.5, 0, 255).astype(np.uint8)


def with_segmentation(picture, panel, size=512):
    """``picture`` (the preview, (H,W,3) uint8) with the segmentation ``panel`` (h,w,3) set
    into the bottom-left corner of its first ``size`` x ``size`` tile, framed in white;
    the picture unchanged when panel is None."""
    if panel is None:
        return picture
    out = picture.copy()
    h, w = panel.shape[:2]
    h, w = min(h, size - 8), min(w, size - 8)
    top = size - h - 4
    out[top - 2:top + h + 2, 2:w + 6] = 255
    out[top:top + h, 4:4 + w] = panel[:h, :w]
    return out
