"""The real UI of an artist's first hour (issue 12): an imported CT is framed and shows in
Material Preview (EEVEE) at usable speed, F12 renders it, F3 finds Sinew's operators, and
Pick in volume puts the 3D cursor in a muscle so that Add slicing plane works there."""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bpy  # noqa: E402
import numpy as np  # noqa: E402
import uitest  # noqa: E402
from bpy_extras import view3d_utils  # noqa: E402
from mathutils import Vector  # noqa: E402

import sinew  # noqa: E402
from sinew.blender import render  # noqa: E402
from sinew.blender.ct_object import mm_to_world, world_to_mm  # noqa: E402

sinew.register()
errors = []
sys.excepthook = lambda kind, value, tb: errors.append(f"{kind.__name__}: {value}")


def _projected_box(region, rv3d, obj):
    """(x0, y0, x1, y1) region pixels of the object's bounding box as the view shows it."""
    pts = [view3d_utils.location_3d_to_region_2d(region, rv3d, obj.matrix_world @ Vector(c)) for c in obj.bound_box]
    xs, ys = [p.x for p in pts], [p.y for p in pts]
    return min(xs), min(ys), max(xs), max(ys)


def test_import_frames_the_ct_and_material_preview_shows_it():
    window, area, region = uitest.view3d()
    rv3d = area.spaces.active.region_3d
    with bpy.context.temp_override(window=window, area=area, region=region):
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        # As File > Import runs it: in the window, so it frames every 3D view.
        assert bpy.ops.sinew.import_ct(filepath=uitest.DEMO_CT, preset="ct_skin_muscle_bone") == {"FINISHED"}
    ct = bpy.context.active_object
    yield 0.5
    # Framed: the leg fills a good part of the view, about its centre, and its origin is its centre.
    x0, y0, x1, y1 = _projected_box(region, rv3d, ct)
    assert (y1 - y0) > 0.5 * region.height or (x1 - x0) > 0.5 * region.width, (x0, y0, x1, y1)
    assert abs((x0 + x1) / 2 - region.width / 2) < 0.1 * region.width
    assert abs((y0 + y1) / 2 - region.height / 2) < 0.1 * region.height
    assert (world_to_mm(ct) @ ct.matrix_world.translation - Vector(ct.sinew_ct.centre)).length < 1e-3
    area.spaces.active.shading.type = "MATERIAL"  # EEVEE, Blender's defaults but Sinew's volumetrics
    yield 15.0  # shaders compile, the grid loads
    with bpy.context.temp_override(window=window, area=area, region=region):
        t = time.time()
        bpy.ops.wm.redraw_timer(type="DRAW", iterations=1)
        redraw_s = time.time() - t
    print(f"UI: one Material Preview redraw of the leg took {redraw_s:.2f} s")
    assert redraw_s < 10.0, redraw_s  # the users' settings blocked the UI for ~50 s
    shown = uitest.pixels(uitest.screenshot("ui_eevee_ct.png"))
    ct.hide_viewport = True
    yield 3.0
    empty = uitest.pixels(uitest.screenshot("ui_eevee_empty.png"))
    ct.hide_viewport = False
    box = (slice(region.y + int(y0), region.y + int(y1)), slice(region.x + int(x0), region.x + int(x1)))
    changed = np.abs(shown[box] - empty[box]).max(axis=-1) > 0.08
    # The whole leg, not the slab of it that Blender's default volumetric range samples: each
    # third of the box (bottom, middle, top) shows it.
    thirds = [part.mean() for part in np.array_split(changed, 3, axis=0)]
    print(f"UI: the leg changes {', '.join(f'{t:.1%}' for t in thirds)} of its box's thirds in Material Preview")
    assert min(thirds) > 0.1, thirds
    assert not errors, errors


def test_f12_renders_the_ct():
    """F12 with the scene as the import set it up (its camera on the leg) in Cycles: an image,
    not the blank of a render that asked for a denoiser this Blender lacks."""
    window, area, region = uitest.view3d()
    scene = bpy.context.scene
    ct = next(o for o in bpy.data.objects if o.sinew_ct.is_ct)
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 4
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 200, 300, 100
    assert scene.camera is not None, "the import set up no camera"
    coverage = render.camera_coverage(scene, scene.camera, ct)
    assert coverage > 0.1, (scene.camera.name, coverage)  # framed for the resolution at import
    windows = set(bpy.context.window_manager.windows[:])
    ended = []
    handlers = [(bpy.app.handlers.render_complete, lambda *_: ended.append("complete")),
                (bpy.app.handlers.render_cancel, lambda *_: ended.append("cancelled"))]
    for h, fn in handlers:
        h.append(fn)
    yield from uitest.key(window, region, "F12")
    t = time.time()
    while not ended and time.time() - t < 120:
        yield 1.0
    for h, fn in handlers:
        h.remove(fn)
    assert ended == ["complete"], ended
    yield 1.0
    path = os.path.join(uitest.SCREENSHOTS, "ui_f12.png")
    bpy.data.images["Render Result"].save_render(filepath=path)
    px = uitest.pixels(path)
    h, w, _ = px.shape
    centre = px[h // 4: 3 * h // 4, w // 4: 3 * w // 4]
    print(f"UI: F12 image {w}x{h}, centre mean {centre.mean():.3f}, max {centre.max():.3f}")
    assert (w, h) == (200, 300) and centre.max() > 0.3 and centre.std() > 0.03, (centre.max(), centre.std())
    for win in set(bpy.context.window_manager.windows[:]) - windows:  # the render window
        with bpy.context.temp_override(window=win):
            bpy.ops.wm.window_close()
    yield 0.5
    assert not errors, errors


def _labeled_phantom(window, area, region):
    """The labeled phantom (uitest.labeled_phantom) imported as a user does, in a front view."""
    def import_ct(path):
        with bpy.context.temp_override(window=window, area=area, region=region):
            bpy.ops.view3d.view_axis(type="FRONT")
            assert bpy.ops.sinew.import_ct(filepath=path, preset="ct_muscle") == {"FINISHED"}

    return uitest.labeled_phantom(import_ct)

def _click(window, region, x, y):
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=region.x + x, y=region.y + y)
    yield 0.1
    window.event_simulate(type="LEFTMOUSE", value="PRESS", x=region.x + x, y=region.y + y)
    window.event_simulate(type="LEFTMOUSE", value="RELEASE", x=region.x + x, y=region.y + y)
    yield 0.5


def test_f3_pick_in_volume_then_add_a_slicing_plane():
    """F3 finds Pick in volume; a click beside the CT is refused (the tool goes on), a click on
    the muscle puts the 3D cursor in it; F3 finds Add slicing plane, which adds the plane there,
    and which offers the pick when the cursor is not in the muscle."""
    window, area, region = uitest.view3d()
    rv3d = area.spaces.active.region_3d
    scene = bpy.context.scene
    with bpy.context.temp_override(window=window, area=area, region=region):
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
    area.spaces.active.shading.type = "SOLID"
    ct = _labeled_phantom(window, area, region)
    yield 1.0
    cursor = tuple(scene.cursor.location)
    yield from uitest.f3(window, region, "pick in volume")
    header = next(r for r in area.regions if r.type == "HEADER")
    rows = slice(header.y + 2, header.y + header.height - 2)
    cols = slice(header.x + header.width // 3, header.x + header.width)
    before = uitest.pixels(uitest.screenshot("ui_pick_started.png"))[rows, cols]
    yield from _click(window, region, 150, region.height // 2)  # beside the CT
    assert tuple(scene.cursor.location) == cursor
    # The refusal is in the view's header, where the user looks (the status bar holds the help).
    after = uitest.pixels(uitest.screenshot("ui_pick_refused.png"))[rows, cols]
    assert (np.abs(after - before).max(axis=-1) > 0.1).mean() > 0.02
    target = view3d_utils.location_3d_to_region_2d(region, rv3d, mm_to_world(ct) @ Vector((127.0, 215.0, 330.0)))
    yield from _click(window, region, int(target.x), int(target.y))
    hit = world_to_mm(ct) @ scene.cursor.location
    r = np.hypot(hit.x - 120.0, hit.y - 215.0)
    assert 4.0 <= r <= 10.5 and abs(hit.x - 127.0) < 1.0 and abs(hit.z - 330.0) < 1.0, tuple(hit)
    yield from uitest.f3(window, region, "add slicing plane")
    planes = [o for o in scene.objects if o.sinew_muscle.is_slicing_plane]
    assert len(planes) == 1 and planes[0].sinew_muscle.muscle_name == "muscle", planes
    # With the cursor elsewhere (as Shift+right click leaves it), Add slicing plane offers the
    # pick: the plane follows the click on the muscle.
    scene.cursor.location = (0.0, 0.0, 0.0)
    yield from uitest.f3(window, region, "add slicing plane")
    assert len([o for o in scene.objects if o.sinew_muscle.is_slicing_plane]) == 1
    target = view3d_utils.location_3d_to_region_2d(region, rv3d, mm_to_world(ct) @ Vector((113.0, 215.0, 320.0)))
    yield from _click(window, region, int(target.x), int(target.y))
    hit = world_to_mm(ct) @ scene.cursor.location
    assert abs(hit.x - 113.0) < 1.0 and abs(hit.z - 320.0) < 1.0, tuple(hit)
    planes = [o for o in scene.objects if o.sinew_muscle.is_slicing_plane]
    assert len(planes) == 2 and bpy.context.active_object not in planes[:1], planes
    area.spaces.active.show_region_ui = True
    yield from uitest.open_sidebar_tab(area, "Sinew")
    yield 0.5
    uitest.screenshot("ui_pick_plane.png")
    assert not errors, errors


uitest.run(globals())
