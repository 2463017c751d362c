"""Landmark markers: the automatic points of a photo as empties an artist can move.

``build_markers`` puts the photo into the scene as a reference image (an image empty,
"Likeness Landmarks", standing in the XZ plane so the front view, numpad 1, looks at it) and
one small sphere empty per inner point of the face (``core.landmarks.descent.POINTS``: the seven named
points, larger, and the 44 other inner points of the iBUG annotation), parented to it.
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
"""

from pathlib import Path

import numpy as np

import bpy

from ..core.landmarks.descent import POINTS
from ..core.errors import InvalidInput
from ..core.landmarks.points import NAMES

__all__ = ["build_markers", "find_rig", "read_markers", "remove_rig", "RIG_NAME"]

RIG_NAME = "Likeness Landmarks"
#: The photo's larger side in the scene (metres), and where it stands: beside the head
#: (which is built at the origin, facing -y), on the viewer's right in the front view.
PHOTO_SIZE = 0.3
PHOTO_LOCATION = (0.35, 0.0, 0.0)
#: Marker radius as a share of the distance between the outer eye corners.
NAMED_RADIUS, OTHER_RADIUS = 0.05, 0.025
#: Custom properties: on the image empty the photo's path and size, on a marker its index
#: into core.landmarks.descent.POINTS.
SOURCE_KEY, SIZE_KEY, POINT_KEY = "likeness_markers_photo", "likeness_image_size", "likeness_point"
#: On the image empty of a video's markers: the frame they were set on.
FRAME_KEY = "likeness_frame"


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


def build_markers(photo, pixels, inner, collection, frame=None):
    """The image empty of ``photo`` with one marker per inner point (``inner`` (51, 2) px,
    ``core.landmarks.descent.POINTS`` order) found in its ``pixels`` (H, W, 3) uint8, linked to
    ``collection``.  A photo's image is its file; a video's ``frame`` is packed into the
    .blend.  On any error every data-block made here is removed first."""
    from .scene import image_from_array, remove_blocks
    inner = np.asarray(inner, np.float64)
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
        if frame is not None:
            rig[FRAME_KEY] = int(frame)
        collection.objects.link(rig)

        local = _pixels_to_local(rig, inner)
        eyes = np.linalg.norm(local[3] - local[0])
        for k, (x, y) in enumerate(local):
            named = k < len(NAMES)
            label = NAMES[k] if named else f"point {POINTS[k]}"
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
    except BaseException:
        remove_blocks(created)
        raise
    return rig


def read_markers(rig):
    """Where the rig's markers are now: (51, 2) photo px in ``core.landmarks.descent.POINTS`` order.
    Raises InvalidInput naming the markers that were deleted."""
    inverse = rig.matrix_world.inverted()
    local = np.full((len(POINTS), 2), np.nan)
    for child in rig.children:
        k = child.get(POINT_KEY)
        if isinstance(k, int) and 0 <= k < len(POINTS):
            p = inverse @ child.matrix_world.translation
            local[k] = (p.x, p.y)
    missing = np.flatnonzero(np.isnan(local[:, 0]))
    if len(missing):
        names = [NAMES[k] if k < len(NAMES) else f"point {POINTS[k]}" for k in missing[:5]]
        raise InvalidInput(f"{len(missing)} of the landmark markers of {rig.name!r} are gone "
                           f"({', '.join(names)}{', ...' if len(missing) > 5 else ''}): run "
                           "Find Landmarks again, or Remove Landmarks to find the points "
                           "automatically.")
    return _local_to_pixels(rig, local)


def remove_rig(rig):
    """Delete a set of markers: the image empty, its markers, and its photo's image when
    nothing else uses it."""
    image = rig.data
    for child in list(rig.children):
        bpy.data.objects.remove(child)
    bpy.data.objects.remove(rig)
    if image is not None and image.users == 0:
        bpy.data.images.remove(image)
