"""The session's ``muscles`` stage: muscles from strokes, fibers, penetration check, muscle volume.

Pure orchestration over the native core (no numeric algorithm here). The session runner calls
:func:`model_session_muscles` once, after classification; the schema it reads is documented in
``docs/modeling.md`` and restated in :func:`model_session_muscles`.
"""

import json
import os
import time

import numpy as np

from . import _native, exports, io
from .errors import CollisionError, SinewError
from .fields import points as _points
from .fields import vec3 as _vec3
from .io import atomic_path
from .parameters import MUSCLE, MUSCLE_VOLUME

FIBERS_FORMAT = "sinew_fibers"
FIBERS_VERSION = 1

# The keys of a session's ``muscles`` entry (sinew.schema checks their values).
MUSCLE_KEYS = {
    "name", "plane", "strokes", "contours", "control_points", "stations", "fiber_count", "shape", "fit",
    "thickness", "fiber_extent", "tendon", "allowed_regions", "walls", "on_collision", "translate",
}
# The regions a muscle never enters, by name where the session has them: what the labels are
# certain of. Any other label is evidence the CT's values weigh (a fitted muscle).
DEFAULT_WALLS = ("bone", "air")
# Muscles already modeled become walls for the next ones under ids from here up.
MUSCLE_WALL_ID = 1000
_VOLUME_KEYS = {"upsample", "line_width_voxels", "sigma_voxels", "threads", "density_window"}


def _to_world(index_to_world, points, is_direction=False):
    """Index coordinates (voxel centres at integers) to world, for "space": "index"."""
    A = np.asarray(index_to_world)
    if is_direction:
        return points @ A[:3, :3].T
    return points @ A[:3, :3].T + A[:3, 3]


def _region_ids(names_or_ids, regions, where):
    ids = []
    for r in names_or_ids:
        if isinstance(r, bool):
            raise SinewError(f"{where}: region {r!r} is neither an id nor a name")
        if isinstance(r, int):
            ids.append(r)
        elif isinstance(r, str) and r in regions:
            ids.append(regions[r])
        else:
            raise SinewError(f"{where}: unknown region {r!r} (regions: {sorted(regions)})")
    return ids


def build_muscle(entry, index, ct):
    """A native MuscleSpec from one session ``muscles`` entry (see model_session_muscles)."""
    if not isinstance(entry, dict):
        raise SinewError(f"muscles[{index}] must be an object")
    name = entry.get("name", f"muscle_{index + 1}")
    where = f"muscles[{index}] '{name}'"
    unknown = set(entry) - MUSCLE_KEYS
    if unknown:
        raise SinewError(f"{where}: unknown keys {sorted(unknown)}")
    plane_d = entry.get("plane")
    if not isinstance(plane_d, dict):
        raise SinewError(f"{where}: needs a 'plane' with origin, u and v")
    space = plane_d.get("space", "world")
    if space not in ("world", "index"):
        raise SinewError(f"{where}: plane space must be 'world' or 'index', got {space!r}")
    origin = _vec3(plane_d.get("origin"), f"{where} plane.origin")
    u = _vec3(plane_d.get("u"), f"{where} plane.u")
    v = _vec3(plane_d.get("v"), f"{where} plane.v")
    A = ct.index_to_world
    if space == "index":
        origin = _to_world(A, origin[None])[0]
        u = _to_world(A, u[None], True)[0]
        v = _to_world(A, v[None], True)[0]
    plane = _native.SlicingPlane(origin, u, v)

    n_ctrl = int(entry.get("control_points", MUSCLE["control_points"]))
    if "contours" in entry:
        contours = entry["contours"]
        if not isinstance(contours, list) or len(contours) != 2:
            raise SinewError(f"{where}: 'contours' must hold two contours (one per side)")
        spec = _native.MuscleSpec()
        spec.name = name
        sides = []
        for k, c in enumerate(contours):
            cp = _points(c.get("control_points") if isinstance(c, dict) else None,
                         f"{where} contours[{k}].control_points", dim=2)
            sides.append(_native.Contour(plane, _native.BSplineCurve(cp)))
        spec.contour_a, spec.contour_b = sides
    else:
        strokes = entry.get("strokes")
        if not isinstance(strokes, list):
            raise SinewError(f"{where}: needs 'strokes' (two point lists) or 'contours'")
        pts = [_points(s, f"{where} strokes[{k}]") for k, s in enumerate(strokes)]
        if space == "index":
            pts = [_to_world(A, p) for p in pts]
        spec = _native.muscle_from_strokes(name, plane, pts, n_ctrl)

    spec.shape = str(entry.get("shape", MUSCLE["shape"]))
    fit = entry.get("fit", {})
    if not isinstance(fit, dict) or set(fit) - set(MUSCLE["fit"]):
        raise SinewError(f"{where}: 'fit' must be an object with keys among {sorted(MUSCLE['fit'])}")
    fit = {**MUSCLE["fit"], **fit}
    spec.fit = _native.FitSettings(float(fit["reach"]), float(fit["tolerance"]), int(fit["smooth"]))
    spec.stations = int(entry.get("stations", MUSCLE["stations"]))
    spec.fiber_count = int(entry.get("fiber_count", MUSCLE["fiber_count"]))
    spec.thickness = float(entry.get("thickness", MUSCLE["thickness"]))
    spec.fiber_extent = float(entry.get("fiber_extent", MUSCLE["fiber_extent"]))
    tendon = entry.get("tendon", {})
    if not isinstance(tendon, dict):
        raise SinewError(f"{where}: 'tendon' must be an object")
    tendon = {**MUSCLE["tendon"], **tendon}
    spec.tendon = _native.TendonSettings(str(tendon["mode"]), float(tendon["fraction"]),
                                         float(tendon["taper_radius"]))
    # Frames point up the volume's z.
    z = np.asarray(A)[:3, 2]
    spec.up = z / np.linalg.norm(z)
    if "translate" in entry:
        spec = spec.translated(_vec3(entry["translate"], f"{where} translate"))
    return spec


def write_fibers_json(path, bundles):
    """Fiber polylines as JSON (format ``sinew_fibers`` version 1, world millimetres).

    ``{"format": "sinew_fibers", "version": 1, "space": "world", "units": "mm",
    "muscles": [{"name", "fiber_count", "stations", "fibers": [[[x, y, z], ...], ...],
    "tendon": [[0|1, ...], ...]}]}``: fiber f of a muscle is the polyline ``fibers[f]``,
    its vertex i is tendon where ``tendon[f][i]`` is 1. Written atomically.
    """
    doc = {"format": FIBERS_FORMAT, "version": FIBERS_VERSION, "space": "world", "units": "mm", "muscles": []}
    for b in bundles:
        doc["muscles"].append({
            "name": b.name,
            "fiber_count": b.fiber_count,
            "stations": b.stations,
            "fibers": np.round(b.points, 4).tolist(),
            "tendon": b.tendon.astype(int).tolist(),
        })
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        json.dump(doc, f, separators=(",", ":"))


def read_fibers_json(path):
    """Reads write_fibers_json's file back: a list of (name, points (F, S, 3), tendon (F, S))."""
    with open(path) as f:
        doc = json.load(f)
    if doc.get("format") != FIBERS_FORMAT or doc.get("version") != FIBERS_VERSION:
        raise SinewError(f"{path}: not a {FIBERS_FORMAT} version {FIBERS_VERSION} file")
    return [(m["name"], np.asarray(m["fibers"], dtype=float), np.asarray(m["tendon"], dtype=np.uint8))
            for m in doc["muscles"]]


def wall_names(entry, regions):
    """The regions (names or ids) a fitted muscle never enters: the entry's ``walls``, by default
    those of DEFAULT_WALLS that ``regions`` (name -> id) holds and its allowed_regions does not list."""
    allowed = entry.get("allowed_regions", [])
    return entry.get("walls", [w for w in DEFAULT_WALLS if w in regions and w not in allowed])


class Walls:
    """What the muscles of one session may not enter: a label volume in the CT's geometry holding
    the classification's labels (or none) and every muscle under its own id (MUSCLE_WALL_ID + n):
    its drawn outline from the start, its shape once built. Each muscle's fit stops at all the
    others, so two never overlap."""

    def __init__(self, ct, labels, regions):
        self.ct = ct
        self.labelled = labels is not None
        self.volume = labels  # the user's labels until a muscle is marked in (a copy then)
        self._owned = False
        self.regions = regions
        self.region_names = {i: n for n, i in regions.items()}
        self.muscles = {}  # wall id -> muscle name

    def _region_walls(self, entry, where):
        """The entry's region walls as ids."""
        names = wall_names(entry, self.regions)
        if not isinstance(names, list):
            raise SinewError(f"{where}: 'walls' must be a list of region names or ids")
        return _region_ids(names, self.regions, f"{where} walls")

    def ids(self, entry, where, name):
        """Every wall id of one ``muscles`` entry: its region walls and the other muscles."""
        return self._region_walls(entry, where) + [i for i, m in self.muscles.items() if m != name]

    def allowed(self, entry, spec, where):
        """What the penetration check lets the muscle occupy: a fitted muscle everything but its
        region walls (labels are evidence; only what is certain refuses a build; other muscles
        bound its fit but never refuse it), the paper's rotated one its ``allowed_regions``
        (default muscle) and the other muscles."""
        if spec.shape == "fitted":  # -1, past the CT: its sections are clipped there
            return sorted({-1, 0, *self.regions.values(), *self.muscles} - set(self._region_walls(entry, where)))
        return _region_ids(entry.get("allowed_regions", ["muscle"]), self.regions, f"{where} allowed_regions") + \
            sorted(self.muscles)

    def name(self, i):
        if i in self.muscles:
            return f"muscle '{self.muscles[i]}'"
        return "outside the volume" if i < 0 else self.region_names.get(i, "unclassified" if i == 0 else f"region {i}")

    def _mark(self, shape, name, in_plane):
        """Marks the muscle in; returns the other muscles whose voxels it took."""
        if not self._owned:
            self.volume = _native.Volume(np.zeros(np.asarray(self.ct.values).shape, np.float32) if self.volume is None
                                         else np.array(self.volume.values), self.ct.index_to_world)
            self._owned = True
        wall_id = next((i for i, m in self.muscles.items() if m == name), MUSCLE_WALL_ID + len(self.muscles))
        self.muscles[wall_id] = name
        taken = _native.mark_muscle(shape, self.volume, float(wall_id), in_plane)
        return sorted(self.muscles[i] for i in taken if i in self.muscles)

    def outline(self, spec):
        """Marks what the muscle's strokes enclose on its plane, before any muscle is fitted: the
        strokes win inside their outline, so no muscle fitted earlier may take it."""
        flat = spec.copy()
        flat.shape = "rotated"  # the chord between the strokes is the same for every shape
        self._mark(_native.build_shape(flat), spec.name, True)

    def add(self, shape, name):
        """Marks the built muscle in; returns the muscles it touches (whose outline or shape it
        took voxels of: heads drawn into one tendon, say)."""
        if all(m == name for m in self.muscles.values()):
            return []  # no other muscle in the session: nothing to touch, nothing reads it after
        return self._mark(shape, name, False)


def collision_message(pen, walls):
    """The penetration check's finding with what it ran into named (a region, another muscle,
    "outside the volume"), so the user reads "bone" rather than an id."""
    hit = sorted({walls.name(i) for i in pen.hit_labels})
    return f"{pen.message}: it runs into {', '.join(hit)}"


def check_edit(entry, contour, control_point, ct, labels, regions):
    """Whether moving one control point (contour 0 = a, 1 = b) to where ``entry`` has it keeps
    the muscle clear of what it may not enter: only the stations that point moves are swept, so
    an editor can ask on every mouse move. Returns (ok, message naming the collision or "")."""
    spec = build_muscle(entry, 0, ct)
    walls = Walls(ct, labels, regions)
    where = f"'{spec.name}'"
    shape = _native.build_shape(spec, ct, walls.volume, walls.ids(entry, where, spec.name))
    pen = _native.check_penetration(spec, shape, walls.volume, walls.allowed(entry, spec, where), contour,
                                    control_point)
    return pen.ok, "" if pen.ok else collision_message(pen, walls)


ON_COLLISION = ("error", "shrink", "report")


def _model_entry(entry, index, ct, walls, vol):
    """One ``muscles`` entry: its shape (fitted to the CT within ``walls``, or rotated), the
    penetration check against the walls (and, for a rotated muscle, its allowed regions), then
    its fibers, kept inside the cross-sections by the surface offset of the voxelization ``vol``.
    ``on_collision``: "error" (default) raises the named collision, "shrink" shrinks the muscle
    to fit (sinew.shrink_to_fit) and raises if that cannot clear it, "report" builds it anyway
    with the collision in the report. The muscle then joins the walls. Returns (spec as built,
    fiber bundle, report item)."""
    spec = build_muscle(entry, index, ct)
    where = f"muscles[{index}] '{spec.name}'"
    context = (ct, walls.volume, walls.ids(entry, where, spec.name))
    shape = _native.build_shape(spec, *context)
    _native.check_inside_volume(spec.name, shape, ct)
    item = {"name": spec.name, "shape": spec.shape}
    if walls.labelled:
        on_collision = entry.get("on_collision", "error")
        if on_collision not in ON_COLLISION:
            raise SinewError(f"muscles[{index}]: on_collision must be one of {', '.join(ON_COLLISION)}")
        allowed = walls.allowed(entry, spec, where)
        pen = _native.check_muscle_penetration(spec, shape, walls.volume, allowed)
        if not pen.ok and on_collision == "shrink":
            fit = _native.shrink_to_fit(spec, walls.volume, allowed, 6, *context)
            drawn = float(np.mean(shape.half_width))
            spec, pen, shape = fit.spec, fit.check, _native.build_shape(fit.spec, *context)
            item["shrunk_to_fit"] = {"rounds": fit.rounds, "drawn_mean_half_width_mm": drawn}
        message = collision_message(pen, walls) if not pen.ok else ""
        item["penetration"] = {"ok": pen.ok, "colliding_stations": list(pen.colliding_stations),
                               "hit_labels": list(pen.hit_labels), "message": message}
        if not pen.ok and on_collision != "report":
            raise CollisionError(message, spec, pen)
    vol = {**MUSCLE_VOLUME, **vol}
    dims, A = _native.upsampled_space(ct, int(vol["upsample"]))
    spec.surface_offset = _native.surface_offset(dims, A, float(vol["line_width_voxels"]), float(vol["sigma_voxels"]))
    fibers = _native.build_fibers(spec, shape)
    touches = walls.add(shape, spec.name)
    if touches:
        item["touches"] = touches
    item.update({
        "fiber_count": fibers.fiber_count,
        "stations": fibers.stations,
        "axis_length_mm": float(np.sum(np.linalg.norm(np.diff(shape.axis, axis=0), axis=1))),
        "mean_half_width_mm": float(np.mean(shape.half_width)),
        "mean_depth_mm": float(np.mean(shape.depth)),
        "tendon_fraction": float(np.mean(fibers.tendon)),
    })
    return spec, fibers, item


def _volume_settings(vol):
    if not isinstance(vol, dict) or set(vol) - _VOLUME_KEYS:
        raise SinewError(f"'muscle_volume' must be an object with keys among {sorted(_VOLUME_KEYS)}")
    return vol


def _voxelize(bundles, ct, vol):
    vol = {**MUSCLE_VOLUME, **vol}
    dims, A = _native.upsampled_space(ct, int(vol["upsample"]))
    mv = _native.voxelize_fibers(bundles, dims, A, float(vol["line_width_voxels"]),
                                 float(vol["sigma_voxels"]), int(vol["threads"]))
    return mv, dims, A


def _volume_report(mv, dims, A):
    return {
        "dims": list(dims),
        "voxel_size": [float(x) for x in np.linalg.norm(np.asarray(A)[:3, :3], axis=0)],
        "active_voxels": int(mv.active_voxels),
        "tendon_voxels": int(mv.tendon_voxels),
        "bytes": int(mv.memory_bytes),
    }


def model_muscle(entry, ct_volume, label_volume, regions, vdb_path, muscle_volume=None, neighbours=()):
    """One muscle, as the add-on builds it after each edit: ``entry`` is a ``muscles`` entry
    (see model_session_muscles), ``regions`` maps names to ids. A collision with the label
    volume (unless on_collision is "report") raises CollisionError naming the station and the
    regions hit, before anything is written; otherwise ``vdb_path`` gets the muscle, tendon and fiber_direction grids only
    (the CT and labels are shown by their own objects). Returns {"muscle": report item,
    "muscle_volume": dims, voxel_size, active_voxels, tendon_voxels, bytes, "fibers": the
    native FiberBundle (for a preview), "spec": the MuscleSpec built (shrunk when on_collision
    is "shrink")}. ``neighbours``: the other muscles beside it as (entry, built) pairs: every
    one's outline bounds this muscle's fit, and a built one's fitted shape as well."""
    vol = _volume_settings({} if muscle_volume is None else muscle_volume)
    walls = Walls(ct_volume, label_volume, regions)
    if neighbours:
        for i, (e, _) in enumerate([(entry, False), *neighbours]):
            walls.outline(build_muscle(e, i, ct_volume))
        for i, (e, built) in enumerate(neighbours, start=1):
            if built:
                spec = build_muscle(e, i, ct_volume)
                ids = walls.ids(e, f"neighbour '{spec.name}'", spec.name)
                walls.add(_native.build_shape(spec, ct_volume, walls.volume, ids), spec.name)
    spec, fibers, item = _model_entry(entry, 0, ct_volume, walls, vol)
    mv, dims, A = _voxelize([fibers], ct_volume, vol)
    _native.write_muscle_vdb(vdb_path, mv, None, None, {}, [fibers.name], [0.0, 1.0], {},
                             io.source_name(ct_volume.source, os.path.dirname(os.path.abspath(vdb_path))))
    return {"muscle": item, "muscle_volume": _volume_report(mv, dims, A), "fibers": fibers, "spec": spec}


def model_session_muscles(session, ct_volume, label_volume, base_dir, out_dir, folder=None):
    """Runs the session's ``muscles`` stage and returns its part of report.json.

    session["muscles"] is a list of objects:
      name            str, default "muscle_<n>"
      plane           {"origin": [x,y,z], "u": [x,y,z], "v": [x,y,z], "space": "world"|"index"};
                      plane coordinates (s, t) map to origin + s*u + t*v
      strokes         two point lists [[x,y,z], ...] (>= 4 points each), one per side of the
                      muscle, projected onto the plane; same "space" as the plane
      contours        instead of strokes: two {"control_points": [[s,t], ...]} (plane
                      coordinates, >= 4): edited B-splines, clamped uniform cubic
      control_points  per fitted contour, 0 = automatic (default)
      stations, fiber_count, thickness (out-of-plane depth / in-plane half-width), fiber_extent
      tendon          {"mode": "rear"|"both"|"taper"|"none", "fraction", "taper_radius" (mm)}
                      (defaults: sinew.parameters.MUSCLE, from the native MuscleSpec)
      allowed_regions region names or ids the muscle may occupy (default ["muscle"]), used
                      when a label volume is given
      on_collision    "error" (default: the run stops with the collision named), "shrink"
                      (shrink_to_fit; stops if that cannot clear it) or "report" (built anyway)
      translate       optional [dx,dy,dz] applied to the muscle
    session["muscle_volume"] (optional): {"upsample", "line_width_voxels", "sigma_voxels"
      (0 = width / 5), "threads" (0 = all), "density_window": [0, 1500]} (defaults:
      sinew.parameters.MUSCLE_VOLUME, from the native VoxelizeSettings).

    Writes ``<out_dir>/muscles.vdb`` (grids muscle, tendon, fiber_direction, ct, density and
    label when label_volume is given; in session["output"]["units"]) and
    ``<out_dir>/fibers.json`` (write_fibers_json), and the muscle exports the session's
    output.export names: "meshes" (muscle_<name>.obj/.ply, sinew.exports.muscle_surfaces) and
    "fibers" (fibers.obj/.vtk/.usda). Relative out_dir is taken relative to base_dir; `folder`
    is where the files will stand (default out_dir), which the VDB's source path is relative
    to. Raises SinewError on a bad session.
    """
    t_start = time.perf_counter()
    entries = session.get("muscles", [])
    if not isinstance(entries, list):
        raise SinewError("'muscles' must be a list")
    report = {"muscles": [], "files": {}, "timings_s": {}}
    if not entries:
        return report
    out_dir = out_dir if os.path.isabs(out_dir) else os.path.join(base_dir, out_dir)
    os.makedirs(out_dir, exist_ok=True)
    regions = {}
    for r in session.get("regions", []):
        if isinstance(r, dict) and "id" in r and "name" in r:
            regions[str(r["name"])] = int(r["id"])
    vol = _volume_settings(session.get("muscle_volume", {}))

    names = set()
    bundles = []
    walls = Walls(ct_volume, label_volume, regions)
    for index, entry in enumerate(entries):
        if len(entries) > 1:
            walls.outline(build_muscle(entry, index, ct_volume))
    t0 = time.perf_counter()
    for index, entry in enumerate(entries):
        try:
            _, fibers, item = _model_entry(entry, index, ct_volume, walls, vol)
        except CollisionError as e:  # what the session can say instead (the UI offers its own)
            raise CollisionError(f'{e}; in muscles[{index}], "on_collision": "shrink" builds it narrower to fit, '
                                 f'"report" builds it as drawn, or name the region in "allowed_regions"',
                                 e.spec, e.check) from None
        if fibers.name in names:
            raise SinewError(f"muscles[{index}]: the name '{fibers.name}' is used twice")
        names.add(fibers.name)
        report["muscles"].append(item)
        bundles.append(fibers)
    report["timings_s"]["fibers"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    mv, dims, A = _voxelize(bundles, ct_volume, vol)
    report["timings_s"]["voxelize"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    output = session.get("output", {})
    units = output.get("units", io.DEFAULT_UNITS)
    vdb_path = os.path.join(out_dir, "muscles.vdb")
    window = vol.get("density_window", [0.0, 1500.0])
    _native.write_muscle_vdb(vdb_path, mv, ct_volume, label_volume, {i: n for n, i in regions.items()},
                             [b.name for b in bundles], [float(window[0]), float(window[1])],
                             {"session_stage": "muscles", "units": units},
                             io.source_name(ct_volume.source, folder or out_dir), io.world_scale(units))
    fibers_path = os.path.join(out_dir, "fibers.json")
    write_fibers_json(fibers_path, bundles)
    report["timings_s"]["write"] = time.perf_counter() - t0
    report["muscle_volume"] = _volume_report(mv, dims, A)
    report["files"] = {"vdb": vdb_path, "fibers": fibers_path}
    report["files"].update(_export_muscles(output.get("export", []), bundles, (dims, A), vol, units, out_dir,
                                           report["timings_s"]))
    report["timings_s"]["total"] = time.perf_counter() - t_start
    return report


def _export_muscles(kinds, bundles, space, vol, units, out_dir, timings):
    """The session's muscle exports (output.export "meshes", "fibers"); returns their files."""
    vol = {**MUSCLE_VOLUME, **vol}
    files = {}
    if "meshes" in kinds:
        t0 = time.perf_counter()
        meshes = exports.muscle_surfaces(bundles, space, float(vol["line_width_voxels"]),
                                         float(vol["sigma_voxels"]), int(vol["threads"]))
        for name, paths in exports.write_surfaces(out_dir, meshes, units).items():
            files.update({f"surface_{name}_{os.path.splitext(p)[1][1:]}": p for p in paths})
        timings["export_meshes"] = time.perf_counter() - t0
    if "fibers" in kinds:
        t0 = time.perf_counter()
        voxel_mm = float(np.linalg.norm(np.asarray(space[1])[:3, :3], axis=0).min())
        width = float(vol["line_width_voxels"]) * voxel_mm  # the fiber lines of the muscle volume
        files.update({f"fibers_{k}": p for k, p in exports.write_fibers(out_dir, bundles, units, width).items()})
        timings["export_fibers"] = time.perf_counter() - t0
    return files
