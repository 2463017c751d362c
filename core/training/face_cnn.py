"""Train the HOG path's convolutional verifier (``core.detection.face_cnn``) and write
core/weights/face_cnn.npz/.json: ``OMP_NUM_THREADS=1 PYTHONPATH=. /tmp/torchvenv/bin/python -m
core.training.face_cnn`` (PyTorch, a training-only package, in its own venv: see
``core.training.cnn``; the run time is numpy).

Data (read in place from ../shared/data, never copied): the faces68 training people less the
calibration people (``calibration_split()[0]``, as ``core.training.hog_detector`` splits them;
the calibration and validation people are never read here), and CBCL's training non-faces.
Every example is a raw grey crop (SIZE x SIZE, ``face_cnn.crops``: MARGIN times a box's side
about its centre, at an angle):

- positives: each annotated face's reported box (``hog_detector.face_box``) as it is and
  JITTERED more times, moved by up to SHIFT of its side each way, scaled by exp(+-SCALE) and
  rolled by up to ROLL degrees; and every scored HOG proposal (``HogScanner.hog_scored``,
  the filter threshold lowered by BELOW) that holds the face's six eye and mouth corners,
  on the photos as they are and on every TURNED-th one turned by +-ANGLE degrees;
- negatives: the other scored HOG proposals of the same searches (ears, the side of the
  head, hair, collar, background; the near-misses of the face, NEAR, left out); every
  scored proposal on the face-free crops
  (``hog_lone.face_free``) as they are and turned (``hog_lone.free_pictures``), the filter
  threshold lowered by FREE_BELOW; RANDOM random squares a face-free picture; PLACED squares
  a face on the ears, the hair above and the collar below (:func:`placed_boxes`); and the
  CBCL training non-faces, enlarged to the crop.  The HOG proposals' negatives weigh HARD
  times the others in the loss (the classes weigh the same in all).

Training (torch, single-threaded, seeded): the network of ``core.training.cnn.network``
(CHANNELS, HIDDEN, one output), binary cross-entropy with the classes weighted equally, Adam
with a one-cycle schedule, EPOCHS epochs; each batch augmented (:func:`augment`: mirrored at
random, a gamma, blown out or sunk, a blur, noise; :func:`clutter`, off by CLUTTER and
CORNER: some positives' surroundings from a negative, some corners cut off as a canvas
border; :func:`varied`, session 22, the default since session 23: some positives a harder
light, an occluder on the face's upper part, lettering or shapes behind the face, and some
negatives the same clutter) before the per-crop normalisation the run time does.  The threshold
written with the weights (THRESHOLD) is chosen on the calibration people (docs/detection.md,
sessions 21 and 23).  ``--plain`` trains without :func:`varied` and writes PLAIN_THRESHOLD: the
file shipped from session 21 to 23, its arrays bit for bit.
``--seed S`` trains with another seed (the crops' extraction keeps SEED); ``--seeds S,S,...``
an ensemble, one network per seed on the same crops, in one file of format FORMAT_ENSEMBLE
(``core.detection.face_cnn``: the members' mean logit).  ``--rows FILE`` keeps the
extracted crops, ``--from-rows FILE`` trains on them without searching again (the same file,
the crops being the same); ``--quick`` 60 photos and one epoch (a check).
"""

import argparse
import json
import sys
import time

import numpy as np

from ..detection.detection import DetectionConfig, Detector, load_detector
from ..detection.face_cnn import (COMMAND, FORMAT, FORMAT_ENSEMBLE, MARGIN, NAME, SIZE, FaceCnn,
                                  crops)
from ..detection.proposals import Pyramid
from ..io.storage import WEIGHTS_DIR, save_weights
from .datasets import calibration_split, cbcl19
from .detector_common import CORNERS, constants, load_faces, log
from .face_boxes import box_holds
from .hog_detector import face_box
from .hog_evaluation import turned_faces
from .hog_lone import free_pictures

__all__ = ["CHANNELS", "HIDDEN", "EPOCHS", "THRESHOLD", "PLAIN_THRESHOLD", "extract",
           "placed_boxes", "augment", "varied", "mode", "train", "main"]

CHANNELS = (16, 32, 48)
HIDDEN = 64
EPOCHS = 20
#: Shares of a batch: positives whose surroundings come from a negative (:func:`clutter`),
#: crops with a corner cut off; both 0 (the shipped choice): no clutter step at all (tried at
#: 0.3 and 0.15 with 16 epochs on the calibration people: docs/detection.md, session 21).
CLUTTER, CORNER = 0.0, 0.0
#: Shares of a batch's positives and negatives given :func:`varied`'s harder look (the
#: positives a light, an occluder and clutter behind the face; the negatives the same clutter):
#: VARIED_ON by default since session 23 (built in session 22 as ``--varied``), VARIED with
#: ``--plain`` (none: the file shipped in sessions 21-22).
VARIED = (0.0, 0.0)
VARIED_ON = (0.5, 0.25)
#: The face box inside a crop (its side SIZE / MARGIN about the centre), as shares of SIZE.
_FACE = 1.0 / MARGIN
BATCH = 256
LR = 3e-3
SEED = 21
#: The HOG path's own wrong boxes (the hard negatives) weigh this much more in the loss.
HARD = 3.0
#: Positives' jitter: copies a face, shift (share of the side, each way), log scale, roll (deg).
JITTERED, SHIFT, SCALE, ROLL = 6, 0.12, 0.2, 18.0
#: The HOG searches' filter threshold lowered by this (photos) and FREE_BELOW (face-free).
BELOW, FREE_BELOW = 0.3, 0.3
#: Every TURNED-th photo is also searched turned by +-ANGLE degrees.
TURNED, ANGLE = 2, 25.0
#: A proposal that does not hold the face but whose centre lies within NEAR[0] face box sides
#: of the face box's centre and whose side is NEAR[1] times the face box's: not used (a
#: near-miss of the face is neither a face nor an ear).
NEAR = (0.6, (0.5, 2.2))
#: Random squares a face-free picture; placed squares a face (ears, hair, collar in turn).
RANDOM, PLACED = 4, 4
#: The logit below which a proposal is left out, written with the weights: chosen on the
#: calibration people (docs/detection.md, session 23) as the point of the grid -12, -11, -10,
#: -8, -6, -4, -2, 0 below the first at which a calibration face (image only, with the copies,
#: turned 25 degrees) or a composite's small or big face (hard and blended pastes) is lost at
#: p >= 0.1, 0.2, 0.5 or 0.7 (-4), for the default (varied) training.  PLAIN_THRESHOLD: the
#: same rule for ``--plain``'s network (session 21: lossless up to -10).
THRESHOLD = -6.0
PLAIN_THRESHOLD = -11.0
#: The search the proposals come from (its threshold 0: every scored proposal).
SEARCH = DetectionConfig(proposals="hog", threshold=0.0, roll_angles=(), mirror=False)


def placed_boxes(p68, box, rng, per=PLACED):
    """[(x, y, side)] of ``per`` squares on the head of a face with 68 points ``p68`` and
    reported box (x, y, side): the ears (side 0.25-0.6 of the box's, centred 0.05-0.4 sides
    beyond a jaw end, points 0 and 16), the hair (0.5-1.0, 0.55-0.9 sides above the box's
    centre) and the collar (0.3-0.8, 0.7-1.1 sides below it), in turn."""
    x, y, side = box
    c = np.array([x + side / 2, y + side / 2])
    out = []
    for k in range(per):
        kind = k % 4
        if kind < 2:
            s = side * rng.uniform(0.25, 0.6)
            end = np.asarray(p68[16 if kind else 0], np.float64)
            q = end + [(1 if kind else -1) * rng.uniform(0.05, 0.4) * side,
                       rng.uniform(-0.1, 0.3) * side]
        elif kind == 2:
            s = side * rng.uniform(0.5, 1.0)
            q = c + [rng.uniform(-0.25, 0.25) * side, -rng.uniform(0.55, 0.9) * side]
        else:
            s = side * rng.uniform(0.3, 0.8)
            q = c + [rng.uniform(-0.3, 0.3) * side, rng.uniform(0.7, 1.1) * side]
        out.append((q[0] - s / 2, q[1] - s / 2, s))
    return out


def _near(b, box):
    """Whether a proposal's box b (x, y, side, side) is a near-miss (NEAR) of face box ``box``
    (x, y, side)."""
    d = np.hypot(b[0] + b[2] / 2 - box[0] - box[2] / 2, b[1] + b[2] / 2 - box[1] - box[2] / 2)
    return bool(d < NEAR[0] * box[2] and NEAR[1][0] <= b[2] / box[2] <= NEAR[1][1])


def _searched(det, below):
    """A copy of ``det`` whose filter threshold is lowered by ``below``."""
    out = Detector(det.arrays, det.meta)
    out.hog_t_ = det.hog_t_ - below
    return out


def extract(faces, det, rng, cbcl=None, say=log):
    """(raw crops (n, SIZE, SIZE) float16, labels (n,) int8, hard (n,) bool (the HOG path's
    own wrong boxes), counts {source: (positives, negatives)}) of every example (see the
    module docstring) of ``faces`` [(grey, p68, window)]; ``cbcl`` (k, 19, 19) uint8
    non-faces or None."""
    t0 = time.process_time()
    X, y, hard, counts = [], [], [], {}

    def add(name, raw, label):
        if len(raw):
            X.append(np.asarray(raw, np.float16))
            y.append(np.full(len(raw), label, np.int8))
            hard.append(np.full(len(raw), name.startswith("hog_") and not label, bool))
        p, n = counts.get(name, (0, 0))
        counts[name] = (p + len(raw), n) if label else (p, n + len(raw))

    search, free_search = _searched(det, BELOW), _searched(det, FREE_BELOW)
    turned = turned_faces(faces[::TURNED], ANGLE)
    for name, pictures in (("photos", faces), ("turned", turned)):
        for grey, p68, window in pictures:
            pyr = Pyramid(grey)
            corners = np.asarray(p68, np.float64)[CORNERS]
            box = face_box(window)
            if name == "photos":
                jit = [(*box, 0.0)]
                for _ in range(JITTERED):
                    s = box[2] * np.exp(rng.uniform(-SCALE, SCALE))
                    cx = box[0] + box[2] / 2 + rng.uniform(-SHIFT, SHIFT) * box[2]
                    cy = box[1] + box[2] / 2 + rng.uniform(-SHIFT, SHIFT) * box[2]
                    jit.append((cx - s / 2, cy - s / 2, s, rng.uniform(-ROLL, ROLL)))
                jit = np.array(jit)
                add("annotated", crops(pyr, jit[:, :3], jit[:, 3]), 1)
                add("placed", crops(pyr, placed_boxes(p68, box, rng)), 0)
            rows = search.hog_scored(grey, SEARCH, pyr)
            pos, neg = [], []
            for b, *_ in rows:
                if box_holds(b, corners):
                    pos.append(b)
                elif not _near(b, box):
                    neg.append(b)
            add(f"hog_{name}", crops(pyr, pos), 1)
            add(f"hog_{name}", crops(pyr, neg), 0)
        say(f"{name}: {len(pictures)} pictures, {counts} ({time.process_time() - t0:.0f} s CPU)")
    for grey in free_pictures(faces):
        pyr = Pyramid(grey)
        rows = free_search.hog_scored(grey, SEARCH, pyr)
        add("hog_face_free", crops(pyr, [r[0] for r in rows]), 0)
        h, w = grey.shape
        top = min(h, w)
        if top >= 24:
            side = np.exp(rng.uniform(np.log(24.0), np.log(top), RANDOM))
            rand = np.column_stack([rng.uniform(0, w - side + 1e-9),
                                    rng.uniform(0, h - side + 1e-9), side])
            add("random", crops(pyr, rand), 0)
    say(f"face-free: {counts} ({time.process_time() - t0:.0f} s CPU)")
    if cbcl is not None and len(cbcl):
        import cv2
        add("cbcl_nonfaces", np.stack([cv2.resize(p.astype(np.float32), (SIZE, SIZE),
                                                  interpolation=cv2.INTER_LINEAR)
                                       for p in cbcl]), 0)
    return np.concatenate(X), np.concatenate(y), np.concatenate(hard), counts


def augment(x, rng):
    """Raw crops (n, S, S) float32 0..255 augmented in place of a copy: half mirrored, a gamma
    exp(U(-0.7, 0.7)), a quarter blown out (times U(1, 1.8), clipped at 255: a washed-out
    face) and a quarter sunk (minus U(0, 0.4) of their range, clipped at 0), a third blurred
    (3x3 binomial), noise of sigma U(0, 6) grey levels."""
    x = np.array(x, np.float32)
    n = len(x)
    flip = rng.random(n) < 0.5
    x[flip] = x[flip][:, :, ::-1]
    g = np.exp(rng.uniform(-0.7, 0.7, n))[:, None, None]
    x = 255.0 * (np.clip(x, 0, 255) / 255.0) ** g
    kind = rng.random(n)
    k = rng.uniform(1.0, 1.8, n)[:, None, None]
    x = np.where((kind < 0.25)[:, None, None], np.minimum(x * k, 255.0), x)
    lo = rng.uniform(0.0, 0.4, n)[:, None, None] * np.ptp(x, axis=(1, 2), keepdims=True)
    x = np.where(((kind >= 0.25) & (kind < 0.5))[:, None, None], np.maximum(x - lo, 0.0), x)
    blur = rng.random(n) < 1 / 3
    if blur.any():
        b = x[blur]
        p = np.pad(b, ((0, 0), (1, 1), (1, 1)), mode="edge")
        k = np.array([0.25, 0.5, 0.25], np.float32)
        b = sum(k[i] * p[:, i:i + b.shape[1], 1:-1] for i in range(3))
        p = np.pad(b, ((0, 0), (0, 0), (1, 1)), mode="edge")
        x[blur] = sum(k[i] * p[:, :, i:i + b.shape[2]] for i in range(3))
    x += rng.normal(0, 1, x.shape).astype(np.float32) * rng.uniform(0, 6, n)[:, None, None]
    return x.astype(np.float32)


def clutter(x, y, rng, share=CLUTTER, inner=1.15):
    """Raw crops (n, S, S) with labels y (n,): a copy in which ``share`` of the positives get
    the ring outside their central square (inner / MARGIN of the crop's side, the face box
    grown by ``inner``) from a random negative of the batch (the face stays, what is around
    it is anything: lettering, a cap's brim, another background), and CORNER of all crops a
    corner cut off by a straight edge and filled with 0 or 128 (the turned copies' and
    photos' canvas border)."""
    x = np.array(x, np.float32)
    n, S = len(x), x.shape[1]
    neg = np.nonzero(y == 0)[0]
    half = inner * S / MARGIN / 2
    u = np.abs(np.arange(S) + 0.5 - S / 2)
    ring = (u[:, None] > half) | (u[None, :] > half)
    if len(neg):
        pick = np.nonzero((y == 1) & (rng.random(n) < share))[0]
        src = neg[rng.integers(len(neg), size=len(pick))]
        for i, j in zip(pick, src):
            x[i][ring] = x[j][ring]
    X, Y = np.meshgrid(np.arange(S) + 0.5, np.arange(S) + 0.5)
    for i in np.nonzero(rng.random(n) < CORNER)[0]:
        a = rng.uniform(0, 2 * np.pi)
        d = rng.uniform(0.3, 0.5) * S * np.sqrt(2)
        cut = (X - S / 2) * np.cos(a) + (Y - S / 2) * np.sin(a) > d
        x[i][cut] = 0.0 if rng.random() < 0.5 else 128.0
    return x


def _letters(rng, size):
    """A (size, size) float32 layer in 0..1 of random lettering, shapes or stripes (what
    stands behind a face in photos: signs, logos, sponsor boards, striped walls), drawn with
    OpenCV at 4 times the size and shrunk (anti-aliased)."""
    import cv2
    big = 4 * size
    img = np.zeros((big, big), np.uint8)
    kind = rng.integers(3)
    if kind == 0:                                   # lettering: 1-3 lines of 2-7 characters
        chars = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
        for _ in range(rng.integers(1, 4)):
            text = "".join(chars[i] for i in rng.integers(len(chars), size=rng.integers(2, 8)))
            scale = rng.uniform(0.6, 2.6)
            org = (int(rng.uniform(-0.3, 0.8) * big), int(rng.uniform(0.1, 1.0) * big))
            cv2.putText(img, text, org, int(rng.choice([0, 1, 2, 3, 4, 6, 7])), scale, 255,
                        int(rng.integers(2, 9)), cv2.LINE_AA)
    elif kind == 1:                                 # logos: filled or open shapes
        for _ in range(rng.integers(1, 5)):
            c = tuple(int(v) for v in rng.uniform(0, big, 2))
            r = int(rng.uniform(0.05, 0.3) * big)
            t = -1 if rng.random() < 0.5 else int(rng.integers(3, 12))
            shape = rng.integers(3)
            if shape == 0:
                cv2.circle(img, c, r, 255, t, cv2.LINE_AA)
            elif shape == 1:
                cv2.rectangle(img, (c[0] - r, c[1] - r // 2), (c[0] + r, c[1] + r // 2), 255, t)
            else:
                pts = (np.array(c) + rng.uniform(-r, r, (3, 2))).astype(np.int32)
                cv2.polylines(img, [pts], True, 255, max(t, 3)) if t > 0 else \
                    cv2.fillPoly(img, [pts], 255)
    else:                                           # stripes at an angle, period 3-10 px
        a = rng.uniform(0, np.pi)
        u = np.arange(big) / 4.0
        X, Y = np.meshgrid(u, u)
        period = rng.uniform(3, 10)
        img = (255 * (np.sin(2 * np.pi * (X * np.cos(a) + Y * np.sin(a)) / period) > 0)
               ).astype(np.uint8)
    return cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA).astype(np.float32) / 255


def _face_mask(rng, size):
    """(size, size) bool: an ellipse about the face (the face box's width, 1.2 times its
    height, randomly a little larger or smaller), where clutter behind the face is not drawn."""
    u = np.arange(size) + 0.5 - size / 2
    X, Y = np.meshgrid(u, u)
    ax, ay = (_FACE * size / 2 * rng.uniform(0.9, 1.15) * np.array([1.0, 1.2]))
    return (X / ax) ** 2 + ((Y - 0.05 * size) / ay) ** 2 <= 1.0


def _lit(x, rng):
    """One crop (S, S) 0..255 under a harder light, one of: overexposed and washed out
    (contrast compressed towards white by 0.4-0.8, a gamma 0.5-0.9, gain 1-1.3 clipped at
    255: blown highlights); low contrast (0.2-0.5 about the mean); a strong side light (a
    ramp across the crop at a random angle from 0.15-0.5 to 1, times 1-1.4, clipped); blurred
    (Gaussian sigma 0.7-1.8 px) and JPEG-compressed (quality 10-40)."""
    import cv2
    S = x.shape[0]
    kind = rng.integers(4)
    if kind == 0:
        x = 255.0 - (255.0 - x) * rng.uniform(0.4, 0.8)
        x = 255.0 * (x / 255.0) ** rng.uniform(0.5, 0.9) * rng.uniform(1.0, 1.3)
    elif kind == 1:
        m = x.mean()
        x = m + (x - m) * rng.uniform(0.2, 0.5)
    elif kind == 2:
        a = rng.uniform(0, 2 * np.pi)
        u = (np.arange(S) + 0.5) / S - 0.5
        X, Y = np.meshgrid(u, u)
        t = np.clip(X * np.cos(a) + Y * np.sin(a) + 0.5, 0, 1)
        lo = rng.uniform(0.15, 0.5)
        x = x * (lo + (1 - lo) * t) * rng.uniform(1.0, 1.4)
    else:
        x = cv2.GaussianBlur(np.clip(x, 0, 255).astype(np.float32), (0, 0), rng.uniform(0.7, 1.8))
        ok, buf = cv2.imencode(".jpg", np.clip(x, 0, 255).astype(np.uint8),
                               [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(10, 41))])
        x = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE).astype(np.float32)
    return np.clip(x, 0, 255)


def _occluded(x, rng):
    """One crop (S, S) 0..255 with an occluder on the face's upper part, one of: a cap (its
    lower edge 8-35% down the face box, 1-1.6 times the box wide, filled up to the crop's
    top), a band alone (as wide, 8-25% of the box high: a brim, a visor, a fringe), dark
    glasses (two dark ellipses at the eyes, 22-36% down the face box, and a bridge).  Dark
    (0-60) or light (190-255) with a little texture."""
    import cv2
    S = x.shape[0]
    f = _FACE * S
    top = (S - f) / 2
    x = np.array(x, np.float32)
    grey = rng.uniform(0, 60) if rng.random() < 0.5 else rng.uniform(190, 255)
    kind = rng.integers(3)
    if kind < 2:
        y1 = top + f * (rng.uniform(0.0, 0.15) + rng.uniform(0.08, 0.2))
        w = f * rng.uniform(1.0, 1.6) / 2
        cx = S / 2 + f * rng.uniform(-0.1, 0.1)
        y0 = 0.0 if kind == 0 else y1 - f * rng.uniform(0.08, 0.25)
        layer = np.zeros((4 * S, 4 * S), np.uint8)
        cv2.rectangle(layer, (int(4 * (cx - w)), int(4 * y0)), (int(4 * (cx + w)), int(4 * y1)),
                      255, -1)
        m = cv2.resize(layer, (S, S), interpolation=cv2.INTER_AREA).astype(np.float32) / 255
    else:
        layer = np.zeros((4 * S, 4 * S), np.uint8)
        ey = 4 * (top + f * rng.uniform(0.22, 0.36))
        dx, ax, ay = 4 * f * rng.uniform(0.18, 0.24), 4 * f * rng.uniform(0.14, 0.2), \
            4 * f * rng.uniform(0.08, 0.13)
        for sgn in (-1, 1):
            cv2.ellipse(layer, (int(2 * S + sgn * dx), int(ey)), (int(ax), int(ay)), 0, 0, 360,
                        255, -1, cv2.LINE_AA)
        cv2.line(layer, (int(2 * S - dx), int(ey)), (int(2 * S + dx), int(ey)), 255, 3)
        m = cv2.resize(layer, (S, S), interpolation=cv2.INTER_AREA).astype(np.float32) / 255
        grey = rng.uniform(0, 50)
    fill = grey + rng.normal(0, 6, (S, S))
    return x * (1 - m) + fill * m


def _cluttered(x, rng):
    """One crop (S, S) 0..255 with lettering, shapes or stripes (:func:`_letters`) drawn
    behind the face (outside :func:`_face_mask`), in a grey level 0-255 at opacity 0.6-1."""
    S = x.shape[0]
    layer = _letters(rng, S) * ~_face_mask(rng, S) * rng.uniform(0.6, 1.0)
    return x * (1 - layer) + rng.uniform(0, 255) * layer


def varied(x, y, rng, share=VARIED_ON):
    """Raw crops (n, S, S) 0..255 with labels y (n,): a copy in which ``share[0]`` of the
    positives are each given, independently, a harder light (:func:`_lit`, probability 0.6),
    an occluder on the face's upper part (:func:`_occluded`, 0.35) and clutter behind the face
    (:func:`_cluttered`, 0.5; at least one of the three), and ``share[1]`` of the negatives
    the same clutter (lettering alone is not a face).  Seeded by ``rng``."""
    x = np.array(x, np.float32)
    pos = np.nonzero((y == 1) & (rng.random(len(x)) < share[0]))[0]
    for i in pos:
        do = rng.random(3) < (0.6, 0.35, 0.5)
        if not do.any():
            do[rng.integers(3)] = True
        if do[2]:
            x[i] = _cluttered(x[i], rng)
        if do[1]:
            x[i] = _occluded(x[i], rng)
        if do[0]:
            x[i] = _lit(x[i], rng)
    for i in np.nonzero((y == 0) & (rng.random(len(x)) < share[1]))[0]:
        x[i] = _cluttered(x[i], rng)
    return np.clip(x, 0, 255)


def train(X, y, hard, epochs=EPOCHS, seed=SEED, say=log, vary=VARIED):
    """The torch network (``core.training.cnn.network``, CHANNELS, HIDDEN, one logit) trained
    on raw crops X (n, SIZE, SIZE), labels y (n,) and hard (n,) bool (weighed HARD times in
    the negatives), and its loss per epoch; ``vary`` (positives' share, negatives' share):
    :func:`varied` on each batch first ((0, 0): not at all)."""
    import torch
    from ..landmarks.cnn import normalised
    from .cnn import network
    torch.manual_seed(seed)
    torch.set_num_threads(1)
    rng = np.random.default_rng(seed)
    net = network(CHANNELS, HIDDEN, SIZE, outputs=1)
    steps = epochs * int(np.ceil(len(X) / BATCH))
    opt = torch.optim.Adam(net.parameters(), lr=LR, weight_decay=1e-5)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, LR, total_steps=steps)
    neg = np.where(hard, HARD, 1.0)
    neg = neg / neg[y == 0].sum()
    weight = np.where(y == 1, 1.0 / y.sum(), neg) * len(y) / 2
    history = []
    for epoch in range(epochs):
        order = rng.permutation(len(X))
        total = 0.0
        for start in range(0, len(X), BATCH):
            b = order[start:start + BATCH]
            xb = X[b].astype(np.float32)
            if CLUTTER or CORNER:
                xb = clutter(xb, y[b], rng)
            if vary[0] or vary[1]:
                xb = varied(xb, y[b], rng, vary)
            xb = torch.from_numpy(normalised(augment(xb, rng))[:, None])
            out = net(xb)[:, 0]
            loss = torch.nn.functional.binary_cross_entropy_with_logits(
                out, torch.from_numpy(y[b].astype(np.float32)),
                torch.from_numpy(weight[b].astype(np.float32)))
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(b)
        history.append(round(total / len(X), 5))
        say(f"epoch {epoch + 1} of {epochs}: loss {history[-1]:.4f}")
    return net, history


def _arrays(net, threshold):
    """The network's arrays under ``core.detection.face_cnn``'s names."""
    ps = [p.detach().numpy().astype(np.float32) for p in net.parameters()]
    k = (len(ps) - 4) // 2
    out = {}
    for i in range(k):
        out[f"conv{i}_weight"], out[f"conv{i}_bias"] = ps[2 * i], ps[2 * i + 1]
    out["hidden_weight"], out["hidden_bias"] = ps[2 * k], ps[2 * k + 1]
    out["out_weight"], out["out_bias"] = ps[2 * k + 2], ps[2 * k + 3]
    out["threshold"] = np.float32(threshold)
    return out


def _stacked(members):
    """One member's arrays (:func:`_arrays`) as they are, or several members' stacked on a
    first axis (format FORMAT_ENSEMBLE; the threshold shared)."""
    if len(members) == 1:
        return members[0]
    return {k: members[0][k] if k == "threshold" else np.stack([m[k] for m in members])
            for k in members[0]}


def mode(plain=False, threshold=None):
    """(shares of :func:`varied` (positives, negatives), threshold) of a training: the
    default VARIED_ON and THRESHOLD, ``plain`` VARIED and PLAIN_THRESHOLD; ``threshold`` not
    None: that threshold."""
    vary, t = (VARIED, PLAIN_THRESHOLD) if plain else (VARIED_ON, THRESHOLD)
    return vary, t if threshold is None else float(threshold)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m core.training.face_cnn",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=None, help="weights directory (default core/weights)")
    ap.add_argument("--threshold", type=float, default=None,
                    help="the logit below which a proposal is left out (default THRESHOLD, "
                         "with --plain PLAIN_THRESHOLD)")
    ap.add_argument("--epochs", type=int, default=None)
    ap.add_argument("--rows", default=None, metavar="NPZ", help="also save the crops here")
    ap.add_argument("--from-rows", default=None, metavar="NPZ",
                    help="train on crops saved by --rows instead of searching again")
    ap.add_argument("--quick", action="store_true", help="60 photos, one epoch (a check)")
    ap.add_argument("--seeds", default=None, metavar="S,S,...",
                    help="an ensemble: one network per seed on the same crops, written as one "
                         "file of format FORMAT_ENSEMBLE (the members' mean logit)")
    kind = ap.add_mutually_exclusive_group()
    kind.add_argument("--varied", action="store_true",
                      help="train on harder-looking crops too (varied: a harder light, "
                           "occluders on the face's upper part, clutter behind the face; the "
                           "same clutter on some negatives), shares VARIED_ON: the default "
                           "since session 23, so this flag changes nothing")
    kind.add_argument("--plain", action="store_true",
                      help="without the varied crops (VARIED), threshold PLAIN_THRESHOLD: the "
                           "file shipped in sessions 21-22")
    ap.add_argument("--seed", type=int, default=SEED,
                    help="the training's seed (torch and the batches; the crops' extraction "
                         f"keeps seed {SEED}, so every seed learns on the same crops)")
    args = ap.parse_args(argv)
    vary, threshold = mode(args.plain, args.threshold)
    fit = calibration_split()[0]
    records = fit[:60] if args.quick else fit
    epochs = args.epochs or (1 if args.quick else EPOCHS)
    t0 = time.process_time()
    if args.from_rows:
        with np.load(args.from_rows) as rows:
            X, y, hard = rows["X"], rows["y"], rows["hard"]
            counts = json.loads(str(rows["counts"]))
    else:
        cbcl = cbcl19()["train_nonfaces"]
        with constants({"HOG_CNN": None}):      # the proposals it learns on: without itself
            X, y, hard, counts = extract(load_faces(records), load_detector(),
                                         np.random.default_rng(SEED),
                                         cbcl[:200] if args.quick else cbcl)
        if args.rows:
            np.savez(args.rows, X=X, y=y, hard=hard, counts=json.dumps(counts))
    log(f"{len(y)} crops, {int(y.sum())} positives ({time.process_time() - t0:.0f} s CPU)")
    seeds = [int(v) for v in args.seeds.split(",")] if args.seeds else [args.seed]
    nets = [train(X, y, hard, epochs, seed, vary=vary) for seed in seeds]
    history = nets[0][1] if len(seeds) == 1 else [h for _, h in nets]
    arrays = _stacked([_arrays(net, threshold) for net, _ in nets])
    meta = {"format_version": FORMAT if len(seeds) == 1 else FORMAT_ENSEMBLE,
            "data": f"faces68 training people less the calibration people ({len(records)} "
                    "photos of calibration_split()[0]) and their face-free crops, the shipped "
                    "detector.npz's HOG proposals on them, CBCL training non-faces (research "
                    "use; see core.training.face_cnn)",
            "command": COMMAND + (" --quick" if args.quick else "")
            + (" --plain" if args.plain else "")
            + (f" --threshold {threshold:g}" if threshold != mode(args.plain)[1] else "")
            + (f" --epochs {args.epochs}" if args.epochs else "")
            + (f" --seeds {args.seeds}" if len(seeds) > 1 else
               f" --seed {seeds[0]}" if seeds[0] != SEED else ""),
            "network": {"convs": len(CHANNELS), "channels": list(CHANNELS), "hidden": HIDDEN,
                        "size": SIZE, "margin": MARGIN,
                        **({"members": len(seeds)} if len(seeds) > 1 else {})},
            "settings": {"epochs": epochs, "batch": BATCH, "lr": LR,
                         "seed": seeds[0] if len(seeds) == 1 else seeds,
                         "jitter": [JITTERED, SHIFT, SCALE, ROLL], "below": BELOW,
                         "free_below": FREE_BELOW, "turned": [TURNED, ANGLE],
                         "near": [NEAR[0], list(NEAR[1])], "hard": HARD,
                         "clutter": CLUTTER, "corner": CORNER, "random": RANDOM, "placed": PLACED,
                         "varied": list(vary)}}
    model = FaceCnn(arrays, meta)
    s = np.concatenate([model.logits(X[i:i + 4096].astype(np.float32))
                        for i in range(0, len(X), 4096)])
    meta["metrics"] = {
        "examples": int(len(y)), "positives": int(y.sum()),
        "counts_positives_negatives": {k: list(v) for k, v in counts.items()},
        "loss_per_epoch": history,
        "training_accuracy": round(float(((s >= 0) == (y == 1)).mean()), 4),
        "training_faces_below_threshold": round(float((s[y == 1] < threshold).mean()), 4),
        "training_others_below_threshold": round(float((s[y == 0] < threshold).mean()), 4),
        "cpu_seconds": round(time.process_time() - t0, 1)}
    path = save_weights(NAME, arrays, meta, args.out or WEIGHTS_DIR)
    log(f"wrote {path}: {json.dumps(meta['metrics'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
