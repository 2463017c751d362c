"""Runs of the core for the add-on: their inputs, the ONE core call, and progress/cancel state.

The operators (synchronously in ``execute``, or on a worker thread under a modal timer in the
UI) and the batch script run reconstructions through :class:`ReconstructionJob`; Find
Landmarks searches a photo or a clip through :class:`LandmarksJob`.  The work here is pure
core (numpy, files): it never touches ``bpy`` data, so it may run on a thread; the caller
hands the result to ``scene.build_head`` (or ``markers.build_markers``) on Blender's main
thread.
"""

import dataclasses
import sys
import threading
import traceback
from dataclasses import dataclass, field

from ..core.errors import Cancelled, LikenessError
from ..core.io.images import check_image, decode_scale, read_image
from ..core.model.morphable_model import load_model
from ..core.pipeline import locate_points, reconstruct
from ..core.presets import user_config
from ..core.detection.video import best_frame, is_video

__all__ = ["Job", "ReconstructionJob", "LandmarksJob", "FoundLandmarks", "print_progress",
           "is_user_error"]


def print_progress(fraction, message, stream=None):
    """Progress for ``blender -b`` and the batch script, where no progress bar is drawn."""
    print(f"likeness: {100.0 * fraction:5.1f}%  {message}", file=stream or sys.stdout, flush=True)


@dataclass(eq=False, kw_only=True)  # jobs are compared by identity
class Job:
    """What a run on a worker thread shares with the UI that follows it: progress (fraction,
    message), cancelling, and the result or the error.  Subclasses define ``run(progress)``
    and call ``self._progress`` from it; ``cancelled`` is what the core polls."""

    # State, written by the worker and read by the UI (plain attribute writes: GIL-atomic).
    fraction: float = 0.0
    message: str = "Starting"
    result: object = None
    error: BaseException = None
    error_traceback: str = ""
    _cancel: threading.Event = field(default_factory=threading.Event, repr=False)
    _forward: object = field(default=None, repr=False)  # the caller's progress(fraction, msg)

    def cancel(self):
        """Ask a running job to stop at its next progress check (raises Cancelled there)."""
        self._cancel.set()

    @property
    def cancelled(self):
        return self._cancel.is_set()

    def _progress(self, fraction, message):
        self.fraction, self.message = float(fraction), str(message)
        if self._forward is not None:
            self._forward(fraction, message)

    def run_captured(self, progress=None):
        """Thread target: like ``run`` but stores the result or the error instead."""
        try:
            self.result = self.run(progress)
        except BaseException as exc:  # handed to the main thread, which reports it
            self.error = exc
            self.error_traceback = traceback.format_exc()


@dataclass(eq=False)
class ReconstructionJob(Job):
    """image: path (or (H,W,3) uint8 RGB array); landmarks: POINTS.json / .pts path, a dict of
    named points in image pixels, or None (detect); source: the photo's path when ``image``
    is its decoded pixels (recorded in the result); preset: a name of ``presets/*.json``
    (fast, balanced, quality); correct_lighting: the texture's illumination correction on or
    off (``core.texture.illumination``); fit_expression: fit the photo's expression with the face
    (False: ``ReconstructionConfig.fit.expressions`` empty); model_path: an explicit model .npz (batch
    ``--model``) or None; model_preference: the add-on preference's model file or None;
    frame: for a video, the frame to reconstruct (None: the best one, found); face: for a
    photo, which face by confidence (``ReconstructionConfig.face``).
    The model is found as the core documents: explicit path, LIKENESS_MODEL, the
    preference, the default copy."""

    image: object
    landmarks: object = None
    source: str = ""
    preset: str = "balanced"
    correct_lighting: bool = True
    fit_expression: bool = True
    model_path: str = None
    model_preference: str = None
    frame: int = None
    face: int = 0

    def run(self, progress=None):
        """Reconstruct: build the config from the preset, load the model, run the pipeline.

        Returns the core's Reconstruction; raises what the core raises (LikenessError for bad
        input or a missing model, Cancelled after :meth:`cancel`)."""
        self._forward = progress
        if self.cancelled:
            raise Cancelled("Reconstruction cancelled.")
        config = user_config(self.preset, correct_lighting=self.correct_lighting,
                             fit_expression=self.fit_expression, face=self.face,
                             frame=self.frame, model_path=self.model_path)
        model = load_model(config.model_path, preference=self.model_preference)
        result = reconstruct(self.image, self.landmarks, config=config,
                             progress=self._progress, cancel=self._cancel.is_set, model=model)
        if self.source and not result.source:
            result = dataclasses.replace(result, source=str(self.source))
        return result


@dataclass(frozen=True, eq=False)
class FoundLandmarks:
    """What ``LandmarksJob`` finds: the points (68, 2) px in ``core.landmarks.points.MARKED``
    order (the inner points, then the outline; (51, 2) where no outline is located), the
    Detection, the pixels (H, W, 3) uint8 they were found in, for a video the frame (else
    None), stages: (FaceCrop, CornerResult) of the locating pass (every
    stage's candidates, for ``markers.build_candidates``), and scale: photo px per px of
    ``pixels`` (a photo beyond ``core.io.images.MAX_PIXELS`` is decoded reduced)."""

    points: object
    detection: object
    pixels: object
    frame: int = None
    stages: tuple = None
    scale: int = 1


@dataclass(eq=False)
class LandmarksJob(Job):
    """The points of one face, found as a reconstruction finds them (the preset's detection
    and corner settings), for the add-on's landmark markers.  image: a path, or its decoded
    (H, W, 3) uint8 pixels; preset; for a video ``frame`` (None: the clip is searched for the
    most confident, most frontal face, as a reconstruction does, with progress and cancel);
    for a photo ``face`` (``ReconstructionConfig.face``).  ``run`` returns FoundLandmarks
    and raises the core's errors (NoFaceFound, ...)."""

    image: object
    preset: str = "balanced"
    frame: int = None
    face: int = 0

    def run(self, progress=None):
        self._forward = progress
        config = user_config(self.preset, face=self.face, frame=self.frame)
        detection = crop = None
        frame, scale = self.frame, 1
        if isinstance(self.image, (str, bytes)) or hasattr(self.image, "__fspath__"):
            if is_video(self.image):
                chosen = best_frame(self.image, config.video,
                                    lambda f, m: self._progress(0.8 * f, m), self._cancel.is_set,
                                    detection=config.detection, track=config.face)
                pixels, frame = chosen.image, chosen.frame_index
                detection, crop = chosen.detection, chosen.crop
            else:
                self._progress(0.0, "Reading the photo")
                pixels, scale = read_image(self.image), decode_scale(self.image)
        else:
            pixels = check_image(self.image)
        if self.cancelled:
            raise Cancelled("Finding the landmarks was cancelled.")
        self._progress(0.8, "Finding the face's points")
        found = locate_points(pixels, config, detection, crop)
        if self.cancelled:
            raise Cancelled("Finding the landmarks was cancelled.")
        self._progress(1.0, "done")
        return FoundLandmarks(found.marked, found.detection, pixels, frame,
                              (found.crop, found.corners), scale)


def is_user_error(exc):
    """True for the core's own errors (reported plainly); anything else is a bug."""
    return isinstance(exc, LikenessError)
