"""addon/batch.py through the bpy wheel: a .blend and the core's files from one photo."""

import subprocess
import sys

import bpy
import numpy as np
import pytest

from addon_helpers import ROOT, SMOKE, check_head
from core import presets
from core.io.images import read_image

SCRIPT = ROOT / "addon" / "batch.py"
PHOTO = SMOKE / "eos_lfpw" / "image_0010.png"
POINTS = SMOKE / "eos_lfpw" / "image_0010.pts"


def _batch(*args):
    """``python addon/batch.py ARGS`` through the bpy wheel."""
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True,
                          text=True, timeout=300, cwd=ROOT)


def _batch_as_blender_runs_it(*args):
    """What ``blender -b --python addon/batch.py -- ARGS`` does: Blender's argv, the script run
    by path as __main__ (its folder not on sys.path), SystemExit giving the exit code."""
    argv = ["blender", "-b", "--python", str(SCRIPT), "--", *map(str, args)]
    code = (f"import runpy, sys; sys.argv = {argv!r}; "
            f"runpy.run_path({str(SCRIPT)!r}, run_name='__main__')")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, cwd="/")


def test_batch_in_blender_style_writes_the_blend_and_the_exports(clean, model, tmp_path):
    out = _batch_as_blender_runs_it("--input", PHOTO, "--landmarks", POINTS, "--preset", "fast",
                                    "--output", tmp_path / "b" / "head.blend",
                                    "--export-dir", tmp_path / "export")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "likeness: 100.0%" in out.stdout          # progress is printed
    assert str(tmp_path / "b" / "head.blend") in out.stdout
    for name in ("head.obj", "head.mtl", "texture.png", "preview.png", "result.json"):
        assert (tmp_path / "export" / name).is_file(), name
        assert name in out.stdout
    size = presets.output_config("fast").preview_size     # the preset's preview, not 512
    assert read_image(tmp_path / "export" / "preview.png").shape[:2] == (size, 2 * size)
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "b" / "head.blend"))
    assert [o.name for o in bpy.data.objects] == ["Likeness Head"]  # nothing but the head
    check_head(bpy.data.objects["Likeness Head"], model)


@pytest.mark.parametrize("args, message", [
    (("--input", "missing.jpg", "--landmarks", POINTS), "missing.jpg does not exist"),
    (("--input", "BLANK"), "No face was found"),     # no landmarks, and no face to find
])
@pytest.mark.parametrize("runner", [_batch, _batch_as_blender_runs_it])
def test_batch_fails_with_one_clear_line(tmp_path, args, message, runner):
    if "BLANK" in args:
        import numpy as np
        from core.io.images import write_image
        blank = tmp_path / "blank.png"
        write_image(blank, np.full((240, 320, 3), 128, np.uint8))
        args = tuple(blank if a == "BLANK" else a for a in args)
    out = runner(*args, "--output", tmp_path / "head.blend")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("likeness: error:") and message in lines[0]
    assert not (tmp_path / "head.blend").exists()


def test_arguments_after_a_double_dash_when_run_by_blender():
    sys.path.insert(0, str(SCRIPT.parent))
    try:
        import batch
    finally:
        sys.path.remove(str(SCRIPT.parent))
    blender = ["blender", "-b", "--python", str(SCRIPT), "--", "--input", "a.jpg", "--output",
               "b.blend"]
    assert batch.script_arguments(blender) == ["--input", "a.jpg", "--output", "b.blend"]
    assert batch.script_arguments(["batch.py", "--input", "a.jpg"]) == ["--input", "a.jpg"]


def test_batch_over_a_folder_goes_on_past_a_failed_photo(clean, model, tmp_path):
    """A folder in: one .blend per photo, the points from a landmarks folder where it has
    them, the photo without a face reported and skipped, a summary, exit code 2."""
    import shutil
    import numpy as np
    from core.io.images import write_image
    photos, marks = tmp_path / "photos", tmp_path / "marks"
    photos.mkdir()
    marks.mkdir()
    shutil.copy(PHOTO, photos / "anna.png")
    shutil.copy(POINTS, marks / "anna.pts")
    write_image(photos / "blank.png", np.full((240, 320, 3), 128, np.uint8))
    (photos / "notes.txt").write_text("not a photo")
    out = _batch("--input", photos, "--landmarks", marks, "--output", tmp_path / "blends",
                 "--export-dir", tmp_path / "export", "--preset", "fast")
    assert out.returncode == 2, out.stdout + out.stderr
    assert sorted(p.name for p in (tmp_path / "blends").iterdir()) == ["anna.blend"]
    assert (tmp_path / "export" / "anna" / "result.json").is_file()
    assert "No face was found" in out.stderr
    assert "1 of 2 reconstructed" in out.stdout and "failed: blank.png" in out.stdout
    # One picture of the whole run: the good photo's preview and a tile for the failed one.
    from core.io.images import read_image
    sheet = read_image(tmp_path / "export" / "overview.png")
    preview = read_image(tmp_path / "export" / "anna" / "preview.png")
    assert sheet.shape == (192 + 28, 4 * 384, 3)           # one row of four
    assert sheet[:192, :384].std() > 20                       # anna's preview, not blank
    assert abs(sheet[:192, :384].mean() - preview.mean()) < 8
    failed = sheet[:192, 384:768].astype(int)             # the failed tile: why, written on it
    assert np.median(failed) == 64
    text_rows = np.flatnonzero((failed[..., 0] - failed[..., 2] > 60).any(1))
    assert len(text_rows) and text_rows.max() - text_rows.min() > 18   # more than one line
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "blends" / "anna.blend"))
    check_head(bpy.data.objects["Likeness Head"], model)
    # A folder of photos needs a folder to write to.
    bad = _batch("--input", photos, "--output", tmp_path / "head.blend")
    assert bad.returncode == 2 and "--output must be a folder" in bad.stderr


def _glb_json(path):
    """The JSON chunk of a binary glTF file."""
    import json
    import struct
    raw = path.read_bytes()
    assert raw[:4] == b"glTF"
    (length,) = struct.unpack_from("<I", raw, 12)
    return json.loads(raw[20:20 + length])


def test_game_engine_exports_carry_the_shape_keys_and_textures(clean, model, tmp_path):
    """--glb and --fbx beside the .blend: the 53 ARKit shapes as morph targets / blend shapes
    at the fitted weights (an open-mouthed photo: jawOpen > 0), the textures inside the file;
    the FBX leaves out the invisible eye shells (FBX has no fully transparent material: they
    came back opaque, the black occlusion shell over the eyes)."""
    photo = SMOKE.parent / "faces68" / "images" / "train_Emmy_Rossum_50.jpg"
    out = _batch("--input", photo, "--preset", "fast", "--output", tmp_path / "emmy.blend",
                 "--glb", "--fbx")
    assert out.returncode == 0, out.stdout + out.stderr
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "emmy.blend"))
    head = bpy.data.objects["Likeness Head"]
    fitted = {k.name: k.value for k in head.data.shape_keys.key_blocks[1:]}
    vertices = len(head.data.vertices)
    assert fitted["jawOpen"] > 0.25
    assert [o.name for o in bpy.data.objects] == ["Likeness Head"]   # the FBX copy is gone

    doc = _glb_json(tmp_path / "emmy.glb")
    (mesh,) = doc["meshes"]
    assert mesh["extras"]["targetNames"] == list(model.expression_names)
    assert all(len(p["targets"]) == 53 for p in mesh["primitives"])
    np.testing.assert_allclose(mesh["weights"], [fitted[n] for n in model.expression_names],
                               atol=1e-6)
    assert len(doc["images"]) == 4 and all("bufferView" in i for i in doc["images"])

    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=str(tmp_path / "emmy.fbx"))
    (fbx,) = [o for o in bpy.data.objects if o.type == 'MESH']
    assert fbx.name == "Likeness Head"
    keys = {k.name: k.value for k in fbx.data.shape_keys.key_blocks[1:]}
    assert list(keys) == list(model.expression_names)
    assert keys["jawOpen"] == pytest.approx(fitted["jawOpen"], abs=1e-3)
    index = np.empty(len(fbx.data.polygons), np.int32)
    fbx.data.polygons.foreach_get("material_index", index)
    used = {fbx.data.materials[i].name for i in np.unique(index)}
    assert {"M_Face", "M_BackHead", "M_IrisLeft"} <= used
    assert not used & {"M_EyeOcclusion", "M_LacrimalFluid", "M_EyeBlend", "M_EyeLashes"}
    assert len(fbx.data.vertices) < vertices
    from core.presets import load_preset
    side = load_preset("fast")[0].texture.size                # --preset fast's face texture
    assert sorted(tuple(i.size) for i in bpy.data.images if i.size[0])[-1] == (side, side)


def test_an_exporter_that_is_off_is_reported_before_any_work(tmp_path):
    """--glb with Blender's glTF add-on disabled: one clear line naming it, exit code 2, and
    nothing written (checked before the reconstruction, not after it)."""
    code = ("import sys, runpy, bpy, addon_utils; addon_utils.disable('io_scene_gltf2'); "
            f"sys.argv = ['batch.py', '--input', {str(PHOTO)!r}, '--glb', '--output', "
            f"{str(tmp_path / 'head.blend')!r}]; runpy.run_path({str(SCRIPT)!r}, "
            "run_name='__main__')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, cwd="/")
    assert out.returncode == 2, out.stdout + out.stderr
    assert "needs Blender's glTF exporter" in out.stderr and "io_scene_gltf2" in out.stderr
    assert "likeness:   0.0%" not in out.stdout
    assert not list(tmp_path.iterdir())
