"""The real UI: a render template applied from F3 (its dialog confirmed with Enter), the
Render panel drawn, the key light selected and turned with R as an artist does, and the
fibers' line illumination following it."""
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bpy  # noqa: E402
import uitest  # noqa: E402
from mathutils import Matrix, Vector  # noqa: E402

import sinew  # noqa: E402
from sinew import modeling  # noqa: E402
from sinew.blender import muscle_object  # noqa: E402
from sinew.blender.ct_object import mm_to_world  # noqa: E402

sinew.register()
errors = []
sys.excepthook = lambda kind, value, tb: errors.append(f"{kind.__name__}: {value}")


def _phantom_with_a_muscle(window, area, region):
    def import_ct(path):
        with bpy.context.temp_override(window=window, area=area, region=region):
            assert bpy.ops.sinew.import_ct(filepath=path, preset="ct_muscle") == {"FINISHED"}

    ct = uitest.labeled_phantom(import_ct)
    side = lambda x: [[x, 215.0, z] for z in range(306, 356, 5)]  # noqa: E731 (beside the bone)
    out = tempfile.mkdtemp()
    report = modeling.model_session_muscles(
        {"muscles": [{"name": "m", "plane": {"origin": [127, 215, 330], "u": [0, 0, 1], "v": [1, 0, 0]},
                      "strokes": [side(125.5), side(128.5)], "fiber_count": 30, "stations": 24}]},
        sinew.read_volume(ct.sinew_ct.source), None, out, out)
    muscles = muscle_object.add_muscle_object(bpy.context, report["files"]["vdb"], min(ct.sinew_ct.spacing))
    muscles.matrix_world = mm_to_world(ct)
    return ct, muscles


def _light_input(muscles):
    """The key light direction the muscle material's line illumination reads (its drivers, as
    the evaluated scene has them)."""
    mat = muscles.active_material.evaluated_get(bpy.context.evaluated_depsgraph_get())
    node = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeVectorMath"
                and n.operation == "DOT_PRODUCT")
    return Vector(node.inputs[1].default_value)


def test_apply_a_template_from_f3_then_turn_its_key_light():
    window, area, region = uitest.view3d()
    area.spaces.active.show_region_ui = True
    yield from uitest.open_sidebar_tab(area, "Sinew")
    ct, muscles = _phantom_with_a_muscle(window, area, region)
    yield 0.5
    yield from uitest.f3(window, region, "apply render template")
    yield 0.5
    uitest.screenshot("ui_template_dialog.png")
    x, y = region.x + region.width // 2, region.y + region.height // 2
    window.event_simulate(type="RET", value="PRESS", x=x, y=y)  # the dialog's OK
    window.event_simulate(type="RET", value="RELEASE", x=x, y=y)
    yield 1.0
    scene = bpy.context.scene
    roles = {o["sinew_camera"] for o in scene.objects if o.get("sinew_camera")}
    assert roles == {"front", "back", "side"}, roles  # the first template: the atlas plate
    assert scene.camera.get("sinew_camera") == "front" and scene.sinew.display == "CONTEXT"
    assert any(o.get("sinew_context") for o in scene.objects)
    uitest.screenshot("ui_template_applied.png")

    yield from uitest.f3(window, region, "select key light")
    light = bpy.context.view_layer.objects.active
    assert light is not None and light.name == muscle_object.KEY_LIGHT, light
    before = _light_input(muscles)
    turned_from = light.matrix_world.to_3x3() @ Vector((0, 0, 1))
    assert before.angle(light.matrix_world.to_3x3() @ Vector((0, 0, 1))) < 1e-3
    # R, X, 90, Enter: the light turned a quarter about the world's x axis.
    x, y = region.x + region.width // 2, region.y + region.height // 2
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    for kind, text in (("R", "r"), ("X", "x"), ("NINE", "9"), ("ZERO", "0"), ("RET", "")):
        window.event_simulate(type=kind, value="PRESS", unicode=text, x=x, y=y) if text else \
            window.event_simulate(type=kind, value="PRESS", x=x, y=y)
        window.event_simulate(type=kind, value="RELEASE", x=x, y=y)
        yield 0.2
    yield 0.5
    bpy.context.view_layer.update()
    after = _light_input(muscles)
    axis = light.matrix_world.to_3x3() @ Vector((0, 0, 1))
    print("UI: key light", turned_from, "->", axis, "; the fibers read", before, "->", after)
    assert after.angle(Matrix.Rotation(1.5708, 3, "X") @ before) < 0.02, (before, after)
    assert after.angle(axis) < 1e-3
    uitest.screenshot("ui_key_light_turned.png")
    assert not errors, errors


uitest.run(globals())
