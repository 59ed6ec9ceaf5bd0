"""Shared fixtures: the package under test is the one staged in the build tree (SINEW_ADDON_DIR)."""
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# The package under test is the one staged in the build tree (./run sets SINEW_ADDON_DIR to
# $BUILD/addon; build/addon when unset).
ADDON_DIR = os.environ.get("SINEW_ADDON_DIR") or os.path.join(ROOT, "build", "addon")
if not os.path.isfile(os.path.join(ADDON_DIR, "sinew", "__init__.py")):
    raise RuntimeError(f"no staged sinew package in {ADDON_DIR}: build first (./run build) "
                       "or set SINEW_ADDON_DIR to BUILD/addon")
sys.path.insert(0, ADDON_DIR)
SHARED_DATA = os.path.join(os.path.dirname(ROOT), "shared", "data")
DEMO_CT = os.path.join(ROOT, "data", "demo", "vhf_leg_right_1mm.nhdr")


def _limit_address_space():
    import resource
    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))


# The preexec_fn of a child run as the independent reproducers run it: 4 GiB of address space.
# None under ./run sanitize (SINEW_SANITIZED), whose ASan children reserve terabytes of shadow
# that no such limit allows.
REPRODUCER_LIMITS = None if os.environ.get("SINEW_SANITIZED") else _limit_address_space


@pytest.fixture
def shared_data():
    return SHARED_DATA


@pytest.fixture
def demo_ct():
    return DEMO_CT
