"""Command line of the core: ``python -m core landmarks IMAGE --json OUT.json [--box x,y,w,h]``.

An argparse dispatcher; each subcommand is one small function.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .corners import CornerConfig, crop_for_box, locate_corners
from .errors import InvalidInput, LikenessError, NoFaceFound
from .imageio import read_image
from .landmarks import NAMES
from .regression import CORNERS


def detect_face_crops(image, box=None):
    """[(box (x, y, w, h), score, FaceCrop)] for the faces of ``image``.

    WIRING POINT FOR DETECTION: until ``core.detection`` lands this uses ``--box`` (score
    NaN).  When it lands, call the detector here and cut each crop with
    ``core.detection.crop_face(image, detection)``.
    """
    if box is not None:
        return [(tuple(box), float("nan"), crop_for_box(image, box))]
    try:
        from . import detection  # noqa: F401  (not there yet on this branch)
    except ImportError:
        raise NoFaceFound("Face detection is not available in this build yet: pass the face "
                          "box with --box x,y,w,h (original image pixels).")
    raise NoFaceFound("core.detection exists but is not wired into `landmarks` yet: see "
                      "core.__main__.detect_face_crops.")


def landmarks_json(faces):
    """The JSON document of ``landmarks`` from [(box, score, CornerResult, crop)]."""
    out = []
    for box, score, res, crop in faces:
        blobs = {}
        if res.refinement is not None:
            for c, name in enumerate(CORNERS):
                pts, scores = res.refinement.blob_points(c)
                blobs[name] = {"points": crop.to_original(pts).round(2).tolist(),
                               "svm": np.round(scores, 3).tolist()}
        cand = {"regression": dict(zip(CORNERS, crop.to_original(res.regression.positions)
                                       .round(2).tolist())),
                "blobs": blobs,
                "configurations": ([crop.to_original(h).round(2).tolist()
                                    for h in res.configuration.candidates]
                                   if res.configuration is not None else []),
                "nose": crop.to_original(res.nose.candidates).round(2).tolist()}
        out.append({"box": [float(v) for v in box],
                    "score": None if score != score else float(score),
                    "landmarks": {n: [round(float(x), 2), round(float(y), 2)]
                                  for n, (x, y) in zip(NAMES, res.points_original)},
                    "candidates": cand})
    return {"faces": out}


def cmd_landmarks(args):
    image = read_image(args.image)
    box = None
    if args.box:
        try:
            box = [float(v) for v in args.box.split(",")]
            assert len(box) == 4
        except (ValueError, AssertionError):
            raise InvalidInput(f"--box must be four numbers x,y,w,h; got {args.box!r}.")
    faces = []
    for fbox, score, crop in detect_face_crops(image, box):
        faces.append((fbox, score, locate_corners(crop, CornerConfig(stages=args.stages)), crop))
    doc = landmarks_json(faces)
    text = json.dumps(doc, indent=1)
    if args.json:
        Path(args.json).write_text(text + "\n")
    else:
        print(text)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m core", description="Likeness core commands")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("landmarks", help="eye and mouth corners and nose tip of a photo")
    p.add_argument("image")
    p.add_argument("--json", help="write the result here (default: print it)")
    p.add_argument("--box", help="face box x,y,w,h in image pixels (until detection lands)")
    p.add_argument("--stages", default="full", choices=("regression", "classification", "full"))
    p.set_defaults(func=cmd_landmarks)
    args = ap.parse_args(argv)
    try:
        args.func(args)
    except LikenessError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
