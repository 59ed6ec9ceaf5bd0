"""Shared fixtures: the package under test comes from addon/ (built in place by CMake)."""
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "addon"))
SHARED_DATA = os.path.join(os.path.dirname(ROOT), "shared", "data")
DEMO_CT = os.path.join(ROOT, "data", "demo", "vhf_leg_right_1mm.nhdr")


@pytest.fixture
def shared_data():
    return SHARED_DATA


@pytest.fixture
def demo_ct():
    return DEMO_CT
