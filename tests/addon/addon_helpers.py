"""Constants and checks shared by the add-on tests (conftest.py holds the fixtures)."""

import importlib
from pathlib import Path

import numpy as np

import bpy

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT.parent / "shared" / "data" / "smoke"
REPO_MODULE = "likeness_test"
PACKAGE = f"bl_ext.{REPO_MODULE}.likeness"

#: Blender's extension tool (validate, build); it runs under plain Python.
TOOL = Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"

#: The data-block kinds a failed run must not leave behind.
KINDS = ("objects", "meshes", "materials", "images", "textures", "shape_keys", "node_groups")


def addon_core(module):
    """The add-on's own copy of ``core.<module>`` (``addon_core("result").Reconstruction``):
    the modules the enabled add-on runs, so that what a test builds or raises is of the
    add-on's classes, not of the development ``core`` on ``sys.path``."""
    return importlib.import_module(f"{PACKAGE}.core.{module}")


def data_counts():
    return {kind: len(getattr(bpy.data, kind)) for kind in KINDS}


def checker_texture(size, seed):
    """(size,size,3) uint8: u in red, v in green (v up: row 0 is v = 1), an 8x8 checker in blue,
    and a little noise (seeded) so no two tiles look alike."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[size - 1:-1:-1, 0:size] / (size - 1)
    check = ((np.floor(u * 8) + np.floor(v * 8)) % 2).astype(np.float64)
    rgb = np.stack([u, v, 0.25 + 0.5 * check], axis=2) * 255
    rgb += rng.normal(0.0, 4.0, rgb.shape)
    return np.clip(rgb, 0, 255).astype(np.uint8)


def vertex_positions(mesh):
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def face_image(obj):
    """The image of the M_Face material's Image Texture node."""
    nodes = obj.material_slots[0].material.node_tree.nodes
    return next(n.image for n in nodes if n.type == "TEX_IMAGE")


def check_head(obj, model):
    """What every built head must be: mesh, UVs, materials, shape keys, scale and axes.
    Returns the vertex positions (N,3) in Blender axes."""
    mesh = obj.data
    assert obj.name.startswith("Likeness Head")
    assert len(mesh.vertices) == model.n_vertices == 26719
    assert len(mesh.polygons) == len(model.face_sizes)
    assert mesh.uv_layers.active is not None and mesh.uv_layers.active.name == "UVMap"
    assert [m.material.name.split(".")[0] for m in obj.material_slots] == model.material_names
    smooth = np.zeros(len(mesh.polygons), bool)
    mesh.polygons.foreach_get("use_smooth", smooth)
    assert smooth.all()

    image = face_image(obj)
    assert image is not None and image.size[0] > 0 and image.packed_file is not None

    keys = mesh.shape_keys.key_blocks
    assert keys[0].name == "Basis"
    assert [k.name for k in keys[1:]] == model.expression_names and len(keys) == 54

    co = vertex_positions(mesh)
    lv = model.landmark_vertices
    eyes = np.linalg.norm(co[lv["right_eye_outer"]] - co[lv["left_eye_outer"]])
    assert 0.08 <= eyes <= 0.11, eyes                       # metres, real-world scale
    face_region = slice(*model.regions["face"])
    front = np.argmin(co[face_region, 1])                   # the nose points at -y:
    assert np.linalg.norm(co[front] - co[lv["nose_tip"]]) < 0.01, front  # the frontmost is it
    assert co[lv["nose_tip"], 1] < co[:, 1].mean() - 0.05
    top = np.argmax(co[:, 2])                               # z up: the crown is the top...
    assert co[top, 2] > co[lv["nose_tip"], 2] > co[lv["mouth_left"], 2]  # ...above nose, mouth
    # +x is the subject's left: the left eye corner has the larger x.
    assert co[lv["left_eye_outer"], 0] > co[lv["right_eye_outer"], 0]
    return co
