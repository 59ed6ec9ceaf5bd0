"""The user guide's path on the demo leg in the real UI: load the demo session, classify,
build its five calf muscles from their planes (the two gastrocnemius heads, the soleus, the
tibialis anterior, the fibularis longus), then a muscle of one's own (a plane picked in the
calf, two strokes, a build that needs fat allowed or a shrink). Its screenshots
are the ones docs/walkthrough.md shows (copied from build/screenshots/walk_*.png)."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bpy  # noqa: E402
import numpy as np  # noqa: E402
import uitest  # noqa: E402
from bpy_extras import view3d_utils  # noqa: E402
from mathutils import Vector  # noqa: E402

import sinew  # noqa: E402
from sinew.blender import label_object, plane_overlay  # noqa: E402
from sinew.blender.ct_object import mm_to_world  # noqa: E402

sinew.register()
errors = []
sys.excepthook = lambda kind, value, tb: errors.append(f"{kind.__name__}: {value}")
SESSION = os.path.join(uitest.ROOT, "data", "demo", "leg_session.json")


def _shot(name, window, area, region):
    with bpy.context.temp_override(window=window, area=area, region=region):
        return uitest.screenshot(name)


def test_the_demo_path_from_the_user_guide():
    window, area, region = uitest.view3d()
    area.spaces.active.show_region_ui = True
    yield from uitest.open_sidebar_tab(area, "Sinew")
    with bpy.context.temp_override(window=window, area=area, region=region):
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        assert bpy.ops.sinew.load_session(filepath=SESSION, replace_muscles=True) == {"FINISHED"}
        assert bpy.ops.sinew.classify() == {"FINISHED"}
    yield 1.0
    scene = bpy.context.scene
    planes = sorted((o for o in scene.objects if o.sinew_muscle.is_slicing_plane), key=lambda o: o.name)
    assert sorted(p.sinew_muscle.muscle_name for p in planes) == [
        "fibularis_longus", "gastrocnemius_lateral", "gastrocnemius_medial", "soleus", "tibialis_anterior"]
    _shot("walk_1_classified.png", window, area, region)

    # The demo's muscles pass the check in the UI as headless (muscle and fat allowed).
    ct = next(o for o in scene.objects if o.type == "VOLUME" and o.sinew_ct.is_ct)
    for plane in planes:
        with bpy.context.temp_override(window=window, area=area, region=region):
            bpy.context.view_layer.objects.active = plane
            assert bpy.ops.sinew.update_slice() == {"FINISHED"}
            assert bpy.ops.sinew.align_view_to_plane() == {"FINISHED"}
            assert bpy.ops.sinew.build_muscle() == {"FINISHED"}, plane.name
        assert plane.sinew_muscle.volume_object is not None
        # Aligned with the knee up, although the demo's planes run from the knee down.
        rv3d = area.spaces.active.region_3d
        proximal, distal = (view3d_utils.location_3d_to_region_2d(region, rv3d, p)
                            for p in plane_overlay.plane_ends(plane, ct))
        assert proximal.y > distal.y
        yield 1.0
    _shot("walk_2_gastrocnemius.png", window, area, region)

    # A muscle of one's own in the calf: a muscle voxel 25 mm behind the tibia's middle.
    labels = label_object.label_volume(scene, ct)
    ids = {r.name: r.region_id for r in scene.sinew.regions}
    k = labels.dims[2] // 2
    sl = labels.values[k]
    bone = np.argwhere(sl == ids["bone"])
    target = bone.mean(axis=0) + np.array([25.0, 0.0])  # index (y, x): +y is posterior
    muscle = np.argwhere(sl == ids["muscle"])
    j, i = muscle[np.argmin(np.linalg.norm(muscle - target, axis=1))]
    A = np.asarray(labels.index_to_world)
    point_mm = (A @ [i, j, k, 1.0])[:3]
    with bpy.context.temp_override(window=window, area=area, region=region):
        assert bpy.ops.sinew.add_slicing_plane(point=mm_to_world(ct) @ Vector(point_mm), width=40.0) == {"FINISHED"}
        plane = bpy.context.active_object
        plane.sinew_muscle.muscle_name = "soleus_own"
        assert bpy.ops.sinew.align_view_to_plane() == {"FINISHED"}
    yield 1.0
    xs = [v.co.x for v in plane.data.vertices]
    gp = scene.grease_pencil or bpy.data.grease_pencils.new("Annotations")
    scene.grease_pencil = gp
    frame = gp.layers.new("Note").frames.new(scene.frame_current)
    for t in (-5.0, 5.0):  # two sides 10 mm apart, the plane's middle 80 % along the muscle
        stroke = frame.strokes.new()
        stroke.points.add(40)
        for p, s in zip(stroke.points, np.linspace(0.4 * min(xs), 0.4 * max(xs), 40)):
            p.co = plane.matrix_world @ Vector((s, t, 0.0))
    _shot("walk_3_own_strokes.png", window, area, region)
    with bpy.context.temp_override(window=window, area=area, region=region):
        assert bpy.ops.sinew.contours_from_strokes() == {"FINISHED"}
        try:
            built = bpy.ops.sinew.build_muscle() == {"FINISHED"}
        except RuntimeError as e:  # refused: the panel's fixes, as the guide says
            assert "Shrink to fit" in str(e), e
            built = False
    yield 1.0
    if not built:
        _shot("walk_4_own_refused.png", window, area, region)
        with bpy.context.temp_override(window=window, area=area, region=region):
            assert bpy.ops.sinew.toggle_allowed_region(region="fat") == {"FINISHED"}
            try:
                built = bpy.ops.sinew.build_muscle() == {"FINISHED"}
            except RuntimeError:
                assert bpy.ops.sinew.build_muscle(on_collision="SHRINK") == {"FINISHED"}
        yield 1.0
    assert plane.sinew_muscle.volume_object is not None
    _shot("walk_5_own_built.png", window, area, region)
    assert not errors, errors


uitest.run(globals())
