"""The classification stage (paper section 4) for the Python API and the session file.

Orchestration only: marks (session dicts) become world rays, a native ``Classification``
samples them under their transfer functions, classifies the unlabeled points with the
harmonic classifier and grows them by seeded statistical region merging. Every numeric step
is native; this module converts, checks and reports.
"""

import json
import os
import time

import numpy as np

from . import exports, io
from ._native import Classification, Volume, camera_rays, index_rays_to_world, sample_ray, write_vdb
from .errors import SinewError
from .fields import vec3 as _vec3
from .parameters import CLASSIFICATION

# The session file's "classification" keys are the native classifier's parameters (see
# Classification.configure, which checks them); their defaults are its own.


def _index_point_to_world(volume, p):
    A = np.asarray(volume.index_to_world)
    return A[:3, :3] @ p + A[:3, 3]


def mark_rays(mark, volume, brush_radius_px=CLASSIFICATION["brush_radius_px"], field="mark"):
    """World rays (origins, directions) of a session mark: a bare ray or a pixel + camera."""
    if not isinstance(mark, dict):
        raise SinewError(f"{field}: must be an object")
    if "rays" in mark:  # explicit world rays, as the Blender viewport casts them
        rays = mark["rays"]
        if not isinstance(rays, list) or not rays:
            raise SinewError(f"{field}.rays: must be a non-empty list of {{origin, direction}}")
        o = np.array([_vec3(r.get("origin"), f"{field}.rays[{i}].origin") for i, r in enumerate(rays)])
        d = np.array([_vec3(r.get("direction"), f"{field}.rays[{i}].direction") for i, r in enumerate(rays)])
        return o, d
    if "ray" in mark:
        ray = mark["ray"]
        o = _vec3(ray.get("origin"), f"{field}.ray.origin")[None, :]
        d = _vec3(ray.get("direction"), f"{field}.ray.direction")[None, :]
        space = ray.get("space", "world")
        if space == "index":
            return index_rays_to_world(volume, o, d)
        if space != "world":
            raise SinewError(f"{field}.ray.space: must be 'world' or 'index', got {space!r}")
        return o, d
    if "pixel" in mark and "camera" in mark:
        cam = mark["camera"]
        origin = _vec3(cam.get("origin"), f"{field}.camera.origin")
        look_at = _vec3(cam.get("look_at"), f"{field}.camera.look_at")
        up = _vec3(cam.get("up", [0, 0, 1]), f"{field}.camera.up")
        space = cam.get("space", "world")
        if space == "index":
            origin, look_at = _index_point_to_world(volume, origin), _index_point_to_world(volume, look_at)
            up = np.asarray(volume.index_to_world)[:3, :3] @ up
        elif space != "world":
            raise SinewError(f"{field}.camera.space: must be 'world' or 'index', got {space!r}")
        pixel = mark["pixel"]
        if not (isinstance(pixel, (list, tuple)) and len(pixel) == 2):
            raise SinewError(f"{field}.pixel: must be [x, y]")
        size = cam.get("size", [800, 800])
        radius = mark.get("brush_radius_px", brush_radius_px)
        return camera_rays(cam.get("type", "PERSP"), origin, look_at, up,
                           fov_deg=float(cam.get("fov_deg", 30.0)),
                           ortho_scale=float(cam.get("ortho_scale", 1.0)),
                           size=[int(size[0]), int(size[1])], pixel=[float(pixel[0]), float(pixel[1])],
                           radius_px=float(radius))
    raise SinewError(f"{field}: needs 'ray', 'rays', or 'pixel' and 'camera'")


def mark_anchor(volume, mark, transfer_function):
    """The world point where the mark's central ray first meets visible tissue (where a
    viewport draws the mark); raises SinewError when the ray sees nothing of the volume."""
    origins, directions = mark_rays(mark, volume, brush_radius_px=0)
    r = sample_ray(volume, transfer_function, origins[0], directions[0])
    if not r["hit"]:
        raise SinewError("the click is outside the CT's box")
    if not r["voxels"]:
        raise SinewError("the mark's ray sees nothing of the volume under this transfer function")
    return _voxel_to_world(volume, r["voxels"][0])


def _voxel_to_world(volume, linear_index):
    i, j, k = np.unravel_index(linear_index, tuple(volume.dims), order="F")
    return _index_point_to_world(volume, np.array([i, j, k], dtype=float))


def visible_point(volume, transfer_function, origin, direction):
    """The world point a viewer sees along a world ray: the voxel of its heaviest visible
    sample (the largest compositing weight, where the transfer function makes the volume
    opaque). Raises SinewError when the ray misses the volume's box or sees nothing."""
    r = sample_ray(volume, transfer_function, origin, direction)
    if not r["hit"]:
        raise SinewError("the click is outside the CT's box")
    if not r["visible"]:
        raise SinewError("nothing is visible there under this transfer function")
    heaviest = max(r["visible"], key=lambda i: r["weights"][i])
    return _voxel_to_world(volume, r["voxels"][heaviest])


# The last native classifier, kept for the next classification of the same volume with the same
# regions and parameters: it holds the region graph (the volume cut into regions), which a click
# in Blender would otherwise recompute (seconds on a leg CT, against a fraction of a second for
# the random walk). One entry: a front end works on one CT at a time.
_LAST = {}


def _classifier(volume, ids, params):
    key = (id(volume), tuple(ids), json.dumps(params, sort_keys=True))
    if _LAST.get("key") == key and _LAST.get("volume") is volume:
        native = _LAST["native"]
        native.clear_marks()
        return native
    _LAST.clear()
    native = Classification(volume, ids, **params)
    _LAST.update(key=key, volume=volume, native=native)
    return native


def classify(volume, transfer_function, regions, marks, params=None, resolve_tf=None, with_confidence=False):
    """Classify `volume` from marks; returns ((z, y, x) uint8 labels, report dict), or with
    `with_confidence` (labels, confidence, report): confidence (z, y, x) uint8, 255 times the
    winning class probability of each voxel (method region_graph; seeded_merging: 255 where
    labeled, 0 where not).

    transfer_function: the native TransferFunction of marks without their own.
    regions: [{"id", "name", ...}]; marks: session-file marks (DESIGN section 9), each
    optionally with its own "transfer_function" spec, turned native by `resolve_tf(spec)`.
    params: the session's "classification" object.
    """
    t_start = time.perf_counter()
    p = {**CLASSIFICATION, **(params or {})}
    if not regions:
        raise SinewError("classification: no regions defined")
    try:
        ids = [int(r["id"]) for r in regions]
    except (KeyError, TypeError, ValueError):
        raise SinewError("classification: every region needs an integer 'id'") from None
    names = {int(r["id"]): r.get("name", str(r["id"])) for r in regions}
    if not marks:
        raise SinewError("classification: there are no marks (mark at least two regions)")

    native = _classifier(volume, ids, p)
    tf_index = {None: native.add_transfer_function(transfer_function)}
    summaries = []
    for i, mark in enumerate(marks):
        field = f"marks[{i}]"
        region = mark.get("region") if isinstance(mark, dict) else None
        if not isinstance(region, int):
            raise SinewError(f"{field}.region: must be a region id")
        spec = mark.get("transfer_function")
        key = None if spec is None else json.dumps(spec, sort_keys=True)
        if key not in tf_index:
            if resolve_tf is None:
                raise SinewError(f"{field}.transfer_function: no resolver given for per-mark transfer functions")
            tf_index[key] = native.add_transfer_function(resolve_tf(spec))
        origins, directions = mark_rays(mark, volume, p["brush_radius_px"], field)
        try:
            summary = native.add_mark(region, origins, directions, tf_index[key])
        except SinewError as e:
            raise SinewError(f"{field}: {e}") from None
        summaries.append(summary)
    t_sampled = time.perf_counter()
    labels, rep = native.run()
    t_done = time.perf_counter()

    confidence = rep.pop("confidence")
    report = {
        "method": p["method"],
        "mode": p["mode"],
        "parameters": p,
        "marks": summaries,
        "labeled_points": rep["labeled_points"],
        "unlabeled_points": rep["unlabeled_points"],
        "unreached_points": rep["unreached_points"],
        "dense_graph": rep["dense_graph"],
        "graph_edges": rep["graph_edges"],
        "srm_regions": rep["srm_regions"],
        "boundary_regions": rep["boundary_regions"],
        "value_range": list(rep["value_range"]),
        "unclassified_voxels": rep["unclassified_voxels"],
        "regions": {
            names[i]: {"id": i,
                       "voxels": rep["voxels_per_region"].get(i, 0),
                       "labeled_points": rep["labeled_per_region"].get(i, 0),
                       "seeds": rep["seeds_per_region"].get(i, 0),
                       **({"class_model": rep["class_models"][i]} if i in rep["class_models"] else {})}
            for i in ids},
        "timings_s": {
            "ray_sampling": t_sampled - t_start,
            "harmonic": rep["seconds"]["harmonic"],
            "merging_channels": rep["seconds"]["merging_channels"],
            "merging": rep["seconds"]["merging"],
            "total": t_done - t_start,
        },
    }
    return (labels, confidence, report) if with_confidence else (labels, report)


def label_volume(labels, like):
    """The label array as a Volume in the index space and transform of `like` (the CT)."""
    return Volume(labels.astype(np.float32), np.asarray(like.index_to_world), "")


def write_labels(path, labels_volume, regions, source="", units=io.DEFAULT_UNITS):
    """labels.vdb: the Int32 grid `label` (region ids, background 0) plus region names as
    metadata; source: the CT as the file names it (io.source_name); units "mm" or "m"."""
    meta = {"generator": "sinew classification",
            "regions": json.dumps([{"id": int(r["id"]), "name": r.get("name", "")} for r in regions]),
            "source": source, "units": units}
    write_vdb(path, [(io.LABEL_GRID, labels_volume, 0.0, "label")], meta, io.world_scale(units))


def classify_session(session, volume, transfer_function, out_dir=None, resolve_tf=None, folder=None,
                     confidence_path=None):
    """The session runner's classification stage.

    Returns (label Volume in the CT's index space and transform, report dict). With
    `out_dir`, also writes `labels.vdb` and `confidence.vdb` there (the report is the caller's
    to merge into report.json); `folder` is where they will stand (default out_dir), which their
    source paths are relative to. With output.export "label_map", also the label maps for medical
    tools (exports.write_label_maps; their paths in the report's `label_maps`). `confidence_path`
    without out_dir: the confidence VDB goes there only (the add-on's overlay).
    """
    labels, confidence, report = classify(volume, transfer_function, session.get("regions", []),
                                          session.get("marks", []), session.get("classification"), resolve_tf,
                                          with_confidence=True)
    vol = label_volume(labels, volume)
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        path = os.path.join(out_dir, "labels.vdb")
        write_labels(path, vol, session.get("regions", []), io.source_name(volume.source, folder or out_dir),
                     session.get("output", {}).get("units", io.DEFAULT_UNITS))
        report["labels_path"] = path
        if "label_map" in session.get("output", {}).get("export", []):
            report["label_maps"] = exports.write_label_maps(out_dir, vol, volume, session.get("regions", []))
        report["confidence_path"] = os.path.join(out_dir, "confidence.vdb")
        write_confidence(report["confidence_path"], confidence, volume, io.source_name(volume.source, folder or out_dir),
                         session.get("output", {}).get("units", io.DEFAULT_UNITS))
    elif confidence_path is not None:
        write_confidence(confidence_path, confidence, volume, io.source_name(volume.source, os.path.dirname(confidence_path)))
    return vol, report


def write_confidence(path, confidence, like, source="", units=io.DEFAULT_UNITS):
    """confidence.vdb: the fog grid `confidence`, the winning class probability per voxel (0..1),
    in the index space and transform of `like` (the CT), as labels.vdb is written."""
    grid = Volume((confidence.astype(np.float32) / 255.0), np.asarray(like.index_to_world), "")
    write_vdb(path, [("confidence", grid, 0.0, "fog")],
              {"generator": "sinew classification", "source": source, "units": units}, io.world_scale(units))
