"""The Blender properties' defaults are the native parameter structs' (their one source), and
the Blender layer registers from one place without import circles."""
import os
import re

import bpy
import pytest

from sinew.parameters import CLASSIFICATION, MUSCLE, MUSCLE_VOLUME


def _same(blender_value, native_value):
    if isinstance(native_value, float):
        return blender_value == pytest.approx(native_value, rel=1e-6)  # single-precision properties
    return blender_value == native_value


def _default(group, key):
    return group.bl_rna.properties[key].default


def test_classification_property_defaults_are_the_native_ones(addon):
    from sinew.blender.properties import CLASSIFICATION_KEYS, SinewClassifySettings

    assert set(CLASSIFICATION_KEYS) == set(CLASSIFICATION)
    s = bpy.context.scene.sinew  # a new scene holds them too
    for key in CLASSIFICATION_KEYS:
        assert _same(_default(SinewClassifySettings, key), CLASSIFICATION[key]), key
        assert _same(getattr(s, key), CLASSIFICATION[key]), key


def test_muscle_property_defaults_are_the_native_ones(addon):
    from sinew.blender.properties import MUSCLE_KEYS, SinewMuscleSettings

    native = {**{k: v for k, v in MUSCLE.items() if k != "tendon"}, **MUSCLE_VOLUME,
              **{f"tendon_{k}" if k != "taper_radius" else k: v for k, v in MUSCLE["tendon"].items()}}
    for key in (*MUSCLE_KEYS, "control_points"):
        assert _same(_default(SinewMuscleSettings, key), native[key]), key


def test_no_import_circle_and_operators_never_import_the_panels():
    """Inside sinew/blender/: module imports form no cycle; no operator module imports panels."""
    import sinew.blender as pkg

    folder = os.path.dirname(pkg.__file__)
    mods = {f[:-3] for f in os.listdir(folder) if f.endswith(".py") and f != "__init__.py"}
    graph = {}
    for m in mods:
        src = open(os.path.join(folder, m + ".py")).read()
        deps = set(re.findall(r"^\s*from \.(\w+) import", src, re.M))
        for names in re.findall(r"^\s*from \. import \(?([\w, \n]+)\)?", src, re.M):
            deps |= {n.strip() for n in names.split(",")}
        graph[m] = deps & mods
    assert not any("panels" in graph[m] for m in mods if m.endswith("_ops")), graph

    def visit(m, path):
        for d in graph[m]:
            assert d not in path, f"import circle: {' -> '.join(path + [d])}"
            visit(d, path + [d])
    for m in mods:
        visit(m, [m])
