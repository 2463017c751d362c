"""The seven named facial points every stage speaks of, and their JSON file format.

Image coordinates: pixels of the original image, x right, y down, origin top-left.
"right" is the subject's right, which is on the image's left.

POINTS.json is ``{"right_eye_outer": [x, y], ..., "nose_tip": [x, y]}`` with the names of
:data:`NAMES`.  The iBUG 68-point index of each name (0-based) is in :data:`IBUG68`.
"""

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InvalidInput

__all__ = ["NAMES", "CORNERS", "IBUG68", "IBUG68_CORNERS", "IBUG68_MIRROR", "AFLW21_NAMED", "POINTS", "OUTLINE", "MARKED",
           "POINTS_MIRROR", "OUTLINE_MIRROR",
           "FIT_NAMES", "GivenPoints", "parse_landmarks", "load_points", "points_array",
           "points_dict", "from_ibug68", "read_pts", "validate_points"]

NAMES = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer",
         "mouth_right", "mouth_left", "nose_tip")

#: The index tables as data (core/model/tables/README.md says what and where from; 0-based).
TABLES = json.loads((Path(__file__).resolve().parents[1] / "model" / "tables" /
                     "landmarks.json").read_text())

#: iBUG / Multi-PIE 68-point index (0-based) of each named point.
IBUG68 = {n: int(TABLES["ibug68_named"][n]) for n in NAMES}

#: The six eye and mouth corners (the nose tip is not a corner), in the order of NAMES.
CORNERS = NAMES[:6]

#: iBUG 68-point indices of the six corners, in the order of CORNERS.
IBUG68_CORNERS = tuple(IBUG68[n] for n in CORNERS)

#: The face's inner points that the descent locates and the fit uses, as iBUG 68-point
#: indices: the seven named points first (in NAMES order), then the other 44 of 17..67
#: (brows, nose, eyes, lips) in index order; the jaw line 0..16 is not among them.
POINTS = tuple(IBUG68[n] for n in NAMES) + tuple(i for i in range(17, 68)
                                                if i not in IBUG68.values())

#: The face's outline, the jaw line from the subject's right ear (image left) over the chin
#: to the left ear, as iBUG 68-point indices (0..16): located by the descent after the inner
#: points, for the fit's contour; the inner points above are what the point fit uses.
OUTLINE = tuple(range(17))

#: All 68 points as the Blender markers hold them and ``core.pipeline.find_points`` gives
#: them: the inner points (POINTS order) then the outline (OUTLINE order).
MARKED = POINTS + OUTLINE

#: The iBUG index each iBUG point goes to when the face is mirrored left to right.
IBUG68_MIRROR = tuple(int(i) for i in TABLES["ibug68_mirror"])

#: Mirror partners within the descent's point sets: ``POINTS_MIRROR[j]`` is the position in
#: ``POINTS`` of the point that ``POINTS[j]`` becomes when the face is mirrored left to right
#: (from ``IBUG68_MIRROR``; the nose tip and the other midline points are their own
#: partners); ``OUTLINE_MIRROR`` the same within ``OUTLINE`` (the jaw line reversed).
POINTS_MIRROR = tuple(POINTS.index(IBUG68_MIRROR[i]) for i in POINTS)
OUTLINE_MIRROR = tuple(OUTLINE.index(IBUG68_MIRROR[i]) for i in OUTLINE)

#: AFLW 21-point index (0-based) of each named point, in NAMES order.
AFLW21_NAMED = tuple(int(TABLES["aflw21_named"][n]) for n in NAMES)

#: The five points the paper fits the model to (Section 4): inner eye corners are dispensable.
FIT_NAMES = ("right_eye_outer", "left_eye_outer", "mouth_right", "mouth_left", "nose_tip")


def points_array(points, names=NAMES):
    """Dict name -> (x, y) to a (len(names), 2) float64 array, in the order of ``names``."""
    return np.array([points[n] for n in names], dtype=np.float64).reshape(len(names), 2)


def points_dict(array, names=NAMES):
    """A (len(names), 2) array back to an ordered dict of plain float pairs."""
    return {n: [float(x), float(y)] for n, (x, y) in zip(names, np.asarray(array))}


def from_ibug68(points68):
    """The seven named points from a (68, 2) iBUG array."""
    points68 = np.asarray(points68, dtype=np.float64)
    return {n: [float(points68[i, 0]), float(points68[i, 1])] for n, i in IBUG68.items()}


def read_pts(path):
    """An iBUG .pts file (``n_points: N`` then ``{ x y ... }``) as an (N,2) float array."""
    lines = Path(path).read_text().split("{")[1].split("}")[0].split()
    return np.array(lines, dtype=float).reshape(-1, 2)


def validate_points(points, image_size=None, required=FIT_NAMES):
    """Check a points dict once, at the public boundary; return it as plain floats.

    Raises InvalidInput naming the rule broken: every required name present, two finite
    numbers each, and (when ``image_size`` = (w, h) is given) inside the image.
    """
    if not isinstance(points, dict):
        raise InvalidInput("Landmarks must be a JSON object mapping point names to [x, y]; "
                           f"got {type(points).__name__}.")
    missing = [n for n in required if n not in points]
    if missing:
        raise InvalidInput(f"Landmarks are missing {', '.join(missing)}. Expected the names "
                           f"{', '.join(NAMES)}, pixel coordinates [x, y] of the original image.")
    out = {}
    for name, value in points.items():
        if name not in NAMES:
            continue
        try:
            x, y = (float(v) for v in value)
        except (TypeError, ValueError):
            raise InvalidInput(f"Landmark {name!r} must be two numbers [x, y]; got {value!r}.")
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InvalidInput(f"Landmark {name!r} is not finite: {value!r}.")
        if image_size is not None:
            w, h = image_size
            if not (-0.5 <= x <= w + 0.5 and -0.5 <= y <= h + 0.5):
                raise InvalidInput(f"Landmark {name!r} = [{x:.1f}, {y:.1f}] lies outside the "
                                   f"{w}x{h} image: points are pixels of the original image, "
                                   "x right, y down.")
        out[name] = [x, y]
    return out


def load_points(path, image_size=None, required=FIT_NAMES):
    """Read and validate a POINTS.json file (or a 68-point iBUG .pts); return the dict of
    named points."""
    path = Path(path)
    if path.suffix.lower() == ".pts":
        return validate_points(from_ibug68(_read_pts68(path)), image_size, required)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InvalidInput(f"Landmarks file {path} does not exist.")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInput(f"Landmarks file {path} is not readable JSON ({exc}).")
    return validate_points(data, image_size, required)


@dataclass(frozen=True, eq=False)
class GivenPoints:
    """Feature points given by the user, parsed once: ``named`` {name: [x, y]} (validated;
    the names of NAMES it holds) and ``inner`` (51, 2) float64 in :data:`POINTS` order where
    the input holds all the inner points (a 68-point .pts, or that array), else None;
    ``outline`` (17, 2) the jaw line (:data:`OUTLINE`) where the input holds it (a 68-point
    .pts or a :data:`MARKED` array), else None.  Original image px, x right, y down."""

    named: dict
    inner: np.ndarray = None
    outline: np.ndarray = None


def parse_landmarks(landmarks, image_size=None, required=FIT_NAMES):
    """Landmarks as a user gives them, as one :class:`GivenPoints`.

    landmarks: a dict {name: [x, y]}; a path to a POINTS.json or an iBUG 68-point .pts file;
    the inner points (51, 2) in :data:`POINTS` order (as ``Reconstruction.fit_points`` holds
    them); or all 68 in :data:`MARKED` order, the inner points then the outline (as
    ``core.pipeline.find_points`` finds them and the Blender markers hold them, e.g.
    corrected by hand).
    image_size: (w, h) px, to check that the points lie inside the image; required: the
    names that must be present.  Raises InvalidInput naming the rule broken.
    """
    if isinstance(landmarks, GivenPoints):
        return landmarks
    if isinstance(landmarks, (str, Path)):
        path = Path(landmarks)
        if path.suffix.lower() == ".pts":
            pts = _read_pts68(path)
            return GivenPoints(validate_points(from_ibug68(pts), image_size, required),
                               pts[list(POINTS)], pts[list(OUTLINE)])
        return GivenPoints(load_points(path, image_size, required))
    if isinstance(landmarks, dict):
        return GivenPoints(validate_points(landmarks, image_size, required))
    array = np.asarray(landmarks, dtype=np.float64)
    if array.shape not in ((len(POINTS), 2), (len(MARKED), 2)):
        raise InvalidInput(f"Landmarks given as an array must be the {len(POINTS)} inner points "
                           f"({len(POINTS)}, 2) in core.landmarks.points.POINTS order, or all "
                           f"{len(MARKED)} ({len(MARKED)}, 2) in MARKED order (the inner points, "
                           f"then the outline); got shape {array.shape}.")
    if not np.all(np.isfinite(array)):
        raise InvalidInput("Landmarks given as an array hold points that are not finite.")
    inner = array[:len(POINTS)]
    return GivenPoints(validate_points(points_dict(inner[:len(NAMES)]), image_size, required),
                       inner, array[len(POINTS):] if len(array) == len(MARKED) else None)


def _read_pts68(path):
    try:
        pts = read_pts(path)
    except FileNotFoundError:
        raise InvalidInput(f"Landmarks file {path} does not exist.")
    except (OSError, ValueError, IndexError) as exc:
        raise InvalidInput(f"{path} is not a readable .pts landmarks file ({exc}).")
    if len(pts) != 68:
        raise InvalidInput(f"{path} has {len(pts)} points; a .pts file must hold the "
                           "68 iBUG points.")
    return pts
