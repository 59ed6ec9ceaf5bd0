"""The sidebar tab "Sinew" in the 3D View."""

import bpy

from . import materials


def active_ct(context):
    obj = context.active_object
    return obj if obj is not None and obj.type == "VOLUME" and obj.sinew_ct.is_ct else None


class SINEW_PT_volume(bpy.types.Panel):
    bl_idname = "SINEW_PT_volume"
    bl_label = "CT Volume"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Sinew"

    def draw(self, context):
        layout = self.layout
        layout.operator("sinew.import_ct", icon="IMPORT")
        obj = active_ct(context)
        if obj is None:
            layout.label(text="Select a CT volume, or import one")
            return
        s = obj.sinew_ct
        col = layout.column(align=True)
        col.label(text=f"{obj.name}", icon="VOLUME_DATA")
        col.label(text="Dimensions: {} x {} x {}".format(*s.dims))
        col.label(text="Spacing: {:.3g} x {:.3g} x {:.3g} mm".format(*s.spacing))
        col.label(text="Values: {:.0f} .. {:.0f} {}".format(*s.value_range, s.units))
        layout.prop(s, "preset")
        mat = obj.active_material
        ramp = materials.ramp_node(mat)
        if ramp is None:
            return
        window = mat.node_tree.nodes[materials.WINDOW]
        row = layout.row(align=True)
        row.prop(window.inputs["From Min"], "default_value", text="Window low")
        row.prop(window.inputs["From Max"], "default_value", text="high")
        layout.template_color_ramp(ramp, "color_ramp", expand=True)


CLASSES = (SINEW_PT_volume,)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
