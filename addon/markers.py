"""Landmark markers: the automatic points of a photo as empties an artist can move.

``build_markers`` puts the photo into the scene as a reference image (an image empty,
"Likeness Landmarks", standing in the XZ plane so the front view, numpad 1, looks at it) and
one small sphere empty per point of the face (``core.landmarks.points.MARKED``: the seven named
points, larger, the 44 other inner points of the iBUG annotation, and the 17 of the face's
outline, the jaw line, where the points have one), parented to it.
``read_markers`` turns where the markers are now back into photo pixels; the reconstruct
operator fits those instead of finding the points again.  The markers' depth is locked, so
moving them (G) keeps them on the photo in any view.

Pixels to the image's own axes (Blender's empty-image drawing, ``ima_ofs`` and
``empty_display_size``): the larger side of the photo spans the display size S, the other
is scaled by the aspect a = (w, h) / max(w, h), and the offset (default -0.5, -0.5, centred)
is in units of the image's size, so pixel (u, v) (x right, y down, integer pixel centres,
as in the core) sits at

    x = S a_x (ofs_x + (u + 0.5) / w),   y = S a_y (ofs_y + 1 - (v + 0.5) / h).

Markers are read through the image object's current matrix, size and offset, so moving,
turning or scaling the whole set keeps the points where they are on the photo.

Beside the markers, on the same photo plane (a child of the image empty, not selectable, not
rendered), ``build_markers`` draws what the corner stages considered (``core.landmarks.locating``):
one mesh, "Likeness Candidates", of small squares in four layers (:func:`candidate_layers`,
bottom to top: blobs, regression, configurations, nose),
each with its own material (its colour in Solid view) and a "Score" colour attribute (the
colours below, shown in Material Preview, Rendered, or Solid with Color ▸ Attribute):

- "blobs": the pixels of each corner's SVM blob (Sec. 2.3), coloured by SVM score (dark
  blue to yellow, per corner from its blob's lowest score to its best);
- "regression": every window regressor's estimate of each corner (Sec. 2.2), one hue per
  corner, and the voted position of each as a larger ring of that hue;
- "configurations": the corners of the best configurations drawn (Eq. 1), coloured by their
  plausibility C(H) (best yellow), the chosen one as rings;
- "nose": the nose-tip candidates (the paper's Figure 3, left) coloured by the model's score
  (``NoseChoice`` when the preset scores them with the morphable model, else the conditional
  Gaussian's Mahalanobis distance given the corners; best yellow), the tip used as a ring.
"""

from pathlib import Path

import numpy as np

import bpy

from ..core.errors import InvalidInput
from ..core.landmarks.points import MARKED, NAMES, POINTS

__all__ = ["build_markers", "find_rig", "read_markers", "remove_rig", "candidates_of",
           "candidate_layers", "RIG_NAME", "CANDIDATES_NAME"]

RIG_NAME = "Likeness Landmarks"
CANDIDATES_NAME = "Likeness Candidates"
#: The photo's larger side in the scene (metres), and where it stands: beside the head
#: (which is built at the origin, facing -y), on the viewer's right in the front view.
PHOTO_SIZE = 0.3
PHOTO_LOCATION = (0.35, 0.0, 0.0)
#: Marker radius as a share of the distance between the outer eye corners.
NAMED_RADIUS, OTHER_RADIUS = 0.05, 0.025
#: Custom properties: on the image empty the photo's path and size, on a marker its index
#: into core.landmarks.points.MARKED.
SOURCE_KEY, SIZE_KEY, POINT_KEY = "likeness_markers_photo", "likeness_image_size", "likeness_point"
#: On the image empty: how many markers it was given (68 with the outline, 51 without; a rig
#: saved before the outline had markers has none and 51).
COUNT_KEY = "likeness_point_count"
#: On the image empty of a video's markers: the frame they were set on.
FRAME_KEY = "likeness_frame"
#: On the image empty of a photo decoded reduced (``core.io.images.decode_scale``, beyond
#: MAX_PIXELS): photo px per decoded px.  The rig is drawn in the decoded image's px;
#: ``read_markers`` answers in the photo's own, as a landmarks file is read.
SCALE_KEY = "likeness_decode_scale"
#: On the candidates object: what coloured the nose candidates ("morphable model: <measure>"
#: or "nose model: Mahalanobis distance").
CANDIDATES_KEY = "likeness_candidates"
#: The candidates' layers, bottom to top, with their Solid-view colour (RGBA).
LAYERS = (("blobs", (0.2, 0.75, 0.9, 1.0)), ("regression", (0.95, 0.55, 0.15, 1.0)),
          ("configurations", (0.95, 0.3, 0.75, 1.0)), ("nose", (0.45, 0.95, 0.35, 1.0)))
#: Half sides of the squares and rings (crop px: 200 across the face), the rings' widths
#: (crop px), and the layers' spacing in front of the photo (metres, along its normal).
HALF_ESTIMATE, HALF_PIXEL, HALF_NOSE = 0.35, 0.5, 1.2
HALF_CONFIGURATION, CONFIGURATION_WIDTH = 1.0, 0.35
HALF_RING, HALF_VOTE, RING_WIDTH = 3.0, 4.2, 0.8
LAYER_STEP = 1e-4
#: One hue per corner of core.landmarks.points.NAMES[:6] (none on the score ramp).
CORNER_HUES = ((1.0, 0.2, 0.2), (1.0, 0.5, 0.0), (1.0, 0.3, 0.8), (0.6, 1.0, 0.3),
               (1.0, 0.6, 0.6), (0.85, 0.4, 1.0))


def _same_photo(a, b):
    try:
        return Path(a).resolve() == Path(b).resolve()
    except (OSError, RuntimeError, ValueError):
        return False


def find_rig(scene, photo, frame=None):
    """The image empty of the markers made for ``photo`` (for a video: on its ``frame``) in
    ``scene``, or None."""
    for obj in scene.objects:
        if (SOURCE_KEY in obj and _same_photo(obj[SOURCE_KEY], photo)
                and obj.get(FRAME_KEY, -1) == (-1 if frame is None else frame)):
            return obj
    return None


def _image_axes(rig):
    """(S a_x, S a_y), (ofs_x, ofs_y), (w, h) of the rig's photo."""
    w, h = (int(v) for v in rig[SIZE_KEY])
    side = max(w, h)
    size = rig.empty_display_size
    return np.array([size * w / side, size * h / side]), np.array(rig.empty_image_offset), (w, h)


def _pixels_to_local(rig, pixels):
    scale, offset, (w, h) = _image_axes(rig)
    u, v = np.asarray(pixels, np.float64).T
    return np.stack([scale[0] * (offset[0] + (u + 0.5) / w),
                     scale[1] * (offset[1] + 1.0 - (v + 0.5) / h)], axis=1)


def _local_to_pixels(rig, local):
    scale, offset, (w, h) = _image_axes(rig)
    x, y = np.asarray(local, np.float64).T
    return np.stack([(x / scale[0] - offset[0]) * w - 0.5,
                     (1.0 - (y / scale[1] - offset[1])) * h - 0.5], axis=1)


def build_markers(photo, pixels, points, collection, frame=None, candidates=None, scale=1):
    """The image empty of ``photo`` with one marker per point (``points`` (68, 2) px in
    ``core.landmarks.points.MARKED`` order, or the inner (51, 2) alone, as
    ``core.pipeline.find_points`` gives them) found in its ``pixels`` (H, W, 3) uint8, linked to
    ``collection``.  A photo's image is its file; a video's ``frame`` is packed into the
    .blend.  ``candidates``: (FaceCrop, CornerResult) of the locating pass that found the
    points (``core.landmarks.locating.locate_in_image``): drawn as "Likeness Candidates"
    (:func:`build_candidates`).  ``scale``: photo px per px of ``pixels`` (a big photo
    decoded reduced; ``points`` and the candidates are in the decoded px).  On any error every
    data-block made here is removed first."""
    from .scene import image_from_array, remove_blocks
    points = np.asarray(points, np.float64)
    if points.shape not in ((len(POINTS), 2), (len(MARKED), 2)):
        raise InvalidInput(f"Markers are made for {len(POINTS)} or {len(MARKED)} points; got "
                           f"an array of shape {points.shape}.")
    image_size = (pixels.shape[1], pixels.shape[0])
    created = []
    try:
        if frame is None:
            image = bpy.data.images.load(str(photo), check_existing=False)
            created.append(image)
        else:
            image = image_from_array(f"{Path(photo).name} frame {frame}", pixels, created)
        rig = bpy.data.objects.new(RIG_NAME, None)
        created.append(rig)
        rig.empty_display_type = 'IMAGE'
        rig.data = image
        rig.empty_display_size = PHOTO_SIZE
        rig.empty_image_offset = (-0.5, -0.5)
        rig.empty_image_depth = 'BACK'          # behind the markers, whatever the view
        rig.location = PHOTO_LOCATION
        rig.rotation_euler = (np.pi / 2, 0.0, 0.0)  # image x -> world x, image y -> world z
        rig[SOURCE_KEY] = str(photo)
        rig[SIZE_KEY] = [int(image_size[0]), int(image_size[1])]
        rig[COUNT_KEY] = len(points)
        if frame is not None:
            rig[FRAME_KEY] = int(frame)
        if scale != 1:
            rig[SCALE_KEY] = int(scale)
        collection.objects.link(rig)

        local = _pixels_to_local(rig, points)
        eyes = np.linalg.norm(local[3] - local[0])
        for k, (x, y) in enumerate(local):
            named = k < len(NAMES)
            label = _label(k)
            marker = bpy.data.objects.new(f"Likeness {label}", None)
            created.append(marker)
            marker.empty_display_type = 'SPHERE'
            marker.empty_display_size = eyes * (NAMED_RADIUS if named else OTHER_RADIUS)
            marker.parent = rig                  # identity parent inverse: location is in
            marker.location = (x, y, 0.0)        # the image's own axes
            marker.lock_location[2] = True       # stays on the photo's plane
            marker.show_in_front = True
            marker.show_name = named              # the seven named points say which they are
            marker[POINT_KEY] = k
            collection.objects.link(marker)
        if candidates is not None:
            build_candidates(rig, *candidates, collection, created)
    except BaseException:
        remove_blocks(created)
        raise
    return rig


def _label(k):
    """A marker's name: its named point's, else "point i" with i its iBUG 68-point index."""
    return NAMES[k] if k < len(NAMES) else f"point {MARKED[k]}"


def read_markers(rig):
    """Where the rig's markers are now: (68, 2) photo px in ``core.landmarks.points.MARKED``
    order, or (51, 2) for a rig of the inner points alone (``COUNT_KEY``) (the photo's own px also where it was decoded reduced: ``SCALE_KEY``).  Raises
    InvalidInput naming the markers that were deleted."""
    inverse = rig.matrix_world.inverted()
    count = int(rig.get(COUNT_KEY, len(POINTS)))
    local = np.full((count, 2), np.nan)
    for child in rig.children:
        k = child.get(POINT_KEY)
        if isinstance(k, int) and 0 <= k < count:
            p = inverse @ child.matrix_world.translation
            local[k] = (p.x, p.y)
    missing = np.flatnonzero(np.isnan(local[:, 0]))
    if len(missing):
        names = [_label(k) for k in missing[:5]]
        raise InvalidInput(f"{len(missing)} of the landmark markers of {rig.name!r} are gone "
                           f"({', '.join(names)}{', ...' if len(missing) > 5 else ''}): run "
                           "Find Landmarks again, or Remove Landmarks to find the points "
                           "automatically.")
    scale = int(rig.get(SCALE_KEY, 1))
    return scale * _local_to_pixels(rig, local) + (scale - 1) / 2


def remove_rig(rig):
    """Delete a set of markers: the image empty, its markers, its candidates (their mesh
    and materials), and its photo's image when nothing else uses it."""
    image = rig.data
    for child in list(rig.children):
        _remove_object(child)
    bpy.data.objects.remove(rig)
    if image is not None and image.users == 0:
        bpy.data.images.remove(image)


def _remove_object(obj):
    """Delete an object, and its mesh and the mesh's materials when nothing else uses them."""
    mesh = obj.data if isinstance(obj.data, bpy.types.Mesh) else None
    materials = [m for m in mesh.materials if m is not None] if mesh is not None else []
    bpy.data.objects.remove(obj)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)
    for material in materials:
        if material.users == 0:
            bpy.data.materials.remove(material)


# ---------------------------------------------------------------------------------------
# The candidates: what the corner stages considered, drawn on the photo.

def candidates_of(rig):
    """The "Likeness Candidates" object of a set of markers, or None."""
    return next((c for c in rig.children if CANDIDATES_KEY in c), None)


def _ramp(t):
    """(n,) values 0..1 -> (n, 3) RGB from dark blue (0) through teal to yellow (1)."""
    stops = np.array([[0.15, 0.05, 0.45], [0.1, 0.55, 0.6], [1.0, 0.9, 0.1]])
    t = np.clip(np.nan_to_num(np.asarray(t, np.float64)), 0.0, 1.0) * (len(stops) - 1)
    k = np.minimum(t.astype(int), len(stops) - 2)
    f = (t - k)[:, None]
    return stops[k] * (1 - f) + stops[k + 1] * f


def _unit(values, higher_is_better=True):
    """Values scaled to 0..1 over their range (1 the best; all 1 when they are equal)."""
    v = np.asarray(values, np.float64)
    finite = np.isfinite(v)
    if not finite.any():
        return np.ones(len(v))
    lo, hi = v[finite].min(), v[finite].max()
    t = (v - lo) / (hi - lo) if hi > lo else np.ones(len(v))
    t = np.where(finite, t, 0.0 if higher_is_better else 1.0)
    return t if higher_is_better else 1.0 - t


def _nose_scores(nose):
    """The nose candidates' (n,) scores (higher is better) and what gave them."""
    choice = nose.choice
    if choice is not None and choice.measure != "descent":
        score = np.asarray(choice.scores(), np.float64)[:len(nose.candidates)]
        return _unit(score, higher_is_better=False), f"morphable model: {choice.measure}"
    d = nose.candidates - nose.mean
    distance = np.einsum("ni,ij,nj->n", d, np.linalg.inv(nose.cov), d)
    return _unit(distance, higher_is_better=False), "nose model: Mahalanobis distance"


def candidate_layers(crop, corners):
    """What the corner stages of one locating pass considered, for display.

    crop: the FaceCrop the pass ran in; corners: its CornerResult (crop px, 200 across the
    face).  Returns ([(layer name, squares), ...] in ``LAYERS`` order, the nose score's
    source), squares being a list of (centres (n, 2) original px, half sides (n,) original
    px, colours (n, 3) 0..1, ring: None for filled squares, else the ring's width, original
    px).  Layers the preset did not run (refinement and configuration for
    stages="regression") are empty.
    """
    px = 1.0 / crop.zoom                      # original px per crop px
    ring = RING_WIDTH * px
    reg = corners.regression
    hues = np.asarray(CORNER_HUES)
    n_windows = reg.predictions.shape[0]
    estimates = [(crop.to_original(reg.predictions.reshape(-1, 2)),
                  np.full(n_windows * 6, HALF_ESTIMATE * px), np.tile(hues, (n_windows, 1)),
                  None),
                 (crop.to_original(reg.positions), np.full(6, HALF_VOTE * px), hues, ring)]
    blobs, configurations = [], []
    if corners.refinement is not None:
        for c in range(6):
            points, score = corners.refinement.blob_points(c)
            if len(points):
                t = _unit(score)
                blobs.append((crop.to_original(points), np.full(len(points), HALF_PIXEL * px),
                              _ramp(t), None))
    if corners.configuration is not None:
        conf = corners.configuration
        k = len(conf.candidates)
        t = np.repeat(_unit(conf.candidate_scores), 6)
        configurations = [(crop.to_original(conf.candidates.reshape(-1, 2)),
                           np.full(6 * k, HALF_CONFIGURATION * px), _ramp(t),
                           CONFIGURATION_WIDTH * px),
                          (crop.to_original(conf.positions), np.full(6, HALF_RING * px),
                           _ramp(np.ones(6)), ring)]
    t, source = _nose_scores(corners.nose)
    nose = [(crop.to_original(corners.nose.candidates), np.full(len(t), HALF_NOSE * px),
             _ramp(t), None),
            (crop.to_original(corners.points[6:7]), np.full(1, HALF_RING * px),
             np.ones((1, 3)), ring)]
    layers = dict(blobs=blobs, regression=estimates, configurations=configurations, nose=nose)
    return [(name, layers[name]) for name, _ in LAYERS], source


def _quads(centre, half, ring):
    """(4m, 2) corners px and m: one filled square per centre (``ring`` None), or a ring of
    four bars (top, bottom, left, right) ``ring`` px wide."""
    c = np.asarray(centre, np.float64)[:, None, :]
    h = np.asarray(half, np.float64)[:, None, None]
    if ring is None:
        square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float64)
        return (c + h * square).reshape(-1, 2), len(centre)
    w = np.minimum(ring / h[:, 0, 0], 1.0)              # (n,) bar width in half sides
    one = np.ones(len(centre))
    rects = [(-one, -one, one, -1 + w), (-one, 1 - w, one, one),          # (x0, y0, x1, y1)
             (-one, -1 + w, -1 + w, 1 - w), (1 - w, -1 + w, one, 1 - w)]
    bars = np.stack([np.stack([np.stack([x0, y0], -1), np.stack([x1, y0], -1),
                               np.stack([x1, y1], -1), np.stack([x0, y1], -1)], 1)
                     for x0, y0, x1, y1 in rects], 1)                     # (n, 4, 4, 2)
    return (c[:, None] + h[:, None] * bars).reshape(-1, 2), 4 * len(centre)


def build_candidates(rig, crop, corners, collection, created):
    """The "Likeness Candidates" mesh of one locating pass (:func:`candidate_layers`) as a
    child of ``rig``, on its photo plane; every new data-block is appended to ``created``."""
    layers, source = candidate_layers(crop, corners)
    vertices, colours, material_index = [], [], []
    for k, (name, squares) in enumerate(layers):
        for centre, half, colour, ring in squares:
            corners_px, m = _quads(centre, half, ring)
            local = _pixels_to_local(rig, corners_px)
            vertices.append(np.column_stack([local, np.full(len(local), (k + 1) * LAYER_STEP)]))
            per_quad = np.repeat(colour, 1 if ring is None else 4, axis=0)
            colours.append(np.repeat(per_quad, 4, axis=0))
            material_index.append(np.full(m, k))
    co = np.concatenate(vertices)
    n = len(co) // 4
    mesh = bpy.data.meshes.new(CANDIDATES_NAME)
    created.append(mesh)
    mesh.vertices.add(len(co))
    mesh.vertices.foreach_set("co", co.astype(np.float32).ravel())
    mesh.loops.add(len(co))
    mesh.loops.foreach_set("vertex_index", np.arange(len(co), dtype=np.int32))
    mesh.polygons.add(n)
    mesh.polygons.foreach_set("loop_start", np.arange(0, len(co), 4, dtype=np.int32))
    mesh.polygons.foreach_set("material_index",
                              np.concatenate(material_index).astype(np.int32))
    mesh.update()
    score = mesh.color_attributes.new("Score", 'FLOAT_COLOR', 'POINT')
    rgba = np.ones((len(co), 4), np.float32)
    rgba[:, :3] = np.concatenate(colours)
    score.data.foreach_set("color", rgba.ravel())
    mesh.color_attributes.active_color = score
    for name, solid in LAYERS:
        mesh.materials.append(_candidates_material(f"{CANDIDATES_NAME} {name}", solid, created))
    obj = bpy.data.objects.new(CANDIDATES_NAME, mesh)
    created.append(obj)
    obj.parent = rig                      # identity parent inverse: the image's own axes
    obj[CANDIDATES_KEY] = source
    obj.hide_select = True                # clicks go to the markers above it
    obj.hide_render = True                # a guide, like the reference photo
    collection.objects.link(obj)
    return obj


def _candidates_material(name, solid, created):
    """Emits the "Score" colour attribute; ``solid`` (RGBA) is its colour in Solid view."""
    material = bpy.data.materials.new(name)
    created.append(material)
    material.diffuse_color = solid
    if bpy.app.version < (5, 0, 0):       # node trees are always on from 5.0
        material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    attribute = nodes.new("ShaderNodeVertexColor")
    attribute.layer_name = "Score"
    emission = nodes.new("ShaderNodeEmission")
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(attribute.outputs["Color"], emission.inputs["Color"])
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    attribute.location, emission.location = (-400, 0), (-180, 0)
    return material
