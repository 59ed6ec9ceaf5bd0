import json
import os
import subprocess
import sys

import numpy as np
import pytest

import sinew
from conftest import ADDON_DIR as ADDON


def run_cli(*args):
    env = dict(os.environ, PYTHONPATH=ADDON)
    return subprocess.run([sys.executable, "-m", "sinew", *args], env=env, capture_output=True,
                          text=True, timeout=120)


def phantom(tmp_path):
    hu = np.full((20, 16, 12), -1024.0, dtype=np.float32)
    hu[5:15, 4:12, 3:9] = 40.0
    A = np.eye(4)
    A[:3, :3] *= 2.0
    A[:3, 3] = [-10, 5, 7]
    sinew.write_nrrd(str(tmp_path / "ct" / "p.nrrd"), sinew.Volume(hu, A, "HU"))
    return hu


def write_session(tmp_path, **fields):
    s = {"sinew_session": 1, "volume": {"path": "ct/p.nrrd"}, "transfer_function": "ct_muscle",
         "output": {"dir": "result"}}
    s.update(fields)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(s))
    return path


def test_run_writes_ct_vdb_and_report_relative_to_the_session(tmp_path):
    hu = phantom(tmp_path)
    r = run_cli("run", str(write_session(tmp_path)))
    assert r.returncode == 0, r.stderr
    out = tmp_path / "result"
    report = json.loads((out / "report.json").read_text())
    assert report["volume"]["dims"] == [12, 16, 20]
    assert report["volume"]["spacing"] == [2.0, 2.0, 2.0]
    assert set(report["timings_s"]) >= {"load_volume", "write_ct_vdb"}
    back = sinew.read_vdb(str(out / "ct.vdb"), "ct")
    # Air is the inactive background, so the grid reads back as the tissue block.
    assert back.dims == [6, 8, 10]
    np.testing.assert_array_equal(back.values, hu[5:15, 4:12, 3:9])
    np.testing.assert_allclose(back.origin, [-10 + 2 * 3, 5 + 2 * 4, 7 + 2 * 5])
    assert not [f for f in os.listdir(out) if f.startswith(".tmp")]


@pytest.mark.parametrize("fields, words", [
    ({"sinew_session": 2}, "sinew_session"),
    ({"volume": {"path": ""}}, "volume.path"),
    ({"volume": {"path": "ct/none.nrrd"}}, "none.nrrd: file not found"),
    ({"transfer_function": "ct_nothing"}, "transfer_function.preset"),
    ({"transfer_function": {"window": [5, 1], "stops": [[0, 1, 1, 1, 1]]}}, "transfer_function.window"),
    ({"transfer_function": {"window": [0, 1], "stops": [[0, 1, 1, 1]]}}, "transfer_function.stops[0]"),
    ({"transfer_function": {"window": [0, 1], "stops": []}}, "transfer_function.stops"),
    ({"output": {"render": {"size": [0, 10]}}}, "output.render.size"),
])
def test_malformed_session_exits_nonzero_naming_the_field(tmp_path, fields, words):
    phantom(tmp_path)
    r = run_cli("run", str(write_session(tmp_path, **fields)))
    assert r.returncode != 0
    assert words in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_unreadable_session_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    r = run_cli("run", str(bad))
    assert r.returncode != 0 and "bad.json: not valid JSON" in r.stderr
    r = run_cli("run", str(tmp_path / "missing.json"))
    assert r.returncode != 0 and "session file not found" in r.stderr


def test_input_files_are_never_touched(tmp_path):
    phantom(tmp_path)
    src = tmp_path / "ct" / "p.nrrd"
    before = (src.stat().st_mtime_ns, src.read_bytes())
    assert run_cli("run", str(write_session(tmp_path))).returncode == 0
    assert (src.stat().st_mtime_ns, src.read_bytes()) == before
