"""The manual check of "Likeness Candidates": Find Landmarks on a photo, then a Workbench render
of the face's part of the photo with the candidates drawn over it.

    .venv/bin/python tests/addon/render_candidates.py PHOTO out/candidates.png [FACE] [PRESET]

Image empties do not render, so the photo is put on a textured plane in the image empty's
place for the picture; it is rendered once (Texture colours), the candidates once (Attribute
colours (VERTEX), flat light, transparent film), and the second laid over the first.  Not a test
(pytest does not collect it): looking at the picture is the point.
"""

import os
import sys
import tempfile
from pathlib import Path

import numpy as np

import bpy

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = "bl_ext.likeness_render.likeness"


def _enable():
    import addon_utils
    bpy.ops.wm.read_factory_settings(use_empty=True)
    prefs = bpy.context.preferences
    prefs.use_preferences_save = False
    tmp = tempfile.mkdtemp()
    os.symlink(ROOT, Path(tmp) / "likeness")
    prefs.extensions.repos.new(name="Likeness render", module="likeness_render",
                               custom_directory=tmp, source='USER')
    return addon_utils.enable(PACKAGE, default_set=True)


def _photo_plane(rig):
    """A plane with the photo's texture exactly where the image empty draws it."""
    w, h = rig["likeness_image_size"]
    side = max(w, h)
    sx, sy = rig.empty_display_size * w / side, rig.empty_display_size * h / side
    ox, oy = rig.empty_image_offset
    mesh = bpy.data.meshes.new("Photo plane")
    mesh.from_pydata([(sx * ox, sy * oy, 0), (sx * (ox + 1), sy * oy, 0),
                      (sx * (ox + 1), sy * (oy + 1), 0), (sx * ox, sy * (oy + 1), 0)], [],
                     [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new()
    for loop, (u, v) in zip(uv.data, ((0, 0), (1, 0), (1, 1), (0, 1))):
        loop.uv = (u, v)
    material = bpy.data.materials.new("Photo plane")
    tree = material.node_tree
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = rig.data
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    mesh.materials.append(material)
    plane = bpy.data.objects.new("Photo plane", mesh)
    plane.parent = rig
    bpy.context.scene.collection.objects.link(plane)
    return plane


def main(photo, out, face=0, preset="fast"):
    likeness = _enable()
    markers = sys.modules[likeness.__name__ + ".addon.markers"]
    scene = bpy.context.scene
    settings = scene.likeness
    settings.image_path, settings.preset, settings.face = str(photo), preset, int(face)
    assert bpy.ops.likeness.find_landmarks() == {"FINISHED"}
    rig = markers.find_rig(scene, str(photo))
    candidates = markers.candidates_of(rig)
    print("nose candidates coloured by", candidates[markers.CANDIDATES_KEY])
    plane = _photo_plane(rig)
    bpy.context.view_layer.update()
    points = [c.matrix_world.translation for c in rig.children if "likeness_point" in c]
    lo = np.min(points, axis=0)
    hi = np.max(points, axis=0)
    centre = (lo + hi) / 2
    camera = bpy.data.cameras.new("View")
    camera.type, camera.ortho_scale = 'ORTHO', 1.5 * max(hi[0] - lo[0], hi[2] - lo[2])
    view = bpy.data.objects.new("View", camera)
    scene.collection.objects.link(view)
    scene.camera = view
    view.location = (centre[0], centre[1] - 1.0, centre[2])
    view.rotation_euler = (np.pi / 2, 0.0, 0.0)       # looks along +y (the front view)
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.render.resolution_x = scene.render.resolution_y = 900
    scene.display.shading.light = 'FLAT'
    scene.view_settings.view_transform = 'Standard'   # the photo's own colours
    layers = []
    for tag, colour, shown in (("photo", 'TEXTURE', plane), ("candidates", 'VERTEX',
                                                              candidates)):
        plane.hide_render = shown is not plane
        candidates.hide_render = shown is not candidates
        scene.display.shading.color_type = colour
        scene.render.film_transparent = shown is candidates
        path = f"{out}.{tag}.png"
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        image = bpy.data.images.load(path)
        w, h = image.size
        rgba = np.empty(w * h * 4, np.float32)
        image.pixels.foreach_get(rgba)
        layers.append(rgba.reshape(h, w, 4))
        os.remove(path)
    base, over = layers
    alpha = over[:, :, 3:]
    result = np.concatenate([base[:, :, :3] * (1 - alpha) + over[:, :, :3] * alpha,
                             np.ones_like(alpha)], axis=2)
    final = bpy.data.images.new("Candidates", w, h)
    final.pixels.foreach_set(result.ravel())
    final.filepath_raw, final.file_format = str(out), 'PNG'
    final.save()
    print(out)


if __name__ == "__main__":
    main(*sys.argv[1:5])
