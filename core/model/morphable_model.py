"""The ICT Face Model Light as a morphable model (paper, Section 3; model README in
``../shared/models/ict-face-light/``).

Model coordinates: centimetres, y up, the face looks along +z; +x is the subject's left.
A shape is ``mean + sum_i c_i identity[i] + sum_j e_j expression[j]`` with identity
coefficients c_i ~ N(0, 1): the identity modes already carry their standard deviations
(the paper's sigma_i s_i of Eq. 7).

Path resolution (first that is set wins): an explicit argument, the ``LIKENESS_MODEL``
environment variable, the add-on preference (``preference=``), the copy bundled in a packaged
extension (``models/ict_face_light.npz`` beside ``core/``), then
``../shared/models/ict-face-light/ict_face_light.npz`` beside the repository.
"""

import os
import zipfile
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np

from ..errors import InvalidModelFile, MissingModelFile
from ..landmarks.points import IBUG68

__all__ = ["MorphableModel", "load_model", "resolve_model_path", "triangulate"]

REPO_ROOT = Path(__file__).resolve().parents[2]
#: Where a packaged extension carries the model (``make extension`` puts it there).
BUNDLED_MODEL_PATH = REPO_ROOT / "models" / "ict_face_light.npz"
DEFAULT_MODEL_PATH = REPO_ROOT.parent / "shared" / "models" / "ict-face-light" / "ict_face_light.npz"

_REQUIRED = {
    "mean": 2, "identity": 3, "expression": 3, "expression_names": 1, "face_corners": 1,
    "face_sizes": 1, "face_material": 1, "material_names": 1, "uv": 2, "face_corner_uv": 1,
    "landmarks68": 1, "region_names": 1, "region_ranges": 2,
}


def triangulate(corner_values, face_sizes):
    """Per-corner values of faces with 3 or 4 corners -> (T,3) int64 triangles: every face's
    first three corners, then each quad's corners 0, 2, 3 (quads split along 0-2)."""
    sizes = np.asarray(face_sizes)
    s = np.concatenate([[0], np.cumsum(sizes[:-1], dtype=np.int64)])
    v = np.asarray(corner_values)
    first = np.stack([v[s], v[s + 1], v[s + 2]], 1)
    q = s[sizes == 4]
    second = np.stack([v[q], v[q + 2], v[q + 3]], 1)
    return np.concatenate([first, second]).astype(np.int64)


def resolve_model_path(path=None, preference=None):
    """The model file to use and the list of places considered, in order: the explicit
    argument, LIKENESS_MODEL, the add-on preference, the copy bundled with the extension
    (``models/`` beside the add-on), the default beside the repository."""
    candidates = []
    if path:
        candidates.append(("argument", Path(path)))
    env = os.environ.get("LIKENESS_MODEL")
    if env:
        candidates.append(("LIKENESS_MODEL", Path(env)))
    if preference:
        candidates.append(("add-on preference", Path(preference)))
    if BUNDLED_MODEL_PATH.is_file():
        candidates.append(("bundled with the add-on", BUNDLED_MODEL_PATH))
    candidates.append(("default", DEFAULT_MODEL_PATH))
    # An explicit choice is never silently replaced by a later one.
    return candidates[0][1], candidates


@dataclass(frozen=True, eq=False)
class MorphableModel:
    """Arrays of the ICT Face Model Light; float16 bases are converted to float32 on first use.

    Attributes (N vertices, F faces, C face corners, T uv coordinates):
      mean (N,3) float32 cm; faces as ``face_corners`` (C,) + ``face_sizes`` (F,) (3 or 4);
      ``face_material`` (F,) index into ``material_names``; ``uv`` (T,2) in [0,1], v up;
      ``face_corner_uv`` (C,); ``regions`` name -> (start, stop) vertex range.
    """

    path: Path
    arrays: dict = field(repr=False)

    @cached_property
    def cache(self):
        """Derived arrays that depend on the model only (e.g. ``core.texture.extraction.texel_map``),
        computed on first use and kept for the model's lifetime."""
        return {}

    @property
    def n_vertices(self):
        return self.arrays["mean"].shape[0]

    @property
    def mean(self):
        return self.arrays["mean"]

    @cached_property
    def identity(self):
        """(K, N, 3) float32 identity modes, each scaled by its standard deviation."""
        return self.arrays["identity"].astype(np.float32)

    @cached_property
    def expression(self):
        """(E, N, 3) float32 expression blendshape deltas."""
        return self.arrays["expression"].astype(np.float32)

    @cached_property
    def identity_matrix(self):
        """(3N, K) float32: column i is identity mode i flattened (x0,y0,z0,x1,...)."""
        return np.ascontiguousarray(self.identity.reshape(self.identity.shape[0], -1).T)

    @cached_property
    def expression_matrix(self):
        return np.ascontiguousarray(self.expression.reshape(self.expression.shape[0], -1).T)

    @property
    def n_identity(self):
        return self.arrays["identity"].shape[0]

    @property
    def expression_names(self):
        return [str(n) for n in self.arrays["expression_names"]]

    @property
    def material_names(self):
        return [str(n) for n in self.arrays["material_names"]]

    @property
    def face_corners(self):
        return self.arrays["face_corners"]

    @property
    def face_sizes(self):
        return self.arrays["face_sizes"]

    @property
    def face_material(self):
        return self.arrays["face_material"]

    @property
    def uv(self):
        return self.arrays["uv"]

    @property
    def face_corner_uv(self):
        return self.arrays["face_corner_uv"]

    @cached_property
    def triangles(self):
        """(T,3) int64 vertex indices (see :func:`triangulate`)."""
        return triangulate(self.face_corners, self.face_sizes)

    @cached_property
    def triangle_uvs(self):
        """(T,3) int64 uv indices matching :attr:`triangles` corner by corner."""
        return triangulate(self.face_corner_uv, self.face_sizes)

    @cached_property
    def triangle_face(self):
        """(T,) int64: the face each triangle came from."""
        quads = np.flatnonzero(self.face_sizes == 4)
        return np.concatenate([np.arange(len(self.face_sizes)), quads])

    @cached_property
    def regions(self):
        return {str(n): (int(a), int(b)) for n, (a, b) in
                zip(self.arrays["region_names"], self.arrays["region_ranges"])}

    def region_vertices(self, name):
        a, b = self.regions[name]
        return np.arange(a, b)

    def region_triangles(self, name):
        """(T, 3) int64: the triangles (``triangles``, in their order) whose three corners
        all lie in region ``name``.  Cached."""
        key = ("region_triangles", name)
        if key not in self.cache:
            a, b = self.regions[name]
            tri = self.triangles
            self.cache[key] = tri[(tri >= a).all(1) & (tri < b).all(1)]
        return self.cache[key]

    @cached_property
    def landmarks68(self):
        """(68,) int64 model vertex of each iBUG 68 landmark (0-based)."""
        return self.arrays["landmarks68"].astype(np.int64)

    @cached_property
    def landmark_vertices(self):
        """Named point -> model vertex index, for the seven names of ``core.landmarks.points``."""
        return {name: int(self.landmarks68[i]) for name, i in IBUG68.items()}

    def shape(self, identity=None, expression=None):
        """(N,3) float32 vertices in cm for identity coefficients (K,) and expression weights (E,).

        Missing trailing coefficients are zero; one matrix product per basis.
        """
        flat = self.mean.reshape(-1).astype(np.float32, copy=True)
        if identity is not None and len(identity):
            c = np.asarray(identity, np.float32)
            flat += self.identity_matrix[:, :len(c)] @ c
        if expression is not None and len(expression):
            e = np.asarray(expression, np.float32)
            flat += self.expression_matrix[:, :len(e)] @ e
        return flat.reshape(-1, 3)


def load_model(path=None, preference=None):
    """Load and check the model; raise MissingModelFile / InvalidModelFile with remedies.

    path: an explicit file; preference: the add-on preference's file, used after the
    LIKENESS_MODEL environment variable (see the module docstring).  The last model loaded
    is kept and given again while its file is unchanged (same size and modification time):
    a run after the first saves reading it and the derived arrays on ``cache`` (texel maps:
    about 1.5 s a reconstruction)."""
    chosen, candidates = resolve_model_path(path, preference)
    looked = "; ".join(f"{src}: {p}" for src, p in candidates)
    remedy = ("Give the path explicitly, set LIKENESS_MODEL, or set the model path in the "
              "add-on preferences to the ict_face_light.npz of the ICT Face Model Light.")
    if not chosen.is_file():
        raise MissingModelFile(f"The face model file was not found at {chosen} (looked at "
                               f"{looked}). {remedy}")
    stat = chosen.stat()
    return _load_checked(str(chosen), stat.st_size, stat.st_mtime_ns, remedy)


@lru_cache(maxsize=1)
def _load_checked(path, size, mtime_ns, remedy):
    """The model at ``path`` (its size and mtime_ns are the cache key), read and checked."""
    chosen = Path(path)
    try:
        with np.load(chosen, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InvalidModelFile(f"The face model file {chosen} is damaged or not a numpy .npz "
                               f"archive ({exc}). Replace it with a fresh copy. {remedy}")
    missing = [k for k in _REQUIRED if k not in arrays]
    if missing:
        raise InvalidModelFile(f"{chosen} is not the ICT Face Model Light: it lacks "
                               f"{', '.join(missing)}. {remedy}")
    bad = [k for k, nd in _REQUIRED.items() if arrays[k].ndim != nd]
    n = arrays["mean"].shape[0] if arrays["mean"].ndim == 2 else -1
    if (bad or arrays["mean"].shape[1:] != (3,) or arrays["identity"].shape[1:] != (n, 3)
            or arrays["expression"].shape[1:] != (n, 3)
            or arrays["face_sizes"].astype(np.int64).sum() != len(arrays["face_corners"])
            or arrays["face_corners"].max(initial=0) >= n):
        raise InvalidModelFile(f"{chosen} has inconsistent arrays (shapes do not match the "
                               f"ICT Face Model Light layout). {remedy}")
    return MorphableModel(path=chosen, arrays=arrays)
