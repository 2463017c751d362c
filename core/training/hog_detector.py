"""Train the detector's HOG proposal stage (``core.detection.hog``) and add it to
core/weights/detector.npz: ``python -m core.training.hog_detector`` (the mean of the filters of
the seeds SEEDS, calibrated).

The SVM stages, the Haar rule and both Platt sigmoids of the shipped file are kept as they are
(bit for bit); this adds the arrays hog_w, hog_b, hog_mirror, hog_t, hog_rule and platt_hog
(format 4: filters of hog.TEMPLATE cells, Platt's four coefficients; format 5: the re-scorer,
hog_rescore_w and hog_rescore_b, and Platt's fifth coefficient on its score) and optionally
hog_floor, the floor on the SVM decision below which a HOG proposal's probability is 0
(:func:`decision_floor`).
``python -m core.training.detector`` calls :func:`train_hog` too, so that a full rebuild
holds the stage.

Data (read in place from ../shared/data, never copied): the faces68 training people of
``person_split`` split again into SVM-training and calibration people exactly as
``core.training.detector`` splits them (the validation people are never seen):

- positives: each training face's filter square (the reported face box grown by
  hog.CONTEXT), jittered in scale (x [1/1.1, 1.1]) and position (+-1 cell stride), and its
  mirror image; split by pose (the nose tip's offset from the eyes' midpoint along the eye
  line, in eye distances): frontal (|offset| < POSE_SPLIT), turned (the others, mirrored so
  that all turn one way; the filter is run mirrored as well at run time); with
  ``--roll-split`` also tilted (frontal faces rolled that many degrees or more, all one way,
  run mirrored too; off by default, :func:`pose_of`); with ``--far-split`` also far (the
  turned faces whose |offset| is at least that, mirrored and run as the turned ones; off by
  default);
- negatives: random squares of the training photos away from the face (IoU < 0.3 to its
  box, any scale), the CBCL train non-faces enlarged to the filter's square, squares that
  cut each face badly (moved by 0.35-0.6 of the side, 1.5-2 times larger or smaller, the
  face upside down; :func:`displaced_negatives`), and hard negatives: windows of the
  training photos scoring above -1 away from the face, mined at every level of the whole
  photo in ROUNDS rounds (bootstrapping), each on its own share of the photos, a photo's
  chosen by a hash of each window's place (:func:`mine`), so that float noise in the
  features or responses (another summation order) changes the mined set only by the
  windows whose response it moves across -1;
- the re-scorer (:func:`fit_rescorer`, ``--rescore-c``): a logistic regression on the HOG
  features of each box and of the square twice its side, fitted on the HOG path's own
  proposals on the training people's photos (its found faces against its other boxes: ears,
  parts of the head, background), once the threshold and the rule below are set;
- calibration people: the response threshold (so that a RECALL share of their faces keeps a
  proposal), the rule from a HOG box to the SVM's scan window, Platt's sigmoid on (SVM
  decision, log merged maxima, filter response, re-scorer score) over every scored proposal
  (:func:`fit_hog_platt`), optionally a floor on the decision (the
  lowest decision of a calibration face found at p >= FLOOR_AT, less ``--floor-margin``; off
  by default), a calibration sweep.

One linear SVM (LinearSVC) per pose.  Seeded; single-threaded; about a few minutes.
"""

import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np

from ..detection import hog, hog_proposals
from ..detection.detection import DetectionConfig, Detector
from ..detection.proposals import box_overlap
from ..detection.scoring import FORMAT_VERSION, READ_VERSIONS, REMAKE
from ..io.imageops import bilinear_sample
from ..io.storage import load_weights, save_weights
from .datasets import calibration_split, cbcl19
from .detector_common import (BOX_RULE, CORNERS, WITHOUT_CONTEXT, calibration_sweep,
                              constants, fit_platt_features, fit_proposal_rule, load_faces,
                              log)
from .face_boxes import box_holds

#: This module's command.
COMMAND = "python -m core.training.hog_detector"
#: Frontal faces: the nose tip within this many eye distances of the eyes' midpoint.
POSE_SPLIT = 0.1
#: Share of the calibration faces that must keep a proposal above the threshold.
RECALL = 0.997
#: The response threshold lies this far below the RECALL quantile of the calibration faces'
#: best responses (``--threshold-margin``; 0: at it, the default): the faces just below it
#: (turned ones, response 0.41-0.43 against 0.477) are proposed, and the SVM then judges
#: them (docs/detection.md, session 16).
THRESHOLD_MARGIN = 0.0
#: The file's response threshold this far below the calibrated one (``--propose-below``; 0:
#: the calibrated one, the default), with the rule, the re-scorer and the sigmoids fitted
#: at the calibrated one (where ``--threshold-margin`` fits them at the lower one): the
#: extra proposals only meet the SVM and the sigmoids as they are (docs/detection.md,
#: session 16).
PROPOSE_BELOW = 0.0
#: Level px around the filter's square sampled with it (its cells' blocks lie inside).
MARGIN = hog.MARGIN
#: Badly cut face squares per training face among the negatives (displaced_negatives).
DISPLACED = 4
#: Head-part squares per training face among the negatives (head_negatives: the ears, the
#: sides of the head, the hair above); 0 = none.
HEAD = 0
#: Ear-sized squares per training face among the negatives (ear_negatives); 0 = none.
EARS = 0
#: Ear-sized squares: their side against the face box's (log-uniform between).
EAR_SIZE = (0.2, 0.5)
#: Head-part squares: IoU to the face box below this (the mining's "away from the face").
HEAD_IOU = 0.3
#: Rounds of hard-negative mining (bootstrapping).
ROUNDS = 3
#: Hard negatives mined over all rounds (each round its share, each photo of a round its
#: share of that); ``--quick`` runs mine QUICK_MINED.
MINED = 80000
QUICK_MINED = 8000
#: The seeds whose filters' mean the command calibrates unless ``--seed`` or ``--seeds``
#: says otherwise (``--quick``: the first alone): one seed's filters are a draw of the
#: mining, and their wrong boxes vary with it (docs/detection.md, session 13).
SEEDS = (0, 1)
#: Faces (not turned) rolled at least this many degrees get a pose filter of their own.
ROLL_SPLIT = 0.0
#: Turned faces whose |yaw| (:func:`yaw`, eye distances) is at least this get a pose filter
#: of their own, "far" (``--far-split``; 0: none, the default): one turned filter from
#: POSE_SPLIT to near profile is fitted mostly on the many mildly turned faces
#: (docs/detection.md, session 20).
FAR_SPLIT = 0.0
#: The pose filters in their order in hog_w: (name, the split that makes it: None always,
#: "roll" with roll_split > 0, "far" with far_split > 0; also run mirrored).  Files made
#: before a split keep their order, a new pose is put after the others it splits from.
POSE_FILTERS = (("frontal", None, False), ("tilted", "roll", True), ("turned", None, True),
                ("far", "far", True))
#: Extra positives a training face (``--rotated``; 0: none, the default): its filter square
#: in the photo turned about the face box's centre by an angle drawn uniformly from
#: [-ROTATE, ROTATE] degrees (``--rotate``), jittered in scale and position as the other
#: copies (:func:`positives`): rolled faces for the existing pose filters.
ROTATED = 0
ROTATE = 15.0
#: The decision floor (:func:`decision_floor`): the lowest SVM decision of a calibration
#: face's box of probability >= FLOOR_AT (the detector's threshold), less FLOOR_MARGIN
#: (``--floor-margin``; negative: no floor, the file without hog_floor).  Off by default: a
#: margin of 0.05 lowered the calibration people's wrong boxes and lost held-out faces
#: (docs/detection.md, session 13, third part).
FLOOR_AT = 0.1
FLOOR_MARGIN = -1.0
#: C of the re-scorer's logistic regression (:func:`fit_rescorer`; ``--rescore-c``; 0: no
#: re-scorer, the default): 0.1 was chosen by 5-fold cross-validation over the training
#: people (the ROC area of its score on their proposals).  Off by default: on the calibration
#: people it lowered the wrong boxes and kept every face at p >= 0.1, held out it lost two
#: faces of the turned photos (docs/detection.md, session 14).
RESCORE_C = 0.0
RESCORE_C_CHOSEN = 0.1
#: The re-scorer's squares as multiples of the box's side (``--rescore-sides``): the box
#: and the square of twice its side about it.
RESCORE_SIDES = (1.0, 2.0)
#: The re-scorer's rows also from a copy of each training photo turned by up to this many
#: degrees (``--rescore-turned``; 0: none): faces in the detector's turned copies.
RESCORE_TURNED = 0.0
#: The re-scorer's rows also from the detector's own turned copy of each training photo
#: rolled by this many degrees (``--rescore-copies``; 0: none; :func:`copy_view`): the photo
#: rolled by +DEG and -DEG in turn, on a black canvas, then turned back by the detector's copy
#: of that sign (DetectionConfig.roll_angles, -30 / +30), as a rolled face is
#: found only in a copy (docs/detection.md, session 14, second part).
RESCORE_COPIES = 0.0
#: Platt's rows also from the detector's turned copy of each calibration photo rolled by
#: this many degrees (``--platt-copies``; 0: none; :func:`copy_view`).
PLATT_COPIES = 0.0
#: Platt's sigmoid fitted on every scored proposal (``--platt-all``; always with a
#: re-scorer) instead of those left after the HOG_INSIDE rule with a placeholder sigmoid
#: (:func:`fit_hog_platt`).
PLATT_ALL = False
#: With a re-scorer, the SVM decision at and above which the HOG proposals' probability is
#: the four-input sigmoid this command fits without the re-scorer (``--platt-split``; None:
#: the re-scorer's sigmoid at every decision, the default): a box the SVM calls a face keeps
#: the confidence of its decision and filter response, and the re-scorer's score ranks the
#: boxes below (ears, parts of the head).  PLATT_SPLIT_CHOSEN was chosen by 5-fold
#: cross-validation over the calibration people, by person (:func:`split_validation`;
#: docs/detection.md, session 15).
PLATT_SPLIT = None
PLATT_SPLIT_CHOSEN = -0.1
#: Calibrate with the HOG boxes' inner search on (``--inner``: the grid
#: ``hog_proposals.INNER_GRID`` written into the file, which the detector then runs; off
#: by default): the re-scorer's rows, Platt's and the sweep then hold the inner windows.
INNER = False

def face_box(window):
    """The reported face box (x, y, side) of a face window (x0, y0, side) by
    core.training.detector_common.BOX_RULE."""
    x0, y0, side = window
    dx, dy, k = BOX_RULE
    cx, cy = x0 + side * (0.5 + dx), y0 + side * (0.5 + dy)
    return np.array([cx - k * side / 2, cy - k * side / 2, k * side])


def patch_features(grey_pyramid, cx, cy, box, mirror=False):
    """The (TEMPLATE, TEMPLATE, BINS) features of the filter square of a face box of side
    ``box`` centred at (cx, cy), original px (``core.detection.hog.square_features``: the
    square and MARGIN level px around it resampled as the pyramid levels are)."""
    return hog.square_features(grey_pyramid, cx, cy, box, mirror=mirror)


def block_at(F, i, j):
    """The filter-sized block (TEMPLATE, TEMPLATE, BINS) of features F at anchor (i, j)."""
    k = hog.CELL // hog.STRIDE
    return F[i:i + hog.TEMPLATE * k:k, j:j + hog.TEMPLATE * k:k]


def yaw(p68):
    """The nose tip's offset from the eyes' midpoint along the eye line, eye distances."""
    e = p68[45] - p68[36]
    return float(np.dot(p68[30] - (p68[45] + p68[36]) / 2, e) / np.dot(e, e))


def roll(p68):
    """The eye line's angle from +x (outer right eye corner to outer left), degrees (y down:
    positive when the face's left eye, on image right, sits lower)."""
    e = p68[45] - p68[36]
    return float(np.degrees(np.arctan2(e[1], e[0])))


def pose_of(p68, roll_split=0.0, far_split=0.0):
    """(pose, mirror) of an annotated face: "turned" when |yaw| >= POSE_SPLIT, "far" instead
    when far_split > 0 and |yaw| >= far_split (mirror: its nose points to image left, so
    that all turned faces turn one way), else "tilted" when roll_split > 0 and |roll| >=
    roll_split (mirror: rolled the negative way), else "frontal" (mirror None: both the
    face and its mirror image).  Each pose is one of :func:`poses` (roll_split, far_split)."""
    y = yaw(p68)
    if abs(y) >= POSE_SPLIT:
        return ("far" if 0 < far_split <= abs(y) else "turned"), y < 0
    if roll_split > 0 and abs(roll(p68)) >= roll_split:
        return "tilted", roll(p68) < 0
    return "frontal", None


def poses(roll_split=0.0, far_split=0.0):
    """The pose filters' names in their order in hog_w (those of POSE_FILTERS whose split
    is on), and hog_mirror (P,) uint8 (1: also run mirrored)."""
    on = {None: True, "roll": roll_split > 0, "far": far_split > 0}
    kept = [(name, mirror) for name, split, mirror in POSE_FILTERS if on[split]]
    return tuple(n for n, _ in kept), np.array([m for _, m in kept], np.uint8)


def positives(faces, rng, copies=3, roll_split=0.0, rotated=0, rotate=ROTATE, far_split=0.0):
    """{pose: (n, TEMPLATE, TEMPLATE, BINS)} for the poses of :func:`poses` (the face
    split by :func:`pose_of`): ``copies`` a face (the first as it is, the others jittered in
    scale, x [1/1.1, 1.1], and position, +-1 cell stride) and ``rotated`` more, each from
    the photo turned about the face box's centre by an angle uniform in [-rotate, rotate]
    degrees (:func:`turned_about`) and jittered the same way; frontal faces with their
    mirror images.  The random draws do not depend on the splits: a split only sends a
    face's rows to another pose."""
    from ..detection.proposals import Pyramid
    out = {name: [] for name in poses(roll_split, far_split)[0]}
    for grey, p68, window in faces:
        pyr = Pyramid(grey)
        x, y, side = face_box(window)
        cx, cy = x + side / 2, y + side / 2
        pose, mirror = pose_of(p68, roll_split, far_split)
        step = hog.STRIDE * side * hog.CONTEXT / hog.template_side()
        for c in range(copies + rotated):
            k = np.exp(rng.uniform(-np.log(1.1), np.log(1.1))) if c else 1.0
            dx, dy = rng.uniform(-1, 1, 2) * step if c else (0.0, 0.0)
            source = pyr if c < copies else Pyramid(
                turned_about(grey, cx, cy, rng.uniform(-rotate, rotate)))
            args = (source, cx + dx, cy + dy, side * k)
            if mirror is None:
                out[pose] += [patch_features(*args), patch_features(*args, mirror=True)]
            else:
                out[pose].append(patch_features(*args, mirror=mirror))
    return {k: np.array(v) for k, v in out.items()}


def turned_about(grey, cx, cy, angle):
    """grey (H, W) float turned by ``angle`` degrees about (cx, cy), original px, on a canvas
    of its own size, the border reflected (OpenCV, training only; the sign as
    ``cv2.getRotationMatrix2D``'s: positive anticlockwise on the screen)."""
    import cv2
    m = cv2.getRotationMatrix2D((float(cx), float(cy)), float(angle), 1.0)
    h, w = grey.shape
    return cv2.warpAffine(np.asarray(grey, np.float32), m, (w, h), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REFLECT_101)


def random_negatives(faces, rng, per_image):
    """Features of random squares (log-uniform side >= 24 px) with IoU < 0.3 to the face."""
    from ..detection.proposals import Pyramid
    out = []
    for grey, _, window in faces:
        h, w = grey.shape
        pyr = Pyramid(grey)
        fb = face_box(window)
        top = min(h, w) / hog.CONTEXT
        got = 0
        for _ in range(per_image * 20):
            if got >= per_image or top <= 24:
                break
            side = np.exp(rng.uniform(np.log(24), np.log(top)))
            x0, y0 = rng.uniform(0, w - side), rng.uniform(0, h - side)
            if box_overlap(np.r_[fb, fb[2]], [[x0, y0, side, side]])[0][0] >= 0.3:
                continue
            out.append(patch_features(pyr, x0 + side / 2, y0 + side / 2, side,
                                      mirror=bool(rng.integers(2))))
            got += 1
    return np.array(out)


def displaced_negatives(faces, rng, per_face):
    """Features of squares that cut a face badly: the filter square moved by 0.35-0.6 of its
    side, or 1.5-2 times larger or smaller about the face, and the face upside down (each
    kept with IoU < 0.35 to the face box); the filter then peaks on the face itself rather
    than on a part of it or on a head and its surroundings."""
    from ..detection.proposals import Pyramid
    out = []
    for grey, _, window in faces:
        pyr = Pyramid(grey)
        x, y, side = face_box(window)
        fb = np.r_[x, y, side, side]
        cx, cy = x + side / 2, y + side / 2
        # upside down: turned by 180 degrees, cells reversed both ways (orientations stay)
        out.append(patch_features(pyr, cx, cy, side)[::-1, ::-1])
        got = 0
        for _ in range(per_face * 10):
            if got >= per_face:
                break
            kind = rng.integers(2)
            if kind == 0:
                a = rng.uniform(0, 2 * np.pi)
                d = rng.uniform(0.35, 0.6) * side
                c2, s2 = (cx + d * np.cos(a), cy + d * np.sin(a)), side
            else:
                c2 = (cx, cy)
                s2 = side * np.exp(rng.choice([-1, 1]) * rng.uniform(np.log(1.5), np.log(2)))
            if box_overlap(fb, [[c2[0] - s2 / 2, c2[1] - s2 / 2, s2, s2]])[0][0] >= 0.35:
                continue
            out.append(patch_features(pyr, c2[0], c2[1], s2, mirror=bool(rng.integers(2))))
            got += 1
    return np.array(out)


def _part_negatives(faces, rng, per_face, kinds, place, windows):
    """Features of squares on each annotated head, ``per_face`` a face, the ``kinds`` in turn:
    ``place(rng, kind, p68, box, across, down)`` draws one square (centre (2,), side) from the
    face box (x, y, side), the unit vector from point 0 to point 16 of the 68 and its normal
    towards the chin, or None to draw again (up to 10 tries a square, a centre outside the
    photo drawn again too); each mirrored at random.  With ``windows`` also the squares (n, 3)
    (centre x, centre y, side), the index of their face (n,) and their kind (n,)."""
    from ..detection.proposals import Pyramid
    out, where, owner, kind_of = [], [], [], []
    for f, (grey, p68, window) in enumerate(faces):
        h, w = grey.shape
        pyr = Pyramid(grey)
        box = face_box(window)
        across = np.asarray(p68[16] - p68[0], np.float64)
        across /= max(np.linalg.norm(across), 1e-9)
        down = np.array([-across[1], across[0]])            # y down: the chin's way
        for k in range(per_face):
            kind = k % kinds
            for _ in range(10):
                square = place(rng, kind, p68, box, across, down)
                if square is None:
                    continue
                c2, s2 = square
                if not (0 <= c2[0] < w and 0 <= c2[1] < h):
                    continue
                out.append(patch_features(pyr, c2[0], c2[1], s2, mirror=bool(rng.integers(2))))
                where.append([c2[0], c2[1], s2])
                owner.append(f)
                kind_of.append(kind)
                break
    feats = np.array(out) if out else np.zeros((0, hog.TEMPLATE, hog.TEMPLATE, hog.BINS))
    if windows:
        return feats, np.array(where).reshape(-1, 3), np.array(owner, int), np.array(kind_of, int)
    return feats


def head_negatives(faces, rng, per_face, windows=False):
    """Features (n, TEMPLATE, TEMPLATE, BINS) of face-box-sized squares on the annotated
    head's other parts, ``per_face`` a face, the kinds in turn: each ear (the square centred
    beyond a jaw end, points 0 and 16 of the 68, by 0.1-0.45 face box sides outward along
    the line between them and 0-0.3 sides down: ear, side of the head, neck), and the hair
    above (centred 0.55-0.85 sides above the face box's centre, across the eye line's
    normal, +-0.25 sides sideways); each jittered in scale (x [1/1.15, 1.15]) and kept only
    when its IoU to the face box is below HEAD_IOU and its centre lies inside the photo
    (up to 10 tries a square), mirrored at random.  With ``windows`` also the squares
    (n, 3) (centre x, centre y, side), original px, the index of their face (n,) and their
    kind (n,) (0: beyond point 0's jaw end, 1: beyond point 16's, 2: above)."""

    def place(rng, kind, p68, box, across, down):
        x, y, side = box
        s2 = side * np.exp(rng.uniform(-np.log(1.15), np.log(1.15)))
        if kind < 2:
            out_dir = -across if kind == 0 else across
            end = np.asarray(p68[0 if kind == 0 else 16], np.float64)
            c2 = (end + out_dir * rng.uniform(0.1, 0.45) * side +
                  down * rng.uniform(0, 0.3) * side)
        else:
            c2 = (np.array([x + side / 2, y + side / 2]) - down * rng.uniform(0.55, 0.85) * side
                  + across * rng.uniform(-0.25, 0.25) * side)
        apart = box_overlap(np.r_[x, y, side, side],
                           [[c2[0] - s2 / 2, c2[1] - s2 / 2, s2, s2]])[0][0] < HEAD_IOU
        return (c2, s2) if apart else None
    return _part_negatives(faces, rng, per_face, 3, place, windows)


def ear_negatives(faces, rng, per_face, windows=False):
    """Features (n, TEMPLATE, TEMPLATE, BINS) of ear-sized squares on the annotated head's
    ears, ``per_face`` a face, the two sides in turn: side EAR_SIZE times the face box's
    (log-uniform), centred beyond a jaw end (points 0 and 16 of the 68) by 0.05-0.35 face box
    sides outward along the line between them and -0.1..0.3 sides down (the ear, or what
    hides it on a turned face), its centre inside the photo (up to 10 tries), mirrored at
    random: the small wrong boxes of the HOG path (docs/detection.md, session 13).  With
    ``windows`` also the squares (n, 3) (centre x, centre y, side), the index of their face
    (n,) and their side (n,) (0: point 0's, 1: point 16's)."""

    def place(rng, kind, p68, box, across, down):
        side = box[2]
        end = np.asarray(p68[16 if kind else 0], np.float64)
        s2 = side * np.exp(rng.uniform(*np.log(EAR_SIZE)))
        c2 = (end + (across if kind else -across) * rng.uniform(0.05, 0.35) * side +
              down * rng.uniform(-0.1, 0.3) * side)
        return c2, s2
    return _part_negatives(faces, rng, per_face, 2, place, windows)


def cbcl_negatives(patches, canvases=False):
    """Features of the CBCL 19x19 non-faces, each enlarged so that it spans the scan window
    (1 / BOX_RULE scale of the box) and set in mid grey; with ``canvases`` also the grey
    canvases (n, 2 MARGIN + template side, same) float32, whose centre the filter's square
    is (one level px per canvas px)."""
    out, grey = [], []
    T = hog.template_side()
    n = T + 2 * MARGIN
    for p in patches:
        side = T / hog.CONTEXT / BOX_RULE[2]        # scan window, level px
        canvas = np.full((n, n), 128.0, np.float32)
        u = (np.arange(n) - (n - side) / 2 + 0.5) * 19 / side - 0.5
        X, Y = np.meshgrid(u, u + BOX_RULE[1] * 19)
        inside = (X >= -0.5) & (X <= 18.5) & (Y >= -0.5) & (Y <= 18.5)
        canvas[inside] = bilinear_sample(p.astype(np.float32), X, Y)[inside]
        out.append(block_at(hog.hog_features(canvas), MARGIN // hog.STRIDE,
                            MARGIN // hog.STRIDE))
        grey.append(canvas)
    return (np.array(out), np.array(grey)) if canvases else np.array(out)


def scan(det, grey, config, min_response):
    """Every anchor of every level whose best response is >= min_response: [(level
    features, anchors (n, 2) iy, ix, reported boxes (n, 4) original px, responses (n,))]."""
    out = []
    for s, level in det.hog_levels(grey, config):
        F = hog.hog_features(level)
        R = hog.responses(F, det.hog_filters_, det.hog_biases_)
        if R.size == 0:
            continue
        R = R.max(0)
        iy, ix = np.nonzero(R >= min_response)
        out.append((F, np.stack([iy, ix], 1), hog.level_boxes(iy, ix, s, det.hog_template_), R[iy, ix]))
    return out


def stable_keys(seed, photo, level, anchors):
    """(n,) uint64 pseudo-random keys of anchors (n, 2) (iy, ix) of a level of a photo: a
    hash (SplitMix64's finaliser) of (seed, photo, level, iy, ix), so that a window keeps its
    key whichever other windows pass the mining threshold."""
    a = np.asarray(anchors, np.uint64).reshape(-1, 2)
    with np.errstate(over="ignore"):
        return _splitmix(np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) +
                         np.uint64(photo) * np.uint64(0xBF58476D1CE4E5B9) +
                         np.uint64(level) * np.uint64(0x94D049BB133111EB) +
                         a[:, 0] * np.uint64(0xD6E8FEB86659FD93) +
                         a[:, 1] * np.uint64(0xA0761D6478BD642F))


def _splitmix(z):
    """SplitMix64's finaliser of uint64 z (wrapping arithmetic)."""
    for shift, mult in ((30, 0xBF58476D1CE4E5B9), (27, 0x94D049BB133111EB), (31, None)):
        z = z ^ (z >> np.uint64(shift))
        if mult:
            z = z * np.uint64(mult)
    return z


def mine(det, faces, config, limit, seed):
    """Hard negatives: anchors scoring >= -1 whose box has IoU < 0.3 with the face box, at
    most limit / len(faces) of each photo: its best one and those of the smallest
    :func:`stable_keys` (photo = its index in ``faces``).  A window whose response crosses
    -1 by float noise then adds or removes itself alone, not a different draw of the
    photo's windows."""
    out = []
    per = max(1, limit // max(len(faces), 1))
    for p, (grey, _, window) in enumerate(faces):
        fb = face_box(window)
        cand, keys, resp_all = [], [], []
        for li, (F, anchors, boxes, resp) in enumerate(scan(det, grey, config, -1.0)):
            bad = np.nonzero(box_overlap(np.r_[fb, fb[2]], boxes)[0] < 0.3)[0]
            cand += [(F, anchors[i]) for i in bad]
            keys.append(stable_keys(seed, p, li, anchors[bad]))
            resp_all.append(resp[bad])
        if not cand:
            continue
        keys, resp_all = np.concatenate(keys), np.concatenate(resp_all)
        pick = {int(np.argmax(resp_all))} | set(np.argsort(keys, kind="stable")[:per].tolist())
        out += [block_at(cand[i][0], *cand[i][1]) for i in sorted(pick)]
    return np.array(out) if out else np.zeros((0, hog.TEMPLATE, hog.TEMPLATE, hog.BINS))


def fit_filters(pos, neg, seed, C):
    """One LinearSVC per pose of ``pos`` (in its order): (hog_w (P, TEMPLATE, TEMPLATE,
    BINS), hog_b (P,))."""
    from sklearn.svm import LinearSVC
    ws, bs = [], []
    N = neg.reshape(len(neg), -1)
    for pose in pos:
        P = pos[pose].reshape(len(pos[pose]), -1)
        clf = LinearSVC(C=C, class_weight="balanced", random_state=seed, max_iter=10000,
                        dual=True).fit(np.concatenate([P, N]), np.r_[np.ones(len(P)),
                                                                     np.zeros(len(N))])
        ws.append(clf.coef_.reshape(hog.TEMPLATE, hog.TEMPLATE, hog.BINS))
        bs.append(float(clf.intercept_[0]))
    return np.array(ws, np.float32), np.array(bs, np.float32)


def with_hog(arrays, w, b, t=-1.0, rule=(0.7, 0.0, 0.0), platt=(-1e-3, 0.0, 0.0, 0.0),
             mirror=(0, 1), floor=None, rescore=None, high=None, inner=None):
    """A copy of the detector arrays with the HOG stage's (``hog_floor`` when ``floor`` is
    not None, the re-scorer's ``hog_rescore_w``, ``hog_rescore_b`` when ``rescore`` = (w, b[,
    sides]) is not None, and ``hog_rescore_sides`` when sides are given and not the default
    (1, RESCORE_CONTEXT), ``platt_hog_high`` (4,) and ``hog_platt_split`` () when ``high`` =
    (the four-input sigmoid, the split decision) is not None, the inner search's
    ``hog_inner_sides``, ``hog_inner_dx``, ``hog_inner_dy`` when ``inner`` = (sides, x
    offsets, y offsets) is not None), and its Detector."""
    out = dict(arrays)
    out.update({"hog_w": np.asarray(w, np.float32), "hog_b": np.asarray(b, np.float32),
                "hog_mirror": np.array(mirror, np.uint8), "hog_t": np.float32(t),
                "hog_rule": np.array(rule, np.float32), "platt_hog": np.array(platt, np.float32)})
    if floor is not None:
        out["hog_floor"] = np.float32(floor)
    if rescore is not None:
        out["hog_rescore_w"] = np.asarray(rescore[0], np.float32)
        out["hog_rescore_b"] = np.float32(rescore[1])
        if len(rescore) > 2 and tuple(rescore[2]) != (1.0, hog_proposals.RESCORE_CONTEXT):
            out["hog_rescore_sides"] = np.array(rescore[2], np.float32)
    if high is not None:
        out["platt_hog_high"] = np.array(high[0], np.float32)
        out["hog_platt_split"] = np.float32(high[1])
    if inner is not None:
        for name, values in zip(hog_proposals.INNER_ARRAYS, inner):
            out[name] = np.array(values, np.float32)
    return Detector(out), out


def turned_view(grey, points, angle):
    """(canvas, points (n, 2) on it) of grey (H, W) turned by ``angle`` degrees as the
    detector turns its copies (``core.detection.detection._turned``, numpy), the points
    (n, 2), original px, carried onto the canvas."""
    from ..detection.detection import _turned
    canvas, to_original = _turned(grey, angle, True)
    h, w = grey.shape
    c_img = np.array([(w - 1) / 2, (h - 1) / 2])
    c_can = np.array([(canvas.shape[1] - 1) / 2, (canvas.shape[0] - 1) / 2])
    M = to_original(np.eye(2) + c_can) - c_img            # p - c_img = (q - c_can) @ M
    return canvas, (np.asarray(points, np.float64) - c_img) @ np.linalg.inv(M) + c_can


def rolled_view(grey, points, angle, border=0, dtype=np.float32):
    """(canvas, points (n, 2) on it) of grey (H, W) (or an (H, W, C) image) rolled by
    ``angle`` degrees about the points' mean on a canvas that holds all of it, the rest
    ``border`` (0: black, as ``core.training.hog_evaluation.turned_faces`` turns photos;
    bench/roll.py's ``turn`` gives mid-grey), as ``dtype`` (None: the image's own)."""
    import cv2
    from ..detection.crop import rotation
    h, w = grey.shape[:2]
    R = rotation(angle)
    cw = int(np.ceil(abs(w * R[0, 0]) + abs(h * R[0, 1])))
    ch = int(np.ceil(abs(w * R[0, 1]) + abs(h * R[0, 0])))
    points = np.asarray(points, np.float64)
    c = points.mean(0)
    c_new = c + [(cw - w) / 2, (ch - h) / 2]
    inverse = np.concatenate([R.T, (c - R.T @ c_new)[:, None]], axis=1)
    canvas = cv2.warpAffine(np.asarray(grey, dtype), inverse, (cw, ch),
                            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=border)
    return canvas, (points - c) @ R.T + c_new


def copy_view(grey, points, roll, config):
    """(canvas, points (n, 2) on it, config) of the detector's own turned copy of grey (H, W)
    rolled by ``roll`` degrees (:func:`rolled_view`): the copy at the angle of
    ``DetectionConfig().roll_angles`` of the same sign nearest to ``roll`` (the one that
    turns the face back to within a few degrees of upright), made as
    ``Detector._search_copies`` makes it (:func:`turned_view`), and ``config`` with the copy's
    smallest face (that of the rolled photo, as there)."""
    image, points = rolled_view(grey, points, roll)
    angles = [a for a in DetectionConfig().roll_angles if a * roll > 0]
    angle = min(angles, key=lambda a: abs(a - roll))
    h, w = image.shape
    smallest = max(config.min_face, config.min_face_fraction * min(h, w))
    canvas, points = turned_view(image, points, angle)
    return canvas, points, replace(config, min_face=smallest, min_face_fraction=0.0)


def proposal_rows(det, faces, config, sides=None, turned=0.0, seed=0, copies=0.0):
    """The HOG path's own proposals on ``faces`` ([(grey, p68, window)]): their re-scorer
    features (m, k, T, T, BINS) float32 (``HogScanner.hog_features_of`` with ``sides``),
    whether each box holds its face's corners (m,) bool, and the index of its face (m,):
    every proposal ``det.hog_candidates`` scores (ears, parts of the head, background among
    them).  With ``turned`` > 0 also those of a copy of each photo turned by an angle drawn
    uniformly from [-turned, turned] degrees (``seed``), as the detector's turned copies
    are made (``core.detection.detection._turned``: mid-grey corners, the face a little
    rolled, resampled once more), the corners turned with it.  With ``copies`` > 0 also those
    of the detector's turned copy of each photo rolled by +copies and -copies degrees in
    turn (:func:`copy_view`)."""
    from ..detection.proposals import Pyramid
    rng = np.random.default_rng(seed)
    X, y, owner = [], [], []
    for f, (grey, p68, _) in enumerate(faces):
        views = [(grey, np.asarray(p68, np.float64)[CORNERS], config)]
        if turned > 0:
            views.append((*turned_view(grey, views[0][1], float(rng.uniform(-turned, turned))),
                          config))
        if copies > 0:
            views.append(copy_view(grey, views[0][1], copies if f % 2 == 0 else -copies,
                                   config))
        for image, corners, cfg in views:
            pyramid = Pyramid(image)
            boxes = [q[0] for q in det.hog_candidates(image, cfg, pyramid)]
            if not boxes:
                continue
            X.append(det.hog_features_of(pyramid, boxes, sides))
            y += [box_holds(box, corners) for box in boxes]
            owner += [f] * len(boxes)
    T = det.hog_template_
    k = len(det.hog_rescore_sides_ if sides is None else sides)
    X = np.concatenate(X) if X else np.zeros((0, k, T, T, hog.BINS), np.float32)
    return X, np.array(y, bool), np.array(owner, int)


def fit_rescorer(det, faces, config, C=None, sides=None, turned=0.0, copies=0.0):
    """The HOG re-scorer (w (k, T, T, BINS) float32, b float) of the squares ``sides``
    (None: RESCORE_SIDES; :func:`proposal_rows`, with its turned copies when ``turned`` >
    0, and the detector's copies of rolled photos when ``copies`` > 0): an L2-regularised
    logistic
    regression (scikit-learn, lbfgs, ``C``; None: RESCORE_C) of face / not a face on the
    features of ``det``'s own proposals on ``faces`` (:func:`proposal_rows`; the training
    people's photos), so that its score ranks the boxes this path proposes.  Also {C,
    proposals, faces among them}."""
    from sklearn.linear_model import LogisticRegression
    sides = RESCORE_SIDES if sides is None else tuple(sides)
    X, y, _ = proposal_rows(det, faces, config, sides, turned, copies=copies)
    C = RESCORE_C if C is None else C
    model = LogisticRegression(C=C, max_iter=5000)
    model.fit(X.reshape(len(X), -1).astype(np.float64), y)
    return (model.coef_[0].reshape(X.shape[1:]).astype(np.float32),
            float(model.intercept_[0]),
            {"C": C, "sides": list(sides), **({"turned": turned} if turned > 0 else {}),
             **({"copies": copies} if copies > 0 else {}),
             "proposals": int(len(y)), "faces": int(y.sum())})


def decision_floor(det, faces, config, at=FLOOR_AT, margin=FLOOR_MARGIN):
    """The floor on the SVM decision (float; None when ``margin`` < 0 or no face is found):
    the lowest final decision among the detections of probability >= ``at`` that hold a
    face of ``faces`` (``det.detect`` with ``config``, no floor yet), less ``margin``.  Wrong
    boxes with a high filter response (ears beside the face) reach p >= 0.1 on decisions
    below every found face's (docs/detection.md, session 13, third part)."""
    if margin < 0:
        return None
    loose = replace(config, threshold=0.0)
    low = [d.decision for grey, p68, _ in faces for d in det.detect(grey, loose)
           if d.score >= at and box_holds(d.box, p68[CORNERS])]
    return float(min(low)) - margin if low else None


def fit_hog_platt(det, faces, config, every=False, copies=0.0):
    """Platt's (A, B, C, D) of the HOG proposals (``HogScanner.hog_probability``), (A, B, C,
    D, E) when ``det`` has a re-scorer, on the scored proposals of ``faces``, one per place
    (the better decision first): a proposal is a face when its box holds the face's
    corners.  The proposals: with ``every`` (or a re-scorer) every one scored
    (``HogScanner.hog_candidates``); else those ``det.hog_scored`` keeps by the HOG_INSIDE
    rule, whose outcome depends on ``det``'s sigmoid (the placeholder's in :func:`calibrate`:
    a box inside one of a higher decision left out), as the shipped files were fitted.  With
    ``copies`` > 0 also every proposal scored in the detector's turned copy of each photo
    rolled by +copies and -copies degrees in turn (:func:`copy_view`)."""
    F, y, _ = platt_rows(det, faces, config, every, copies)
    return fit_platt_features(F, y)


def platt_rows(det, faces, config, every=False, copies=0.0):
    """:func:`fit_hog_platt`'s rows: features (m, 4) = (d, log n, r[, s]) float64 (s with a
    re-scorer), whether each holds its face (m,) bool and the index of its face (m,)."""
    F, y, owner = [], [], []
    rescored = det.hog_rescore_ is not None
    views, owners = [], []
    for f, (grey, p68, _) in enumerate(faces):
        views.append((grey, np.asarray(p68, np.float64)[CORNERS], config, every or rescored))
        owners.append(f)
        if copies > 0:
            views.append((*copy_view(grey, views[-1][1], copies if f % 2 == 0 else -copies,
                                     config), True))
            owners.append(f)
    for (grey, corners, cfg, all_rows), f in zip(views, owners):
        kept = []
        rows = det.hog_candidates(grey, cfg) if all_rows else \
            [(*q[:4], 0.0) for q in det.hog_scored(grey, cfg)]
        for box, d, n, r, q in sorted(rows, key=lambda q: -q[1]):
            if all(box_overlap(box, [k])[0][0] <= cfg.overlap for k in kept):
                kept.append(box)
                F.append([d, np.log(n), r] + ([q] if rescored else []))
                y.append(box_holds(box, corners))
                owner.append(f)
    return np.array(F, np.float64).reshape(len(y), 4 if rescored else 3), np.array(y, bool), \
        np.array(owner, int)


def fit_rule(det, faces, config):
    """The HOG proposals' rule (``core.training.detector_common.fit_proposal_rule``) on the HOG
    boxes."""
    return fit_proposal_rule(faces, lambda grey: det.hog_boxes(grey, config)[0])


def train_filters(fit_faces, base_arrays, seed=0, C=0.01, quick=False, say=log,
                  displaced=DISPLACED, rounds=ROUNDS, roll_split=ROLL_SPLIT, mined=None,
                  head=HEAD, ears=EARS, rotated=ROTATED, rotate=ROTATE, far_split=FAR_SPLIT):
    """The pose filters of one seed: (hog_w (P, TEMPLATE, TEMPLATE, BINS) float32, hog_b
    (P,) float32, {pose: positives}, negatives), trained on fit_faces (positives,
    negatives, ``rounds`` rounds of hard negatives mined with ``base_arrays``' detector;
    see :func:`train_hog` for the arguments)."""
    rng = np.random.default_rng(seed)
    mined = mined or (QUICK_MINED if quick else MINED)
    config = DetectionConfig(roll_angles=(), mirror=False, proposals="hog")
    _, mirror = poses(roll_split, far_split)
    pos = positives(fit_faces, rng, roll_split=roll_split, rotated=rotated, rotate=rotate,
                    far_split=far_split)
    cb = cbcl19()["train_nonfaces"]
    neg = [random_negatives(fit_faces, rng, 6),
           cbcl_negatives(cb[rng.choice(len(cb), 200 if quick else 1500, replace=False)])]
    if displaced:
        neg.append(displaced_negatives(fit_faces, rng, displaced))
    if head:
        neg.append(head_negatives(fit_faces, rng, head))
    if ears:
        neg.append(ear_negatives(fit_faces, rng, ears))
    neg = np.concatenate(neg)
    say("HOG positives: " + ", ".join(f"{len(v)} {k}" for k, v in pos.items()) +
        f"; negatives {len(neg)}")
    w, b = fit_filters(pos, neg, seed, C)
    shares = [fit_faces[i::rounds] for i in range(rounds)]
    for r in range(rounds):
        det, _ = with_hog(base_arrays, w, b, mirror=mirror)
        hard = mine(det, shares[r], config, mined // rounds,
                    seed * 1000 + r)
        say(f"HOG round {r + 1}: mined {len(hard)} windows scoring >= -1 away from the face")
        neg = np.concatenate([neg, hard])
        w, b = fit_filters(pos, neg, seed, C)
    return w, b, {k: int(len(v)) for k, v in pos.items()}, int(len(neg))


def calibrate(w, b, calib_faces, base_arrays, roll_split=ROLL_SPLIT, say=log,
              floor_margin=FLOOR_MARGIN, fit_faces=None, rescore_c=RESCORE_C,
              platt_all=PLATT_ALL, rescore_sides=RESCORE_SIDES, rescore_turned=RESCORE_TURNED,
              rescore_copies=RESCORE_COPIES, platt_copies=PLATT_COPIES,
              platt_split=PLATT_SPLIT, inner=INNER, threshold_margin=THRESHOLD_MARGIN,
              propose_below=PROPOSE_BELOW, far_split=FAR_SPLIT):
    """The HOG stage of filters (w, b) calibrated on calib_faces: the response threshold
    (RECALL of the faces keep a box, less ``threshold_margin``; the file's a further
    ``propose_below`` lower, everything else fitted at the calibrated one), the rule, the re-scorer
    (:func:`fit_rescorer` on ``fit_faces``, the training people, with C ``rescore_c``; none
    when ``fit_faces`` is None or ``rescore_c`` <= 0), Platt's sigmoid (:func:`fit_hog_platt`, on every scored
    proposal with ``platt_all`` or a re-scorer, with the copies' rows of ``platt_copies``),
    with a re-scorer and ``platt_split`` not None also the four-input sigmoid fitted as
    without the re-scorer, the probability at and above that decision (PLATT_SPLIT),
    everything after the rule with the inner search's grid INNER_GRID when ``inner`` (the
    file then holds it),
    the decision floor
    (:func:`decision_floor` with ``floor_margin``; none when negative) and the calibration
    sweep.  Returns (the stage's arrays added to ``base_arrays`` (dict), metrics (dict))."""
    config = DetectionConfig(roll_angles=(), mirror=False, proposals="hog")
    _, mirror = poses(roll_split, far_split)
    # Threshold: the best response of a box holding each calibration face's corners.
    det, _ = with_hog(base_arrays, w, b, mirror=mirror)
    best = []
    for grey, p68, window in calib_faces:
        fb = face_box(window)
        top = -np.inf
        for _, _, boxes, resp in scan(det, grey, config, -3.0):
            near = np.nonzero(box_overlap(np.r_[fb, fb[2]], boxes)[0] > 0.15)[0]
            held = [resp[i] for i in near if box_holds(boxes[i], p68[CORNERS])]
            top = max([top] + held)
        best.append(top)
    best = np.array(best)
    t = float(np.quantile(best[np.isfinite(best)], 1 - RECALL)) - float(threshold_margin)
    say(f"HOG threshold {t:.3f}: {np.mean(best >= t):.4f} of calibration faces above it")
    det, _ = with_hog(base_arrays, w, b, t, mirror=mirror)
    rule = fit_rule(det, calib_faces, config)
    say(f"HOG rule (side ratio, dx, dy): {np.round(rule, 3).tolist()}")
    grid = hog_proposals.INNER_GRID if inner else None
    det, _ = with_hog(base_arrays, w, b, t, rule, mirror=mirror, inner=grid)
    rescore = high = None
    if fit_faces is not None and rescore_c > 0 and platt_split is not None:
        high = (fit_hog_platt(det, calib_faces, config, every=platt_all, copies=platt_copies),
                float(platt_split))
        say(f"Platt (HOG proposals, without the re-scorer; at decisions >= {platt_split:g}): "
            f"{np.round(high[0], 3).tolist()}")
    if fit_faces is not None and rescore_c > 0:
        w_r, b_r, rescore_info = fit_rescorer(det, fit_faces, config, rescore_c, rescore_sides,
                                              rescore_turned, rescore_copies)
        rescore = (w_r, b_r, tuple(rescore_sides))
        say(f"HOG re-scorer: {rescore_info}, |w| {np.linalg.norm(rescore[0]):.3f}, "
            f"b {rescore[1]:.3f}")
        det, _ = with_hog(base_arrays, w, b, t, rule, mirror=mirror, rescore=rescore,
                          inner=grid)
    platt = fit_hog_platt(det, calib_faces, config, every=platt_all, copies=platt_copies)
    say(f"Platt (HOG proposals): {np.round(platt, 3).tolist()}")
    det, arrays = with_hog(base_arrays, w, b, t, rule, platt, mirror=mirror, rescore=rescore,
                           high=high, inner=grid)
    floor = decision_floor(det, calib_faces, config, margin=floor_margin)
    if floor is not None:
        say(f"HOG decision floor {floor:.3f}")
        det, arrays = with_hog(base_arrays, w, b, t, rule, platt, mirror=mirror, floor=floor,
                               rescore=rescore, high=high, inner=grid)
    if propose_below:
        say(f"HOG threshold of the file {t - float(propose_below):.3f} ({propose_below:g} "
            f"below the calibrated {t:.3f})")
        det, arrays = with_hog(base_arrays, w, b, t - float(propose_below), rule, platt,
                               mirror=mirror, floor=floor, rescore=rescore, high=high,
                               inner=grid)
    sweep = calibration_sweep(det, calib_faces, config)
    metrics = {"threshold": t, "calibration_faces_above_threshold": float(np.mean(best >= t)),
               "rule": list(rule), "platt": list(platt), "calibration_sweep": sweep}
    if floor is not None:
        metrics["floor"] = floor
    if rescore is not None:
        metrics["rescorer"] = rescore_info
    if grid is not None:
        metrics["inner"] = [list(v) for v in grid]
    if threshold_margin:
        metrics["threshold_margin"] = float(threshold_margin)
    if propose_below:
        metrics["propose_below"] = float(propose_below)
        metrics["file_threshold"] = t - float(propose_below)
    if high is not None:
        metrics["platt_high"] = list(high[0])
        metrics["platt_split"] = high[1]
    return {k: v for k, v in arrays.items() if k not in base_arrays}, metrics


def mean_filters(filters):
    """The mean of several seeds' filters [(hog_w, hog_b)] (float32; one seed's as they
    are): one linear filter per pose whose response is the seeds' mean response."""
    if len(filters) == 1:
        return filters[0]
    w = np.mean([np.asarray(f[0], np.float64) for f in filters], 0).astype(np.float32)
    b = np.mean([np.asarray(f[1], np.float64) for f in filters], 0).astype(np.float32)
    return w, b


def train_hog(fit_faces, calib_faces, base_arrays, seed=0, C=0.01, quick=False, say=log,
              displaced=DISPLACED, rounds=ROUNDS, roll_split=ROLL_SPLIT, mined=None,
              seeds=None, head=HEAD, ears=EARS, floor_margin=FLOOR_MARGIN,
              rescore_c=RESCORE_C, platt_all=PLATT_ALL, rescore_sides=RESCORE_SIDES,
              rescore_turned=RESCORE_TURNED, rescore_copies=RESCORE_COPIES,
              platt_copies=PLATT_COPIES, platt_split=PLATT_SPLIT, inner=INNER,
              threshold_margin=THRESHOLD_MARGIN, propose_below=PROPOSE_BELOW,
              rotated=ROTATED, rotate=ROTATE, far_split=FAR_SPLIT):
    """The HOG stage's arrays (dict) and metrics (dict), trained on fit_faces and calibrated
    on calib_faces ([(grey, p68, face window)], core.training.detector_common.load_faces), added to
    the detector arrays ``base_arrays`` (whose SVM scores the proposals).  ``displaced``:
    badly cut face squares per face (:func:`displaced_negatives`, 0 = none); ``rounds``:
    rounds of hard negatives, each on its own share of fit_faces; ``roll_split``: faces
    rolled at least this many degrees (and not turned) get a pose filter of their own
    (:func:`pose_of`; 0 = none); ``far_split``: turned faces of |yaw| at least this get the
    pose filter "far" (:func:`pose_of`; 0 = none); ``mined``: hard negatives over all rounds (None: MINED, or
    QUICK_MINED when ``quick``); ``head``: head-part squares per face
    (:func:`head_negatives`, 0 = none); ``ears``: ear-sized squares per face
    (:func:`ear_negatives`, 0 = none); ``seeds``: train the filters once per seed (None: ``seed``
    alone) and calibrate their mean (:func:`mean_filters`); ``floor_margin``: see
    :func:`calibrate`; ``rescore_c``: C of the re-scorer fitted on fit_faces (0: none;
    :func:`calibrate`); ``platt_all``: Platt on every scored proposal (:func:`calibrate`);
    ``rescore_sides``, ``rescore_turned``, ``rescore_copies``: the re-scorer's squares and
    turned copies (:func:`fit_rescorer`); ``platt_copies``, ``platt_split``, ``inner``: see
    :func:`calibrate`; ``rotated``, ``rotate``: turned positives a face and their largest
    angle (:func:`positives`)."""
    seeds = tuple(seeds) if seeds else (seed,)
    with constants(WITHOUT_CONTEXT):
        runs = [train_filters(fit_faces, base_arrays, s, C, quick, say, displaced, rounds,
                              roll_split, mined, head, ears, rotated, rotate, far_split)
                for s in seeds]
        w, b = mean_filters([(r[0], r[1]) for r in runs])
        added, metrics = calibrate(w, b, calib_faces, base_arrays, roll_split, say,
                                   floor_margin, fit_faces, rescore_c, platt_all,
                                   rescore_sides, rescore_turned, rescore_copies,
                                   platt_copies, platt_split, inner, threshold_margin,
                                   propose_below, far_split)
    metrics = {"positives": runs[0][2], "negatives": runs[0][3], **metrics}
    if len(seeds) > 1:
        metrics["seeds"] = list(seeds)
        metrics["negatives_per_seed"] = [r[3] for r in runs]
    return added, metrics


def main(argv=None):
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=None,
                    help="train one seed's filters (default: --seeds "
                         f"{','.join(str(v) for v in SEEDS)}; --quick {SEEDS[0]})")
    ap.add_argument("--C", type=float, default=0.01, help="C of the linear SVMs")
    ap.add_argument("--out", default=None, help="weights directory (default core/weights)")
    ap.add_argument("--displaced", type=int, default=DISPLACED,
                    help="badly cut face squares per face among the negatives")
    ap.add_argument("--head", type=int, default=HEAD,
                    help="head-part squares per face among the negatives (ears, sides of "
                         "the head, hair above; 0: none)")
    ap.add_argument("--ears", type=int, default=EARS,
                    help="ear-sized squares per face among the negatives (0: none)")
    ap.add_argument("--floor-margin", type=float, default=FLOOR_MARGIN,
                    help="the decision floor lies this far below the lowest decision of a "
                         f"calibration face found at p >= {FLOOR_AT} (negative: no floor)")
    ap.add_argument("--rescore-c", type=float, default=RESCORE_C,
                    help="C of the re-scorer fitted on the HOG path's own proposals on the "
                         f"training people's photos (0: none, the default; {RESCORE_C_CHOSEN}: "
                         "the C chosen on the training people)")
    ap.add_argument("--rescore-sides", default=",".join(f"{v:g}" for v in RESCORE_SIDES),
                    help="the re-scorer's squares as multiples of the box side, "
                         "comma-separated")
    ap.add_argument("--rescore-turned", type=float, default=RESCORE_TURNED,
                    help="the re-scorer's rows also from a copy of each training photo "
                         "turned by up to this many degrees (0: none)")
    ap.add_argument("--rescore-copies", type=float, default=RESCORE_COPIES,
                    help="the re-scorer's rows also from the detector's turned copy of each "
                         "training photo rolled by this many degrees (0: none)")
    ap.add_argument("--platt-copies", type=float, default=PLATT_COPIES,
                    help="Platt's rows also from the detector's turned copy of each "
                         "calibration photo rolled by this many degrees (0: none)")
    ap.add_argument("--platt-all", action="store_true",
                    help="fit Platt's sigmoid on every scored proposal (always with a "
                         "re-scorer), not those left after the inside rule")
    ap.add_argument("--platt-split", type=float, default=PLATT_SPLIT, metavar="D",
                    help="with a re-scorer: at SVM decisions >= D the probability is the "
                         "sigmoid fitted without the re-scorer (default: none; "
                         f"{PLATT_SPLIT_CHOSEN}: the split chosen on the calibration people)")
    ap.add_argument("--inner", action="store_true",
                    help="calibrate with the HOG boxes' inner search on and write its grid "
                         "into the file (the detector then runs it)")
    ap.add_argument("--threshold-margin", type=float, default=THRESHOLD_MARGIN, metavar="M",
                    help="the HOG response threshold M below the calibration faces' "
                         f"{RECALL} quantile (default {THRESHOLD_MARGIN:g})")
    ap.add_argument("--propose-below", type=float, default=PROPOSE_BELOW, metavar="M",
                    help="the file's HOG response threshold M below the calibrated one, the "
                         "rule, re-scorer and sigmoids fitted at the calibrated one "
                         f"(default {PROPOSE_BELOW:g})")
    ap.add_argument("--rounds", type=int, default=ROUNDS, help="rounds of hard negatives")
    ap.add_argument("--mined", type=int, default=None,
                    help=f"hard negatives mined over all rounds (default {MINED}; "
                         f"--quick {QUICK_MINED})")
    ap.add_argument("--roll-split", type=float, default=ROLL_SPLIT,
                    help="degrees of roll from which a face has the tilted pose filter (0: none)")
    ap.add_argument("--far-split", type=float, default=FAR_SPLIT, metavar="Y",
                    help="turned faces of |yaw proxy| >= Y (eye distances) get the pose "
                         "filter far of their own (0: none, the default)")
    ap.add_argument("--rotated", type=int, default=ROTATED,
                    help="turned positives a training face, from the photo turned about the "
                         "face by up to --rotate degrees (0: none)")
    ap.add_argument("--rotate", type=float, default=ROTATE,
                    help="the largest angle of the turned positives, degrees")
    ap.add_argument("--quick", action="store_true", help="a small run for testing the script")
    ap.add_argument("--seeds", default=None,
                    help="comma-separated seeds: the filters trained once per seed, their "
                         "mean calibrated (instead of --seed)")
    ap.add_argument("--join", default=None, metavar="DIR,DIR,...",
                    help="calibrate the mean of the filters in these directories' "
                         "detector.npz, each written by this command with one --seed and "
                         "otherwise the same arguments: the file --seeds of those seeds "
                         "writes, without training again")
    args = ap.parse_args(argv)
    if args.platt_split is not None and not args.rescore_c > 0:
        ap.error("--platt-split needs a re-scorer (--rescore-c)")
    t0 = time.time()
    args.mined = args.mined or (QUICK_MINED if args.quick else MINED)
    kwargs = {"directory": args.out} if args.out else {}
    arrays, meta = load_weights("detector", set(READ_VERSIONS), remake=REMAKE, **kwargs)
    base = {k: v for k, v in arrays.items() if not (k.startswith("hog_") or k == "platt_hog")}
    fit_people, calib = calibration_split()
    if args.quick:
        fit_people, calib = fit_people[:200], calib[:60]
    log(f"faces68: {len(fit_people)} training, {len(calib)} calibration faces "
        "(validation people unused)")
    if args.seed is not None and args.seeds:
        ap.error("give --seed or --seeds, not both")
    seeds = [int(v) for v in args.seeds.split(",")] if args.seeds else None
    if args.seed is None and not seeds and not args.join:
        seeds = [SEEDS[0]] if args.quick else list(SEEDS)
    if seeds and len(seeds) == 1:
        args.seed, seeds = seeds[0], None
    args.seed = SEEDS[0] if args.seed is None else args.seed
    joined = None
    if args.join:
        seeds, joined, filters = _joined(args, args.join.split(","))
        w, b = mean_filters(filters)
        added, metrics = calibrate(w, b, load_faces(calib), base, args.roll_split,
                                   floor_margin=args.floor_margin,
                                   fit_faces=load_faces(fit_people) if args.rescore_c > 0
                                   else None, rescore_c=args.rescore_c,
                                   platt_all=args.platt_all, rescore_sides=_sides(args),
                                   rescore_turned=args.rescore_turned,
                                   rescore_copies=args.rescore_copies,
                                   platt_copies=args.platt_copies,
                                   platt_split=args.platt_split, inner=args.inner,
                                   threshold_margin=args.threshold_margin,
                                   propose_below=args.propose_below,
                                   far_split=args.far_split)
        metrics = {"positives": joined[0]["positives"], "negatives": joined[0]["negatives"],
                   **metrics, "seeds": seeds,
                   "negatives_per_seed": [j["negatives"] for j in joined]}
    else:
        added, metrics = train_hog(load_faces(fit_people), load_faces(calib), base, args.seed,
                                   args.C, args.quick, displaced=args.displaced,
                                   rounds=args.rounds, roll_split=args.roll_split,
                                   mined=args.mined, seeds=seeds, head=args.head,
                                   ears=args.ears, floor_margin=args.floor_margin,
                                   rescore_c=args.rescore_c, platt_all=args.platt_all,
                                   rescore_sides=_sides(args),
                                   rescore_turned=args.rescore_turned,
                                   rescore_copies=args.rescore_copies,
                                   platt_copies=args.platt_copies,
                                   platt_split=args.platt_split, inner=args.inner,
                                   threshold_margin=args.threshold_margin,
                                   propose_below=args.propose_below, rotated=args.rotated,
                                   rotate=args.rotate, far_split=args.far_split)
    metrics["training_seconds"] = round(time.time() - t0, 1)
    if joined:
        metrics["training_seconds"] += sum(j["training_seconds"] for j in joined)
    meta = {k: v for k, v in meta.items() if k not in ("sha256", "arrays")}
    meta["format_version"] = FORMAT_VERSION
    meta["hog"] = {"command": _command(args, seeds),
                   "poses": list(poses(args.roll_split, args.far_split)[0]),
                   "metrics": metrics,
                   "cell": hog.CELL, "stride": hog.STRIDE, "bins": hog.BINS,
                   "template": hog.TEMPLATE, "context": hog.CONTEXT, "step": hog.STEP}
    if joined:
        meta["hog"]["joined_from"] = [j["command"] for j in joined]
    path = save_weights("detector", {**base, **added}, meta, **kwargs)
    log(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    log(json.dumps(metrics, indent=1))
    return 0


def _command(args, seeds=None, seed=None):
    """This command with ``args``' options: one seed (``seed``, else args.seed) or
    ``--seeds`` (``--head``, ``--ears`` only when not 0, so that files made before it keep their
    command)."""
    which = (f" --seeds {','.join(str(v) for v in seeds)}" if seeds and seed is None else
             f" --seed {args.seed if seed is None else seed}")
    return (COMMAND + (" --quick" if args.quick else "") + which +
            f" --C {args.C} --displaced {args.displaced} --rounds {args.rounds} "
            f"--roll-split {args.roll_split} --mined {args.mined}" +
            (f" --head {args.head}" if getattr(args, "head", 0) else "") +
            (f" --ears {args.ears}" if getattr(args, "ears", 0) else "") +
            (f" --floor-margin {args.floor_margin}"
             if getattr(args, "floor_margin", FLOOR_MARGIN) != FLOOR_MARGIN else "") +
            (f" --rescore-c {args.rescore_c}" if getattr(args, "rescore_c", 0) > 0 else "") +
            (f" --rescore-sides {args.rescore_sides}" if getattr(args, "rescore_c", 0) > 0 and
             _sides(args) != RESCORE_SIDES else "") +
            (f" --rescore-turned {args.rescore_turned}" if getattr(args, "rescore_c", 0) > 0
             and getattr(args, "rescore_turned", 0) > 0 else "") +
            (f" --rescore-copies {args.rescore_copies}" if getattr(args, "rescore_c", 0) > 0
             and getattr(args, "rescore_copies", 0) > 0 else "") +
            (f" --platt-copies {args.platt_copies}" if getattr(args, "platt_copies", 0) > 0
             else "") +
            (" --platt-all" if getattr(args, "platt_all", False) else "") +
            (f" --platt-split {args.platt_split}" if getattr(args, "rescore_c", 0) > 0 and
             getattr(args, "platt_split", None) is not None else "") +
            (" --inner" if getattr(args, "inner", False) else "") +
            (f" --threshold-margin {args.threshold_margin}"
             if getattr(args, "threshold_margin", THRESHOLD_MARGIN) != THRESHOLD_MARGIN
             else "") +
            (f" --propose-below {args.propose_below}"
             if getattr(args, "propose_below", PROPOSE_BELOW) != PROPOSE_BELOW else "") +
            (f" --rotated {args.rotated} --rotate {args.rotate}"
             if getattr(args, "rotated", ROTATED) != ROTATED else "") +
            (f" --far-split {args.far_split}"
             if getattr(args, "far_split", FAR_SPLIT) != FAR_SPLIT else ""))


def _sides(args):
    """The re-scorer's squares of ``args`` (RESCORE_SIDES when it names none)."""
    text = getattr(args, "rescore_sides", None)
    return tuple(float(v) for v in text.split(",")) if text else RESCORE_SIDES


def _joined(args, directories):
    """(seeds, [the hog metrics and command of each file], [(hog_w, hog_b)]) of detector
    files each written by this command with one seed and ``args``' other options (checked
    against the command each file records)."""
    seeds, joined, filters = [], [], []
    for d in directories:
        arrays, meta = load_weights("detector", set(READ_VERSIONS), directory=d, remake=REMAKE)
        command = meta.get("hog", {}).get("command", "")
        seed = next((int(v) for k, v in zip(command.split(), command.split()[1:])
                     if k == "--seed"), None)
        if seed is None or command != _command(args, seed=seed):
            raise SystemExit(f"{d}: its HOG stage was made by {command!r}, not by "
                             f"{_command(args, seed=seed if seed is not None else 0)!r} "
                             "with one seed and these options")
        seeds.append(seed)
        joined.append({**meta["hog"]["metrics"], "command": command})
        filters.append((arrays["hog_w"], arrays["hog_b"]))
    return seeds, joined, filters


if __name__ == "__main__":
    sys.exit(main())
