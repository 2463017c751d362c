"""The photo as the fitted head sees it, for the texture (``core.texture.extraction``):
``_Photo`` (the photo's pixels, the head's z-buffer and the segmentation's keep map) says
how well the photo shows a point of the head and samples its colour there, with the
estimated light divided out; ``_photo`` builds it and ``_segmentation`` seeds the photo's
segmentation (``core.texture.segmentation``) from the z-buffer's silhouette and the face's
points.

Points are given as they project: screen (3,n) float32 rows x px, y px (image: y down,
pixel centres at integers) and depth cm (larger is nearer, ``core.model.camera.Pose``),
with unit normals (3,n) float32 in camera space (x right, y up, z towards the viewer).
Colours (3,n) float32 sRGB 0..255, a row per channel; the image (H,W,3) uint8 RGB.
"""

from dataclasses import dataclass

import numpy as np

from .illumination import correction_factors, trust, trusting
from .rendering import depth_buffer
from ..landmarks.points import POINTS
from .segmentation import HAIR, SKIN, BlankPhoto, segment_photo


#: Points handled at once by the per-texel stages: their temporaries stay in the caches
#: (and in memory already mapped) instead of a fresh array of every point per step.
CHUNK = 32768


def _spans(n):
    """Slices of at most ``CHUNK`` covering range(n)."""
    return [slice(a, min(a + CHUNK, n)) for a in range(0, n, CHUNK)]


#: The brows' and eyes' iBUG 68-point indices (``segment_photo``'s eyes: glasses frames).
EYES = tuple(range(17, 27)) + tuple(range(36, 48))

#: Parts that hide what lies behind them in the photo (transparent helper meshes do not).
OCCLUDERS = ("M_Face", "M_BackHead", "M_Teeth", "M_GumsTongue", "M_ScleraLeft",
             "M_IrisLeft", "M_ScleraRight", "M_IrisRight")


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


@dataclass(frozen=True, eq=False)
class _Photo:
    """The photo as the fitted head sees it: image (H,W,3) uint8; pixels (H*W,) uint32, each
    pixel's R, G, B and its keep byte (the segmentation's ``keep`` map at the pixel, 0..255;
    255 everywhere without a segmentation) packed in memory order, so one gather reads all
    four; the fit's pose; depth (h*w,) float32, the z-buffer of the head's occluding parts
    (``OCCLUDERS``) at ``zoom`` times the photo's resolution, (h, w) = ``depth_shape``
    (-inf where empty); segmentation: the photo's ``Segmentation`` (None: every pixel
    counts)."""

    image: np.ndarray
    pixels: np.ndarray
    pose: object
    depth: np.ndarray
    depth_shape: tuple
    zoom: float
    config: object                  # the TextureConfig (core.texture.extraction)
    segmentation: object = None

    def seen(self, screen, normals, lighting=None, skin_only=None):
        """Weight (n,) float32 in [0,1] that the photo shows each point (screen (3,n), unit
        camera-space normals (3,n), as the module says), and its colour (3,n) float32 sRGB
        0..255 there (with ``lighting``'s shading divided out when given; 0 where the weight
        is 0).  A point counts when it faces the camera more than ``config.min_cos``, lies
        inside the photo and no nearer than ``config.depth_tolerance`` behind the z-buffer;
        its weight rises smoothly to 1 at ``config.full_cos`` and is multiplied by the
        segmentation's ``keep`` there (0 on background, clothing, occluders), where
        ``skin_only`` (n,) bool, by whether the photo shows skin there (hair over an
        ear), and, with ``lighting``, by how far its shading lets its colour be trusted
        (``core.texture.illumination.trust``)."""
        n = screen.shape[1]
        weight = np.zeros(n, np.float32)
        colour = np.zeros((3, n), np.float32)
        for part in _spans(n):
            self._seen(screen[:, part], normals[:, part], lighting,
                       None if skin_only is None else skin_only[part], weight[part],
                       colour[:, part])
        return weight, colour

    def _seen(self, screen, normals, lighting, skin_only, weight, colour):
        """``seen`` for one chunk, into weight (n,) and colour (3,n) (zeros)."""
        config, zoom = self.config, self.zoom
        h, w = self.image.shape[:2]
        zh, zw = self.depth_shape
        x, y, z = screen
        cos = normals[2]
        ok = (cos > config.min_cos) & (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
        if zoom == 1.0:
            zx, zy = np.rint(x), np.rint(y)
        else:
            zx, zy = np.rint((x + 0.5) * zoom - 0.5), np.rint((y + 0.5) * zoom - 0.5)
        np.clip(zx, 0, zw - 1, out=zx)
        np.clip(zy, 0, zh - 1, out=zy)
        at = zy.astype(np.int64)
        at *= zw
        at += zx.astype(np.int64)
        ok &= z >= np.take(self.depth, at) - np.float32(config.depth_tolerance)
        some = np.flatnonzero(ok)
        xs, ys = np.take(x, some), np.take(y, some)
        rgbk = self.sample(xs, ys)
        seen = _smoothstep((np.take(cos, some) - np.float32(config.min_cos))
                           / np.float32(config.full_cos - config.min_cos))
        if self.segmentation is not None:
            seen *= rgbk[3]
            seen /= np.float32(255)
            if skin_only is not None:
                only = np.flatnonzero(np.take(skin_only, some))
                if len(only):
                    seen[only] *= self.segmentation.labels_at(xs[only], ys[only]) == SKIN
        values = rgbk[:3]
        if lighting is not None:
            seen_normals = np.take(normals, some, axis=1)
            if trusting(lighting, config.illumination):
                seen *= self._trust(xs, ys, seen_normals, lighting)
            values *= correction_factors(lighting, seen_normals, config.illumination)
            np.clip(values, 0, 255, out=values)
        weight[some] = seen
        for c in range(3):
            colour[c][some] = values[c]

    def trust(self, screen, normals, lighting, weight):
        """``weight`` (n,) float32 of points at screen (3,n), camera-space normals (3,n),
        times how far their colour can be trusted with ``lighting``'s shading divided out
        (``core.texture.illumination.trust``), in place, where the weight is > 0 (nothing
        to do unless ``illumination.trusting``)."""
        if not trusting(lighting, self.config.illumination):
            return weight
        some = np.flatnonzero(weight > 0)
        if len(some):
            weight[some] *= self._trust(np.take(screen[0], some), np.take(screen[1], some),
                                        np.take(normals, some, axis=1), lighting)
        return weight

    def _trust(self, x, y, normals, lighting):
        """(n,) float32: ``trust`` of points at pixels x, y (n,) with normals (3,n), on the
        photo's skin only (the segmentation's label; everywhere without one): dark hair or
        a brow in shadow is as dark as it looks, and its mirror point may not show it."""
        t = trust(lighting, normals, self.config.illumination)
        if self.segmentation is not None and (t < 1).any():
            low = np.flatnonzero(t < 1)
            t[low[self.segmentation.labels_at(x[low], y[low]) != SKIN]] = 1
        return t

    def hair_seen(self, screen, weight, where):
        """(n,) float32: ``weight`` (n,), how well the photo shows each point (``seen``), where
        ``where`` (n,) bool and the segmentation labels the photo's pixel at the point (screen
        (3,n)) hair; 0 elsewhere, and everywhere without a segmentation."""
        out = np.zeros(len(weight), np.float32)
        if self.segmentation is None:
            return out
        some = np.flatnonzero(where & (weight > 0))
        labels = self.segmentation.labels_at(np.take(screen[0], some), np.take(screen[1], some))
        out[some] = np.take(weight, some) * (labels == HAIR)
        return out

    def sample(self, x, y):
        """(4,n) float32: the photo's R, G, B and keep byte bilinearly at pixel coordinates
        x, y (n,) float32 inside it (pixel centres at integers)."""
        h, w = self.image.shape[:2]
        x0 = np.minimum(x.astype(np.int32), max(w - 2, 0))
        y0 = np.minimum(y.astype(np.int32), max(h - 2, 0))
        fx, fy = x - x0.astype(np.float32), y - y0.astype(np.float32)
        i = y0.astype(np.int64)
        i *= w
        i += x0
        dx, dy = (1 if w > 1 else 0), (w if h > 1 else 0)
        corners = [np.take(self.pixels, i + k).view(np.uint8).reshape(-1, 4)
                   for k in (0, dx, dy, dy + dx)]
        out = np.empty((4, len(x)), np.float32)
        for c in range(4):
            a, top = (q[:, c].astype(np.float32) for q in corners[:2])
            top -= a
            top *= fx
            top += a
            a, bottom = (q[:, c].astype(np.float32) for q in corners[2:])
            bottom -= a
            bottom *= fx
            bottom += a
            bottom -= top
            bottom *= fy
            np.add(bottom, top, out=out[c])
        return out

    def corrected(self, colour, normals, lighting):
        """``colour`` (3,n) seen at camera-space normals (3,n), with ``lighting``'s shading
        divided out, in place (colours of 0, the unseen points', stay 0); unchanged when
        lighting is None."""
        if lighting is not None:
            for part in _spans(colour.shape[1]):
                c = colour[:, part]
                c *= correction_factors(lighting, normals[:, part], self.config.illumination)
                np.clip(c, 0, 255, out=c)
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
    segmentation = _segmentation(image, depth, vertices, pose, model, config, points)
    packed = np.empty((h, w, 4), np.uint8)
    packed[..., :3] = image
    packed[..., 3] = 255 if segmentation is None else segmentation.keep_image()
    return _Photo(image, packed.reshape(-1).view(np.uint32), pose, depth.reshape(-1),
                  (zh, zw), float(zoom), config, segmentation)


def _segmentation(image, depth, vertices, pose, model, config, points):
    """The photo's ``Segmentation`` (``core.texture.segmentation.segment_photo``): the head's
    silhouette from the z-buffer ``depth`` (h,w); the certain face the convex hull of
    ``points`` (k,2) px (or, when None, of the fitted head's 51 inner landmarks) and of the
    fitted head's jaw-line landmarks pulled in by ``jaw_inset``; the head's up from the
    pose; the brows and eyes (glasses frames) those of ``points`` (the 51 of
    ``core.landmarks.points.POINTS``) or the fitted head's.  None when segmentation is off
    or the photo is blank."""
    if not config.segmentation.enabled:
        return None
    inner = (pose.project(vertices[model.landmarks68[17:68]]) if points is None
             else np.asarray(points, np.float64))
    centre = inner.mean(axis=0)
    jaw = pose.project(vertices[model.landmarks68[:17]])
    face = np.concatenate([inner, centre + (1.0 - config.segmentation.jaw_inset)
                           * (jaw - centre)])
    up = (pose.rotation[0, 1], -pose.rotation[1, 1])
    eyes = (inner[[POINTS.index(i) for i in EYES]] if points is not None
            and len(inner) == len(POINTS)
            else pose.project(vertices[model.landmarks68[list(EYES)]]))
    try:
        return segment_photo(image, np.isfinite(depth), face, config.segmentation, up, eyes)
    except BlankPhoto:
        return None
