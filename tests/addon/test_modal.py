"""The interactive path of LIKENESS_OT_reconstruct (invoke -> worker thread -> modal timer).

A window's event loop does not exist headless, so the operator's own invoke/modal functions
are driven here by hand with a stand-in window manager (timers, progress bar, modal handler)
and the real scene: the same code a user's click runs, minus Blender's event dispatch.
"""

import importlib
import time
from types import SimpleNamespace

import bpy
import pytest

from addon_helpers import PACKAGE, SMOKE, data_counts

PHOTO = SMOKE / "eos_lfpw" / "image_0010.png"
POINTS = SMOKE / "eos_lfpw" / "image_0010.pts"


class FakeWindowManager:
    def __init__(self):
        self.calls = []

    def __getattr__(self, name):  # event_timer_add/remove, progress_*, modal_handler_add
        return lambda *args, **kwargs: self.calls.append((name, args))


class FakeWorkspace:
    def __init__(self):
        self.status = []

    def status_text_set(self, text):
        self.status.append(text)


@pytest.fixture
def interactive(clean, monkeypatch):
    operators = importlib.import_module(f"{PACKAGE}.addon.operators")
    monkeypatch.setattr(operators, "_interactive", lambda context: True)
    cls = operators.LIKENESS_OT_reconstruct
    op = SimpleNamespace(reports=[])
    op.report = lambda kind, message: op.reports.append((set(kind), message))
    op._job = cls._job
    op._finish = lambda context, job: cls._finish(op, context, job)
    op._end = lambda context: cls._end(op, context)
    c = bpy.context
    context = SimpleNamespace(scene=c.scene, collection=c.collection, view_layer=c.view_layer,
                              preferences=c.preferences, window=c.window,
                              window_manager=FakeWindowManager(), workspace=FakeWorkspace())
    settings = c.scene.likeness
    settings.image_path, settings.landmarks_path = str(PHOTO), str(POINTS)
    settings.preset = "fast"
    return cls, op, context


def _drive(cls, op, context, first_event="TIMER", timeout=120.0):
    """Send timer events until the operator leaves its modal state."""
    event = SimpleNamespace(type=first_event, value="PRESS")
    end = time.monotonic() + timeout
    while True:
        state = cls.modal(op, context, event)
        if state != {"RUNNING_MODAL"} and state != {"PASS_THROUGH"}:
            return state
        assert time.monotonic() < end, "the worker did not finish"
        time.sleep(0.05)
        event = SimpleNamespace(type="TIMER", value="NOTHING")


def test_invoke_runs_the_core_on_a_thread_and_builds_on_timer(interactive):
    cls, op, context = interactive
    before = data_counts()
    assert cls.invoke(op, context, None) == {"RUNNING_MODAL"}
    assert op._thread.is_alive()
    assert not bpy.ops.likeness.reconstruct.poll()  # one run at a time
    # Other events pass through to Blender while it works.
    assert cls.modal(op, context, SimpleNamespace(type="MOUSEMOVE", value="NOTHING")) \
        == {"PASS_THROUGH"}
    assert _drive(cls, op, context) == {"FINISHED"}
    assert data_counts()["objects"] == before["objects"] + 1
    assert bpy.context.view_layer.objects.active.name == "Likeness Head"
    names = [name for name, _ in context.window_manager.calls]
    assert names[:3] == ["event_timer_add", "progress_begin", "modal_handler_add"]
    assert "progress_update" in names and names[-2:] == ["event_timer_remove", "progress_end"]
    assert any("Esc to cancel" in (s or "") for s in context.workspace.status)
    assert context.workspace.status[-1] is None  # the status bar is given back
    assert op.reports and "INFO" in op.reports[-1][0]
    assert bpy.ops.likeness.reconstruct.poll()  # free again


def test_escape_cancels_and_leaves_nothing(interactive):
    cls, op, context = interactive
    before = data_counts()
    assert cls.invoke(op, context, None) == {"RUNNING_MODAL"}
    assert _drive(cls, op, context, first_event="ESC") == {"CANCELLED"}
    assert data_counts() == before
    kinds, message = op.reports[-1]
    assert kinds == {"WARNING"} and "cancelled" in message.lower()
    assert [name for name, _ in context.window_manager.calls][-2:] == \
        ["event_timer_remove", "progress_end"]



def test_the_panels_lighting_switch_reaches_the_core(interactive):
    cls, op, context = interactive
    for correct in (True, False):
        context.scene.likeness.correct_lighting = correct
        job = cls._job(context)
        assert job.correct_lighting is correct
        result = job.run()
        assert (result.lighting is not None) is correct


def test_the_panels_expression_switch_reaches_the_core(interactive):
    """A faces68 validation frame with the mouth open, found automatically: on, the jaw's
    weight is fitted; off, no expression at all."""
    cls, op, context = interactive
    settings = context.scene.likeness
    settings.image_path = str(SMOKE.parent / "faces68" / "images" / "train_Emmy_Rossum_50.jpg")
    settings.landmarks_path = ""
    jaw = None
    for fit in (True, False):
        settings.fit_expression = fit
        job = cls._job(context)
        assert job.fit_expression is fit
        result = job.run()
        jaw = jaw or list(result.expression_names).index("jawOpen")
        assert bool(result.expression[jaw] > 0.25) is fit
        assert bool(result.expression.any()) is fit



def test_find_landmarks_runs_on_the_worker_too(interactive):
    """Find Landmarks' interactive path: the search on a thread, progress, the markers built
    on the timer; Esc leaves nothing."""
    operators = importlib.import_module(f"{PACKAGE}.addon.operators")
    cls = operators.LIKENESS_OT_find_landmarks
    _, op, context = interactive
    op._job = cls._job
    op._finish = lambda context, job: cls._finish(op, context, job)
    before = data_counts()
    assert cls.invoke(op, context, None) == {"RUNNING_MODAL"}
    assert _drive(cls, op, context) == {"FINISHED"}
    # the image empty, 68 markers (51 inner points, 17 of the outline), "Likeness Candidates"
    assert data_counts()["objects"] == before["objects"] + 70
    assert "progress_update" in [name for name, _ in context.window_manager.calls]
    assert "markers on 'Likeness Landmarks'" in op.reports[-1][1]
    for o in [o for o in bpy.data.objects if o.name.startswith("Likeness")]:
        bpy.data.objects.remove(o)
    for image in list(bpy.data.images):
        bpy.data.images.remove(image)
    before = data_counts()
    assert cls.invoke(op, context, None) == {"RUNNING_MODAL"}
    assert _drive(cls, op, context, first_event="ESC") == {"CANCELLED"}
    assert data_counts() == before
