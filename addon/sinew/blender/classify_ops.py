"""Classify the CT from the scene's marks, and save/load the state as a session file."""

import json
import os
import time

import bpy
from bpy_extras.io_utils import ExportHelper, ImportHelper
from mathutils import Vector

from .. import SinewError, io
from ..session import SCHEMA_VERSION, load_session
from ..transfer import SpecError, resolve_spec, transfer_function
from . import ct_object, label_object, materials, modeling_ops, regions
from .panels import find_ct


def scene_to_session(scene, ct_obj, muscles=True):
    """The interactive state as a session dict (DESIGN 9); `muscles`: with the slicing
    planes' muscles (classifying needs none of them)."""
    s = scene.sinew
    session = {
        "sinew_session": SCHEMA_VERSION,
        "volume": {"path": ct_obj.sinew_ct.source},
        "transfer_function": materials.get_transfer_function(ct_obj.active_material),
        "regions": [{"id": r.region_id, "name": r.name, "color": list(r.color), "opacity": r.opacity}
                    for r in s.regions],
        "marks": [regions.mark_to_session(m) for m in s.marks],
        "classification": {key: getattr(s, key) for key in regions.CLASSIFICATION_KEYS},
    }
    if muscles:
        session.update(modeling_ops.scene_muscles(scene, ct_obj))
    return session


def session_into_scene(context, session, base_dir):
    """Applies a session: imports its CT unless present, then regions, marks, parameters
    and muscles (slicing planes with their contours, to build again)."""
    scene = context.scene
    path = io.resolve_path(session["volume"]["path"] if isinstance(session["volume"], dict)
                           else session["volume"], base_dir)
    ct = next((o for o in scene.objects if o.type == "VOLUME" and o.sinew_ct.is_ct
               and os.path.samefile(o.sinew_ct.source, path)), None) if os.path.exists(path) else None
    tf = resolve_spec(session.get("transfer_function", "ct_muscle"))
    if ct is None:
        ct = ct_object.import_ct(context, path, tf.get("preset", "ct_muscle"))
    materials.set_transfer_function(ct.active_material, tf)
    volume = io.cached_volume(ct.sinew_ct.source)
    specs = modeling_ops.session_muscle_specs(session, volume)  # a bad muscle: nothing changed
    apply_session_state(scene, session, ct, volume)
    modeling_ops.muscles_into_scene(context, session, ct, specs)
    return ct


def apply_session_state(scene, session, ct_obj, volume):
    """A session's regions, marks and classification parameters into the scene; `volume`
    is the CT's native volume (index-space rays become world rays, marks get anchors)."""
    from .. import classification

    s = scene.sinew
    s.regions.clear()
    s.next_region_id = 1
    for r in session.get("regions", []):
        regions.add_region(scene, r["name"], r.get("color", (0.5, 0.5, 0.5)), r.get("opacity"), r["id"])
    regions.ensure_default_regions(scene)
    s.marks.clear()
    # A CT object imported a moment ago has a stale matrix_world (identity, not its 0.001
    # scale) until the view layer updates: the anchors would be in mm, drawn 1000x away.
    bpy.context.view_layer.update()
    for mk in session.get("marks", []):
        m = s.marks.add()
        m.region_id = mk["region"]
        m.pixel = mk.get("pixel", (0, 0))
        if "camera" in mk:
            m.camera_json = json.dumps(mk["camera"])
        else:
            origins, directions = classification.mark_rays(mk, volume)
            m.rays_json = json.dumps([[*o, *d] for o, d in zip(origins.tolist(), directions.tolist())])
        tf = resolve_spec(mk.get("transfer_function", session.get("transfer_function", "ct_muscle")))
        m.transfer_function_json = json.dumps(tf)
        try:
            m.anchor = ct_obj.matrix_world @ Vector(classification.mark_anchor(volume, mk, transfer_function(tf)))
        except SinewError:
            pass  # drawn at the origin; classifying will name the mark that sees nothing
    c = session.get("classification", {})
    for key in regions.CLASSIFICATION_KEYS:
        if key in c:
            setattr(s, key, c[key])


class SINEW_OT_classify(bpy.types.Operator):
    """Classify every voxel of the CT from the marks (harmonic classifier + seeded region merging)"""

    bl_idname = "sinew.classify"
    bl_label = "Classify"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from .. import classification

        scene = context.scene
        ct = find_ct(context)
        if ct is None:
            self.report({"ERROR"}, "Sinew: no CT volume in the scene to classify")
            return {"CANCELLED"}
        if not os.path.exists(ct.sinew_ct.source):
            self.report({"ERROR"}, f"Sinew: the CT file {ct.sinew_ct.source} is missing")
            return {"CANCELLED"}
        session = scene_to_session(scene, ct, muscles=False)
        wm = context.window_manager
        wm.progress_begin(0, 2)
        t = time.perf_counter()
        try:
            volume = io.cached_volume(ct.sinew_ct.source)
            wm.progress_update(1)
            labels, report = classification.classify_session(
                session, volume, transfer_function(session["transfer_function"]),
                resolve_tf=transfer_function)
            names = json.dumps([{"id": r.region_id, "name": r.name} for r in scene.sinew.regions])
            label_object.show_labels(context, ct, labels, names)
            wm.progress_update(2)
        except (SinewError, SpecError, OSError, ValueError) as e:
            self.report({"ERROR"}, f"Sinew: cannot classify: {e}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        seconds = time.perf_counter() - t
        scene.sinew.last_report = json.dumps(report)
        found = [f"{name}: {r['voxels']}" for name, r in report["regions"].items() if r["voxels"]]
        self.report({"INFO"}, f"Sinew: {len(found)} regions found ({', '.join(found)} voxels) "
                              f"in {seconds:.2f} s")
        return {"FINISHED"}


class SINEW_OT_region_add(bpy.types.Operator):
    """Add a region to the list"""

    bl_idname = "sinew.region_add"
    bl_label = "Add region"
    bl_options = {"REGISTER", "UNDO"}

    name: bpy.props.StringProperty(name="Name", default="region")
    color: bpy.props.FloatVectorProperty(name="Colour", subtype="COLOR", size=3, min=0, max=1,
                                         default=(0.5, 0.5, 0.5))

    def execute(self, context):
        r = regions.add_region(context.scene, self.name, self.color)
        context.scene.sinew.active_region_index = len(context.scene.sinew.regions) - 1
        return {"FINISHED"}


class SINEW_OT_region_remove(bpy.types.Operator):
    """Remove the active region and its marks"""

    bl_idname = "sinew.region_remove"
    bl_label = "Remove region"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        s = context.scene.sinew
        idx = s.active_region_index
        if not 0 <= idx < len(s.regions):
            return {"CANCELLED"}
        rid = s.regions[idx].region_id
        for i in reversed(range(len(s.marks))):
            if s.marks[i].region_id == rid:
                s.marks.remove(i)
        s.regions.remove(idx)
        s.active_region_index = min(idx, len(s.regions) - 1)
        label_object.update_label_colours(context.scene)
        return {"FINISHED"}


class SINEW_OT_save_session(bpy.types.Operator, ExportHelper):
    """Save the CT, transfer function, regions, marks and parameters as a session file"""

    bl_idname = "sinew.save_session"
    bl_label = "Save session"
    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        ct = find_ct(context)
        if ct is None:
            self.report({"ERROR"}, "Sinew: no CT volume in the scene")
            return {"CANCELLED"}
        try:
            io.write_json(self.filepath, scene_to_session(context.scene, ct))
        except (SinewError, OSError) as e:
            self.report({"ERROR"}, f"Sinew: session not saved: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Sinew: session saved to {self.filepath}")
        return {"FINISHED"}


class SINEW_OT_load_session(bpy.types.Operator, ImportHelper):
    """Load a session file: its CT, transfer function, regions, marks and parameters"""

    bl_idname = "sinew.load_session"
    bl_label = "Load session"
    bl_options = {"REGISTER", "UNDO"}
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        try:
            session, base = load_session(self.filepath)
            ct = session_into_scene(context, session, base)
        except (SinewError, SpecError, OSError, KeyError, TypeError, ValueError) as e:
            self.report({"ERROR"}, f"Sinew: cannot load the session: {e}")
            return {"CANCELLED"}
        context.view_layer.objects.active = ct
        self.report({"INFO"}, f"Sinew: loaded {len(context.scene.sinew.marks)} marks")
        return {"FINISHED"}


CLASSES = (SINEW_OT_classify, SINEW_OT_region_add, SINEW_OT_region_remove, SINEW_OT_save_session,
           SINEW_OT_load_session)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
