"""Exports for other tools (issue 14), each read back by an independent reader, never by
Sinew's own code: vdb_print (libopenvdb-tools), Debian's pyopenvdb, nibabel, VTK, meshio, and
a structural check of the .usda text against the USD BasisCurves schema.

The session: the limb phantom (limb_phantom.py) classified from its marks, with one muscle
beside the bone, run once as NIfTI input in millimetres and once as NRRD (LPS) in metres."""
import gzip
import json
import os
import re
import subprocess

import nibabel
import numpy as np
import pyopenvdb
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOImage import vtkNrrdReader  # vtk.vtkNrrdReader is the MPI one
from vtkmodules.vtkIOLegacy import vtkPolyDataReader

import limb_phantom as P
import meshio
import sinew
from sinew.errors import SessionError
from sinew.schema import check_session
from sinew.session import run_session
from vdb_boxes import grid_box

KINDS = ["meshes", "fibers", "label_map"]


def _side(sign, n=24, length=30.0):
    s = np.linspace(0.0, length, n)
    w = 4.0 + 2.0 * np.sin(np.pi * s / length)
    return np.stack([-20.0 + sign * w, np.full(n, -25.0), 8.0 + s], axis=1).tolist()


def _session(ct_path, units, dir_name):
    return {
        "sinew_session": 1, "volume": {"path": ct_path}, "transfer_function": "ct_muscle",
        "regions": [dict(r, color=[0.1 * r["id"], 0.5, 0.2]) for r in P.REGIONS], "marks": P.marks(),
        "classification": {"fill_unseeded": True},
        "muscles": [{"name": "soleus medial", "plane": {"origin": [-20, -25, 8], "u": [0, 0, 1], "v": [1, 0, 0]},
                     "strokes": [_side(1), _side(-1)], "stations": 24, "fiber_count": 40,
                     "tendon": {"mode": "rear", "fraction": 0.25},
                     "on_collision": "report"}],  # it reaches the phantom's fat: the exports are tested here
        "muscle_volume": {"upsample": 1},
        "output": {"dir": dir_name, "units": units, "export": KINDS},
    }


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """{"mm": (out folder, CT affine as nibabel reads the input), "m": ...}."""
    base = tmp_path_factory.mktemp("exports")
    values, _, affine = P.make_phantom()
    # A NIfTI CT (RAS): nibabel's affine is what the label map must carry.
    nibabel.save(nibabel.Nifti1Image(np.ascontiguousarray(values.transpose(2, 1, 0)), affine),
                 str(base / "ct.nii.gz"))
    # The same CT as an LPS NRRD: its world x and y are negated RAS.
    sinew.write_nrrd(str(base / "ct.nrrd"), sinew.Volume(values, affine, "HU"))
    header = (base / "ct.nrrd").read_bytes().replace(b"space dimension: 3", b"space: left-posterior-superior")
    (base / "ct.nrrd").write_bytes(header)
    out = {}
    for units, ct, ras in (("mm", "ct.nii.gz", affine), ("m", "ct.nrrd", np.diag([-1, -1, 1, 1]) @ affine)):
        report, *_ = run_session(_session(ct, units, f"out_{units}"), str(base), log=lambda *_: None)
        out[units] = (base / f"out_{units}", ras, report)
    return out


def vdb_print(path):
    """vdb_print -l -m as {grid name: {"type", "class", "vector_type", "voxel_size", "origin"}}
    and the file metadata."""
    text = subprocess.run(["vdb_print", "-l", "-m", str(path)], capture_output=True, text=True, check=True).stdout
    head, *blocks = re.split(r"\n\s*\nName: ", text)
    meta = dict(re.findall(r"^(\w+): (.*)$", head, re.M))
    grids = {}
    for b in blocks:
        g = {"type": re.search(r"Type: (\S+)", b).group(1), "class": re.search(r"^\s+class: (.+)$", b, re.M).group(1),
             "voxel_size": [float(x) for x in re.search(r"voxel size: (.+)", b).group(1).split()]}
        vt = re.search(r"^\s+vector_type: (.+)$", b, re.M)
        g["vector_type"] = vt.group(1) if vt else None
        rows = re.findall(r"\[([-\d.e, ]+)\]\s*$", b.split("index to world:")[1], re.M)
        g["origin"] = [float(x) for x in rows[3].split(",")[:3]]
        grids[b.split("\n", 1)[0].strip()] = g
    return meta, grids


def test_vdbs_follow_openvdb_and_houdini_conventions(runs):
    for units, (out, _, _) in runs.items():
        scale = 1.0 if units == "mm" else 1e-3
        meta, grids = vdb_print(out / "muscles.vdb")
        assert grids["label"]["type"] == "Tree_int32_5_4_3"
        assert grids["fiber_direction"]["type"] == "Tree_vec3s_5_4_3"
        assert grids["fiber_direction"]["vector_type"] == "contravariant relative"
        for name in ("muscle", "tendon", "density"):
            assert grids[name]["class"] == "fog volume", name
        assert grids["ct"]["class"] == "unknown"  # HU: no class of OpenVDB's fits
        for g in grids.values():
            np.testing.assert_allclose(g["voxel_size"], [scale], rtol=1e-9)
        np.testing.assert_allclose(grids["ct"]["origin"], np.array([-48.0, -48.0, 0.0]) * scale, atol=1e-9)
        assert meta["units"] == units
        assert meta["source_ct"] == ("../ct.nii.gz" if units == "mm" else "../ct.nrrd")  # no absolute path
        meta, grids = vdb_print(out / "labels.vdb")
        assert grids["label"]["type"] == "Tree_int32_5_4_3" and meta["units"] == units
        assert not os.path.isabs(meta["source"])
        meta, grids = vdb_print(out / "ct.vdb")
        assert meta["units"] == units and not os.path.isabs(meta["source"])
        # The NRRD says its values are HU; a NIfTI has no word for it.
        assert meta.get("value_units") == ("HU" if units == "m" else None)


def test_pyopenvdb_reads_the_float_and_vector_grids(runs):
    out, _, _ = runs["mm"]
    direction = pyopenvdb.read(str(out / "muscles.vdb"), "fiber_direction")
    assert direction.valueTypeName == "vec3s" and direction.vectorType == "contravariant relative"
    lo, hi = direction.evalActiveVoxelBoundingBox()
    dense = np.zeros((*(np.subtract(hi, lo) + 1), 3), np.float32)
    direction.copyToArray(dense, ijk=lo)
    norm = np.linalg.norm(dense, axis=-1)
    assert (norm > 0).sum() == direction.activeVoxelCount()
    np.testing.assert_allclose(norm[norm > 0], 1.0, atol=1e-5)  # unit tangents
    muscle = pyopenvdb.read(str(out / "muscles.vdb"), "muscle")
    lo, hi = muscle.evalMinMax()
    assert muscle.gridClass == "fog volume" and 0.0 < lo and hi <= 1.0
    out_m, _, _ = runs["m"]
    muscle_m = pyopenvdb.read(str(out_m / "muscles.vdb"), "muscle")
    assert muscle_m.transform.voxelSize() == pytest.approx((1e-3,) * 3)
    assert muscle_m.activeVoxelCount() == muscle.activeVoxelCount()


def test_nifti_label_map_has_the_cts_affine_and_its_labels(runs):
    for units, (out, ras, report) in runs.items():
        img = nibabel.load(str(out / "labels.nii.gz"))
        np.testing.assert_allclose(img.affine, ras, atol=1e-5)
        np.testing.assert_allclose(img.get_qform(), ras, atol=1e-5)  # for readers that prefer the qform
        assert img.header.get_intent()[0] == "label" and img.get_data_dtype() == np.uint8
        labels = np.asarray(img.dataobj)  # (x, y, z)
        counts = {r: int((labels == i).sum()) for r, i in ((r, v["id"]) for r, v in
                                                             report["classification"]["regions"].items())}
        assert counts == {r: v["voxels"] for r, v in report["classification"]["regions"].items()}
        assert labels.shape == P.DIMS
        # The bone at its centre, air in a corner (world through the affine, so geometry too).
        ijk = np.rint(np.linalg.solve(ras, [(P.BONE_CENTRE[0] + 7 - 48) * (1 if units == "mm" else -1),
                                            (P.BONE_CENTRE[1] - 48) * (1 if units == "mm" else -1), 24, 1]))
        assert labels[tuple(ijk[:3].astype(int))] == P.BONE
        assert labels[1, 1, 10] == P.AIR


def test_nrrd_label_map_and_colour_table_for_slicer(runs):
    for units, (out, _, report) in runs.items():
        nii = np.asarray(nibabel.load(str(out / "labels.nii.gz")).dataobj)
        reader = vtkNrrdReader()
        reader.SetFileName(str(out / "labels.seg.nrrd"))
        reader.Update()
        image = reader.GetOutput()
        assert image.GetDimensions() == P.DIMS
        np.testing.assert_allclose(image.GetOrigin(), [-48.0, -48.0, 0.0])  # the CT's own axes, in mm
        values = vtk_to_numpy(image.GetPointData().GetScalars()).reshape(P.DIMS[::-1])  # x fastest
        np.testing.assert_array_equal(values.transpose(2, 1, 0), nii)
        head = (out / "labels.seg.nrrd").read_bytes().split(b"\n\n", 1)[0].decode()
        assert ("space: left-posterior-superior" if units == "m" else "space: right-anterior-superior") in head
        fields = dict(re.findall(r"^(\w+):=(.*)$", head, re.M))
        names = {fields[f"Segment{k}_Name"]: int(fields[f"Segment{k}_LabelValue"])
                 for k in range(sum(1 for f in fields if f.endswith("_LabelValue")))}
        present = {r: v["id"] for r, v in report["classification"]["regions"].items() if v["voxels"]}
        assert names == present
        rows = [line.split() for line in (out / "labels.ctbl").read_text().splitlines() if not line.startswith("#")]
        assert rows[0][:2] == ["0", "unclassified"]
        table = {int(r[0]): r[1] for r in rows[1:]}
        assert table == {r["id"]: r["name"] for r in P.REGIONS}
        assert all(len(r) == 6 and all(0 <= int(c) <= 255 for c in r[2:]) for r in rows)


def _closed_manifold(triangles):
    """Every edge in exactly two triangles, once each way (closed, consistently oriented), and
    every vertex's triangles one fan (manifold)."""
    t = np.asarray(triangles)
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    keys = {tuple(e) for e in directed.tolist()}
    assert len(keys) == len(directed), "an edge is used twice the same way"
    assert all((b, a) in keys for a, b in keys), "an edge has one triangle only (a hole)"
    # Per vertex: the opposite edges of its triangles chain into one cycle.
    nxt = {}
    for a, b, c in t.tolist():
        for v, p, q in ((a, b, c), (b, c, a), (c, a, b)):
            nxt.setdefault(v, {})[p] = q
    for v, ring in nxt.items():
        start = next(iter(ring))
        p, n = start, 0
        while True:
            p, n = ring[p], n + 1
            if p == start:
                break
        assert n == len(ring), f"vertex {v} joins two surfaces (not manifold)"


def _signed_volume(points, triangles):
    p = np.asarray(points)[np.asarray(triangles)]
    return np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0


def test_muscle_surfaces_are_closed_manifold_and_fill_the_muscle_grids(runs):
    for units, (out, _, _) in runs.items():
        for grid, stem in (("muscle", "muscle_soleus_medial"), ("tendon", "muscle_soleus_medial_tendon")):
            ply = meshio.read(str(out / f"{stem}.ply"))
            obj = meshio.read(str(out / f"{stem}.obj"))
            tri = ply.cells_dict["triangle"]
            np.testing.assert_allclose(obj.points, ply.points, rtol=1e-6)
            np.testing.assert_array_equal(obj.cells_dict["triangle"], tri)
            _closed_manifold(tri)
            assert _signed_volume(ply.points, tri) > 0  # faces point outwards
            lo, hi, voxel = grid_box(out / "muscles.vdb", grid)
            np.testing.assert_allclose(ply.points.min(axis=0), lo, atol=voxel * 1.01)
            np.testing.assert_allclose(ply.points.max(axis=0), hi, atol=voxel * 1.01)
    # Metres are millimetres scaled.
    mm = meshio.read(str(runs["mm"][0] / "muscle_soleus_medial.ply")).points
    m = meshio.read(str(runs["m"][0] / "muscle_soleus_medial.ply")).points
    np.testing.assert_allclose(m * 1e3, mm, atol=1e-3)  # (both CTs hold the same world numbers)


def test_fiber_curves_as_vtk_polydata_and_obj_polylines(runs):
    out, _, _ = runs["mm"]
    fibers = json.loads((out / "fibers.json").read_text())["muscles"][0]
    points = np.array(fibers["fibers"])
    reader = vtkPolyDataReader()
    reader.SetFileName(str(out / "fibers.vtk"))
    reader.ReadAllScalarsOn()
    reader.Update()
    poly = reader.GetOutput()
    assert poly.GetNumberOfLines() == 40
    np.testing.assert_allclose(vtk_to_numpy(poly.GetPoints().GetData()), points.reshape(-1, 3), atol=1e-4)
    tendon = vtk_to_numpy(poly.GetPointData().GetArray("tendon"))
    np.testing.assert_array_equal(tendon, np.array(fibers["tendon"]).ravel())
    assert set(vtk_to_numpy(poly.GetCellData().GetArray("muscle"))) == {0}
    lines = vtk_to_numpy(poly.GetLines().GetData()).reshape(40, 25)
    assert (lines[:, 0] == 24).all()
    obj = meshio.read(str(out / "fibers.obj"))
    np.testing.assert_allclose(obj.points, points.reshape(-1, 3), atol=1e-4)  # fibers.json: 4 decimals
    text = (out / "fibers.obj").read_text()
    assert text.count("\nl ") == 40 and "\no soleus_medial\n" in text


IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def _usd_list(text, decl):
    m = re.search(re.escape(decl) + r" = \[(.*?)\]\s*(?:\(|\n)", text, re.S)
    assert m, decl
    return m.group(1)


def test_usda_basis_curves_follow_the_schema(runs):
    for units, (out, _, _) in runs.items():
        text = (out / "fibers.usda").read_text()
        assert text.startswith("#usda 1.0\n")
        layer = text.split(")", 1)[0]
        assert re.search(r'defaultPrim = "Sinew"', layer) and re.search(r'upAxis = "Z"', layer)
        assert float(re.search(r"metersPerUnit = ([\d.e-]+)", layer).group(1)) == (1e-3 if units == "mm" else 1.0)
        assert text.count("{") == text.count("}")
        prims = re.findall(r'def (\w+) "([^"]*)"', text)
        assert prims[:2] == [("Xform", "Sinew"), ("Scope", "Fibers")]
        curves = [name for kind, name in prims if kind == "BasisCurves"]
        assert curves == ["soleus_medial"] and all(re.fullmatch(IDENT, n) for n in curves)
        body = text.split('def BasisCurves "soleus_medial"', 1)[1]
        assert 'uniform token type = "linear"' in body and 'uniform token wrap = "nonperiodic"' in body
        counts = [int(c) for c in _usd_list(body, "int[] curveVertexCounts").split(",")]
        pts = re.findall(r"\(([-\d.e]+), ([-\d.e]+), ([-\d.e]+)\)", _usd_list(body, "point3f[] points"))
        assert counts == [24] * 40 and len(pts) == sum(counts)
        # Linear curves need at least 2 vertices each; widths: one (constant) or one per vertex.
        assert min(counts) >= 2
        widths = _usd_list(body, "float[] widths").split(",")
        mode = re.search(r'float\[\] widths = \[.*?\] \(\s*interpolation = "(\w+)"', body, re.S).group(1)
        assert (mode, len(widths)) in (("constant", 1), ("vertex", len(pts)))
        tendon = _usd_list(body, "int[] primvars:tendon").split(",")
        assert len(tendon) == len(pts) and set(map(str.strip, tendon)) <= {"0", "1"}
        extent = np.array(re.findall(r"\(([-\d.e]+), ([-\d.e]+), ([-\d.e]+)\)",
                                     _usd_list(body, "float3[] extent")), float)
        p = np.array(pts, float)
        np.testing.assert_allclose(extent, [p.min(axis=0), p.max(axis=0)], atol=1e-6)


def test_the_run_reports_every_export_and_gzip_files_are_whole(runs):
    out, _, report = runs["mm"]
    outputs = report["outputs"]
    for key in ("label_map_nifti", "label_map_nrrd", "label_map_colour_table", "muscles_fibers_obj",
                "muscles_fibers_vtk", "muscles_fibers_usda", "muscles_surface_soleus medial_obj",
                "muscles_surface_soleus medial_tendon_ply"):
        assert os.path.isfile(outputs[key]) and os.path.dirname(outputs[key]) == str(out), key
    gzip.decompress((out / "labels.nii.gz").read_bytes())
    assert not [f for f in os.listdir(out) if f.startswith(".")]


@pytest.mark.parametrize("output, words", [
    ({"units": "cm"}, "output.units"),
    ({"export": ["meshes", "stl"]}, "output.export[1]"),
    ({"export": ["fibers", "fibers"]}, "twice"),
    ({"export": "meshes"}, "output.export"),
])
def test_bad_output_exports_are_session_errors(output, words):
    with pytest.raises(SessionError, match=re.escape(words)):
        check_session({"sinew_session": 1, "volume": "ct.nrrd", "output": output})


def test_exports_need_what_they_export():
    with pytest.raises(SessionError, match="'meshes' needs 'muscles'"):
        check_session({"sinew_session": 1, "volume": "ct.nrrd", "output": {"export": ["meshes"]}})
    with pytest.raises(SessionError, match="'label_map' needs 'marks'"):
        check_session({"sinew_session": 1, "volume": "ct.nrrd", "output": {"export": ["label_map"]}})
