"""The core never imports bpy or mathutils (STYLE.md, habit 1): checked by source and by import."""

import ast
import subprocess
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[2] / "core"


def test_core_sources_do_not_import_blender():
    offenders = []
    for path in CORE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [f"{path.name}: {n}" for n in names
                          if n.split(".")[0] in ("bpy", "mathutils", "bmesh")]
    assert offenders == []


def _import_every_core_module(blocked, skip="-"):
    """Import every module of core in a fresh interpreter in which ``blocked`` cannot be
    imported (modules whose name starts with ``skip`` are left out)."""
    code = (f"import sys\nfor m in {tuple(blocked)!r}: sys.modules[m] = None\n"
            "import core, pkgutil, importlib\n"
            "for m in pkgutil.walk_packages(core.__path__, 'core.'):\n"
            f"    if not m.name.startswith({skip!r}):\n"
            "        importlib.import_module(m.name)\n"
            "print('ok')")
    out = subprocess.run([sys.executable, "-c", code], cwd=CORE.parent, capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_core_imports_without_blender_modules():
    _import_every_core_module(("bpy", "mathutils"))


def test_runtime_core_needs_no_training_packages():
    """What ships in the add-on (core without core/training) runs on numpy (+ OpenCV to
    decode files): no scikit-learn, no scipy, no PyTorch, no core.training at run time."""
    _import_every_core_module(("sklearn", "scipy", "torch", "core.training"),
                              skip="core.training")
