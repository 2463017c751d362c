"""The extension as shipped: the zip Blender's tool builds from the manifest, installed into
an extension repository and enabled, reconstructs the smoke photo.  This catches a module
the add-on needs but ``[build] paths_exclude_pattern`` leaves out."""

import shutil
import subprocess
import sys
import zipfile

import bpy
import pytest

from addon_helpers import PACKAGE, ROOT, SMOKE, TOOL, check_head

BUILT_REPO = "likeness_built"
BUILT = f"bl_ext.{BUILT_REPO}.likeness"
PHOTO = SMOKE / "eos_lfpw" / "image_0010.png"
POINTS = SMOKE / "eos_lfpw" / "image_0010.pts"


@pytest.fixture(scope="module")
def built(extension_repo, likeness, model, tmp_path_factory):
    """The built zip unpacked into its own repository and enabled instead of the source tree."""
    tmp = tmp_path_factory.mktemp("built")
    out = subprocess.run([sys.executable, str(TOOL), "build", "--source-dir", str(ROOT),
                          "--output-dir", str(tmp)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    (archive,) = tmp.glob("likeness-*.zip")
    zipfile.ZipFile(archive).extractall(tmp / "repo" / "likeness")
    prefs = bpy.context.preferences
    repo = prefs.extensions.repos.new(name="Likeness built", module=BUILT_REPO,
                                      custom_directory=str(tmp / "repo"), source='USER')
    extension_repo.disable(PACKAGE, default_set=True)
    try:
        assert extension_repo.enable(BUILT, default_set=True, handle_error=_raise)
        # Installed elsewhere, the add-on finds the model through its preferences.
        prefs.addons[BUILT].preferences.model_path = str(model.path)
        yield tmp / "repo" / "likeness"
    finally:
        extension_repo.disable(BUILT, default_set=True)
        prefs.extensions.repos.remove(repo)
        assert extension_repo.enable(PACKAGE, default_set=True, handle_error=_raise)
        shutil.rmtree(tmp, ignore_errors=True)


def _raise(exc):
    raise exc


def _run(image, landmarks):
    bpy.ops.wm.read_homefile(use_empty=True)
    settings = bpy.context.scene.likeness
    settings.image_path, settings.landmarks_path = str(image), str(landmarks)
    settings.preset = "fast"
    return bpy.ops.likeness.reconstruct()


def test_built_package_reconstructs_from_points_json(built, model, tmp_path):
    from core.landmarks import from_ibug68, save_points
    from core.training.datasets import read_pts
    points = tmp_path / "points.json"
    save_points(from_ibug68(read_pts(POINTS)), points)
    assert _run(PHOTO, points) == {"FINISHED"}
    check_head(bpy.data.objects["Likeness Head"], model)


def test_built_package_reads_pts_landmarks(built):
    assert _run(PHOTO, POINTS) == {"FINISHED"}
