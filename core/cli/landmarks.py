"""``python -m core landmarks IMAGE --json OUT.json``: the seven points of every face.

Writes ``{"faces": [{"box": [x, y, w, h], "score": p, "landmarks": {"right_eye_outer":
[x, y], ..., "nose_tip": [x, y]}, "candidates": {...}}, ...]}``, best face first, in
original image pixels (x right, y down).  ``candidates`` holds what led to the points, for
display: the regression estimates, the SVM blobs with their scores, the sampled
configurations, the points after each descent step and the nose candidates; and
``nose_choice``: every nose candidate (the grid's, then the descent's estimate) with the
terms of the model's measure (``core.landmarks.nose.choose_nose``: ``shape`` ||c_shape||^2,
``colour`` ||c_colour||^2, ``residual`` of the colour fit, ``seen`` nose vertices) and its
``score`` under the measure that chose the nose tip (``--nose``; lower wins; under
"descent" the descent's estimate is chosen and the others score infinity, written null),
with ``chosen`` the index of the one chosen.  Faces come from ``core.detection``; ``--box``
skips detection for one face box.
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..landmarks.locating import CornerConfig, locate_in_image
from ..landmarks.descent import DescentConfig
from ..landmarks.nose import MEASURES, NoseChoiceConfig, choose_nose
from ..detection.detection import Detection, crop_face, detect_faces
from ..errors import InvalidInput, NoFaceFound
from ..io.images import read_image
from ..landmarks.points import NAMES
from ..landmarks.regression import CORNERS

__all__ = ["add_parser", "landmarks_json"]


def add_parser(subparsers):
    p = subparsers.add_parser("landmarks", help="eye and mouth corners and nose tip of a photo",
                              description=__doc__.split("\n")[0])
    p.add_argument("image")
    p.add_argument("--json", help="write the result here (default: print it)")
    p.add_argument("--box", help="face box x,y,w,h in image pixels (skips detection)")
    p.add_argument("--stages", default="full", choices=("regression", "classification", "full"))
    p.add_argument("--descent-steps", type=int, default=None,
                   help="how many of the learned descent steps to take (default all; 0: none)")
    p.add_argument("--nose", default=NoseChoiceConfig().measure, choices=MEASURES,
                   help="what chooses the nose tip among the candidates (default: %(default)s)")
    p.set_defaults(func=cmd_landmarks)


def _choice_json(choice, crop):
    """The scored nose candidates of a NoseChoice, in original px."""
    pts = crop.to_original(choice.candidates).round(2).tolist()
    score = choice.scores()
    rows = [{"point": p, "shape": round(float(a), 3), "colour": round(float(b), 3),
             "residual": round(float(c), 3), "seen": int(n),
             "score": round(float(v), 3) if np.isfinite(v) else None}
            for p, a, b, c, n, v in zip(pts, choice.shape, choice.colour, choice.residual,
                                         choice.seen, score)]
    rows[-1]["descent"] = True
    return {"measure": choice.measure, "chosen": choice.chosen, "candidates": rows}


def landmarks_json(faces):
    """The JSON document of ``landmarks`` from [(detection, CornerResult, crop)]."""
    out = []
    for det, res, crop in faces:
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
                "descent": [dict(zip(NAMES, crop.to_original(p[:len(NAMES)]).round(2).tolist()))
                            for p in res.descent.path[1:]],
                "nose": crop.to_original(res.nose.candidates).round(2).tolist()}
        if res.nose.choice is not None:
            cand["nose_choice"] = _choice_json(res.nose.choice, crop)
        score = det.score
        out.append({"box": [float(v) for v in det.box],
                    "score": None if score != score else float(score),
                    "angle": float(det.angle),
                    "landmarks": {n: [round(float(x), 2), round(float(y), 2)]
                                  for n, (x, y) in zip(NAMES, res.points_original)},
                    "candidates": cand})
    return {"faces": out}


def cmd_landmarks(args):
    image = read_image(args.image)
    if args.box:
        try:
            box = tuple(float(v) for v in args.box.split(","))
        except ValueError:
            box = ()
        if len(box) != 4 or box[2] <= 0 or box[3] <= 0:
            raise InvalidInput(f"--box must be four numbers x,y,w,h; got {args.box!r}.")
        side = max(box[2], box[3])
        detections = [Detection((box[0] + (box[2] - side) / 2, box[1] + (box[3] - side) / 2,
                                 side, side), float("nan"), float("nan"))]
    else:
        detections = detect_faces(image)
        if not detections:
            raise NoFaceFound(f"No face was found in {args.image}; give the face box with "
                              "--box x,y,w,h, or use a photo with a face seen from the front.")
    config = CornerConfig(stages=args.stages, descent=DescentConfig(args.descent_steps),
                          nose_choice=NoseChoiceConfig(measure=args.nose))
    faces = []
    for det in detections:
        crop, found = locate_in_image(image, crop_face(image, det), config)
        if found.nose.choice is None:          # "descent": the candidates scored for display
            choice = choose_nose(crop.image, found.points[:6], found.points[6],
                                 found.nose.candidates, config.nose_choice)
            found = replace(found, nose=replace(found.nose, choice=choice))
        faces.append((det, found, crop))
    text = json.dumps(landmarks_json(faces), indent=1)
    if args.json:
        Path(args.json).write_text(text + "\n")
        print(f"{len(faces)} face(s) -> {args.json}")
    else:
        print(text)
    return 0
