"""Classify: every voxel of the CT from the scene's marks (paper section 4)."""

import json
import os
import time

import bpy

from .. import classification, io
from ..errors import SinewError
from ..transfer import transfer_function
from . import caches, label_object
from .reporting import reported
from .scene_queries import require_ct
from .session_io import scene_to_session


class SINEW_OT_classify(bpy.types.Operator):
    """Classify every voxel of the CT from the marks (harmonic classifier + seeded region merging)"""

    bl_idname = "sinew.classify"
    bl_label = "Classify"
    bl_options = {"REGISTER", "UNDO"}

    @reported("cannot classify")
    def execute(self, context):
        scene = context.scene
        ct = require_ct(context)
        if not os.path.exists(ct.sinew_ct.source):
            raise SinewError(f"the CT file {ct.sinew_ct.source} is missing")
        session = scene_to_session(scene, ct, muscles=False)
        wm = context.window_manager
        wm.progress_begin(0, 2)
        t = time.perf_counter()
        try:
            volume = io.cached_volume(ct.sinew_ct.source)
            wm.progress_update(1)
            confidence = os.path.join(caches.cache_dir(), f"{ct.name}_confidence.vdb")
            labels, report = classification.classify_session(
                session, volume, transfer_function(session["transfer_function"]),
                resolve_tf=transfer_function, confidence_path=confidence)
            names = json.dumps([{"id": r.region_id, "name": r.name} for r in scene.sinew.regions])
            label_object.show_labels(context, ct, labels, names)
            label_object.show_confidence(context, ct, confidence)
            wm.progress_update(2)
        finally:
            wm.progress_end()
        seconds = time.perf_counter() - t
        scene.sinew.last_report = json.dumps(report)
        found = [f"{name}: {r['voxels']}" for name, r in report["regions"].items() if r["voxels"]]
        self.report({"INFO"}, f"Sinew: {len(found)} regions found ({', '.join(found)} voxels) "
                              f"in {seconds:.2f} s")
        return {"FINISHED"}


CLASSES = (SINEW_OT_classify,)
