"""Muscle modeling in Blender (DESIGN 5): a slicing plane placed from the classification's
context, two strokes on it fitted as contours, and the muscle built from them with the
penetration check. Glue only: the modeling is sinew.modeling's and the native core's.

Coordinates: the CT object maps the CT's world millimetres to Blender; a slicing plane
object's local (x, y) are the plane coordinates (s, t) of sinew.SlicingPlane, so its
contour curves, parented with an identity local matrix, hold (s, t) as control points."""

import json

import bpy
import numpy as np
from bpy.app.handlers import persistent
from bpy_extras import view3d_utils
from mathutils import Matrix, Vector

from .. import SinewError, SlicingPlane, fit_contour, io, modeling, region_context, sample_plane
from ..transfer import transfer_function
from . import ct_object, label_object, materials, muscle_object
from .marks import viewport_under_mouse
from .panels import find_ct, slicing_plane

ACCEPTED = "sinew_accepted"  # a contour's last accepted control points (JSON), restored on refusal
SESSION_KEYS = "sinew_session_keys"  # a loaded muscle entry's keys the panel has no field for (JSON)


def _to_mm(ct_obj):
    return ct_obj.matrix_world.inverted()


def region_ids(scene):
    return {r.name: r.region_id for r in scene.sinew.regions}


def plane_of(plane_obj, ct_obj):
    """The SlicingPlane (world mm) of a plane object as it stands, moved, turned or scaled."""
    m = _to_mm(ct_obj) @ plane_obj.matrix_world
    return SlicingPlane(np.array(m.translation), np.array(m.col[0].xyz), np.array(m.col[1].xyz))


def drawn_strokes(context):
    """The strokes of the active Grease Pencil object, else of the scene's annotations (the
    Annotate tool), in drawing order, as Blender world points."""
    obj = context.active_object
    if obj is not None and obj.type == "GPENCIL":
        gp, to_world = obj.data, obj.matrix_world
    else:
        gp, to_world = context.scene.grease_pencil, Matrix.Identity(4)
    if gp is None:
        return []
    strokes = []
    for layer in gp.layers:
        # The keyframe shown now (layer.active_frame lags behind frames added by a script).
        shown = [f for f in layer.frames if f.frame_number <= context.scene.frame_current]
        if shown:
            frame = max(shown, key=lambda f: f.frame_number)
            strokes += [np.array([tuple(to_world @ Vector(p.co)) for p in stroke.points])
                        for stroke in frame.strokes]
    return strokes


def _set_nurbs(curve, points):
    """One NURBS spline of order 4 with endpoints (the native B-spline's knots) through
    `points`, (x, y, z, w) in the curve's space."""
    curve.splines.clear()
    spline = curve.splines.new("NURBS")
    spline.points.add(len(points) - 1)
    for p, co in zip(spline.points, points):
        p.co = co
    spline.order_u = 4
    spline.use_endpoint_u = True


def _control_points(curve_obj):
    """The contour curve's control points (x, y, z, w); SinewError when the user has made it
    something else (no spline, too few points, converted to a mesh)."""
    data = curve_obj.data
    if not isinstance(data, bpy.types.Curve) or not data.splines or len(data.splines[0].points) < 4:
        raise SinewError(f"contour '{curve_obj.name}' is no longer a curve of 4 or more control points: "
                         "draw its stroke again (Contours from strokes)")
    return [tuple(p.co) for p in data.splines[0].points]


def add_plane_object(context, ct_obj, plane, extent_min, extent_max, region_id, muscle_name):
    """A plane mesh object for `plane` (world mm), spanning plane coordinates extent_min..max."""
    (s0, t0), (s1, t1) = extent_min[:2], extent_max[:2]
    mesh = bpy.data.meshes.new("Slicing plane")
    mesh.from_pydata([(s0, t0, 0), (s1, t0, 0), (s1, t1, 0), (s0, t1, 0)], [], [(0, 1, 2, 3)])
    plane_to_mm = Matrix([(*plane.u, 0), (*plane.v, 0), (*plane.normal, 0), (*plane.origin, 1)]).transposed()
    obj = _plane_object(mesh, ct_obj.matrix_world @ plane_to_mm, [context.scene.collection])
    s = obj.sinew_muscle
    s.is_slicing_plane = True
    s.region_id = region_id
    s.muscle_name = muscle_name
    return obj


def _plane_object(mesh, matrix_world, collections):
    obj = bpy.data.objects.new("Slicing plane", mesh)
    obj.matrix_world = matrix_world
    obj.display_type = "WIRE"  # until it shows a slice
    obj.show_in_front = True  # the outline stays visible inside the CT volume
    obj.hide_render = True  # a drawing aid, not part of the picture
    for c in collections:
        c.objects.link(obj)
    return obj


SLICE_BACKGROUND = (0.05, 0.05, 0.05, 1.0)  # outside the volume, unclassified, transparent


def show_slice(context, plane_obj, ct_obj=None):
    """Paints what the plane cuts onto it (DESIGN 5: drawing has context): the labels in
    their region colours or the CT under its transfer function, one pixel a voxel."""
    s = plane_obj.sinew_muscle
    ct_obj = ct_obj or find_ct(context)
    mesh = plane_obj.data
    if s.slice_source == "NONE" or ct_obj is None:
        plane_obj.display_type = "WIRE"
        return
    plane = plane_of(plane_obj, ct_obj)
    corners = np.array([v.co[:2] for v in mesh.vertices])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    mm = (hi - lo) * np.array([np.linalg.norm(plane.u), np.linalg.norm(plane.v)])
    size = np.clip(np.round(mm / min(ct_obj.sinew_ct.spacing)), 2, 1024).astype(int)  # repainted while dragged
    if s.slice_source == "LABELS":
        ids = sample_plane(label_object.label_volume(context.scene, ct_obj), plane, lo, hi, size, True, 0.0)
        palette = {r.region_id: (*r.color, 1.0) for r in context.scene.sinew.regions}
        lut = np.array([palette.get(i, SLICE_BACKGROUND) for i in range(256)], np.float32)
        rgba = lut[np.clip(np.rint(ids), 0, 255).astype(int)]
    else:
        try:
            ct_volume = io.cached_volume(ct_obj.sinew_ct.source)
        except OSError as e:
            raise SinewError(f"cannot read the CT {ct_obj.sinew_ct.source}: {e}") from None
        values = sample_plane(ct_volume, plane, lo, hi, size)
        tf = transfer_function(materials.get_transfer_function(ct_obj.active_material))
        rgba = tf.evaluate(np.nan_to_num(values, nan=-1e30).ravel()).reshape(*values.shape, 4)
        rgba[(rgba[..., 3] <= 1e-3) | np.isnan(values)] = SLICE_BACKGROUND
        rgba[..., 3] = 1.0
    name = f"{plane_obj.name} slice"
    image = bpy.data.images.get(name)
    if image is None or tuple(image.size) != tuple(size):
        if image is not None:
            bpy.data.images.remove(image)
        image = bpy.data.images.new(name, int(size[0]), int(size[1]), alpha=True)
    image.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())  # row 0 at the bottom, as Blender's
    image.update()
    if not mesh.uv_layers:
        uv = mesh.uv_layers.new(name="slice")
        for loop in mesh.loops:
            co = mesh.vertices[loop.vertex_index].co
            uv.data[loop.index].uv = ((co.x - lo[0]) / (hi[0] - lo[0]), (co.y - lo[1]) / (hi[1] - lo[1]))
    if not mesh.materials:
        mesh.materials.append(_slice_material(name))
    mesh.materials[0].node_tree.nodes["slice"].image = image
    plane_obj.display_type = "TEXTURED"


def _slice_material(name):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    tex = nodes.new("ShaderNodeTexImage")
    tex.name = "slice"
    tex.interpolation = "Closest"  # voxels, not a blur of them
    emit = nodes.new("ShaderNodeEmission")
    out = nodes.new("ShaderNodeOutputMaterial")
    links.new(tex.outputs["Color"], emit.inputs["Color"])
    links.new(emit.outputs["Emission"], out.inputs["Surface"])
    return mat


def add_contour(context, plane_obj, side, control_points):
    """Contour `side` (A/B) of the plane's muscle as a NURBS curve parented to the plane."""
    s = plane_obj.sinew_muscle
    attr = f"contour_{side.lower()}"
    old = getattr(s, attr)
    if old is not None:  # new strokes replace the contour and what was accepted of it
        bpy.data.objects.remove(old)
    name = f"{s.muscle_name} contour {side}"
    curve = bpy.data.curves.new(name, "CURVE")
    curve.dimensions = "3D"
    _set_nurbs(curve, [(x, y, 0.0, 1.0) for x, y in control_points])
    obj = bpy.data.objects.new(name, curve)
    obj.parent = plane_obj  # identity parent inverse: curve space is the plane's (s, t)
    obj.show_in_front = True  # drawn over the plane's slice, like the plane over the CT
    obj["sinew_contour"] = side
    for c in plane_obj.users_collection:
        c.objects.link(obj)
    setattr(s, attr, obj)
    return obj


def muscle_entry(plane_obj, ct_obj):
    """The session's `muscles` entry for the plane's muscle: its contours read back from the
    curves (world, so moving a curve object counts) in plane coordinates."""
    s = plane_obj.sinew_muscle
    plane = plane_of(plane_obj, ct_obj)
    to_mm = _to_mm(ct_obj)
    contours = []
    for c in (s.contour_a, s.contour_b):
        world = [to_mm @ c.matrix_world @ Vector(co[:3]) for co in _control_points(c)]
        contours.append({"control_points": [plane.to_plane(np.array(w)).tolist() for w in world]})
    return {
        "name": s.muscle_name,
        "plane": {"origin": plane.origin.tolist(), "u": plane.u.tolist(), "v": plane.v.tolist()},
        "contours": contours,
        "stations": s.stations, "fiber_count": s.fiber_count, "thickness": s.thickness,
        "fiber_extent": s.fiber_extent,
        "tendon": {"mode": s.tendon_mode, "fraction": s.tendon_fraction, "taper_radius": s.taper_radius},
        "allowed_regions": [s.region_id],
        **json.loads(plane_obj.get(SESSION_KEYS, "{}")),
    }


def slicing_planes(scene):
    return [o for o in scene.objects if o.sinew_muscle.is_slicing_plane]


def scene_muscles(scene, ct_obj):
    """The session's `muscles` (one entry per slicing plane with both contours) and its
    `muscle_volume` (one for all: the first plane's settings), as a dict to merge."""
    planes = [o for o in slicing_planes(scene)
              if o.sinew_muscle.contour_a is not None and o.sinew_muscle.contour_b is not None]
    if not planes:
        return {}
    first = planes[0].sinew_muscle
    return {"muscles": [muscle_entry(o, ct_obj) for o in planes],
            "muscle_volume": {"upsample": first.upsample, "line_width_voxels": first.line_width_voxels}}


def remove_muscle(plane_obj):
    """A slicing plane and all its muscle owns: contours, muscle volume, fiber preview and
    slice (each of these objects owns its data, the plane its material and image)."""
    s = plane_obj.sinew_muscle
    ids = {plane_obj, plane_obj.data}
    for obj in (s.contour_a, s.contour_b, s.volume_object, s.fibers_object):
        if obj is not None:
            ids |= {obj, obj.data}
    for mat in plane_obj.data.materials:
        if mat is not None:
            ids.add(mat)
            tex = mat.node_tree.nodes.get("slice")
            if tex is not None and tex.image is not None:
                ids.add(tex.image)
    bpy.data.batch_remove(ids)


def session_muscle_specs(session, volume):
    """The native MuscleSpec of each of a session's `muscles` (strokes fitted as the native
    modeling does), None without `muscles`; raises on a bad entry before anything changes."""
    if "muscles" not in session:
        return None
    return [modeling.build_muscle(entry, i, volume, session.get("regions", []))
            for i, entry in enumerate(session["muscles"])]


def muscles_into_scene(context, session, ct_obj, specs):
    """A session's muscles (`specs` from session_muscle_specs) as slicing planes with their
    contour curves, replacing the scene's; None (no `muscles`) leaves the scene's alone.
    Muscles are built on demand."""
    if specs is None:
        return
    scene = context.scene
    for o in slicing_planes(scene):
        remove_muscle(o)
    ids = region_ids(scene)
    for entry, spec in zip(session["muscles"], specs):
        plane = spec.contour_a.plane
        cps = [np.asarray(c.curve.control_points) for c in (spec.contour_a, spec.contour_b)]
        every = np.vstack(cps)
        margin = 0.1 * (every.max(axis=0) - every.min(axis=0)).max()
        allowed = entry.get("allowed_regions", ["muscle"])
        first = allowed[0] if allowed else "muscle"
        region_id = ids.get(first, first if isinstance(first, int) else 0)
        obj = add_plane_object(context, ct_obj, plane, every.min(axis=0) - margin, every.max(axis=0) + margin,
                               region_id, spec.name)
        s = obj.sinew_muscle
        s.stations, s.fiber_count, s.thickness, s.fiber_extent = (spec.stations, spec.fiber_count, spec.thickness,
                                                                   spec.fiber_extent)
        s.tendon_mode, s.tendon_fraction, s.taper_radius = spec.tendon.mode, spec.tendon.fraction, spec.tendon.taper_radius
        grid = session.get("muscle_volume", {})
        s.upsample = int(grid.get("upsample", s.upsample))
        s.line_width_voxels = float(grid.get("line_width_voxels", s.line_width_voxels))
        for side, cp in zip("AB", cps):
            add_contour(context, obj, side, cp)
        # What the panel does not hold comes back when the session is saved again.
        obj[SESSION_KEYS] = json.dumps({k: entry[k] for k in ("allowed_regions", "on_collision") if k in entry})
        try:
            show_slice(context, obj, ct_obj)
        except SinewError:
            obj.display_type = "WIRE"  # not classified yet: Update slice after classifying


def _select_only(context, obj):
    """The new plane becomes what the Model panel works on."""
    for o in context.selected_objects:
        o.select_set(False)
    obj.select_set(True)
    context.view_layer.objects.active = obj


def _no_plane(op):
    op.report({"ERROR"}, "Sinew: select a slicing plane (add one from the Model panel)")
    return {"CANCELLED"}


def _plane_with_contours(op, context):
    """(slicing plane, CT) whose two contours are usable curves, or None after telling why."""
    plane_obj, ct = slicing_plane(context), find_ct(context)
    if plane_obj is None or ct is None:
        _no_plane(op)
        return None
    s = plane_obj.sinew_muscle
    if s.contour_a is None or s.contour_b is None:
        op.report({"ERROR"}, "Sinew: the slicing plane has no contours yet (Contours from strokes)")
        return None
    try:
        _control_points(s.contour_a), _control_points(s.contour_b)
    except SinewError as e:
        op.report({"ERROR"}, f"Sinew: {e}")
        return None
    return plane_obj, ct


class SINEW_OT_add_slicing_plane(bpy.types.Operator):
    """Add a slicing plane through the muscle component near a point (the 3D cursor), along its long axis"""

    bl_idname = "sinew.add_slicing_plane"
    bl_label = "Add slicing plane"
    bl_options = {"REGISTER", "UNDO"}

    region: bpy.props.StringProperty(name="Region", default="",
                                     description="Region the muscle lies in; empty: 'muscle', else the active region")
    point: bpy.props.FloatVectorProperty(name="Point", subtype="XYZ", unit="LENGTH", size=3,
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

    def execute(self, context):
        scene = context.scene
        ct = find_ct(context)
        if ct is None:
            self.report({"ERROR"}, "Sinew: no CT volume in the scene")
            return {"CANCELLED"}
        if not self.properties.is_property_set("point"):
            self.point = scene.cursor.location
        try:
            name, rid = self._region(scene)
            labels = label_object.label_volume(scene, ct)
            ids = region_ids(scene)
            point_mm = np.array(_to_mm(ct) @ Vector(self.point))
            ctx = region_context(labels, rid, point_mm, ids.get("bone", -1), ids.get("skin", -1))
        except (SinewError, ValueError) as e:
            self.report({"ERROR"}, f"Sinew: no slicing plane: {e}")
            return {"CANCELLED"}
        obj = add_plane_object(context, ct, ctx.plane, ctx.box_min, ctx.box_max, rid, name)
        try:
            show_slice(context, obj, ct)
        except SinewError as e:
            self.report({"WARNING"}, f"Sinew: the plane shows no slice: {e}")
        space = context.space_data
        if space is not None and space.type == "VIEW_3D" and space.shading.type == "SOLID":
            space.shading.color_type = "TEXTURE"  # Solid shading shows the slice only so
        _select_only(context, obj)
        self.report({"INFO"}, f"Sinew: slicing plane through {ctx.voxel_count} {name} voxels, "
                              f"{ctx.box_max[0] - ctx.box_min[0]:.0f} mm along the long axis")
        return {"FINISHED"}


class SINEW_OT_update_slice(bpy.types.Operator):
    """Paint again what the slicing plane cuts (after re-classifying or editing the transfer function; moves repaint by themselves)"""

    bl_idname = "sinew.update_slice"
    bl_label = "Update slice"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        plane_obj, ct = slicing_plane(context), find_ct(context)
        if plane_obj is None or ct is None:
            return _no_plane(self)
        try:
            show_slice(context, plane_obj, ct)
        except SinewError as e:
            self.report({"ERROR"}, f"Sinew: cannot show the slice: {e}")
            return {"CANCELLED"}
        return {"FINISHED"}


def _copy_settings(src, dst):
    for key in src.bl_rna.properties.keys():
        if key not in ("rna_type", "name", "contour_a", "contour_b", "volume_object", "fibers_object"):
            setattr(dst, key, getattr(src, key))


class SINEW_OT_clone_muscle(bpy.types.Operator):
    """Copy the slicing plane's muscle: a new plane with copies of its contours and settings (move it, then build)"""

    bl_idname = "sinew.clone_muscle"
    bl_label = "Clone muscle"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        plane_obj, ct = slicing_plane(context), find_ct(context)
        if plane_obj is None or ct is None:
            return _no_plane(self)
        src = plane_obj.sinew_muscle
        contours = [(side, c) for side, c in (("A", src.contour_a), ("B", src.contour_b)) if c is not None]
        try:
            points = {side: [p[:2] for p in _control_points(c)] for side, c in contours}
        except SinewError as e:
            self.report({"ERROR"}, f"Sinew: cannot clone {src.muscle_name}: {e}")
            return {"CANCELLED"}
        mesh = plane_obj.data.copy()
        mesh.materials.clear()  # the clone paints its own slice
        clone = _plane_object(mesh, plane_obj.matrix_world, plane_obj.users_collection)
        _copy_settings(src, clone.sinew_muscle)
        names = {o.sinew_muscle.muscle_name for o in slicing_planes(context.scene)}
        n = 2
        while f"{src.muscle_name} {n}" in names:
            n += 1
        clone.sinew_muscle.muscle_name = f"{src.muscle_name} {n}"
        for side, c in contours:
            copy = add_contour(context, clone, side, points[side])
            copy.matrix_local = c.matrix_local  # a contour object moved on its plane stays so
        if SESSION_KEYS in plane_obj:
            clone[SESSION_KEYS] = plane_obj[SESSION_KEYS]
        try:
            show_slice(context, clone, ct)
        except SinewError:
            pass  # an outline until classified
        _select_only(context, clone)
        self.report({"INFO"}, f"Sinew: {clone.sinew_muscle.muscle_name} cloned from {src.muscle_name}: move it, then build")
        return {"FINISHED"}


class SINEW_OT_delete_muscle(bpy.types.Operator):
    """Delete the slicing plane's muscle: the plane, its contours, its muscle volume, fiber preview and slice"""

    bl_idname = "sinew.delete_muscle"
    bl_label = "Delete muscle"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        plane_obj = slicing_plane(context)
        if plane_obj is None:
            return _no_plane(self)
        name = plane_obj.sinew_muscle.muscle_name
        remove_muscle(plane_obj)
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

    def invoke(self, context, event):
        found = _plane_with_contours(self, context)
        if found is None:
            return {"CANCELLED"}
        plane_obj, ct = found
        try:
            self.labels = label_object.label_volume(context.scene, ct)
            self.ct_volume = io.cached_volume(ct.sinew_ct.source)
        except (SinewError, OSError) as e:
            self.report({"ERROR"}, f"Sinew: cannot edit: {e}")
            return {"CANCELLED"}
        # By name: an undo step while editing re-reads the objects (see marks.py).
        self.plane_name, self.ct_name = plane_obj.name, ct.name
        self.dragging = None  # (contour index, point index, position before the drag)
        context.window_manager.modal_handler_add(self)
        self._status(context, "drag a control point of a contour")
        return {"RUNNING_MODAL"}

    def _status(self, context, text):
        context.workspace.status_text_set(f"Sinew contours — {text}   LMB drag: move a control point   Esc/RMB: done")

    def _objects(self):
        plane_obj = bpy.data.objects.get(self.plane_name)
        s = plane_obj.sinew_muscle
        return plane_obj, bpy.data.objects.get(self.ct_name), (s.contour_a, s.contour_b)

    def _pick(self, region, rv3d, x, y):
        """The control point (contour, index) nearest the mouse within PICK_PX, or None."""
        best, best_d = None, self.PICK_PX
        for ci, c in enumerate(self._objects()[2]):
            for pi, p in enumerate(c.data.splines[0].points):
                co = view3d_utils.location_3d_to_region_2d(region, rv3d, c.matrix_world @ p.co.xyz)
                if co is not None and (co - Vector((x, y))).length <= best_d:
                    best, best_d = (ci, pi), (co - Vector((x, y))).length
        return best

    def _move(self, context, region, rv3d, x, y):
        plane_obj, ct, contours = self._objects()
        ci, pi, _ = self.dragging
        c = contours[ci]
        # Where the mouse ray meets the contour's plane (its local z = 0).
        inv = c.matrix_world.inverted()
        o = inv @ view3d_utils.region_2d_to_origin_3d(region, rv3d, (x, y))
        d = inv.to_3x3() @ view3d_utils.region_2d_to_vector_3d(region, rv3d, (x, y))
        if abs(d.z) < 1e-9:
            return
        hit = o - d * (o.z / d.z)
        point = c.data.splines[0].points[pi]
        before = tuple(point.co)
        point.co = (hit.x, hit.y, 0.0, before[3])
        try:
            ok, why = modeling.check_edit(muscle_entry(plane_obj, ct), ci, pi, self.ct_volume, self.labels,
                                          region_ids(context.scene))
        except (SinewError, ValueError) as e:
            ok, why = False, str(e)
        if not ok:
            point.co = before  # refused: the point stays where the muscle still fits
            self._status(context, f"refused: {why}")
        else:
            self._status(context, f"contour {'AB'[ci]} point {pi}")

    def modal(self, context, event):
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            if self.dragging is not None:  # a drag given up: back where it started
                ci, pi, start = self.dragging
                self._objects()[2][ci].data.splines[0].points[pi].co = start
            context.workspace.status_text_set(None)
            return {"FINISHED"}
        view = viewport_under_mouse(context, event)
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            if view is None:
                return {"PASS_THROUGH"}
            area, region, rv3d = view
            picked = self._pick(region, rv3d, event.mouse_x - region.x, event.mouse_y - region.y)
            if picked is None:
                return {"PASS_THROUGH"}  # not on a control point: the viewport's
            ci, pi = picked
            self.dragging = (ci, pi, tuple(self._objects()[2][ci].data.splines[0].points[pi].co))
            return {"RUNNING_MODAL"}
        if event.type == "MOUSEMOVE" and self.dragging is not None and view is not None:
            area, region, rv3d = view
            self._move(context, region, rv3d, event.mouse_x - region.x, event.mouse_y - region.y)
            area.tag_redraw()
            return {"RUNNING_MODAL"}
        if event.type == "LEFTMOUSE" and event.value == "RELEASE" and self.dragging is not None:
            self.dragging = None
            bpy.ops.ed.undo_push(message="Move Sinew contour point")
            return {"RUNNING_MODAL"}
        return {"PASS_THROUGH"}

    def cancel(self, context):
        if context.workspace is not None:
            context.workspace.status_text_set(None)


class SINEW_OT_contours_from_strokes(bpy.types.Operator):
    """Fit the last two strokes drawn (annotations or the active Grease Pencil object) as the muscle's contours on the slicing plane"""

    bl_idname = "sinew.contours_from_strokes"
    bl_label = "Contours from strokes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        plane_obj, ct = slicing_plane(context), find_ct(context)
        if plane_obj is None or ct is None:
            return _no_plane(self)
        strokes = drawn_strokes(context)
        if len(strokes) < 2:
            self.report({"ERROR"}, f"Sinew: draw two strokes on the slicing plane first (found {len(strokes)}), "
                                   "one along each side of the muscle")
            return {"CANCELLED"}
        plane, to_mm = plane_of(plane_obj, ct), np.array(_to_mm(ct))
        n_ctrl = plane_obj.sinew_muscle.control_points
        try:
            contours = [fit_contour(plane, pts @ to_mm[:3, :3].T + to_mm[:3, 3], n_ctrl, f"stroke {side}")
                        for side, pts in zip("AB", strokes[-2:])]
        except (SinewError, ValueError) as e:
            self.report({"ERROR"}, f"Sinew: cannot fit the contours: {e}")
            return {"CANCELLED"}
        for side, c in zip("AB", contours):
            add_contour(context, plane_obj, side, c.curve.control_points)
        self.report({"INFO"}, "Sinew: contours with {} and {} control points; edit them, then Build muscle".format(
            *(len(c.curve.control_points) for c in contours)))
        return {"FINISHED"}


class SINEW_OT_build_muscle(bpy.types.Operator):
    """Build the muscle from the slicing plane's contours (shape, fibers, muscle volume); an edit that pushes it out of its region is refused"""

    bl_idname = "sinew.build_muscle"
    bl_label = "Build muscle"
    bl_options = {"REGISTER", "UNDO"}

    def _refuse(self, plane_obj, why):
        """Puts every contour back to its last accepted control points."""
        s = plane_obj.sinew_muscle
        restored = [c for c in (s.contour_a, s.contour_b) if ACCEPTED in c and isinstance(c.data, bpy.types.Curve)]
        for c in restored:
            _set_nurbs(c.data, json.loads(c[ACCEPTED]))
        back = "; the contours are back where they were last accepted" if restored else ""
        self.report({"ERROR"}, f"Sinew: muscle refused: {why}{back}")
        return {"CANCELLED"}

    def execute(self, context):
        plane_obj, ct = slicing_plane(context), find_ct(context)
        if plane_obj is None or ct is None:
            return _no_plane(self)
        s = plane_obj.sinew_muscle
        if s.contour_a is None or s.contour_b is None:  # a broken contour is refused (and restored) below
            self.report({"ERROR"}, "Sinew: the slicing plane has no contours yet (Contours from strokes)")
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, 2)
        try:
            return self._build(context, plane_obj, ct)
        finally:
            wm.progress_end()

    def _build(self, context, plane_obj, ct):
        scene, s = context.scene, plane_obj.sinew_muscle
        try:
            ct_volume = io.cached_volume(ct.sinew_ct.source)
            labels = label_object.label_volume(scene, ct)
        except (SinewError, OSError) as e:
            self.report({"ERROR"}, f"Sinew: cannot build the muscle: {e}")
            return {"CANCELLED"}
        context.window_manager.progress_update(1)
        # A new file for every build: Ctrl+Z gives the volume object its previous file back,
        # which must still hold the previous muscle.
        vdb = ct_object.new_cache_path(f"{bpy.path.clean_name(plane_obj.name)}_muscle")
        try:
            result = modeling.model_muscle(muscle_entry(plane_obj, ct), ct_volume, labels, region_ids(scene), vdb,
                                           {"upsample": s.upsample, "line_width_voxels": s.line_width_voxels})
        except (SinewError, ValueError) as e:
            return self._refuse(plane_obj, e)
        for c in (s.contour_a, s.contour_b):
            c[ACCEPTED] = json.dumps(_control_points(c))
        s.fibers_object = muscle_object.show_fibers(context, s.fibers_object, result["fibers"],
                                                    f"{s.muscle_name} fibers", ct)
        s.volume_object = muscle_object.show_muscle(context, s.volume_object, vdb,
                                                    min(ct.sinew_ct.spacing) / s.upsample,
                                                    f"{s.muscle_name} volume", ct)
        m, v = result["muscle"], result["muscle_volume"]
        self.report({"INFO"}, f"Sinew: {m['name']}: {m['fiber_count']} fibers, {m['axis_length_mm']:.0f} mm long, "
                              f"{v['active_voxels']} voxels")
        return {"FINISHED"}


CLASSES = (SINEW_OT_add_slicing_plane, SINEW_OT_update_slice, SINEW_OT_contours_from_strokes,
           SINEW_OT_edit_contour, SINEW_OT_build_muscle, SINEW_OT_clone_muscle, SINEW_OT_delete_muscle)

_painting = False  # show_slice's own changes must not set off the handler again


@persistent
def repaint_moved_planes(scene, depsgraph):
    """A slicing plane moved, turned or scaled shows what it cuts now, as the user drags it."""
    global _painting
    if _painting:
        return
    moved = [u.id.original for u in depsgraph.updates
             if u.is_updated_transform and isinstance(u.id, bpy.types.Object)
             and u.id.original.sinew_muscle.is_slicing_plane and u.id.original.sinew_muscle.slice_source != "NONE"]
    if not moved:
        return
    _painting = True
    try:
        for plane_obj in moved:
            try:
                show_slice(bpy.context, plane_obj)
            except SinewError:
                pass  # not classified (yet): the outline stays
            except Exception as e:  # noqa: BLE001 - a handler must not raise on every redraw
                print(f"Sinew: the slice of {plane_obj.name} was not repainted: {e}")
    finally:
        _painting = False


@persistent
def pack_slices(*_args):
    """Before a save: a generated image is stored in the .blend only when packed (packing
    on every repaint while the plane is dragged would encode a PNG each time)."""
    for obj in bpy.data.objects:
        mat = obj.data.materials[0] if obj.sinew_muscle.is_slicing_plane and obj.data.materials else None
        tex = mat.node_tree.nodes.get("slice") if mat is not None else None
        if tex is not None and tex.image is not None and (tex.image.is_dirty or not tex.image.packed_file):
            tex.image.pack()


_HANDLERS = ((bpy.app.handlers.depsgraph_update_post, repaint_moved_planes), (bpy.app.handlers.save_pre, pack_slices))
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(CLASSES)


def register():
    _register_classes()
    for handlers, fn in _HANDLERS:
        handlers.append(fn)


def unregister():
    for handlers, fn in _HANDLERS:
        if fn in handlers:
            handlers.remove(fn)
    _unregister_classes()
