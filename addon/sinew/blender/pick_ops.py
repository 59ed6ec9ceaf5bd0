"""Pick in volume: the 3D cursor where the CT is opaque under the mouse. Blender's own
cursor placement (Shift+right click) finds no surface on a volume and puts the cursor at
depth 0, outside the CT."""

import bpy
from bpy_extras import view3d_utils
from mathutils import Vector

from ..errors import REPORTED, SinewError
from . import marks
from .ct_object import world_to_mm
from .reporting import report_error, reported
from .scene_queries import find_ct, require_ct
from .view3d import show_feedback, viewport_under_mouse


class SINEW_OT_pick_in_volume(bpy.types.Operator):
    """Put the 3D cursor where the CT is opaque under the mouse (under its transfer function): click in the 3D view; Esc or right click cancels"""

    bl_idname = "sinew.pick_in_volume"
    bl_label = "Pick in volume"
    bl_options = {"REGISTER", "UNDO"}

    origin: bpy.props.FloatVectorProperty(name="Ray origin", subtype="XYZ", unit="LENGTH", size=3,
                                          description="World origin of the ray (scripts; a click casts its own)")
    direction: bpy.props.FloatVectorProperty(name="Ray direction", subtype="XYZ", size=3, default=(0, 0, -1),
                                             description="World direction of the ray")
    # Started by Add slicing plane when the cursor was not in the muscle: the plane follows the pick.
    add_plane: bpy.props.BoolProperty(options={"HIDDEN", "SKIP_SAVE"})
    region: bpy.props.StringProperty(options={"HIDDEN", "SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return find_ct(context) is not None

    @reported("nothing picked")
    def execute(self, context):
        self._pick(context, require_ct(context))
        return {"FINISHED"}

    def _pick(self, context, ct):
        """The cursor where the ray (origin, direction) sees the CT; with add_plane, the plane
        there (SinewError when it is not in the region)."""
        to_mm = world_to_mm(ct)
        point = marks.visible_point(ct, to_mm @ Vector(self.origin),
                                    (to_mm.to_3x3() @ Vector(self.direction)).normalized())
        context.scene.cursor.location = point
        self.report({"INFO"}, "Sinew: 3D cursor at ({:.3f}, {:.3f}, {:.3f}) m, in {}".format(*point, ct.name))
        if self.add_plane:
            try:
                bpy.ops.sinew.add_slicing_plane(region=self.region)
            except RuntimeError as e:  # its report, raised
                raise SinewError(str(e).strip().removeprefix("Error: ").removeprefix("Sinew: ")) from None

    def invoke(self, context, event):
        if context.window is None:
            return self.execute(context)
        self.ct_name = require_ct(context).name
        context.window_manager.modal_handler_add(self)
        then = "   then a slicing plane there" if self.add_plane else ""
        show_feedback(context,
                      f"Sinew pick — LMB: put the 3D cursor on what the CT shows there{then}   Esc/RMB: cancel")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            show_feedback(context, None)
            return {"CANCELLED"}
        if event.type != "LEFTMOUSE" or event.value != "PRESS":
            return {"PASS_THROUGH"}
        view = viewport_under_mouse(context, event)
        if view is None:
            return {"PASS_THROUGH"}
        area, region, rv3d = view
        co = (event.mouse_x - region.x, event.mouse_y - region.y)
        # The click's ray kept as the operator's, so that Redo picks the same point.
        self.origin = view3d_utils.region_2d_to_origin_3d(region, rv3d, co)
        self.direction = view3d_utils.region_2d_to_vector_3d(region, rv3d, co)
        try:
            ct = bpy.data.objects.get(self.ct_name)
            if ct is None:
                raise SinewError("the CT volume is gone")
            self._pick(context, ct)
        except REPORTED as e:  # a miss must not end the tool: say where the user looks
            report_error(self, e, "nothing picked", "WARNING")
            show_feedback(context, f"Sinew pick — refused: {e}   LMB: try again   Esc/RMB: cancel", area)
            return {"RUNNING_MODAL"}
        show_feedback(context, None)
        area.tag_redraw()
        return {"FINISHED"}

    def cancel(self, context):
        show_feedback(context, None)


CLASSES = (SINEW_OT_pick_in_volume,)
