"""Randomised hostile files through the Python API, as an outside reproducer set would try
them: valid files of every format, mutated (truncated, bytes flipped, lengths and header
numbers replaced by extremes), read in a child process limited as the reproducers are.
Every read must end in a volume or a sinew.SinewError: never a crash, an abort, another
exception or a read slower than 30 s."""
import gzip
import json
import os
import random
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

import bad_inputs as B
import sinew
from conftest import ADDON_DIR, REPRODUCER_LIMITS, SHARED_DATA

SEEDS = range(20)  # each seed mutates every format once
PER_FILE_S = 30
EXTREMES = [b"\xff\xff\xff\xff", b"\xff\xff\xff\x7f", b"\x00\x00\x00\x80", b"\x00\x00\x00\x00",
            b"\xff\xff\xff\xff\xff\xff\xff\x7f", b"\x00\x00\x80\x7f", b"\x00\x00\xc0\x7f"]  # incl. +inf, NaN
NUMBER_WORDS = ["inf", "-inf", "nan", "-1", "0", "9223372036854775807", "18446744073709551616",
                "1e308", "2147483648", "-2147483649", "0x10", "two", "3.5"]


def _valid_files(folder):
    """{name: (path of the file to mutate, other files it needs)}: one of each format."""
    data = B.samples()
    files = {}
    files["nrrd"] = B.write(folder, "v.nrrd", B.nrrd_header(B.base_fields()) + data)
    files["nrrd_gzip"] = B.write(folder, "g.nrrd", B.nrrd_header(B.base_fields(encoding="gzip")) + gzip.compress(data))
    files["nhdr"] = B.write(folder, "d.nhdr", B.nrrd_header(B.base_fields(**{"data file": "d.raw"})))
    B.write(folder, "d.raw", data)
    files["mhd"] = B.write(folder, "m.mhd", ("\n".join(B._mhd(ElementDataFile="m.raw")) + "\n").encode())
    B.write(folder, "m.raw", data)
    nii = B._nifti(lambda h: h)(os.path.join(folder, "nii"))
    files["nii"] = os.path.join(os.path.dirname(nii), "ct.nii")
    hu = np.frombuffer(data, "<i2").astype(np.float32).reshape(B.DIMS[::-1])
    vol = sinew.Volume(hu, np.diag([0.5, 0.5, 2.0, 1.0]), "HU")
    files["vdb"] = os.path.join(folder, "v.vdb")
    sinew.write_vdb(files["vdb"], [("ct", vol, -1000.0, "scalar")], {"source": "test"})
    dicom = os.path.join(SHARED_DATA, "vhf_lower_limb", "dicom_sample")
    if os.path.isdir(dicom):
        first = sorted(os.listdir(dicom))[0]
        files["dcm"] = os.path.join(folder, "slice.dcm")
        shutil.copy(os.path.join(dicom, first), files["dcm"])
    return files


def _mutate(data, rng, text_header):
    kind = rng.choice(["truncate", "flip", "extreme", "number", "splice"] if text_header
                      else ["truncate", "flip", "extreme", "extreme", "splice"])
    b = bytearray(data)
    if kind == "truncate":
        return bytes(b[:rng.randrange(0, len(b))]), kind
    if kind == "flip":
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        return bytes(b), kind
    if kind == "extreme":
        # Lengths and counts sit in the first few hundred bytes of every binary header.
        window = min(len(b), 1024)
        for _ in range(rng.randint(1, 3)):
            v = rng.choice(EXTREMES)
            i = rng.randrange(0, max(1, window - len(v)))
            b[i:i + len(v)] = v
        return bytes(b), kind
    if kind == "number":
        head_end = data.find(b"\n\n")
        head = data[:head_end if head_end > 0 else len(data)]
        numbers = list(re.finditer(rb"-?\d+(\.\d+)?", head))
        if numbers:
            m = rng.choice(numbers)
            b[m.start():m.end()] = rng.choice(NUMBER_WORDS).encode()
        return bytes(b), kind
    i, j = sorted(rng.randrange(len(b)) for _ in range(2))  # splice: a chunk repeated
    return bytes(b[:j] + b[i:j] + b[j:]), kind


CHILD = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
import sinew
progress = open(sys.argv[3], "w")
for path in json.load(open(sys.argv[2])):
    progress.write(path + "\n"); progress.flush()
    try:
        (sinew.read_vdb if path.endswith(".vdb") else sinew.read_volume)(path)
        outcome = "volume"
    except sinew.SinewError as e:
        outcome = "SinewError" if str(e) else "SinewError without a message"
    except BaseException as e:
        outcome = f"{type(e).__name__}: {e}"
    print(json.dumps([path, outcome]), flush=True)
"""


def _read_all(paths, folder):
    """Reads every path in one limited child; returns {path: outcome}, and names the file a
    crash or a hang happened on."""
    listing, progress = os.path.join(folder, "paths.json"), os.path.join(folder, "progress.txt")
    with open(listing, "w") as f:
        json.dump(paths, f)

    try:
        r = subprocess.run([sys.executable, "-c", CHILD, ADDON_DIR, listing, progress], capture_output=True,
                           text=True, timeout=PER_FILE_S + 2 * len(paths), preexec_fn=REPRODUCER_LIMITS)
    except subprocess.TimeoutExpired:
        pytest.fail(f"a read hung: {open(progress).read().splitlines()[-1]}")
    outcomes = dict(json.loads(line) for line in r.stdout.splitlines())
    if r.returncode != 0:
        last = open(progress).read().splitlines()[-1]
        pytest.fail(f"the reader process died ({r.returncode}) on {last}: {r.stderr[-2000:]}")
    return outcomes


def test_mutated_files_of_every_format_give_a_volume_or_a_sinew_error(tmp_path):
    files = _valid_files(str(tmp_path))
    paths, kinds = [], {}
    for seed in SEEDS:
        rng = random.Random(seed)
        for name, path in files.items():
            data = open(path, "rb").read()
            mutated, kind = _mutate(data, rng, name in ("nrrd", "nrrd_gzip", "nhdr", "mhd"))
            folder = tmp_path / f"s{seed}" / name
            folder.mkdir(parents=True)
            for other in os.listdir(os.path.dirname(path)):  # detached data beside the header
                if other.endswith(".raw"):
                    shutil.copy(os.path.join(os.path.dirname(path), other), folder / other)
            target = folder / os.path.basename(path)
            target.write_bytes(mutated)
            paths.append(str(target))
            kinds[str(target)] = kind
    outcomes = _read_all(paths, str(tmp_path))
    bad = {p: o for p, o in outcomes.items() if o not in ("volume", "SinewError")}
    assert not bad, "\n".join(f"{kinds[p]} {p}: {o}" for p, o in bad.items())
    assert len(outcomes) == len(paths)
    # The mutations must bite: most end in an error, not a silently read volume.
    assert sum(o == "SinewError" for o in outcomes.values()) > len(paths) // 3
