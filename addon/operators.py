"""The panel's operators: ``LIKENESS_OT_reconstruct`` (photo + optional landmarks in, "Likeness
Head" object out), ``LIKENESS_OT_find_landmarks`` (the points as markers to correct) and
``LIKENESS_OT_remove_landmarks``.

Thin (STYLE.md, habit 12): read the properties, make a job (``jobs.ReconstructionJob``,
``jobs.LandmarksJob``), run the core, hand the result to :func:`scene.build_head` or
:func:`markers.build_markers`, report.  Core errors (``LikenessError``) are reported as they
are; anything else is a bug, reported with its traceback.  From the UI (``invoke``) the core
runs on a worker thread while a modal timer draws progress and Esc cancels (``_Worker``);
``execute`` (scripts, ``blender -b``, where timers do not run) runs the same work
synchronously and prints progress in background mode.
"""

import sys
import threading
import traceback
from dataclasses import dataclass

import bpy

from . import images, jobs, markers, preferences, properties, scene
from ..core.errors import Cancelled

__all__ = ["LIKENESS_OT_reconstruct", "LIKENESS_OT_find_landmarks",
           "LIKENESS_OT_remove_landmarks"]


#: Jobs running on worker threads (at most one: poll refuses a second while one runs).
_running = []


def _interactive(context):
    """True when a window runs an event loop (timers and modal handlers work); False in
    ``blender -b`` and the bpy wheel, where the work runs synchronously."""
    return not bpy.app.background and context.window is not None


class _Progress:
    """The window manager's progress bar, or printed lines in background mode."""

    def __init__(self, context):
        self.wm = None if bpy.app.background else context.window_manager

    def __enter__(self):
        if self.wm is not None:
            self.wm.progress_begin(0.0, 1.0)
        return self

    def __call__(self, fraction, message):
        if self.wm is None:
            jobs.print_progress(fraction, message)
        else:
            self.wm.progress_update(min(max(float(fraction), 0.0), 1.0))

    def __exit__(self, *exc):
        if self.wm is not None:
            self.wm.progress_end()


def _can_run(cls, context):
    """Both operators' poll: no run going, Object Mode, a photo chosen."""
    if _running:
        cls.poll_message_set("Likeness is working (Esc cancels it)")
        return False
    if context.mode != 'OBJECT':
        cls.poll_message_set("Switch to Object Mode first")
        return False
    settings = getattr(context.scene, "likeness", None)
    if settings is None or not settings.image_path:
        cls.poll_message_set("Choose a photo in the Likeness panel first")
        return False
    return True


def _failed(operator, exc, trace):
    """Report an error (a core error plainly, anything else as a bug); {'CANCELLED'}."""
    if isinstance(exc, Cancelled):
        operator.report({'WARNING'}, str(exc))
    elif jobs.is_user_error(exc):
        operator.report({'ERROR'}, str(exc))
    else:
        print(trace, file=sys.stderr)
        operator.report({'ERROR'}, "Likeness failed on a bug (please report it with this "
                                   f"traceback):\n{trace}")
    return {'CANCELLED'}


class _Worker:
    """The interactive path both long-running operators share: ``invoke`` runs the job of
    ``self._job(context)`` (a ``jobs.Job``) on a worker thread while a modal timer draws its
    progress and Esc cancels it; ``self._finish(context, job)`` then builds what it found on
    the main thread.  Without a window (scripts, ``blender -b``) ``invoke`` is ``execute``,
    the same work synchronously.  Both run when ``_can_run``."""

    @classmethod
    def poll(cls, context):
        return _can_run(cls, context)

    def execute(self, context):
        try:
            job = self._job(context)
            with _Progress(context) as progress:
                job.result = job.run(progress)
        except Exception as exc:
            return _failed(self, exc, traceback.format_exc())
        return self._finish(context, job)

    def invoke(self, context, event):
        if not _interactive(context):
            return self.execute(context)
        try:
            self._job_state = self._job(context)
        except Exception as exc:
            return _failed(self, exc, traceback.format_exc())
        _running.append(self._job_state)
        self._thread = threading.Thread(target=self._job_state.run_captured,
                                        name="likeness-worker", daemon=True)
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0.0, 1.0)
        wm.modal_handler_add(self)
        self._thread.start()
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        job = self._job_state
        if event.type == 'ESC' and event.value == 'PRESS':
            job.cancel()
        if event.type != 'TIMER':
            return {'RUNNING_MODAL'} if event.type == 'ESC' else {'PASS_THROUGH'}
        wm = context.window_manager
        wm.progress_update(min(max(job.fraction, 0.0), 1.0))
        context.workspace.status_text_set(
            f"Likeness: {job.message} ({100 * job.fraction:.0f}%), Esc to cancel")
        if self._thread.is_alive():
            return {'RUNNING_MODAL'}
        self._end(context)
        return self._finish(context, job)

    def _end(self, context):
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        context.workspace.status_text_set(None)
        if self._job_state in _running:
            _running.remove(self._job_state)

    def cancel(self, context):
        # Blender ends the modal operator (file load, quit): stop the worker and clean up.
        self._job_state.cancel()
        self._end(context)


class LIKENESS_OT_reconstruct(_Worker, bpy.types.Operator):
    """Reconstruct a textured 3D head from the photo chosen in the Likeness panel"""

    bl_idname = "likeness.reconstruct"
    bl_label = "Reconstruct Face"
    bl_options = {'REGISTER', 'UNDO'}

    @staticmethod
    def _job(context):
        """The run the panel describes (main thread: the photo may be decoded by Blender, the
        markers are read).  The points: the photo's landmark markers where there are some
        in the scene, else the landmarks file, else found automatically."""
        settings = context.scene.likeness
        image = properties.abspath(settings.image_path)
        frame = properties.chosen_frame(settings)
        rig = markers.find_rig(context.scene, image, frame)
        landmarks = (markers.read_markers(rig) if rig is not None
                     else properties.abspath(settings.landmarks_path))
        return jobs.ReconstructionJob(image=images.photo_for_core(image), source=image,
                                      landmarks=landmarks, frame=frame,
                                      face=settings.face,
                                      preset=settings.preset,
                                      correct_lighting=settings.correct_lighting,
                                      fit_expression=settings.fit_expression,
                                      model_preference=preferences.model_path(context))

    def _finish(self, context, job):
        """Build the object from a finished job (on the main thread) and report."""
        if job.error is not None:
            return _failed(self, job.error, job.error_traceback)
        try:
            obj = scene.build_head(job.result, context.collection)
        except Exception as exc:
            return _failed(self, exc, traceback.format_exc())
        for other in context.view_layer.objects.selected:
            other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        r = job.result
        track = f" (track {r.track})" if r.track >= 0 else ""
        frame = (f" from frame {r.frame}{track} (Video Frame {r.frame} places landmark markers "
                 "on it)" if r.frame >= 0 else "")
        self.report({'INFO'}, f"Built {obj.name!r}{frame}: {len(r.vertices)} vertices, landmark "
                              f"error {r.residual_px:.1f} px")
        return {'FINISHED'}

@dataclass(eq=False)
class _MarkersJob(jobs.LandmarksJob):
    """A LandmarksJob that remembers the photo (or video) path the markers are for, and
    gives ``candidates``: (FaceCrop, CornerResult) of its locating pass (FoundLandmarks.stages),
    for ``markers.build_candidates``."""

    photo: str = ""
    candidates: tuple = None

    def run(self, progress=None):
        found = super().run(progress)
        self.candidates = found.stages
        return found


class LIKENESS_OT_find_landmarks(_Worker, bpy.types.Operator):
    """Find the face's points in the photo and put them beside the head as markers to correct
    (move them in the front view); Reconstruct Face then fits them"""

    bl_idname = "likeness.find_landmarks"
    bl_label = "Find Landmarks"
    bl_options = {'REGISTER', 'UNDO'}

    @staticmethod
    def _job(context):
        """The search the panel describes: its Face (in a clip the person's track), for a
        video its Video Frame (-1: the clip is searched, as a reconstruction does).  The
        photo's path is taken now and travels with the job: the panel may name another
        photo by the time the search ends."""
        settings = context.scene.likeness
        photo = properties.abspath(settings.image_path)
        return _MarkersJob(image=images.photo_for_core(photo), photo=photo,
                           preset=settings.preset, frame=properties.chosen_frame(settings),
                           face=settings.face)

    def _finish(self, context, job):
        """Markers from a finished search (on the main thread), replacing the photo's (or
        that frame's) earlier ones; a video's panel is set to the frame they are on."""
        if job.error is not None:
            return _failed(self, job.error, job.error_traceback)
        settings = context.scene.likeness
        photo = job.photo
        found = job.result
        try:
            old = markers.find_rig(context.scene, photo, found.frame)
            rig = markers.build_markers(photo, found.pixels, found.points, context.collection,
                                        found.frame, job.candidates, found.scale)
        except Exception as exc:
            return _failed(self, exc, traceback.format_exc())
        for other in context.view_layer.objects.selected:
            other.select_set(False)
        replaced = old is not None
        if replaced:
            markers.remove_rig(old)
        rig.select_set(True)
        context.view_layer.objects.active = rig
        chosen = ""
        if (found.frame is not None and settings.video_frame != found.frame
                and properties.abspath(settings.image_path) == photo):  # still that clip
            settings.video_frame = found.frame
            chosen = f" (frame {found.frame}, now the panel's Video Frame)"
        self.report({'INFO'}, f"Face found{chosen}, confidence {found.detection.score:.2f}: "
                              f"{len(found.points)} markers on {rig.name!r}"
                              + (", replacing the earlier ones (Ctrl+Z brings them back)"
                                 if replaced else "")
                              + f". Move them in the front view, then Reconstruct Face "
                              f"({markers.CANDIDATES_NAME!r} shows what the search considered; "
                              "Show Candidates in the panel hides it).")
        return {'FINISHED'}


class LIKENESS_OT_remove_landmarks(bpy.types.Operator):
    """Delete the photo's landmark markers and candidates (and the photo's reference image): Reconstruct Face
    then uses the landmarks file, or finds the points again"""

    bl_idname = "likeness.remove_landmarks"
    bl_label = "Remove Landmarks"
    bl_options = {'REGISTER', 'UNDO'}

    @staticmethod
    def _rig(context):
        settings = getattr(context.scene, "likeness", None)
        if settings is None or not settings.image_path:
            return None
        return markers.find_rig(context.scene, properties.abspath(settings.image_path),
                                properties.chosen_frame(settings))

    @classmethod
    def poll(cls, context):
        if context.mode != 'OBJECT':
            cls.poll_message_set("Switch to Object Mode first")
            return False
        if cls._rig(context) is None:
            cls.poll_message_set("This photo has no landmark markers")
            return False
        return True

    def execute(self, context):
        rig = self._rig(context)
        name = rig.name
        markers.remove_rig(rig)
        self.report({'INFO'}, f"Removed {name!r}, its markers and candidates.")
        return {'FINISHED'}


classes = (LIKENESS_OT_reconstruct, LIKENESS_OT_find_landmarks, LIKENESS_OT_remove_landmarks)
register, unregister = bpy.utils.register_classes_factory(classes)
