"""The one place that turns a core :class:`Reconstruction` into Blender data (STYLE.md, habit 2).

Axes and units.  The core hands over metres in model axes: y up, the face looks along +z,
+x is the subject's left.  Blender is metres, z up, and its front view looks along +y, so a
head that faces the viewer of the front view faces -y.  The conversion is the rotation

    Blender (x, y, z) = model (x, -z, y)

(a proper rotation of +90 degrees about x, so face winding and normals are kept).  +x stays the
subject's left, which is the viewer's right in the front view.

Images.  The core's textures are (H, W, 3) uint8 RGB, row 0 at the top; Blender image pixels
are float RGBA with row 0 at the bottom, so rows are flipped once here.  UVs are the model's
UDIM-like layout (material tiles side by side in u, v up); a material's image covers its tile
[floor(u), floor(u) + 1), which an Image Texture node with REPEAT extension samples directly.

Everything is built with ``foreach_set``; on any error every data-block made so far is removed
before the error is re-raised, so a failed build leaves the file as it was.
"""

import numpy as np

import bpy

__all__ = ["build_head", "visible_copy", "to_blender_axes", "image_from_array", "remove_blocks",
           "OBJECT_NAME"]

OBJECT_NAME = "Likeness Head"
UV_MAP_NAME = "UVMap"
BASIS_NAME = "Basis"


def to_blender_axes(points):
    """(N,3) model axes (y up, face +z) -> (N,3) float32 Blender axes (z up, face -y); units kept."""
    points = np.asarray(points, dtype=np.float32)
    return np.ascontiguousarray(np.stack([points[:, 0], -points[:, 2], points[:, 1]], axis=1))


def image_from_array(name, rgb, created):
    """A Blender image from an (H,W,3) uint8 RGB array (row 0 at the top), packed into the file.

    The new image is appended to ``created`` before it is filled, so a failure cleans it up.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"texture {name!r} must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    h, w = rgb.shape[:2]
    image = bpy.data.images.new(name, width=w, height=h, alpha=False)
    created.append(image)
    rgba = np.ones((h, w, 4), dtype=np.float32)
    rgba[:, :, :3] = rgb[::-1] / np.float32(255.0)  # Blender's row 0 is the bottom row
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    # Packing a generated image stores it as PNG inside the .blend: the file is self-contained.
    image.pack()
    return image


def _use_nodes(material):
    if bpy.app.version < (5, 0, 0):  # always true from 5.0 on, where the flag is deprecated
        material.use_nodes = True


def _textured_material(name, image, created):
    material = bpy.data.materials.new(name)
    created.append(material)
    _use_nodes(material)
    nodes, links = material.node_tree.nodes, material.node_tree.links
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Roughness"].default_value = 0.6
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.extension = "REPEAT"  # the tile [k, k+1) in u samples the image like [0, 1)
    tex.interpolation = "Linear"
    tex.location = (bsdf.location.x - 320, bsdf.location.y)
    links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    nodes.active = tex  # the image shown by texture paint and Workbench's texture colour
    return material


def _plain_material(name, color, created):
    """A Principled colour; color is (r, g, b) or (r, g, b, a) in [0, 1]: alpha below 1 (the
    core gives 0 for the lacrimal fluid and eye occlusion shells) makes it blended."""
    material = bpy.data.materials.new(name)
    created.append(material)
    r, g, b = (float(c) for c in color[:3])
    alpha = float(color[3]) if len(color) > 3 else 1.0
    material.diffuse_color = (r, g, b, alpha)  # Workbench / viewport colour
    _use_nodes(material)
    bsdf = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (r, g, b, 1.0)
    bsdf.inputs["Alpha"].default_value = alpha
    if alpha < 1.0:
        material.surface_render_method = "BLENDED"
        material.use_transparency_overlap = False
    return material


def _mesh(name, result, created):
    vertices = to_blender_axes(result.vertices)
    corners = np.asarray(result.face_corners, dtype=np.int32)
    sizes = np.asarray(result.face_sizes, dtype=np.int32)
    starts = np.zeros(len(sizes), dtype=np.int32)
    np.cumsum(sizes[:-1], out=starts[1:])

    mesh = bpy.data.meshes.new(name)
    created.append(mesh)
    mesh.vertices.add(len(vertices))
    mesh.vertices.foreach_set("co", vertices.ravel())
    mesh.loops.add(len(corners))
    mesh.loops.foreach_set("vertex_index", corners)
    mesh.polygons.add(len(sizes))
    mesh.polygons.foreach_set("loop_start", starts)
    mesh.polygons.foreach_set("material_index", np.asarray(result.face_material, dtype=np.int32))
    mesh.polygons.foreach_set("use_smooth", np.ones(len(sizes), dtype=bool))

    uv = np.asarray(result.uv, dtype=np.float32)[np.asarray(result.face_corner_uv)]
    layer = mesh.uv_layers.new(name=UV_MAP_NAME)
    layer.uv.foreach_set("vector", np.ascontiguousarray(uv).ravel())

    mesh.update(calc_edges=True)
    if mesh.validate(verbose=False, clean_customdata=False):
        raise ValueError("the reconstruction's faces are not a valid mesh (Blender had to "
                         "correct them)")
    return mesh


def _shape_keys(obj, result):
    """A "Basis" (the fitted identity, neutral) and one relative key per expression delta
    (metres), each set to the weight fitted to the photo."""
    names = list(result.expression_names)
    deltas = np.asarray(result.expression_deltas, dtype=np.float32)
    if deltas.shape != (len(names), len(result.vertices), 3):
        raise ValueError(f"expression_deltas must be ({len(names)}, {len(result.vertices)}, 3), "
                         f"got {deltas.shape}")
    basis = to_blender_axes(result.vertices)
    obj.shape_key_add(name=BASIS_NAME, from_mix=False)
    for name, delta, weight in zip(names, deltas, result.expression):
        key = obj.shape_key_add(name=str(name), from_mix=False)
        key.points.foreach_set("co", (basis + to_blender_axes(delta)).ravel())
        key.slider_min, key.slider_max = 0.0, 1.0
        # The expression fitted to the photo (Blender 5.0 starts new keys at 1.0).
        key.value = float(weight)
    obj.data.shape_keys.use_relative = True


def remove_blocks(created):
    """Remove the data-blocks in ``created``, newest first (objects before their meshes)."""
    collections = {bpy.types.Object: bpy.data.objects, bpy.types.Mesh: bpy.data.meshes,
                   bpy.types.Material: bpy.data.materials, bpy.types.Image: bpy.data.images}
    for block in reversed(created):
        for kind, collection in collections.items():
            if isinstance(block, kind):
                try:
                    collection.remove(block)
                except ReferenceError:  # already gone with its owner
                    pass
                break
    created.clear()


def build_head(result, collection=None, name=OBJECT_NAME):
    """Build the mesh object of a :class:`core.result.Reconstruction` and link it.

    result: vertices (N,3) metres in model axes, faces, UVs, per-material textures / colours,
    expression deltas (E,N,3) metres (see ``core/result.py``).  collection: where to link the
    object (default: the scene's active collection).

    Returns the new object "Likeness Head": metres, z up, facing -y, one material slot per
    model material (textured ones carry a packed image), UV map "UVMap", smooth shading,
    shape keys "Basis" + one per expression (valued as fitted: the head shows the photo's
    expression; all at 0 it is the neutral face), and custom properties with the fit's
    quality.
    On any exception nothing is left behind: every data-block made here is removed first.
    """
    created = []
    try:
        mesh = _mesh(name, result, created)
        for material_name in result.material_names:
            if material_name in result.textures:
                image = image_from_array(f"{name} {material_name}",
                                         result.textures[material_name], created)
                material = _textured_material(material_name, image, created)
            else:
                color = result.material_colors.get(material_name, (0.8, 0.8, 0.8, 1.0))
                material = _plain_material(material_name, color, created)
            mesh.materials.append(material)

        obj = bpy.data.objects.new(name, mesh)
        created.append(obj)
        _shape_keys(obj, result)
        obj["likeness_source"] = str(result.source)
        obj["likeness_frame"] = int(result.frame)
        obj["likeness_residual_px"] = float(result.residual_px)
        obj["likeness_mahalanobis"] = float(result.mahalanobis)

        if collection is None:
            collection = bpy.context.collection or bpy.context.scene.collection
        collection.objects.link(obj)
    except BaseException:
        remove_blocks(created)
        raise
    return obj


def visible_copy(obj, collection, created):
    """A copy of a built head without the faces of its invisible materials (alpha 0: the
    eyes' occlusion, tear and blend shells and the lash cards), linked to ``collection``, its
    object and mesh appended to ``created`` (remove them with :func:`remove_blocks`).  For
    formats that cannot carry a fully transparent material: FBX, which Blender's importer
    and game engines take as opaque, so the black occlusion shell covered the eyes.  Shape
    keys, UVs and the other materials are kept."""
    import bmesh
    mesh = obj.data.copy()
    created.append(mesh)
    copy = obj.copy()
    copy.data = mesh
    created.append(copy)
    hidden = {i for i, m in enumerate(mesh.materials)
              if m is not None and m.diffuse_color[3] == 0.0}
    bm = bmesh.new()
    try:
        bm.from_mesh(mesh)
        bmesh.ops.delete(bm, geom=[f for f in bm.faces if f.material_index in hidden],
                         context='FACES')
        bm.to_mesh(mesh)
    finally:
        bm.free()
    collection.objects.link(copy)
    return copy
