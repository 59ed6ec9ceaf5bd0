"""Fixtures for tests that run inside Blender (see run_in_blender.py)."""
import os
import sys

import bpy
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "addon"))
DEMO_CT = os.path.join(ROOT, "data", "demo", "vhf_leg_right_1mm.nhdr")
SHARED_DATA = os.path.join(os.path.dirname(ROOT), "shared", "data")

import sinew  # noqa: E402


@pytest.fixture
def addon():
    """A fresh empty scene with the add-on registered; unregistered afterwards."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sinew.register()
    yield sinew
    sinew.unregister()


@pytest.fixture
def demo_ct():
    return DEMO_CT


@pytest.fixture
def small_ct(tmp_path):
    """A 40x30x60 mm leg-like phantom (air, fat, muscle, bone cylinders) as NRRD."""
    import numpy as np

    z, y, x = np.mgrid[0:60, 0:30, 0:40]
    r = np.hypot(x - 20, y - 15)
    hu = np.full((60, 30, 40), -1024.0, dtype=np.float32)
    hu[r < 13] = -100  # fat
    hu[r < 10] = 50    # muscle
    hu[r < 4] = 1200   # bone
    A = np.diag([1.0, 1.0, 1.0, 1.0])
    A[:3, 3] = [100, 200, 300]
    path = str(tmp_path / "phantom.nrrd")
    sinew.write_nrrd(path, sinew.Volume(hu, A, "HU"))
    return path
