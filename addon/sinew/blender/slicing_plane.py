"""The slicing plane object (DESIGN 5): a plane mesh whose local (x, y) are the plane
coordinates (s, t) of sinew.SlicingPlane, painted with what it cuts so strokes are drawn in
context, repainted as it moves.

Coordinates: the CT object maps the CT's world millimetres to Blender; a contour curve
parented to the plane with an identity local matrix holds (s, t) as control points."""

import bpy
import numpy as np
from bpy.app.handlers import persistent
from mathutils import Matrix

from .. import SlicingPlane, io, sample_plane
from ..errors import REPORTED, SinewError
from ..transfer import transfer_function
from . import label_object, materials
from .ct_object import mm_to_world, world_to_mm
from .scene_queries import find_ct, slicing_planes

SLICE_BACKGROUND = (0.05, 0.05, 0.05, 1.0)  # outside the volume, unclassified, transparent


def to_mm(ct_obj):
    """Blender world -> the CT's world millimetres."""
    return world_to_mm(ct_obj)


def plane_of(plane_obj, ct_obj):
    """The SlicingPlane (world mm) of a plane object as it stands, moved, turned or scaled."""
    m = to_mm(ct_obj) @ plane_obj.matrix_world
    return SlicingPlane(np.array(m.translation), np.array(m.col[0].xyz), np.array(m.col[1].xyz))


def add_plane_object(context, ct_obj, plane, extent_min, extent_max, region_id, muscle_name):
    """A plane mesh object for `plane` (world mm), spanning plane coordinates extent_min..max."""
    (s0, t0), (s1, t1) = extent_min[:2], extent_max[:2]
    mesh = bpy.data.meshes.new("Slicing plane")
    mesh.from_pydata([(s0, t0, 0), (s1, t0, 0), (s1, t1, 0), (s0, t1, 0)], [], [(0, 1, 2, 3)])
    plane_to_mm = Matrix([(*plane.u, 0), (*plane.v, 0), (*plane.normal, 0), (*plane.origin, 1)]).transposed()
    obj = new_plane_object(mesh, mm_to_world(ct_obj) @ plane_to_mm, [context.scene.collection])
    s = obj.sinew_muscle
    s.is_slicing_plane = True
    s.region_id = region_id
    s.muscle_name = muscle_name
    return obj


def new_plane_object(mesh, matrix_world, collections):
    """The one maker of slicing-plane objects (a new plane and a clone)."""
    obj = bpy.data.objects.new("Slicing plane", mesh)
    obj.matrix_world = matrix_world
    obj.display_type = "WIRE"  # until it shows a slice
    obj.show_in_front = True  # the outline stays visible inside the CT volume
    obj.hide_render = True  # a drawing aid, not part of the picture
    for c in collections:
        c.objects.link(obj)
    scene = bpy.context.scene
    if not scene.sinew.show_slicing_planes:
        scene.sinew.show_slicing_planes = True  # the new plane is what the user works on next
    return obj


def show_planes(scene):
    """Shows or hides every slicing plane in the viewport (Show slicing planes): a plane
    painted with its slice hides the muscle built behind it."""
    hide = not scene.sinew.show_slicing_planes
    for obj in slicing_planes(scene):
        obj.hide_set(hide)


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


def try_show_slice(context, plane_obj, ct_obj=None):
    """show_slice, or the outline where there is nothing to show yet (not classified);
    returns the reason it shows none, or None."""
    try:
        show_slice(context, plane_obj, ct_obj)
    except REPORTED as e:
        plane_obj.display_type = "WIRE"
        return e
    return None


def _slice_material(name):
    mat, nodes, links = materials.node_material(name)
    tex = nodes.new("ShaderNodeTexImage")
    tex.name = "slice"
    tex.interpolation = "Closest"  # voxels, not a blur of them
    emit = nodes.new("ShaderNodeEmission")
    out = nodes.new("ShaderNodeOutputMaterial")
    links.new(tex.outputs["Color"], emit.inputs["Color"])
    links.new(emit.outputs["Emission"], out.inputs["Surface"])
    return mat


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


def select_only(context, obj):
    """The new plane becomes what the Model panel works on."""
    for o in context.selected_objects:
        o.select_set(False)
    obj.select_set(True)
    context.view_layer.objects.active = obj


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


HANDLERS = ((bpy.app.handlers.depsgraph_update_post, repaint_moved_planes), (bpy.app.handlers.save_pre, pack_slices))
