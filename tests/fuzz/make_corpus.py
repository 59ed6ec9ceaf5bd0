#!/usr/bin/env python3
"""Writes the seed corpora of the reader fuzz targets (docs/reliability.md).

Every seed is a small crop (16^3 voxels or less) of a real CT in ../shared/data, written in each
format the target reads, so mutations start from files that pass the readers: NRRD (attached,
detached, slice lists), MetaImage (.mha, .mhd + .raw/.zraw), NIfTI (.nii, .nii.gz, .hdr/.img,
a real header with its affine), VTK SLC (raw and run-length), raw (layout bytes + samples),
VDB (written by Sinew's own writer through the seed tool) and DICOM (real slices' headers with
their pixels cropped to 16x16, as explicit and implicit VR, single files and series).

    make_corpus.py OUT_DIR [--data ../shared/data] [--seed-tool BUILD/tests/fuzz/sinew_fuzz_seed]

OUT_DIR/<target>/ gets the seeds of each target (fuzz_<target>); nothing is written elsewhere.
Multi-file seeds join their files with the separator the harnesses split on (fuzz_common.h).
"""
import argparse
import gzip
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

import numpy as np

SEP = b"\n--8<--\n"
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def read_nhdr_raw(nhdr):
    """The int16 little-endian raw volume a shared/data .nhdr names, as a (z, y, x) array."""
    fields = {}
    with open(nhdr) as f:
        for line in f:
            if ":" in line and not line.startswith("#"):
                k, v = line.split(":", 1)
                fields[k.strip()] = v.strip()
    assert fields["type"] == "int16" and fields["encoding"] == "raw", nhdr
    nx, ny, nz = (int(s) for s in fields["sizes"].split())
    raw = os.path.join(os.path.dirname(nhdr), fields["data file"])
    return np.fromfile(raw, dtype="<i2").reshape(nz, ny, nx)


def crop(vol, n, at=(0.5, 0.5, 0.5)):
    """An n^3 block (fewer along a thin axis) around the relative position `at` (x, y, z)."""
    sl = []
    for axis, rel in zip((2, 1, 0), at):
        size = vol.shape[axis]
        m = min(n, size)
        start = min(max(int(size * rel) - m // 2, 0), size - m)
        sl.append((axis, slice(start, start + m)))
    index = [slice(None)] * 3
    for axis, s in sl:
        index[axis] = s
    return np.ascontiguousarray(vol[tuple(index)])


def put(out, target, name, data):
    folder = os.path.join(out, target)
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, name), "wb") as f:
        f.write(data)


# ---- NRRD ---------------------------------------------------------------------------------
NRRD_TYPES = {"int16": "<i2", "uint8": "u1", "float": "<f4", "double": "<f8", "int32": "<i4",
              "uint16": "<u2", "int8": "i1", "uint32": "<u4", "int64": "<i8", "uint64": "<u8"}


def nrrd_header(vol, type_name, encoding="raw", endian="little", data_file=None, extra=()):
    nz, ny, nx = vol.shape
    lines = ["NRRD0004", "# a crop of a shared/data CT (fuzz seed)", f"type: {type_name}", "dimension: 3",
             "space: left-posterior-superior", f"sizes: {nx} {ny} {nz}",
             "space directions: (1,0,0) (0,1,0) (0,0,1.5)", "kinds: domain domain domain",
             f"endian: {endian}", f"encoding: {encoding}", "space origin: (121,198,150)", *extra]
    if data_file:
        lines.append(f"data file: {data_file}")
    return ("\n".join(lines) + "\n").encode()


def samples(vol, dtype, endian="little"):
    dt = np.dtype(dtype).newbyteorder("<" if endian == "little" else ">")
    return vol.astype(dt).tobytes()


def nrrd_seeds(out, leg, head):
    t = "nrrd"
    put(out, t, "leg_int16_raw.nrrd", nrrd_header(leg, "int16") + b"\n" + samples(leg, "i2"))
    put(out, t, "head_int16_gzip.nrrd",
        nrrd_header(head, "short", "gzip") + b"\n" + gzip.compress(samples(head, "i2"), 6))
    small = crop(leg, 6)
    put(out, t, "leg_ascii.nrrd", nrrd_header(small, "int16", "ascii") + b"\n" +
        " ".join(str(int(v)) for v in small.ravel()).encode() + b"\n")
    f8 = crop(head, 8).astype(np.float32) / 1000.0
    put(out, t, "head_float_big.nrrd",
        nrrd_header(f8, "float", "raw", "big", extra=("spacings: 2 2 2", "byte skip: 0")) + b"\n" +
        samples(f8, "f4", "big"))
    u8 = np.clip(crop(leg, 4) // 8 + 128, 0, 255)
    put(out, t, "leg_uint8.nrrd", nrrd_header(u8, "unsigned char", extra=("content: leg", "min: 0", "max: 255"))
        + b"\n" + samples(u8, "u1"))
    d = crop(head, 4).astype(np.float64)
    put(out, t, "head_double.nrrd", nrrd_header(d, "double", "gzip") + b"\n" + gzip.compress(samples(d, "f8")))
    i4 = crop(leg, 4, (0.3, 0.3, 0.3)).astype(np.int32)
    put(out, t, "leg_int32_big_gzip.nrrd", nrrd_header(i4, "int", "gzip", "big") + b"\n" +
        gzip.compress(samples(i4, "i4", "big")))


def nrrd_detached_seeds(out, leg, head):
    t = "nrrd_detached"
    put(out, t, "leg_single.nhdr", nrrd_header(leg, "int16", data_file="d0.raw") + SEP + samples(leg, "i2"))
    sl = crop(leg, 12)[:4]
    put(out, t, "leg_printf_list.nhdr", nrrd_header(sl, "int16", data_file="d%d.raw 0 3 1") +
        b"".join(SEP + samples(s, "i2") for s in sl))
    two = crop(head, 10)[:2]
    put(out, t, "head_LIST.nhdr", nrrd_header(two, "short", data_file="LIST") + b"d0.raw\nd1.raw\n" +
        b"".join(SEP + samples(s, "i2") for s in two))
    put(out, t, "head_gzip.nhdr", nrrd_header(head, "int16", "gzip", data_file="d0.raw") + SEP +
        gzip.compress(samples(head, "i2")))
    sub = crop(leg, 8)
    put(out, t, "leg_skip.nhdr", nrrd_header(sub, "uint16", data_file="d0.raw", extra=("byte skip: 16",)) + SEP +
        b"\0" * 16 + samples(np.clip(sub + 1024, 0, None), "u2"))
    txt = crop(head, 4)
    put(out, t, "head_ascii_lineskip.nhdr",
        nrrd_header(txt, "short", "ascii", data_file="d0.raw", extra=("line skip: 1",)) + SEP +
        b"# first line skipped\n" + " ".join(str(int(v)) for v in txt.ravel()).encode())
    # The printf form of VTK's headsq sample, 1-based slice numbers and a step.
    put(out, t, "step_list.nhdr", nrrd_header(sl[:2], "short", data_file="d%d.raw 1 3 2") +
        SEP + b"" + SEP + samples(sl[0], "i2") + SEP + b"" + SEP + samples(sl[1], "i2"))


# ---- MetaImage ----------------------------------------------------------------------------
def mha_header(vol, etype, data_file, extra=()):
    nz, ny, nx = vol.shape
    lines = ["ObjectType = Image", "NDims = 3", "BinaryData = True", "BinaryDataByteOrderMSB = False",
             "TransformMatrix = 1 0 0 0 1 0 0 0 1", "Offset = 121 198 150", "CenterOfRotation = 0 0 0",
             "AnatomicalOrientation = RAI", "ElementSpacing = 1 1 1.5", f"DimSize = {nx} {ny} {nz}",
             *extra, f"ElementType = {etype}", f"ElementDataFile = {data_file}"]
    return ("\n".join(lines) + "\n").encode()


def metaimage_seeds(out, leg, head):
    t = "metaimage"
    put(out, t, "leg_local.mha", mha_header(leg, "MET_SHORT", "LOCAL", ("Modality = MET_MOD_CT",)) +
        samples(leg, "i2"))
    put(out, t, "head_detached.mhd", mha_header(head, "MET_SHORT", "d0.raw") + SEP + samples(head, "i2"))
    z = zlib.compress(samples(leg, "i2"))
    put(out, t, "leg_zraw.mhd", mha_header(leg, "MET_SHORT", "d0.zraw",
                                           ("CompressedData = True", f"CompressedDataSize = {len(z)}")) + SEP + z)
    f = crop(head, 8).astype(np.float32)
    hdr = mha_header(f, "MET_FLOAT", "d0.raw").replace(b"MSB = False", b"MSB = True")
    put(out, t, "head_float_msb.mhd", hdr + SEP + samples(f, "f4", "big"))
    u8 = np.clip(crop(leg, 6) // 8 + 128, 0, 255)
    put(out, t, "leg_uchar_headersize.mhd", mha_header(u8, "MET_UCHAR", "d0.raw", ("HeaderSize = 8",)) + SEP +
        b"\0" * 8 + samples(u8, "u1"))
    put(out, t, "leg_headersize_auto.mhd", mha_header(u8, "MET_UCHAR", "d0.raw", ("HeaderSize = -1",)) + SEP +
        b"\0" * 5 + samples(u8, "u1"))
    d = crop(head, 4).astype(np.float64)
    put(out, t, "head_double_zlocal.mha", mha_header(d, "MET_DOUBLE", "LOCAL", (
        "CompressedData = True", "ElementToIntensityFunctionSlope = 1", "ElementToIntensityFunctionOffset = -1024"))
        + zlib.compress(samples(d, "f8")))


# ---- NIfTI-1 ------------------------------------------------------------------------------
NIFTI_CODES = {"u1": (2, 8), "i2": (4, 16), "i4": (8, 32), "f4": (16, 32), "f8": (64, 64), "i1": (256, 8),
               "u2": (512, 16), "u4": (768, 32), "i8": (1024, 64), "u8": (1280, 64)}


def nifti_header(vol, dtype, endian="<", magic=b"n+1\0", vox_offset=352.0, base=None):
    nz, ny, nx = vol.shape
    h = bytearray(base[:348]) if base else bytearray(348)
    code, bits = NIFTI_CODES[dtype]
    struct.pack_into(endian + "i", h, 0, 348)
    struct.pack_into(endian + "8h", h, 40, 3, nx, ny, nz, 1, 1, 1, 1)
    struct.pack_into(endian + "hh", h, 70, code, bits)
    if not base:
        struct.pack_into(endian + "8f", h, 76, 1, 1.5, 1.5, 3, 1, 1, 1, 1)
        struct.pack_into(endian + "f", h, 112, 1.0)   # scl_slope
        struct.pack_into(endian + "f", h, 116, -1024.0)  # scl_inter
        struct.pack_into(endian + "hh", h, 252, 1, 1)  # qform_code, sform_code
        struct.pack_into(endian + "12f", h, 280, -1.5, 0, 0, 90, 0, 1.5, 0, -120, 0, 0, 3, 40)
        struct.pack_into(endian + "3f", h, 256, 0, 0, 1)  # quatern b c d
        h[123] = 10  # xyzt_units: mm, s
    struct.pack_into(endian + "f", h, 108, vox_offset)
    h[344:348] = magic
    return bytes(h)


def nifti_seeds(out, leg, head, shared):
    t = "nifti"
    put(out, t, "leg_int16.nii", nifti_header(leg, "i2") + b"\0" * 4 + samples(leg, "i2"))
    f = crop(head, 8).astype(np.float32)
    put(out, t, "head_float.nii", nifti_header(f, "f4") + b"\0" * 4 + samples(f, "f4"))
    put(out, t, "head_int16_big.nii", nifti_header(head, "i2", ">") + b"\0" * 4 + samples(head, "i2", "big"))
    put(out, t, "leg_int16.nii.gz", gzip.compress(nifti_header(leg, "i2") + b"\0" * 4 + samples(leg, "i2")))
    u8 = np.clip(crop(leg, 6) // 8 + 128, 0, 255)
    put(out, t, "leg_pair.hdr", nifti_header(u8, "u1", magic=b"ni1\0", vox_offset=0.0) + SEP + samples(u8, "u1"))
    # The real header of a TotalSegmentator CT (its sform and qform) over a crop of its data.
    real = os.path.join(shared, "totalseg_abdomen", "example_ct_sm.nii.gz")
    sm_nhdr = os.path.join(shared, "totalseg_abdomen", "raw", "example_ct_sm.nhdr")
    if os.path.exists(real) and os.path.exists(sm_nhdr):
        with gzip.open(real) as g:
            base = g.read(348)
        ct = crop(read_nhdr_raw(sm_nhdr), 12)
        put(out, t, "totalseg_real_header.nii", nifti_header(ct, "i2", base=base) + b"\0" * 4 + samples(ct, "i2"))
        seg = os.path.join(shared, "totalseg_abdomen", "example_seg.nii.gz")
        if os.path.exists(seg):
            with gzip.open(seg) as g:
                sbase = g.read(348)
            put(out, t, "totalseg_seg_header.nii", nifti_header(u8, "u1", base=sbase) + b"\0" * 4 + samples(u8, "u1"))


# ---- VTK SLC ------------------------------------------------------------------------------
def rle(data):
    """SLC run-length encoding: literal runs (high bit) and repeats, each at most 127 bytes."""
    out, i = bytearray(), 0
    while i < len(data):
        j = i
        while j < len(data) and j - i < 127 and data[j] == data[i]:
            j += 1
        if j - i >= 3:
            out += bytes([j - i, data[i]])
            i = j
            continue
        j = i
        while j < len(data) and j - i < 127 and not (j + 2 < len(data) and data[j] == data[j + 1] == data[j + 2]):
            j += 1
        out += bytes([0x80 | (j - i)]) + data[i:j]
        i = j
    return bytes(out) + b"\0"


def slc_seeds(out, headsq):
    t = "slc"
    u8 = (np.clip(headsq, 0, None) >> 4).clip(0, 255).astype(np.uint8)
    nz, ny, nx = u8.shape

    def header(comp, icon=2):
        return (f"11111 {nx} {ny} {nz} 8\n3.2 3.2 1.5\n2 0 0 {comp}\n{icon} {icon} X").encode() + \
            bytes(range(3 * icon * icon))

    put(out, t, "headsq_raw.slc", header(0) + u8.tobytes())
    body = b""
    for z in range(nz):
        r = rle(u8[z].tobytes())
        body += f"{len(r)} X".encode() + r
    put(out, t, "headsq_rle.slc", header(1) + body)
    put(out, t, "headsq_noicon.slc", header(0, 0) + u8.tobytes())


# ---- raw ----------------------------------------------------------------------------------
RAW_TYPES = {"i1": 0, "u1": 1, "i2": 2, "u2": 3, "i4": 4, "u4": 5, "i8": 6, "u8": 7, "f4": 8, "f8": 9}


def raw_layout(vol, dtype, big=False, header=0, spacing=(16, 16, 24)):
    nz, ny, nx = vol.shape
    return bytes([RAW_TYPES[dtype] | (0x80 if big else 0), nx, ny, nz, header, *spacing])


def raw_seeds(out, leg, head):
    t = "raw"
    put(out, t, "leg_int16.bin", raw_layout(leg, "i2") + samples(leg, "i2"))
    f = crop(head, 8).astype(np.float32)
    put(out, t, "head_float_big.bin", raw_layout(f, "f4", True) + samples(f, "f4", "big"))
    u8 = np.clip(crop(leg, 6) // 8 + 128, 0, 255)
    put(out, t, "leg_uint8_header.bin", raw_layout(u8, "u1", header=4) + b"HDR!" + samples(u8, "u1"))
    d = crop(head, 4)
    for dt in ("i4", "u2", "f8", "i8"):
        put(out, t, f"head_{dt}.bin", raw_layout(d, dt) + samples(d.astype(dt), dt))


# ---- VDB (Sinew's own writer) --------------------------------------------------------------
def vdb_seeds(out, leg, head, seed_tool):
    t = "vdb"
    if not (seed_tool and os.path.exists(seed_tool)):
        sys.exit("make_corpus: VDB seeds need --seed-tool BUILD/tests/fuzz/sinew_fuzz_seed (the fuzz build)")
    with tempfile.TemporaryDirectory() as tmp:
        for name, vol in (("leg16", leg), ("head8", crop(head, 8)), ("leg4", crop(leg, 4, (0.2, 0.7, 0.5)))):
            src = os.path.join(tmp, name + ".nrrd")
            with open(src, "wb") as f:
                f.write(nrrd_header(vol, "int16") + b"\n" + samples(vol, "i2"))
            dst = os.path.join(tmp, name + ".vdb")
            subprocess.run([seed_tool, "vdb", src, dst], check=True)
            with open(dst, "rb") as f:
                put(out, t, name + ".vdb", f.read())


# ---- DICOM --------------------------------------------------------------------------------
def dicom_elements(data):
    """(group, element, vr, value) of an explicit VR little endian file after its preamble."""
    assert data[128:132] == b"DICM"
    i, out = 132, []
    while i < len(data):
        g, e = struct.unpack_from("<HH", data, i)
        vr = data[i + 4:i + 6].decode("ascii")
        if vr in ("OB", "OW", "OF", "SQ", "UT", "UN"):
            n = struct.unpack_from("<I", data, i + 8)[0]
            i += 12
        else:
            n = struct.unpack_from("<H", data, i + 6)[0]
            i += 8
        if n == 0xFFFFFFFF:  # a sequence of undefined length: kept whole, up to its delimiter
            end = data.index(b"\xfe\xff\xdd\xe0\x00\x00\x00\x00", i) + 8
            out.append((g, e, "SQ?", data[i:end]))
            i = end
            continue
        out.append((g, e, vr, data[i:i + n]))
        i += n
    return out


def dicom_encode(elements, implicit=False):
    meta, body = b"", b""
    for g, e, vr, v in elements:
        if vr == "SQ?":  # undefined length, items as they were (explicit VR only)
            if not implicit:
                body += struct.pack("<HH2sHI", g, e, b"SQ", 0, 0xFFFFFFFF) + v
            continue
        if len(v) % 2:
            v += b"\0" if vr in ("UI", "OB", "OW") else b" "
        if g == 2 or not implicit:
            if vr in ("OB", "OW", "OF", "SQ", "UT", "UN"):
                enc = struct.pack("<HH2sHI", g, e, vr.encode(), 0, len(v)) + v
            else:
                enc = struct.pack("<HH2sH", g, e, vr.encode(), len(v)) + v
        else:
            enc = struct.pack("<HHI", g, e, len(v)) + v
        if g == 2:
            meta += enc
        else:
            body += enc
    # File meta group length first.
    meta_len = struct.pack("<HH2sHI", 2, 0, b"UL", 4, len(meta))
    return b"\0" * 128 + b"DICM" + meta_len + meta + body


def dicom_crop(path, n=16, implicit=False, position=None):
    with open(path, "rb") as f:
        data = f.read()
    els = dicom_elements(data)
    get = {(g, e): v for g, e, _, v in els}
    rows, cols = struct.unpack("<H", get[(0x28, 0x10)])[0], struct.unpack("<H", get[(0x28, 0x11)])[0]
    px = np.frombuffer(get[(0x7FE0, 0x10)], dtype="<i2" if get.get((0x28, 0x103)) == b"\1\0" else "<u2")
    px = px.reshape(rows, cols)
    r0, c0 = rows // 2 - n // 2, cols // 2 - n // 2
    tile = np.ascontiguousarray(px[r0:r0 + n, c0:c0 + n])
    out = []
    for g, e, vr, v in els:
        if (g, e) == (0x2, 0x0):
            continue
        if (g, e) == (0x2, 0x10) and implicit:
            v = b"1.2.840.10008.1.2\0"
        elif (g, e) in ((0x28, 0x10), (0x28, 0x11)):
            v = struct.pack("<H", n)
        elif (g, e) == (0x7FE0, 0x10):
            v = tile.tobytes()
        elif (g, e) == (0x20, 0x32) and position is not None:
            v = position.encode()
        out.append((g, e, vr, v))
    return dicom_encode(out, implicit)


def dicom_seeds(out, shared):
    t = "dicom"
    folder = os.path.join(shared, "vhf_lower_limb", "dicom_sample")
    names = sorted(n for n in os.listdir(folder) if n.endswith(".dcm"))
    pair = [os.path.join(folder, n) for n in names if n.startswith("vhf.")]
    ankle = [os.path.join(folder, n) for n in names if n.startswith("VHFCT")]
    put(out, t, "vhf_slice.dcm", dicom_crop(pair[0]))
    put(out, t, "vhf_slice_implicit.dcm", dicom_crop(pair[0], implicit=True))
    put(out, t, "ankle_slice.dcm", dicom_crop(ankle[0], 8))
    put(out, t, "vhf_series2.dcms", SEP.join(dicom_crop(p, 12) for p in pair))
    put(out, t, "ankle_series2_implicit.dcms", SEP.join(dicom_crop(p, 8, implicit=True) for p in ankle))
    # A three-slice series made of one slice at three positions (its step from ImagePositionPatient).
    put(out, t, "vhf_series3.dcms", SEP.join(dicom_crop(pair[0], 8, position=f"-250\\-250\\{-100 + z}")
                                             for z in range(3)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("--data", default=os.path.join(os.path.dirname(ROOT), "shared", "data"))
    ap.add_argument("--seed-tool", default=None, help="sinew_fuzz_seed of the fuzz build (VDB seeds)")
    args = ap.parse_args()
    shared = args.data
    leg = crop(read_nhdr_raw(os.path.join(shared, "vhf_lower_limb", "vhf_leg_right_1mm.nhdr")), 16)
    head = crop(read_nhdr_raw(os.path.join(shared, "vhm_head", "vhm_head_2mm.nhdr")), 16, (0.5, 0.4, 0.6))
    headsq = np.stack([np.fromfile(os.path.join(shared, "vtk_headsq", f"quarter.{z}"), dtype="<i2").reshape(64, 64)
                       for z in range(40, 48)])[:, 24:40, 24:40]
    if os.path.isdir(args.out):
        shutil.rmtree(args.out)
    nrrd_seeds(args.out, leg, head)
    nrrd_detached_seeds(args.out, leg, head)
    metaimage_seeds(args.out, leg, head)
    nifti_seeds(args.out, leg, head, shared)
    slc_seeds(args.out, np.ascontiguousarray(headsq))
    raw_seeds(args.out, leg, head)
    vdb_seeds(args.out, leg, head, args.seed_tool)
    dicom_seeds(args.out, shared)
    # The kept reproducers of earlier findings seed their target too, so every run replays them.
    findings = os.path.join(os.path.dirname(os.path.abspath(__file__)), "findings")
    for t in sorted(os.listdir(findings)):
        if os.path.isdir(os.path.join(args.out, t)):
            for f in sorted(os.listdir(os.path.join(findings, t))):
                put(args.out, t, "finding-" + f, open(os.path.join(findings, t, f), "rb").read())
    for t in sorted(os.listdir(args.out)):
        files = os.listdir(os.path.join(args.out, t))
        size = sum(os.path.getsize(os.path.join(args.out, t, f)) for f in files)
        print(f"make_corpus: {t}: {len(files)} seeds, {size} bytes")


if __name__ == "__main__":
    main()
