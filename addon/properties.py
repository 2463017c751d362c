"""Per-scene settings of a reconstruction (``scene.likeness``): the inputs the panel edits."""

import bpy

from ..core.detection.video import is_video
from ..core.presets import load_preset, preset_names

__all__ = ["LikenessSettings", "abspath", "chosen_frame", "is_video"]


def _preset_items():
    """(identifier, label, description) of each ``presets/*.json``, read once at import."""
    return [(name, name.title(), load_preset(name)[1]) for name in preset_names()]


_PRESETS = _preset_items()


class LikenessSettings(bpy.types.PropertyGroup):
    image_path: bpy.props.StringProperty(
        name="Photo",
        description="The photograph of a face to reconstruct (jpg, png, ...)",
        subtype="FILE_PATH",
    )
    landmarks_path: bpy.props.StringProperty(
        name="Landmarks",
        description=("Optional POINTS.json (or iBUG .pts) with the named facial points in "
                     "pixels of the photo; empty: detect them automatically"),
        subtype="FILE_PATH",
    )
    face: bpy.props.IntProperty(
        name="Face",
        description=("Which face: in a photo by confidence (0 the most confident, 1 the next, "
                     "...: another person of a group photo; Find Landmarks shows which); in a "
                     "clip, which person followed through it (0 the clip's subject, seen "
                     "largest and longest; 1 the next, ...)"),
        default=0, min=0,
    )
    video_frame: bpy.props.IntProperty(
        name="Video Frame",
        description=("For a video: the frame to reconstruct (0 is the first); -1: the most "
                     "confident, most frontal face of the clip, found automatically"),
        default=-1, min=-1,
    )
    preset: bpy.props.EnumProperty(
        name="Preset",
        description="Named settings of the reconstruction (presets/*.json)",
        items=_PRESETS,
        **({"default": "balanced"} if any(p[0] == "balanced" for p in _PRESETS) else {}),
    )
    fit_expression: bpy.props.BoolProperty(
        name="Fit Expression",
        description=("Fit the photo's expression (a smile, an open jaw) with the face: the "
                     "shape keys show it, all keys at 0 give the neutral head; off: the face "
                     "alone takes the expression into its shape"),
        default=True,
    )
    correct_lighting: bpy.props.BoolProperty(
        name="Correct Lighting",
        description=("Divide the photo's light and shadow (estimated on the face) out of the "
                     "texture, so the head can be lit in Blender; off: the photo's colours as "
                     "they are"),
        default=True,
    )


def chosen_frame(settings):
    """The panel's video frame for the core: None for a photo or for automatic (-1)."""
    return (settings.video_frame if is_video(settings.image_path) and settings.video_frame >= 0
            else None)


def abspath(path):
    """A path property as an absolute path ('//' is relative to the .blend), or None if empty."""
    return bpy.path.abspath(path) if path else None


def _register_pointer():
    bpy.types.Scene.likeness = bpy.props.PointerProperty(type=LikenessSettings)


def _unregister_pointer():
    del bpy.types.Scene.likeness


classes = (LikenessSettings,)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    _register_pointer()


def unregister():
    _unregister_pointer()
    _unregister_classes()
