"""Operators that add and remove marks: the modal marking tool in the viewport and its
headless twin (a camera object and a pixel)."""

import bpy

from ..errors import REPORTED, SinewError
from . import marks, regions
from .reporting import report_error, reported
from .scene_queries import active_region, find_ct, require_ct
from .view3d import show_feedback, viewport_under_mouse

_DIGITS = ("ONE", "TWO", "THREE", "FOUR", "FIVE", "SIX", "SEVEN", "EIGHT", "NINE")


class SINEW_OT_mark_points(bpy.types.Operator):
    """Click labeled points on the CT: left click marks the active region, 1-9 pick a region, Backspace removes the last mark, Esc or right click ends"""

    bl_idname = "sinew.mark_points"
    bl_label = "Mark points"
    # No "UNDO": each click pushes its own undo step; a step pushed when the operator ends
    # would repeat the last click's state, so the first Ctrl+Z afterwards would do nothing.
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return context.area is not None and context.area.type == "VIEW_3D" and find_ct(context) is not None

    def invoke(self, context, event):
        regions.ensure_default_regions(context.scene)
        # By name: an undo step (Ctrl+Z while marking) re-reads every ID that changed, and a
        # Python reference to one of those dangles.
        self.ct_name = find_ct(context).name
        self.added = 0
        marks.running.add(self)
        context.window_manager.modal_handler_add(self)
        self._status(context)
        context.area.tag_redraw()
        return {"RUNNING_MODAL"}

    def _status(self, context, refused=None, area=None):
        """The marking help in the status bar; a refused mark's reason before it and in the
        header of the view clicked."""
        s = context.scene.sinew
        active = active_region(context.scene)
        keys = "  ".join(f"{i + 1}:{r.name}" for i, r in enumerate(s.regions[:9]))
        help_text = (f"LMB: mark '{active.name if active else '?'}'   {keys}   "
                     f"Backspace: remove last   Esc/RMB: done   ({len(s.marks)} marks)")
        if refused is None:
            show_feedback(context, f"Sinew marks — {help_text}")
        else:
            show_feedback(context, f"Sinew marks — mark refused: {refused}   {help_text}", area)

    def modal(self, context, event):
        s = context.scene.sinew
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            return self._finish(context)
        if event.value == "PRESS" and event.type in _DIGITS:
            i = _DIGITS.index(event.type)
            if i < len(s.regions):
                s.active_region_index = i
            self._status(context)
            return {"RUNNING_MODAL"}
        if event.type == "BACK_SPACE" and event.value == "PRESS":
            if len(s.marks):
                marks.remove_mark(context.scene, len(s.marks) - 1)
                bpy.ops.ed.undo_push(message="Remove Sinew mark")
            self._status(context)
            context.area.tag_redraw()
            return {"RUNNING_MODAL"}
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            view = viewport_under_mouse(context, event)
            if view is None:  # the sidebar, a header, another editor: theirs
                return {"PASS_THROUGH"}
            area, region, rv3d = view
            try:
                self._mark(context, region, rv3d, event.mouse_x - region.x, event.mouse_y - region.y)
            except REPORTED as e:  # a mark that sees nothing must not end the operator
                report_error(self, e, "mark not added", "WARNING")
                self._status(context, e, area)
                return {"RUNNING_MODAL"}
            self.added += 1
            bpy.ops.ed.undo_push(message="Add Sinew mark")
            self._status(context)
            area.tag_redraw()
            return {"RUNNING_MODAL"}
        return {"PASS_THROUGH"}

    def _mark(self, context, region, rv3d, x, y):
        ct = bpy.data.objects.get(self.ct_name) or find_ct(context)
        if ct is None:
            raise SinewError("the CT volume is gone")
        active = active_region(context.scene)
        if active is None:
            raise SinewError("add a region first")
        rays = marks.view_rays(region, rv3d, ct, x, y, context.scene.sinew.brush_radius_px)
        # The session's pixel convention: y down from the top-left corner.
        marks.add_mark(context, ct, active.region_id, (x + 0.5, region.height - y - 0.5), rays=rays)

    def cancel(self, context):
        # Blender ends the operator itself (a file opened, the window closed).
        marks.running.discard(self)
        show_feedback(context, None)

    def _finish(self, context):
        marks.running.discard(self)
        show_feedback(context, None)
        context.area.tag_redraw()
        self.report({"INFO"}, f"Sinew: {self.added} marks added, {len(context.scene.sinew.marks)} in all")
        return {"FINISHED"}


class SINEW_OT_add_mark(bpy.types.Operator):
    """Add a mark from a camera object and a pixel (for scripts and background mode)"""

    bl_idname = "sinew.add_mark"
    bl_label = "Add mark"
    bl_options = {"REGISTER", "UNDO"}

    camera: bpy.props.StringProperty(name="Camera", description="Camera object whose view the pixel is in")
    pixel: bpy.props.FloatVectorProperty(name="Pixel", size=2, description="Pixel position, y down from the top-left")
    region_id: bpy.props.IntProperty(name="Region id", default=0, description="0: the active region")

    @reported("mark not added")
    def execute(self, context):
        regions.ensure_default_regions(context.scene)
        ct = require_ct(context)
        cam = bpy.data.objects.get(self.camera) or context.scene.camera
        if cam is None or cam.type != "CAMERA":
            raise SinewError(f"'{self.camera}' is not a camera object")
        active = active_region(context.scene)
        region_id = self.region_id or (active.region_id if active else 0)
        context.view_layer.update()  # matrix_world of objects moved by a script lags behind
        marks.add_mark(context, ct, region_id, tuple(self.pixel), camera=marks.camera_spec(context.scene, cam, ct))
        return {"FINISHED"}


class SINEW_OT_remove_last_mark(bpy.types.Operator):
    """Remove the newest mark"""

    bl_idname = "sinew.remove_last_mark"
    bl_label = "Remove last mark"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        s = context.scene.sinew
        if not len(s.marks):
            self.report({"WARNING"}, "Sinew: there are no marks")
            return {"CANCELLED"}
        marks.remove_mark(context.scene, len(s.marks) - 1)
        return {"FINISHED"}


def selected_mark(context, operator):
    """Index of the mark selected in the marks list, or None (reported) when there is none."""
    s = context.scene.sinew
    if not 0 <= s.active_mark_index < len(s.marks):
        operator.report({"WARNING"}, "Sinew: no mark is selected (pick one in Classify > Marks)")
        return None
    return s.active_mark_index


class SINEW_OT_remove_mark(bpy.types.Operator):
    """Remove the selected mark (a wrong click), keeping the marks made after it"""

    bl_idname = "sinew.remove_mark"
    bl_label = "Remove mark"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        i = selected_mark(context, self)
        if i is None:
            return {"CANCELLED"}
        marks.remove_mark(context.scene, i)
        return {"FINISHED"}


class SINEW_OT_set_mark_region(bpy.types.Operator):
    """Give the selected mark the active region (a click that named the wrong one)"""

    bl_idname = "sinew.set_mark_region"
    bl_label = "Set region"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        i = selected_mark(context, self)
        if i is None:
            return {"CANCELLED"}
        region = active_region(context.scene)
        if region is None:
            self.report({"WARNING"}, "Sinew: no region is active")
            return {"CANCELLED"}
        context.scene.sinew.marks[i].region_id = region.region_id
        return {"FINISHED"}


class SINEW_OT_clear_marks(bpy.types.Operator):
    """Remove every mark"""

    bl_idname = "sinew.clear_marks"
    bl_label = "Clear marks"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        context.scene.sinew.marks.clear()
        return {"FINISHED"}


CLASSES = (SINEW_OT_mark_points, SINEW_OT_add_mark, SINEW_OT_remove_last_mark, SINEW_OT_remove_mark,
           SINEW_OT_set_mark_region, SINEW_OT_clear_marks)
