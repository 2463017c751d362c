"""One reconstruction run: its inputs, the ONE core call, and its progress/cancel state.

The operator (synchronously in ``execute``, or on a worker thread under a modal timer in the
UI) and the batch script both run reconstructions through :class:`ReconstructionJob`.  The
work here is pure core (numpy, files): it never touches ``bpy`` data, so it may run on a
thread; the caller hands the result to ``scene.build_head`` on Blender's main thread.
"""

import dataclasses
import sys
import threading
import traceback
from dataclasses import dataclass, field

from ..core.errors import Cancelled, InvalidInput, LikenessError
from ..core.imageio import check_image, read_image
from ..core.morphable_model import load_model
from ..core.pipeline import find_points, reconstruct
from ..core.presets import load_preset
from ..core.video import VIDEO_SUFFIXES, read_frame

__all__ = ["ReconstructionJob", "find_landmarks", "print_progress", "is_user_error"]


def print_progress(fraction, message, stream=None):
    """Progress for ``blender -b`` and the batch script, where no progress bar is drawn."""
    print(f"likeness: {100.0 * fraction:5.1f}%  {message}", file=stream or sys.stdout, flush=True)


@dataclass(eq=False)  # jobs are compared by identity
class ReconstructionJob:
    """image: path (or (H,W,3) uint8 RGB array); landmarks: POINTS.json / .pts path, a dict of
    named points in image pixels, or None (detect); source: the photo's path when ``image``
    is its decoded pixels (recorded in the result); preset: a name of ``presets/*.json``
    (fast, balanced, quality); correct_lighting: the texture's illumination correction on or
    off (``core.illumination``); fit_expression: fit the photo's expression with the face
    (``ReconstructionConfig.fit_expression``); model_path: an explicit model .npz (batch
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

    def run(self, progress=None):
        """Reconstruct: build the config from the preset, load the model, run the pipeline.

        Returns the core's Reconstruction; raises what the core raises (LikenessError for bad
        input or a missing model, Cancelled after :meth:`cancel`)."""
        self._forward = progress
        if self.cancelled:
            raise Cancelled("Reconstruction cancelled.")
        config, _ = load_preset(self.preset)
        texture = dataclasses.replace(config.texture, illumination=dataclasses.replace(
            config.texture.illumination, correct=bool(self.correct_lighting)))
        config = dataclasses.replace(config, model_path=self.model_path, texture=texture,
                                     fit_expression=bool(self.fit_expression))
        if self.frame is not None:
            config = dataclasses.replace(config, video=dataclasses.replace(config.video,
                                                                           frame=int(self.frame)))
        if self.face:
            config = dataclasses.replace(config, face=int(self.face))
        model = load_model(config.model_path, preference=self.model_preference)
        result = reconstruct(self.image, self.landmarks, config=config,
                             progress=self._progress, cancel=self._cancel.is_set, model=model)
        if self.source and not result.source:
            result = dataclasses.replace(result, source=str(self.source))
        return result

    def run_captured(self, progress=None):
        """Thread target: like :meth:`run` but stores the result or the error instead."""
        try:
            self.result = self.run(progress)
        except BaseException as exc:  # handed to the main thread, which reports it
            self.error = exc
            self.error_traceback = traceback.format_exc()


def find_landmarks(image, preset="balanced", frame=None, face=0):
    """The points of a photo's most confident face, found as a reconstruction finds them
    (the preset's detection and corner settings): (the inner points (51, 2) px in
    ``core.descent.POINTS`` order, the Detection, the pixels (H, W, 3) uint8 they were found
    in).  image: a path, or its decoded (H, W, 3) uint8 pixels; for a video ``frame`` is
    the frame to use (the clip is not searched: markers are set on one chosen frame); for a
    photo ``face`` the face by confidence rank (``ReconstructionConfig.face``).
    Raises the core's errors (NoFaceFound, ...)."""
    if isinstance(image, (str, bytes)) or hasattr(image, "__fspath__"):
        if str(image).lower().endswith(VIDEO_SUFFIXES):
            if frame is None:
                raise InvalidInput("Choose the video's frame first (Video Frame): landmark "
                                   "markers are set on one frame of a clip.")
            pixels = read_frame(image, frame)
        else:
            pixels = read_image(image)
    else:
        pixels = check_image(image)
    config, _ = load_preset(preset)
    if face:
        config = dataclasses.replace(config, face=int(face))
    _, inner, detection = find_points(pixels, config)
    return inner, detection, pixels


def is_user_error(exc):
    """True for the core's own errors (reported plainly); anything else is a bug."""
    return isinstance(exc, LikenessError)
