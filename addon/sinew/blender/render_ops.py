"""Render: start from a template scene (blend_templates/), pick its cameras, turn its key
light."""

import bpy

from ..errors import SinewError
from ..schema import TEMPLATE_QUALITIES
from . import muscle_object, templates
from .properties import template_items
from .reporting import reported
from .scene_queries import require_ct


class SINEW_OT_apply_template(bpy.types.Operator):
    """Start the render from a template: its cameras, lights (the key light lights the fibers),
    background and render settings, fitted to the CT, the muscles shown in their context"""

    bl_idname = "sinew.apply_template"
    bl_label = "Apply render template"
    bl_options = {"REGISTER", "UNDO"}

    template: bpy.props.EnumProperty(name="Template", items=template_items)
    quality: bpy.props.EnumProperty(name="Quality", default="preview", items=[
        (q, q.capitalize(), f"The template's {q} render settings (size, samples)") for q in TEMPLATE_QUALITIES])
    frames: bpy.props.IntProperty(name="Frames", default=0, min=0, max=100000,
                                  description="Frames to render (a turntable turns once over them); 0: the template's")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    @reported("cannot apply the template")
    def execute(self, context):
        if self.template == "NONE":
            raise SinewError("the build made no render templates: is Blender installed where Sinew was built?")
        ct = require_ct(context)
        applied = templates.apply_template(context, templates.template_path(self.template), [ct], self.quality,
                                           self.frames or None)
        context.scene.sinew.render_template = self.template
        cameras = ", ".join(applied["cameras"])
        frames = context.scene.frame_end
        what = f"Render > Render Animation renders its {frames} frames" if frames > 1 else "F12 renders"
        self.report({"INFO"}, f"Sinew: {self.template} applied (cameras {cameras}); {what}")
        return {"FINISHED"}


class SINEW_OT_template_camera(bpy.types.Operator):
    """Render through this camera of the template (and look through it)"""

    bl_idname = "sinew.template_camera"
    bl_label = "Use template camera"
    bl_options = {"REGISTER", "UNDO"}

    role: bpy.props.StringProperty(name="Camera")

    @reported("cannot use the camera")
    def execute(self, context):
        cam = next((o for o in context.scene.objects if o.get("sinew_camera") == self.role), None)
        if cam is None:
            raise SinewError(f"the scene has no template camera {self.role!r}: apply a template first")
        context.scene.camera = cam
        if context.area and context.area.type == "VIEW_3D":
            context.area.spaces.active.region_3d.view_perspective = "CAMERA"
        return {"FINISHED"}


class SINEW_OT_select_key_light(bpy.types.Operator):
    """Select the key light, whose direction lights the muscle fibers (turn it with R)"""

    bl_idname = "sinew.select_key_light"
    bl_label = "Select key light"
    bl_options = {"REGISTER", "UNDO"}

    @reported("cannot select the key light")
    def execute(self, context):
        light = muscle_object.key_light(context.scene)
        for obj in context.selected_objects:
            obj.select_set(False)
        light.hide_set(False)
        light.select_set(True)
        context.view_layer.objects.active = light
        return {"FINISHED"}


CLASSES = (SINEW_OT_apply_template, SINEW_OT_template_camera, SINEW_OT_select_key_light)
