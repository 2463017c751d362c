"""The Blender side of Likeness: everything that imports bpy lives in this package.

Registration is symmetric and declarative (STYLE.md, habit 13): each module has a
``register_classes_factory`` pair; they are registered in the order below and unregistered
in reverse.
"""

from . import operators, panels, preferences, properties

__all__ = ["register", "unregister"]

_modules = (preferences, properties, operators, panels)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
