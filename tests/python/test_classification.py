"""The classification stage from Python: phantom accuracy, the session path, bad input."""
import json
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import limb_phantom as P  # noqa: E402
import sinew  # noqa: E402
from sinew import classification as C  # noqa: E402


def tf_from_spec(spec):
    return sinew.TransferFunction(spec["window"][0], spec["window"][1], [tuple(s) for s in spec["stops"]],
                                  spec["interpolation"])


@pytest.fixture(scope="module")
def phantom():
    values, truth, affine = P.make_phantom()
    return sinew.Volume(values, affine, "HU"), truth


# The paper's method (seeded merging) with both harmonic modes, from the marks of a user who
# knows the phantom. The default method is held to its floors by simulated users
# (test_simulated_users.py).
METHODS = {"multiclass": {"method": "seeded_merging", "mode": "multiclass", "fill_unseeded": True},
           "paper": {"method": "seeded_merging", "mode": "paper", "fill_unseeded": True}}


@pytest.mark.parametrize("method", list(METHODS))
def test_phantom_dice_floors(phantom, method):
    volume, truth = phantom
    marks = P.marks()
    assert len(marks) <= 12
    views = {json.dumps(m["camera"], sort_keys=True) for m in marks}
    assert len(views) == 2
    labels, report = C.classify(volume, tf_from_spec(P.TRANSFER_FUNCTIONS["muscle"]), P.REGIONS, marks,
                                METHODS[method], resolve_tf=tf_from_spec)
    mode = METHODS[method]["mode"]
    assert labels.shape == truth.shape and labels.dtype == np.uint8
    for cls, name in P.NAMES.items():
        d = P.dice(labels, truth, cls)
        assert d >= 0.9, f"{name}: Dice {d:.3f} ({method})"
        assert report["regions"][name]["voxels"] == int((labels == cls).sum())
        assert report["regions"][name]["seeds"] > 0
    assert report["mode"] == mode
    assert report["unclassified_voxels"] == 0


def test_unseeded_regions_stay_unclassified_without_fill(phantom):
    volume, _ = phantom
    labels, report = C.classify(volume, tf_from_spec(P.TRANSFER_FUNCTIONS["muscle"]), P.REGIONS, P.marks(),
                                {"method": "seeded_merging", "fill_unseeded": False}, resolve_tf=tf_from_spec)
    assert report["unclassified_voxels"] == int((labels == 0).sum()) > 0


def test_a_click_labels_what_the_viewer_sees(phantom):
    """Through faint skin, fat and muscle onto opaque bone: the visible samples (what a click
    labels) are the bone's, though the ray samples the tissue in front first."""
    volume, truth = phantom
    faint = {"window": list(P.WINDOW), "interpolation": "LINEAR", "stops": [list(s) for s in P._stops([
        (-1024, 0, 0, 0, 0), (-300, *P.FAT_COLOUR, 0), (-200, *P.FAT_COLOUR, 0.012), (150, *P.SKIN_COLOUR, 0.012),
        (250, *P.BONE_COLOUR, 0.9), (1500, *P.BONE_COLOUR, 0.9)])]}
    rng = np.random.default_rng(7)
    flat, hu = truth.reshape(-1), np.asarray(volume.values).reshape(-1)
    for _ in range(5):  # rays from the front at random heights, through the bone's axis
        z, dx = rng.uniform(5, 43), rng.uniform(-3, 3)
        o = np.array([P.BONE_CENTRE[0] + dx - 48, -60.0, z])
        r = sinew.sample_ray(volume, tf_from_spec(faint), o, np.array([0.0, 1.0, 0.0]))
        # Partial volume: the cortex's first voxel may be muscle at its centre but is bone-valued.
        seen = [hu[r["voxels"][i]] for i in r["visible"]]
        assert seen and min(seen) >= 250, seen
        assert {P.SKIN, P.FAT, P.MUSCLE} <= {flat[v] for v in r["voxels"]}
        w = np.asarray(r["weights"])
        assert w[r["visible"]].sum() >= 0.5 * r["observed"][3] - 1e-6


def test_every_voxel_gets_a_region_and_a_confidence(phantom):
    """Region graph at defaults: no voxel left at 0; the confidence is lower where the result is
    wrong than where it is right (so the overlay points the next click where it helps)."""
    volume, truth = phantom
    labels, conf, report = C.classify(volume, tf_from_spec(P.TRANSFER_FUNCTIONS["muscle"]), P.REGIONS, P.marks()[::2],
                                      resolve_tf=tf_from_spec, with_confidence=True)
    assert report["method"] == "region_graph" and report["unclassified_voxels"] == 0 and (labels > 0).all()
    assert conf.shape == labels.shape and conf.dtype == np.uint8
    scored = truth != P.VESSEL
    wrong = labels != truth
    unsure, sure = scored & (conf < 128), scored & (conf >= 240)
    assert unsure.any() and wrong[unsure].mean() > 5 * wrong[sure].mean()
    json.dumps(report)  # the arrays stay out of the report


def test_class_models_keep_the_spread_of_the_clicked_values(phantom):
    """The report gives each clicked region's class model; its spread is never narrower than the
    values its clicks show (the phantom's tissues carry 12 HU of noise), even where all of a
    region's votes fall in one partition region (the skin, the bone: a spread of 0 before)."""
    volume, _ = phantom
    _, report = C.classify(volume, tf_from_spec(P.TRANSFER_FUNCTIONS["muscle"]), P.REGIONS, P.marks(),
                           resolve_tf=tf_from_spec)
    for name, centre in (("air", -1000), ("skin", 80), ("fat", -100), ("muscle", 50), ("bone", 450)):
        model = report["regions"][name]["class_model"]
        assert abs(model["centre"] - centre) < 30 and model["spread"] >= 5, (name, model)


def _ray_session(marks):
    return {"sinew_session": 1, "regions": P.REGIONS, "marks": marks,
            "classification": {"mode": "multiclass", "fill_unseeded": True}}


def test_classify_session_writes_labels_vdb(phantom, tmp_path):
    volume, truth = phantom
    # Bare index-space rays along x through bone and along y through air, under one TF.
    tf = tf_from_spec(P.TRANSFER_FUNCTIONS["bone"])
    air_tf = P.TRANSFER_FUNCTIONS["surface"]
    marks = [{"region": P.BONE, "ray": {"space": "index", "origin": [-5, P.BONE_CENTRE[1], 24], "direction": [1, 0, 0]}},
             {"region": P.AIR, "ray": {"space": "index", "origin": [2, -5, 10], "direction": [0, 1, 0]},
              "transfer_function": air_tf}]
    label_vol, report = C.classify_session(_ray_session(marks), volume, tf, out_dir=str(tmp_path),
                                           resolve_tf=tf_from_spec)
    path = tmp_path / "labels.vdb"
    assert report["labels_path"] == str(path) and path.exists()
    back = sinew.read_vdb(str(path), "label")
    assert back.dims == volume.dims
    np.testing.assert_allclose(np.asarray(back.index_to_world), np.asarray(volume.index_to_world), atol=1e-9)
    np.testing.assert_array_equal(back.values, label_vol.values)
    centre = (24, int(P.BONE_CENTRE[1]), int(P.BONE_CENTRE[0]) + 7)  # (z, y, x) in the cortex
    assert label_vol.values[centre] == P.BONE
    assert label_vol.values[10, 5, 2] == P.AIR
    assert set(report["timings_s"]) >= {"ray_sampling", "harmonic", "merging", "total"}
    assert report["labeled_points"] >= 2 and len(report["marks"]) == 2


def test_camera_mark_rays_follow_the_pixel(phantom):
    volume, _ = phantom
    cam = P.cameras()["front"]
    target = np.array([10.0, 0.0, 24.0])
    o, d = C.mark_rays({"region": 1, "pixel": P.project(cam, target), "camera": cam}, volume, 0)
    assert o.shape == (1, 3)
    to_target = (target - o[0]) / np.linalg.norm(target - o[0])
    np.testing.assert_allclose(d[0], to_target, atol=1e-9)
    o, d = C.mark_rays({"region": 1, "pixel": [200, 200], "camera": cam}, volume, 3)
    assert len(o) == 29


def test_bad_input_gives_clear_errors(phantom):
    volume, _ = phantom
    tf = tf_from_spec(P.TRANSFER_FUNCTIONS["bone"])
    through_bone = {"region": P.BONE, "ray": {"space": "index", "origin": [-5, P.BONE_CENTRE[1], 24], "direction": [1, 0, 0]}}
    with pytest.raises(sinew.SinewError, match="no marks"):
        C.classify(volume, tf, P.REGIONS, [])
    with pytest.raises(sinew.SinewError, match="at least two regions"):
        C.classify(volume, tf, P.REGIONS, [through_bone])
    with pytest.raises(sinew.SinewError, match=r"marks\[0\].*unknown region id 9"):
        C.classify(volume, tf, P.REGIONS, [dict(through_bone, region=9)])
    missing = {"region": P.AIR, "ray": {"space": "index", "origin": [-5, 500, 24], "direction": [1, 0, 0]}}
    with pytest.raises(sinew.SinewError, match=r"marks\[1\].*miss the volume"):
        C.classify(volume, tf, P.REGIONS, [through_bone, missing])
    with pytest.raises(sinew.SinewError, match="needs 'ray', 'rays', or 'pixel' and 'camera'"):
        C.classify(volume, tf, P.REGIONS, [{"region": 1}])
    with pytest.raises(sinew.SinewError, match="unknown parameter 'sigmaa'"):
        C.classify(volume, tf, P.REGIONS, [through_bone], {"sigmaa": 1})
    with pytest.raises(sinew.SinewError, match="mode must be"):
        C.classify(volume, tf, P.REGIONS, [through_bone], {"mode": "fuzzy"})


def test_nan_values_do_not_crash(phantom):
    volume, _ = phantom
    values = np.array(volume.values)
    values[20:28, 40:56, :] = np.nan
    vol = sinew.Volume(values, np.asarray(volume.index_to_world), "HU")
    labels, report = C.classify(vol, tf_from_spec(P.TRANSFER_FUNCTIONS["muscle"]), P.REGIONS, P.marks(),
                                {"fill_unseeded": True}, resolve_tf=tf_from_spec)
    assert np.all(labels[20:28, 40:56, :] == 0)
    assert report["regions"]["muscle"]["voxels"] > 0


def test_session_presets_through_the_session_resolver(demo_ct, tmp_path):
    """The session runner's call: presets resolved by sinew.transfer, the demo leg CT."""
    from sinew import transfer

    volume = sinew.read_volume(demo_ct)
    nx, ny, nz = volume.dims
    session = {
        "sinew_session": 1,
        "transfer_function": "ct_muscle",
        "regions": [{"id": 1, "name": "skin"}, {"id": 2, "name": "bone"}],
        "marks": [
            {"region": 1, "transfer_function": "ct_skin",
             "ray": {"space": "index", "origin": [nx / 2, -5, nz / 2], "direction": [0, 1, 0]}},
            {"region": 2, "transfer_function": {"preset": "ct_bone"},
             "ray": {"space": "index", "origin": [-5, ny / 2, nz / 2], "direction": [1, 0, 0]}},
        ],
        "classification": {"brush_radius_px": 2},
    }
    label_vol, report = C.classify_session(session, volume, transfer.transfer_function("ct_muscle"),
                                           out_dir=str(tmp_path), resolve_tf=transfer.transfer_function)
    assert (tmp_path / "labels.vdb").exists()
    assert label_vol.dims == volume.dims
    for name in ("skin", "bone"):
        assert report["regions"][name]["seeds"] > 0
        assert report["regions"][name]["voxels"] > 0
    json.dumps(report)  # report.json-ready


def test_one_more_click_reuses_the_region_graph(phantom):
    """A re-classification of the same volume (one more mark) does not cut the volume again and
    gives what a fresh classifier gives."""
    volume, _ = phantom
    tf = tf_from_spec(P.TRANSFER_FUNCTIONS["muscle"])
    marks = P.marks()
    C.classify(volume, tf, P.REGIONS, marks[:-1], resolve_tf=tf_from_spec)
    labels, report = C.classify(volume, tf, P.REGIONS, marks, resolve_tf=tf_from_spec)
    fresh = sinew.Volume(np.array(volume.values), np.asarray(volume.index_to_world), "HU")
    again, report2 = C.classify(fresh, tf, P.REGIONS, marks, resolve_tf=tf_from_spec)
    assert report["timings_s"]["merging"] < 1e-3 < report2["timings_s"]["merging"]
    np.testing.assert_array_equal(labels, again)
