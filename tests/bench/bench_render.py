"""Benchmark: the demo's renders from the atlas-plate template, on this machine's CPU.

    python3 tests/bench/bench_render.py --out FILE.json [--reps 3] [--blender blender]

Runs itself inside `blender -b`: the demo session (data/demo/leg_session.json) classified and
its muscles built as `./run demo` does (its own renders made tiny), then the atlas-plate
template applied around the CT. Times `--reps` preview renders (960x540, the template's
preview samples) through the back camera, then one final render (1920x1080, final samples)
through each of the front, back and side cameras. Targets (issue 13): preview <= 30 s,
final <= 5 min. Prints the medians and writes the figures (with the render settings) as JSON."""
import json
import os
import platform
import statistics
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEMO_SESSION = os.path.join(ROOT, "data", "demo", "leg_session.json")
TARGETS_S = {"preview": 30.0, "final": 300.0}


def inside_blender(args):
    import bpy

    sys.path.insert(0, os.environ.get("SINEW_ADDON_DIR") or os.path.join(ROOT, "build", "addon"))
    import sinew
    from sinew.blender import batch, templates

    sinew.register()
    with open(DEMO_SESSION) as f:
        session = json.load(f)
    session["volume"]["path"] = os.path.join(os.path.dirname(DEMO_SESSION), session["volume"]["path"])
    work = tempfile.mkdtemp(prefix="sinew-bench-render-")
    session["output"] = {"dir": work, "render": {"size": [16, 32], "samples": 1}}
    path = os.path.join(work, "session.json")
    with open(path, "w") as f:
        json.dump(session, f)
    batch.run(path, log=lambda *a: None)
    scene = bpy.context.scene
    ct = next(o for o in scene.objects if o.type == "VOLUME" and o.sinew_ct.is_ct)
    result = {"benchmark": "the demo from the atlas-plate template, Cycles on the CPU",
              "muscles": len(session.get("muscles", [])), "blender": bpy.app.version_string,
              "cpus": os.cpu_count(), "machine": platform.processor() or platform.machine()}
    for quality, roles, reps in (("preview", ["back"] * args.reps, args.reps), ("final", ["front", "back", "side"], 1)):
        applied = templates.apply_template(bpy.context, templates.template_path("atlas_plate"), [ct], quality)
        times = []
        for k, role in enumerate(roles):
            scene.camera = applied["cameras"][role]
            scene.render.filepath = os.path.join(work, f"{quality}_{role}_{k}.png")
            t = time.perf_counter()
            bpy.ops.render.render(write_still=True)
            times.append({"camera": role, "s": time.perf_counter() - t})
        r = scene.render
        result[quality] = {
            "size": [r.resolution_x, r.resolution_y], "samples": scene.cycles.samples,
            "volume_step_rate": scene.cycles.volume_step_rate, "denoising": scene.cycles.use_denoising,
            "threads": r.threads, "renders": times, "median_s": statistics.median(t["s"] for t in times),
            "target_s": TARGETS_S[quality]}
        result[quality]["meets_target"] = result[quality]["median_s"] <= TARGETS_S[quality]
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)


def summarise(res):
    for q in ("preview", "final"):
        r = res[q]
        each = ", ".join(f"{t['camera']} {t['s']:.1f}" for t in r["renders"])
        print(f"bench_render: {q} {r['size'][0]}x{r['size'][1]}, {r['samples']} samples, step rate "
              f"{r['volume_step_rate']}: median {r['median_s']:.1f} s over {len(r['renders'])} ({each}) "
              f"target <= {r['target_s']:.0f} s: {'met' if r['meets_target'] else 'NOT met'} [{res['cpus']} CPUs]")


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # Blender runs this file without its folder
    from _in_blender import bench_main

    bench_main(__file__, __doc__, inside_blender, summarise, reps=3)
