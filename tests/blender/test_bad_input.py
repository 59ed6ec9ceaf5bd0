"""The bad-input catalogue through Blender's operators in background mode: Import CT and
Load session report a clear error, cancel, and leave the scene as it was; Blender stays up."""
import json
import os
import sys

import bpy
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "python"))
import bad_inputs as B  # noqa: E402

SESSION_CASES = sorted(n for n in B.CASES if not n.startswith("output:"))
VOLUME_CASES = sorted(n for n in B.CASES if n.split(":")[0] in ("volume", "nrrd", "metaimage", "nifti"))


def _scene_state():
    return sorted(o.name for o in bpy.data.objects), len(bpy.data.volumes), len(bpy.context.scene.sinew.marks)


@pytest.mark.parametrize("name", SESSION_CASES)
def test_load_session_reports_and_leaves_the_scene(addon, tmp_path, name):
    make, words = B.CASES[name]
    path = make(str(tmp_path))
    before = _scene_state()
    with pytest.raises(RuntimeError, match="Sinew: cannot load the session: ") as err:
        bpy.ops.sinew.load_session(filepath=path)
    assert B.matches(str(err.value), words), str(err.value)
    assert _scene_state() == before


@pytest.mark.parametrize("name", VOLUME_CASES)
def test_import_reports_and_leaves_the_scene(addon, tmp_path, name):
    make, words = B.CASES[name]
    session = json.load(open(make(str(tmp_path))))
    path = os.path.join(str(tmp_path), session["volume"]["path"])
    if name == "volume: non-UTF-8 name":
        words = r"is not valid UTF-8"
    before = _scene_state()
    with pytest.raises(RuntimeError, match="Sinew: cannot import: ") as err:
        bpy.ops.sinew.import_ct(filepath=path)
    assert B.matches(str(err.value), words), str(err.value)
    assert _scene_state() == before
