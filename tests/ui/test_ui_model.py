"""The real UI: the Model panel on a labeled phantom, through a slicing plane, contours and a
built muscle; the sidebar must draw at every step without a Python error."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bpy  # noqa: E402
import numpy as np  # noqa: E402
import uitest  # noqa: E402
from mathutils import Vector  # noqa: E402

import sinew  # noqa: E402
from sinew.blender import label_object  # noqa: E402
from sinew.blender.ct_object import mm_to_world  # noqa: E402

sinew.register()
errors = []
# Blender prints an exception raised in a panel's draw() through sys.excepthook: record it.
sys.excepthook = lambda kind, value, tb: errors.append(f"{kind.__name__}: {value}")


def _labeled_phantom():
    return uitest.labeled_phantom(lambda path: bpy.ops.sinew.import_ct(filepath=path, preset="ct_muscle"))


def _plane_with_contours(window, area, region, ts):
    """A new phantom scene, a slicing plane through its muscle ring and contours fitted to two
    strokes along it at plane coordinates t = ts (mm); returns the plane."""
    scene = bpy.context.scene
    with bpy.context.temp_override(window=window, area=area, region=region):
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        ct = _labeled_phantom()
        scene.cursor.location = mm_to_world(ct) @ Vector((127.0, 215.0, 330.0))
        assert bpy.ops.sinew.add_slicing_plane() == {"FINISHED"}
        plane = bpy.context.active_object
        bpy.ops.view3d.view_selected()
    gp = scene.grease_pencil = bpy.data.grease_pencils.new("Annotations")
    frame = gp.layers.new("Note").frames.new(scene.frame_current)
    for t in ts:
        stroke = frame.strokes.new()
        stroke.points.add(30)
        for p, s in zip(stroke.points, np.linspace(-20, 20, 30)):
            p.co = plane.matrix_world @ Vector((s, t, 0.0))
    plane.sinew_muscle.fiber_count, plane.sinew_muscle.stations = 60, 32
    with bpy.context.temp_override(window=window, area=area, region=region):
        assert bpy.ops.sinew.contours_from_strokes() == {"FINISHED"}
    return plane


def test_model_panel_through_a_built_muscle():
    window, area, region = uitest.view3d()
    area.spaces.active.show_region_ui = True
    yield from uitest.open_sidebar_tab(area, "Sinew")
    yield 0.5
    plane = _plane_with_contours(window, area, region, (5.5, 8.5))
    yield 0.5
    with bpy.context.temp_override(window=window, area=area, region=region):
        assert bpy.ops.sinew.build_muscle() == {"FINISHED"}
    yield 1.0
    path = uitest.screenshot("ui_model.png")
    assert os.path.getsize(path) > 10000
    assert plane.sinew_muscle.volume_object is not None
    assert not errors, errors


def test_ctrl_z_takes_a_build_back_with_its_muscle_volume():
    """Undo after an edit and a build: the contour and the muscle volume are the earlier ones
    (every build writes its own VDB, so the earlier file is still there)."""
    window, area, region = uitest.view3d()
    plane = next(o for o in bpy.data.objects if o.sinew_muscle.is_slicing_plane)
    s = plane.sinew_muscle
    first = s.volume_object.data.filepath
    point = tuple(s.contour_a.data.splines[0].points[2].co)
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.context.view_layer.objects.active = plane
        bpy.ops.ed.undo_push(message="the first build")  # the first test's calls pushed none
        s.contour_a.data.splines[0].points[2].co = (point[0], point[1] - 1.0, 0.0, 1.0)
        assert bpy.ops.sinew.build_muscle("EXEC_DEFAULT", True) == {"FINISHED"}
    second = s.volume_object.data.filepath
    assert second != first and os.path.exists(bpy.path.abspath(first))
    yield 0.5
    yield from uitest.key(window, region, "Z", ctrl=True)
    yield 0.5
    s = next(o for o in bpy.data.objects if o.sinew_muscle.is_slicing_plane).sinew_muscle  # undo remade the data
    assert tuple(s.contour_a.data.splines[0].points[2].co) == tuple(point)
    assert s.volume_object.data.filepath == first
    assert s.volume_object.data.grids.load() and not errors, errors



def _drag_annotation(window, region, points):
    """A stroke of the Annotate tool as a user draws it: the left button dragged."""
    x0, y0 = points[0]
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=region.x + x0, y=region.y + y0)
    yield 0.1
    window.event_simulate(type="LEFTMOUSE", value="PRESS", x=region.x + x0, y=region.y + y0)
    for x, y in points[1:]:
        window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=region.x + x, y=region.y + y)
        yield 0.02
    window.event_simulate(type="LEFTMOUSE", value="RELEASE", x=region.x + x, y=region.y + y)
    yield 0.3


def test_contours_from_strokes_drawn_with_the_annotate_tool():
    """The whole gesture: look at the plane head-on, draw two annotation strokes along the
    muscle with the mouse, and the contours lie where they were drawn (plane coordinates)."""
    from bpy_extras import view3d_utils

    window, area, region = uitest.view3d()
    scene = bpy.context.scene
    plane = next(o for o in bpy.data.objects if o.sinew_muscle.is_slicing_plane)
    rv3d = area.spaces.active.region_3d
    with bpy.context.temp_override(window=window, area=area, region=region):
        for o in bpy.context.selected_objects:
            o.select_set(False)
        plane.select_set(True)
        bpy.context.view_layer.objects.active = plane
        rv3d.view_perspective = "ORTHO"
        rv3d.view_rotation = plane.matrix_world.to_quaternion()  # looking along -normal
        bpy.ops.view3d.view_selected()
        if scene.grease_pencil is not None:
            scene.grease_pencil.clear()
        bpy.ops.wm.tool_set_by_id(name="builtin.annotate")  # the toolbar's Annotate
    yield 0.5
    for t in (5.0, 8.0):
        pts = []
        for s in np.linspace(-18, 18, 25):
            co = view3d_utils.location_3d_to_region_2d(region, rv3d, plane.matrix_world @ Vector((s, t, 0.0)))
            pts.append((int(round(co.x)), int(round(co.y))))
        yield from _drag_annotation(window, region, pts)
    strokes = [st for layer in scene.grease_pencil.layers for f in layer.frames for st in f.strokes]
    assert len(strokes) == 2, len(strokes)
    with bpy.context.temp_override(window=window, area=area, region=region):
        assert bpy.ops.sinew.contours_from_strokes() == {"FINISHED"}
    s = plane.sinew_muscle
    for c, t in ((s.contour_a, 5.0), (s.contour_b, 8.0)):
        ts = [p.co[1] for p in c.data.splines[0].points]
        ss = [p.co[0] for p in c.data.splines[0].points]
        assert abs(np.mean(ts) - t) < 0.6 and max(ss) - min(ss) > 30, (t, ts, ss)
    yield 0.3
    uitest.screenshot("ui_model_strokes.png")
    assert not errors, errors



def test_dragging_a_control_point_into_the_bone_is_refused_as_it_happens():
    """Edit contours: the control points are drawn; a control point dragged towards the bone
    stops where the muscle still fits its region, drawn as refused with the view's header
    saying why; one dragged within the ring follows the mouse; Esc ends."""
    from sinew.blender import contour_overlay

    from bpy_extras import view3d_utils

    window, area, region = uitest.view3d()
    plane = next(o for o in bpy.data.objects if o.sinew_muscle.is_slicing_plane)
    rv3d = area.spaces.active.region_3d
    a = plane.sinew_muscle.contour_a  # drawn at t = 5 mm (the bone ends at 4, the ring at 10)
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.wm.tool_set_by_id(name="builtin.select_box")
        assert bpy.ops.sinew.edit_contour("INVOKE_DEFAULT") == {"RUNNING_MODAL"}
    yield 0.3

    def screen(st):
        co = view3d_utils.location_3d_to_region_2d(region, rv3d, a.matrix_world @ Vector((st[0], st[1], 0.0)))
        return region.x + int(round(co.x)), region.y + int(round(co.y))

    def drag(start_st, end_st):
        x, y = screen(start_st)
        window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
        window.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
        for f in np.linspace(0, 1, 12)[1:]:
            x, y = screen(np.array(start_st) + f * (np.array(end_st) - np.array(start_st)))
            window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
            yield 0.05
        window.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
        yield 0.2

    def colour_at(shot, st):
        x, y = screen(st)
        return shot[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3).mean(axis=0)

    def like(rgb, colour):
        return np.abs(rgb - np.array(colour[:3])).max() < 0.25

    point = a.data.splines[0].points[2]
    s0, t0 = point.co[0], point.co[1]
    shot = uitest.pixels(uitest.screenshot("ui_edit_points.png"))
    for p in a.data.splines[0].points:  # every control point drawn, in the overlay's colour
        assert like(colour_at(shot, p.co), contour_overlay.POINT), (tuple(p.co), colour_at(shot, p.co))
    header = next(r for r in area.regions if r.type == "HEADER")
    rows = slice(header.y + 2, header.y + header.height - 2)
    cols = slice(header.x + header.width // 3, header.x + header.width)
    yield from drag((s0, t0), (s0, -3.0))  # through the bone
    shot = uitest.pixels(uitest.screenshot("ui_edit_refused.png"))
    assert like(colour_at(shot, point.co), contour_overlay.REFUSED), colour_at(shot, point.co)
    assert (np.abs(shot[rows, cols] - uitest.pixels(uitest.SCREENSHOTS + "/ui_edit_points.png")[rows, cols])
            .max(axis=-1) > 0.1).mean() > 0.02  # the reason in the header
    # It stopped where the contour (the B-spline the point pulls, not the point itself) still
    # keeps the muscle in its region: short of the mouse, and a check of it there passes.
    assert -2.5 < point.co[1] < t0, tuple(point.co)
    from sinew import io, modeling
    from sinew.blender.scene_queries import region_ids
    from sinew.blender.session_io import muscle_entry
    ct = next(o for o in bpy.data.objects if o.sinew_ct.is_ct)
    ok, why = modeling.check_edit(muscle_entry(plane, ct), 0, 2, io.cached_volume(ct.sinew_ct.source),
                                  label_object.label_volume(bpy.context.scene, ct),
                                  region_ids(bpy.context.scene))
    assert ok, why
    t1 = point.co[1]
    yield from drag((s0, t1), (s0, 6.0))  # within the ring: followed
    assert abs(point.co[1] - 6.0) < 0.3, tuple(point.co)
    yield from uitest.key(window, region, "ESC")
    assert not errors, errors


def _magenta_pixels(path):
    """Pixels of a screenshot in the collision highlight's colour."""
    image = bpy.data.images.load(path)
    px = np.array(image.pixels[:]).reshape(-1, 4)
    bpy.data.images.remove(image)
    return int(np.count_nonzero((px[:, 0] > 0.8) & (px[:, 1] < 0.35) & (px[:, 2] > 0.4) & (px[:, 2] < 0.8)))


def test_a_refused_build_is_highlighted_and_shrink_to_fit_builds_it():
    window, area, region = uitest.view3d()
    plane = _plane_with_contours(window, area, region, (2.5, 8.5))  # t = 2.5 mm: in the bone (r < 4 mm)
    with bpy.context.temp_override(window=window, area=area, region=region):
        try:
            bpy.ops.sinew.build_muscle()
            raise AssertionError("a muscle into the bone was built")
        except RuntimeError as e:
            assert "Shrink to fit" in str(e), e
    yield 1.0
    refused = uitest.screenshot("ui_model_refused.png")
    assert _magenta_pixels(refused) > 20, "the colliding stations are not highlighted"
    with bpy.context.temp_override(window=window, area=area, region=region):
        assert bpy.ops.sinew.build_muscle(on_collision="SHRINK") == {"FINISHED"}
    yield 1.0
    built = uitest.screenshot("ui_model_shrunk.png")
    assert _magenta_pixels(built) < 5, "the highlight stays after Shrink to fit built the muscle"
    assert plane.sinew_muscle.volume_object is not None
    assert not errors, errors


def test_align_view_to_plane_shows_its_proximal_and_distal_ends():
    """Align view to plane looks straight at the plane, proximal end up; the plane's ends are
    labelled (text in the overlay's colour near each end) and the contours carry arrowheads."""
    from sinew.blender import plane_overlay

    window, area, region = uitest.view3d()
    plane = next(o for o in bpy.data.objects if o.sinew_muscle.is_slicing_plane)
    ct = next(o for o in bpy.data.objects if o.type == "VOLUME" and o.sinew_ct.is_ct)
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.context.view_layer.objects.active = plane
        assert bpy.ops.sinew.align_view_to_plane() == {"FINISHED"}
    yield 1.0
    rv3d = area.spaces.active.region_3d
    normal = plane.matrix_world.col[2].xyz.normalized()
    assert (rv3d.view_rotation @ Vector((0, 0, 1)) - normal).length < 1e-4 and rv3d.view_perspective == "ORTHO"
    proximal, distal = plane_overlay.plane_ends(plane, ct)
    from bpy_extras import view3d_utils
    top = view3d_utils.location_3d_to_region_2d(region, rv3d, proximal)
    bottom = view3d_utils.location_3d_to_region_2d(region, rv3d, distal)
    assert top.y > bottom.y  # proximal up on screen
    path = uitest.screenshot("ui_model_aligned.png")
    image = bpy.data.images.load(path)
    px = np.array(image.pixels[:]).reshape(image.size[1], image.size[0], 4)
    bpy.data.images.remove(image)
    text = (px[..., 0] > 0.9) & (px[..., 1] > 0.85) & (px[..., 2] > 0.45) & (px[..., 2] < 0.75)
    for end in (top, bottom):
        x, y = int(region.x + end.x), int(region.y + end.y)  # screenshot rows count from the bottom
        assert text[y - 12:y + 12, x - 80:x + 80].sum() > 10, f"no end label near {end}"
    assert not errors, errors


uitest.run(globals())
