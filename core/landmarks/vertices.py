"""Which model vertex each of the 51 inner points means: the model's own list, or the table
measured for the points the pipeline finds itself.

The ICT model's landmark vertices (``MorphableModel.landmarks68``) follow the iBUG / 300-W
convention as the model's authors placed it: the convention of points given by a user, a
.pts file or dlib.  The corner stages and the descent learned faces68's annotation (in the
model's convention, ``core.training.convention``), which marks some points elsewhere on the
face; ``core/weights/point_vertices.json`` (``python -m core.training.point_vertices``)
holds, per point, the vertex whose image position those points follow on average.
"""

import json
from pathlib import Path

import numpy as np

from ..errors import InvalidModelFile, MissingModelFile, UnsupportedVersion
from .points import POINTS

__all__ = ["VERTEX_CHOICES", "POINT_VERTICES", "inner_vertices", "measured_vertices"]

#: The choices of ``ReconstructionConfig.point_vertices``: "model" (the model's own list) or
#: "measured" (the table, for automatic points).
VERTEX_CHOICES = ("model", "measured")

#: The shipped table.
POINT_VERTICES = Path(__file__).resolve().parent.parent / "weights" / "point_vertices.json"

_REMAKE = "python -m core.training.point_vertices"
_CACHE = {}


def measured_vertices(model, path=None):
    """The table's vertex ids (51,) int64, in ``POINTS`` order, for ``model`` (a
    ``MorphableModel``; ``path`` None: ``POINT_VERTICES``); refuses a table of another
    format version or made for another model (its vertex count and own landmark vertices
    must match)."""
    path = Path(POINT_VERTICES if path is None else path)
    key = (str(path), path.stat().st_mtime_ns if path.is_file() else None)
    if key not in _CACHE:
        if not path.is_file():
            raise MissingModelFile(f"The point-vertex table {path} is missing. Remake it with "
                                   f"`{_REMAKE}`, or use the model's own vertices "
                                   "(point_vertices='model').")
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InvalidModelFile(f"{path} is not readable JSON ({exc}). Remake it with "
                                   f"`{_REMAKE}`.")
        if data.get("format") != "point_vertices" or data.get("format_version") != 1:
            raise UnsupportedVersion(
                f"{path} is format {data.get('format')!r} version "
                f"{data.get('format_version')!r}; this version reads point_vertices version 1. "
                f"Remake it with `{_REMAKE}`.")
        _CACHE[key] = data
    data = _CACHE[key]
    own = [int(v) for v in model.landmarks68[list(POINTS)]]
    ids = np.asarray(data["vertices"], np.int64)
    if (data.get("n_vertices") != model.n_vertices or data.get("model_vertices") != own
            or ids.shape != (len(POINTS),)):
        raise InvalidModelFile(
            f"{path} was made for another face model ({data.get('n_vertices')} vertices) than "
            f"the one loaded ({model.n_vertices}). Remake it with `{_REMAKE}` for this model, "
            "or use the model's own vertices (point_vertices='model').")
    return ids


def inner_vertices(model, choice="model", path=None):
    """The vertex ids (51,) int64 the 51 inner points (``POINTS`` order) are fitted on:
    ``choice`` "model" the model's own list, "measured" the table at ``path`` (None: ``POINT_VERTICES``)."""
    if choice == "model":
        return model.landmarks68[list(POINTS)]
    return measured_vertices(model, path)
