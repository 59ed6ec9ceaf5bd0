"""Where Sinew's VDB caches live (beside the saved .blend, in <name>_sinew/, or in a
temporary folder while unsaved) and how they follow a save."""

import os
import shutil
import tempfile

import bpy
from bpy.app.handlers import persistent

from .scene_queries import is_sinew_volume


def cache_dir():
    """Beside the saved .blend (<name>_sinew/), or a temporary folder while unsaved."""
    if bpy.data.filepath:
        return os.path.splitext(bpy.data.filepath)[0] + "_sinew"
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


@persistent
def copy_caches_beside_blend(*_args):
    """After a save, the VDB caches of Sinew's volumes (CT, labels, confidence, muscles) that live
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


def remove_unsaved_cache():
    """At exit: the unsaved scene's caches go with the process."""
    shutil.rmtree(_unsaved_cache_dir(), ignore_errors=True)


HANDLERS = ((bpy.app.handlers.save_post, copy_caches_beside_blend),)
