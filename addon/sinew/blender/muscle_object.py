"""The muscle Volume object: muscles.vdb's fiber density shaded red, tendons white, lit
along the fibers (DESIGN 6: the diffuse term sqrt(1 - (T.L)^2) of line illumination)."""

import bpy
import numpy as np

from .. import io
from . import materials
from .caches import load_grids
from .ct_object import MM_TO_M

MUSCLE_RED = (0.75, 0.10, 0.08, 1.0)
TENDON_WHITE = (0.95, 0.93, 0.88, 1.0)
LIGHT = (0.45, -0.55, 0.70)  # a light from front-left-above, in world axes
OPACITY = 0.35  # per output voxel at full fiber weight


def add_muscle_object(context, vdb_path, voxel_size_mm, name="Muscles", units=io.DEFAULT_UNITS):
    """units: the VDB's world units (a muscles.vdb written in metres needs no scale)."""
    data = bpy.data.volumes.new(name)
    data.filepath = vdb_path
    data.render.space = "WORLD"
    data.grids.load()
    obj = bpy.data.objects.new(name, data)
    obj.scale = (MM_TO_M / io.world_scale(units),) * 3
    obj["sinew_muscles"] = True
    data.materials.append(_material(f"{name} fibers", voxel_size_mm * MM_TO_M))
    context.scene.collection.objects.link(obj)
    return obj


def show_muscle(context, obj, vdb_path, voxel_size_mm, name, ct_obj):
    """The muscle Volume object showing `vdb_path`: `obj` with its grids read again, or a new
    object placed with the CT (its grids are in the CT's millimetres) when obj is None."""
    if obj is None or obj.name not in context.scene.objects:
        obj = add_muscle_object(context, vdb_path, voxel_size_mm, name)
        obj.matrix_world = ct_obj.matrix_world
    else:
        load_grids(obj.data, vdb_path)
    return obj


def _material(name, voxel_size):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()

    def node(kind, x, y, **props):
        n = nodes.new(kind)
        n.location = (x, y)
        for k, v in props.items():
            setattr(n, k, v)
        return n

    muscle = node("ShaderNodeAttribute", -900, 200, attribute_name="muscle")
    tendon = node("ShaderNodeAttribute", -900, 0, attribute_name="tendon")
    direction = node("ShaderNodeAttribute", -900, -250, attribute_name="fiber_direction")
    # Line illumination: sqrt(1 - (T.L)^2), T the fiber tangent.
    dot = node("ShaderNodeVectorMath", -700, -250, operation="DOT_PRODUCT")
    dot.inputs[1].default_value = LIGHT
    sq = node("ShaderNodeMath", -520, -250, operation="MULTIPLY")
    one_minus = node("ShaderNodeMath", -360, -250, operation="SUBTRACT", use_clamp=True)
    one_minus.inputs[0].default_value = 1.0
    root = node("ShaderNodeMath", -200, -250, operation="SQRT")
    lit = node("ShaderNodeMath", -40, -250, operation="MULTIPLY_ADD")  # 0.25 ambient + 0.75 diffuse
    lit.inputs[1].default_value = 0.75
    lit.inputs[2].default_value = 0.25
    # Colour: red, turning white where the tendon weight takes over.
    share = node("ShaderNodeMath", -700, 50, operation="DIVIDE")
    eps = node("ShaderNodeMath", -860, 100, operation="ADD")
    eps.inputs[1].default_value = 1e-4
    mix = node("ShaderNodeMixRGB", -500, 50, blend_type="MIX")
    mix.inputs["Color1"].default_value = MUSCLE_RED
    mix.inputs["Color2"].default_value = TENDON_WHITE
    shade = node("ShaderNodeMixRGB", 150, 50, blend_type="MULTIPLY")
    shade.inputs["Fac"].default_value = 1.0
    density = node("ShaderNodeMath", -500, 250, operation="MULTIPLY")
    density.inputs[1].default_value = materials.density(OPACITY, voxel_size)
    emission = node("ShaderNodeEmission", 350, 100)
    absorption = node("ShaderNodeVolumeAbsorption", 350, -100)
    absorption.inputs["Color"].default_value = (0, 0, 0, 1)
    add = node("ShaderNodeAddShader", 550, 0)
    out = node("ShaderNodeOutputMaterial", 750, 0)

    links.new(direction.outputs["Vector"], dot.inputs[0])
    links.new(dot.outputs["Value"], sq.inputs[0])
    links.new(dot.outputs["Value"], sq.inputs[1])
    links.new(sq.outputs[0], one_minus.inputs[1])
    links.new(one_minus.outputs[0], root.inputs[0])
    links.new(root.outputs[0], lit.inputs[0])
    links.new(muscle.outputs["Fac"], eps.inputs[0])
    links.new(tendon.outputs["Fac"], share.inputs[0])
    links.new(eps.outputs[0], share.inputs[1])
    links.new(share.outputs[0], mix.inputs["Fac"])
    links.new(mix.outputs["Color"], shade.inputs["Color1"])
    links.new(lit.outputs[0], shade.inputs["Color2"])
    links.new(shade.outputs["Color"], emission.inputs["Color"])
    links.new(muscle.outputs["Fac"], density.inputs[0])
    links.new(density.outputs[0], emission.inputs["Strength"])
    links.new(density.outputs[0], absorption.inputs["Density"])
    links.new(emission.outputs[0], add.inputs[0])
    links.new(absorption.outputs[0], add.inputs[1])
    links.new(add.outputs[0], out.inputs["Volume"])
    return mat


PREVIEW_FIBERS = 120  # fibers drawn in the viewport preview: enough to see the bundle's course


def show_fibers(context, obj, bundle, name, ct_obj):
    """A curve object drawing the fiber bundle (world mm, placed with the CT): a viewport
    preview of the muscle's course, not rendered (the muscle volume is)."""
    if obj is None or obj.name not in context.scene.objects:
        curve = bpy.data.curves.new(name, "CURVE")
        curve.dimensions = "3D"
        obj = bpy.data.objects.new(name, curve)
        obj.hide_render = True
        obj.show_in_front = True
        obj.color = MUSCLE_RED
        context.scene.collection.objects.link(obj)
    obj.matrix_world = ct_obj.matrix_world
    curve = obj.data
    curve.splines.clear()
    points = bundle.points
    for f in np.unique(np.linspace(0, len(points) - 1, min(PREVIEW_FIBERS, len(points))).astype(int)):
        spline = curve.splines.new("POLY")
        spline.points.add(len(points[f]) - 1)
        spline.points.foreach_set("co", np.c_[points[f], np.ones(len(points[f]))].ravel())
    return obj
