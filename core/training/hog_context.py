"""Train the HOG path's context stage (``core.detection.hog_context``) and write
core/weights/hog_context.npz/.json: ``OMP_NUM_THREADS=1 python -m core.training.hog_context``.

Data (read in place from ../shared/data, never copied): the faces68 training people less the
calibration people (``calibration_split()[0]``, as ``core.training.hog_detector`` splits
them; the calibration and validation people are never read here).  Every example is a box
(x, y, side, side), original px, with an angle (degrees; a box a turned copy found), and its
features are ``ContextModel.features``' (the HOG cells of the squares SIDES times the box's
side about its centre), each also mirrored:

- positives: the boxes of the shipped HOG path (``Detector.detect`` with LOOSE: threshold
  0.02, the copies searched always, at 0.02) that hold a training photo's annotated face
  (its six eye and mouth corners), and those that hold the small face of a composite
  (``core.training.hog_evaluation.composites`` over the training people, TRIES tries, seeded
  by SEED, half pasted with a blended edge, half with a hard one: FEATHERS);
- negatives: the boxes of the same searches that TRAIN_GATE names (a non-first face of
  decision below 0.5, at most as large as a more probable face of p >= 0.1 and within 1.5
  of its sides: a looser place than the run-time gate, ``hog_context.GATE``) and that hold
  no annotated face (ears, the side of the head, hair, collar, background beside the face);
  squares placed by the annotation (:func:`placed_negatives`: ears and the sides of the
  head, hair above, collar below, PLACED a face); and decoys (DECOY_TRIES composites whose
  pasted square is a training photo's square away from its face, pasted as the faces are,
  so that the paste's blended edge is in both classes): the boxes there that TRAIN_GATE
  names and that hold neither the photo's face nor any part of it, and the decoy's own
  square.

The classifier: an L2-regularised logistic regression (scikit-learn, lbfgs, C, balanced
classes) on the flattened features; its log-odds is the context score.  The threshold below
which a gated face is left out is chosen on the calibration people (THRESHOLD;
docs/detection.md, session 19) and written with the weights.  Seeded; single-threaded.
"""

import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np

from ..detection import hog
from ..detection.detection import Detection, DetectionConfig, load_detector
from ..detection.hog_context import COMMAND, FORMAT, ContextModel, gated
from ..detection.proposals import Pyramid
from ..io.storage import save_weights
from .datasets import calibration_split
from .detector_common import CORNERS, WITHOUT_CONTEXT, constants, load_faces, log
from .hog_detector import _part_negatives, ear_negatives, face_box, head_negatives
from .hog_evaluation import composites, holds_turned

__all__ = ["SIDES", "C", "FEATHERS", "TRIES", "DECOY_TRIES", "SEED", "TRAIN_GATE", "LOOSE",
           "PLACED", "THRESHOLD", "example_features", "box_rows", "search_rows", "placed_negatives",
           "decoy_donors", "training_rows", "fit_context", "fit_arguments", "fit_and_save",
           "main"]

#: The squares' sides, multiples of the box side (hog.square_features grows each by
#: hog.CONTEXT): the box itself and its surroundings.
SIDES = (1.0, 2.0)
#: The logistic regression's C (chosen on the calibration people among 0.01, 0.1, 1 and 10:
#: docs/detection.md, session 19).
C = 1.0
#: The composites' pastes (``hog_evaluation.paste_weight``'s feather, 0: a hard edge): the
#: tries (and the decoy tries) are shared among them, each its own seed (SEED + 10 k, decoys
#: SEED + 10 k + 1), so that neither paste's edge tells a face: the decoys carry it too.
FEATHERS = (0.3, 0.0)
#: Composite tries (small training faces beside a training face) and decoy tries.
TRIES = 4000
DECOY_TRIES = 3000
#: The seed of every draw.
SEED = 19
#: The place the training negatives come from (share, reach, below, confident; see the
#: module docstring): looser than the run-time gate.
TRAIN_GATE = (1.0, 1.5, 0.5, 0.1)
#: The search the examples come from.
LOOSE = DetectionConfig(proposals="hog", threshold=0.02, copies_below=1.01,
                        copies_threshold=0.02)
#: Placed negatives a face, by kind in turn (ears, sides of the head, hair, collar).
PLACED = 6
#: The threshold on the context score written with the weights: chosen on the calibration
#: people (docs/detection.md, session 19) as the highest of -3, -2.5, ..., 0 at which no
#: calibration face (image only, with the copies, turned 25 degrees) and no composite's small
#: face (hard and blended pastes) is lost at p >= 0.1, 0.2, 0.5 (-0.5), less one step.
THRESHOLD = -1.0


def _model(sides=SIDES):
    T = hog.TEMPLATE
    return ContextModel({"w": np.zeros((len(sides), T, T, hog.BINS), np.float32), "b": 0.0,
                         "sides": np.array(sides), "threshold": 0.0})


def example_features(pyramid, boxes, sides=SIDES):
    """(2 m, k, T, T, BINS) float32 features of detections ``boxes`` (m) and of the same
    mirrored (the first m as they are)."""
    model = _model(sides)
    if not boxes:
        return np.zeros((0, len(sides), hog.TEMPLATE, hog.TEMPLATE, hog.BINS), np.float32)
    return np.concatenate([model.features(pyramid, boxes),
                           model.features(pyramid, boxes, mirror=True)])


def box_rows(det, pictures, label, sides=SIDES, config=LOOSE):
    """(features, labels, counts (positives, negatives)) of the HOG path's boxes on
    ``pictures`` (tuples whose first item is the grey picture), searched with ``config``:
    ``label(picture, found)`` gives the [(Detection, 1 or 0)] of the boxes ``found`` to
    learn from; each as it is and mirrored (:func:`example_features`)."""
    X, y = [], []
    pos = neg = 0
    for picture in pictures:
        grey = picture[0]
        chosen = label(picture, det.detect(grey, config))
        if chosen:
            take, labels = [d for d, _ in chosen], [v for _, v in chosen]
            X.append(example_features(Pyramid(grey), take, sides))
            y += labels * 2
            pos += sum(labels)
            neg += len(labels) - sum(labels)
    T = hog.TEMPLATE
    X = np.concatenate(X) if X else np.zeros((0, len(sides), T, T, hog.BINS), np.float32)
    return X, np.array(y, np.int8), (pos, neg)


def search_rows(det, pictures, sides=SIDES, config=LOOSE, gate=TRAIN_GATE, decoy=False):
    """(features, labels, counts) of the HOG path's boxes on ``pictures`` [(grey, corners of
    the face to find (6, 2) or None, corners of the faces not to find [(6, 2)])]: positives
    the boxes that hold the first corners, negatives the gated ones (``gate``) that hold
    none of them; ``decoy``: the first corners are a decoy's (its boxes are negatives)."""
    def label(picture, found):
        _, target, others = picture
        chosen = []
        for d, g in zip(found, gated(found, gate)):
            hit = target is not None and holds_turned(d, target)
            other = any(holds_turned(d, o) for o in others)
            if hit and not decoy:
                chosen.append((d, 1))
            elif g and not other:
                chosen.append((d, 0))
        return chosen
    return box_rows(det, pictures, label, sides, config)


def placed_negatives(faces, rng, per_face=PLACED, sides=SIDES):
    """Features (2 n, k, T, T, BINS) of boxes placed by the annotation on each training head
    (``per_face`` a face, the kinds in turn): ear-sized boxes on the ears
    (``hog_detector.ear_negatives``' squares), the side of the head and the hair above
    (``hog_detector.head_negatives``' squares shrunk to 0.35-0.75 of their side), and the
    collar (boxes of 0.3-0.7 face box sides centred 0.55-0.95 sides below the chin, point 8
    of the 68, +-0.4 sides sideways)."""

    def collar(rng, kind, p68, box, across, down):
        side = box[2]
        c2 = (np.asarray(p68[8], np.float64) + down * rng.uniform(0.55, 0.95) * side
              + across * rng.uniform(-0.4, 0.4) * side)
        return c2, side * rng.uniform(0.3, 0.7)

    per = max(per_face // 3, 1)
    squares = [ear_negatives(faces, rng, per, windows=True)[1:3],
               head_negatives(faces, rng, per, windows=True)[1:3],
               _part_negatives(faces, rng, per, 1, collar, True)[1:3]]
    shrink = [np.ones(len(squares[0][0])), rng.uniform(0.35, 0.75, len(squares[1][0])),
              np.ones(len(squares[2][0]))]
    X = []
    for f, (grey, _, _) in enumerate(faces):
        boxes = []
        for (where, owner), k in zip(squares, shrink):
            for (cx, cy, s), o, q in zip(where, owner, k):
                if o == f:
                    s = s * q
                    boxes.append(Detection((cx - s / 2, cy - s / 2, s, s), 0.0, 0.0))
        if boxes:
            X.append(example_features(Pyramid(grey), boxes, sides))
    return np.concatenate(X)


def decoy_donors(faces, rng):
    """[(grey, p68 moved, window moved)] of ``faces``: each photo with its face's annotation
    moved by 0.8-1.4 face box sides to the left or right (the ear, the side of the head,
    the background beyond) or 0.8-1.1 up (the hair), so that ``composites`` pastes a square
    away from the face."""
    out = []
    for grey, p68, window in faces:
        side = face_box(window)[2]
        if rng.integers(3) < 2:
            shift = np.array([rng.choice([-1, 1]) * rng.uniform(0.8, 1.4), 0.0]) * side
        else:
            shift = np.array([0.0, -rng.uniform(0.8, 1.1)]) * side
        out.append((grey, np.asarray(p68, np.float64) + shift,
                    np.asarray(window, np.float64) + [shift[0], shift[1], 0.0]))
    return out


def training_rows(det, faces, sides=SIDES, tries=TRIES, decoys=DECOY_TRIES, seed=SEED,
                  feathers=FEATHERS, say=log):
    """(features (n, k, T, T, BINS) float32, labels (n,) int8, counts {name: (positives,
    negatives)}) of every example (see the module docstring)."""
    rng = np.random.default_rng(seed)
    parts, counts = [], {}
    photos = [(g, np.asarray(p, np.float64)[CORNERS], []) for g, p, _ in faces]
    t0 = time.process_time()
    X, y, counts["photos"] = search_rows(det, photos, sides)
    parts.append((X, y))
    say(f"photos: {counts['photos']} ({time.process_time() - t0:.0f} s CPU)")
    pics = [p for k, f in enumerate(feathers)
            for p in composites(faces, tries // len(feathers), seed + 10 * k, feather=f)]
    X, y, counts["composites"] = search_rows(det, [(g, s, [b]) for g, s, b in pics], sides)
    parts.append((X, y))
    counts["composite_pictures"] = len(pics)
    say(f"composites: {len(pics)} pictures, {counts['composites']} "
        f"({time.process_time() - t0:.0f} s CPU)")
    donors = decoy_donors(faces, rng)
    pics = [p for k, f in enumerate(feathers)
            for p in composites(faces, decoys // len(feathers), seed + 10 * k + 1, feather=f,
                                donors=donors)]
    X, y, c = search_rows(det, [(g, s, [b]) for g, s, b in pics], sides, decoy=True)
    own = []
    for g, s, _ in pics:    # the decoy's own square: the box the moved corners' face box is
        lo, hi = s.min(0), s.max(0)
        c2, side = (lo + hi) / 2, 1.6 * float(max(hi - lo))
        own.append(example_features(Pyramid(g), [Detection((c2[0] - side / 2, c2[1] - side / 2,
                                                            side, side), 0.0, 0.0)], sides))
    parts += [(X, y), (np.concatenate(own), np.zeros(2 * len(own), np.int8))]
    counts["decoys"] = (c[0], c[1] + len(own))
    counts["decoy_pictures"] = len(pics)
    say(f"decoys: {len(pics)} pictures, {counts['decoys']} ({time.process_time() - t0:.0f} s CPU)")
    X = placed_negatives(faces, rng, sides=sides)
    parts.append((X, np.zeros(len(X), np.int8)))
    counts["placed"] = (0, len(X) // 2)
    say(f"placed: {len(X) // 2} ({time.process_time() - t0:.0f} s CPU)")
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
            counts)


def fit_context(X, y, C_=C):
    """(w (k, T, T, BINS) float32, b float, the scikit-learn model) of the logistic
    regression on features X (n, k, T, T, BINS), labels y (n,)."""
    from sklearn.linear_model import LogisticRegression
    model = LogisticRegression(C=C_, max_iter=5000, class_weight="balanced")
    model.fit(X.reshape(len(X), -1).astype(np.float64), y)
    return model.coef_[0].reshape(X.shape[1:]).astype(np.float32), \
        float(model.intercept_[0]), model


def fit_arguments(prog, doc, C_, threshold, threshold_help, quick_help):
    """The argparse parser of a training of this classifier form (``prog``, its module's
    ``doc``): --out, --C (default ``C_``), --threshold (``threshold``), --rows, --quick."""
    ap = argparse.ArgumentParser(prog=prog, description=doc.split("\n")[0])
    ap.add_argument("--out", default=None, help="weights directory (default core/weights)")
    ap.add_argument("--C", type=float, default=C_, help="the logistic regression's C")
    ap.add_argument("--threshold", type=float, default=threshold, help=threshold_help)
    ap.add_argument("--rows", default=None, metavar="NPZ",
                    help="also save the examples (features, labels) here (scratch)")
    ap.add_argument("--quick", action="store_true", help=quick_help)
    return ap


def fit_and_save(name, X, y, counts, C_, threshold, meta, out=None, t0=None):
    """Fit :func:`fit_context` on features X (n, k, T, T, BINS), labels y (n,) and write
    core/weights/``name``.npz + .json (or into ``out``): the arrays w, b, sides and
    threshold, ``meta`` with the training's metrics added (counts: {source: (positives,
    negatives)}; t0: the process time the search began, for its CPU seconds).  Returns
    (path, metrics)."""
    w, b, _ = fit_context(X, y, C_)
    s = X.reshape(len(X), -1).astype(np.float64) @ w.astype(np.float64).ravel() + b
    metrics = {"examples": int(len(y)), "positives": int(y.sum()),
               "counts_positives_negatives": {k: list(v) if isinstance(v, tuple) else v
                                              for k, v in counts.items()},
               "training_accuracy": round(float(((s >= 0) == (y == 1)).mean()), 4),
               "training_faces_below_threshold": round(float((s[y == 1] < threshold)
                                                             .mean()), 4),
               "training_others_below_threshold": round(float((s[y == 0] < threshold)
                                                              .mean()), 4),
               "cpu_seconds": round(time.process_time() - (t0 or 0.0), 1)}
    kwargs = {"directory": out} if out else {}
    path = save_weights(name, {"w": w, "b": np.float32(b), "sides": np.array(SIDES),
                               "threshold": np.float32(threshold)},
                        dict(meta, metrics=metrics), **kwargs)
    return path, metrics


def main(argv=None):
    ap = fit_arguments("python -m core.training.hog_context", __doc__, C, THRESHOLD,
                       "the context score below which a gated face is left out",
                       "200 photos, 300 tries (a check)")
    args = ap.parse_args(argv)
    fit = calibration_split()[0]
    records = fit[:200] if args.quick else fit
    faces = load_faces(records)
    det = load_detector()
    tries, decoys = (300, 200) if args.quick else (TRIES, DECOY_TRIES)
    t0 = time.process_time()
    with constants(WITHOUT_CONTEXT):          # the boxes it learns on: without itself
        X, y, counts = training_rows(det, faces, tries=tries, decoys=decoys)
    if args.rows:
        np.savez(args.rows, X=X, y=y)
    meta = {"format_version": FORMAT,
            "data": f"faces68 training people less the calibration people ({len(records)} "
                    "photos of calibration_split()[0]); the shipped detector.npz's HOG path's "
                    "boxes on them and on composites of them (see core.training.hog_context)",
            "command": COMMAND + (" --quick" if args.quick else "")
            + (f" --C {args.C:g}" if args.C != C else "")
            + (f" --threshold {args.threshold:g}" if args.threshold != THRESHOLD else ""),
            "settings": {"sides": list(SIDES), "C": args.C, "feathers": list(FEATHERS),
                         "tries": tries, "decoy_tries": decoys, "seed": SEED,
                         "train_gate": list(TRAIN_GATE), "placed": PLACED,
                         "threshold": args.threshold,
                         "loose": {"threshold": LOOSE.threshold, "copies_below": LOOSE.copies_below,
                                   "copies_threshold": LOOSE.copies_threshold}}}
    path, metrics = fit_and_save("hog_context", X, y, counts, args.C, args.threshold, meta,
                                 args.out, t0)
    log(f"wrote {path}: {json.dumps(metrics)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
