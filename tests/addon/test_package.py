"""`make extension`: one zip per platform, each under 100 MB with its own OpenCV wheel (never
numpy), the model and its licence; the linux zip installed from disk into the bpy wheel's
Blender runs Find Landmarks and Reconstruct Face on a photo and a clip with the cv2 that
Blender installed from the zip's wheel."""

import json
import os
import subprocess
import sys
import zipfile

import pytest

from addon_helpers import ROOT, SMOKE

PLATFORMS = ("linux_x64", "macos_arm64", "macos_x64", "windows_x64")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The zips of tools/package_extension.py (it fetches the manifest's wheels into wheels/
    when they are not there yet)."""
    out = tmp_path_factory.mktemp("dist")
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "package_extension.py"),
                          "--output-dir", str(out)], capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    return {p: out / f"likeness-0.1.0-{p}.zip" for p in PLATFORMS}


def test_one_zip_per_platform_with_its_wheel_and_the_model(built):
    for platform, archive in built.items():
        assert archive.is_file(), archive
        assert archive.stat().st_size < 100_000_000, (archive.name, archive.stat().st_size)
        names = zipfile.ZipFile(archive).namelist()
        assert "models/ict_face_light.npz" in names and "models/LICENSE" in names
        for needed in ("blender_manifest.toml", "__init__.py", "addon/__init__.py",
                       "addon/scene.py", "core/__init__.py", "core/model/morphable_model.py"):
            assert needed in names, (platform, needed)
        wheels = [n for n in names if n.endswith(".whl")]
        tag = {"linux_x64": "manylinux2014_x86_64", "macos_arm64": "macosx_13_0_arm64",
               "macos_x64": "macosx_13_0_x86_64", "windows_x64": "win_amd64"}[platform]
        assert len(wheels) == 1 and wheels[0].startswith("wheels/opencv_python_headless-4.")
        assert wheels[0].endswith(f"{tag}.whl"), (platform, wheels)
        assert not any("numpy" in n.lower() for n in names)
        for name in names:
            assert not name.startswith(("tests/", "tools/", "bench/", ".venv", "out/",
                                        "core/training/", ".git", "dist/")), name
            assert "__pycache__" not in name, name
        manifest = zipfile.ZipFile(archive).read("blender_manifest.toml").decode()
        assert f'platforms = ["{platform.replace("_", "-")}"]' in manifest


def test_the_bundled_model_is_found(built, tmp_path):
    out = tmp_path / "installed"
    zipfile.ZipFile(built["linux_x64"]).extractall(out)
    env = {k: v for k, v in os.environ.items() if k != "LIKENESS_MODEL"}
    code = ("from core.model.morphable_model import load_model\n"
            "m = load_model()\nprint(m.path)")
    found = subprocess.run([sys.executable, "-c", code], cwd=out, env=env,
                           capture_output=True, text=True)
    assert found.returncode == 0, found.stderr
    assert found.stdout.strip() == str(out / "models" / "ict_face_light.npz")


def test_the_linux_zip_installed_from_disk_runs_with_its_own_opencv(built, tmp_path):
    """One subprocess (about half a minute): a fresh user folder, the development cv2
    hidden, the zip installed and enabled, a photo and a video frame reconstructed."""
    user = tmp_path / "user"
    env = {k: v for k, v in os.environ.items() if k != "LIKENESS_MODEL"}
    env["BLENDER_USER_RESOURCES"] = str(user)
    photo = SMOKE / "eos_lfpw" / "image_0010.png"
    clip = ROOT.parent / "shared" / "data" / "videos" / "franck.mp4"
    run = subprocess.run([sys.executable, str(ROOT / "tests" / "addon" / "installed_extension.py"),
                          str(built["linux_x64"]), str(photo), str(clip), "1234"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    (line,) = [l for l in run.stdout.splitlines() if l.startswith("RESULT ")]
    result = json.loads(line[len("RESULT "):])
    site = user / "extensions" / ".local" / "lib"
    installed = user / "extensions" / "user_default" / "likeness"
    assert result["cv2"].startswith(str(site)), result["cv2"]       # Blender installed it
    assert result["cv2_version"].startswith("4.")
    assert result["addon"] == str(installed / "__init__.py")
    assert result["model"] == str(installed / "models" / "ict_face_light.npz")
    assert result["have_opencv"] and result["proposals"] == "haar"  # the default detector
    assert "Detector: OpenCV proposals + SVM" in result["labels"]
    photo_run, clip_run = result["runs"]
    for r in result["runs"]:
        assert r["find_landmarks"] == ["FINISHED"] and r["markers"] == 68
        assert r["candidates"] == ["Likeness Candidates" + (".001" if r is clip_run else "")]
        assert r["reconstruct"] == ["FINISHED"] and r["vertices"] == 26719
        assert r["residual_px"] < 10.0, r
    assert photo_run["frame"] == -1 and clip_run["frame"] == 1234
