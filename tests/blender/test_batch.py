"""The batch entry point, run as a user would: blender -b -P addon/sinew/batch.py -- SESSION."""
import json
import os
import subprocess

import bpy
import numpy as np

import sinew
from conftest import ROOT

ENTRY = os.path.join(ROOT, "addon", "sinew", "batch.py")


def run_batch(session_path):
    return subprocess.run([bpy.app.binary_path, "-b", "--factory-startup", "-P", ENTRY, "--",
                           str(session_path)], capture_output=True, text=True, timeout=300)


def test_batch_renders_the_session_and_writes_its_vdb(small_ct, tmp_path):
    session = tmp_path / "s.json"
    session.write_text(json.dumps({
        "sinew_session": 1, "volume": {"path": small_ct}, "transfer_function": "ct_bone",
        "output": {"dir": "out", "render": {"size": [40, 60], "samples": 2}}}))
    r = run_batch(session)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr
    out = tmp_path / "out"
    report = json.loads((out / "report.json").read_text())
    assert report["outputs"]["render_ct"] == str(out / "render.png")
    assert report["timings_s"]["render_ct"] > 0
    assert sinew.read_vdb(str(out / "ct.vdb")).value_range[1] == 1200
    img = bpy.data.images.load(str(out / "render.png"))
    px = np.array(img.pixels[:]).reshape(60, 40, 4)[..., :3]
    # The bone preset shows the bone cylinder in the middle and nothing at the sides.
    assert px[30, 20].mean() > px[30, 2].mean() + 0.3
    assert os.path.exists(out / "scene.blend")


def test_batch_with_a_bad_session_exits_nonzero_with_the_field(tmp_path):
    session = tmp_path / "s.json"
    session.write_text(json.dumps({"sinew_session": 1, "volume": {"path": "x.nrrd"},
                                   "transfer_function": {"window": [1, 0], "stops": []}}))
    r = run_batch(session)
    assert r.returncode == 2
    assert "transfer_function.window" in r.stderr
