import numpy as np
import pytest

import sinew


def test_volume_values_are_a_view_without_copy(tmp_path):
    arr = np.arange(24, dtype=np.float32).reshape(2, 3, 4)
    vol = sinew.Volume(arr)
    assert vol.dims == [4, 3, 2]
    view = vol.values
    assert view.shape == (2, 3, 4)
    view[1, 2, 3] = -5.0
    assert vol.values[1, 2, 3] == -5.0  # same memory
    del vol
    assert view[1, 2, 3] == -5.0  # the view keeps the volume alive


def test_demo_ct_loads_with_its_geometry(demo_ct):
    vol = sinew.read_volume(demo_ct)
    assert vol.dims == [137, 170, 350]
    assert list(vol.spacing) == [1, 1, 1]
    assert list(vol.origin) == [121, 198, 150]
    assert vol.value_range == [-1024.0, 1829.0]
    assert vol.units == "HU"
    assert vol.original_type == "int16"


def test_cpp_errors_are_python_exceptions(tmp_path):
    bad = tmp_path / "bad.nrrd"
    bad.write_bytes(b"NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\nxx")
    with pytest.raises(sinew.FileError, match="bad.nrrd.*truncated"):
        sinew.read_volume(str(bad))
    assert issubclass(sinew.FileError, sinew.SinewError)
    with pytest.raises(sinew.FileError, match="file not found"):
        sinew.read_volume(str(tmp_path / "none.nrrd"))
    with pytest.raises(sinew.FileError, match="unknown volume format"):
        (tmp_path / "x.xyz").write_text("x")
        sinew.read_volume(str(tmp_path / "x.xyz"))


def test_transfer_function_matches_the_ramp_model():
    tf = sinew.TransferFunction(-1000, 1000, [(0.25, 1, 0, 0, 0), (0.75, 0, 0, 1, 1)])
    rgba = tf.evaluate_normalised(np.array([0.0, 0.5, 1.0], dtype=np.float32))
    np.testing.assert_allclose(rgba[1], [0.5, 0, 0.5, 0.5])
    np.testing.assert_allclose(tf.evaluate(np.array([-2000.0]))[0], [1, 0, 0, 0])
    with pytest.raises(ValueError, match="interpolation"):
        sinew.TransferFunction(0, 1, [(0, 1, 1, 1, 1)], "EASE")
    with pytest.raises(sinew.SinewError, match="at least one"):
        sinew.TransferFunction(0, 1, [])


def test_vdb_round_trip_from_python(tmp_path):
    arr = np.full((3, 4, 5), -1024, dtype=np.float32)
    arr[1, 2, 3] = 55
    A = np.diag([2.0, 2.0, 3.0, 1.0])
    A[:3, 3] = [10, 20, 30]
    vol = sinew.Volume(arr, A, "HU")
    path = str(tmp_path / "v.vdb")
    sinew.write_vdb(path, [("ct", vol, -1024.0, "scalar")], {"generator": "test"})
    back = sinew.read_vdb(path, "ct")
    assert back.dims == [1, 1, 1]
    assert back.values[0, 0, 0] == 55
    np.testing.assert_allclose(back.origin, [10 + 2 * 3, 20 + 2 * 2, 30 + 3 * 1])


def test_mask_grids_hold_one_region_of_a_label_volume(tmp_path):
    import pyopenvdb

    rng = np.random.default_rng()
    ids = rng.integers(0, 4, (6, 7, 8)).astype(np.float32)
    labels = sinew.Volume(ids, np.eye(4), "")
    path = str(tmp_path / "m.vdb")
    sinew.write_vdb(path, [("region_2", labels, 0.0, "mask", 2), ("label", labels, 0.0, "label")])
    g = pyopenvdb.read(path, "region_2")
    assert g.gridClass == pyopenvdb.GridClass.FOG_VOLUME
    dense = np.zeros((8, 7, 6), np.float32)  # x, y, z
    g.copyToArray(dense, ijk=(0, 0, 0))
    np.testing.assert_array_equal(dense.transpose(2, 1, 0), (ids == 2).astype(np.float32))
    assert g.activeVoxelCount() == int((ids == 2).sum())
    with pytest.raises(ValueError, match="names its region"):
        sinew.write_vdb(path, [("region_2", labels, 0.0, "mask")])
    with pytest.raises(ValueError, match="names its region"):
        sinew.write_vdb(path, [("label", labels, 0.0, "label", 2)])
    with pytest.raises(sinew.SinewError, match="background 0"):
        sinew.write_vdb(path, [("region_2", labels, 1.0, "mask", 2)])
