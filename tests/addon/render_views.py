"""The manual check of a built head: Workbench renders from the front, three-quarter and side.

    .venv/bin/python tests/addon/render_views.py out/demo/head.blend out/demo/views

writes out/demo/views_{front,threequarter,side}.png (orthographic, texture colours).  A head
that looks at the camera in "front", shows the subject's left cheek in "threequarter" and
faces left in "side" has the axes right; an upright, unmirrored face has the UVs right.
Not a test (pytest does not collect it): looking at the pictures is the point.
"""

import math
import sys

import bpy
from mathutils import Vector


def main(blend, out):
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    obj = bpy.data.objects["Likeness Head"]
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.display.shading.light = 'STUDIO'
    scene.display.shading.color_type = 'TEXTURE'
    scene.render.resolution_x = scene.render.resolution_y = 400
    camera = bpy.data.cameras.new("Views")
    camera.type, camera.ortho_scale = 'ORTHO', 0.32
    rig = bpy.data.objects.new("Views", camera)
    scene.collection.objects.link(rig)
    scene.camera = rig
    center = sum((obj.matrix_world @ Vector(c) for c in obj.bound_box), Vector()) / 8
    for tag, azimuth in (("front", 0), ("threequarter", 40), ("side", 90)):
        a = math.radians(azimuth)
        direction = Vector((math.sin(a), -math.cos(a), 0.0))  # from -y towards +x (her left)
        rig.location = center + direction
        rig.rotation_euler = (-direction).to_track_quat('-Z', 'Y').to_euler()
        scene.render.filepath = f"{out}_{tag}.png"
        bpy.ops.render.render(write_still=True)


if __name__ == "__main__":
    main(*sys.argv[1:3])
