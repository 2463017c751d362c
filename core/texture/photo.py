"""The photo as the fitted head sees it, for the texture (``core.texture.extraction``):
``_Photo`` (the photo's channels, the head's z-buffer and the segmentation) says how well
the photo shows a point of the head and samples its colour there, with the estimated light
divided out; ``_photo`` builds it and ``_segmentation`` seeds the photo's segmentation
(``core.texture.segmentation``) from the z-buffer's silhouette and the face's points.

Images are (H,W,3) uint8 RGB, y down; points and normals model axes, cm; image px.
"""

from dataclasses import dataclass

import numpy as np

from .illumination import correct_colours
from .rendering import depth_buffer
from .segmentation import SKIN, BlankPhoto, segment_photo


#: Parts that hide what lies behind them in the photo (transparent helper meshes do not).
OCCLUDERS = ("M_Face", "M_BackHead", "M_Teeth", "M_GumsTongue", "M_ScleraLeft",
             "M_IrisLeft", "M_ScleraRight", "M_IrisRight")


def _put_rows(array, index, values):
    """``array[index] = values`` for an (n,k) ``array``, index (m,) int and values (m,k),
    one column at a time (the same values, cast as the assignment casts them; faster than
    numpy's row scatter)."""
    for k in range(array.shape[1]):
        array[:, k][index] = values[:, k]


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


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
    config: object                  # the TextureConfig (core.texture.extraction)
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
        s = pose.transform(np.take(points, front, axis=0))
        zx = np.clip(np.round((s[:, 0] + 0.5) * zoom - 0.5).astype(np.int64), 0, zw - 1)
        zy = np.clip(np.round((s[:, 1] + 0.5) * zoom - 0.5).astype(np.int64), 0, zh - 1)
        inside = (s[:, 0] >= 0) & (s[:, 0] <= w - 1) & (s[:, 1] >= 0) & (s[:, 1] <= h - 1)
        visible = inside & (s[:, 2] >= self.depth[zy, zx] - config.depth_tolerance)
        visible = np.flatnonzero(visible)
        some, s = front[visible], np.take(s, visible, axis=0)
        weight[some] = _smoothstep((cos[some] - config.min_cos)
                                   / (config.full_cos - config.min_cos))
        if self.segmentation is not None:
            weight[some] *= self.segmentation.keep_at(s[:, 0], s[:, 1])
            if skin_only is not None:
                only = skin_only[some]
                weight[some[only]] *= self.segmentation.labels_at(s[only, 0],
                                                                  s[only, 1]) == SKIN
        _put_rows(colour, some, self.sample(s[:, 0], s[:, 1]))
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
        i = (y0 * w + x0).astype(np.int64)           # numpy gathers fastest by int64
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
            some = np.flatnonzero(weight > 0)
            _put_rows(colour, some, correct_colours(
                np.take(colour, some, axis=0),
                np.take(normals, some, axis=0) @ self.pose.rotation.T, lighting,
                self.config.illumination))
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
    depth = depth_buffer(zs, tri[occ], zw, zh)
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
