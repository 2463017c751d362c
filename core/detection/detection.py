"""SVM face detection with a calibrated confidence (paper, Section 2.1).

The paper runs an SVM face detector (Kienzle et al. 2005, its reference [13]) because it
returns a confidence with each face; that confidence picks one face among several and the
best frame of a video.  Every window the detector scores is a 19x19 grey patch (the CBCL
size) framed by the eye and mouth centres, normalised to zero mean and unit std; the score is
an RBF SVM, ``decision = exp(-gamma |x - sv|^2) @ dual_coef + intercept`` computed in numpy
(STYLE.md, habit 5), on the window minus its best-fit brightness plane with the corners
masked (:func:`rbf_features`), averaged with its mirror image near the boundary.  The
decision is mapped to a probability by Platt's sigmoid, fitted on people kept out of SVM
training, so that scores compare across images and video frames.

Candidate windows come from one of two proposal stages (``DetectionConfig.proposals``; the
default, ``"auto"``, takes "haar" where OpenCV can be imported and "cascade" where it cannot,
as in a stock Blender, which ships numpy but not cv2):

- ``"haar"``: OpenCV's Haar cascade (Viola & Jones, the paper's reference [14],
  ``haarcascade_frontalface_alt2``) proposes boxes with a permissive neighbour count; each
  box is mapped to a scan window by a rule fitted in training and the SVM scores it over
  3x3 shifts and three scales.  The probability uses the SVM decision and the Haar box's
  raw neighbour count.  Needs cv2 at run time (the core decodes images with it already).
- ``"cascade"``: pure numpy, after Romdhani et al. ([11]) and Kienzle et al. ([13]): every
  window of an image pyramid is scored by two linear SVMs at once (one FFT correlation per
  level, window sums from integral images), 3x3 local maxima survive, then an RBF SVM on 24
  PCA dimensions and the full RBF SVM; overlapping windows are merged (NMS).  Slower and
  less accurate than "haar" here (bench/detection.py), kept as the OpenCV-free path.

Deviations from the paper: we train our own detector (CBCL + faces68 + mined hard
negatives) instead of the Matlab library, the confidence is a calibrated probability rather
than the raw SVM output, and by default the candidates come from a Haar cascade.

Coordinates: original image pixels, x right, y down, origin top-left, pixel centres at
integer coordinates; a box (x, y, w, h) spans [x, x + w) x [y, y + h).
"""

from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from .crop import REFERENCE_SIZE, crop_square, rotation
from ..errors import InvalidInput, NoFaceFound
from ..io.images import check_image
from ..io.imageops import block_reduce, to_grey
from ..io.storage import load_weights

__all__ = ["Detection", "DetectionConfig", "Detector", "detect_faces", "best_face", "crop_face",
           "load_detector", "WINDOW", "FORMAT_VERSION", "REMAKE"]

#: Side of the classifier's window in pyramid pixels (the CBCL patch size).
WINDOW = 19
FORMAT_VERSION = 1
#: Final decisions above this are averaged with the mirrored window's (see score_windows).
MIRROR_FROM = -1.0
REMAKE = "python -m core.training.detector"


@dataclass(frozen=True)
class DetectionConfig:
    """Settings of :func:`detect_faces`.

    min_face: smallest face box side searched, original px (the box is the reported one,
      about brow to chin; below 24 px a face has too little detail for the later stages).
    min_face_fraction: the smallest face searched is also at least this fraction of the
      image's shorter side (0 = off): a 1920x1080 photo is searched from 65 px up, which
      keeps large photos fast (measured: 0.05 took 0.37 s, 0.06 0.29 s for a
      1080p group photo); a face that small in a large photo is useless for a 3D head.
    max_face: largest face box side searched, original px; 0 = the image's shorter side.
    scale_step: ratio between pyramid levels (> 1); smaller finds more, slower.
    threshold: smallest calibrated probability (0..1) reported as a face; 0.1 was chosen
      on the calibration people as the highest threshold with the best detection rate at
      fewer than 0.05 wrong boxes per photo ("calibration_sweep" in
      core/weights/detector.json; Haar proposals with minNeighbors 1).
    overlap: intersection-over-union (0..1) above which two boxes are one face.
    scale_step applies to the numpy cascade only (the Haar proposals use OpenCV's 1.1).
    max_faces: at most this many faces are returned (best first); 0 = all.
    proposals: where candidate windows come from: "haar" = OpenCV's Haar cascade
      (haarcascade_frontalface_alt2, needs cv2 at run time), whose boxes the SVM then scores
      over a small neighbourhood of positions and scales; "cascade" = the pure-numpy
      linear + RBF cascade over the whole pyramid (no cv2); "auto" = "haar" when cv2 can be
      imported (and the weights have the Haar stage), else "cascade".
    Copies of the image searched as well (beyond the paper), one face found in several
    keeping its most confident detection:
    roll_angles: degrees at which the image is also searched turned: the detector, like the
      paper's, finds faces within about 15 degrees of upright; a head rolled further is
      found in a copy turned by about that much, and its Detection then carries the angle
      (its crop is turned with it).  () searches upright only.
    mirror: also search the image's mirror image: the detector is not mirror-symmetric (a
      head turned 30 degrees one way scores 0.19, the other way 0.68), and a face the
      mirror shows is as much a face.  Its box is mirrored back (the crop rule's small
      horizontal offset, 0.8% of the box, is not).
    copies_below: the copies are searched only when the image as it is holds no face at
      least this probable (above 1: always).  The reconstruction takes the most confident
      face, and a confident upright one is what it takes; the copies cost about three times
      the search of the image itself, which a photo with a clear upright face is spared.
    copies_threshold: smallest probability at which a face found only in a copy is reported
      (at least ``threshold``): more probable than not.  The copies add windows where false
      faces can come from, and they are searched exactly when the image holds no clear
      face, where a false one is likeliest to win: einstein.jpg's wall scores 0.23 as it is
      and 0.44 mirrored (its rolled head is found in no copy).  Searching the turned copies
      always, every third faces68 validation photo got 14 false boxes from them at 0.1 (9
      from the image itself), 2 from 0.5 on.
    """

    min_face: float = 24.0
    min_face_fraction: float = 0.06
    max_face: float = 0.0
    scale_step: float = 1.2
    threshold: float = 0.1
    overlap: float = 0.3
    max_faces: int = 0
    proposals: str = "auto"
    roll_angles: tuple = (-30.0, 30.0)
    mirror: bool = True
    copies_below: float = 0.9
    copies_threshold: float = 0.5

    def __post_init__(self):
        if self.proposals not in ("auto", "haar", "cascade"):
            raise InvalidInput('proposals must be "auto", "haar" or "cascade"; got '
                               f'{self.proposals!r}.')
        if not self.min_face >= 8:
            raise InvalidInput(f"min_face must be at least 8 px; got {self.min_face}.")
        if not 0.0 <= self.min_face_fraction <= 0.5:
            raise InvalidInput("min_face_fraction must be in [0, 0.5]; got "
                               f"{self.min_face_fraction}.")
        if not (self.max_face == 0 or self.max_face >= self.min_face):
            raise InvalidInput("max_face must be 0 (no limit) or at least min_face; got "
                               f"{self.max_face}.")
        if not 1.02 <= self.scale_step <= 2.0:
            raise InvalidInput(f"scale_step must be between 1.02 and 2; got {self.scale_step}.")
        if not 0.0 <= self.threshold < 1.0:
            raise InvalidInput(f"threshold is a probability in [0, 1); got {self.threshold}.")
        if not 0.0 < self.overlap < 1.0:
            raise InvalidInput(f"overlap must be in (0, 1); got {self.overlap}.")
        if not all(-90.0 <= float(a) <= 90.0 and float(a) != 0.0 for a in self.roll_angles):
            raise InvalidInput("roll_angles must be non-zero degrees in [-90, 90] (upright is "
                               f"always searched); got {self.roll_angles}.")
        if not self.copies_below > 0.0:
            raise InvalidInput("copies_below must be positive (above 1: always search the "
                               f"copies); got {self.copies_below}.")
        if not 0.0 <= self.copies_threshold < 1.0:
            raise InvalidInput("copies_threshold is a probability in [0, 1); got "
                               f"{self.copies_threshold}.")


@dataclass(frozen=True)
class Detection:
    """One face: box (x, y, w, h) in original px (square, w == h), score = calibrated
    probability that it is a face (comparable across images and frames), decision = the
    final SVM's raw output (finer than score for ranking near score 1), frame = video
    frame index or None for a still image, windows = scan windows merged into this face,
    angle = degrees the face is rolled (the box is then turned by it about its centre; see
    ``core.detection.crop``; 0 for an upright face)."""

    box: tuple
    score: float
    decision: float
    frame: int = None
    windows: int = 1
    angle: float = 0.0

    @property
    def center(self):
        x, y, w, h = self.box
        return (x + w / 2.0, y + h / 2.0)


class Detector:
    """The trained cascade (numpy prediction only; training is core.training.detector).

    Arrays (all float32 unless said): ``linear_w`` (L,19,19), ``linear_b`` (L,),
    ``linear_t`` (L,) thresholds of the L linear stages (on the normalised window); for each
    RBF stage k = 0..K-1 (on rbf_features, 329 values): optional ``rbf{k}_proj`` (329, q)
    PCA projection, ``rbf{k}_sv`` (n_k, q or 329) support vectors (float16 when large),
    ``rbf{k}_coef`` (n_k,) dual coefficients, ``rbf{k}_b`` () intercept, ``rbf{k}_gamma``
    (), ``rbf{k}_t`` () threshold (unused for the last); ``platt`` (3,) = (A, B, C) for the
    numpy cascade, C on the log of the number of merged windows;
    ``box_rule`` (3,) = (dx, dy, scale) mapping a scan window to the reported box;
    ``crop_rule`` (3,) = (cx, cy, side) mapping a box to the 200x200 crop (see crop_face);
    ``haar_rule`` (3,) = (r, ox, oy): a Haar box (x, y, s, s) proposes the scan window of
    side r s centred at (x + (0.5 + ox) s, y + (0.5 + oy) s); ``platt_haar`` (3,) = Platt's
    (A, B, C) for Haar proposals, C on the log of the Haar box's raw neighbour count.
    """

    def __init__(self, arrays, meta=None):
        self.arrays = {k: np.asarray(v) for k, v in arrays.items()}
        self.meta = meta or {}
        a = self.arrays
        #: (L,19,19) linear filters, intercepts and thresholds, applied in sequence.
        self.linear_w_ = a["linear_w"].astype(np.float64).reshape(-1, WINDOW, WINDOW)
        self.linear_b_ = np.atleast_1d(a["linear_b"]).astype(np.float64)
        self.linear_t_ = np.atleast_1d(a["linear_t"]).astype(np.float64)
        self._spectra = {}
        self.rbf_ = []
        k = 0
        while f"rbf{k}_sv" in a:
            sv = a[f"rbf{k}_sv"].astype(np.float32)
            proj = a.get(f"rbf{k}_proj")
            self.rbf_.append((None if proj is None else proj.astype(np.float32), sv,
                              np.einsum("ij,ij->i", sv, sv), a[f"rbf{k}_coef"]
                              .astype(np.float32), float(a[f"rbf{k}_b"]),
                              float(a[f"rbf{k}_gamma"]), float(a[f"rbf{k}_t"])))
            k += 1
        self.platt_ = tuple(float(v) for v in a["platt"])
        self.box_rule_ = tuple(float(v) for v in a["box_rule"])
        self.crop_rule_ = tuple(float(v) for v in a["crop_rule"])
        self.haar_rule_ = tuple(float(v) for v in a["haar_rule"]) if "haar_rule" in a else None
        self.platt_haar_ = tuple(float(v) for v in a["platt_haar"]) if "platt_haar" in a \
            else self.platt_

    # -- the decision functions (numpy; equal to scikit-learn's, see the tests) --------

    @staticmethod
    def rbf_decision(x, sv, sv_sq, coef, intercept, gamma):
        """RBF SVM decision for rows x (n,d): exp(-gamma |x - sv|^2) @ coef + intercept."""
        x = np.asarray(x, np.float32)
        d2 = np.einsum("ij,ij->i", x, x)[:, None] + sv_sq[None, :] - 2.0 * (x @ sv.T)
        np.maximum(d2, 0, out=d2)
        return np.exp(-gamma * d2) @ coef + intercept

    def probability(self, decision, count=1):
        """Platt's sigmoid of the final decision value d of a face and the number n of
        windows merged into it: 1 / (1 + exp(A d + C log n + B)) (Platt 1999, extended by
        the count of overlapping detections, the evidence Rowley et al. and Viola & Jones
        threshold on)."""
        a, b, c = self.platt_
        z = a * np.asarray(decision, np.float64) + c * np.log(np.asarray(count, np.float64)) + b
        return 1.0 / (1.0 + np.exp(np.clip(z, -50, 50)))

    def score_windows(self, windows):
        """Final decision for normalised windows (n, 361) that passed the linear stages;
        -inf where an earlier RBF stage rejects.  Returns (n,) float64.

        The RBF stages see :func:`rbf_features` of the window; the last one's decision d is,
        where d > MIRROR_FROM, averaged with that of the mirrored window (faces are
        symmetric and the SVM was trained on both; far below the boundary it cannot matter).
        """
        out = np.full(len(windows), -np.inf)
        alive = np.arange(len(windows))
        x = rbf_features(windows)
        for i, (proj, sv, sv_sq, coef, b, gamma, t) in enumerate(self.rbf_):
            if not len(alive):
                break
            if i == len(self.rbf_) - 1:
                out[alive] = self.final_decision(windows[alive], x)
            else:
                d = self.rbf_decision(x if proj is None else x @ proj, sv, sv_sq, coef, b,
                                      gamma)
                keep = d >= t
                alive, x = alive[keep], x[keep]
        return out

    def final_decision(self, windows, features=None):
        """The last RBF stage on normalised windows (n, 361), averaged with the mirrored
        window's decision where it exceeds MIRROR_FROM.  Returns (n,) float64."""
        proj, sv, sv_sq, coef, b, gamma, _ = self.rbf_[-1]
        x = rbf_features(windows) if features is None else features
        d = self.rbf_decision(x if proj is None else x @ proj, sv, sv_sq, coef, b, gamma)
        near = np.nonzero(d > MIRROR_FROM)[0]
        if len(near):
            w = windows[near].reshape(-1, WINDOW, WINDOW)[:, :, ::-1].reshape(len(near), -1)
            m = rbf_features(w)
            d[near] = (d[near] + self.rbf_decision(m if proj is None else m @ proj, sv, sv_sq,
                                                   coef, b, gamma)) / 2
        return d.astype(np.float64)

    # -- scanning ----------------------------------------------------------------------

    def scales(self, shape, config):
        """Pyramid scales (original px per level px), smallest first."""
        h, w = shape
        box_scale = self.box_rule_[2]
        # A window of side WINDOW at scale s reports a box of side WINDOW * s * box_scale.
        s_min = max(config.min_face, config.min_face_fraction * min(h, w)) / (WINDOW * box_scale)
        largest = min(h, w) if config.max_face == 0 else config.max_face
        s_max = min(largest / (WINDOW * box_scale), min(h, w) / WINDOW)
        out = []
        s = s_min
        while s <= s_max + 1e-9:
            out.append(s)
            s *= config.scale_step
        return out

    def candidates(self, grey, config):
        """Windows of every level passing the linear stage.

        Returns (windows (n,361) float32 normalised, boxes (n,4) float64 scan windows in
        original px)."""
        h, w = grey.shape
        bases = {1: grey.astype(np.float32)}
        all_x, all_boxes = [], []
        for s in self.scales((h, w), config):
            m = 1
            while m * 2 <= s:
                m *= 2
            if m not in bases:
                bases[m] = block_reduce(bases[m // 2], 2)
            level = _resample(bases[m], s / m, int(w / s), int(h / s), m)
            if level.shape[0] < WINDOW or level.shape[1] < WINDOW:
                continue
            x, boxes = self._level_candidates(level, s)
            if len(x):
                all_x.append(x)
                all_boxes.append(boxes)
        if not all_x:
            return np.zeros((0, WINDOW * WINDOW), np.float32), np.zeros((0, 4))
        return np.concatenate(all_x), np.concatenate(all_boxes)

    def linear_maps(self, level):
        """Window mean, std (floored) and the L linear decisions of every window of a level,
        each (h - 18, w - 18), top-left indexed: w_l . (x - mean) / std + b_l."""
        mean, std = _window_stats(level)
        h, w = level.shape
        fh, fw = _fast_len(h), _fast_len(w)
        spec = np.fft.rfft2(level - level.mean(), (fh, fw))
        out = []
        for l in range(len(self.linear_w_)):
            key = (l, fh, fw)
            if key not in self._spectra:
                self._spectra[key] = np.fft.rfft2(self.linear_w_[l, ::-1, ::-1], (fh, fw))
            corr = np.fft.irfft2(spec * self._spectra[key], (fh, fw))[WINDOW - 1:h, WINDOW - 1:w]
            # corr was taken on (level - its mean): add that mean back through the filter sum.
            wsum = self.linear_w_[l].sum()
            out.append((corr + (level.mean() - mean) * wsum) / std + self.linear_b_[l])
        return mean, std, out

    def _level_candidates(self, level, s):
        mean, std, lin = self.linear_maps(level)
        ok = np.ones(mean.shape, bool)
        for l, t in enumerate(self.linear_t_):
            ok &= lin[l] >= t
        # Keep only 3x3 local maxima of the last linear decision: neighbouring windows of one
        # face are near-duplicates, the RBF stages see the best-aligned one.  Ties go to the
        # first window in raster order.
        iy, ix = np.nonzero(ok)
        if len(iy):
            last = np.pad(np.where(ok, lin[-1], -np.inf), 1, constant_values=-np.inf)
            v = last[iy + 1, ix + 1]
            keep = np.ones(len(iy), bool)
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    if dy == 0 and dx == 0:
                        continue
                    nb = last[iy + 1 + dy, ix + 1 + dx]
                    keep &= (v > nb) if (dy, dx) < (0, 0) else (v >= nb)
            iy, ix = iy[keep], ix[keep]
        if not len(iy):
            return np.zeros((0, WINDOW * WINDOW), np.float32), np.zeros((0, 4))
        views = np.lib.stride_tricks.sliding_window_view(level, (WINDOW, WINDOW))
        x = views[iy, ix].reshape(len(iy), -1)
        x = (x - mean[iy, ix, None]) / std[iy, ix, None]
        side = WINDOW * s
        boxes = np.stack([ix * s, iy * s, np.full(len(iy), side), np.full(len(iy), side)], 1)
        return x.astype(np.float32), boxes

    def report_box(self, windows):
        """Scan windows (n,4) -> reported face boxes (n,4): scaled by box_rule about the
        window centre shifted by (dx, dy) window sides."""
        dx, dy, k = self.box_rule_
        side = windows[:, 2]
        cx = windows[:, 0] + side * (0.5 + dx)
        cy = windows[:, 1] + side * (0.5 + dy)
        return np.stack([cx - k * side / 2, cy - k * side / 2, k * side, k * side], 1)

    def haar_candidates(self, grey, config):
        """Windows around OpenCV Haar cascade boxes.  Each grouped Haar box (with its count
        of raw neighbours) is mapped to a scan window by haar_rule (fitted in training) and
        the SVM scores that window shifted by -1, 0, 1 window px and scaled by 1/1.1, 1, 1.1.
        Returns (windows (n,361) normalised, boxes (n,4) scan windows, group (n,) Haar box
        index, counts (m,) raw neighbours per Haar box)."""
        cc = _haar_cascade()
        h, w = grey.shape
        side = max(config.min_face, config.min_face_fraction * min(h, w))
        # A Haar box of side hs reports a face box of about hs * r * box_scale.
        r, ox, oy = self.haar_rule_
        min_size = int(max(20, side / (r * self.box_rule_[2])))
        big = min(h, w) if config.max_face == 0 else config.max_face / (r * self.box_rule_[2])
        img = np.clip(grey + 0.5, 0, 255).astype(np.uint8)
        # Large images: run the Haar cascade on a copy shrunk so that the smallest face is
        # HAAR_MIN_SIZE px there (its scan starts there anyway; this saves the per-scale
        # resizing of the full image); the SVM then scores full-resolution windows.
        f = max(1.0, min_size / HAAR_MIN_SIZE)
        if f > 1.0:
            import cv2
            img = cv2.resize(img, (max(1, int(w / f)), max(1, int(h / f))),
                             interpolation=cv2.INTER_AREA)
        ms = int(round(min_size / f))
        rects, counts = cc.detectMultiScale2(img, scaleFactor=1.1, minNeighbors=HAAR_NEIGHBOURS,
                                             minSize=(ms, ms),
                                             maxSize=(int(big / f), int(big / f)))
        if len(rects) == 0:
            return (np.zeros((0, WINDOW * WINDOW), np.float32), np.zeros((0, 4)),
                    np.zeros(0, int), np.zeros(0))
        rects = np.asarray(rects, np.float64) * f
        wins = []
        for k, (x, y, hw, _) in enumerate(rects):
            ws = r * hw
            cx, cy = x + hw * (0.5 + ox), y + hw * (0.5 + oy)
            for f in (1 / 1.1, 1.0, 1.1):
                shifts = [(0, 0)] if f != 1.0 else [(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)]
                S = ws * f / WINDOW
                for i, j in shifts:
                    wins.append((cx + i * S - ws * f / 2, cy + j * S - ws * f / 2, S, k))
        wins = np.array(wins)
        x = sample_windows(grey, wins[:, :3])
        boxes = np.stack([wins[:, 0], wins[:, 1], wins[:, 2] * WINDOW, wins[:, 2] * WINDOW], 1)
        return normalise_windows(x), boxes, wins[:, 3].astype(int), np.asarray(counts, np.float64)

    def detect(self, image, config=DetectionConfig(), frame=None):
        """See :func:`detect_faces`."""
        grey = to_grey(image)
        if not config.roll_angles and not config.mirror:
            return self._detect_upright(grey, config, frame)
        alone = replace(config, max_faces=0, roll_angles=(), mirror=False)
        found = self._detect_upright(grey, alone, frame)
        if found and found[0].score >= config.copies_below:
            return found[:config.max_faces] if config.max_faces else found
        # The turned copies are larger than the photo: search them from the same smallest face.
        h, w = grey.shape
        smallest = max(config.min_face, config.min_face_fraction * min(h, w))
        copy = replace(alone, min_face=smallest, min_face_fraction=0.0,
                       threshold=max(config.threshold, config.copies_threshold))
        copies = [(0.0, np.ascontiguousarray(grey[:, ::-1]),
                   lambda q: np.column_stack([w - 1 - q[:, 0], q[:, 1]]))] if config.mirror else []
        copies += [(float(a), *_turned(grey, a)) for a in config.roll_angles]
        for angle, canvas, to_original in copies:
            for d in self._detect_upright(canvas, copy, frame):
                c = to_original(np.array([d.center]))[0]
                side = d.box[2]
                found.append(replace(d, box=(c[0] - side / 2, c[1] - side / 2, side, side),
                                     angle=angle))
        # One face found at several angles: keep its most confident detection.
        found.sort(key=lambda det: (-det.score, -det.decision))
        kept = []
        for d in found:
            if not any(_iou(d.box, k.box) > config.overlap for k in kept):
                kept.append(d)
        return kept[:config.max_faces] if config.max_faces else kept

    def proposals(self, config):
        """The proposal stage ``config`` asks for, with "auto" resolved: "haar" or
        "cascade"."""
        if config.proposals != "auto":
            return config.proposals
        return "haar" if self.haar_rule_ is not None and _have_opencv() else "cascade"

    def _detect_upright(self, grey, config, frame):
        if self.proposals(config) == "haar":
            return self._detect_haar(grey, config, frame)
        x, windows = self.candidates(grey, config)
        if not len(x):
            return []
        d = self.score_windows(x)
        live = np.isfinite(d)
        if not live.any():
            return []
        d, boxes = d[live], self.report_box(windows[live])
        out = []
        for i, members, near in _nms(boxes, d, config.overlap):
            p = float(self.probability(d[i], len(near)))
            if p < config.threshold:
                continue
            # The box is the decision-weighted mean of the windows merged into it.
            wts = np.exp(d[members] - d[i])
            box = (boxes[members] * wts[:, None]).sum(0) / wts.sum()
            out.append(Detection(tuple(float(v) for v in box), p, float(d[i]), frame,
                                 int(len(near))))
        # Best first by probability (the count can reorder the NMS order), then decision.
        out.sort(key=lambda det: (-det.score, -det.decision))
        if config.max_faces:
            out = out[:config.max_faces]
        return out

    def _detect_haar(self, grey, config, frame):
        if self.haar_rule_ is None:
            raise InvalidInput("These detector weights have no Haar proposal stage; use "
                               f'DetectionConfig(proposals="cascade") or `{REMAKE}`.')
        x, windows, group, counts = self.haar_candidates(grey, config)
        if not len(x):
            return []
        d = self.final_decision(x)
        boxes = self.report_box(windows)
        a, b, c = self.platt_haar_
        cand = []
        for k in range(len(counts)):
            idx = np.nonzero(group == k)[0]
            i = idx[np.argmax(d[idx])]
            n = max(counts[k], 1.0)
            p = 1.0 / (1.0 + np.exp(np.clip(a * d[i] + c * np.log(n) + b, -50, 50)))
            cand.append((float(p), float(d[i]), boxes[i], int(n)))
        cand.sort(key=lambda t: (-t[0], -t[1]))
        # Two Haar boxes may land on one face: keep the better.
        kept = []
        for p, dd, box, n in cand:
            if p < config.threshold:
                continue
            if any(_iou(box, k.box) > config.overlap for k in kept):
                continue
            kept.append(Detection(tuple(float(v) for v in box), p, dd, frame, n))
        if config.max_faces:
            kept = kept[:config.max_faces]
        return kept


#: Haar boxes need this many raw neighbours to be proposed (OpenCV's minNeighbors).
HAAR_NEIGHBOURS = 1
#: The Haar cascade runs on a copy of the image in which the smallest face is this many px.
HAAR_MIN_SIZE = 24


def _turned(grey, angle):
    """grey (H, W) float turned by ``angle`` degrees about its centre, on a canvas that holds
    all of it (the rest mid-grey), and the map (n, 2) canvas px -> original px: a face
    upright on the canvas is rolled by ``angle`` in the photo (``core.detection.crop``'s convention)."""
    h, w = grey.shape
    R = rotation(angle)
    cw = int(np.ceil(abs(w * R[0, 0]) + abs(h * R[0, 1])))
    ch = int(np.ceil(abs(w * R[0, 1]) + abs(h * R[0, 0])))
    c_img = np.array([(w - 1) / 2, (h - 1) / 2])
    c_can = np.array([(cw - 1) / 2, (ch - 1) / 2])

    def to_original(q):
        return (np.asarray(q, np.float64) - c_can) @ R.T + c_img
    # canvas q samples original R (q - c_can) + c_img
    m = np.concatenate([R, (c_img - R @ c_can)[:, None]], axis=1)
    try:
        import cv2
        canvas = cv2.warpAffine(np.asarray(grey, np.float32), m, (cw, ch),
                                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=128.0)
    except ImportError:  # pragma: no cover - the numpy path, where OpenCV is missing
        from ..io.imageops import bilinear_sample
        u, v = np.meshgrid(np.arange(cw, dtype=np.float64), np.arange(ch, dtype=np.float64))
        p = to_original(np.stack([u.ravel(), v.ravel()], 1))
        inside = (p[:, 0] >= 0) & (p[:, 0] <= w - 1) & (p[:, 1] >= 0) & (p[:, 1] <= h - 1)
        canvas = np.where(inside, bilinear_sample(np.asarray(grey, np.float32), p[:, 0],
                                                  p[:, 1]), 128.0).reshape(ch, cw)
    return canvas, to_original


def _have_opencv():
    """Whether cv2 imports now (not cached: a test, or a user, may take it away)."""
    try:
        import cv2  # noqa: F401
    except ImportError:
        return False
    return True


@lru_cache(maxsize=1)
def _haar_cascade():
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise InvalidInput('Haar proposals need OpenCV (opencv-python-headless); install it '
                           f'or use DetectionConfig(proposals="cascade") ({exc}).')
    cc = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_alt2.xml")
    if cc.empty():  # pragma: no cover
        raise InvalidInput("OpenCV's haarcascade_frontalface_alt2.xml is missing; use "
                           'DetectionConfig(proposals="cascade").')
    return cc


def _iou(a, b):
    ix = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = ix * iy
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def normalise_windows(w):
    """(n,19,19) or (n,361) windows -> (n,361) float32, zero mean, unit std (floor 2)."""
    w = np.asarray(w, np.float64).reshape(len(w), -1)
    m = w.mean(1, keepdims=True)
    s = np.maximum(w.std(1, keepdims=True), 2.0)
    return ((w - m) / s).astype(np.float32)


def sample_windows(grey, wins):
    """(n,19,19) float32 windows of a grey image; wins (n,3) = (x0, y0, S): top-left corner
    and original px per window px (window pixel u has its centre at x0 + (u + 0.5) S - 0.5),
    sampled bilinearly from the image block-reduced by the power of two m <= S, as the
    pyramid does."""
    from ..io.imageops import bilinear_sample
    bases = {1: np.asarray(grey, np.float32)}
    out = np.zeros((len(wins), WINDOW, WINDOW), np.float32)
    u = np.arange(WINDOW) + 0.5
    for k, (x0, y0, S) in enumerate(wins):
        m = 1
        while m * 2 <= S:
            m *= 2
        while m not in bases:
            q = max(b for b in bases if b < m)
            bases[q * 2] = block_reduce(bases[q], 2)
        xs = (x0 + u * S - 0.5 - (m - 1) / 2) / m
        ys = (y0 + u * S - 0.5 - (m - 1) / 2) / m
        X, Y = np.meshgrid(xs, ys)
        out[k] = bilinear_sample(bases[m], X, Y)
    return out


def _plane_basis():
    u = np.arange(WINDOW, dtype=np.float64) - (WINDOW - 1) / 2
    X, Y = np.meshgrid(u, u)
    A = np.stack([np.ones(WINDOW * WINDOW), X.ravel(), Y.ravel()], 1)      # (361, 3)
    # An oval mask that drops the corners (background more often than face).
    mask = ((X / 9.5) ** 2 + (Y / 10.5) ** 2).ravel() <= 1.15
    return A, np.linalg.pinv(A), mask


_PLANE, _PLANE_PINV, FEATURE_MASK = _plane_basis()


def rbf_features(windows):
    """The RBF stages' input (after Sung & Poggio / Osuna et al.): the normalised window
    (n, 361) minus its best-fit brightness plane (lighting correction), the corners cut by
    an oval mask, renormalised to zero mean and unit std: (n, 329) float32."""
    x = np.asarray(windows, np.float32)
    x = x - (x @ _PLANE_PINV.T.astype(np.float32)) @ _PLANE.T.astype(np.float32)
    x = x[:, FEATURE_MASK]
    x = x - x.mean(1, keepdims=True)
    return x / np.maximum(x.std(1, keepdims=True), 1e-3)


def _resample(base, f, w2, h2, m):
    """Bilinear, separable: level pixel (u, v) samples the original pixel whose centre is at
    ((u + 0.5) s - 0.5) with s = f * m; ``base`` is the original block-reduced by m."""
    hb, wb = base.shape
    # original coordinate -> base coordinate: (X - (m - 1) / 2) / m
    ys = np.clip(((np.arange(h2) + 0.5) * f * m - 0.5 - (m - 1) / 2) / m, 0, hb - 1)
    xs = np.clip(((np.arange(w2) + 0.5) * f * m - 0.5 - (m - 1) / 2) / m, 0, wb - 1)
    y0 = np.minimum(ys.astype(np.int64), hb - 2)
    x0 = np.minimum(xs.astype(np.int64), wb - 2)
    fy = (ys - y0).astype(np.float32)[:, None]
    fx = (xs - x0).astype(np.float32)[None, :]
    rows = base[y0] * (1 - fy) + base[y0 + 1] * fy
    return rows[:, x0] * (1 - fx) + rows[:, x0 + 1] * fx


def _window_stats(level, min_std=2.0):
    """Mean and std of every WINDOW x WINDOW window (top-left indexed), via integral images;
    std is floored at min_std grey levels so that flat windows normalise to ~0."""
    lv = level.astype(np.float64)
    lv = lv - lv.mean()          # smaller sums: less cancellation in the variance
    n = WINDOW * WINDOW

    def box_sum(a):
        ii = np.zeros((a.shape[0] + 1, a.shape[1] + 1))
        ii[1:, 1:] = a.cumsum(0).cumsum(1)
        return ii[WINDOW:, WINDOW:] - ii[:-WINDOW, WINDOW:] - ii[WINDOW:, :-WINDOW] + \
            ii[:-WINDOW, :-WINDOW]

    s1, s2 = box_sum(lv), box_sum(lv * lv)
    mean = s1 / n
    var = np.maximum(s2 / n - mean * mean, 0)
    return mean + level.mean(dtype=np.float64), np.maximum(np.sqrt(var), min_std)


@lru_cache(maxsize=512)
def _fast_len(n):
    """Smallest m >= n whose prime factors are 2, 3 and 5 (fast FFT sizes)."""
    m = n
    while True:
        k = m
        for p in (2, 3, 5):
            while k % p == 0:
                k //= p
        if k == 1:
            return m
        m += 1


def _nms(boxes, scores, overlap):
    """Greedy non-maximum suppression, best first: [(kept index, indices averaged into its
    box, indices suppressed by it (itself included)), ...].
    A window joins a kept one when their IoU exceeds ``overlap`` or one mostly contains the
    other (intersection > 0.7 of the smaller)."""
    order = np.argsort(-scores, kind="stable")
    x1, y1 = boxes[:, 0], boxes[:, 1]
    x2, y2 = x1 + boxes[:, 2], y1 + boxes[:, 3]
    area = boxes[:, 2] * boxes[:, 3]
    alive = np.ones(len(boxes), bool)
    out = []
    for i in order:
        if not alive[i]:
            continue
        iw = np.clip(np.minimum(x2[i], x2) - np.maximum(x1[i], x1), 0, None)
        ih = np.clip(np.minimum(y2[i], y2) - np.maximum(y1[i], y1), 0, None)
        inter = iw * ih
        iou = inter / (area[i] + area - inter)
        near = alive & ((iou > overlap) | (inter > 0.7 * np.minimum(area[i], area)))
        # Only windows of similar placement refine the box; all near ones are suppressed.
        members = np.nonzero(alive & (iou > 0.5))[0]
        near_idx = np.nonzero(near)[0]
        alive[near] = False
        out.append((i, members if len(members) else np.array([i]), near_idx))
    return out


@lru_cache(maxsize=1)
def load_detector():
    """The shipped detector from core/weights/detector.npz (+ .json)."""
    arrays, meta = load_weights("detector", {FORMAT_VERSION}, remake=REMAKE)
    return Detector(arrays, meta)


def detect_faces(image, config=DetectionConfig(), detector=None):
    """Every face in ``image`` at any scale from ``config.min_face`` up, best first.

    image: (H, W, 3) uint8 RGB (or (H, W) grey), y down, origin top-left.
    Returns a list of :class:`Detection` (box in original px, score = calibrated
    probability); an empty list when there is no face (not an error: a caller that needs a
    face raises core.errors.NoFaceFound).  Paper, Section 2.1.
    """
    image = check_image(image)
    detector = detector or load_detector()
    return detector.detect(image, config)


def best_face(image, config=DetectionConfig(), detector=None, rank=0):
    """The most confident face of ``image`` (the paper keeps only that one, Section 2.1), or
    with ``rank`` the face of that rank (0 the most confident, 1 the next, ...: another
    person of a group photo); raises core.errors.NoFaceFound when there is none (or fewer
    faces than the rank asks)."""
    found = detect_faces(image, config, detector)
    if not found:
        raise NoFaceFound(
            "No face was found in the image. Use a photo with a face seen from the front, "
            f"at least {config.min_face:g} px tall; or give the landmarks by hand.")
    if not 0 <= rank < len(found):
        raise NoFaceFound(f"Face {rank} was asked for, but the image shows {len(found)} "
                          f"face{'s' if len(found) > 1 else ''} (0 to {len(found) - 1}, the "
                          "most confident first).")
    return found[rank]


def crop_face(image, detection, detector=None, size=REFERENCE_SIZE):
    """The 200x200 reference crop of a detection (paper, Section 2.1).

    Rule (fitted once in training so that eye and mouth corners land at stable places; the
    numbers are in core/weights/detector.json, "crop_rule"): with the box (x, y, w, h),
    centre = (x + cx * w, y + cy * w), side = side_factor * w; the square is resampled to
    size x size with core.detection.crop.crop_square.  For a rolled face (``detection.angle``) the
    square and the rule's offset from the box centre turn with it.  Returns a
    core.detection.crop.FaceCrop, whose from_original / to_original map points between the crop and
    the image.
    """
    image = check_image(image)
    detector = detector or load_detector()
    cx, cy, k = detector.crop_rule_
    x, y, w, _ = detection.box
    centre = np.array([x + cx * w, y + cy * w])
    if detection.angle:     # a rolled face: the rule's offset from the box centre turns too
        centre = np.array([x + w / 2, y + w / 2]) + rotation(detection.angle) @ [
            (cx - 0.5) * w, (cy - 0.5) * w]
    return crop_square(image, centre, k * w, size, detection.angle)
