"""SVM face detection with a calibrated confidence (paper, Section 2.1).

The paper runs an SVM face detector (Kienzle et al. 2005, its reference [13]) because it
returns a confidence with each face; that confidence picks one face among several and the
best frame of a video.  The detector is three layers, one module each:

- ``core.detection.scoring``: the trained arrays and the numpy decisions: every window is a
  19x19 normalised grey patch scored by an RBF SVM (STYLE.md, habit 5), its decision mapped
  to a probability by Platt's sigmoid fitted on people kept out of SVM training, so that
  scores compare across images and video frames;
- ``core.detection.proposals``: the candidate windows, from one of three proposal stages
  (``DetectionConfig.proposals``; the default, ``"auto"``, takes "haar" where OpenCV can be
  imported and "hog" where it cannot, as in a stock Blender, which ships numpy but not
  cv2): OpenCV's Haar cascade (Viola & Jones, [14]) whose boxes the SVM scores over a small
  neighbourhood; ``"hog"``: numpy HOG pose filters over the pyramid (``core.detection.hog``,
  after Dalal & Triggs and Felzenszwalb et al.) whose boxes the SVM scores as it scores Haar
  boxes, then hill-climbs (the OpenCV-free path); or a pure-numpy linear + RBF cascade over
  an image pyramid (after Romdhani et al. [11] and Kienzle et al. [13]; less accurate than
  both here, bench/detection.py, kept for weights without the HOG stage);
- this module: the search (the image, and beyond the paper its mirror image and turned
  copies), one face per place, the second looks, and the public functions; its settings,
  ``DetectionConfig``, are ``core.detection.detection_config``'s.

Deviations from the paper: we train our own detector (CBCL + faces68 + mined hard
negatives) instead of the Matlab library, the confidence is a calibrated probability rather
than the raw SVM output, and by default the candidates come from a Haar cascade (where it
finds no face at all, the HOG path takes a second look: ``DetectionConfig.second_look``; the
HOG path takes one by itself below its filter threshold where it finds no confident face, or
as an option by the numpy cascade, ``second_look_after``).

Coordinates: original image pixels, x right, y down, origin top-left, pixel centres at
integer coordinates; a box (x, y, w, h) spans [x, x + w) x [y, y + h).
"""

import threading
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from .crop import REFERENCE_SIZE, crop_square, rotation
from . import hog_context, hog_proposals
from .detection_config import (HOG_LOOKS, PROPOSALS, SECOND_LOOKS, DetectionConfig,
                               with_hog_look)
from .hog_proposals import HogScanner
from .proposals import Pyramid, base_factor, best_windows, box_overlap, nms
from .scoring import READ_VERSIONS, REMAKE
from ..errors import NoFaceFound
from ..io.images import check_image
from ..io.imageops import to_grey
from ..io.storage import load_weights

__all__ = ["Detection", "DetectionConfig", "Detector", "detect_faces", "best_face", "crop_face",
           "load_detector", "PROPOSALS", "SECOND_LOOKS", "HOG_LOOKS", "with_hog_look"]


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


class Detector(HogScanner):
    """The trained detector: its arrays and decisions (``core.detection.scoring.Scorer``),
    the scan for candidate windows (``core.detection.proposals.Scanner``, with the HOG
    proposals ``core.detection.hog_proposals.HogScanner``) and the search
    of an image for faces (:meth:`detect`).  Made by :func:`load_detector` or, in
    training, from arrays."""

    def detect(self, image, config=DetectionConfig(), frame=None):
        """See :func:`detect_faces` (``image`` may also be (H, W) float grey; not validated
        here)."""
        grey = to_grey(image)
        # one Pyramid for the HOG searches of the image as it is (the HOG path's and its
        # second look's, or the Haar path's HOG look), its levels' features kept between them
        pyramid = Pyramid(grey)
        pyramid.hog_cache = {}
        before = getattr(_REUSED, "pyramid", None)
        _REUSED.pyramid = (grey, pyramid)
        try:
            return self._detect(grey, config, frame)
        finally:
            _REUSED.pyramid = before

    def _detect(self, grey, config, frame):
        """:meth:`detect` of grey (H, W) float32."""
        found = self._look(grey, config, frame)
        if self.proposals(config) == "hog":     # the HOG path's own faces, not the second look
            found = hog_context.lone_better(found, grey, hog_proposals.HOG_LONE)
        name = self.second_look_name(config)
        if name is not None and (not found or SECOND_LOOKS[name][2] == "no confident face"
                                 and found[0].score < config.second_look):
            look = self.second_look_config(config)
            best = [d for d in self._look(grey, look, frame)[:1] if d.score >= config.second_look]
            found = _one_per_face(found + best, config.overlap) if best else found
        return found[:config.max_faces] if config.max_faces else found

    def second_look_name(self, config):
        """The key of ``SECOND_LOOKS`` of the second look after ``config``'s search, or None:
        no second look (``second_look`` None, no look named in ``second_look_after`` follows
        the stage ``config.proposals`` resolves to, or weights without the second stage)."""
        if config.second_look is None:
            return None
        stage = self.proposals(config)
        names = [k for k in config.second_look_after if SECOND_LOOKS[k][0] == stage]
        if not names:
            return None
        second = SECOND_LOOKS[names[0]][1]
        return None if second in ("hog", "hog_below") and self.hog_rule_ is None else names[0]

    def second_look_stage(self, config):
        """The stage that takes the second look after ``config``'s ("hog", "cascade" or
        "hog_below"; ``SECOND_LOOKS``), or None (:meth:`second_look_name`)."""
        name = self.second_look_name(config)
        return None if name is None else SECOND_LOOKS[name][1]

    def second_look_config(self, config):
        """The config of the second look after ``config``'s search (None: none): its stage's
        proposals ("hog_below": "hog" with ``hog_below`` = ``hog_proposals.SECOND_BELOW``),
        no second look of its own, and the image as it is unless ``second_look_copies``."""
        second = self.second_look_stage(config)
        if second is None:
            return None
        look = replace(config, proposals=second, second_look_after=()) if second != "hog_below" \
            else replace(config, proposals="hog", second_look_after=(),
                         hog_below=hog_proposals.SECOND_BELOW)
        if not config.second_look_copies:
            look = replace(look, roll_angles=(), mirror=False)
        return look

    def _look(self, grey, config, frame):
        """The faces of ``grey`` by ``config``'s proposal stage, best first: the image as it
        is, and its copies where it holds no face of ``config.copies_below`` (the HOG stage's
        then less those the beside rule leaves out, ``hog_proposals.HOG_BESIDE``, and those
        the context stage leaves out, ``hog_proposals.HOG_CONTEXT``)."""
        found = self._search(grey, config, frame)
        if (config.roll_angles or config.mirror) and not (
                found and found[0].score >= config.copies_below):
            found = _one_per_face(found + self._search_copies(grey, config, frame),
                                  config.overlap)
        if self.proposals(config) == "hog":
            found = hog_context.context_better(
                _beside_better(found, hog_proposals.HOG_BESIDE), grey, hog_proposals.HOG_CONTEXT)
        return found

    def _search_copies(self, grey, config, frame):
        """The faces of the mirror image and the turned copies ``config`` asks for, their
        boxes mapped back onto the image (each with the angle of its copy)."""
        # The turned copies are larger than the photo: search them from the same smallest face.
        h, w = grey.shape
        smallest = max(config.min_face, config.min_face_fraction * min(h, w))
        # The HOG stage's copies are made of the image block-reduced by m, the power of two
        # its first level would sample from anyway (Pyramid.base): a large photo's copies,
        # and the maps that turn them, then cost what a small photo's do (m is 1 below a
        # shorter side of about 1,100 px, where nothing changes).
        m = self.copies_reduction(smallest) if self.proposals(config) == "hog" else 1
        src = grey if m == 1 else (_pyramid_of(grey) or Pyramid(grey)).base(m)[1]
        wr = src.shape[1]
        copy = replace(config, min_face=smallest / m, min_face_fraction=0.0,
                       max_face=config.max_face / m,
                       threshold=max(config.threshold, config.copies_threshold))
        copies = [(0.0, np.ascontiguousarray(src[:, ::-1]),
                   lambda q: np.column_stack([wr - 1 - q[:, 0], q[:, 1]]))] if config.mirror else []
        numpy_only = self.proposals(config) != "haar"
        copies += [(float(a), *_turned(src, a, numpy_only)) for a in config.roll_angles]
        found = []
        for angle, canvas, to_reduced in copies:
            for d in self._search(canvas, copy, frame):
                # a reduced px's centre is the centre of its m x m original px
                c = to_reduced(np.array([d.center]))[0] * m + (m - 1) / 2
                side = d.box[2] * m
                found.append(replace(d, box=(c[0] - side / 2, c[1] - side / 2, side, side),
                                     angle=angle))
        return found

    def copies_reduction(self, smallest):
        """The factor (a power of two, 1 for none) by which the HOG stage's copies of an image
        searched from faces of ``smallest`` original px are block-reduced: the largest not
        above its first level's original px per level px (``HogScanner.hog_scales``)."""
        return base_factor(self.hog_first_scale(smallest))

    def _search(self, grey, config, frame):
        """The faces of ``grey`` as it is (upright), best first, one per place (the HOG
        stage's from the Pyramid :meth:`detect` made where ``grey`` is its image)."""
        stage = self.proposals(config)
        if stage == "haar":
            return self._boxed_faces(self.haar_candidates(grey, config), frame, config)
        if stage == "hog":
            found = [Detection(tuple(float(v) for v in box), p, d, frame, int(n))
                     for box, d, n, _, p in self.hog_scored(grey, config, _pyramid_of(grey))
                     if p >= config.threshold]
            return _one_per_face(found, config.overlap)
        return self._cascade_faces(grey, config, frame)

    def _cascade_faces(self, grey, config, frame):
        x, windows = self.candidates(grey, config)
        if not len(x):
            return []
        d = self.score_windows(x)
        live = np.isfinite(d)
        if not live.any():
            return []
        d, boxes = d[live], self.report_box(windows[live])
        out = []
        for i, members, near in nms(boxes, d, config.overlap):
            p = float(self.probability(d[i], len(near)))
            if p < config.threshold:
                continue
            # The box is the decision-weighted mean of the windows merged into it.
            wts = np.exp(d[members] - d[i])
            box = (boxes[members] * wts[:, None]).sum(0) / wts.sum()
            out.append(Detection(tuple(float(v) for v in box), p, float(d[i]), frame,
                                 int(len(near))))
        # Best first by probability (the count can reorder the NMS order), then decision.
        return _best_first(out)

    def _boxed_faces(self, candidates, frame, config):
        """Faces from proposed Haar boxes: each box's best-scoring window, Platt's
        probability with the Haar proposals' coefficients."""
        x, windows, group, counts = candidates
        if not len(x):
            return []
        d = self.final_decision(x)
        boxes = self.report_box(windows)
        out = []
        for k, i in best_windows(d, group, len(counts)):   # each box's best window for it
            box, di = boxes[i], d[i]
            n = max(counts[k], 1.0)
            p = float(self.probability(di, n, haar=True))
            if p >= config.threshold:
                out.append(Detection(tuple(float(v) for v in box), p, float(di), frame, int(n)))
        # Two Haar boxes may land on one face: keep the better.
        return _one_per_face(out, config.overlap)


#: The Pyramid (with its hog_cache) of the image :meth:`Detector.detect` searches in this
#: thread: (grey, Pyramid), or None.
_REUSED = threading.local()


def _pyramid_of(grey):
    """The Pyramid :meth:`Detector.detect` made for ``grey`` (the same array), else None."""
    held = getattr(_REUSED, "pyramid", None)
    return held[1] if held is not None and held[0] is grey else None


def _best_first(found):
    """Detections sorted by probability, then decision, best first (stable)."""
    return sorted(found, key=lambda det: (-det.score, -det.decision))


def _one_per_face(found, overlap):
    """The detections best first, each dropped that overlaps (IoU > ``overlap``) a better
    one kept: one face found by two Haar boxes, or in the image and a copy of it."""
    kept = []
    for d in _best_first(found):
        if not kept or not (box_overlap(d.box, [k.box for k in kept])[0] > overlap).any():
            kept.append(d)
    return kept


def _beside_better(found, rule):
    """The detections ``found`` (best first) less each whose decision is below ``rule``'s
    third entry and whose box side is at most its first times that of a more probable one
    kept of probability at least its fourth, its centre within its second of that box's
    sides of the other's centre (``hog_proposals.HOG_BESIDE``; None: ``found`` as it is)."""
    if not rule:
        return found
    share, reach, below, confident = rule
    kept = []
    for d in found:
        (cx, cy), side = d.center, d.box[2]
        if d.decision < below and any(
                k.score >= confident and k.score >= d.score and side <= share * k.box[2]
                and np.hypot(cx - k.center[0], cy - k.center[1]) <= reach * k.box[2]
                for k in kept):
            continue
        kept.append(d)
    return kept


def _turned(grey, angle, numpy_only=False):
    """grey (H, W) float turned by ``angle`` degrees about its centre, on a canvas that holds
    all of it (the rest mid-grey), and the map (n, 2) canvas px -> original px: a face
    upright on the canvas is rolled by ``angle`` in the photo (``core.detection.crop``'s
    convention).  OpenCV turns it where it imports, unless ``numpy_only`` (the numpy
    proposal stages: the same boxes with and without OpenCV)."""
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
        if numpy_only:
            raise ImportError("numpy only")
        import cv2
        canvas = cv2.warpAffine(np.asarray(grey, np.float32), m, (cw, ch),
                                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=128.0)
    except ImportError:  # pragma: no cover - the numpy path, where OpenCV is missing
        from ..io.imageops import bilinear_sample
        # to_original of every canvas px (u, v), its offsets from c_can made in place
        q = np.empty((ch, cw, 2))
        q[:, :, 0] = np.arange(cw, dtype=np.float64) - c_can[0]
        q[:, :, 1] = (np.arange(ch, dtype=np.float64) - c_can[1])[:, None]
        p = q.reshape(-1, 2) @ R.T
        p += c_img
        x, y = p[:, 0], p[:, 1]
        inside = (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
        # only the canvas px inside the photo sampled (each px's sample is its own; the
        # corners, about half a 30-degree canvas, are mid-grey)
        canvas = np.full(ch * cw, 128.0)
        canvas[inside] = bilinear_sample(np.asarray(grey, np.float32), x[inside], y[inside])
        canvas = canvas.reshape(ch, cw)
    return canvas, to_original


@lru_cache(maxsize=1)
def load_detector():
    """The shipped detector from core/weights/detector.npz (+ .json)."""
    arrays, meta = load_weights("detector", set(READ_VERSIONS), remake=REMAKE)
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
