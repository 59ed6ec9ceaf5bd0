"""Blender side of Sinew: properties, operators, panels. Loaded only inside Blender."""

from . import classify_ops, ct_object, marks, modeling_ops, operators, panels, properties, regions

MODULES = (properties, regions, ct_object, operators, marks, classify_ops, modeling_ops, panels)


def register():
    for m in MODULES:
        m.register()


def unregister():
    for m in reversed(MODULES):
        m.unregister()
