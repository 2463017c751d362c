"""`make extension`: the built zip carries the model and its licence, and finds it."""

import os
import subprocess
import sys
import zipfile

from addon_helpers import ROOT


def test_package_bundles_the_model(tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "package_extension.py"),
                          "--output-dir", str(tmp_path)], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    (archive,) = tmp_path.glob("likeness-*.zip")
    names = zipfile.ZipFile(archive).namelist()
    assert "models/ict_face_light.npz" in names and "models/LICENSE" in names
    assert not any(n.startswith(("tests/", "tools/", "core/training/")) for n in names)
    out = tmp_path / "installed"
    zipfile.ZipFile(archive).extractall(out)
    env = {k: v for k, v in os.environ.items() if k != "LIKENESS_MODEL"}
    code = ("from core.model.morphable_model import load_model\n"
            "m = load_model()\nprint(m.path)")
    found = subprocess.run([sys.executable, "-c", code], cwd=out, env=env,
                           capture_output=True, text=True)
    assert found.returncode == 0, found.stderr
    assert found.stdout.strip() == str(out / "models" / "ict_face_light.npz")
