"""The best frame of a video: the most confident face, frontal views first (paper, 2.1).

The paper runs its detector on every frame and keeps the single frame with the highest
detection score, arguing that the detection that best matches the prototypical (frontal)
face the detector responds to also suits the later stages best.  Here confidences are
calibrated probabilities (core.detection), which saturate near 1 on a good clip, so ties
are broken by frontality: detections whose probabilities fall in the same bin of width
``tie_tolerance`` are ranked by the left-right mirror symmetry of the face (a frontal face
is symmetric), then by the raw SVM decision, then by the earlier frame.  The ranking is a
total order, so the same clip always gives the same frame, and with two people the more
confident face wins (unless both are in the same confidence bin, when the more frontal
one does).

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

__all__ = ["VideoConfig", "BestFrame", "best_frame", "read_frame", "frontality", "is_video",
           "VIDEO_SUFFIXES"]

#: Default smallest face in a video frame, as a fraction of the frame's shorter side.
VIDEO_MIN_FACE_FRACTION = 0.15

VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm", ".mpg", ".mpeg", ".wmv",
                  ".ogv", ".flv")


def is_video(path):
    """Whether ``path`` (str, bytes or Path) names a video: its suffix, in any case, is one
    of VIDEO_SUFFIXES.  None and "" are not videos."""
    return bool(path) and Path(os.fsdecode(path)).suffix.lower() in VIDEO_SUFFIXES


@dataclass(frozen=True)
class VideoConfig:
    """Settings of :func:`best_frame`.

    stride: examine every stride-th frame (1 = all; raise it for long clips).
    tie_tolerance: width of the probability bins (0..1) within which confidences tie and the
      more frontal face wins.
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
    """

    stride: int = 1
    tie_tolerance: float = 0.02
    min_face_fraction: float = VIDEO_MIN_FACE_FRACTION
    copies: bool = False
    frame: int = None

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

    def frame_detection(self, detection):
        """The DetectionConfig a frame is searched with: ``detection`` with this config's
        ``min_face_fraction`` and, unless ``copies``, no turned or mirrored copies."""
        return replace(detection, min_face_fraction=self.min_face_fraction,
                       **({} if self.copies else {"roll_angles": (), "mirror": False}))


@dataclass(frozen=True, eq=False)
class BestFrame:
    """frame_index (0-based), image (H,W,3) uint8 RGB of that frame, detection (its box in
    that frame's pixels, frame set), crop (core.detection.crop.FaceCrop, 200x200), frontality of the
    chosen face (-1..1), frames_examined, frames_with_face, and detections: every face of
    every examined frame, in the ranking order (best first)."""

    frame_index: int
    image: np.ndarray
    detection: object
    crop: object
    frontality: float
    frames_examined: int
    frames_with_face: int
    detections: tuple


def frontality(image, detection, size=32):
    """Left-right mirror symmetry of the face box: the correlation (-1..1) between the
    box's normalised grey pixels (resampled to size x size) and their mirror image."""
    x, y, w, h = detection.box
    patch = to_grey(crop_square(image, (x + w / 2, y + h / 2), w, size, detection.angle).image)
    patch = patch - patch.mean()
    mirror = patch[:, ::-1]
    denom = math.sqrt(float((patch * patch).sum() * (mirror * mirror).sum())) or 1.0
    return float((patch * mirror).sum() / denom)


def _rank_key(detection, front, tie_tolerance):
    """Larger is better: (confidence bin, frontality, decision, earlier frame)."""
    return (math.floor(detection.score / tie_tolerance + 1e-9), front, detection.decision,
            -detection.frame)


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


def best_frame(path, config=VideoConfig(), progress=None, cancel=None, detector=None, *,
               detection=DetectionConfig()):
    """Detect faces in every ``config.stride``-th frame of the video at ``path`` (or in
    ``config.frame`` alone) with ``config.frame_detection(detection)`` and return the
    :class:`BestFrame` with the most confident face (ties: most frontal).

    progress(fraction 0..1, message) is called as frames are processed; cancel() -> bool is
    checked at every frame and raises core.errors.Cancelled when true.  A frame without a
    face is skipped (a value, not an error); no face in the whole clip raises NoFaceFound;
    a missing, empty or undecodable file raises UnreadableVideo.  Paper, Section 2.1.
    """
    detector = detector or load_detector()
    detection = config.frame_detection(detection)
    cap, count = _open(path)
    name = Path(path).name
    best, best_key, best_image = None, None, None
    ranked = []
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
            for det in faces:
                key = _rank_key(det, frontality(image, det), config.tie_tolerance)
                ranked.append((key, det))
                if best_key is None or key > best_key:
                    best, best_key, best_image = det, key, image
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
    if config.frame is not None and best is None:
        raise NoFaceFound(f"No face was found in frame {config.frame} of {name}. Choose another "
                          "frame, or leave the frame out to search the clip.")
    if examined == 0:
        raise UnreadableVideo(f"{name} contains no frames OpenCV can decode: the file is empty, "
                              "truncated or in an unsupported codec. Convert it to H.264 MP4 "
                              "and try again.")
    if best is None:
        raise NoFaceFound(f"No face was found in any of the {examined} frames examined of "
                          f"{name}. Use a clip where a face is visible, at least "
                          f"{detection.min_face:g} px tall, or lower the detection "
                          "threshold.")
    if progress is not None:
        progress(1.0, f"Best face in frame {best.frame} of {name} (p = {best.score:.3f}).")
    ranked.sort(key=lambda kd: kd[0], reverse=True)
    return BestFrame(best.frame, best_image, best, crop_face(best_image, best, detector),
                     float(best_key[1]), examined, with_face, tuple(d for _, d in ranked))
