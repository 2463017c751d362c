"""blender_manifest.toml passes Blender's own extension tool (it runs under plain Python) and
pins OpenCV's wheels (the built zips: tests/addon/test_package.py)."""

import subprocess
import sys

from addon_helpers import ROOT, TOOL


def test_manifest_validates():
    out = subprocess.run([sys.executable, str(TOOL), "validate", str(ROOT)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "Success" in out.stdout


def test_the_manifest_pins_one_opencv_wheel_per_platform():
    """What tools/package_extension.py fetches is read from the manifest's wheel names."""
    import tomllib
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        from package_extension import manifest_wheels
    finally:
        sys.path.remove(str(ROOT / "tools"))
    with open(ROOT / "blender_manifest.toml", "rb") as f:
        manifest = tomllib.load(f)
    assert manifest["platforms"] == ["windows-x64", "linux-x64", "macos-arm64", "macos-x64"]
    wheels = manifest_wheels()
    assert [tag for *_, tag in wheels] == ["win_amd64", "manylinux2014_x86_64",
                                           "macosx_13_0_arm64", "macosx_13_0_x86_64"]
    assert {(name, version) for _, name, version, _ in wheels} == {
        ("opencv-python-headless", "4.11.0.86")}
    assert all(str(rel).startswith("wheels/") for rel, *_ in wheels)
