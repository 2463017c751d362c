"""The add-on enables and disables cleanly, twice in a row, as Blender loads extensions."""

import bpy

from addon_helpers import PACKAGE


def _registered():
    return {
        "operator": hasattr(bpy.types, "LIKENESS_OT_reconstruct"),
        "panel": hasattr(bpy.types, "VIEW3D_PT_likeness"),
        "settings": hasattr(bpy.types.Scene, "likeness"),
        "preferences": PACKAGE in bpy.context.preferences.addons,
    }


def test_enable_disable_twice(extension_repo, likeness):
    assert all(_registered().values()), _registered()
    for _ in range(2):
        extension_repo.disable(PACKAGE, default_set=True, handle_error=_raise)
        assert not any(_registered().values()), _registered()
        assert extension_repo.enable(PACKAGE, default_set=True, handle_error=_raise)
        assert all(_registered().values()), _registered()
    assert bpy.ops.likeness.reconstruct.idname() == "LIKENESS_OT_reconstruct"


def test_register_unregister_functions_are_symmetric(likeness):
    # The package's own functions, called twice, as a developer reloading scripts would.
    for _ in range(2):
        likeness.unregister()
        assert not any(v for k, v in _registered().items() if k != "preferences")
        likeness.register()
        assert all(_registered().values())


def test_preferences_hold_the_model_path(likeness):
    prefs = bpy.context.preferences.addons[PACKAGE].preferences
    assert prefs.bl_rna.properties["model_path"].subtype == "FILE_PATH"


def _raise(exc):
    raise exc
