"""The session run inside Blender: the headless stages, then the CT scene and its render."""

import os
import time

import bpy

from .. import io
from ..session import load_session, output_dir, run_session
from . import ct_object, render


def run(session_path, log=print):
    session, base = load_session(session_path)
    out = output_dir(session, base)
    report, volume, tf_spec, labels = run_session(session, base, log=log)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    blend = os.path.join(out, "scene.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)  # so the VDB cache goes beside it
    obj = ct_object.add_ct_object(bpy.context, volume, tf_spec, ct_object.ct_name(volume.source),
                                  tf_spec.get("preset", "CUSTOM"))
    settings = session.get("output", {}).get("render", {})
    size = settings.get("size", [800, 800])
    render.setup_cycles(scene, size, settings.get("samples", 32))
    if "camera" in settings:
        render.camera_from_spec(scene, settings["camera"])
    else:
        render.frame_camera(scene, obj, size)
    t = time.perf_counter()
    png = render.render_to(scene, os.path.join(out, "render.png"))
    report["timings_s"]["render"] = time.perf_counter() - t
    report["outputs"]["render"] = png
    log(f"sinew: rendered {png} in {report['timings_s']['render']:.1f} s")
    obj.data.filepath = bpy.path.relpath(obj.data.filepath)
    bpy.ops.wm.save_mainfile()
    report["outputs"]["blend"] = blend
    io.write_json(os.path.join(out, "report.json"), report)
    return report
