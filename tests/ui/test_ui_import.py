"""The real UI: import the demo CT, look at it with its material in the viewport and the
Sinew tab open, and switch the preset from the panel's property."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bpy  # noqa: E402
import uitest  # noqa: E402

import sinew  # noqa: E402

sinew.register()


def test_import_demo_and_show_the_sinew_tab():
    window, area, region = uitest.view3d()
    with bpy.context.temp_override(window=window, area=area, region=region):
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        assert bpy.ops.sinew.import_ct(filepath=uitest.DEMO_CT, preset="ct_skin_muscle_bone") == {"FINISHED"}
        obj = bpy.context.active_object
        assert obj.sinew_ct.is_ct
        space = area.spaces.active
        scene = bpy.context.scene
        scene.render.engine = "CYCLES"
        scene.cycles.preview_samples = 4
        scene.cycles.use_preview_denoising = False
        space.shading.type = "RENDERED"
        space.show_region_ui = True
        # Frame the leg from the front.
        bpy.ops.view3d.view_axis(type="FRONT")
        bpy.ops.view3d.view_selected()
    yield 1.0
    yield from uitest.open_sidebar_tab(area, "Sinew")
    yield 12.0  # material preview compiles shaders and loads the grid
    path = uitest.screenshot("ui_import.png")
    assert os.path.getsize(path) > 10000
    assert hasattr(bpy.types, "SINEW_PT_volume")


def test_ctrl_z_takes_an_import_back():
    """Importing is one undo step, as File > Import makes it: Ctrl+Z removes the CT object and
    its volume and Ctrl+Shift+Z brings them back."""
    window, area, region = uitest.view3d()
    before = {o.name for o in bpy.data.objects}
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.ed.undo_push(message="before the import")  # the first test's edits pushed none
        # undo=True: the undo step a user's invocation pushes (scripts push none by default).
        assert bpy.ops.sinew.import_ct("EXEC_DEFAULT", True, filepath=uitest.DEMO_CT, preset="ct_muscle") == {"FINISHED"}
    added = {o.name for o in bpy.data.objects} - before
    assert len(added) == 1 and bpy.data.objects[added.pop()].sinew_ct.is_ct
    yield 0.5
    yield from uitest.key(window, region, "Z", ctrl=True)
    yield 0.5
    assert {o.name for o in bpy.data.objects} == before
    yield from uitest.key(window, region, "Z", ctrl=True, shift=True)
    yield 0.5
    cts = [o for o in bpy.data.objects if o.name not in before]
    assert len(cts) == 1 and cts[0].sinew_ct.is_ct and cts[0].type == "VOLUME"


uitest.run(globals())
