"""The scene as a session (DESIGN 9) and back: regions, marks, classification parameters
and the slicing planes' muscles. Saving, loading and the batch run share these."""

import json
import os

import bpy
import numpy as np
from mathutils import Vector

from .. import classification, io, modeling
from ..errors import SinewError
from ..session import SCHEMA_VERSION
from ..transfer import resolve_spec, transfer_function
from . import contours, ct_object, marks, materials, regions, slicing_plane
from .properties import CLASSIFICATION_KEYS
from .scene_queries import region_ids, slicing_planes

SESSION_KEYS = "sinew_session_keys"  # a loaded muscle entry's keys the panel has no field for (JSON)


def muscle_entry(plane_obj, ct_obj):
    """The session's `muscles` entry for the plane's muscle: its contours read back from the
    curves (world, so moving a curve object counts) in plane coordinates."""
    s = plane_obj.sinew_muscle
    plane = slicing_plane.plane_of(plane_obj, ct_obj)
    m = slicing_plane.to_mm(ct_obj)
    points = []
    for c in contours.require_contours(plane_obj):
        world = [m @ c.matrix_world @ Vector(co[:3]) for co in contours.control_points(c)]
        points.append({"control_points": [plane.to_plane(np.array(w)).tolist() for w in world]})
    return {
        "name": s.muscle_name,
        "plane": {"origin": plane.origin.tolist(), "u": plane.u.tolist(), "v": plane.v.tolist()},
        "contours": points,
        "shape": s.shape, "stations": s.stations, "fiber_count": s.fiber_count, "thickness": s.thickness,
        "fiber_extent": s.fiber_extent,
        "tendon": {"mode": s.tendon_mode, "fraction": s.tendon_fraction, "taper_radius": s.taper_radius},
        "allowed_regions": [s.region_id],
        **json.loads(plane_obj.get(SESSION_KEYS, "{}")),
    }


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
        "marks": [marks.mark_to_session(m) for m in s.marks],
        "classification": {key: getattr(s, key) for key in CLASSIFICATION_KEYS},
    }
    if muscles:
        session.update(scene_muscles(scene, ct_obj))
    return session


def session_muscle_specs(session, volume):
    """The native MuscleSpec of each of a session's `muscles` (strokes fitted as the native
    modeling does), None without `muscles`; raises on a bad entry before anything changes."""
    if "muscles" not in session:
        return None
    return [modeling.build_muscle(entry, i, volume) for i, entry in enumerate(session["muscles"])]


def muscles_into_scene(context, session, ct_obj, specs):
    """A session's muscles (`specs` from session_muscle_specs) as slicing planes with their
    contour curves, replacing the scene's; None (no `muscles`) leaves the scene's alone.
    Muscles are built on demand."""
    if specs is None:
        return
    scene = context.scene
    for o in slicing_planes(scene):
        slicing_plane.remove_muscle(o)
    ids = region_ids(scene)
    for entry, spec in zip(session["muscles"], specs):
        plane = spec.contour_a.plane
        cps = [np.asarray(c.curve.control_points) for c in (spec.contour_a, spec.contour_b)]
        every = np.vstack(cps)
        margin = 0.1 * (every.max(axis=0) - every.min(axis=0)).max()
        allowed = entry.get("allowed_regions", ["muscle"])
        first = allowed[0] if allowed else "muscle"
        region_id = ids.get(first, first if isinstance(first, int) else 0)
        obj = slicing_plane.add_plane_object(context, ct_obj, plane, every.min(axis=0) - margin,
                                             every.max(axis=0) + margin, region_id, spec.name)
        s = obj.sinew_muscle
        s.shape, s.stations, s.fiber_count, s.thickness, s.fiber_extent = (spec.shape, spec.stations, spec.fiber_count,
                                                                            spec.thickness, spec.fiber_extent)
        s.tendon_mode, s.tendon_fraction, s.taper_radius = spec.tendon.mode, spec.tendon.fraction, spec.tendon.taper_radius
        grid = session.get("muscle_volume", {})
        s.upsample = int(grid.get("upsample", s.upsample))
        s.line_width_voxels = float(grid.get("line_width_voxels", s.line_width_voxels))
        for side, cp in zip("AB", cps):
            contours.add_contour(context, obj, side, cp)
        # What the panel does not hold comes back when the session is saved again.
        obj[SESSION_KEYS] = json.dumps({k: entry[k] for k in ("allowed_regions", "walls", "fit", "on_collision")
                                        if k in entry})
        slicing_plane.try_show_slice(context, obj, ct_obj)  # not classified yet: Update slice after classifying


def apply_session_state(scene, session, ct_obj, volume):
    """A session's regions, marks and classification parameters into the scene; `volume`
    is the CT's native volume (index-space rays become world rays, marks get anchors)."""
    s = scene.sinew
    s.regions.clear()
    s.next_region_id = 1
    for r in session.get("regions", []):
        regions.add_region(scene, r.get("name", f"region {r['id']}"), r.get("color", (0.5, 0.5, 0.5)),
                           r.get("opacity"), r["id"])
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
            anchor = classification.mark_anchor(volume, mk, transfer_function(tf))
            m.anchor = ct_object.mm_to_world(ct_obj) @ Vector(anchor)
        except SinewError:
            pass  # drawn at the origin; classifying will name the mark that sees nothing
    s.active_mark_index = len(s.marks) - 1  # the newest ringed, as after a click
    c = session.get("classification", {})
    for key in CLASSIFICATION_KEYS:
        if key in c:
            setattr(s, key, c[key])


def session_into_scene(context, session, base_dir):
    """Applies a session (checked by sinew.session.load_session): imports its CT unless
    present, then regions, marks, parameters and muscles (slicing planes with their
    contours, to build again)."""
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
    specs = session_muscle_specs(session, volume)  # a bad muscle: nothing changed
    apply_session_state(scene, session, ct, volume)
    muscles_into_scene(context, session, ct, specs)
    return ct
