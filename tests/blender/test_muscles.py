"""The muscles stage's VDB in Blender: every grid loads, the fiber direction as a vector grid."""
import os

import bpy
import numpy as np

import sinew
from sinew import modeling


def test_muscles_vdb_loads_in_blender(demo_ct, tmp_path):
    ct = sinew.read_volume(demo_ct)
    s = np.linspace(0.0, 60.0, 20)
    w = 5.0 + 2.0 * np.sin(np.pi * s / 60.0)
    side = lambda sign: [[181.0 + sign * wi, 313.0, 360.0 + si] for si, wi in zip(s, w)]
    session = {"muscles": [{"name": "m", "plane": {"origin": [181, 313, 360], "u": [0, 0, 1], "v": [1, 0, 0]},
                            "strokes": [side(1), side(-1)], "fiber_count": 60, "stations": 32}]}
    report = modeling.model_session_muscles(session, ct, None, str(tmp_path), str(tmp_path))
    vol = bpy.data.volumes.new("muscles")
    vol.filepath = report["files"]["vdb"]
    assert vol.grids.load(), vol.grids.error_message
    grids = {g.name: (g.data_type, g.channels) for g in vol.grids}
    assert grids["muscle"] == ("FLOAT", 1)
    assert grids["tendon"] == ("FLOAT", 1)
    assert grids["density"] == ("FLOAT", 1)
    assert grids["ct"] == ("FLOAT", 1)
    assert grids["fiber_direction"] == ("VECTOR_FLOAT", 3)
    assert "label" not in grids  # no label volume given
    assert os.path.getsize(report["files"]["fibers"]) > 0


def test_the_fibers_shading_follows_the_scene_key_light(addon, demo_ct, tmp_path):
    """Line illumination lit by the scene: fibers along z, the key light turned from along x
    (T.L = 0: the diffuse term 1) to along z (T.L = 1: 0), so the muscle's rendered radiance
    drops to the ambient 0.25 of what it was, as sqrt(1 - (T.L)^2) predicts."""
    from mathutils import Vector
    from sinew.blender import muscle_object, render

    ct = sinew.read_volume(demo_ct)
    s = np.linspace(0.0, 60.0, 20)
    side = lambda sign: [[181.0 + sign * 6.0, 313.0, 360.0 + si] for si in s]
    session = {"muscles": [{"name": "m", "plane": {"origin": [181, 313, 360], "u": [0, 0, 1], "v": [1, 0, 0]},
                            "strokes": [side(1), side(-1)], "fiber_count": 60, "stations": 32,
                            "tendon": {"mode": "none"}}]}
    report = modeling.model_session_muscles(session, ct, None, str(tmp_path), str(tmp_path))
    scene = bpy.context.scene
    obj = muscle_object.add_muscle_object(bpy.context, report["files"]["vdb"], min(ct.spacing))
    light = bpy.data.objects[muscle_object.KEY_LIGHT]
    assert light.name in scene.objects and light.type == "LIGHT"
    render.setup_cycles(scene, (24, 48), 4)
    scene.camera = render.frame_camera(scene, obj, (24, 48))
    scene.render.image_settings.file_format = "OPEN_EXR"  # linear radiance

    def radiance(towards):
        light.rotation_euler = Vector(towards).to_track_quat("Z", "Y").to_euler()
        path = str(tmp_path / f"r{len(os.listdir(tmp_path))}.exr")
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(path)
        px = np.array(img.pixels[:]).reshape(-1, 4)[:, 0] - 0.02  # red over the background
        bpy.data.images.remove(img)
        return px

    across, along = radiance((1, 0, 0)), radiance((0, 0, 1))
    muscle = across > 0.05
    assert muscle.sum() > 20
    ratio = along[muscle].mean() / across[muscle].mean()
    assert 0.18 < ratio < 0.35, ratio
    # Turned halfway (45 degrees), the predicted 0.25 + 0.75 sqrt(1/2) of the brightest.
    half = radiance((1, 0, 1))[muscle].mean() / across[muscle].mean()
    assert abs(half - (0.25 + 0.75 * np.sqrt(0.5))) < 0.08, half


def _striation(px):
    """Modulation depth across the fibers of a close-up where they run vertically: the
    middle rows averaged into one profile across them, its slow trend (the spindle's own
    shading, a 15-pixel mean) taken out, smoothed over 3 pixels; (p95 - p5) / mean."""
    red = px[..., 0]
    rows = red[len(red) // 3: 2 * len(red) // 3]
    inside = rows.mean(axis=0) > 0.1
    cols = np.nonzero(inside)[0]
    profile = rows[:, cols[4]:cols[-1] - 3].mean(axis=0)
    trend = np.convolve(profile, np.ones(15) / 15, mode="valid")
    detail = profile[7:-7] - trend
    smooth = np.convolve(detail, np.ones(3) / 3, mode="valid")
    return (np.percentile(smooth, 95) - np.percentile(smooth, 5)) / trend.mean()


def test_a_close_up_shows_the_fibers_striation(addon, demo_ct, tmp_path):
    """Fibers that read as fibers: across a muscle's fibers a close-up's intensity is
    modulated by at least 0.15 (the fiber tone); without the tone it is flat."""
    from mathutils import Vector
    from sinew.blender import muscle_object, render

    ct = sinew.read_volume(demo_ct)
    s = np.linspace(0.0, 60.0, 20)
    side = lambda sign: [[181.0 + sign * 9.0, 313.0, 360.0 + si] for si in s]
    session = {"muscles": [{"name": "m", "plane": {"origin": [181, 313, 360], "u": [0, 0, 1], "v": [1, 0, 0]},
                            "strokes": [side(1), side(-1)], "fiber_count": 400, "stations": 64,
                            "tendon": {"mode": "none"}}], "muscle_volume": {"upsample": 2}}
    report = modeling.model_session_muscles(session, ct, None, str(tmp_path), str(tmp_path))
    scene = bpy.context.scene
    obj = muscle_object.add_muscle_object(bpy.context, report["files"]["vdb"], min(ct.spacing) / 2)
    size = (160, 120)
    render.setup_cycles(scene, size, 16)
    c = Vector((181.0, 313.0, 390.0))  # the muscle's middle (mm)
    scene.camera = render.camera_from_spec(scene, {"type": "ORTHO", "origin": list(c + Vector((0, -300, 0))),
                                                   "look_at": list(c), "up": [0, 0, 1], "ortho_scale": 24})
    scene.render.image_settings.file_format = "OPEN_EXR"

    def close_up():
        path = str(tmp_path / f"c{len(os.listdir(tmp_path))}.exr")
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(path)
        px = np.array(img.pixels[:]).reshape(size[1], size[0], 4)
        bpy.data.images.remove(img)
        return px

    toned = _striation(close_up())
    nodes = obj.active_material.node_tree.nodes
    tone = next(n for n in nodes if n.bl_idname == "ShaderNodeAttribute" and n.attribute_name == "fiber_tone")
    tone.attribute_name = "no_such_grid"  # reads 0 everywhere: one flat tone
    flat = _striation(close_up())
    assert toned >= 0.15 and flat < 0.6 * toned, (toned, flat)
