"""Headless Blender (the bpy wheel) fixtures: the add-on loaded as Blender loads an extension.

The repository is linked into a temporary extension repository "likeness_test" and enabled
with ``addon_utils.enable`` as ``bl_ext.likeness_test.likeness``, so the manifest, the root
``__init__.py`` and the relative imports are exercised exactly as in a user's Blender.
"""

import importlib
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

# For `from addon_helpers import ...`; appended, so `conftest` still names tests/conftest.py.
sys.path.append(str(Path(__file__).resolve().parent))
from addon_helpers import PACKAGE, REPO_MODULE, ROOT, addon_core, checker_texture  # noqa: E402


@pytest.fixture(scope="session")
def extension_repo():
    """A temporary extension repository holding a link to this repository, named likeness."""
    import addon_utils

    bpy.ops.wm.read_factory_settings(use_empty=True)
    prefs = bpy.context.preferences
    prefs.use_preferences_save = False  # never write the tester's userpref.blend
    with tempfile.TemporaryDirectory() as tmp:
        os.symlink(ROOT, Path(tmp) / "likeness")
        repo = prefs.extensions.repos.new(name="Likeness test", module=REPO_MODULE,
                                          custom_directory=tmp, source='USER')
        yield addon_utils
        addon_utils.disable(PACKAGE, default_set=True)
        prefs.extensions.repos.remove(repo)


@pytest.fixture(scope="session")
def likeness(extension_repo):
    """The enabled add-on package (module ``bl_ext.likeness_test.likeness``)."""
    module = extension_repo.enable(PACKAGE, default_set=True, handle_error=_raise)
    assert module is not None
    return module


def _raise(exc):
    raise exc


@pytest.fixture
def clean(likeness):
    """An empty file with the add-on still enabled (read_homefile keeps the preferences)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    yield likeness


@pytest.fixture(scope="session")
def scene_module(likeness):
    return importlib.import_module(f"{PACKAGE}.addon.scene")


@pytest.fixture(scope="session")
def model(extension_repo):
    """The morphable model as the add-on's own core loads it (the object its jobs are given
    again while the file is unchanged); tests/conftest.py's ``model`` is the development
    core's."""
    return addon_core("model.morphable_model").load_model()


@pytest.fixture(scope="session")
def reconstruction(model):
    """A Reconstruction (the add-on's core's class) made from the model itself: the mean head
    in metres, the model's faces and UVs, generated textures for M_Face and M_BackHead, the
    model's expressions."""
    Pose = addon_core("model.camera").Pose
    Reconstruction = addon_core("result").Reconstruction

    textured = ("M_Face", "M_BackHead")
    return Reconstruction(
        vertices=(model.mean / 100.0).astype(np.float32),
        face_corners=model.face_corners, face_sizes=model.face_sizes,
        face_material=model.face_material, material_names=tuple(model.material_names),
        uv=model.uv, face_corner_uv=model.face_corner_uv,
        textures={name: checker_texture(256, seed) for seed, name in enumerate(textured)},
        material_colors={name: (0.9, 0.85, 0.8) for name in model.material_names
                         if name not in textured},
        expression_names=tuple(model.expression_names),
        expression_deltas=(model.expression / 100.0).astype(np.float32),
        landmarks={}, landmark_vertices=model.landmark_vertices,
        pose=Pose(rotation=np.eye(3), scale=10.0, translation=np.zeros(2)),
        identity=np.zeros(model.n_identity, np.float32),
        expression=np.zeros(len(model.expression_names), np.float32),
        image_size=(256, 256), residual_px=0.0, mahalanobis=0.0, source="fixture")
