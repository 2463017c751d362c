"""Synthetic photos of model faces with known shape, pose and light, for round trips
(STYLE.md, habit 11) and ``bench/synthesis.py``.

A face is drawn from the ICT identity space (c ~ N(0, 1)), a few of the observable ARKit
shapes, an albedo (the colour model's mean plus its modes when one is installed; else the
stand-in's skin tone with darker brows, redder lips and a smooth random blotching), a yaw
up to ``max_yaw`` and small pitch and roll, and a light (ambient plus a directed part of
random direction and a mild second order, per channel, coloured), rendered with
``core.texture.rendering.render_lit`` at (width, height), sRGB with Gaussian noise, 8 bit;
with ``occlusion`` the head's occlusion of its own light too (``core.model.occlusion``,
computed on the drawn face's own shape: each vertex's transfer deficit times the light,
interpolated over the triangles and added), as a camera sees it (off by default: the
faces drawn before it stay the same for a seed).
Its 68 points are the model's landmark vertices projected (the outline's where the
occluding contour is, ``core.fitting.outline``), with Gaussian noise.
"""

from dataclasses import dataclass

import numpy as np

from ..model.camera import Pose, rotation_from_euler
from ..texture.rendering import render_lit, vertex_normals
from ..texture.shading import linear_to_srgb
from .map_fit import OBSERVABLE_EXPRESSIONS
from .outline import outline_vertices

__all__ = ["SyntheticFace", "synthetic_face", "synthetic_geometry", "similarity_error_mm"]

#: Regions drawn (the skin and the eyeballs behind the lids).
_DRAWN = ("face", "head_and_neck", "eyeball_left", "eyeball_right")


@dataclass(frozen=True, eq=False)
class SyntheticFace:
    """image (H,W,3) uint8; points68 (68,2) px (noisy); identity (K,); expression (E,);
    pose; lighting (9,3); albedo (N,3) linear; vertices (N,3) cm, the true shape; colour
    (k,) the colour model's coefficients (empty for the stand-in's albedo)."""

    image: np.ndarray
    points68: np.ndarray
    identity: np.ndarray
    expression: np.ndarray
    pose: Pose
    lighting: np.ndarray
    albedo: np.ndarray
    vertices: np.ndarray
    colour: np.ndarray = None


def _albedo(model, colour, rng):
    n = model.n_vertices
    if colour.n_modes:
        b = rng.normal(0, 1, colour.n_modes)
        return colour.head_albedo(n, b), b
    a = colour.head_albedo(n)
    X = model.mean.astype(np.float64)
    # Smooth blotching: a few random low-frequency waves over the head, +-8%.
    k = rng.normal(0, 0.35, (4, 3))
    phase = rng.uniform(0, 2 * np.pi, 4)
    blotch = 1 + 0.08 * np.sin(X @ k.T + phase).mean(1)
    a *= blotch[:, None] * rng.uniform(0.8, 1.2, 3)
    def near(marks, radius):
        d = np.min([np.linalg.norm(X - X[model.landmarks68[j]], axis=1) for j in marks], 0)
        return np.clip(1 - d / radius, 0, 1)[:, None]
    brows = near(range(17, 27), 0.7)
    lips = near(range(48, 60), 0.5)
    a = a * (1 - 0.7 * brows) + lips * (np.array([0.45, 0.12, 0.1]) - a) * 0.6
    return a, np.zeros(0)


def synthetic_geometry(model, rng, width=640, height=480, max_yaw=30.0,
                       expressions=OBSERVABLE_EXPRESSIONS, face_height=0.45):
    """The face's geometry, the first draws ``synthetic_face`` makes with ``rng``: (c (K,)
    identity, e (E,) expression weights, X (N,3) cm the shape, the ``Pose``): three of
    ``expressions`` at uniform [0, 0.5], pitch / yaw / roll uniform in +-10 / +-max_yaw /
    +-8 degrees, the mean face's 12 cm at ``face_height`` of the picture's height, centred
    with a shift of 3% of its width (s.d.)."""
    c = rng.normal(0, 1, model.n_identity)
    names = list(model.expression_names)
    e = np.zeros(len(names))
    for name in rng.choice(list(expressions), 3, replace=False):
        e[names.index(name)] = rng.uniform(0.0, 0.5)
    X = model.shape(c, e).astype(np.float64)
    R = rotation_from_euler(rng.uniform(-10, 10), rng.uniform(-max_yaw, max_yaw),
                            rng.uniform(-8, 8))
    scale = face_height * height / 12.0
    rc = R @ X[model.landmarks68[[27, 30, 33, 8]]].mean(0)
    t = np.array([width / 2 - scale * rc[0], height / 2 + scale * rc[1]])
    t += rng.normal(0, 0.03 * width, 2)
    return c, e, X, Pose(R, scale, t)


def synthetic_face(model, colour, rng, width=640, height=480, max_yaw=30.0, noise=2.0,
                   point_noise=1.5, expressions=OBSERVABLE_EXPRESSIONS, face_height=0.45,
                   occlusion=False):
    """A ``SyntheticFace`` drawn with ``rng`` (numpy Generator).  noise: the picture's
    Gaussian noise, sRGB levels of 255; point_noise: the points', px; face_height: the
    mean face's height (chin to brows, 12 cm) as a share of the picture's height;
    occlusion: render the head's occlusion of its light (the module docstring; draws
    nothing more from rng, so the same face as without)."""
    c, e, X, pose = synthetic_geometry(model, rng, width, height, max_yaw, expressions,
                                       face_height)
    R = pose.rotation
    albedo, b = _albedo(model, colour, rng)
    eyes = np.r_[model.region_vertices("eyeball_left"), model.region_vertices("eyeball_right")]
    albedo[eyes] = [0.55, 0.5, 0.48]
    # Light: ambient gains, a directed part from the front hemisphere, a mild second order.
    gains = rng.uniform(0.75, 1.1) * rng.uniform(0.9, 1.1, 3)
    d = rng.normal(0, 1, 3)
    d[2] = abs(d[2]) + 0.5
    d /= np.linalg.norm(d)
    L = np.zeros((9, 3))
    L[0] = gains
    L[1:4] = np.outer(d, gains * rng.uniform(0.25, 0.55))
    L[4:] = rng.normal(0, 0.04, (5, 3)) * gains
    keep = np.zeros(model.n_vertices, bool)
    for name in _DRAWN:
        keep[model.region_vertices(name)] = True
    tri = model.triangles[keep[model.triangles].all(1)]
    normals = vertex_normals(X, tri) @ R.T
    linear, raster = render_lit(pose.transform(X), tri, normals, albedo, L, width, height,
                                background=0.0)
    if occlusion:
        from ..model.occlusion import head_occlusion
        from ..texture.shading import sh_rotation
        deficit = head_occlusion(model, X, directions=128).deficit.astype(np.float64)
        extra = albedo * (deficit @ sh_rotation(R).T @ L)                 # (N,3)
        m = raster.mask
        corners = tri[raster.triangle[m]]
        linear[m] += np.einsum("nk,nkc->nc", raster.bary[m].astype(np.float64), extra[corners])
    background = np.linspace(0.1, 0.3, width)[None, :, None] * rng.uniform(0.5, 1.0, 3)
    linear = np.where(raster.mask[..., None], linear, background)
    srgb = linear_to_srgb(linear) * 255 + rng.normal(0, noise, linear.shape)
    image = np.clip(srgb + 0.5, 0, 255).astype(np.uint8)
    marks = model.landmarks68.copy()
    model_normals = vertex_normals(X, model.triangles)
    fixed = pose.project(X[marks[:17]])
    marks[:17] = outline_vertices(fixed, X, model_normals, pose, model)
    points = pose.project(X[marks]) + rng.normal(0, point_noise, (68, 2))
    return SyntheticFace(image, points, c, e, pose, L, albedo, X, b)


def similarity_error_mm(vertices, truth, ids):
    """(n,) mm: distances between vertices (N,3) cm and truth (N,3) cm at ids after the
    similarity (Umeyama) that best aligns the one to the other there."""
    a = np.asarray(vertices, np.float64)[ids]
    b = np.asarray(truth, np.float64)[ids]
    ma, mb = a.mean(0), b.mean(0)
    u, sv, vh = np.linalg.svd((b - mb).T @ (a - ma))
    d = np.sign(np.linalg.det(u @ vh))
    S = np.diag([1.0, 1.0, d])
    R = u @ S @ vh
    s = (sv * np.diag(S)).sum() / ((a - ma) ** 2).sum()
    moved = s * (a - ma) @ R.T + mb
    return 10.0 * np.linalg.norm(moved - b, axis=1)
