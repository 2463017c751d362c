"""Train the HOG path's lone-face stage (``core.detection.hog_context.lone_better``) and write
core/weights/hog_lone.npz/.json: ``OMP_NUM_THREADS=1 python -m core.training.hog_lone``.

The lone-face stage judges the faces the context stage never sees: a HOG face of low SVM
decision that no confident face stands beside (``hog_context.lone``), the first face of a
face-free photo among them (docs/detection.md, session 20: on the face-free crops of the
training and calibration people the HOG path's wrong boxes are lettering, logos, lights,
foliage, patterned backdrops and cloth, each the only box of its crop, nearly half of them
found in a turned copy).  Its classifier has the context stage's form and features
(``ContextModel``: the HOG cells of the box's square and of the square twice as large), its
own weights.

Data (read in place from ../shared/data, never copied): the faces68 training people less the
calibration people (``calibration_split()[0]``; the calibration and validation people are
never read here).  Every example is a box with its angle, its features as
``core.training.hog_context.example_features`` makes them (also mirrored):

- positives: the boxes of the shipped HOG path (``hog_context.LOOSE``: threshold 0.02, the
  copies searched always, at 0.02; the context and lone stages off) that hold a training
  photo's face (its six eye and mouth corners), on the photos as they are and, every TURNED
  th photo, turned by +-ANGLE degrees (``hog_evaluation.turned_faces``: faces a turned copy
  finds);
- negatives: the boxes of the same searches that TRAIN_LONE names and that hold no face
  and lie off it (centre beyond half a face box side from the face box's centre); every
  box TRAIN_LONE names on the face-free crops of the same photos (:func:`face_free`,
  bench/detection.py's ``face_free_crop``), as they are and turned by +-ANGLE degrees,
  searched by FREE_LOOSE (every scored proposal, the copies always) with the filter
  threshold hog_t lowered by FREE_DROP (more proposals on the textures the HOG filters half
  take for faces); and RANDOM boxes a face-free picture (:func:`random_boxes`, seeded by
  SEED: sides log-uniform from 24 px to the picture's shorter side, anywhere inside it).

The classifier: an L2-regularised logistic regression (``hog_context.fit_context``, C,
balanced classes); the threshold written with the weights is chosen on the calibration
people (THRESHOLD; docs/detection.md, session 20).  Seeded (no draws); single-threaded.
"""

import json
import sys
import time

import numpy as np

from ..detection.detection import Detection, DetectionConfig, Detector
from ..detection.hog_context import LONE_COMMAND, FORMAT, lone
from ..detection.proposals import Pyramid
from .datasets import calibration_split
from .detector_common import CORNERS, WITHOUT_CONTEXT, constants, load_faces, log
from .hog_context import (LOOSE, SIDES, box_rows, example_features, fit_and_save,
                          fit_arguments)
from .hog_detector import face_box, rolled_view
from .hog_evaluation import holds_turned, turned_faces

__all__ = ["C", "TRAIN_LONE", "ANGLE", "TURNED", "THRESHOLD", "OFF_FACE", "FREE_LOOSE",
           "FREE_DROP", "RANDOM", "SEED", "face_free", "free_pictures", "random_boxes",
           "lone_rows", "training_rows", "main"]

#: The logistic regression's C (chosen on the calibration people among 0.01, 0.1 and 1:
#: docs/detection.md, session 20).
C = 1.0
#: The faces the training negatives come from (below, confident, reach; ``hog_context.lone``):
#: looser in decision than the run-time gate (``hog_context.LONE_GATE``).
TRAIN_LONE = (1.0, 0.5, 1.5)
#: The turned photos' and crops' angle, degrees (+ and - in turn), and every how many
#: training photos one is turned.
ANGLE = 25.0
TURNED = 2
#: The threshold on the score written with the weights, chosen on the calibration people
#: (docs/detection.md, session 20) as the highest of -5, -4.5, ..., 0 at which no calibration
#: face (image only, with the copies, turned 25 degrees; Ed Smart's unannotated daughter
#: counted as a face), no composite's small or big face (hard and blended pastes) is lost at
#: p >= 0.1, 0.2, 0.5 (-1.5), less one step.
THRESHOLD = -2.0
#: Negatives lie off the face: their centre beyond this many face box sides from its centre.
OFF_FACE = 0.5
#: The face-free pictures' search: every scored proposal, the copies always; the filter
#: threshold lowered by FREE_DROP for it.
FREE_LOOSE = DetectionConfig(proposals="hog", threshold=0.0, copies_below=1.01,
                             copies_threshold=0.0)
FREE_DROP = 0.3
#: Random boxes a face-free picture, and the seed of their draws.
RANDOM = 4
SEED = 20


def face_free(grey, p68):
    """The largest rectangle of ``grey`` (H, W) or a colour photo (H, W, 3) away from the face
    of 68 points ``p68`` (68, 2), or None below 40x40 px: the 68-point box grown by 25%, and by
    60% of its height upwards for the forehead and hair (bench/detection.py's face-free row
    uses this function)."""
    h, w = grey.shape[:2]
    x0, y0 = p68.min(0)
    x1, y1 = p68.max(0)
    fw, fh = x1 - x0, y1 - y0
    x0, x1 = x0 - 0.25 * fw, x1 + 0.25 * fw
    y0, y1 = y0 - 0.6 * fh, y1 + 0.25 * fh
    rects = [(0, 0, int(max(x0, 0)), h), (int(min(x1, w)) + 1, 0, w, h),
             (0, 0, w, int(max(y0, 0))), (0, int(min(y1, h)) + 1, w, h)]
    best = max(rects, key=lambda r: (r[2] - r[0]) * (r[3] - r[1])
               if min(r[2] - r[0], r[3] - r[1]) >= 40 else -1)
    if min(best[2] - best[0], best[3] - best[1]) < 40:
        return None
    return np.ascontiguousarray(grey[best[1]:best[3], best[0]:best[2]])


def free_pictures(faces, angle=ANGLE):
    """[grey] of the face-free crops of ``faces`` [(grey, p68, window)]: each as it is and
    turned by +angle or -angle in turn (about its centre, on a black canvas)."""
    out = []
    for grey, p68, _ in faces:
        crop = face_free(grey, np.asarray(p68, np.float64))
        if crop is None:
            continue
        h, w = crop.shape
        corners = np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]])
        turned, _ = rolled_view(crop, corners, angle if len(out) % 4 == 0 else -angle)
        out += [crop, turned]
    return out


def random_boxes(pictures, rng, per=RANDOM, sides=SIDES):
    """Features (2 n, k, T, T, BINS) of ``per`` random boxes on each picture [grey]: sides
    log-uniform from 24 px to the picture's shorter side, centres uniform where the box fits."""
    X = []
    for grey in pictures:
        h, w = grey.shape
        top = min(h, w)
        if top < 24:
            continue
        boxes = []
        for _ in range(per):
            side = float(np.exp(rng.uniform(np.log(24.0), np.log(top))))
            x, y = rng.uniform(0, w - side + 1e-9), rng.uniform(0, h - side + 1e-9)
            boxes.append(Detection((x, y, side, side), 0.0, 0.0))
        X.append(example_features(Pyramid(grey), boxes, sides))
    return np.concatenate(X)


def lone_rows(det, pictures, sides=SIDES, config=LOOSE, gate=TRAIN_LONE):
    """(features, labels, counts) of the HOG path's boxes on ``pictures`` [(grey, corners of
    its face (6, 2) or None, face box (x, y, side) or None)]: positives the boxes that hold
    the corners, negatives those ``gate`` names that do not and lie off the face box
    (OFF_FACE)."""
    def label(picture, found):
        _, corners, box = picture
        chosen = []
        for d, g in zip(found, lone(found, gate)):
            if corners is not None and holds_turned(d, corners):
                chosen.append((d, 1))
            elif g and (box is None or np.hypot(d.center[0] - box[0] - box[2] / 2, d.center[1]
                                                - box[1] - box[2] / 2) > OFF_FACE * box[2]):
                chosen.append((d, 0))
        return chosen
    return box_rows(det, pictures, label, sides, config)


def training_rows(det, faces, sides=SIDES, say=log):
    """(features (n, k, T, T, BINS) float32, labels (n,) int8, counts {name: (positives,
    negatives)}) of every example (see the module docstring)."""
    t0 = time.process_time()
    parts, counts = [], {}
    photos = [(g, np.asarray(p, np.float64)[CORNERS], face_box(w)) for g, p, w in faces]
    turned = [(g, np.asarray(p, np.float64)[CORNERS], face_box(w))
              for g, p, w in turned_faces(faces[::TURNED], ANGLE)]
    free = free_pictures(faces)
    loose = Detector(det.arrays, det.meta)
    loose.hog_t_ = det.hog_t_ - FREE_DROP
    for name, pictures, search, config in (
            ("photos", photos, det, LOOSE), ("turned", turned, det, LOOSE),
            ("face_free", [(g, None, None) for g in free], loose, FREE_LOOSE)):
        X, y, counts[name] = lone_rows(search, pictures, sides, config)
        parts.append((X, y))
        say(f"{name}: {len(pictures)} pictures, {counts[name]} "
            f"({time.process_time() - t0:.0f} s CPU)")
    X = random_boxes(free, np.random.default_rng(SEED), sides=sides)
    parts.append((X, np.zeros(len(X), np.int8)))
    counts["random"] = (0, len(X) // 2)
    say(f"random: {counts['random']} ({time.process_time() - t0:.0f} s CPU)")
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
            counts)


def main(argv=None):
    ap = fit_arguments("python -m core.training.hog_lone", __doc__, C, THRESHOLD,
                       "the score below which a lone face is left out", "200 photos (a check)")
    ap.add_argument("--from-rows", default=None, metavar="NPZ",
                    help="fit on examples saved by --rows instead of searching again")
    args = ap.parse_args(argv)
    fit = calibration_split()[0]
    records = fit[:200] if args.quick else fit
    t0 = time.process_time()
    if args.from_rows:
        rows = np.load(args.from_rows)
        X, y, counts = rows["X"], rows["y"], {"from_rows": args.from_rows}
    else:
        from ..detection.detection import load_detector
        det = load_detector()
        with constants(dict(WITHOUT_CONTEXT, HOG_LONE=None)):   # boxes without both stages
            X, y, counts = training_rows(det, load_faces(records))
    if args.rows:
        np.savez(args.rows, X=X, y=y)
    meta = {"format_version": FORMAT,
            "data": f"faces68 training people less the calibration people ({len(records)} "
                    "photos of calibration_split()[0]), their face-free crops; the shipped "
                    "detector.npz's HOG path's boxes on them (see core.training.hog_lone)",
            "command": LONE_COMMAND + (" --quick" if args.quick else "")
            + (f" --C {args.C:g}" if args.C != C else "")
            + (f" --threshold {args.threshold:g}" if args.threshold != THRESHOLD else ""),
            "settings": {"sides": list(SIDES), "C": args.C, "train_lone": list(TRAIN_LONE),
                         "angle": ANGLE, "turned": TURNED, "off_face": OFF_FACE,
                         "free_drop": FREE_DROP, "random": RANDOM, "seed": SEED,
                         "threshold": args.threshold,
                         "loose": {"threshold": LOOSE.threshold,
                                   "copies_below": LOOSE.copies_below,
                                   "copies_threshold": LOOSE.copies_threshold}}}
    path, metrics = fit_and_save("hog_lone", X, y, counts, args.C, args.threshold, meta,
                                 args.out, t0)
    log(f"wrote {path}: {json.dumps(metrics)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
