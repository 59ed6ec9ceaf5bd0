"""Creating the CT Volume object and keeping its VDB cache next to the .blend."""

import atexit
import os
import shutil
import tempfile

import bpy
from bpy.app.handlers import persistent

from .. import io
from . import materials, regions

MM_TO_M = 0.001  # one Blender unit is one metre; CT files are in millimetres


def cache_dir():
    """Beside the saved .blend (<name>_sinew/), or a temporary folder while unsaved."""
    if bpy.data.filepath:
        base = os.path.splitext(bpy.data.filepath)[0]
        return base + "_sinew"
    d = _unsaved_cache_dir()
    os.makedirs(d, exist_ok=True)
    return d


def _unsaved_cache_dir():
    return os.path.join(tempfile.gettempdir(), f"sinew-unsaved-{os.getpid()}")


def new_cache_path(stem):
    """A VDB path in the cache that no file has yet (<stem>.vdb, else <stem>.001.vdb, ...):
    another object's cache, or an earlier state an undo step points at, is never overwritten."""
    vdb = os.path.join(cache_dir(), f"{stem}.vdb")
    n = 1
    while os.path.exists(vdb):
        vdb, n = os.path.join(cache_dir(), f"{stem}.{n:03d}.vdb"), n + 1
    return vdb


def load_grids(data, path):
    """Points Volume data at `path` and reads its grids again: Blender keeps the grids of a
    file rewritten under the same name unless they are unloaded first."""
    data.grids.unload()
    data.filepath = path
    data.grids.load()


def add_ct_object(context, volume, tf_spec, name, preset="CUSTOM"):
    """Writes the Cycles VDB cache of `volume` and links a Volume object shaded by `tf_spec`."""
    vdb = new_cache_path(name)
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
    from ..presets import PRESETS

    keys = list(PRESETS) + ["CUSTOM"]
    return keys.index(preset if preset in keys else "CUSTOM")


def ct_name(path):
    return os.path.basename(os.path.normpath(path)).split(".")[0] or "CT"


def import_ct(context, path, preset):
    """Reads a CT natively, writes its VDB cache and adds the shaded Volume object."""
    from ..transfer import resolve_spec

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


def is_sinew_volume(obj):
    return obj.type == "VOLUME" and bool(obj.sinew_ct.is_ct or obj.get("sinew_labels") or obj.get("sinew_muscles"))


@persistent
def copy_caches_beside_blend(*_args):
    """After a save, the VDB caches of Sinew's volumes (CT, labels, muscles) that live
    elsewhere are copied next to the .blend."""
    if not bpy.data.filepath:
        return
    target = cache_dir()
    copied = False
    for vol in bpy.data.volumes:
        if not vol.filepath:
            continue
        path = os.path.normpath(bpy.path.abspath(vol.filepath))  # saving may have made it relative
        if os.path.dirname(path) == target or not os.path.isfile(path):
            continue
        if not any(o.data == vol and is_sinew_volume(o) for o in bpy.data.objects):
            continue
        os.makedirs(target, exist_ok=True)
        dest = os.path.join(target, os.path.basename(path))
        # Copied, never moved: undo steps from before the save still point at the old file
        # (ours, removed when Blender quits) and any other file is the user's.
        shutil.copy2(path, dest)
        vol.filepath = bpy.path.relpath(dest)
        copied = True
    if copied:  # save again so the file stores the new relative paths
        bpy.ops.wm.save_mainfile()


def _remove_unsaved_cache():
    shutil.rmtree(_unsaved_cache_dir(), ignore_errors=True)


def register():
    bpy.app.handlers.save_post.append(copy_caches_beside_blend)
    atexit.register(_remove_unsaved_cache)  # the unsaved scene's caches go with the process


def unregister():
    if copy_caches_beside_blend in bpy.app.handlers.save_post:
        bpy.app.handlers.save_post.remove(copy_caches_beside_blend)
    atexit.unregister(_remove_unsaved_cache)
