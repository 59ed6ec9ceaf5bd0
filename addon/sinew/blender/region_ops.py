"""Add and remove regions of the scene's region list."""

import bpy

from . import label_object, regions


class SINEW_OT_region_add(bpy.types.Operator):
    """Add a region to the list"""

    bl_idname = "sinew.region_add"
    bl_label = "Add region"
    bl_options = {"REGISTER", "UNDO"}

    name: bpy.props.StringProperty(name="Name", default="region")
    color: bpy.props.FloatVectorProperty(name="Colour", subtype="COLOR", size=3, min=0, max=1,
                                         default=(0.5, 0.5, 0.5))

    def execute(self, context):
        regions.add_region(context.scene, self.name, self.color)
        context.scene.sinew.active_region_index = len(context.scene.sinew.regions) - 1
        return {"FINISHED"}


class SINEW_OT_region_remove(bpy.types.Operator):
    """Remove the active region and its marks"""

    bl_idname = "sinew.region_remove"
    bl_label = "Remove region"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        s = context.scene.sinew
        idx = s.active_region_index
        if not 0 <= idx < len(s.regions):
            return {"CANCELLED"}
        rid = s.regions[idx].region_id
        for i in reversed(range(len(s.marks))):
            if s.marks[i].region_id == rid:
                s.marks.remove(i)
        s.regions.remove(idx)
        s.active_region_index = min(idx, len(s.regions) - 1)
        s.active_mark_index = len(s.marks) - 1
        label_object.update_label_colours(context.scene)
        return {"FINISHED"}


CLASSES = (SINEW_OT_region_add, SINEW_OT_region_remove)
