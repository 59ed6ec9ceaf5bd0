"""The CT Volume object: its VDB cache written from the native volume, shaded by the
transfer-function material, scaled from the file's millimetres to Blender's metres."""

import os

import bpy

from .. import io
from ..presets import PRESETS
from ..transfer import resolve_spec
from . import caches, materials, regions

MM_TO_M = 0.001  # one Blender unit is one metre; CT files are in millimetres


def add_ct_object(context, volume, tf_spec, name, preset="CUSTOM"):
    """Writes the Cycles VDB cache of `volume` and links a Volume object shaded by `tf_spec`."""
    vdb = caches.new_cache_path(name)
    offset = io.write_blender_ct_vdb(volume, vdb)
    data = bpy.data.volumes.new(name)
    data.filepath = vdb
    data.grids.load()
    obj = bpy.data.objects.new(name, data)
    obj.scale = (MM_TO_M,) * 3
    spacing = list(volume.spacing)
    # Densities in world space, as EEVEE's viewport uses them; Cycles' default is object space.
    data.render.space = "WORLD"
    mat = materials.create_ct_material(f"{name} CT", io.CT_GRID, tf_spec, min(spacing) * MM_TO_M, offset)
    data.materials.append(mat)
    s = obj.sinew_ct
    s.is_ct = True
    s.source = volume.source
    s.dims = volume.dims
    s.spacing = spacing
    s.value_range = volume.value_range
    s.units = volume.units
    s["preset"] = _preset_index(preset)  # raw assignment: the material already holds the spec
    context.scene.collection.objects.link(obj)
    return obj


def _preset_index(preset):
    keys = list(PRESETS) + ["CUSTOM"]
    return keys.index(preset if preset in keys else "CUSTOM")


def ct_name(path):
    return os.path.basename(os.path.normpath(path)).split(".")[0] or "CT"


def import_ct(context, path, preset):
    """Reads a CT natively, writes its VDB cache and adds the shaded Volume object."""
    wm = context.window_manager
    wm.progress_begin(0, 3)
    try:
        volume = io.load_volume(path, os.getcwd())
        wm.progress_update(1)
        obj = add_ct_object(context, volume, resolve_spec(preset), ct_name(path), preset)
        regions.ensure_default_regions(context.scene)
        wm.progress_update(3)
    finally:
        wm.progress_end()
    return obj
