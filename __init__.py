# Blender loads the extension from here; everything lives in addon/ and core/.
# Imported lazily so that importing this package (e.g. by test collection) needs no bpy.


def register():
    from .addon import register as _register
    _register()


def unregister():
    from .addon import unregister as _unregister
    _unregister()
