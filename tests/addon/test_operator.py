"""LIKENESS_OT_reconstruct end to end on a smoke photo, and every way it must fail cleanly.

Undo cannot run headless (``bpy.ops.ed.undo`` needs a window), so undo safety is shown by the
operator's ``bl_options`` and by failed runs leaving no data-block behind: an operator that
reports an ERROR makes ``bpy.ops`` raise RuntimeError with the report's text.
"""

import dataclasses
import importlib

import numpy as np
import pytest

import bpy

from addon_helpers import PACKAGE, SMOKE, check_head, data_counts, face_image

PHOTO = SMOKE / "eos_lfpw" / "image_0010.png"
POINTS = SMOKE / "eos_lfpw" / "image_0010.pts"


def _settings(image="", landmarks=""):
    settings = bpy.context.scene.likeness
    settings.image_path, settings.landmarks_path = str(image), str(landmarks)
    return settings


def _registered_runs():
    return sum(op.bl_idname == "LIKENESS_OT_reconstruct"
               for op in bpy.context.window_manager.operators)


@pytest.fixture
def prefs(clean, monkeypatch):
    monkeypatch.delenv("LIKENESS_MODEL", raising=False)  # it would come before the preference
    prefs = bpy.context.preferences.addons[PACKAGE].preferences
    yield prefs
    prefs.model_path = ""


def test_undoable_and_registered(likeness):
    assert {"REGISTER", "UNDO"} <= set(bpy.types.LIKENESS_OT_reconstruct.bl_options)


def test_poll_asks_for_a_photo(clean):
    _settings(image="")
    assert not bpy.ops.likeness.reconstruct.poll()
    with pytest.raises(RuntimeError, match="Choose a photo"):
        bpy.ops.likeness.reconstruct()


def test_reconstructs_the_smoke_photo(clean, model, tmp_path, capsys):
    settings = _settings(PHOTO, POINTS)
    assert settings.preset == "balanced"
    settings.preset = "fast"  # the panel's preset reaches the core: its texture size
    before = data_counts()
    assert bpy.ops.likeness.reconstruct() == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    assert obj is not None and obj.select_get()
    check_head(obj, model)
    after = data_counts()
    assert after["objects"] == before["objects"] + 1
    assert after["materials"] == before["materials"] + len(model.material_names)
    assert obj["likeness_residual_px"] < 20.0
    # The face texture is the photo's colours, not a blank image.
    image = face_image(obj)
    from core.presets import load_preset
    side = load_preset("fast")[0].texture.size
    assert side < 1024 and tuple(image.size) == (side, side)
    px = np.empty(image.size[0] * image.size[1] * 4, np.float32)
    image.pixels.foreach_get(px)
    assert px.reshape(-1, 4)[:, :3].std() > 0.02
    # Background mode prints progress.
    out = capsys.readouterr().out
    assert "likeness:   0.0%" in out and "likeness: 100.0%" in out

    path = tmp_path / "head.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    check_head(bpy.data.objects["Likeness Head"], model)


def _corrupt(tmp_path):
    bad = tmp_path / "corrupt.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n this is not an image" * 10)
    return bad


@pytest.mark.parametrize("case, message", [
    ("missing image", "does not exist"),
    ("corrupt image", "could not be decoded"),
    ("missing landmarks", "does not exist"),
    ("no face", "No face was found"),
    ("missing model", "face model file was not found"),
])
def test_a_failed_run_reports_and_leaves_nothing(prefs, tmp_path, case, message):
    image, landmarks = PHOTO, POINTS
    if case == "missing image":
        image = tmp_path / "nobody.jpg"
    elif case == "corrupt image":
        image = _corrupt(tmp_path)
    elif case == "missing landmarks":
        landmarks = tmp_path / "nobody.json"
    elif case == "no face":                    # no landmarks given, and no face to find
        import numpy as np
        from core.io.images import write_image
        image = tmp_path / "blank.png"
        write_image(image, np.full((240, 320, 3), 128, np.uint8))
        landmarks = ""
    else:
        prefs.model_path = str(tmp_path / "no_model.npz")
    _settings(image, landmarks)
    before, runs = data_counts(), _registered_runs()
    with pytest.raises(RuntimeError, match=message) as err:
        bpy.ops.likeness.reconstruct()
    assert "Traceback" not in str(err.value)  # a user's error, not a bug
    assert data_counts() == before
    assert _registered_runs() == runs        # CANCELLED: nothing registered for redo


def test_a_bug_is_reported_with_its_traceback(clean, monkeypatch):
    jobs = importlib.import_module(f"{PACKAGE}.addon.jobs")

    def broken(*args, **kwargs):
        raise ZeroDivisionError("simulated bug")

    monkeypatch.setattr(jobs, "reconstruct", broken)
    _settings(PHOTO, POINTS)
    before = data_counts()
    with pytest.raises(RuntimeError, match="bug") as err:
        bpy.ops.likeness.reconstruct()
    assert "Traceback" in str(err.value) and "ZeroDivisionError" in str(err.value)
    assert data_counts() == before


def test_a_failing_scene_build_rolls_back(clean, monkeypatch, reconstruction):
    # The core "succeeds" but its result cannot be built: nothing half-built stays, and a
    # ValueError from the builder is a bug (reported with its traceback).
    jobs = importlib.import_module(f"{PACKAGE}.addon.jobs")
    broken = dataclasses.replace(reconstruction,
                                 expression_deltas=reconstruction.expression_deltas[:3])
    monkeypatch.setattr(jobs, "reconstruct", lambda *args, **kwargs: broken)
    _settings(PHOTO, POINTS)
    before = data_counts()
    with pytest.raises(RuntimeError, match="expression_deltas"):
        bpy.ops.likeness.reconstruct()
    assert data_counts() == before


def test_the_worker_path_can_be_cancelled(likeness):
    # What the modal operator runs on its thread: a cancel request (here made at the first
    # progress report) stops the core at its next stage; the error is kept for the main thread.
    jobs = importlib.import_module(f"{PACKAGE}.addon.jobs")
    job = jobs.ReconstructionJob(image=str(PHOTO), landmarks=str(POINTS))
    job.run_captured(progress=lambda fraction, message: job.cancel())
    assert job.result is None and job.cancelled
    assert type(job.error).__name__ == "Cancelled", job.error_traceback
    assert job.fraction == 0.0
