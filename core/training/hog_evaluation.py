"""The HOG path on the calibration people, end to end: ``python -m core.training.hog_evaluation``.

The evaluation on which the HOG proposal stage's settings are chosen (docs/detection.md, issue
19): ``Detector.detect`` on each calibration photo (the faces68 training people's
"likeness-calibration" split, as ``core.training.hog_detector`` makes it; the validation people
are never read) with ``DetectionConfig(proposals="hog", roll_angles=(), mirror=False)`` unless
``--copies``; at each threshold t the share of faces found (a box of p >= t holds the face's six
eye and mouth corners, ``core.training.face_boxes.box_holds``), the share whose most probable
box holds them (best face) and the boxes of p >= t that hold no face, per photo (each photo has
one annotated face), of them those on the annotated head (:func:`on_head`: ears, hair, neck).

Module constants of ``core.detection.hog_proposals`` (``HOG_REACH``, ``HOG_CLIMB``, ...) can be
set for a run (``--set NAME=VALUE``), and ``--weights DIR`` reads another detector.npz, so that
a variant is judged by the same numbers as the shipped file.  ``--roll DEG`` turns each
calibration photo by DEG degrees in the image plane (one way and the other in turn, as
bench/detection.py turns the held-out photos; :func:`turned_faces`) and searches it with the
default copies (mirror image, turned copies): the faces that only a turned copy finds, at
its threshold ``copies_threshold``.  ``--split-cv D,D,...`` chooses the split decision of a
file with a re-scorer (``core.training.hog_detector --platt-split``) by 5-fold
cross-validation over the calibration people, by person (:func:`split_validation`).
``--composites N`` searches N pictures each made of a calibration photo with a second
calibration face pasted small close beside its face (:func:`composites`): whether a rule that
leaves boxes out (``--set HOG_BESIDE=...``) loses a real small face beside a big one, which
the calibration photos, one annotated face each, cannot show (``--feather F``: the second face
blended in, :func:`paste_weight`, instead of pasted with a hard edge).  The HOG path's context
stage is set as the other constants: on by default since session 19, ``--set
HOG_CONTEXT=None`` off; so is the convolutional verifier (session 21), ``--set HOG_CNN=None``
off (``--cnn DIR``: a candidate's file from DIR).  The HOG path takes its own second look
below its filter threshold where it finds no face of ``DetectionConfig.second_look`` (the
default since session 25, ``second_look_after=("haar", "hog_below")``);
``--hog-second-look`` gives it the numpy cascade's instead (``("haar", "hog")``; session
24), ``--hog-second-look none`` none (``("haar",)``, the HOG path before session 25).
"""

import argparse
import hashlib
import json
import sys
import time
from dataclasses import replace

import numpy as np

from ..detection.crop import rotation
from ..detection.detection import DetectionConfig, Detector, load_detector, with_hog_look
from ..detection.scoring import READ_VERSIONS, REMAKE
from ..io.storage import load_weights
from .datasets import calibration_split
from ..detection.scoring import WINDOW
from .detector_common import (CORNERS, add_hog_look_argument, constant_setting, constants,
                              face_window, load_faces, log)
from .face_boxes import box_holds
from .hog_detector import face_box, platt_rows, rolled_view
from .detector_common import fit_platt_features

__all__ = ["calibration_records", "evaluate", "summary", "constants", "on_head",
           "turned_faces", "holds_turned", "split_validation", "choose_split", "composites",
           "composite_summary", "paste_weight", "paste", "main"]

#: The thresholds reported (the detector's 0.1 and the copies' 0.5 among them).
THRESHOLDS = (0.1, 0.2, 0.5, 0.7)
#: A wrong box is on the annotated head when its centre lies within HEAD_REACH face box
#: sides of the face box's centre and its side is HEAD_SIZES times the face box's (the ears'
#: wrong boxes are 0.2-0.5 of it).
HEAD_REACH = 1.5
HEAD_SIZES = (0.15, 2.0)


def on_head(box, window):
    """Whether a detection box (x, y, w, h), original px, lies on the annotated head of face
    window (x0, y0, side) (``core.training.hog_detector.face_box``'s box): its centre within
    HEAD_REACH box sides of the face box's centre, its side HEAD_SIZES times the face box's
    (an ear, the hair, the neck, a part of the face; also a second face close beside it)."""
    x, y, side = face_box(window)
    bx, by, bw, bh = box
    d = np.hypot(bx + bw / 2 - x - side / 2, by + bh / 2 - y - side / 2)
    lo, hi = HEAD_SIZES
    return bool(d <= HEAD_REACH * side and lo <= max(bw, bh) / side <= hi)


def calibration_records(quick=False):
    """The calibration people's faces68 records (522 faces; 60 with ``quick``), as the
    detector's training commands split them."""
    calib = calibration_split()[1]
    return calib[:60] if quick else calib


def turned_faces(faces, angle):
    """[(grey, p68, window)] of faces [(grey, p68, window)] turned by +angle and -angle
    degrees in turn (the first +angle) about the mean of the 68 points (a face rolled that
    much more; bench/roll.py's ``turn``, ``hog_detector.rolled_view``), each on a canvas that
    holds all of it (the rest black, where bench/roll.py's is mid-grey), the points turned
    with it and the upright window of those points
    (``face_window``; for :func:`on_head` only)."""
    out = []
    for i, (grey, p68, window) in enumerate(faces):
        turned, points = rolled_view(grey, p68, angle if i % 2 == 0 else -angle)
        x0, y0, S = face_window(points)
        out.append((turned, points, np.array([x0, y0, WINDOW * S])))
    return out


def holds_turned(detection, points):
    """Whether a detection (turned by its angle) holds the six corners ``points`` (6, 2), as
    box_holds judges an upright one (bench/roll.py's ``holds``)."""
    x, y, w, h = detection.box
    centre = np.array([x + w / 2, y + h / 2])
    return box_holds(detection.box, (np.asarray(points) - centre) @ rotation(detection.angle)
                     + centre)


def evaluate(det, faces, config=DetectionConfig(proposals="hog", roll_angles=(), mirror=False)):
    """Per face [(probability of the best box holding the face (0 if none), probability of
    the most probable box (0 if none), whether that box holds the face, probabilities (k,) of
    the boxes holding no face, whether each of those is :func:`on_head` (k,))] of
    ``det.detect`` on faces [(grey, p68, window)] with ``config``'s threshold set to 0 (every
    scored box)."""
    loose = replace(config, threshold=0.0)
    out = []
    for grey, p68, window in faces:
        dets = det.detect(grey, loose)
        ok = [holds_turned(d, p68[CORNERS]) for d in dets]
        hit = max([d.score for d, o in zip(dets, ok) if o], default=0.0)
        top = dets[0].score if dets else 0.0
        wrong = np.array([d.score for d, o in zip(dets, ok) if not o])
        head = np.array([on_head(d.box, window) for d, o in zip(dets, ok) if not o], bool)
        out.append((hit, top, bool(dets and ok[0]), wrong, head))
    return out


def summary(per_face, thresholds=THRESHOLDS):
    """{str(t): {found, best_face, wrong_per_photo[, wrong_on_head_per_photo]}} of
    :func:`evaluate`'s records: found = share of faces with a box of p >= t holding them,
    best_face = share whose most probable box holds them and has p >= t, wrong_per_photo =
    boxes of p >= t holding no face, per photo; wrong_on_head_per_photo (when the records
    have their fifth entry) those of them on the annotated head."""
    n = max(len(per_face), 1)
    out = {}
    for t in thresholds:
        found = sum(r[0] >= t for r in per_face)
        best = sum(r[2] and r[1] >= t for r in per_face)
        wrong = sum(int((r[3] >= t).sum()) for r in per_face)
        out[str(t)] = {"found": round(found / n, 4), "best_face": round(best / n, 4),
                       "wrong_per_photo": round(wrong / n, 4)}
        if per_face and all(len(r) > 4 for r in per_face):
            head = sum(int(((r[3] >= t) & r[4]).sum()) for r in per_face)
            out[str(t)]["wrong_on_head_per_photo"] = round(head / n, 4)
    return out


def composites(faces, tries, seed=19, shares=(0.4, 0.75), reach=(0.6, 1.0), feather=0.0,
               donors=None):
    """[(picture (H, W) float32, the small face's six corners (6, 2), the big face's (6, 2))]
    of up to ``tries`` draws: a calibration photo (the big face) with another calibration
    face (its face box grown 1.4 times) resized so that its box side is a share (uniform in
    ``shares``) of the big face's and pasted with its box centre a distance (uniform in
    ``reach``, big face box sides) to the left or right of the big face's box centre and 0.1
    sides below it; a draw is dropped when the pasted square would be cut by the picture's
    border by more than a fifth, the small face's corners would leave the picture or the big
    face's would be covered.  Seeded (``seed``).  ``feather`` > 0 blends the pasted square
    in (:func:`paste`: its weight falls from 1 to 0 over the outer ``feather`` of the
    distance from the small face's centre to the square's edge, and as far inside a
    border where the donor photo cut it) instead of pasting it with a hard edge (0, as
    session 18's check).  ``donors`` [(grey, p68, window)]: the pasted faces are drawn from
    these instead of ``faces`` (another draw order; the trainer's decoys, a square of a
    photo away from its face, come this way: ``core.training.hog_context``)."""
    import cv2
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(tries):
        if donors is None:
            i, j = rng.choice(len(faces), 2, replace=False)
            (gi, pi, wi), (gj, pj, wj) = faces[i], faces[j]
        else:
            i, j = rng.integers(len(faces)), rng.integers(len(donors))
            (gi, pi, wi), (gj, pj, wj) = faces[i], donors[j]
        fi, fj = face_box(wi), face_box(wj)
        share, dist, side = rng.uniform(*shares), rng.uniform(*reach), rng.choice([-1, 1])
        scale = share * fi[2] / fj[2]
        cj, half = np.array([fj[0] + fj[2] / 2, fj[1] + fj[2] / 2]), 0.7 * fj[2]
        x0, y0 = int(max(cj[0] - half, 0)), int(max(cj[1] - half, 0))
        x1, y1 = int(min(cj[0] + half, gj.shape[1])), int(min(cj[1] + half, gj.shape[0]))
        crop = cv2.resize(np.asarray(gj[y0:y1, x0:x1], np.float32), None, fx=scale, fy=scale,
                          interpolation=cv2.INTER_AREA)
        target = np.array([fi[0] + fi[2] / 2, fi[1] + fi[2] / 2]) + [side * dist * fi[2],
                                                                      0.1 * fi[2]]
        off = (cj - [x0, y0]) * scale
        px, py = int(round(target[0] - off[0])), int(round(target[1] - off[1]))
        canvas = np.asarray(gi, np.float32).copy()
        (H, W), (ch, cw) = canvas.shape, crop.shape
        ax0, ay0, ax1, ay1 = max(px, 0), max(py, 0), min(px + cw, W), min(py + ch, H)
        if ax1 - ax0 < 0.8 * cw or ay1 - ay0 < 0.8 * ch:
            continue
        weight = paste_weight(crop.shape, off, half * scale, (x0 > 0, y0 > 0,
                              x1 < gj.shape[1], y1 < gj.shape[0]), feather)
        paste(canvas, crop, weight, px, py, (ax0, ay0, ax1, ay1))
        small = (np.asarray(pj, np.float64)[CORNERS] - [x0, y0]) * scale + [px, py]
        big = np.asarray(pi, np.float64)[CORNERS]
        if not ((small >= 0).all() and (small[:, 0] < W).all() and (small[:, 1] < H).all()):
            continue
        if ((big[:, 0] >= ax0) & (big[:, 0] < ax1) & (big[:, 1] >= ay0) &
                (big[:, 1] < ay1)).any():
            continue
        out.append((canvas, small, big))
    return out


def paste_weight(shape, centre, half, uncut, feather):
    """The weight (h, w) float32 of a pasted square of ``shape`` (h, w) whose face centre is
    ``centre`` (x, y) and half-side ``half``, px of the square: 1 everywhere with ``feather``
    0; else 1 within (1 - feather) half of the centre, falling to 0 at half (a raised
    cosine), and likewise within feather half of each border the donor photo cut (``uncut``
    (left, top, right, bottom) False there; True: the square's own edge, already at the
    round fall)."""
    h, w = shape
    if feather <= 0:
        return np.ones((h, w), np.float32)
    X, Y = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    ramp = np.clip((1.0 - np.hypot(X - centre[0], Y - centre[1]) / half) / feather, 0, 1)
    for cut, dist in zip(uncut, (X, Y, w - X, h - Y)):
        if not cut:
            ramp = np.minimum(ramp, np.clip(dist / (feather * half), 0, 1))
    return (0.5 - 0.5 * np.cos(np.pi * ramp)).astype(np.float32)


def paste(canvas, crop, weight, px, py, area):
    """Paste ``crop`` (h, w) with ``weight`` (h, w) into ``canvas`` (H, W) in place, its
    top-left corner at (px, py), within ``area`` (x0, y0, x1, y1) of the canvas."""
    ax0, ay0, ax1, ay1 = area
    part = np.s_[ay0 - py:ay1 - py, ax0 - px:ax1 - px]
    a = weight[part]
    canvas[ay0:ay1, ax0:ax1] = a * crop[part] + (1 - a) * canvas[ay0:ay1, ax0:ax1]


def composite_summary(det, pictures, config, thresholds=THRESHOLDS):
    """{str(t): {small_found, big_found, wrong_per_picture}} of ``det.detect`` (``config``,
    threshold 0) on :func:`composites`' pictures: the shares of pictures with a box of p >= t
    holding the small face's corners, the big face's, and the boxes of p >= t holding
    neither, per picture."""
    loose = replace(config, threshold=0.0)
    rows = []
    for grey, small, big in pictures:
        rows.append([(d.score, box_holds(d.box, small), box_holds(d.box, big))
                     for d in det.detect(grey, loose)])
    n = max(len(rows), 1)
    return {str(t): {"small_found": round(sum(any(p >= t and s for p, s, _ in r)
                                                  for r in rows) / n, 4),
                     "big_found": round(sum(any(p >= t and b for p, _, b in r)
                                                for r in rows) / n, 4),
                     "wrong_per_picture": round(sum(sum(p >= t and not (s or b)
                                                        for p, s, b in r) for r in rows) / n, 4)}
            for t in thresholds}


def _remembered(det):
    """``det`` with its ``hog_candidates`` remembered per image and search size (they do not
    depend on Platt's sigmoids, which :func:`split_validation` refits): the same rows, each
    image searched once."""
    found, search = {}, det.hog_candidates

    def candidates(grey, config, pyramid=None):
        g = np.ascontiguousarray(grey)
        key = (hashlib.sha1(g.tobytes()).hexdigest(), g.shape, str(g.dtype), config.min_face,
               config.min_face_fraction, config.max_face)
        if key not in found:
            found[key] = search(grey, config, pyramid)
        return found[key]

    det.hog_candidates = candidates
    return det


def person_folds(records, k=5):
    """The fold (0..k-1) of each record: its person's place among the sorted people, mod k."""
    people = sorted({r.person for r in records})
    fold = {p: i % k for i, p in enumerate(people)}
    return np.array([fold[r.person] for r in records])


def split_validation(det, records, faces, splits, k=5, say=log):
    """{split: {"image", "copies", "turned": :func:`summary`}} of the HOG probability with
    the four-input sigmoid at decisions >= split and the re-scorer's below it, by k-fold
    cross-validation over the people of ``records`` (:func:`person_folds`): both sigmoids
    refitted on the other folds' rows as ``core.training.hog_detector.calibrate`` fits them
    (the four-input one after the inside rule with the placeholder sigmoid, the re-scorer's
    on every scored proposal), each fold's photos then searched end to end as they are
    (image only), with the default copies, and turned by +-25 degrees (:func:`turned_faces`).
    ``det`` must have a re-scorer (its file's split, if any, is replaced)."""
    if det.hog_rescore_ is None:
        raise SystemExit("--split-cv needs a file with a re-scorer (hog_detector --rescore-c)")
    drop = ("hog_rescore_w", "hog_rescore_b", "hog_rescore_sides", "platt_hog_high",
            "hog_platt_split", "hog_floor")
    plain = Detector({**{n: v for n, v in det.arrays.items() if n not in drop},
                      "platt_hog": np.array((-1e-3, 0.0, 0.0, 0.0), np.float32)}, det.meta)
    image = DetectionConfig(proposals="hog", roll_angles=(), mirror=False)
    F4, y4, o4 = platt_rows(_remembered(plain), faces, image)
    det = _remembered(det)
    F5, y5, o5 = platt_rows(det, faces, image, every=True)
    fold = person_folds(records, k)
    runs = (("image", image, faces), ("copies", DetectionConfig(proposals="hog"), faces),
            ("turned", DetectionConfig(proposals="hog"), turned_faces(faces, 25.0)))
    per = {s: {name: [None] * len(faces) for name, _, _ in runs} for s in splits}
    for j in range(k):
        four = fit_platt_features(F4[fold[o4] != j], y4[fold[o4] != j])
        five = fit_platt_features(F5[fold[o5] != j], y5[fold[o5] != j])
        det.platt_hog_, det.platt_hog_response_ = tuple(five[:3]), five[3]
        det.platt_hog_rescore_, det.platt_hog_high_ = five[4], tuple(four)
        mine = np.nonzero(fold == j)[0]
        for split in splits:
            det.hog_platt_split_ = float(split)
            for name, config, data in runs:
                for i, r in zip(mine, evaluate(det, [data[i] for i in mine], config)):
                    per[split][name][i] = r
        say(f"fold {j + 1} of {k}: {len(mine)} photos")
    return {s: {name: summary(v) for name, v in runs_.items()} for s, runs_ in per.items()}


def choose_split(table):
    """The split of :func:`split_validation`'s table with the most faces found and found as
    the best face at p >= 0.1 and 0.5 over its three runs, then the fewest wrong boxes at
    0.1, then at 0.5 (then the lowest split)."""
    def key(split):
        rows = table[split].values()
        faces = sum(f[t]["found"] + f[t]["best_face"] for f in rows for t in ("0.1", "0.5"))
        return (-round(faces, 6), round(sum(f["0.1"]["wrong_per_photo"] for f in rows), 6),
                round(sum(f["0.5"]["wrong_per_photo"] for f in rows), 6), split)
    return min(table, key=key)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m core.training.hog_evaluation",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--weights", default=None, help="weights directory (default core/weights)")
    ap.add_argument("--set", type=constant_setting, action="append", default=[],
                    metavar="NAME=VALUE", help="a core.detection.hog_proposals constant")
    ap.add_argument("--cnn", default=None, metavar="DIR",
                    help="read the verifier (--set HOG_CNN=...) from DIR/face_cnn.npz")
    ap.add_argument("--copies", action="store_true",
                    help="the default copies (mirror image, turned copies) as well")
    ap.add_argument("--roll", type=float, default=0.0,
                    help="turn the photos by this many degrees (+ and - in turn) and search "
                         "them with the default copies (0: as they are)")
    ap.add_argument("--copies-threshold", type=float, default=None, metavar="P",
                    help="DetectionConfig.copies_threshold for the copies (default: its "
                         "default; a diagnostic of the copies' threshold, with --copies or "
                         "--roll)")
    ap.add_argument("--split-cv", default=None, metavar="D,D,...",
                    help="choose the split decision of a file with a re-scorer among these "
                         "by 5-fold cross-validation over the calibration people, by person "
                         "(image only, with the copies and turned by 25 degrees)")
    ap.add_argument("--composites", type=int, default=0, metavar="N",
                    help="search N tries of pictures with a second calibration face pasted "
                         "small beside the face (composites; 0: none)")
    ap.add_argument("--seed", type=int, default=19, help="the composites' seed")
    ap.add_argument("--feather", type=float, default=0.0,
                    help="the composites' blended edge (paste_weight; 0: a hard paste, as "
                         "session 18's check)")
    add_hog_look_argument(ap)
    ap.add_argument("--misses", action="store_true", help="list the faces missed at p >= 0.1")
    ap.add_argument("--quick", action="store_true", help="the first 60 calibration faces")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)
    if args.cnn:
        from ..detection import face_cnn
        face_cnn.DIRECTORY = args.cnn
    records = calibration_records(args.quick)
    faces = load_faces(records)
    if args.split_cv:
        det = Detector(*load_weights("detector", set(READ_VERSIONS), args.weights, REMAKE)) \
            if args.weights else load_detector()
        splits = [float(v) for v in args.split_cv.split(",")]
        t0 = time.process_time()
        with constants(dict(args.set)):
            table = split_validation(det, records, faces, splits)
        log(f"{len(faces)} calibration faces, 5 folds by person, settings "
            f"{dict(args.set) or 'as shipped'}, {time.process_time() - t0:.1f} s CPU")
        for split in splits:
            print(f"split {split:+g}: " + " | ".join(
                f"{name} " + " ".join(f"p >= {t}: {100 * f[t]['found']:.2f} / "
                                      f"{100 * f[t]['best_face']:.2f} / "
                                      f"{f[t]['wrong_per_photo']:.4f}" for t in ("0.1", "0.5"))
                for name, f in table[split].items()))
        print(f"chosen: {choose_split(table):g}")
        if args.json:
            with open(args.json, "w") as f:
                json.dump({"split_cv": {str(s): v for s, v in table.items()},
                           "chosen": choose_split(table)}, f, indent=1)
        return 0
    if args.roll:
        faces = turned_faces(faces, args.roll)
    det = Detector(*load_weights("detector", set(READ_VERSIONS), args.weights, REMAKE)) \
        if args.weights else load_detector()
    config = DetectionConfig(proposals="hog") if args.copies or args.roll else \
        DetectionConfig(proposals="hog", roll_angles=(), mirror=False)
    if args.hog_second_look:
        config = with_hog_look(config, args.hog_second_look)
    look = f", the {args.hog_second_look} second look" if args.hog_second_look else ""
    if args.composites:
        pictures = composites(faces, args.composites, args.seed, feather=args.feather)
        t0 = time.process_time()
        with constants(dict(args.set)):
            figures = composite_summary(det, pictures, config)
        log(f"{len(pictures)} composites of {args.composites} tries (seed {args.seed}"
            f"{f', feather {args.feather:g}' if args.feather else ''}), "
            f"settings {dict(args.set) or 'as shipped'}"
            f"{', copies' if args.copies else ''}"
            f"{look}, "
            f"{time.process_time() - t0:.1f} s CPU")
        for t, f in figures.items():
            print(f"p >= {t}: small face found {100 * f['small_found']:.2f}%  big face "
                  f"{100 * f['big_found']:.2f}%  wrong boxes a picture "
                  f"{f['wrong_per_picture']:.4f}")
        if args.json:
            with open(args.json, "w") as f:
                json.dump({"composites": len(pictures), "tries": args.composites,
                           "seed": args.seed, "feather": args.feather, "copies": args.copies,
                           "hog_second_look": args.hog_second_look,
                           "settings": {k: repr(v) for k, v in args.set},
                           "figures": figures}, f, indent=1)
        return 0
    if args.copies_threshold is not None:
        config = replace(config, copies_threshold=args.copies_threshold)
    settings = dict(args.set)
    t0 = time.process_time()
    with constants(settings):
        per_face = evaluate(det, faces, config)
    seconds = time.process_time() - t0
    figures = summary(per_face)
    log(f"{len(faces)} calibration faces" + (f" turned +-{args.roll:g} deg" if args.roll else "")
        + f", settings {settings or 'as shipped'}"
        + look
        + (f", copies threshold {args.copies_threshold:g}"
           if args.copies_threshold is not None else "") + ", "
        f"{seconds:.1f} s CPU")
    for t, f in figures.items():
        print(f"p >= {t}: found {100 * f['found']:.2f}%  best face {100 * f['best_face']:.2f}%  "
              f"wrong boxes a photo {f['wrong_per_photo']:.4f} "
              f"(on the head {f['wrong_on_head_per_photo']:.4f})")
    if args.misses:
        for r, (hit, top, *_) in zip(records, per_face):
            if hit < 0.1:
                print(f"missed: {r.person} {r.image.name} (best box holding it p {hit:.3f}, "
                      f"top box p {top:.3f})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"settings": {k: repr(v) for k, v in settings.items()}, "roll": args.roll,
                       "hog_second_look": args.hog_second_look,
                       "copies_threshold": config.copies_threshold,
                       "faces": len(faces), "cpu_seconds": round(seconds, 1),
                       "figures": figures}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
