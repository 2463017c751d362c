"""scene.build_head: a Reconstruction becomes the "Likeness Head" object, or nothing at all."""

import dataclasses

import numpy as np
import pytest

import bpy

from addon_helpers import check_head, data_counts, face_image


def test_builds_the_head(clean, scene_module, reconstruction, model):
    before = data_counts()
    obj = scene_module.build_head(reconstruction)
    co = check_head(obj, model)
    assert obj.name in bpy.context.scene.objects
    assert all(k.value == 0.0 for k in obj.data.shape_keys.key_blocks[1:])  # shows the Basis
    # Model (x, y, z) -> Blender (x, -z, y), exactly.
    v = reconstruction.vertices
    np.testing.assert_allclose(co, np.stack([v[:, 0], -v[:, 2], v[:, 1]], 1), atol=1e-7)
    # A shape key is the basis plus that expression's delta, in Blender axes.
    jaw = model.expression_names.index("jawOpen")
    key = obj.data.shape_keys.key_blocks["jawOpen"]
    got = np.empty(len(co) * 3, np.float32)
    key.points.foreach_get("co", got)
    d = reconstruction.expression_deltas[jaw]
    np.testing.assert_allclose(got.reshape(-1, 3) - co, np.stack([d[:, 0], -d[:, 2], d[:, 1]], 1),
                               atol=1e-6)
    after = data_counts()
    assert after["objects"] - before["objects"] == 1
    assert after["images"] - before["images"] == len(reconstruction.textures)
    assert after["materials"] - before["materials"] == len(model.material_names)


def test_the_fitted_expression_sets_the_shape_keys(clean, scene_module, reconstruction, model):
    """The head shows the photo's expression through its shape keys; the Basis stays neutral."""
    names = list(model.expression_names)
    e = np.zeros(len(names), np.float32)
    e[names.index("jawOpen")], e[names.index("mouthSmile_L")] = 0.4, 0.25
    obj = scene_module.build_head(dataclasses.replace(reconstruction, expression=e))
    keys = obj.data.shape_keys.key_blocks
    assert [round(keys[n].value, 6) for n in names] == [round(float(w), 6) for w in e]
    basis = np.empty(len(obj.data.vertices) * 3, np.float32)
    keys[0].points.foreach_get("co", basis)
    v = reconstruction.vertices
    np.testing.assert_allclose(basis.reshape(-1, 3), np.stack([v[:, 0], -v[:, 2], v[:, 1]], 1),
                               atol=1e-7)


def test_uvs_and_texture_orientation(clean, scene_module, reconstruction, model):
    obj = scene_module.build_head(reconstruction)
    uv = np.empty(len(obj.data.loops) * 2, np.float32)
    obj.data.uv_layers["UVMap"].uv.foreach_get("vector", uv)
    np.testing.assert_allclose(uv.reshape(-1, 2), model.uv[model.face_corner_uv], atol=1e-7)
    # The image's top row (row 0 of the core's array) is Blender's last row: v = 1 stays on top.
    image = face_image(obj)
    w, h = image.size
    px = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(px)
    px = px.reshape(h, w, 4)
    src = reconstruction.textures["M_Face"]
    np.testing.assert_allclose(px[-1, :, :3], src[0] / 255.0, atol=1 / 255)
    np.testing.assert_allclose(px[0, :, :3], src[-1] / 255.0, atol=1 / 255)


def test_save_and_reload(clean, scene_module, reconstruction, model, tmp_path):
    obj = scene_module.build_head(reconstruction)
    obj.data.shape_keys.key_blocks["jawOpen"].value = 0.5
    path = tmp_path / "head.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True)
    assert "Likeness Head" not in bpy.data.objects
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.data.objects["Likeness Head"]
    check_head(obj, model)
    assert obj.data.shape_keys.key_blocks["jawOpen"].value == 0.5
    image = face_image(obj)
    assert image.packed_file is not None and tuple(image.size) == (256, 256)
    px = np.empty(256 * 256 * 4, np.float32)
    image.pixels.foreach_get(px)  # decoded from the packed PNG
    src = reconstruction.textures["M_Face"]
    np.testing.assert_allclose(px.reshape(256, 256, 4)[::-1, :, :3], src / 255.0, atol=1.5 / 255)
    assert obj["likeness_source"] == "fixture"


@pytest.mark.parametrize("breakage", ["texture", "expressions", "faces"])
def test_a_failed_build_leaves_nothing_behind(clean, scene_module, reconstruction, breakage):
    r = reconstruction
    if breakage == "texture":      # fails after the mesh, an image and materials exist
        bad = dict(r.textures, M_BackHead=np.zeros((8, 8), np.uint8))
        broken = dataclasses.replace(r, textures=bad)
    elif breakage == "expressions":  # fails after every material and the object exist
        broken = dataclasses.replace(r, expression_deltas=r.expression_deltas[:, :10])
    else:                          # fails while building the mesh
        corners = r.face_corners.copy()
        corners[5] = len(r.vertices) + 7
        broken = dataclasses.replace(r, face_corners=corners)
    before = data_counts()
    with pytest.raises(ValueError):
        scene_module.build_head(broken)
    assert data_counts() == before


def test_two_heads_live_side_by_side(clean, scene_module, reconstruction, model):
    first = scene_module.build_head(reconstruction)
    second = scene_module.build_head(reconstruction)
    assert first.name == "Likeness Head" and second.name == "Likeness Head.001"
    assert first.data is not second.data
    assert not set(s.material.name for s in first.material_slots) & \
        set(s.material.name for s in second.material_slots)
    check_head(second, model)


def test_colour_alpha_below_one_makes_a_blended_material(clean, scene_module, reconstruction):
    colours = dict(reconstruction.material_colors, M_EyeOcclusion=(0.0, 0.0, 0.0, 0.0),
                   M_Teeth=(0.86, 0.82, 0.74, 1.0))
    obj = scene_module.build_head(dataclasses.replace(reconstruction, material_colors=colours))
    occlusion = obj.material_slots["M_EyeOcclusion"].material
    teeth = obj.material_slots["M_Teeth"].material
    bsdf = next(n for n in occlusion.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    assert bsdf.inputs["Alpha"].default_value == 0.0
    assert occlusion.surface_render_method == "BLENDED" and occlusion.diffuse_color[3] == 0.0
    assert teeth.surface_render_method == "DITHERED"
    assert tuple(round(c, 2) for c in teeth.diffuse_color) == (0.86, 0.82, 0.74, 1.0)
