"""The label Volume object beside the CT: one colour per region, from the region list."""

import os

import bpy

from .. import _native
from . import ct_object

LABEL_GRID = "label"
RAMP = "Sinew Region Colours"
LABEL_ALPHA = 0.35  # opacity per voxel of a labeled voxel


def label_material(name):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_name = LABEL_GRID
    attr.location = (-700, 0)
    scale = nodes.new("ShaderNodeMath")
    scale.operation = "DIVIDE"
    scale.inputs[1].default_value = 255.0
    scale.location = (-520, 0)
    ramp = nodes.new("ShaderNodeValToRGB")
    ramp.name = ramp.label = RAMP
    ramp.color_ramp.interpolation = "CONSTANT"
    ramp.location = (-340, 0)
    emission = nodes.new("ShaderNodeEmission")
    emission.location = (0, 100)
    absorption = nodes.new("ShaderNodeVolumeAbsorption")
    absorption.inputs["Color"].default_value = (0, 0, 0, 1)
    absorption.location = (0, -100)
    add = nodes.new("ShaderNodeAddShader")
    add.location = (200, 0)
    out = nodes.new("ShaderNodeOutputMaterial")
    out.location = (400, 0)
    links.new(attr.outputs["Fac"], scale.inputs[0])
    links.new(scale.outputs[0], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], emission.inputs["Color"])
    links.new(ramp.outputs["Alpha"], emission.inputs["Strength"])
    links.new(ramp.outputs["Alpha"], absorption.inputs["Density"])
    links.new(emission.outputs[0], add.inputs[0])
    links.new(absorption.outputs[0], add.inputs[1])
    links.new(add.outputs[0], out.inputs["Volume"])
    return mat


def update_label_colours(scene):
    """Rewrites every label material's ramp from the region list (no re-classification)."""
    regions = sorted(scene.sinew.regions, key=lambda r: r.region_id)
    for obj in scene.objects:
        if obj.type != "VOLUME" or not obj.get("sinew_labels") or not obj.active_material:
            continue
        ramp = obj.active_material.node_tree.nodes[RAMP].color_ramp
        elements = ramp.elements
        while len(elements) > 1:
            elements.remove(elements[-1])
        elements[0].position = 0.0
        elements[0].color = (0, 0, 0, 0)
        # Constant ramp: id j occupies [(j - 0.5) / 255, (j + 0.5) / 255).
        for r in regions:
            elements.new((r.region_id - 0.5) / 255.0).color = (*r.color, LABEL_ALPHA)
            elements.new((r.region_id + 0.5) / 255.0).color = (0, 0, 0, 0)


def show_labels(context, ct_obj, label_volume, region_names):
    """Writes the label volume to the cache and shows it beside the CT (replacing an old one)."""
    scene = context.scene
    name = f"{ct_obj.name} labels"
    path = os.path.join(ct_object.cache_dir(), f"{ct_obj.name}_labels.vdb")
    _native.write_vdb(path, [(LABEL_GRID, label_volume, 0.0, False)],
                      {"generator": "sinew", "regions": region_names})
    obj = next((o for o in scene.objects if o.get("sinew_labels") == ct_obj.name), None)
    if obj is None:
        data = bpy.data.volumes.new(name)
        obj = bpy.data.objects.new(name, data)
        obj["sinew_labels"] = ct_obj.name
        obj.matrix_world = ct_obj.matrix_world
        data.materials.append(label_material(f"{name} colours"))
        scene.collection.objects.link(obj)
    obj.data.grids.unload()  # the file may have been rewritten under the same name
    obj.data.filepath = path
    obj.data.grids.load()
    update_label_colours(scene)
    return obj
