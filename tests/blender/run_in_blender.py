"""Runs pytest inside Blender's Python: blender -b --factory-startup -P this -- [pytest args].

Blender's Python is the system Python 3.11, which sees Debian's python3-pytest."""
import os
import sys

import pytest

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
code = pytest.main(["-p", "no:cacheprovider", *args])
sys.stdout.flush()
sys.stderr.flush()
os._exit(int(code))
