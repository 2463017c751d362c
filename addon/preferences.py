"""Add-on preferences: where the face model lives (passed to ``core.load_model(path)``)."""

import bpy

__all__ = ["LikenessPreferences", "get", "model_path", "ADDON_PACKAGE"]

#: The package Blender enabled (e.g. ``bl_ext.user_default.likeness``): the parent of ``addon``.
ADDON_PACKAGE = __package__.rpartition(".")[0]


class LikenessPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_PACKAGE

    model_path: bpy.props.StringProperty(
        name="Face Model",
        description=("The ict_face_light.npz of the ICT Face Model Light (the LIKENESS_MODEL "
                     "environment variable, when set, comes first); empty: the copy beside "
                     "the add-on"),
        subtype="FILE_PATH",
    )

    def draw(self, context):
        self.layout.prop(self, "model_path")


def get(context):
    """This add-on's preferences, or None when its package was registered without enabling it."""
    addon = context.preferences.addons.get(ADDON_PACKAGE)
    return addon.preferences if addon is not None else None


def model_path(context):
    """The preference's model file as an absolute path, or None (then the core's default);
    passed to ``core.load_model(preference=...)``, which puts LIKENESS_MODEL before it."""
    prefs = get(context)
    path = prefs.model_path if prefs is not None else ""
    return bpy.path.abspath(path) if path else None


classes = (LikenessPreferences,)
register, unregister = bpy.utils.register_classes_factory(classes)
