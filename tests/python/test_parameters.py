"""One source for every default: the native parameter structs. Each Python-side default
(the session stages, the bound constructors, the error hierarchy's promises) must agree."""
import inspect
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import limb_phantom as P  # noqa: E402
import sinew  # noqa: E402
from sinew import classification, modeling  # noqa: E402
from sinew.parameters import CLASSIFICATION, MUSCLE, MUSCLE_VOLUME  # noqa: E402
from sinew.transfer import transfer_function  # noqa: E402


def test_defaults_are_the_native_structs():
    spec = sinew.MuscleSpec()
    for key in ("stations", "fiber_count", "thickness", "fiber_extent"):
        assert MUSCLE[key] == getattr(spec, key), key
    tendon = sinew.TendonSettings()
    assert MUSCLE["tendon"] == {"mode": tendon.mode, "fraction": tendon.fraction,
                                "taper_radius": tendon.taper_radius}
    assert spec.tendon.fraction == tendon.fraction
    # The values the design notes give (DESIGN 4 and 6); a changed native default shows here.
    assert CLASSIFICATION["srm_q"] == 1024 and CLASSIFICATION["sigma"] == pytest.approx(0.1)
    assert CLASSIFICATION["mode"] == "multiclass" and MUSCLE_VOLUME["line_width_voxels"] == 7.0
    assert CLASSIFICATION["method"] == "region_graph"


def test_python_keyword_defaults_are_the_native_ones():
    """Keyword defaults of the pure layer read the same source."""
    default = inspect.signature(classification.mark_rays).parameters["brush_radius_px"].default
    assert default == CLASSIFICATION["brush_radius_px"]


def test_a_session_without_parameters_runs_with_the_native_defaults():
    values, _, affine = P.make_phantom()
    volume = sinew.Volume(values, affine, "HU")
    tf = transfer_function(P.TRANSFER_FUNCTIONS["muscle"])
    _, report = classification.classify(volume, tf, P.REGIONS, P.marks(), resolve_tf=transfer_function)
    assert report["parameters"] == CLASSIFICATION


def test_a_muscle_entry_without_settings_gets_the_native_defaults(tmp_path):
    ct = sinew.Volume(np.zeros((40, 40, 40), np.float32), np.eye(4), "HU")
    entry = {"plane": {"origin": [20, 20, 20], "u": [1, 0, 0], "v": [0, 1, 0]},
             "strokes": [[[8, 16 + d, 20], [16, 16 + d, 20], [24, 16 + d, 20], [32, 16 + d, 20]] for d in (0, 8)]}
    spec = modeling.build_muscle(entry, 0, ct)
    assert (spec.stations, spec.fiber_count, spec.thickness, spec.fiber_extent) == tuple(
        MUSCLE[k] for k in ("stations", "fiber_count", "thickness", "fiber_extent"))
    assert (spec.tendon.mode, spec.tendon.fraction, spec.tendon.taper_radius) == tuple(MUSCLE["tendon"].values())


def test_one_exception_hierarchy():
    assert issubclass(sinew.FileError, sinew.SinewError) and issubclass(sinew.FileError, OSError)
    assert issubclass(sinew.SpecError, sinew.SinewError) and issubclass(sinew.SpecError, ValueError)
    assert issubclass(sinew.SessionError, sinew.SpecError)
    with pytest.raises(OSError, match="no_such.nrrd"):  # a native file error is caught as an OSError
        sinew.read_nrrd("/no_such.nrrd")
    with pytest.raises(sinew.SinewError):
        sinew.TendonSettings("sideways")
