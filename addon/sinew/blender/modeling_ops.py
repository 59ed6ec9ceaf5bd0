"""Operators of the Model panel (DESIGN 5): add a slicing plane from the classification's
context, fit contours to strokes, edit them under the penetration check, build, clone and
delete muscles. Thin: the plane, contour and session helpers do the Blender work, and
sinew.modeling and the native core the modeling."""

import bpy
import numpy as np
from mathutils import Matrix, Vector

from .. import io, modeling, region_context
from ..errors import REPORTED, CollisionError, SinewError
from . import collisions, contour_overlay, contours, label_object, muscle_object, plane_overlay, slicing_plane
from .caches import new_cache_path
from .reporting import reported
from .scene_queries import region_ids, require_ct, require_plane, slicing_planes
from .session_io import SESSION_KEYS, muscle_entry
from .view3d import show_feedback, viewport_under_mouse


class NotInRegion(SinewError):
    """The point given for a slicing plane is not in its region (`region_name`)."""

    def __init__(self, message, region_name):
        super().__init__(message)
        self.region_name = region_name


class SINEW_OT_add_slicing_plane(bpy.types.Operator):
    """Add a slicing plane through the muscle component near a point (the 3D cursor; when it is not in the muscle, click the muscle), along its long axis"""

    bl_idname = "sinew.add_slicing_plane"
    bl_label = "Add slicing plane"
    bl_options = {"REGISTER", "UNDO"}

    region: bpy.props.StringProperty(name="Region", default="",
                                     description="Region the muscle lies in; empty: 'muscle', else the active region")
    width: bpy.props.FloatProperty(name="Width (mm)", default=60.0, min=0.0, soft_max=300.0,
                                   description="How much of the region across the plane: within half this of the "
                                               "point (a limb's muscles are one region); 0: all of it")
    # SKIP_SAVE: a remembered point would stand in for the cursor at the next invocation.
    point: bpy.props.FloatVectorProperty(name="Point", subtype="XYZ", unit="LENGTH", size=3, options={"SKIP_SAVE"},
                                         description="World point in the muscle; unset: the 3D cursor")

    def _region(self, scene):
        ids = region_ids(scene)
        if self.region:
            if self.region not in ids:
                raise SinewError(f"no region named '{self.region}' (regions: {', '.join(ids)})")
            return self.region, ids[self.region]
        if "muscle" in ids:
            return "muscle", ids["muscle"]
        s = scene.sinew
        if not 0 <= s.active_region_index < len(s.regions):
            raise SinewError("no region named 'muscle' and no active region")
        r = s.regions[s.active_region_index]
        return r.name, r.region_id

    @reported("no slicing plane")
    def execute(self, context):
        return self._add(context)

    @reported("no slicing plane")
    def invoke(self, context, event):
        try:
            return self._add(context)
        except NotInRegion as e:
            if self.properties.is_property_set("point") or context.window is None:
                raise
            # The cursor is elsewhere (Shift+right click leaves it outside a volume): offer
            # Pick in volume, which adds the plane where the user clicks.
            bpy.ops.sinew.pick_in_volume("INVOKE_DEFAULT", add_plane=True, region=self.region)
            self.report({"INFO"}, f"Sinew: {e.region_name} is not at the 3D cursor: click it in the 3D view")
            return {"CANCELLED"}

    def _add(self, context):
        scene = context.scene
        ct = require_ct(context)
        point = self.point if self.properties.is_property_set("point") else scene.cursor.location
        name, rid = self._region(scene)
        labels = label_object.label_volume(scene, ct)
        ids = region_ids(scene)
        point_mm = np.array(slicing_plane.to_mm(ct) @ Vector(point))
        try:
            ctx = region_context(labels, rid, point_mm, ids.get("bone", -1), ids.get("skin", -1), self.width / 2)
        except REPORTED:  # the native message names the region by its id
            raise NotInRegion(f"the point ({', '.join(f'{x:.0f}' for x in point_mm)}) mm is not in the '{name}' "
                              f"region: put the 3D cursor in it with Pick in volume (Sinew > Model, or "
                              f"View > Sinew) and add the plane again", name) from None
        obj = slicing_plane.add_plane_object(context, ct, ctx.plane, ctx.box_min, ctx.box_max, rid, name)
        why = slicing_plane.try_show_slice(context, obj, ct)
        if why is not None:
            self.report({"WARNING"}, f"Sinew: the plane shows no slice: {why}")
        space = context.space_data
        if space is not None and space.type == "VIEW_3D" and space.shading.type == "SOLID":
            space.shading.color_type = "TEXTURE"  # Solid shading shows the slice only so
        slicing_plane.select_only(context, obj)
        self.report({"INFO"}, f"Sinew: slicing plane through {ctx.voxel_count} {name} voxels, "
                              f"{ctx.box_max[0] - ctx.box_min[0]:.0f} mm along the long axis")
        return {"FINISHED"}


class SINEW_OT_align_view_to_plane(bpy.types.Operator):
    """Look straight at the slicing plane, orthographic, its proximal end up: the view to draw strokes in"""

    bl_idname = "sinew.align_view_to_plane"
    bl_label = "Align view to plane"

    @reported("cannot align the view")
    def execute(self, context):
        plane_obj, ct = require_plane(context)
        rv3d = context.region_data
        if rv3d is None or context.space_data is None or context.space_data.type != "VIEW_3D":
            raise SinewError("run it over a 3D view")
        m = plane_obj.matrix_world
        u, v, n = (m.col[i].xyz.normalized() for i in range(3))
        proximal, distal = plane_overlay.plane_ends(plane_obj, ct)
        if (proximal - distal).dot(u) < 0:  # the plane's x runs distal: turn the view, not the plane
            u, v = -u, -v
        # The view's right, up and back: -v, u (proximal up) and the plane's normal.
        rv3d.view_rotation = Matrix((-v, u, n)).transposed().to_quaternion()
        corners = [m @ vert.co for vert in plane_obj.data.vertices]
        rv3d.view_location = sum(corners, Vector()) / len(corners)
        rv3d.view_perspective = "ORTHO"
        # An orthographic view shows about 0.6 view distances across its height: the whole plane.
        rv3d.view_distance = 1.8 * max((a - b).length for a in corners for b in corners)
        return {"FINISHED"}


class SINEW_OT_update_slice(bpy.types.Operator):
    """Paint again what the slicing plane cuts (after re-classifying or editing the transfer function; moves repaint by themselves)"""

    bl_idname = "sinew.update_slice"
    bl_label = "Update slice"
    bl_options = {"REGISTER", "UNDO"}

    @reported("cannot show the slice")
    def execute(self, context):
        plane_obj, ct = require_plane(context)
        slicing_plane.show_slice(context, plane_obj, ct)
        return {"FINISHED"}


def _copy_settings(src, dst):
    for key in src.bl_rna.properties.keys():
        if key not in ("rna_type", "name", "contour_a", "contour_b", "volume_object", "fibers_object"):
            setattr(dst, key, getattr(src, key))


def _clone_name(scene, name):
    names = {o.sinew_muscle.muscle_name for o in slicing_planes(scene)}
    n = 2
    while f"{name} {n}" in names:
        n += 1
    return f"{name} {n}"


class SINEW_OT_clone_muscle(bpy.types.Operator):
    """Copy the slicing plane's muscle: a new plane with copies of its contours and settings (move it, then build)"""

    bl_idname = "sinew.clone_muscle"
    bl_label = "Clone muscle"
    bl_options = {"REGISTER", "UNDO"}

    @reported("cannot clone")
    def execute(self, context):
        plane_obj, ct = require_plane(context)
        src = plane_obj.sinew_muscle
        sides = [(side, c) for side, c in (("A", src.contour_a), ("B", src.contour_b)) if c is not None]
        points = {side: [p[:2] for p in contours.control_points(c)] for side, c in sides}
        mesh = plane_obj.data.copy()
        mesh.materials.clear()  # the clone paints its own slice
        clone = slicing_plane.new_plane_object(mesh, plane_obj.matrix_world, plane_obj.users_collection)
        _copy_settings(src, clone.sinew_muscle)
        clone.sinew_muscle.muscle_name = _clone_name(context.scene, src.muscle_name)
        for side, c in sides:
            copy = contours.add_contour(context, clone, side, points[side])
            copy.matrix_local = c.matrix_local  # a contour object moved on its plane stays so
        if SESSION_KEYS in plane_obj:
            clone[SESSION_KEYS] = plane_obj[SESSION_KEYS]
        slicing_plane.try_show_slice(context, clone, ct)  # an outline until classified
        slicing_plane.select_only(context, clone)
        self.report({"INFO"}, f"Sinew: {clone.sinew_muscle.muscle_name} cloned from {src.muscle_name}: move it, then build")
        return {"FINISHED"}


class SINEW_OT_delete_muscle(bpy.types.Operator):
    """Delete the slicing plane's muscle: the plane, its contours, its muscle volume, fiber preview and slice"""

    bl_idname = "sinew.delete_muscle"
    bl_label = "Delete muscle"
    bl_options = {"REGISTER", "UNDO"}

    @reported("cannot delete")
    def execute(self, context):
        plane_obj, _ = require_plane(context)
        name = plane_obj.sinew_muscle.muscle_name
        slicing_plane.remove_muscle(plane_obj)
        self.report({"INFO"}, f"Sinew: {name} deleted")
        return {"FINISHED"}


class SINEW_OT_edit_contour(bpy.types.Operator):
    """Drag contour control points on the slicing plane; a position that would push the muscle out of its region is refused as you drag. Esc or right click ends"""

    bl_idname = "sinew.edit_contour"
    bl_label = "Edit contours"
    # No "UNDO": each drag pushes its own undo step (as marking does).
    bl_options = {"REGISTER"}

    PICK_PX = 15  # how near the mouse a control point must be to be picked

    @classmethod
    def poll(cls, context):
        return context.area is not None and context.area.type == "VIEW_3D"

    @reported("cannot edit")
    def invoke(self, context, event):
        plane_obj, ct = require_plane(context)
        for c in contours.require_contours(plane_obj):
            contours.control_points(c)  # a broken contour is refused now, not inside the modal
        self.labels = label_object.label_volume(context.scene, ct)
        self.ct_volume = io.cached_volume(ct.sinew_ct.source)
        # By name: an undo step while editing re-reads the objects (see marking_ops.py).
        self.plane_name, self.ct_name = plane_obj.name, ct.name
        self.dragging = None  # (contour index, point index, position before the drag)
        self.overlay = contour_overlay.start(plane_obj.name)
        context.window_manager.modal_handler_add(self)
        self._status(context, "drag a control point of a contour")
        context.area.tag_redraw()
        return {"RUNNING_MODAL"}

    def _status(self, context, text, area=None):
        """The tool's help in the status bar; with `area`, also in that view's header (a
        refusal, where the user drags)."""
        show_feedback(context, f"Sinew contours — {text}   LMB drag: move a control point   Esc/RMB: done", area)

    def _objects(self):
        plane_obj = bpy.data.objects.get(self.plane_name)
        s = plane_obj.sinew_muscle
        return plane_obj, bpy.data.objects.get(self.ct_name), (s.contour_a, s.contour_b)

    def _move(self, context, area, region, rv3d, x, y):
        plane_obj, ct, curves = self._objects()
        ci, pi, _ = self.dragging
        hit = contours.point_on_contour_plane(curves[ci], region, rv3d, x, y)
        if hit is None:
            return
        point = curves[ci].data.splines[0].points[pi]
        before = tuple(point.co)
        point.co = (hit.x, hit.y, 0.0, before[3])
        try:
            ok, why = modeling.check_edit(muscle_entry(plane_obj, ct), ci, pi, self.ct_volume, self.labels,
                                          region_ids(context.scene))
        except REPORTED as e:
            ok, why = False, str(e)
        self.overlay.refused = None if ok else why
        if not ok:
            point.co = before  # refused: the point stays where the muscle still fits
            self._status(context, f"refused: {why}", area)
        else:
            self._status(context, f"contour {'AB'[ci]} point {pi}")

    def modal(self, context, event):
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            if self.dragging is not None:  # a drag given up: back where it started
                ci, pi, start = self.dragging
                self._objects()[2][ci].data.splines[0].points[pi].co = start
            self._end(context)
            return {"FINISHED"}
        view = viewport_under_mouse(context, event)
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            if view is None:
                return {"PASS_THROUGH"}
            area, region, rv3d = view
            curves = self._objects()[2]
            picked = contours.pick_control_point(curves, region, rv3d, event.mouse_x - region.x,
                                                 event.mouse_y - region.y, self.PICK_PX)
            if picked is None:
                return {"PASS_THROUGH"}  # not on a control point: the viewport's
            ci, pi = picked
            self.dragging = (ci, pi, tuple(curves[ci].data.splines[0].points[pi].co))
            self.overlay.hot = picked
            return {"RUNNING_MODAL"}
        if event.type == "MOUSEMOVE" and self.dragging is not None and view is not None:
            area, region, rv3d = view
            self._move(context, area, region, rv3d, event.mouse_x - region.x, event.mouse_y - region.y)
            area.tag_redraw()
            return {"RUNNING_MODAL"}
        if event.type == "MOUSEMOVE" and view is not None:  # the point a press would pick
            area, region, rv3d = view
            hot = contours.pick_control_point(self._objects()[2], region, rv3d, event.mouse_x - region.x,
                                              event.mouse_y - region.y, self.PICK_PX)
            if hot != self.overlay.hot:
                self.overlay.hot, self.overlay.refused = hot, None
                area.tag_redraw()
            return {"PASS_THROUGH"}
        if event.type == "LEFTMOUSE" and event.value == "RELEASE" and self.dragging is not None:
            self.dragging = None
            bpy.ops.ed.undo_push(message="Move Sinew contour point")
            return {"RUNNING_MODAL"}
        return {"PASS_THROUGH"}

    def _end(self, context):
        contour_overlay.stop()
        show_feedback(context, None)
        for area in context.window.screen.areas if context.window is not None else ():
            if area.type == "VIEW_3D":
                area.tag_redraw()

    def cancel(self, context):
        self._end(context)


class SINEW_OT_contours_from_strokes(bpy.types.Operator):
    """Fit the last two strokes drawn (annotations or the active Grease Pencil object) as the muscle's contours on the slicing plane"""

    bl_idname = "sinew.contours_from_strokes"
    bl_label = "Contours from strokes"
    bl_options = {"REGISTER", "UNDO"}

    @reported("cannot fit the contours")
    def execute(self, context):
        plane_obj, ct = require_plane(context)
        fitted = contours.fit_strokes(context, plane_obj, ct)
        for side, c in zip("AB", fitted):
            contours.add_contour(context, plane_obj, side, c.curve.control_points)
        self.report({"INFO"}, "Sinew: contours with {} and {} control points; edit them, then Build muscle".format(
            *(len(c.curve.control_points) for c in fitted)))
        return {"FINISHED"}


class SINEW_OT_build_muscle(bpy.types.Operator):
    """Build the muscle from the slicing plane's contours (shape, fibers, muscle volume); one that leaves its allowed regions is refused, shrunk to fit or built anyway"""

    bl_idname = "sinew.build_muscle"
    bl_label = "Build muscle"
    bl_options = {"REGISTER", "UNDO"}

    # SKIP_SAVE: the plain Build button refuses again after a Shrink to fit or Build anyway.
    on_collision: bpy.props.EnumProperty(name="On collision", default="ERROR", options={"SKIP_SAVE"}, items=[
        ("ERROR", "Refuse", "Refuse a muscle that leaves its allowed regions, and show where"),
        ("SHRINK", "Shrink to fit", "Shrink each colliding cross-section to the largest half-width that stays "
                                    "allowed, and move the contours there"),
        ("REPORT", "Build anyway", "Build it with the collisions reported")])

    @reported("cannot build the muscle")
    def execute(self, context):
        plane_obj, ct = require_plane(context)
        contours.require_contours(plane_obj)  # a broken contour is refused (and restored) below
        wm = context.window_manager
        wm.progress_begin(0, 2)
        try:
            ct_volume = io.cached_volume(ct.sinew_ct.source)
            labels = label_object.label_volume(context.scene, ct)
            wm.progress_update(1)
            result, vdb = self._model(context, plane_obj, ct, ct_volume, labels)
        finally:
            wm.progress_end()
        self._show(context, plane_obj, ct, result, vdb)
        m, v = result["muscle"], result["muscle_volume"]
        done = f"{m['name']}: {m['fiber_count']} fibers, {m['axis_length_mm']:.0f} mm long, {v['active_voxels']} voxels"
        if "shrunk_to_fit" in m:
            done += (f"; shrunk to fit (mean half-width {m['shrunk_to_fit']['drawn_mean_half_width_mm']:.1f} -> "
                     f"{m['mean_half_width_mm']:.1f} mm)")
        pen = m.get("penetration", {"ok": True})
        if not pen["ok"]:
            self.report({"WARNING"}, f"Sinew: {done}; built anyway: {pen['message']}")
        else:
            self.report({"INFO"}, f"Sinew: {done}")
        return {"FINISHED"}

    def _model(self, context, plane_obj, ct, ct_volume, labels):
        """(modeling result, its new VDB), or a refusal that keeps where it collides for the
        highlight and puts the contours back to their last accepted build."""
        s = plane_obj.sinew_muscle
        # A new file for every build: Ctrl+Z gives the volume object its previous file back,
        # which must still hold the previous muscle.
        vdb = new_cache_path(f"{bpy.path.clean_name(plane_obj.name)}_muscle")
        found = collisions.collisions(plane_obj)
        # The fixes start from the contours as refused, unless the user has edited them since.
        if found and self.on_collision != "ERROR" and collisions.unedited_since(plane_obj, found):
            for c, points in zip(contours.require_contours(plane_obj), found["contours"]):
                contours.set_nurbs(c.data, points)
        try:
            refused = [contours.control_points(c) for c in contours.require_contours(plane_obj)]
            entry = dict(muscle_entry(plane_obj, ct), on_collision=self.on_collision.lower())
            # The muscles on the other planes bound this one: their outlines, and the built ones' shapes.
            neighbours = [(muscle_entry(o, ct), o.sinew_muscle.volume_object is not None)
                          for o in slicing_planes(context.scene) if o != plane_obj
                          and o.sinew_muscle.contour_a is not None and o.sinew_muscle.contour_b is not None]
            result = modeling.model_muscle(entry, ct_volume, labels, region_ids(context.scene), vdb,
                                           {"upsample": s.upsample, "line_width_voxels": s.line_width_voxels},
                                           neighbours)
        except REPORTED as e:
            back = "; the contours are back where they were last accepted" if contours.restore_accepted(plane_obj) else ""
            fixes = ""
            if isinstance(e, CollisionError):
                collisions.remember(plane_obj, ct, e.check, refused)
                fixes = "; shown in magenta. Sinew > Model: Shrink to fit, allow more regions, or Build anyway"
            else:
                collisions.forget(plane_obj)  # an earlier collision's record no longer says why
            raise SinewError(f"refused: {e}{back}{fixes}") from None
        return result, vdb

    def _show(self, context, plane_obj, ct, result, vdb):
        s = plane_obj.sinew_muscle
        if "shrunk_to_fit" in result["muscle"]:
            spec = result["spec"]
            for c, contour in zip(contours.require_contours(plane_obj), (spec.contour_a, spec.contour_b)):
                contours.set_nurbs(c.data, [(x, y, 0.0, 1.0) for x, y in contour.curve.control_points])
        collisions.forget(plane_obj)
        contours.accept(plane_obj)
        s.fibers_object = muscle_object.show_fibers(context, s.fibers_object, result["fibers"],
                                                    f"{s.muscle_name} fibers", ct)
        s.volume_object = muscle_object.show_muscle(context, s.volume_object, vdb,
                                                    min(ct.sinew_ct.spacing) / s.upsample,
                                                    f"{s.muscle_name} volume", ct)


CLASSES = (SINEW_OT_add_slicing_plane, SINEW_OT_align_view_to_plane, SINEW_OT_update_slice,
           SINEW_OT_contours_from_strokes, SINEW_OT_edit_contour, SINEW_OT_build_muscle, SINEW_OT_clone_muscle, SINEW_OT_delete_muscle)
