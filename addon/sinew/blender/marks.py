"""Marking labeled points: the modal operator in the viewport, its headless twin, drawing."""

import json
import math

import bpy
import gpu
from bpy_extras import view3d_utils
from gpu_extras.batch import batch_for_shader
from mathutils import Vector

from .. import _native, io
from ..transfer import SpecError, transfer_function
from . import materials, regions
from .panels import find_ct


def view_rays(region, rv3d, ct_obj, x, y, radius):
    """The mark's rays from the 3D view through region pixel (x, y), in the CT's world (mm)."""
    to_ct = ct_obj.matrix_world.inverted()
    rays = []
    for dx, dy in _native.brush_offsets(radius):
        co = (x + dx, y + dy)
        origin = view3d_utils.region_2d_to_origin_3d(region, rv3d, co)
        direction = view3d_utils.region_2d_to_vector_3d(region, rv3d, co)
        o = to_ct @ origin
        d = (to_ct.to_3x3() @ direction).normalized()
        rays.append([*o, *d])
    return rays


def camera_spec(scene, cam_obj, ct_obj):
    """A camera object as the session camera (DESIGN 9), in the CT's world (mm)."""
    to_ct = ct_obj.matrix_world.inverted()
    m = cam_obj.matrix_world
    origin = to_ct @ m.translation
    look_at = to_ct @ (m @ Vector((0, 0, -1)))
    up = (to_ct.to_3x3() @ (m.to_3x3() @ Vector((0, 1, 0)))).normalized()
    r = scene.render
    size = [int(r.resolution_x * r.resolution_percentage / 100),
            int(r.resolution_y * r.resolution_percentage / 100)]
    spec = {"origin": list(origin), "look_at": list(look_at), "up": list(up), "size": size}
    cam = cam_obj.data
    if cam.type == "ORTHO":
        spec.update(type="ORTHO", ortho_scale=cam.ortho_scale * to_ct.to_3x3().median_scale)
    else:
        spec.update(type="PERSP", fov_deg=math.degrees(cam.angle))
    return spec


def add_mark(context, ct_obj, region_id, pixel, rays=None, camera=None):
    """Appends a mark (explicit rays from a view, or a camera + pixel) with the transfer
    function now in force; returns it."""
    from .. import classification

    scene = context.scene
    if regions.region_by_id(scene, region_id) is None:
        raise SpecError("region", f"no region with id {region_id}")
    tf = materials.get_transfer_function(ct_obj.active_material)
    mark = {"region": region_id, "pixel": list(pixel), "transfer_function": tf}
    if rays is not None:
        mark["rays"] = [{"origin": r[:3], "direction": r[3:]} for r in rays]
    else:
        mark["camera"] = camera
    anchor = classification.mark_anchor(io.cached_volume(ct_obj.sinew_ct.source), mark,
                                        transfer_function(tf))
    m = scene.sinew.marks.add()
    m.region_id = region_id
    m.pixel = pixel
    m.rays_json = json.dumps(rays) if rays is not None else ""
    m.camera_json = json.dumps(camera) if camera is not None else ""
    m.transfer_function_json = json.dumps(tf)
    m.anchor = ct_obj.matrix_world @ Vector(anchor)
    return m


def viewport_under_mouse(context, event):
    """(area, region, region_3d) of the 3D viewport under the mouse (window pixels), or None
    where the mouse is over something else (a sidebar or header overlapping the viewport
    included). Not context.region: started from the panel's button, that is the sidebar."""
    mx, my = event.mouse_x, event.mouse_y

    def inside(r):
        return r.width > 1 and r.height > 1 and r.x <= mx < r.x + r.width and r.y <= my < r.y + r.height

    for area in context.window.screen.areas:
        if area.type != "VIEW_3D" or not inside(area):
            continue
        if any(r.type != "WINDOW" and inside(r) for r in area.regions):
            return None
        for r in area.regions:  # quad view: four WINDOW regions
            if r.type == "WINDOW" and inside(r) and r.data is not None:
                return area, r, r.data
    return None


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
        _running.add(self)
        context.window_manager.modal_handler_add(self)
        self._status(context)
        context.area.tag_redraw()
        return {"RUNNING_MODAL"}

    def _status(self, context):
        s = context.scene.sinew
        active = regions.active_region(context.scene)
        keys = "  ".join(f"{i + 1}:{r.name}" for i, r in enumerate(s.regions[:9]))
        context.workspace.status_text_set(
            f"Sinew marks — LMB: mark '{active.name if active else '?'}'   {keys}   "
            f"Backspace: remove last   Esc/RMB: done   ({len(s.marks)} marks)")

    def modal(self, context, event):
        s = context.scene.sinew
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            return self._finish(context)
        if event.value == "PRESS" and event.type in {"ONE", "TWO", "THREE", "FOUR", "FIVE", "SIX",
                                                     "SEVEN", "EIGHT", "NINE"}:
            i = ["ONE", "TWO", "THREE", "FOUR", "FIVE", "SIX", "SEVEN", "EIGHT", "NINE"].index(event.type)
            if i < len(s.regions):
                s.active_region_index = i
            self._status(context)
            return {"RUNNING_MODAL"}
        if event.type == "BACK_SPACE" and event.value == "PRESS":
            if len(s.marks):
                s.marks.remove(len(s.marks) - 1)
                bpy.ops.ed.undo_push(message="Remove Sinew mark")
            self._status(context)
            context.area.tag_redraw()
            return {"RUNNING_MODAL"}
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            view = viewport_under_mouse(context, event)
            if view is None:  # the sidebar, a header, another editor: theirs
                return {"PASS_THROUGH"}
            area, region, rv3d = view
            x, y = event.mouse_x - region.x, event.mouse_y - region.y
            try:
                ct = bpy.data.objects.get(self.ct_name) or find_ct(context)
                if ct is None:
                    self.report({"WARNING"}, "Sinew: the CT volume is gone")
                    return {"RUNNING_MODAL"}
                rays = view_rays(region, rv3d, ct, x, y, s.brush_radius_px)
                # The session's pixel convention: y down from the top-left corner.
                active = regions.active_region(context.scene)
                if active is None:
                    self.report({"WARNING"}, "Sinew: add a region first")
                    return {"RUNNING_MODAL"}
                add_mark(context, ct, active.region_id, (x + 0.5, region.height - y - 0.5), rays=rays)
            except Exception as e:  # a mark that sees nothing must not end the operator
                self.report({"WARNING"}, f"Sinew: mark not added: {e}")
                return {"RUNNING_MODAL"}
            self.added += 1
            bpy.ops.ed.undo_push(message="Add Sinew mark")
            self._status(context)
            area.tag_redraw()
            return {"RUNNING_MODAL"}
        return {"PASS_THROUGH"}

    def cancel(self, context):
        # Blender ends the operator itself (a file opened, the window closed).
        _running.discard(self)
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def _finish(self, context):
        _running.discard(self)
        context.workspace.status_text_set(None)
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

    def execute(self, context):
        regions.ensure_default_regions(context.scene)
        ct = find_ct(context)
        cam = bpy.data.objects.get(self.camera) or context.scene.camera
        if ct is None:
            self.report({"ERROR"}, "Sinew: no CT volume in the scene")
            return {"CANCELLED"}
        if cam is None or cam.type != "CAMERA":
            self.report({"ERROR"}, f"Sinew: '{self.camera}' is not a camera object")
            return {"CANCELLED"}
        active = regions.active_region(context.scene)
        region_id = self.region_id or (active.region_id if active else 0)
        context.view_layer.update()  # matrix_world of objects moved by a script lags behind
        try:
            add_mark(context, ct, region_id, tuple(self.pixel), camera=camera_spec(context.scene, cam, ct))
        except Exception as e:
            self.report({"ERROR"}, f"Sinew: mark not added: {e}")
            return {"CANCELLED"}
        return {"FINISHED"}


class SINEW_OT_remove_last_mark(bpy.types.Operator):
    """Remove the newest mark"""

    bl_idname = "sinew.remove_last_mark"
    bl_label = "Remove last mark"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        marks = context.scene.sinew.marks
        if not len(marks):
            self.report({"WARNING"}, "Sinew: there are no marks")
            return {"CANCELLED"}
        marks.remove(len(marks) - 1)
        return {"FINISHED"}


class SINEW_OT_clear_marks(bpy.types.Operator):
    """Remove every mark"""

    bl_idname = "sinew.clear_marks"
    bl_label = "Clear marks"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        context.scene.sinew.marks.clear()
        return {"FINISHED"}


_draw_handle = None
_running = set()  # the running mark_points operators (Blender 3.4's Window has no modal_operators)


def is_marking():
    return bool(_running)


def draw_marks():
    context = bpy.context
    scene = context.scene
    s = getattr(scene, "sinew", None)
    if s is None or not len(s.marks):
        return
    if not (s.show_marks or is_marking()):
        return
    shader = gpu.shader.from_builtin("3D_UNIFORM_COLOR")
    gpu.state.point_size_set(9.0)
    gpu.state.depth_test_set("NONE")
    by_region = {}
    for m in s.marks:
        by_region.setdefault(m.region_id, []).append(tuple(m.anchor))
    for region_id, points in by_region.items():
        r = regions.region_by_id(scene, region_id)
        colour = (*r.color, 1.0) if r else (1, 1, 1, 1)
        batch = batch_for_shader(shader, "POINTS", {"pos": points})
        shader.bind()
        shader.uniform_float("color", colour)
        batch.draw(shader)
    gpu.state.point_size_set(1.0)


CLASSES = (SINEW_OT_mark_points, SINEW_OT_add_mark, SINEW_OT_remove_last_mark, SINEW_OT_clear_marks)


def register():
    global _draw_handle
    for c in CLASSES:
        bpy.utils.register_class(c)
    if not bpy.app.background:
        _draw_handle = bpy.types.SpaceView3D.draw_handler_add(draw_marks, (), "WINDOW", "POST_VIEW")


def unregister():
    global _draw_handle
    if _draw_handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_draw_handle, "WINDOW")
        _draw_handle = None
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
