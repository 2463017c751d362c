"""The seven named facial points every stage speaks of, and their JSON file format.

Image coordinates: pixels of the original image, x right, y down, origin top-left.
"right" is the subject's right, which is on the image's left.

POINTS.json is ``{"right_eye_outer": [x, y], ..., "nose_tip": [x, y]}`` with the names of
:data:`NAMES`.  The iBUG 68-point index of each name (0-based) is in :data:`IBUG68`.
"""

import json
import math
from pathlib import Path

import numpy as np

from ..errors import InvalidInput

__all__ = ["NAMES", "IBUG68", "IBUG68_MIRROR", "FIT_NAMES", "load_points", "save_points",
           "points_array", "points_dict", "from_ibug68", "read_pts", "validate_points"]

NAMES = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer",
         "mouth_right", "mouth_left", "nose_tip")

#: iBUG / Multi-PIE 68-point index (0-based) of each named point.
IBUG68 = {"right_eye_outer": 36, "right_eye_inner": 39, "left_eye_inner": 42,
          "left_eye_outer": 45, "mouth_right": 48, "mouth_left": 54, "nose_tip": 30}

#: The iBUG index each iBUG point goes to when the face is mirrored left to right.
IBUG68_MIRROR = (tuple(range(16, -1, -1)) + tuple(range(26, 16, -1)) + (27, 28, 29, 30)
                 + (35, 34, 33, 32, 31) + (45, 44, 43, 42, 47, 46) + (39, 38, 37, 36, 41, 40)
                 + (54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55)
                 + (64, 63, 62, 61, 60, 67, 66, 65))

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


def load_points(path, image_size=None):
    """Read and validate a POINTS.json file (or a 68-point iBUG .pts); return the dict of
    named points."""
    path = Path(path)
    if path.suffix.lower() == ".pts":
        try:
            pts = read_pts(path)
        except (OSError, ValueError, IndexError) as exc:
            raise InvalidInput(f"{path} is not a readable .pts landmarks file ({exc}).")
        if len(pts) != 68:
            raise InvalidInput(f"{path} has {len(pts)} points; a .pts file must hold the "
                               "68 iBUG points.")
        return validate_points(from_ibug68(pts), image_size)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InvalidInput(f"Landmarks file {path} does not exist.")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInput(f"Landmarks file {path} is not readable JSON ({exc}).")
    return validate_points(data, image_size)


def save_points(points, path):
    Path(path).write_text(json.dumps(points_dict(points_array(points)), indent=1) + "\n")
