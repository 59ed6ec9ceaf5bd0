import json
import os

import numpy as np
import pytest

import sinew
from sinew import modeling

from conftest import ROOT


def side(sign, n=40, length=100.0, origin=(181.0, 313.0, 330.0)):
    s = np.linspace(0.0, length, n)
    w = 6.0 + 3.0 * np.sin(np.pi * s / length)
    o = np.asarray(origin)
    return np.stack([o[0] + sign * w, np.full(n, o[1]), o[2] + s], axis=1)


def session(**muscle):
    entry = {
        "name": "soleus",
        "plane": {"origin": [181.0, 313.0, 330.0], "u": [0, 0, 1], "v": [1, 0, 0]},
        "strokes": [side(1).tolist(), side(-1).tolist()],
        "stations": 48,
        "fiber_count": 80,
        "tendon": {"mode": "rear", "fraction": 0.25},
        "shape": "rotated",  # the paper's shape and its allowed_regions check; the fitted one: test_fitted_*
    }
    entry.update(muscle)
    return {
        "sinew_session": 1,
        "regions": [{"id": 1, "name": "skin"}, {"id": 2, "name": "muscle"}, {"id": 3, "name": "bone"}],
        "muscles": [entry],
        "muscle_volume": {"upsample": 1},
    }


@pytest.fixture(scope="module")
def ct():
    from conftest import DEMO_CT

    return sinew.read_volume(DEMO_CT)


def hu_labels(ct):
    hu = ct.values
    lab = np.zeros_like(hu)
    lab[(hu > -30) & (hu <= 150)] = 2
    lab[hu > 200] = 3
    return sinew.Volume(lab, ct.index_to_world)


def test_bindings_give_numpy_geometry_and_sinew_errors():
    plane = sinew.SlicingPlane([0, 0, 0], [0, 0, 1], [1, 0, 0])
    spec = sinew.muscle_from_strokes("m", plane, [side(1, origin=(0, 0, 0)), side(-1, origin=(0, 0, 0))])
    spec.stations, spec.fiber_count, spec.shape = 30, 25, "rotated"
    shape = sinew.build_shape(spec)
    fibers = sinew.build_fibers(spec, shape)
    assert fibers.points.shape == (25, 30, 3)
    assert fibers.tendon.shape == (25, 30)
    assert shape.cross_sections.shape == (30, spec.ring_vertices, 3)
    np.testing.assert_allclose(shape.centre, 0.5 * (shape.side_a + shape.side_b))
    np.testing.assert_allclose(shape.axis, shape.centre, atol=1e-9)  # a symmetric section: its centroid
    np.testing.assert_allclose(shape.axis[:, 0], 0.0, atol=1e-6)
    assert shape.surface_triangles.max() == len(shape.surface_vertices) - 1
    with pytest.raises(sinew.SinewError, match="exactly two strokes"):
        sinew.muscle_from_strokes("m", plane, [side(1)])
    with pytest.raises(sinew.SinewError, match="at least 4"):
        sinew.fit_contour(plane, side(1)[:3])
    with pytest.raises(sinew.SinewError, match="parallel"):
        sinew.SlicingPlane([0, 0, 0], [1, 0, 0], [3, 0, 0])
    spec.fiber_count = 0
    with pytest.raises(sinew.SinewError, match="fiber count"):
        sinew.build_fibers(spec, shape)


def test_session_muscles_write_vdb_and_fibers(ct, tmp_path):
    report = modeling.model_session_muscles(session(), ct, None, str(tmp_path), "out")
    out = tmp_path / "out"
    assert report["files"] == {"vdb": str(out / "muscles.vdb"), "fibers": str(out / "fibers.json")}
    (m,) = report["muscles"]
    assert m["name"] == "soleus" and m["fiber_count"] == 80 and m["stations"] == 48
    assert m["axis_length_mm"] == pytest.approx(100.0, abs=0.01)
    assert 0.2 < m["tendon_fraction"] < 0.3
    assert "penetration" not in m  # no label volume
    vol = report["muscle_volume"]
    assert vol["dims"] == list(ct.dims) and vol["active_voxels"] > 1000

    ((name, pts, tendon),) = modeling.read_fibers_json(str(out / "fibers.json"))
    assert name == "soleus" and pts.shape == (80, 48, 3) and tendon.shape == (80, 48)
    assert tendon[:, -1].all() and not tendon[:, 0].any()
    muscle = sinew.read_vdb(str(out / "muscles.vdb"), "muscle")
    assert muscle.values.max() == pytest.approx(1.0, abs=0.05)
    assert muscle.values.min() >= 0.0
    # The active box of the muscle grid lies around the fibers (world mm).
    corner = muscle.origin
    assert np.all(corner >= pts.reshape(-1, 3).min(axis=0) - 4.0)
    density = sinew.read_vdb(str(out / "muscles.vdb"), "density")
    assert 0.5 < density.values.max() <= 1.0


def test_edited_control_points_reproduce_the_fitted_muscle(ct, tmp_path):
    plane = sinew.SlicingPlane([181.0, 313.0, 330.0], [0, 0, 1], [1, 0, 0])
    spec = sinew.muscle_from_strokes("soleus", plane, [side(1), side(-1)])
    contours = [{"control_points": spec.contour_a.curve.control_points.tolist()},
                {"control_points": spec.contour_b.curve.control_points.tolist()}]
    entry = session()["muscles"][0]
    edited = session(contours=contours)
    del edited["muscles"][0]["strokes"]
    a = modeling.build_muscle(entry, 0, ct)
    b = modeling.build_muscle(edited["muscles"][0], 0, ct)
    fa = sinew.build_fibers(a, sinew.build_shape(a)).points
    fb = sinew.build_fibers(b, sinew.build_shape(b)).points
    np.testing.assert_allclose(fa, fb, atol=1e-9)
    # The same muscle given in index coordinates lands in the same place.
    A = np.asarray(ct.index_to_world)
    to_index = np.linalg.inv(A)
    idx = lambda p: (np.c_[p, np.ones(len(p))] @ to_index.T)[:, :3]
    in_index = session(plane={"space": "index", "origin": idx(np.array([[181.0, 313.0, 330.0]]))[0].tolist(),
                              "u": [0, 0, 1], "v": [1, 0, 0]},
                       strokes=[idx(side(1)).tolist(), idx(side(-1)).tolist()])
    c = modeling.build_muscle(in_index["muscles"][0], 0, ct)
    np.testing.assert_allclose(sinew.build_fibers(c, sinew.build_shape(c)).points, fa, atol=1e-6)


def test_a_collision_is_refused_shrunk_to_fit_or_reported(ct, tmp_path):
    labels = hu_labels(ct)
    allowed = ["muscle", 0]  # 0: the fat septa between the HU bands
    # Moved 45 mm anteriorly (-y) the muscle's axis crosses the tibia: refused by default.
    s = session(translate=[0.0, -45.0, 0.0], allowed_regions=allowed)
    with pytest.raises(sinew.CollisionError, match="soleus.*leaves its allowed regions.*bone") as e:
        modeling.model_session_muscles(s, ct, labels, str(tmp_path), "out")
    assert len(e.value.check.colliding_stations) > 0 and 3 in e.value.check.hit_labels
    assert not (tmp_path / "out" / "muscles.vdb").exists()
    # Shrinking cannot clear an axis in bone: still refused, with what still collides.
    s["muscles"][0]["on_collision"] = "shrink"
    with pytest.raises(sinew.CollisionError, match="leaves its allowed regions"):
        modeling.model_session_muscles(s, ct, labels, str(tmp_path), "out")
    # Built anyway when the session says so, the collision in the report.
    s["muscles"][0]["on_collision"] = "report"
    report = modeling.model_session_muscles(s, ct, labels, str(tmp_path), "out")
    pen = report["muscles"][0]["penetration"]
    assert not pen["ok"] and pen["colliding_stations"] and 3 in pen["hit_labels"]
    label_grid = sinew.read_vdb(str(tmp_path / "out" / "muscles.vdb"), "label")
    assert label_grid.values.max() == 3.0

    # 20 mm anteriorly only its side grazes the tibia: shrink to fit builds it, narrower, clear.
    s = session(translate=[0.0, -20.0, 0.0], allowed_regions=allowed, on_collision="shrink")
    report = modeling.model_session_muscles(s, ct, labels, str(tmp_path), "fit")
    m = report["muscles"][0]
    assert m["penetration"]["ok"] and m["shrunk_to_fit"]["rounds"] >= 1
    assert m["mean_half_width_mm"] < m["shrunk_to_fit"]["drawn_mean_half_width_mm"]
    spec = modeling.build_muscle(s["muscles"][0], 0, ct)
    assert not sinew.check_muscle_penetration(spec, sinew.build_shape(spec), labels, [2, 0]).ok
    fit = sinew.shrink_to_fit(spec, labels, [2, 0])
    assert fit.check.ok and sinew.check_muscle_penetration(fit.spec, sinew.build_shape(fit.spec), labels, [2, 0]).ok


def test_bad_sessions_give_clear_errors(ct, tmp_path):
    bad = session()
    bad["muscles"][0]["strokes"] = bad["muscles"][0]["strokes"][:1]
    with pytest.raises(sinew.SinewError, match="exactly two strokes"):
        modeling.model_session_muscles(bad, ct, None, str(tmp_path), "out")
    with pytest.raises(sinew.SinewError, match="unknown keys"):
        modeling.model_session_muscles(session(colour="red"), ct, None, str(tmp_path), "out")
    with pytest.raises(sinew.SinewError, match="plane"):
        modeling.model_session_muscles(session(plane=None), ct, None, str(tmp_path), "out")
    with pytest.raises(sinew.SinewError, match="outside the volume"):
        modeling.model_session_muscles(session(translate=[0, 0, 500]), ct, None, str(tmp_path), "out")
    with pytest.raises(sinew.SinewError, match="fiber count"):
        modeling.model_session_muscles(session(fiber_count=0), ct, None, str(tmp_path), "out")
    with pytest.raises(sinew.SinewError, match="parallel"):
        modeling.model_session_muscles(session(plane={"origin": [181, 313, 330], "u": [0, 0, 1], "v": [0, 0, 2]}),
                                       ct, None, str(tmp_path), "out")
    assert modeling.model_session_muscles({"muscles": []}, ct, None, str(tmp_path), "out")["muscles"] == []


def test_context_plane_carries_a_muscle_that_fits_its_region():
    z, y, x = np.mgrid[0:60, 0:40, 0:40]
    blob = ((x - 20) / 8.0) ** 2 + ((y - 20) / 5.0) ** 2 + ((z - 30) / 25.0) ** 2 <= 1.0
    labels = sinew.Volume(np.where(blob, 2.0, 0.0).astype(np.float32))
    ctx = sinew.region_context(labels, 2, [20.0, 20.0, 30.0])
    assert ctx.voxel_count == int(blob.sum())
    np.testing.assert_allclose(ctx.centroid, [20, 20, 30], atol=0.05)
    assert abs(ctx.axes[2, 0]) > 0.999  # long axis along z
    assert abs(ctx.axes[0, 1]) > 0.999  # then x, the wider side
    plane = ctx.plane
    s = np.linspace(-15.0, 15.0, 30)
    w = 3.0 * np.cos(s / 20.0)
    strokes = [np.array([plane.to_world([si, wi]) for si, wi in zip(s, w)]),
               np.array([plane.to_world([si, -wi]) for si, wi in zip(s, w)])]
    spec = sinew.muscle_from_strokes("inside", plane, strokes)
    spec.thickness, spec.shape = 0.5, "rotated"
    shape = sinew.build_shape(spec)
    assert sinew.check_muscle_penetration(spec, shape, labels, [2]).ok
    wide = spec.scaled(3.0, ctx.centroid)
    result = sinew.check_muscle_penetration(wide, sinew.build_shape(wide), labels, [2])
    assert not result.ok and 0 in result.hit_labels  # air beside the blob (-1: past the volume)
    moved = spec.translated([0.0, 0.0, 5.0])
    np.testing.assert_allclose(sinew.build_shape(moved).axis, shape.axis + [0, 0, 5], atol=1e-9)
    turned = spec.rotated(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]), ctx.centroid)
    assert sinew.build_shape(turned).stations == shape.stations
    clone = spec.copy()
    clone.name = "clone"
    assert spec.name == "inside"


def test_demo_muscle_session(ct, tmp_path):
    from conftest import ROOT

    path = os.path.join(ROOT, "data", "demo", "leg_muscles_session.json")
    with open(path) as f:
        s = json.load(f)
    # The muscles-only variant models the demo's muscles (data/demo/leg_session.json) as they are.
    with open(os.path.join(ROOT, "data", "demo", "leg_session.json")) as f:
        demo = json.load(f)["muscles"]
    assert [{k: v for k, v in m.items() if k != "allowed_regions"} for m in demo] == s["muscles"]
    for m in s["muscles"]:
        m["allowed_regions"] = ["muscle", 0]  # 0: the fat between the HU bands
    report = modeling.model_session_muscles(s, ct, hu_labels(ct), os.path.dirname(path), str(tmp_path))
    assert [m["name"] for m in report["muscles"]] == ["gastrocnemius_lateral", "gastrocnemius_medial", "soleus",
                                                       "tibialis_anterior", "fibularis_longus"]
    # Upsampled twice: half-millimetre muscle grids.
    assert report["muscle_volume"]["voxel_size"] == [0.5, 0.5, 0.5]
    assert report["muscle_volume"]["dims"] == [2 * d for d in ct.dims]
    for m in report["muscles"]:
        assert m["penetration"]["ok"], m["name"]  # clear of bone in the HU labels
    entries = {m["name"]: m for m in s["muscles"]}
    for name, pts, tendon in modeling.read_fibers_json(report["files"]["fibers"]):
        entry = entries[name]
        assert pts.shape == (entry["fiber_count"], entry["stations"], 3)
        # Strokes run from the knee down: the rear tendon is the distal end, the session's
        # fraction of the axis (the same stations on every fiber).
        assert pts[:, -1, 2].max() < pts[:, 0, 2].min()
        per_station = tendon.any(axis=0)
        assert (tendon == per_station).all()
        first = int(np.argmax(per_station))
        assert per_station[first:].all() and not per_station[:first].any()
        axis = pts.mean(axis=0)
        along = np.r_[0, np.cumsum(np.linalg.norm(np.diff(axis, axis=0), axis=1))]
        assert 1 - along[first] / along[-1] == pytest.approx(entry["tendon"]["fraction"], abs=0.03)


def test_model_muscle_writes_only_muscle_grids_and_refuses_a_collision_naming_it(ct, tmp_path):
    # Muscle everywhere but bone in front of y = 290 mm (the soleus lies at y = 313).
    A = np.asarray(ct.index_to_world)
    y = A[1, 1] * np.arange(ct.dims[1]) + A[1, 3]
    lab = np.full(ct.values.shape, 2.0, np.float32)
    lab[:, y < 290.0, :] = 3.0
    labels = sinew.Volume(lab, ct.index_to_world)
    regions = {"skin": 1, "muscle": 2, "bone": 3}
    entry = session()["muscles"][0]
    path = str(tmp_path / "soleus.vdb")
    result = modeling.model_muscle(entry, ct, labels, regions, path)
    assert result["muscle"]["penetration"]["ok"]
    assert result["muscle_volume"]["active_voxels"] > 0
    muscle = sinew.read_vdb(path, "muscle")
    assert muscle.values.max() == pytest.approx(1.0, abs=1e-3)
    with pytest.raises(sinew.SinewError):
        sinew.read_vdb(path, "ct")  # the CT is the CT object's, not written again per muscle
    before = os.path.getmtime(path)
    # 45 mm anteriorly the muscle crosses the tibia: refused, named, and nothing written.
    with pytest.raises(sinew.SinewError, match=r"station \d+.*runs into .*bone"):
        modeling.model_muscle({**entry, "translate": [0.0, -45.0, 0.0]}, ct, labels, regions, path)
    assert os.path.getmtime(path) == before
    with pytest.raises(sinew.SinewError, match="muscle_volume"):
        modeling.model_muscle(entry, ct, labels, regions, path, {"upsampel": 2})


def test_collision_message_names_regions_muscles_outside_and_unclassified():
    class Pen:
        message = "muscle 'm' leaves its allowed regions at 3 station(s)"
        hit_labels = [3, -1, 0, 3, 9, modeling.MUSCLE_WALL_ID]

    walls = modeling.Walls(sinew.Volume(np.zeros((2, 2, 2), np.float32)), None, {"bone": 3})
    walls.muscles[modeling.MUSCLE_WALL_ID] = "gluteus"
    msg = modeling.collision_message(Pen(), walls)
    assert msg.endswith(": it runs into bone, muscle 'gluteus', outside the volume, region 9, unclassified")


def test_region_masks_vdb_carries_the_label_grid(tmp_path):
    from sinew import io

    ids = np.zeros((6, 5, 4), np.float32)
    ids[1:4, 1:3, 1:3] = 2
    ids[4, 3, 2] = 5
    A = np.eye(4)
    A[:3, 3] = [10, 20, 30]
    path = str(tmp_path / "labels.vdb")
    io.write_region_masks_vdb(path, sinew.Volume(ids, A, ""), [2, 5], {})
    back = io.cached_volume(path, io.LABEL_GRID)
    assert io.cached_volume(path, io.LABEL_GRID) is back  # read once per file version
    # Unclassified voxels are inactive: the grid covers the classified box, same world places.
    assert list(back.dims) == [2, 3, 4]
    np.testing.assert_allclose(np.asarray(back.index_to_world)[:3, 3], [11, 21, 31])
    np.testing.assert_array_equal(back.values, ids[1:5, 1:4, 1:3])
    assert sinew.read_vdb(path, "region_2").values.sum() == 12  # the masks are still there
    # Placed back on the CT's voxels: the whole volume, 0 outside the classified box.
    ct = sinew.Volume(np.zeros((6, 5, 4), np.float32), A, "HU")
    placed = io.cached_volume(path, io.LABEL_GRID, like=ct)
    assert list(placed.dims) == [4, 5, 6]
    np.testing.assert_array_equal(placed.values, ids)
    np.testing.assert_allclose(placed.index_to_world, A)
    shifted = A.copy()
    shifted[:3, 3] += 0.5  # half a voxel off: not the CT's grid
    with pytest.raises(sinew.SinewError, match="does not lie on the voxels"):
        io.placed_like(back, sinew.Volume(np.zeros((6, 5, 4), np.float32), shifted, ""))


def test_fitted_muscle_is_refused_only_by_what_the_labels_are_certain_of(ct, tmp_path):
    labels = hu_labels(ct)
    origin = (181.0, 313.0, 380.0)  # in the calf, clear of the fibula
    up = {"plane": {"origin": list(origin), "u": [0, 0, 1], "v": [1, 0, 0]},
          "strokes": [side(1, origin=origin).tolist(), side(-1, origin=origin).tolist()]}
    # The classification calls a band through the muscle skin (a wrong label): evidence, not a wall.
    wrong = np.array(labels.values)
    A = np.asarray(ct.index_to_world)
    k = int(round((origin[2] + 50.0 - A[2, 3]) / A[2, 2]))
    band = wrong[k - 3:k + 3]
    band[band == 2] = 1
    s = session(shape="fitted", **up)
    report = modeling.model_session_muscles(s, ct, sinew.Volume(wrong, ct.index_to_world), str(tmp_path), "out")
    m = report["muscles"][0]
    assert m["shape"] == "fitted" and m["penetration"]["ok"]
    # The paper's check, with muscle allowed, refuses the same strokes for the wrong label.
    with pytest.raises(sinew.CollisionError, match="runs into skin"):
        modeling.model_session_muscles(session(shape="rotated", allowed_regions=["muscle", 0], **up), ct,
                                       sinew.Volume(wrong, ct.index_to_world), str(tmp_path), "rotated")
    # The same muscle pushed into the tibia is refused, naming bone (a wall by default) ...
    s = session(shape="fitted", translate=[0.0, -45.0, 0.0], **up)
    with pytest.raises(sinew.CollisionError, match="runs into bone"):
        modeling.model_session_muscles(s, ct, labels, str(tmp_path), "out2")
    # ... but walls are the session's to name: without bone among them it builds.
    s["muscles"][0]["walls"] = []
    assert modeling.model_session_muscles(s, ct, labels, str(tmp_path), "out3")["muscles"][0]["penetration"]["ok"]


def test_fitted_muscles_of_a_session_are_bounded_by_each_other(ct, tmp_path):
    # Two muscles drawn in the calf on parallel planes 8 mm apart (y = 313 and 305): alone, each
    # reaches past the other's plane; in one session neither crosses the other's outline.
    s = session(shape="fitted")
    deep = dict(s["muscles"][0], name="deep", plane={"origin": [181.0, 305.0, 330.0], "u": [0, 0, 1], "v": [1, 0, 0]},
                strokes=[(side(1) + [0, -8, 0]).tolist(), (side(-1) + [0, -8, 0]).tolist()])
    s["muscles"].append(deep)

    def fiber_y(session, out):
        modeling.model_session_muscles(session, ct, None, str(tmp_path), out)
        return {n: p[..., 1] for n, p, _ in modeling.read_fibers_json(str(tmp_path / out / "fibers.json"))}

    alone = fiber_y(session(shape="fitted"), "alone")["soleus"]
    assert alone.min() < 305.0  # the CT alone lets it reach past the deep one's plane
    both = fiber_y(s, "both")
    assert both["soleus"].min() > 305.0 and both["deep"].max() < 313.0


def test_a_session_file_takes_the_shape_its_fit_and_walls():
    from sinew.schema import check_session
    from sinew.session import load_session

    s, _ = load_session(os.path.join(ROOT, "data", "demo", "leg_session.json"))
    s["muscles"][0].update(shape="rotated", fit={"reach": 1.5, "tolerance": 3.0, "smooth": 2}, walls=["bone"])
    check_session(s)
    ct = sinew.read_volume(os.path.join(ROOT, "data", "demo", s["volume"]["path"]))
    spec = modeling.build_muscle(s["muscles"][0], 0, ct)
    assert spec.shape == "rotated" and (spec.fit.reach, spec.fit.tolerance, spec.fit.smooth) == (1.5, 3.0, 2)
