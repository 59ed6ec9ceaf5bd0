"""Exports for other tools (docs/user-guide.md, "Export: using Sinew's files elsewhere"): muscle
surfaces (OBJ, PLY), fiber curves (OBJ polylines, legacy VTK, ASCII USD BasisCurves) and the
label map for medical tools (NIfTI, NRRD with 3D Slicer segment fields, a colour table).

Every export file format is written here, from numpy arrays, through io.atomic_path; the
geometry comes from the native core (muscle_surface). Debian's Blender 3.4 has no Alembic and
no USD, so the curve formats are Sinew's own writers. World units: the CT's millimetres, or
metres (``units="m"``) for DCC scenes; the label maps stay in the CT's own geometry (mm), as
the medical tools that read them expect.
"""

import gzip
import os
import re
import struct

import numpy as np

from . import _native
from .errors import SpecError
from .io import DEFAULT_UNITS, atomic_path, world_scale

# The session's output.export kinds; the VDBs (ct, labels, muscles) are always written.
KINDS = ("meshes", "fibers", "label_map")
MUSCLE_RED = (0.75, 0.10, 0.08)
TENDON_WHITE = (0.95, 0.93, 0.88)


def safe_name(name):
    """A muscle name as a file stem and a USD prim name: letters, digits and '_' only, not
    starting with a digit."""
    s = re.sub(r"[^A-Za-z0-9_]", "_", name) or "_"
    return "_" + s if s[0].isdigit() else s


def _check_names(bundles):
    """Two muscles whose names differ only in characters safe_name replaces would share files."""
    seen = {}
    for b in bundles:
        other = seen.setdefault(safe_name(b.name), b.name)
        if other != b.name:
            raise SpecError("muscles", f"the names '{other}' and '{b.name}' both export as "
                                       f"'{safe_name(b.name)}': rename one")


# --- muscle surfaces ---------------------------------------------------------------------

def muscle_surfaces(bundles, index_space, line_width_voxels, sigma_voxels, threads=0):
    """[(mesh name, vertices (n, 3) world mm, triangles (m, 3))]: per muscle the closed surface
    of its own muscle grid (belly and tendon) as "<name>", and of its tendon grid as
    "<name>_tendon" where it has one. index_space: (dims, index_to_world) of muscles.vdb."""
    _check_names(bundles)
    dims, A = index_space
    meshes = []
    for b in bundles:
        mv = _native.voxelize_fibers([b], dims, A, line_width_voxels, sigma_voxels, threads)
        for grid, suffix in (("muscle", ""), ("tendon", "_tendon")):
            vertices, triangles = _native.muscle_surface(mv, grid, line_width_voxels, sigma_voxels)
            if len(triangles):
                meshes.append((b.name + suffix, vertices, triangles))
    return meshes


def write_obj_mesh(path, name, vertices, triangles, units=DEFAULT_UNITS):
    """One named object of triangles (Wavefront OBJ, 1-based indices)."""
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(f"# Sinew muscle surface, world {units}\no {name}\n")
        np.savetxt(f, vertices * world_scale(units), fmt="v %.9g %.9g %.9g")
        np.savetxt(f, triangles + 1, fmt="f %d %d %d")


def write_ply_mesh(path, name, vertices, triangles, units=DEFAULT_UNITS):
    """A binary little-endian PLY of float vertices and triangle faces."""
    v = np.ascontiguousarray(vertices * world_scale(units), dtype="<f4")
    faces = np.empty(len(triangles), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"], faces["i"] = 3, triangles
    header = (f"ply\nformat binary_little_endian 1.0\ncomment Sinew muscle surface {name}, world "
              f"{units}\nelement vertex {len(v)}\nproperty float x\nproperty float y\n"
              f"property float z\nelement face {len(faces)}\nproperty list uchar int vertex_indices\n"
              "end_header\n")
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(v.tobytes())
        f.write(faces.tobytes())


def read_ply_mesh(path):
    """write_ply_mesh's file back: (vertices (n, 3) in the file's units, triangles (m, 3))."""
    with open(path, "rb") as f:
        header = []
        while not header or header[-1] != "end_header":
            header.append(f.readline().decode("ascii").strip())
        counts = {w[1]: int(w[2]) for w in (h.split() for h in header) if w[0] == "element"}
        v = np.fromfile(f, dtype="<f4", count=3 * counts["vertex"]).reshape(-1, 3)
        faces = np.fromfile(f, dtype=[("n", "u1"), ("i", "<i4", (3,))], count=counts["face"])
    return v.astype(float), faces["i"]


def write_surfaces(out_dir, meshes, units=DEFAULT_UNITS):
    """muscle_<name>.obj and .ply per mesh of muscle_surfaces; returns {mesh name: [paths]}."""
    files = {}
    for name, vertices, triangles in meshes:
        stem = os.path.join(out_dir, "muscle_" + safe_name(name))
        write_obj_mesh(stem + ".obj", safe_name(name), vertices, triangles, units)
        write_ply_mesh(stem + ".ply", safe_name(name), vertices, triangles, units)
        files[name] = [stem + ".obj", stem + ".ply"]
    return files


# --- fiber curves ------------------------------------------------------------------------

def write_fibers_obj(path, bundles, units=DEFAULT_UNITS):
    """Fibers as OBJ polylines ('l'), one object per muscle, one line per fiber."""
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(f"# Sinew fibers, world {units}\n")
        base = 1
        for b in bundles:
            pts = b.points * world_scale(units)
            nf, ns = pts.shape[:2]
            f.write(f"o {safe_name(b.name)}\n")
            np.savetxt(f, pts.reshape(-1, 3), fmt="v %.9g %.9g %.9g")
            lines = base + np.arange(nf * ns).reshape(nf, ns)
            np.savetxt(f, lines, fmt="l " + " ".join(["%d"] * ns))
            base += nf * ns


def write_fibers_vtk(path, bundles, units=DEFAULT_UNITS):
    """Fibers as legacy VTK polydata (ASCII): one line cell per fiber; point data `tendon`
    (0/1), cell data `muscle` (index into the file's muscle list, named in the header)."""
    pts = np.concatenate([b.points.reshape(-1, 3) for b in bundles]) * world_scale(units)
    tendon = np.concatenate([b.tendon.reshape(-1) for b in bundles])
    names = ", ".join(f"{k}={safe_name(b.name)}" for k, b in enumerate(bundles))  # the title is one line
    cells = sum(b.fiber_count for b in bundles)
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(f"# vtk DataFile Version 3.0\nSinew fibers, world {units}; muscles {names}"[:255] + "\n")
        f.write(f"ASCII\nDATASET POLYDATA\nPOINTS {len(pts)} float\n")
        np.savetxt(f, pts, fmt="%.9g")
        f.write(f"LINES {cells} {cells + len(pts)}\n")
        start = 0
        for b in bundles:
            ids = start + np.arange(b.fiber_count * b.stations).reshape(b.fiber_count, b.stations)
            np.savetxt(f, np.c_[np.full(b.fiber_count, b.stations), ids], fmt="%d")
            start += b.fiber_count * b.stations
        f.write(f"CELL_DATA {cells}\nSCALARS muscle int 1\nLOOKUP_TABLE default\n")
        np.savetxt(f, np.repeat(np.arange(len(bundles)), [b.fiber_count for b in bundles]), fmt="%d")
        f.write(f"POINT_DATA {len(pts)}\nSCALARS tendon unsigned_char 1\nLOOKUP_TABLE default\n")
        np.savetxt(f, tendon, fmt="%d")


def _usd_array(values, fmt):
    return "[" + ", ".join(fmt(v) for v in values) + "]"


def write_fibers_usda(path, bundles, units=DEFAULT_UNITS, width=1.0):
    """Fibers as ASCII USD: per muscle one BasisCurves prim (linear, non-periodic) under
    /Sinew/Fibers, with curveVertexCounts, points, constant widths (the fiber line's width,
    world units), a displayColor and a `tendon` primvar per vertex. The stage states
    metersPerUnit and upAxis Z (the CT's z)."""
    scale = world_scale(units)
    out = ["#usda 1.0", "(", '    defaultPrim = "Sinew"', f"    metersPerUnit = {1e-3 / scale:g}",
           '    upAxis = "Z"', '    doc = "Sinew fiber bundles"', ")", "",
           'def Xform "Sinew"', "{", '    def Scope "Fibers"', "    {"]
    p3 = lambda p: f"({p[0]:.9g}, {p[1]:.9g}, {p[2]:.9g})"  # noqa: E731
    for b in bundles:
        pts = b.points.reshape(-1, 3) * scale
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        out += [f'        def BasisCurves "{safe_name(b.name)}"', "        {",
                '            uniform token type = "linear"', '            uniform token wrap = "nonperiodic"',
                f"            int[] curveVertexCounts = {_usd_array([b.stations] * b.fiber_count, str)}",
                f"            point3f[] points = {_usd_array(pts, p3)}",
                f"            float3[] extent = [{p3(lo)}, {p3(hi)}]",
                f"            float[] widths = [{width * scale:g}] (", '                interpolation = "constant"',
                "            )",
                f"            color3f[] primvars:displayColor = [{p3(MUSCLE_RED)}] (",
                '                interpolation = "constant"', "            )",
                f"            int[] primvars:tendon = {_usd_array(b.tendon.reshape(-1), str)} (",
                '                interpolation = "vertex"', "            )",
                f'            string sinew:muscle = "{_usd_string(b.name)}"',
                "        }"]
    out += ["    }", "}", ""]
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write("\n".join(out))


def _usd_string(s):
    return s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")


def write_fibers(out_dir, bundles, units=DEFAULT_UNITS, width=1.0):
    """fibers.obj, fibers.vtk, fibers.usda (width: the fiber line's, world mm); returns their
    paths by format."""
    _check_names(bundles)
    files = {k: os.path.join(out_dir, f"fibers.{k}") for k in ("obj", "vtk", "usda")}
    write_fibers_obj(files["obj"], bundles, units)
    write_fibers_vtk(files["vtk"], bundles, units)
    write_fibers_usda(files["usda"], bundles, units, width)
    return files


# --- label maps for medical tools --------------------------------------------------------

LPS_TO_RAS = np.diag([-1.0, -1.0, 1.0, 1.0])


def ras_affine(volume):
    """The volume's index->world affine in NIfTI's RAS frame: LPS worlds (DICOM, MetaImage,
    most NRRD) have x and y negated; a world whose file said nothing is taken as RAS."""
    A = np.asarray(volume.index_to_world, dtype=float)
    return LPS_TO_RAS @ A if volume.space == "LPS" else A


def _label_ids(labels):
    ids = np.rint(np.asarray(labels.values)).astype(np.int64)
    if ids.min() < 0 or ids.max() > 255:
        raise SpecError("regions", "label maps hold region ids 0..255")
    return ids.astype(np.uint8)


def _quaternion(A):
    """NIfTI's qform of an affine without shear: (b, c, d, qfac, spacing), or None."""
    M = A[:3, :3]
    spacing = np.linalg.norm(M, axis=0)
    R = M / spacing
    qfac = 1.0
    if np.linalg.det(R) < 0:
        R[:, 2] *= -1
        qfac = -1.0
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6):
        return None
    # Shepperd's method: from the largest of the trace and the diagonal, stable at any angle.
    k = int(np.argmax([np.trace(R), R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        a = 0.5 * np.sqrt(1.0 + np.trace(R))
        q = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (4 * a)
    else:
        i, j, m = k - 1, k % 3, (k + 1) % 3
        q = np.zeros(3)
        q[i] = 0.5 * np.sqrt(1.0 + 2 * R[i, i] - np.trace(R))
        q[j], q[m] = (R[j, i] + R[i, j]) / (4 * q[i]), (R[m, i] + R[i, m]) / (4 * q[i])
        a = (R[m, j] - R[j, m]) / (4 * q[i])
        if a < 0:  # NIfTI keeps a >= 0
            q = -q
    b, c, d = q
    return b, c, d, qfac, spacing


def write_label_nifti(path, labels, ct):
    """The label map as NIfTI-1 (.nii or .nii.gz): uint8 region ids, intent NIFTI_INTENT_LABEL,
    sform and qform (where the affine has no shear) the CT's affine in RAS millimetres."""
    ids = _label_ids(labels)
    nx, ny, nz = labels.dims
    A = ras_affine(ct)
    h = bytearray(352)
    struct.pack_into("<i", h, 0, 348)
    struct.pack_into("<8h", h, 40, 3, nx, ny, nz, 1, 1, 1, 1)
    struct.pack_into("<hhh", h, 68, 1002, 2, 8)  # intent label, DT_UINT8, 8 bits
    q = _quaternion(A)
    spacing = np.linalg.norm(A[:3, :3], axis=0)
    struct.pack_into("<8f", h, 76, q[3] if q else 1.0, *spacing, 0, 0, 0, 0)
    struct.pack_into("<fff", h, 108, 352.0, 1.0, 0.0)  # vox_offset, scl_slope, scl_inter
    h[123] = 2  # xyzt_units: millimetres
    struct.pack_into("<ff", h, 124, float(ids.max()), 0.0)  # cal_max, cal_min
    h[148:148 + 40] = b"Sinew label map (region ids)".ljust(40, b"\0")
    struct.pack_into("<hh", h, 252, 1 if q else 0, 1)  # qform_code, sform_code: scanner
    if q:
        struct.pack_into("<6f", h, 256, q[0], q[1], q[2], *A[:3, 3])
    struct.pack_into("<12f", h, 280, *A[:3, :4].ravel())
    h[328:328 + 6] = b"labels"
    h[344:348] = b"n+1\0"
    data = bytes(h) + ids.tobytes()  # (z, y, x) C order: x fastest, as NIfTI stores it
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(gzip.compress(data, 6) if path.endswith(".gz") else data)


def _vec(v):
    return "(" + ",".join(repr(float(x)) for x in v) + ")"


def write_label_nrrd(path, labels, ct, regions):
    """The label map as a gzip NRRD in the CT's space (its own LPS or RAS axes, as the CT file
    had them), with 3D Slicer's segmentation fields (Segment<k>_Name, _Color, _LabelValue,
    _Extent, ...): Slicer opens a .seg.nrrd as a segmentation with the regions' names and
    colours."""
    ids = _label_ids(labels)
    A = np.asarray(ct.index_to_world, dtype=float)
    space = "left-posterior-superior" if ct.space == "LPS" else "right-anterior-superior"
    lines = ["NRRD0004", "# Sinew label map: region ids, 0 unclassified", "type: uint8", "dimension: 3",
             f"space: {space}", "sizes: {} {} {}".format(*labels.dims),
             "space directions: " + " ".join(_vec(A[:3, a]) for a in range(3)),
             "kinds: domain domain domain", "encoding: gzip", f"space origin: {_vec(A[:3, 3])}",
             "Segmentation_MasterRepresentation:=Binary labelmap",
             "Segmentation_ContainedRepresentationNames:=Binary labelmap|",
             "Segmentation_ReferenceImageExtentOffset:=0 0 0"]
    present = set(np.unique(ids).tolist())
    k = 0
    for r in regions:
        rid = int(r["id"])
        if rid not in present:
            continue
        z, y, x = (np.flatnonzero((ids == rid).any(axis=tuple(a for a in range(3) if a != ax)))
                   for ax in range(3))
        color = " ".join(f"{c:g}" for c in r.get("color", (0.5, 0.5, 0.5)))
        lines += [f"Segment{k}_ID:=Segment_{rid}", f"Segment{k}_Name:={r.get('name', rid)}",
                  f"Segment{k}_NameAutoGenerated:=0", f"Segment{k}_Color:={color}",
                  f"Segment{k}_ColorAutoGenerated:=0", f"Segment{k}_LabelValue:={rid}",
                  f"Segment{k}_Layer:=0",
                  f"Segment{k}_Extent:={x[0]} {x[-1]} {y[0]} {y[-1]} {z[0]} {z[-1]}",
                  f"Segment{k}_Tags:=Segmentation.Status:inprogress|"]
        k += 1
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(("\n".join(lines) + "\n\n").encode("utf-8"))
        f.write(gzip.compress(ids.tobytes(), 6))


def write_colour_table(path, regions):
    """A 3D Slicer colour table (.ctbl: "id name r g b a", 0..255): 0 is unclassified."""
    rows = ["# Sinew regions: label value, name, colour", "0 unclassified 0 0 0 0"]
    for r in regions:
        rgb = [int(round(255 * c)) for c in r.get("color", (0.5, 0.5, 0.5))]
        rows.append(f"{int(r['id'])} {safe_name(str(r.get('name', r['id'])))} {rgb[0]} {rgb[1]} {rgb[2]} 255")
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write("\n".join(rows) + "\n")


def write_label_maps(out_dir, labels, ct, regions):
    """labels.nii.gz, labels.seg.nrrd and labels.ctbl; returns their paths by format."""
    files = {"nifti": os.path.join(out_dir, "labels.nii.gz"), "nrrd": os.path.join(out_dir, "labels.seg.nrrd"),
             "colour_table": os.path.join(out_dir, "labels.ctbl")}
    write_label_nifti(files["nifti"], labels, ct)
    write_label_nrrd(files["nrrd"], labels, ct, regions)
    write_colour_table(files["colour_table"], regions)
    return files

