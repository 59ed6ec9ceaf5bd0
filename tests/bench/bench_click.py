"""Benchmark: one click in Blender, end to end - add a mark and re-classify the demo CT.

    python3 tests/bench/bench_click.py --out FILE.json [--reps 7] [--blender blender]

Runs itself inside `blender -b` (the measurement must include Blender: the operators, the
label VDB written to the cache and loaded back into the label object). The scene: the demo
leg CT, marks of muscle, bone, fat, air and skin from a front camera, each under a transfer
function that shows its tissue, classified once (warm: the CT read and cached, the module
loaded). Then each repetition times `sinew.add_mark` (one more muscle mark) followed by
`sinew.classify`, and takes the mark back untimed so every repetition classifies the same
marks. Target (issue 5): <= 2 s. Prints the median and writes the figures as JSON."""
import json
import os
import platform
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEMO_CT = os.path.join(ROOT, "data", "demo", "vhf_leg_right_1mm.nhdr")
TARGET_S = 2.0

# Demo CT voxels (i, j, k) that are the tissue the mark's ray sees first under its transfer
# function, from the front (the same points as tests/ui/test_ui_classify.py).
FAT_TF = {"window": [-1024.0, 1500.0], "interpolation": "LINEAR",
          "stops": [[0.0, 0, 0, 0, 0], [0.30, 1, 0.9, 0.4, 0], [0.35, 1, 0.9, 0.4, 0.3],
                    [0.39, 1, 0.9, 0.4, 0.3], [0.41, 1, 0.9, 0.4, 0]]}
AIR_TF = {"window": [-1024.0, 1500.0], "interpolation": "LINEAR",
          "stops": [[0.0, 0.2, 0.4, 1, 0.05], [0.05, 0.2, 0.4, 1, 0.05], [0.1, 0, 0, 0, 0]]}
MARKS = [("muscle", (96, 92, 250), "ct_muscle"), ("muscle", (90, 90, 200), "ct_muscle"),
         ("bone", (46, 63, 250), "ct_bone"), ("bone", (56, 70, 200), "ct_bone"),
         ("fat", (96, 66, 250), FAT_TF), ("air", (10, 60, 250), AIR_TF),
         ("air", (130, 60, 300), AIR_TF), ("skin", (96, 58, 250), "ct_skin")]
CLICK = ("muscle", (100, 100, 300), "ct_muscle")


def inside_blender(args):
    import bpy
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    sys.path.insert(0, os.environ.get("SINEW_ADDON_DIR") or os.path.join(ROOT, "build", "addon"))
    import sinew
    from sinew.blender import materials
    from sinew.blender.ct_object import mm_to_world

    sinew.register()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    t = time.perf_counter()
    assert bpy.ops.sinew.import_ct(filepath=DEMO_CT, preset="ct_muscle") == {"FINISHED"}
    import_s = time.perf_counter() - t
    ct = bpy.context.active_object
    scene.render.resolution_x = scene.render.resolution_y = 800
    cam = bpy.data.objects.new("front", bpy.data.cameras.new("front"))
    cam.location = (0.19, -0.35, 0.35)
    cam.rotation_euler = (Vector((0.19, 0.28, 0.35)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(cam)
    scene.camera = cam
    bpy.context.view_layer.update()
    A = sinew.read_volume(DEMO_CT).index_to_world
    ids = {r.name: r.region_id for r in scene.sinew.regions}

    def add(name, ijk, tf):
        if isinstance(tf, str):
            ct.sinew_ct.preset = tf
        else:
            materials.set_transfer_function(ct.active_material, tf)
        mm = [sum(A[r][c] * ([*ijk, 1.0][c]) for c in range(4)) for r in range(3)]
        co = world_to_camera_view(scene, cam, mm_to_world(ct) @ Vector(mm))
        px = (co.x * scene.render.resolution_x, (1 - co.y) * scene.render.resolution_y)
        assert bpy.ops.sinew.add_mark(camera=cam.name, pixel=px, region_id=ids[name]) == {"FINISHED"}

    for m in MARKS:
        add(*m)
    scene.sinew.fill_unseeded = True
    t = time.perf_counter()
    assert bpy.ops.sinew.classify() == {"FINISHED"}
    first_s = time.perf_counter() - t
    reps = []
    for _ in range(args.reps):
        t0 = time.perf_counter()
        add(*CLICK)
        t1 = time.perf_counter()
        assert bpy.ops.sinew.classify() == {"FINISHED"}
        t2 = time.perf_counter()
        report = json.loads(scene.sinew.last_report)
        reps.append({"add_mark_s": t1 - t0, "classify_s": t2 - t1, "total_s": t2 - t0,
                     "stages_s": report["timings_s"]})
        bpy.ops.sinew.remove_last_mark()
    med = lambda key: statistics.median(r[key] for r in reps)  # noqa: E731
    stages = {k: statistics.median(r["stages_s"][k] for r in reps) for k in reps[0]["stages_s"]}
    out = {
        "benchmark": "click: add a mark and re-classify the demo CT in Blender",
        "volume": os.path.relpath(DEMO_CT, ROOT), "dims": list(ct.sinew_ct.dims),
        "marks": len(MARKS) + 1, "repetitions": args.reps,
        "median_total_s": med("total_s"), "median_add_mark_s": med("add_mark_s"),
        "median_classify_s": med("classify_s"), "median_stages_s": stages,
        # The Classify operator beyond the classification itself: the label VDB written to
        # the cache and loaded into the label object, its material, the report.
        "median_labels_and_operator_s": statistics.median(r["classify_s"] - r["stages_s"]["total"] for r in reps),
        "min_total_s": min(r["total_s"] for r in reps), "max_total_s": max(r["total_s"] for r in reps),
        "first_classify_s": first_s, "import_s": import_s, "target_s": TARGET_S,
        "meets_target": med("total_s") <= TARGET_S,
        "regions_voxels": {k: v["voxels"] for k, v in json.loads(scene.sinew.last_report)["regions"].items()},
        "blender": bpy.app.version_string, "cpus": os.cpu_count(), "machine": platform.processor() or platform.machine(),
        "repetitions_s": reps,
    }
    with open(args.out, "w") as f:
        json.dump(out, f, indent=2)


def summarise(res):
    s = res["median_stages_s"]
    print(f"bench_click: add a mark + re-classify the demo CT {tuple(res['dims'])} in Blender "
          f"{res['blender']}: median {res['median_total_s']:.2f} s over {res['repetitions']} "
          f"(min {res['min_total_s']:.2f}, max {res['max_total_s']:.2f}; add_mark "
          f"{res['median_add_mark_s'] * 1000:.0f} ms, classify {res['median_classify_s']:.2f} s: "
          f"rays {s['ray_sampling'] * 1000:.0f} ms, harmonic {s['harmonic'] * 1000:.0f} ms, "
          f"merging channels {s['merging_channels']:.2f} s, merging {s['merging']:.2f} s, "
          f"label volume and operator {res['median_labels_and_operator_s']:.2f} s) "
          f"target <= {res['target_s']:.0f} s: {'met' if res['meets_target'] else 'NOT met'} "
          f"[{res['cpus']} CPUs]")



if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # Blender runs this file without its folder
    from _in_blender import bench_main

    bench_main(__file__, __doc__, inside_blender, summarise, reps=7)
