"""The best frame of a video: the clip's main subject, then its most confident, frontal,
sharp frame (paper, 2.1, with tracks).

The paper runs its detector on every frame and keeps the single frame with the highest
detection score, arguing that the detection that best matches the prototypical (frontal)
face the detector responds to also suits the later stages best.  A clip with more than one
person needs one step more, which the paper does not take: which person the clip is about.
Here the faces are first linked into tracks across the examined frames (a face continues
a track when its box overlaps the track's last box by at least ``track_overlap`` (IoU)
and it looks the same, the correlation of the two boxes' grey pixels at least
``track_likeness`` (the best over shifts of up to 16% of the box side); a track ends after ``track_gap`` examined frames without its face).
The tracks are ranked by their weight, the sum over their faces of the face's size (box
side over the frame's shorter side) times its sharpness (:func:`sharpness`): the person
seen largest, longest and sharpest is track 0, the clip's subject, and a small, soft
bystander weighs little however confident its detections are.

Within the chosen track the paper's rule picks the frame.  Confidences are calibrated
probabilities (core.detection), which saturate near 1 on a good clip, so they are binned
(width ``tie_tolerance``); within the top bin a frame at least ``sharp_fraction`` as sharp
as the track's median comes first (a blink of motion blur loses), then the more frontal
face (left-right mirror symmetry, :func:`frontality`), then the raw SVM decision, then
the earlier frame.  Every key is a total order, so the same clip always gives the same
frame and track.

Frames are decoded with OpenCV (the only OpenCV use besides image decoding); images are
(H, W, 3) uint8 RGB, y down, origin top-left, pixels.
"""

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .crop import crop_square
from .detection import DetectionConfig, crop_face, load_detector
from ..errors import Cancelled, InvalidInput, NoFaceFound, UnreadableVideo
from ..io.imageops import to_grey

__all__ = ["VideoConfig", "BestFrame", "Track", "best_frame", "read_frame", "frontality",
           "sharpness", "is_video", "VIDEO_SUFFIXES"]

#: Default smallest face in a video frame, as a fraction of the frame's shorter side.
VIDEO_MIN_FACE_FRACTION = 0.15

VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm", ".mpg", ".mpeg", ".wmv",
                  ".ogv", ".flv")

#: Frame images kept per track while the clip is read (its best faces by the rule without
#: the sharpness gate); the chosen frame is read again only when it is not among them.
_KEEP = 6
#: The shift (px of a 32-px appearance patch, 1.25 box sides) over which two faces are
#: compared: 4 px is 16% of the box side.
_SHIFT = 4


def is_video(path):
    """Whether ``path`` (str, bytes or Path) names a video: its suffix, in any case, is one
    of VIDEO_SUFFIXES.  None and "" are not videos."""
    return bool(path) and Path(os.fsdecode(path)).suffix.lower() in VIDEO_SUFFIXES


@dataclass(frozen=True)
class VideoConfig:
    """Settings of :func:`best_frame`.

    stride: examine every stride-th frame (1 = all; raise it for long clips).
    tie_tolerance: width of the probability bins (0..1) within which confidences tie and the
      sharper, more frontal face wins.
    The detector's settings are the one ``DetectionConfig`` of the run (``best_frame``'s
    ``detection``); a frame differs from a photo in two, which are this config's own fields
    (``frame_detection`` applies them):
    min_face_fraction: the smallest face searched in a frame, as a fraction of its shorter
      side (in place of ``DetectionConfig.min_face_fraction``): 0.15 is 43 px in a 360x288
      frame; the frame chosen feeds a 3D reconstruction, so smaller faces are useless, and it
      makes a frame faster to scan than the still-image default (bench/detection.py).
    copies: also search each frame's turned and mirrored copies (``DetectionConfig.
      roll_angles`` and ``mirror``); off by default: they would triple the time per frame,
      and the frame chosen is the most confident, most frontal face anyway.
    frame: use this frame (0-based) and no other, the user's choice (a blink or motion
      blur in the automatic one); None: search the clip.
    The tracks (module docstring):
    track_overlap: smallest IoU (0..1) of a face's box with a track's last box to continue it.
    track_likeness: smallest correlation (-1..1) of their grey pixels (the best over small
      shifts).
    track_gap: examined frames a track may miss its face and still continue (0: none).
    sharp_fraction: within a track, a frame at least this fraction (0..1) as sharp as the
      track's median comes before a softer one of the same confidence bin.
    """

    stride: int = 1
    tie_tolerance: float = 0.02
    min_face_fraction: float = VIDEO_MIN_FACE_FRACTION
    copies: bool = False
    frame: int = None
    track_overlap: float = 0.3
    track_likeness: float = 0.5
    track_gap: int = 3
    sharp_fraction: float = 0.5

    def __post_init__(self):
        if not (isinstance(self.stride, int) and self.stride >= 1):
            raise InvalidInput(f"stride must be a whole number of frames >= 1; got {self.stride}.")
        if self.frame is not None and not (isinstance(self.frame, int) and self.frame >= 0):
            raise InvalidInput(f"frame must be a frame number >= 0 (or None: search the clip); "
                               f"got {self.frame!r}.")
        if not 0.0 < self.tie_tolerance <= 1.0:
            raise InvalidInput(f"tie_tolerance must be in (0, 1]; got {self.tie_tolerance}.")
        if not 0.0 <= self.min_face_fraction <= 0.5:
            raise InvalidInput("min_face_fraction must be in [0, 0.5]; got "
                               f"{self.min_face_fraction}.")
        if not 0.0 < self.track_overlap <= 1.0:
            raise InvalidInput(f"track_overlap is an IoU in (0, 1]; got {self.track_overlap}.")
        if not -1.0 <= self.track_likeness <= 1.0:
            raise InvalidInput("track_likeness is a correlation in [-1, 1]; got "
                               f"{self.track_likeness}.")
        if not (isinstance(self.track_gap, int) and self.track_gap >= 0):
            raise InvalidInput(f"track_gap must be a whole number of frames >= 0; got "
                               f"{self.track_gap!r}.")
        if not 0.0 <= self.sharp_fraction <= 1.0:
            raise InvalidInput(f"sharp_fraction must be in [0, 1]; got {self.sharp_fraction}.")

    def frame_detection(self, detection):
        """The DetectionConfig a frame is searched with: ``detection`` with this config's
        ``min_face_fraction`` and, unless ``copies``, no turned or mirrored copies."""
        return replace(detection, min_face_fraction=self.min_face_fraction,
                       **({} if self.copies else {"roll_angles": (), "mirror": False}))


@dataclass(frozen=True, eq=False)
class Track:
    """One person followed through the clip.

    index: the track's rank (0 = the clip's subject, the largest weight); detections: its
    faces in frame order (core.detection.Detection, frame set); size: the median box side
    over the frame's shorter side (0..1); sharpness: the median :func:`sharpness` of its
    faces; weight: the sum over its faces of size times sharpness (the ranking);
    best: its chosen face (the rule within a track, module docstring)."""

    index: int
    detections: tuple
    size: float
    sharpness: float
    weight: float
    best: object

    @property
    def frames(self):
        """(first, last) frame index (0-based) the face is seen in."""
        return (self.detections[0].frame, self.detections[-1].frame)


@dataclass(frozen=True, eq=False)
class BestFrame:
    """frame_index (0-based), image (H,W,3) uint8 RGB of that frame, detection (its box in
    that frame's pixels, frame set), crop (core.detection.crop.FaceCrop, 200x200), frontality
    of the chosen face (-1..1), frames_examined, frames_with_face; detections: every face of
    every examined frame, track by track in the tracks' order, each track's in the ranking
    order (best first); tracks: the :class:`Track` list, subject first; track: the chosen
    track's index; detection_tracks: the track index of each of ``detections``; measures:
    (frontality, sharpness, size) of each of ``detections`` (:func:`frontality`,
    :func:`sharpness`, box side over the frame's shorter side)."""

    frame_index: int
    image: np.ndarray
    detection: object
    crop: object
    frontality: float
    frames_examined: int
    frames_with_face: int
    detections: tuple
    tracks: tuple = ()
    track: int = 0
    detection_tracks: tuple = ()
    measures: tuple = ()


def frontality(image, detection, size=32):
    """Left-right mirror symmetry of the face box: the correlation (-1..1) between the
    box's normalised grey pixels (resampled to size x size) and their mirror image."""
    return _patch_measures(image, detection, size)[0]


def sharpness(image, detection, size=64):
    """How sharp the face is at a fixed scale: the variance of the Laplacian of the box's
    grey pixels resampled to ``size`` x ``size`` over their variance (dimensionless, >= 0;
    0 for a flat box).  At a fixed scale a face smaller than ``size`` px, or blurred, scores
    low; one larger is judged by its detail relative to its size."""
    x, y, w, h = detection.box
    patch = to_grey(crop_square(image, (x + w / 2, y + h / 2), w, size, detection.angle).image)
    lap = (patch[1:-1, :-2] + patch[1:-1, 2:] + patch[:-2, 1:-1] + patch[2:, 1:-1]
           - 4.0 * patch[1:-1, 1:-1])
    var = float(patch.var())
    return float(lap.var() / var) if var > 1e-9 else 0.0


def _patch_measures(image, detection, size=32):
    """(frontality, appearance): :func:`frontality` and the grey pixels of the box enlarged
    by 1.25, resampled to size x size, for :func:`_likeness`."""
    x, y, w, h = detection.box
    centre = (x + w / 2, y + h / 2)
    patch = to_grey(crop_square(image, centre, w, size, detection.angle).image)
    patch = patch - patch.mean()
    mirror = patch[:, ::-1]
    denom = math.sqrt(float((patch * patch).sum() * (mirror * mirror).sum())) or 1.0
    wide = to_grey(crop_square(image, centre, 1.25 * w, size, detection.angle).image)
    return float((patch * mirror).sum() / denom), wide


def _likeness(a, b, shift=_SHIFT):
    """Whether two faces look the same: the largest correlation (-1..1) of the centre of
    appearance ``a`` with the windows of ``b`` shifted by up to ``shift`` px each way (a
    detector's box moves by a few percent of its side from frame to frame)."""
    n = a.shape[0] - 2 * shift
    centre = a[shift:shift + n, shift:shift + n].ravel()
    centre = centre - centre.mean()
    windows = np.lib.stride_tricks.sliding_window_view(b, (n, n)).reshape(-1, n * n)
    windows = windows - windows.mean(1, keepdims=True)
    norms = np.sqrt((windows * windows).sum(1) * float(centre @ centre))
    return float(np.max((windows @ centre) / np.maximum(norms, 1e-9)))


def _iou(a, b):
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    iw = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    ih = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    inter = iw * ih
    union = aw * ah + bw * bh - inter
    return inter / union if union > 0 else 0.0


def _rank_key(detection, front, tie_tolerance, sharp=True):
    """Larger is better: (confidence bin, sharp enough, frontality, decision, earlier frame)."""
    return (math.floor(detection.score / tie_tolerance + 1e-9), bool(sharp), front,
            detection.decision, -detection.frame)


class _Open:
    """A track being followed: its faces as (detection, frontality, sharpness, size), the
    last box and appearance, the examined-frame count when last seen, and the images of its
    best faces by the ungated rule {frame: image}."""

    def __init__(self, face, appearance, seen, image, tie_tolerance):
        self.faces, self.images, self.tie = [], {}, tie_tolerance
        self.add(face, appearance, seen, image)

    def add(self, face, appearance, seen, image):
        self.faces.append(face)
        self.box, self.appearance, self.seen = face[0].box, appearance, seen
        self.images[face[0].frame] = image
        if len(self.images) > _KEEP:
            keys = {f[0].frame: _rank_key(f[0], f[1], self.tie) for f in self.faces
                    if f[0].frame in self.images}
            del self.images[min(keys, key=keys.get)]


def _link(tracks, faces, examined, image, config):
    """Continue the open ``tracks`` with this frame's ``faces`` [(face tuple, appearance)]
    (greedy, the largest overlap plus likeness first); returns the indices of the faces
    left over (each opens a track)."""
    live = [t for t in tracks if examined - t.seen <= config.track_gap + 1]
    pairs = []
    for i, t in enumerate(live):
        for j, (face, appearance) in enumerate(faces):
            iou = _iou(t.box, face[0].box)
            like = _likeness(t.appearance, appearance)
            if iou >= config.track_overlap and like >= config.track_likeness:
                pairs.append((iou + like, i, j))
    used_t, used_f = set(), set()
    for _, i, j in sorted(pairs, key=lambda p: (-p[0], p[1], p[2])):
        if i in used_t or j in used_f:
            continue
        used_t.add(i)
        used_f.add(j)
        live[i].add(*faces[j], examined, image)
    return [j for j in range(len(faces)) if j not in used_f]


def read_frame(path, index):
    """Frame ``index`` (0-based) of the video at ``path`` as (H,W,3) uint8 RGB, decoded the
    way ``best_frame`` reads it (every frame grabbed in order: exact, unlike seeking).
    Raises UnreadableVideo when the file has fewer frames."""
    cap, _ = _open(path)
    try:
        for _ in range(int(index)):
            if not cap.grab():
                break
        ok, frame = cap.read()
    finally:
        cap.release()
    if not ok or frame is None:
        raise UnreadableVideo(f"{Path(path).name} has no frame {index} that OpenCV can decode.")
    return np.ascontiguousarray(frame[:, :, ::-1])


def _open(path):
    path = Path(path)
    if not path.is_file():
        raise UnreadableVideo(f"The video {path} does not exist.")
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise UnreadableVideo("OpenCV (opencv-python-headless) is needed to decode video but "
                              f"is not installed ({exc}).")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise UnreadableVideo(f"{path} could not be opened as a video: it is not a video file or "
                              "its codec is one OpenCV cannot decode. Convert it to H.264 MP4 "
                              "(e.g. ffmpeg -i in.mov -c:v libx264 out.mp4) and try again.")
    return cap, int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)


def _finish(open_tracks, config):
    """The tracks ranked (weight, then the earlier start), each with its faces ranked by the
    rule within a track: [(Track, [(key, face tuple)] best first, images)]."""
    done = []
    for t in open_tracks:
        median_sharp = float(np.median([f[2] for f in t.faces]))
        ranked = sorted(((_rank_key(f[0], f[1], config.tie_tolerance,
                                    f[2] >= config.sharp_fraction * median_sharp), f)
                         for f in t.faces), key=lambda kf: kf[0], reverse=True)
        weight = float(sum(f[3] * f[2] for f in t.faces))
        done.append((weight, -t.faces[0][0].frame, median_sharp, ranked, t))
    done.sort(key=lambda d: (d[0], d[1]), reverse=True)
    out = []
    for index, (weight, _, median_sharp, ranked, t) in enumerate(done):
        track = Track(index, tuple(f[0] for f in t.faces),
                      float(np.median([f[3] for f in t.faces])), median_sharp, weight,
                      ranked[0][1][0])
        out.append((track, ranked, t.images))
    return out


def best_frame(path, config=VideoConfig(), progress=None, cancel=None, detector=None, *,
               detection=DetectionConfig(), track=0):
    """Detect faces in every ``config.stride``-th frame of the video at ``path`` (or in
    ``config.frame`` alone) with ``config.frame_detection(detection)``, follow them as
    tracks and return the :class:`BestFrame` of track ``track`` (0: the clip's subject, seen
    largest, longest and sharpest; 1 the next, ...) at its best frame (module docstring).

    progress(fraction 0..1, message) is called as frames are processed; cancel() -> bool is
    checked at every frame and raises core.errors.Cancelled when true.  A frame without a
    face is skipped (a value, not an error); no face in the whole clip (or fewer tracks than
    ``track`` asks) raises NoFaceFound; a missing, empty or undecodable file raises
    UnreadableVideo.  Paper, Section 2.1 (the tracks are this module's addition).
    """
    if not (isinstance(track, int) and track >= 0):
        raise InvalidInput(f"track is a rank, 0 (the clip's subject) or more; got {track!r}.")
    detector = detector or load_detector()
    detection = config.frame_detection(detection)
    cap, count = _open(path)
    name = Path(path).name
    tracks = []
    index = examined = with_face = 0
    try:
        while True:
            if cancel is not None and cancel():
                raise Cancelled(f"Face detection in {name} was cancelled at frame {index}.")
            if config.frame is not None and index > config.frame:
                break
            if (index % config.stride if config.frame is None else index != config.frame):
                if not cap.grab():
                    break
                index += 1
                continue
            ok, frame = cap.read()
            if not ok or frame is None:
                break
            image = np.ascontiguousarray(frame[:, :, ::-1])
            examined += 1
            faces = detector.detect(image, detection, frame=index)
            if faces:
                with_face += 1
            short = float(min(image.shape[:2]))
            measured = []
            for det in faces:
                front, appearance = _patch_measures(image, det)
                measured.append(((det, front, sharpness(image, det), det.box[2] / short),
                                 appearance))
            for j in _link(tracks, measured, examined, image, config):
                tracks.append(_Open(*measured[j], examined, image, config.tie_tolerance))
            if progress is not None and (examined % 25 == 1 or index + 1 == count):
                fraction = min((index + 1) / count, 1.0) if count > 0 else 0.0
                progress(fraction, f"Detecting faces in {name}: frame {index + 1}"
                                   + (f" of {count}" if count > 0 else ""))
            index += 1
    finally:
        cap.release()
    if config.frame is not None and examined == 0 and index > 0:
        raise UnreadableVideo(f"{name} has {index} frames (0 to {index - 1}); there is no frame "
                              f"{config.frame}.")
    if config.frame is not None and not tracks:
        raise NoFaceFound(f"No face was found in frame {config.frame} of {name}. Choose another "
                          "frame, or leave the frame out to search the clip.")
    if examined == 0:
        raise UnreadableVideo(f"{name} contains no frames OpenCV can decode: the file is empty, "
                              "truncated or in an unsupported codec. Convert it to H.264 MP4 "
                              "and try again.")
    if not tracks:
        raise NoFaceFound(f"No face was found in any of the {examined} frames examined of "
                          f"{name}. Use a clip where a face is visible, at least "
                          f"{detection.min_face:g} px tall, or lower the detection "
                          "threshold.")
    done = _finish(tracks, config)
    if track >= len(done):
        raise NoFaceFound(f"{name} shows {len(done)} face track(s) (0 to {len(done) - 1}); "
                          f"there is no track {track}. Choose a lower face number.")
    chosen, ranked, images = done[track]
    best = chosen.best
    image = images.get(best.frame)
    if image is None:
        image = read_frame(path, best.frame)
    if progress is not None:
        progress(1.0, f"Best face in frame {best.frame} of {name} (track {track} of "
                      f"{len(done)}, p = {best.score:.3f}).")
    detections, owners, measures = [], [], []
    for t, r, _ in done:
        detections += [f[0] for _, f in r]
        measures += [tuple(float(v) for v in f[1:]) for _, f in r]
        owners += [t.index] * len(r)
    return BestFrame(best.frame, image, best, crop_face(image, best, detector),
                     float(ranked[0][0][2]), examined, with_face, tuple(detections),
                     tuple(t for t, _, _ in done), track, tuple(owners), tuple(measures))
