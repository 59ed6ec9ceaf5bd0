"""Blender side of Sinew: properties, operators, panels. Loaded only inside Blender."""

from . import ct_object, operators, panels, properties

MODULES = (properties, ct_object, operators, panels)


def register():
    for m in MODULES:
        m.register()


def unregister():
    for m in reversed(MODULES):
        m.unregister()
