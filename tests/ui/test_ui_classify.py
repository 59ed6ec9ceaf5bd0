"""The real UI of the Classify panel: import the demo CT, click muscle, bone, fat, air and
skin through the modal "Mark points" operator (simulated mouse and keys), classify, and
check the label volume at the clicked points; Backspace and Ctrl+Z on marks.

The view is the front view of the leg (looking along +y, posterior). Each tissue is
clicked under a transfer function that makes it the first thing its ray sees: ct_bone for
the tibia's front, ct_muscle for the anterior compartment, a fat-only ramp for the fat
under the skin, an air-only ramp beside the leg, ct_skin for the skin.
"""
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bpy  # noqa: E402
import numpy as np  # noqa: E402
import uitest  # noqa: E402
from bpy_extras import view3d_utils  # noqa: E402
from mathutils import Euler, Vector  # noqa: E402

import sinew  # noqa: E402
from sinew.blender import materials  # noqa: E402
from sinew.blender.ct_object import mm_to_world  # noqa: E402

sinew.register()

# Points of the demo CT in voxel indices (i, j, k) = (x, y, z), 1 mm voxels; the tibia's
# front is at j ~ 62 at k = 250 (its cortex thickest medially, i ~ 46), the anterior compartment's muscle behind 18 mm of fat.
MUSCLE = [(96, 92, 250), (90, 90, 200)]
BONE = [(46, 63, 250), (56, 70, 200)]
FAT = [(96, 66, 250)]
AIR = [(10, 60, 250), (130, 60, 300)]
SKIN = [(96, 58, 250)]
# Fat (about -100 HU) shown, everything else clear; air (-1000 HU) faint blue, tissue clear.
FAT_TF = {"window": [-1024.0, 1500.0], "interpolation": "LINEAR",
          "stops": [[0.0, 0, 0, 0, 0], [0.30, 1, 0.9, 0.4, 0], [0.35, 1, 0.9, 0.4, 0.3],
                    [0.39, 1, 0.9, 0.4, 0.3], [0.41, 1, 0.9, 0.4, 0]]}
AIR_TF = {"window": [-1024.0, 1500.0], "interpolation": "LINEAR",
          "stops": [[0.0, 0.2, 0.4, 1, 0.05], [0.05, 0.2, 0.4, 1, 0.05], [0.1, 0, 0, 0, 0]]}
KEYS = ["ONE", "TWO", "THREE", "FOUR", "FIVE", "SIX", "SEVEN", "EIGHT", "NINE"]

state = {}


def ct_object():
    # Looked up by name each time: an undo step re-reads every ID that changed, and Python
    # references to those dangle.
    return bpy.data.objects[state["ct_name"]]


def index_to_blender(ct, ijk):
    mm = np.asarray(state["volume"].index_to_world) @ np.array([*ijk, 1.0])
    return mm_to_world(ct) @ Vector(mm[:3])


def pixel_of(ijk):
    """Region pixel (x from the left, y from the bottom) where the 3D view shows voxel ijk."""
    window, area, region = uitest.view3d()
    co = view3d_utils.location_3d_to_region_2d(region, area.spaces.active.region_3d,
                                               index_to_blender(ct_object(), ijk))
    assert co is not None and 0 <= co.x < region.width and 0 <= co.y < region.height, (ijk, co)
    return int(round(co.x)), int(round(co.y))


def click(ijk):
    window, area, region = uitest.view3d()
    x, y = pixel_of(ijk)
    wx, wy = region.x + x, region.y + y
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=wx, y=wy)
    yield 0.1
    window.event_simulate(type="LEFTMOUSE", value="PRESS", x=wx, y=wy)
    window.event_simulate(type="LEFTMOUSE", value="RELEASE", x=wx, y=wy)
    yield 0.3


def press(key_type, ctrl=False):
    window, area, region = uitest.view3d()
    yield from uitest.key(window, region, key_type, ctrl=ctrl)


def start_marking(from_sidebar=False):
    """Invokes Mark points over the viewport, or as the panel's button in the sidebar does
    (the region in the context is then the sidebar, not the viewport)."""
    window, area, region = uitest.view3d()
    if from_sidebar:
        region = next(r for r in area.regions if r.type == "UI")
    with bpy.context.temp_override(window=window, area=area, region=region):
        assert bpy.ops.sinew.mark_points("INVOKE_DEFAULT") == {"RUNNING_MODAL"}
    yield 0.3


def marking_running():
    from sinew.blender import marks

    return marks.is_marking()


def region_index(name):
    return next(i for i, r in enumerate(bpy.context.scene.sinew.regions) if r.name == name)


def mark_region(name, points, tf=None, preset=None):
    """Sets the transfer function, then marks `points` for region `name` in one modal run
    (the region picked with its number key) and ends it with Esc."""
    ct = ct_object()
    if preset:
        ct.sinew_ct.preset = preset
    elif tf:
        materials.set_transfer_function(ct.active_material, tf)
    yield from start_marking()
    yield from press(KEYS[region_index(name)])
    assert bpy.context.scene.sinew.active_region_index == region_index(name)
    for p in points:
        n = len(bpy.context.scene.sinew.marks)
        yield from click(p)
        assert len(bpy.context.scene.sinew.marks) == n + 1, f"the click at {p} added no {name} mark"
        assert bpy.context.scene.sinew.marks[-1].region_id == bpy.context.scene.sinew.regions[name].region_id
    yield from press("ESC")
    assert not marking_running()


def label_reader(labels, region_ids):
    """label_at(ijk): the region id the label object holds at CT voxel ijk, read back from its
    VDB file (one id grid 'label', or one 0/1 grid 'region_<id>' per region)."""
    path = bpy.path.abspath(labels.data.filepath)
    names = {g.name for g in labels.data.grids}
    if "label" in names:
        grids = [(None, sinew.read_vdb(path, "label"))]
    else:
        grids = []
        for i in region_ids:
            try:
                grids.append((i, sinew.read_vdb(path, f"region_{i}")))
            except sinew.FileError:  # a region no voxel joined has an empty grid
                pass
    assert grids, names
    ct = ct_object()

    def label_at(ijk):
        # Blender world -> CT world (mm) through the label object -> the grid's index.
        mm = labels.matrix_world.inverted() @ index_to_blender(ct, ijk)
        found = []
        for region_id, g in grids:
            i, j, k = np.rint(np.linalg.inv(np.asarray(g.index_to_world)) @ np.array([*mm, 1.0]))[:3].astype(int)
            inside = all(0 <= a < n for a, n in zip((k, j, i), g.values.shape))
            v = int(round(float(g.values[k, j, i]))) if inside else 0
            if region_id is None:
                return v
            if v:
                found.append(region_id)
        return found[0] if len(found) == 1 else (found or 0)

    return label_at


def setup():
    """The demo scene once: the demo CT in rendered shading, seen from the front."""
    if state:
        return
    window, area, region = uitest.view3d()
    with bpy.context.temp_override(window=window, area=area, region=region):
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        assert bpy.ops.sinew.import_ct(filepath=uitest.DEMO_CT, preset="ct_muscle") == {"FINISHED"}
        ct = bpy.context.active_object
        scene = bpy.context.scene
        scene.render.engine = "CYCLES"
        scene.cycles.preview_samples = 2
        scene.cycles.use_preview_denoising = False
        space = area.spaces.active
        space.shading.type = "RENDERED"
        space.show_region_ui = True
        bpy.ops.view3d.view_axis(type="FRONT")
        bpy.ops.view3d.view_selected()
    state["ct_name"] = ct.name
    state["volume"] = sinew.read_volume(uitest.DEMO_CT)
    hu = state["volume"].values  # (z, y, x)
    for ijk, lo, hi in [(p, 0, 120) for p in MUSCLE] + [(p, 600, 3000) for p in BONE] + \
                       [(p, -150, -50) for p in FAT] + [(p, -1100, -800) for p in AIR]:
        assert lo <= hu[ijk[2], ijk[1], ijk[0]] <= hi, (ijk, hu[ijk[2], ijk[1], ijk[0]])


def test_click_tissues_classify_and_check_labels():
    setup()
    yield 1.5  # the smooth view to the framed leg
    yield from uitest.open_sidebar_tab(uitest.view3d()[1], "Sinew")
    scene = bpy.context.scene
    scene.sinew.marks.clear()
    yield from mark_region("muscle", MUSCLE, preset="ct_muscle")
    yield from mark_region("bone", BONE, preset="ct_bone")
    yield from mark_region("fat", FAT, tf=FAT_TF)
    yield from mark_region("air", AIR, tf=AIR_TF)
    yield from mark_region("skin", SKIN, preset="ct_skin")
    marks = scene.sinew.marks
    assert len(marks) == len(MUSCLE) + len(BONE) + len(FAT) + len(AIR) + len(SKIN)
    # Each mark carries its brush of rays and the transfer function it was made under.
    radius = scene.sinew.brush_radius_px
    n_rays = sum(1 for dy in range(-3, 4) for dx in range(-3, 4) if dx * dx + dy * dy <= radius * radius)
    assert all(len(json.loads(m.rays_json)) == n_rays for m in marks)
    assert json.loads(marks[len(MUSCLE)].transfer_function_json)["stops"][1][4] == 0  # ct_bone's clear stop
    # A bone mark is drawn on the tibia's front surface (its first visible voxel).
    ct = ct_object()
    anchor_mm = mm_to_world(ct).inverted() @ marks[len(MUSCLE)].anchor
    i, j, k = BONE[0]
    assert 198 + 55 <= anchor_mm.y <= 198 + j and abs(anchor_mm.x - (121 + i)) < 1.5 \
        and abs(anchor_mm.z - (150 + k)) < 1.5, (tuple(anchor_mm), BONE[0])

    ct.sinew_ct.preset = "ct_skin_muscle_bone"
    scene.sinew.fill_unseeded = True
    window, area, region = uitest.view3d()
    with bpy.context.temp_override(window=window, area=area, region=region):
        assert bpy.ops.sinew.classify() == {"FINISHED"}
    report = json.loads(scene.sinew.last_report)
    print("ui classify report:", {k: v["voxels"] for k, v in report["regions"].items()},
          report["timings_s"])
    labels = next(o for o in scene.objects if o.get("sinew_labels"))
    ids = {r.name: r.region_id for r in scene.sinew.regions}
    label_at = label_reader(labels, ids.values())

    for name, points in (("muscle", MUSCLE), ("bone", BONE), ("fat", FAT), ("air", AIR)):
        for p in points:
            assert label_at(p) == ids[name], f"{name} point {p} labelled {label_at(p)}"
    assert report["regions"]["muscle"]["voxels"] > 100000 and report["regions"]["bone"]["voxels"] > 20000
    yield 10.0  # Cycles draws the CT with the labels
    path = uitest.screenshot("ui_classify.png")
    assert os.path.getsize(path) > 10000


def _screen_colour(name, point):
    """The colour of the window screenshot `name` where the 3D view shows Blender point."""
    window, area, region = uitest.view3d()
    area.tag_redraw()
    co = view3d_utils.location_3d_to_region_2d(region, area.spaces.active.region_3d, point)
    path = uitest.screenshot(name)
    img = bpy.data.images.load(path)
    try:
        w, h = img.size
        assert (w, h) == (window.width, window.height), ((w, h), (window.width, window.height))
        px = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4)  # rows from the bottom
        x, y = region.x + int(round(co.x)), region.y + int(round(co.y))
        return px[y - 1:y + 2, x - 1:x + 2, :3].reshape(-1, 3).mean(axis=0)
    finally:
        bpy.data.images.remove(img)


def test_marks_are_drawn_while_marking_or_when_shown():
    """Air marks are blue squares at their anchors: drawn with "Show marks" on, hidden with
    it off, drawn again while Mark points runs."""
    setup()
    s = bpy.context.scene.sinew
    air = next(m for m in s.marks if m.region_id == s.regions["air"].region_id)
    point = Vector(air.anchor)

    def blue(c):
        return c[2] > 0.6 and c[2] > c[0] + 0.3

    s.show_marks = True
    yield 1.0
    c = _screen_colour("ui_marks_shown.png", point)
    assert blue(c), c
    s.show_marks = False
    yield 1.0
    c = _screen_colour("ui_marks_hidden.png", point)
    assert not blue(c), c
    yield from start_marking()
    yield 1.0
    c = _screen_colour("ui_marking.png", point)  # the status bar says what the keys do
    assert blue(c), c
    yield from press("ESC")
    s.show_marks = True


def test_backspace_removes_the_last_mark():
    setup()
    marks = bpy.context.scene.sinew.marks
    ct_object().sinew_ct.preset = "ct_muscle"
    yield from start_marking()
    yield from press(KEYS[region_index("muscle")])
    n = len(marks)
    yield from click(MUSCLE[0])
    yield from click(MUSCLE[1])
    assert len(marks) == n + 2
    yield from press("BACK_SPACE")
    assert len(marks) == n + 1
    assert marking_running()  # Backspace does not end the operator
    yield from press("ESC")
    assert not marking_running() and len(marks) == n + 1


def test_a_click_beside_the_ct_is_refused_where_the_user_looks():
    """A click outside the CT's box adds no mark and says so in the view's header (the status
    bar holds the marking help); marking goes on."""
    setup()
    marks = bpy.context.scene.sinew.marks
    n = len(marks)
    window, area, region = uitest.view3d()
    header = next(r for r in area.regions if r.type == "HEADER")
    rows = slice(header.y + 2, header.y + header.height - 2)
    cols = slice(header.x + header.width // 3, header.x + header.width)
    yield from start_marking()
    before = uitest.pixels(uitest.screenshot("ui_marking_started.png"))[rows, cols]
    yield from click((-25, 85, 175))  # 25 voxels left of the CT's box: the ray misses it
    assert len(marks) == n and marking_running()
    after = uitest.pixels(uitest.screenshot("ui_marking_refused.png"))[rows, cols]
    assert (np.abs(after - before).max(axis=-1) > 0.1).mean() > 0.02
    yield from press("ESC")


def test_marking_started_from_the_sidebar_button():
    """The usual way in: the panel's button, whose context region is the sidebar. Clicks
    in the viewport mark; clicks over the sidebar are the sidebar's."""
    setup()
    ct_object().sinew_ct.preset = "ct_muscle"
    marks = bpy.context.scene.sinew.marks
    n = len(marks)
    yield from start_marking(from_sidebar=True)
    yield from press(KEYS[region_index("muscle")])
    yield from click(MUSCLE[0])
    assert len(marks) == n + 1, "a click in the viewport added no mark"
    window, area, region = uitest.view3d()
    ui = next(r for r in area.regions if r.type == "UI")
    # On the sidebar's own tab "Sinew" (the active one: clicking it changes nothing).
    scale = bpy.context.preferences.system.ui_scale
    x, y = ui.x + ui.width - int(10 * scale), ui.y + ui.height - int((24 + 46 * 3) * scale)
    display = bpy.context.scene.sinew.display
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    yield 0.1
    window.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    window.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    yield 0.3
    assert len(marks) == n + 1, "a click over the sidebar added a mark"
    assert bpy.context.scene.sinew.display == display
    assert marking_running()
    yield from press("ESC")
    assert not marking_running()


def test_ctrl_z_undoes_a_mark():
    setup()
    ct_object().sinew_ct.preset = "ct_muscle"
    yield 0.5
    n = len(bpy.context.scene.sinew.marks)
    # After the operator ended: Ctrl+Z takes back the last click.
    yield from start_marking()
    yield from press(KEYS[region_index("muscle")])
    yield from click(MUSCLE[0])
    yield from click(MUSCLE[1])
    yield from press("ESC")
    assert len(bpy.context.scene.sinew.marks) == n + 2
    yield from press("Z", ctrl=True)
    yield 0.5
    assert len(bpy.context.scene.sinew.marks) == n + 1, len(bpy.context.scene.sinew.marks)
    yield from press("Z", ctrl=True)
    yield 0.5
    assert len(bpy.context.scene.sinew.marks) == n
    # While marking: Ctrl+Z takes back a click and the operator goes on marking.
    yield from start_marking()
    yield from click(MUSCLE[0])
    yield from click(MUSCLE[1])
    assert len(bpy.context.scene.sinew.marks) == n + 2
    yield from press("Z", ctrl=True)
    yield 0.5
    assert len(bpy.context.scene.sinew.marks) == n + 1, len(bpy.context.scene.sinew.marks)
    assert marking_running()
    yield from click(MUSCLE[1])
    assert len(bpy.context.scene.sinew.marks) == n + 2
    yield from press("ESC")
    assert not marking_running()



def _ray_miss_mm(mark, ijk):
    """Distance (mm) from voxel ijk to the central ray of a mark."""
    o, d = np.split(np.array(json.loads(mark.rays_json)[0]), 2)
    p = (np.asarray(state["volume"].index_to_world) @ np.array([*ijk, 1.0]))[:3]
    return float(np.linalg.norm(np.cross(p - o, d / np.linalg.norm(d))))


def test_marks_in_a_perspective_view_and_the_camera_view():
    """A click's rays go through what is under the mouse in a perspective view and in the
    camera view too (the ray origins are then the eye, not a plane in front)."""
    setup()
    ct = ct_object()
    ct.sinew_ct.preset = "ct_muscle"
    scene = bpy.context.scene
    window, area, region = uitest.view3d()
    rv3d = area.spaces.active.region_3d
    cam = bpy.data.objects.new("front camera", bpy.data.cameras.new("front camera"))
    scene.collection.objects.link(cam)
    centre = index_to_blender(ct, (68, 85, 175))
    cam.location = centre + Vector((0.05, -0.9, 0.1))
    cam.rotation_euler = (centre - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    bpy.context.view_layer.update()
    for perspective in ("PERSP", "CAMERA"):
        rv3d.view_perspective = perspective
        if perspective == "PERSP":  # 15 degrees off the front view, from the right
            rv3d.view_rotation = Euler((math.radians(90), 0, math.radians(15))).to_quaternion()
        yield 1.0
        yield from start_marking()
        yield from press(KEYS[region_index("muscle")])
        n = len(scene.sinew.marks)
        yield from click(MUSCLE[0])
        assert len(scene.sinew.marks) == n + 1, perspective
        # Within a pixel of the point (at most about 1 mm at this zoom).
        assert _ray_miss_mm(scene.sinew.marks[-1], MUSCLE[0]) < 1.5, perspective
        uitest.screenshot(f"ui_marking_{perspective.lower()}.png")
        yield from press("BACK_SPACE")
        yield from press("ESC")
    rv3d.view_perspective = "ORTHO"
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.view3d.view_axis(type="FRONT")
    yield 0.5


uitest.run(globals())
