"""The head's occlusion of its own light: per-vertex transfer of second-order
spherical-harmonics light (precomputed radiance transfer, Sloan, Kautz and Snyder 2002).

A Lambertian vertex of unit normal n under distant light is lit by the light from the
directions d of its hemisphere that the head itself does not block (vis(d) = 1):

    E(n) = int vis(d) max(0, n . d) L(d) dd.

With nothing blocked this is the spherical-harmonics shading of ``core.texture.shading``,
E = B(n) @ L (Ramamoorthi and Hanrahan 2001: the clamped cosine's coefficients A_l =
pi, 2 pi / 3, pi / 4 per order l).  With the head in the way each vertex gets its own
basis row, its *transfer*,

    T = B(n) + D,    D = (1 / A_l) sum_j w_j (vis_j - 1) max(0, n . d_j) B(d_j),

D the *deficit*: the quadrature (``directions`` near-uniform directions d_j, weights
w_j = 4 pi / count) of what the head hides; a vertex that nothing hides has D = 0
exactly, whatever the quadrature.  T[0] = 1 + D[0] is the vertex's *ambient occlusion*:
the cosine-weighted share of its normal's hemisphere that the head does not block (1 in
the open, sin(alpha) at the bottom of a long V-shaped crease of half-angle alpha).  The
shading with occlusion is T @ L; the deficit is in the head's axes, turned into the
camera's by ``core.texture.shading.sh_rotation``: D_cam = D @ M(R).T.

Visibility is tested against z-buffers of the whole head (``core.texture.rendering.
depth_buffer``; the skin and the eyeballs, ``OCCLUDERS``) seen from each direction
(orthographic): a vertex, moved ``offset`` cm along its normal off the surface, is
unblocked in d when nothing lies more than ``tolerance`` cm nearer the light at its
pixel.  Computed once on the model's mean shape (the identity moves it little: the shipped
file's metrics give the change over random identities) and shipped as
``core/weights/occlusion.npz`` (``python -m core.training.occlusion``); for another model
file (its vertex count or mean differs) it is computed at load (some seconds) and cached.

Coordinates: model cm (y up, +z front).  Plain numpy.
"""

from dataclasses import dataclass

import numpy as np

from ..texture.rendering import depth_buffer, vertex_normals
from ..texture.shading import N_SH, directions_on_sphere, sh_basis

__all__ = ["Occlusion", "OCCLUDERS", "directions_on_sphere", "occlusion_deficit",
           "head_occlusion", "load_occlusion", "mean_digest", "FORMAT_VERSION", "DIRECTIONS"]

#: The regions whose triangles block the light, and whose vertices get a transfer.
OCCLUDERS = ("face", "head_and_neck", "eyeball_left", "eyeball_right")
#: The shipped file's format version.
FORMAT_VERSION = 1
#: Directions on the sphere the shipped file is made with (``core.training.occlusion``), and
#: what ``load_occlusion`` computes with for a model the file was not made for.
DIRECTIONS = 256
#: The clamped cosine's spherical-harmonic coefficient per basis term (order 0, 1, 2).
_A = np.array([np.pi] + [2 * np.pi / 3] * 3 + [np.pi / 4] * 5)
_REMAKE = "OMP_NUM_THREADS=1 python -m core.training.occlusion"


@dataclass(frozen=True, eq=False)
class Occlusion:
    """deficit (N,9) float32: per model vertex its transfer's deficit D in the head's axes
    (the module docstring; 0 for the vertices not computed, which nothing hides);
    ambient (N,): 1 + D[:, 0], the cosine-weighted unblocked share of the hemisphere."""

    deficit: np.ndarray

    @property
    def ambient(self):
        return 1.0 + self.deficit[:, 0].astype(np.float64)


def occlusion_deficit(vertices, triangles, targets, normals, directions=DIRECTIONS, resolution=512,
                      offset=0.15, tolerance=0.15):
    """(m,9) float64: the transfer deficit D (module docstring) of the target vertices.

    vertices (N,3) cm; triangles (T,3) the occluders; targets (m,) vertex ids; normals
    (m,3) their unit normals; directions: how many; resolution: the z-buffers' pixels
    across the mesh's bounding sphere; offset, tolerance: cm (the module docstring)."""
    X = np.asarray(vertices, np.float64)
    P = X[targets] + offset * np.asarray(normals, np.float64)
    n = np.asarray(normals, np.float64)
    centre = 0.5 * (X.min(0) + X.max(0))
    radius = np.linalg.norm(X - centre, axis=1).max() * 1.02
    px = resolution / (2 * radius)
    D = np.zeros((len(P), N_SH))
    weight = 4 * np.pi / directions
    for d in directions_on_sphere(directions):
        cos = n @ d
        front = np.flatnonzero(cos > 0)
        if not len(front):
            continue
        a = np.cross(d, [0.0, 1.0, 0.0] if abs(d[1]) < 0.9 else [1.0, 0.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(d, a)
        frame = np.stack([a, b, d], 1)                   # columns: screen x, y, depth
        screen = (X - centre) @ frame
        screen[:, :2] = screen[:, :2] * px + resolution / 2
        depth = depth_buffer(screen, triangles, resolution, resolution)
        q = (P[front] - centre) @ frame
        x = np.clip(np.round(q[:, 0] * px + resolution / 2).astype(np.int64), 0, resolution - 1)
        y = np.clip(np.round(q[:, 1] * px + resolution / 2).astype(np.int64), 0, resolution - 1)
        blocked = q[:, 2] < depth[y, x] - tolerance
        hit = front[blocked]
        D[hit] -= weight * cos[hit, None] * sh_basis(d)[None, :]
    return D / _A


def head_occlusion(model, shape=None, directions=DIRECTIONS, resolution=512):
    """An ``Occlusion`` of ``model`` computed for shape (N,3) cm (None: the mean shape):
    the vertices of ``OCCLUDERS`` against their triangles."""
    X = (model.mean if shape is None else shape).astype(np.float64)
    keep = np.zeros(model.n_vertices, bool)
    for name in OCCLUDERS:
        if name in model.regions:
            keep[model.region_vertices(name)] = True
    tri = model.triangles[keep[model.triangles].all(1)]
    targets = np.flatnonzero(keep)
    normals = vertex_normals(X, tri)[targets]
    deficit = np.zeros((model.n_vertices, N_SH), np.float32)
    deficit[targets] = occlusion_deficit(X, tri, targets, normals, directions, resolution)
    return Occlusion(deficit)


def mean_digest(model):
    """A short checksum of the model's vertex count and mean shape (which file's it is)."""
    import hashlib
    mean = np.ascontiguousarray(model.mean, np.float32)
    return hashlib.sha256(mean.tobytes()).hexdigest()[:16]


def load_occlusion(model):
    """The model's ``Occlusion``: the shipped ``core/weights/occlusion.npz`` when it was made
    for this model's mean shape, else computed now (``head_occlusion``).  Cached."""
    key = "occlusion"
    if key not in model.cache:
        from ..errors import LikenessError
        from ..io.storage import load_weights
        try:
            arrays, meta = load_weights("occlusion", {FORMAT_VERSION}, remake=_REMAKE)
            ok = (meta.get("model_mean_sha256_16") == mean_digest(model)
                  and arrays["deficit"].shape == (model.n_vertices, N_SH))
        except LikenessError:
            ok = False
        model.cache[key] = Occlusion(arrays["deficit"]) if ok else head_occlusion(model)
    return model.cache[key]
