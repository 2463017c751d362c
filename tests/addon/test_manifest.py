"""blender_manifest.toml passes Blender's own extension tool (it runs under plain Python)."""

import subprocess
import sys
import zipfile

from addon_helpers import ROOT, TOOL


def test_manifest_validates():
    out = subprocess.run([sys.executable, str(TOOL), "validate", str(ROOT)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "Success" in out.stdout


def test_built_package_holds_the_addon_but_not_the_development_files(tmp_path):
    out = subprocess.run([sys.executable, str(TOOL), "build", "--source-dir", str(ROOT),
                          "--output-dir", str(tmp_path)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    (archive,) = tmp_path.glob("likeness-*.zip")
    names = zipfile.ZipFile(archive).namelist()
    for needed in ("blender_manifest.toml", "__init__.py", "addon/__init__.py",
                   "addon/scene.py", "core/__init__.py", "core/model/morphable_model.py"):
        assert needed in names
    for name in names:
        assert not name.startswith(("tests/", "bench/", ".venv", "out/", "core/training/",
                                    ".git")), name
        assert "__pycache__" not in name, name
