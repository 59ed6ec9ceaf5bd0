"""The readers through the Python module: real data and the exceptions bad files raise."""
import gzip
import os
import shutil
import struct
import zlib

import numpy as np
import pytest

import sinew


def nifti_bytes(data, datatype=4, bitpix=16, dims=(4, 3, 2)):
    """A little-endian .nii: 348-byte header, 4 empty extension bytes, the samples."""
    header = bytearray(348)
    struct.pack_into("<i", header, 0, 348)
    struct.pack_into("<8h", header, 40, 3, *dims, 1, 1, 1, 1)
    struct.pack_into("<hh", header, 70, datatype, bitpix)
    struct.pack_into("<8f", header, 76, 1, 0.5, 0.75, 2, 1, 1, 1, 1)
    struct.pack_into("<f", header, 108, 352)
    header[344:348] = b"n+1\0"
    return bytes(header) + bytes(4) + data


def test_nifti_ct_equals_its_nrrd_copy(shared_data):
    ct = sinew.read_nifti(os.path.join(shared_data, "totalseg_abdomen", "example_ct_sm.nii.gz"))
    assert ct.dims == [122, 101, 30]
    assert np.allclose(ct.spacing, [3, 3, 3])
    assert ct.value_range == [-1100.0, 1207.0]
    nrrd = sinew.read_volume(os.path.join(shared_data, "totalseg_abdomen", "raw", "example_ct_sm.nhdr"))
    assert np.array_equal(ct.values, nrrd.values)
    assert np.allclose(ct.index_to_world, nrrd.index_to_world, atol=1e-3)


def test_dicom_series_in_hounsfield_units(shared_data):
    vol = sinew.read_volume(os.path.join(shared_data, "totalseg_abdomen", "example_ct_dicom"))
    assert vol.dims == [512, 512, 20]
    assert vol.spacing[2] == pytest.approx(2.0)
    assert vol.units == "HU"
    assert vol.value_range == [-1024.0, 1839.0]


def test_mixed_dicom_series_raise(shared_data, tmp_path):
    sample = os.path.join(shared_data, "vhf_lower_limb", "dicom_sample")
    shutil.copy(os.path.join(sample, "vhf.481.dcm"), tmp_path)
    ct = os.path.join(shared_data, "totalseg_abdomen", "example_ct_dicom")
    shutil.copy(os.path.join(ct, sorted(os.listdir(ct))[0]), tmp_path)
    with pytest.raises(sinew.FileError, match="holds 2 DICOM series"):
        sinew.read_dicom_series(str(tmp_path))
    with pytest.raises(sinew.FileError, match="not evenly spaced"):
        sinew.read_volume(sample)


def test_metaimage_round_trip_and_errors(tmp_path):
    samples = np.arange(24, dtype="<i2").reshape(2, 3, 4) - 1000
    header = ("ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementSpacing = 0.5 0.75 2\n"
              "Offset = 1 2 3\nElementType = MET_SHORT\nElementDataFile = {}\n")
    (tmp_path / "v.zraw").write_bytes(zlib.compress(samples.tobytes()))
    (tmp_path / "v.mhd").write_text("CompressedData = True\n" + header.format("v.zraw"))
    vol = sinew.read_volume(str(tmp_path / "v.mhd"))
    assert np.array_equal(vol.values, samples)
    assert list(vol.origin) == [1, 2, 3]
    (tmp_path / "short.mha").write_bytes(header.format("LOCAL").encode() + samples.tobytes()[:10])
    with pytest.raises(sinew.FileError, match="short.mha.*truncated"):
        sinew.read_metaimage(str(tmp_path / "short.mha"))
    (tmp_path / "gone.mhd").write_text(header.format("gone.raw"))
    with pytest.raises(sinew.FileError, match="gone.raw.*not found"):
        sinew.read_volume(str(tmp_path / "gone.mhd"))


def test_nifti_errors(tmp_path):
    data = np.arange(24, dtype="<i2").tobytes()
    good = tmp_path / "good.nii.gz"
    good.write_bytes(gzip.compress(nifti_bytes(data)))
    assert sinew.read_volume(str(good)).values[1, 2, 3] == 23
    cut = tmp_path / "cut.nii.gz"
    cut.write_bytes(gzip.compress(nifti_bytes(data))[:60])
    with pytest.raises(sinew.FileError, match="cut.nii.gz.*compressed data"):
        sinew.read_volume(str(cut))
    rgb = tmp_path / "rgb.nii"
    rgb.write_bytes(nifti_bytes(data, datatype=128, bitpix=24))
    with pytest.raises(sinew.FileError, match="unsupported NIfTI datatype"):
        sinew.read_nifti(str(rgb))
    huge = tmp_path / "huge.nii"
    huge.write_bytes(nifti_bytes(data, dims=(30000, 30000, 30000)))
    with pytest.raises(sinew.FileError, match="exceed the limit"):
        sinew.read_nifti(str(huge))


def test_slc_raw_and_errors(tmp_path):
    head = b"11111\n4 3 2\n8\n0.5 0.75 2\n1\n2\n0\n0\n0 0 X"
    samples = bytes(range(24))
    (tmp_path / "v.slc").write_bytes(head + samples)
    vol = sinew.read_slc(str(tmp_path / "v.slc"))
    assert vol.values.ravel().tolist() == list(range(24))
    assert list(vol.spacing) == [0.5, 0.75, 2]
    (tmp_path / "cut.slc").write_bytes(head + samples[:20])
    with pytest.raises(sinew.FileError, match="cut.slc.*truncated"):
        sinew.read_volume(str(tmp_path / "cut.slc"))
