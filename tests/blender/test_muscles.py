"""The muscles stage's VDB in Blender: every grid loads, the fiber direction as a vector grid."""
import os

import bpy
import numpy as np

import sinew
from sinew import modeling


def test_muscles_vdb_loads_in_blender(demo_ct, tmp_path):
    ct = sinew.read_volume(demo_ct)
    s = np.linspace(0.0, 60.0, 20)
    w = 5.0 + 2.0 * np.sin(np.pi * s / 60.0)
    side = lambda sign: [[181.0 + sign * wi, 313.0, 360.0 + si] for si, wi in zip(s, w)]
    session = {"muscles": [{"name": "m", "plane": {"origin": [181, 313, 360], "u": [0, 0, 1], "v": [1, 0, 0]},
                            "strokes": [side(1), side(-1)], "fiber_count": 60, "stations": 32}]}
    report = modeling.model_session_muscles(session, ct, None, str(tmp_path), str(tmp_path))
    vol = bpy.data.volumes.new("muscles")
    vol.filepath = report["files"]["vdb"]
    assert vol.grids.load(), vol.grids.error_message
    grids = {g.name: (g.data_type, g.channels) for g in vol.grids}
    assert grids["muscle"] == ("FLOAT", 1)
    assert grids["tendon"] == ("FLOAT", 1)
    assert grids["density"] == ("FLOAT", 1)
    assert grids["ct"] == ("FLOAT", 1)
    assert grids["fiber_direction"] == ("VECTOR_FLOAT", 3)
    assert "label" not in grids  # no label volume given
    assert os.path.getsize(report["files"]["fibers"]) > 0
