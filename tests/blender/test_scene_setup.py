"""What an artist's first hour needs of the scene Sinew sets up (issue 12): the CT's origin at
its centre with every world-space consumer still on the CT, renders and previews that work on
this Blender, the fat and air presets, slicing planes that never render and hide on request,
picking a point in the volume, and Load session asking before it replaces planes."""
import json

import bpy
import numpy as np
import pytest
from mathutils import Vector

import sinew
from sinew.blender import ct_object, label_object, marks, render
from sinew.blender.ct_object import mm_to_world, world_to_mm
from sinew.presets import PRESETS
from sinew.transfer import transfer_function

# The phantom of conftest.small_ct: 40 x 30 x 60 voxels of 1 mm from (100, 200, 300) mm, its
# cylinders about the axis x = 120, y = 215 (bone r < 4, muscle < 10, fat < 13 mm).
CENTRE_MM = Vector((119.5, 214.5, 329.5))
AXIS_MM = Vector((120.0, 215.0, 330.0))


def test_the_ct_origin_is_its_centre_and_world_places_stay(addon, small_ct):
    assert bpy.ops.sinew.import_ct(filepath=small_ct, preset="ct_muscle") == {"FINISHED"}
    ct = bpy.context.active_object
    assert tuple(ct.matrix_world.translation) == pytest.approx(tuple(CENTRE_MM * 1e-3), abs=1e-7)
    assert tuple(ct.sinew_ct.centre) == pytest.approx(tuple(CENTRE_MM))
    # The CT's millimetres land where they did before centring (mm * 0.001), grid included.
    bpy.context.view_layer.update()
    index_to_world = ct.matrix_world @ ct.data.grids[0].matrix_object
    assert tuple(index_to_world @ Vector((0, 0, 0))) == pytest.approx((0.100, 0.200, 0.300), abs=1e-6)
    assert tuple(mm_to_world(ct) @ Vector((100, 200, 300))) == pytest.approx((0.100, 0.200, 0.300), abs=1e-6)
    # Turned about its origin, the CT turns about its centre; its mm follow it.
    ct.rotation_euler.z = np.pi / 2
    bpy.context.view_layer.update()
    assert tuple(mm_to_world(ct) @ CENTRE_MM) == pytest.approx(tuple(CENTRE_MM * 1e-3), abs=1e-7)
    assert tuple(world_to_mm(ct) @ (ct.matrix_world @ ct.data.grids[0].matrix_object @ Vector((3, 4, 5)))) == \
        pytest.approx((103, 204, 305), abs=1e-4)


def test_objects_placed_like_the_ct_and_marks_follow_a_moved_ct(addon, small_ct):
    """Labels, slicing planes and the marks' rays use the CT's mm -> world map, so a CT moved
    and turned after import keeps its labels on it, and a plane added at a point of the CT
    lies through that point."""
    bpy.ops.sinew.import_ct(filepath=small_ct, preset="ct_muscle")
    scene = bpy.context.scene
    ct = bpy.context.active_object
    ct.location += Vector((0.05, -0.02, 0.01))
    ct.rotation_euler = (0.3, 0.0, 0.7)
    bpy.context.view_layer.update()
    labels = _exact_labels(ct)
    lab = label_object.show_labels(bpy.context, ct, labels, "[]")
    p = Vector((107.0, 215.0, 330.0))  # in the muscle ring
    assert tuple(lab.matrix_world @ p) == pytest.approx(tuple(mm_to_world(ct) @ p), abs=1e-7)
    assert bpy.ops.sinew.add_slicing_plane(point=mm_to_world(ct) @ p) == {"FINISHED"}
    plane = bpy.context.active_object
    to_mm = world_to_mm(ct) @ plane.matrix_world
    assert (to_mm.translation - AXIS_MM).xy.length < 1.0  # through the ring's axis, in mm
    # A ray cast from the moved view hits the muscle where the CT now stands.
    origin = mm_to_world(ct) @ Vector((127.0, 150.0, 330.0))  # misses the bone
    direction = mm_to_world(ct).to_3x3() @ Vector((0.0, 1.0, 0.0))
    assert bpy.ops.sinew.pick_in_volume(origin=origin, direction=direction) == {"FINISHED"}
    hit = world_to_mm(ct) @ scene.cursor.location
    assert 4.0 <= np.hypot(hit.x - AXIS_MM.x, hit.y - AXIS_MM.y) <= 10.5 and abs(hit.z - 330.0) < 1.0
    assert hit.y < AXIS_MM.y  # the near side


def _exact_labels(ct):
    ids = {r.name: r.region_id for r in bpy.context.scene.sinew.regions}
    z, y, x = np.mgrid[0:60, 0:30, 0:40]
    r = np.hypot(x - 20, y - 15)
    lab = np.select([r < 4, r < 10, r < 13], [ids["bone"], ids["muscle"], ids["fat"]], ids["air"])
    A = np.eye(4)
    A[:3, 3] = [100, 200, 300]
    return sinew.Volume(lab.astype(np.float32), A, "")


def test_pick_in_volume_puts_the_cursor_where_it_is_opaque_then_a_plane_follows(addon, small_ct):
    """Along a ray from the front, Pick in volume finds the muscle under the muscle preset
    (fat is nearly clear) and the bone under the bone preset; a ray that misses the CT's box
    is refused and says so; Add slicing plane then works at the picked point."""
    bpy.ops.sinew.import_ct(filepath=small_ct, preset="ct_muscle")
    scene = bpy.context.scene
    ct = bpy.context.active_object
    label_object.show_labels(bpy.context, ct, _exact_labels(ct), "[]")
    front = Vector((AXIS_MM.x + 5.0, 150.0, 330.0))

    def pick(origin_mm, direction_mm=(0.0, 1.0, 0.0)):
        return bpy.ops.sinew.pick_in_volume(origin=mm_to_world(ct) @ origin_mm,
                                           direction=mm_to_world(ct).to_3x3() @ Vector(direction_mm))

    assert pick(front) == {"FINISHED"}
    hit = world_to_mm(ct) @ scene.cursor.location
    r = np.hypot(hit.x - AXIS_MM.x, hit.y - AXIS_MM.y)
    assert 4.0 <= r <= 10.5, tuple(hit)
    assert bpy.ops.sinew.add_slicing_plane() == {"FINISHED"}
    assert bpy.context.active_object.sinew_muscle.muscle_name == "muscle"
    ct.sinew_ct.preset = "ct_bone"
    assert pick(Vector((AXIS_MM.x, 150.0, 330.0))) == {"FINISHED"}
    hit = world_to_mm(ct) @ scene.cursor.location
    assert np.hypot(hit.x - AXIS_MM.x, hit.y - AXIS_MM.y) < 4.5
    cursor = tuple(scene.cursor.location)
    with pytest.raises(RuntimeError, match="nothing picked: the click is outside the CT's box"):
        pick(Vector((AXIS_MM.x, 150.0, 100.0)))  # below the CT, parallel to it
    with pytest.raises(RuntimeError, match="nothing picked: nothing is visible"):
        pick(Vector((AXIS_MM.x + 18.0, 150.0, 330.0)))  # through air only
    assert tuple(scene.cursor.location) == cursor


def test_a_refused_mark_says_a_click_outside_the_box(addon, small_ct):
    bpy.ops.sinew.import_ct(filepath=small_ct, preset="ct_muscle")
    ct = bpy.context.active_object
    with pytest.raises(sinew.errors.SinewError, match="outside the CT's box"):
        marks.add_mark(bpy.context, ct, 1, (0, 0), rays=[[120.0, 150.0, 100.0, 0.0, 1.0, 0.0]])


def test_the_scene_renders_and_previews_on_this_blender(addon, small_ct):
    """Import sets what F12 and Material Preview need: no denoiser asked for where Cycles has
    none (a render then fails, blank), EEVEE volumetrics over the CT's depth."""
    scene = bpy.context.scene
    scene.cycles.use_denoising = scene.cycles.use_preview_denoising = True
    bpy.ops.sinew.import_ct(filepath=small_ct, preset="ct_muscle")
    available = ct_object.denoiser_available()
    assert available == bool(__import__("_cycles").with_openimagedenoise)
    assert scene.cycles.use_denoising == available and scene.cycles.use_preview_denoising == available
    assert scene.cycles.preview_samples == ct_object.PREVIEW_SAMPLES  # Blender's 1024 took 20-40 s to settle
    assert scene.cycles.volume_preview_step_rate >= ct_object.PREVIEW_VOLUME_STEP_RATE
    e = scene.eevee
    size_m = 0.060  # the phantom's longest side
    assert e.volumetric_start <= 0.01 and e.volumetric_end == pytest.approx(ct_object.VOLUMETRIC_END_SIZES * size_m)
    assert e.volumetric_tile_size == ct_object.VOLUMETRIC_TILE and e.volumetric_samples == ct_object.VOLUMETRIC_SAMPLES
    # A camera on the CT (the empty scene had none), kept when it already shows the CT.
    cam = scene.camera
    ct = bpy.context.active_object
    assert cam is not None and render.camera_coverage(scene, cam, ct) > 0.15
    bpy.ops.sinew.import_ct(filepath=small_ct, preset="ct_bone")
    assert scene.camera == cam
    # One far away (Blender's startup camera sees a leg as a speck) gives way to a framed one.
    cam.location = (40.0, -40.0, 30.0)
    bpy.ops.sinew.import_ct(filepath=small_ct, preset="ct_bone")
    assert scene.camera != cam and render.camera_coverage(scene, scene.camera, bpy.context.active_object) > 0.15


@pytest.mark.parametrize("preset, shown, hidden", [
    ("ct_fat", [-150.0, -100.0, -60.0], [-1024.0, -400.0, 50.0, 1200.0]),
    ("ct_air", [-1024.0, -950.0], [-600.0, -100.0, 50.0, 1200.0]),
])
def test_fat_and_air_presets_show_their_tissue_only(addon, small_ct, preset, shown, hidden):
    tf = transfer_function(PRESETS[preset])
    assert all(a >= 0.05 for a in tf.evaluate(np.array(shown))[:, 3])
    assert all(a == 0.0 for a in tf.evaluate(np.array(hidden))[:, 3])
    # They reach the UI: the importer's menu and the CT panel's preset.
    assert bpy.ops.sinew.import_ct(filepath=small_ct, preset=preset) == {"FINISHED"}
    ct = bpy.context.active_object
    assert ct.sinew_ct.preset == preset
    ct.sinew_ct.preset = "ct_bone"
    ct.sinew_ct.preset = preset
    from sinew.blender import materials
    got = materials.get_transfer_function(ct.active_material)["stops"]
    assert np.allclose(got, PRESETS[preset]["stops"], atol=1e-6)


def test_slicing_planes_never_render_and_hide_on_request(addon, small_ct):
    bpy.ops.sinew.import_ct(filepath=small_ct, preset="ct_muscle")
    scene = bpy.context.scene
    ct = bpy.context.active_object
    label_object.show_labels(bpy.context, ct, _exact_labels(ct), "[]")
    point = mm_to_world(ct) @ Vector((127.0, 215.0, 330.0))
    assert bpy.ops.sinew.add_slicing_plane(point=point) == {"FINISHED"}
    first = bpy.context.active_object
    assert bpy.ops.sinew.clone_muscle() == {"FINISHED"}
    clone = bpy.context.active_object
    assert first.hide_render and clone.hide_render
    scene.sinew.show_slicing_planes = False
    assert first.hide_get() and clone.hide_get() and not ct.hide_get()
    # A new plane is what the user works on next: the planes show again.
    assert bpy.ops.sinew.add_slicing_plane(point=point) == {"FINISHED"}
    third = bpy.context.active_object
    assert scene.sinew.show_slicing_planes and not any(o.hide_get() for o in (first, clone, third))
    assert third.hide_render


def test_load_session_asks_before_it_replaces_the_scenes_planes(addon, small_ct, tmp_path):
    bpy.ops.sinew.import_ct(filepath=small_ct, preset="ct_muscle")
    scene = bpy.context.scene
    ct = bpy.context.active_object
    label_object.show_labels(bpy.context, ct, _exact_labels(ct), "[]")
    assert bpy.ops.sinew.add_slicing_plane(point=mm_to_world(ct) @ Vector((127.0, 215.0, 330.0))) == {"FINISHED"}
    plane = bpy.context.active_object
    plane.sinew_muscle.muscle_name = "soleus"
    session = {"sinew_session": 1, "volume": {"path": small_ct}, "transfer_function": "ct_muscle",
               "muscles": [{"name": "other", "plane": {"origin": [120, 215, 330], "u": [0, 0, 1], "v": [0, 1, 0]},
                            "contours": [{"control_points": [[-20, 5], [-7, 5.5], [7, 5.5], [20, 5]]},
                                         {"control_points": [[-20, 8], [-7, 8.5], [7, 8.5], [20, 8]]}]}]}
    path = str(tmp_path / "s.json")
    json.dump(session, open(path, "w"))
    planes = lambda: [o.sinew_muscle.muscle_name for o in scene.objects if o.sinew_muscle.is_slicing_plane]  # noqa
    with pytest.raises(RuntimeError, match=r"would replace the scene's slicing planes \(soleus\): tick 'Replace"):
        bpy.ops.sinew.load_session(filepath=path)
    assert planes() == ["soleus"]
    assert bpy.ops.sinew.load_session(filepath=path, replace_muscles=True) == {"FINISHED"}
    assert planes() == ["other"]
    # A session without muscles never touches the planes, so it needs no asking.
    json.dump({k: v for k, v in session.items() if k != "muscles"}, open(path, "w"))
    assert bpy.ops.sinew.load_session(filepath=path) == {"FINISHED"}
    assert planes() == ["other"]



def test_pick_then_plane_refuses_a_point_outside_the_region(addon, small_ct):
    """Pick in volume with add_plane (what Add slicing plane starts when the cursor is not in
    the muscle) adds the plane at the picked point, or says why not, by the region's name."""
    bpy.ops.sinew.import_ct(filepath=small_ct, preset="ct_air")
    scene = bpy.context.scene
    ct = bpy.context.active_object
    label_object.show_labels(bpy.context, ct, _exact_labels(ct), "[]")
    origin = mm_to_world(ct) @ Vector((138.0, 150.0, 330.0))  # the air in front, far from the muscle
    direction = mm_to_world(ct).to_3x3() @ Vector((0.0, 1.0, 0.0))
    with pytest.raises(RuntimeError, match="nothing picked: no slicing plane: .* not in the 'muscle' region"):
        bpy.ops.sinew.pick_in_volume(origin=origin, direction=direction, add_plane=True)
    assert not [o for o in scene.objects if o.sinew_muscle.is_slicing_plane]
    assert bpy.ops.sinew.pick_in_volume(origin=origin, direction=direction, add_plane=True,
                                        region="air") == {"FINISHED"}
    (plane,) = [o for o in scene.objects if o.sinew_muscle.is_slicing_plane]
    assert plane.sinew_muscle.muscle_name == "air"
