"""Simulated artists tracing real muscles of a real CT, scored against the muscles' own masks.

Issue 23's fidelity benchmark. The ten skeletal muscles that TotalSegmentator labels in
`example_ct` (`example_seg_fast_force_split`: gluteus maximus, medius and minimus, autochthon and
iliopsoas, left and right; 3 mm voxels) are traced by simulated artists, each drawn from a seed:
  - a slicing plane along the muscle: through its centroid (shifted off it by up to a fifth of
    its thickness), containing its long axis tilted by up to 8 degrees, turned about that axis by
    up to 30 degrees from its broad face (either way round);
  - the two strokes: the muscle's outline where the plane cuts its mask (the largest run across
    each row, 1 mm rows), each side with its own smooth hand tremor of 0.3-1.5 mm and its ends
    trimmed by up to 5 % of the length;
  - the muscles modeled one after another in a random order, as one session would, everything
    else at Sinew's defaults.
Each shape ("rotated", the paper's; "fitted", the default) is built from the same strokes, its
fibers voxelized at `--upsample` (default 3: 1 mm voxels on this 3 mm CT, lines 7 mm wide), and the
muscle grid at the
surface's isovalue scored against the mask at the CT's voxels: Dice, volume ratio (modeled /
mask) and thickness ratio (extent along the mask's thinnest axis, 2 sqrt(3) standard deviations).
`--labels clicks` first classifies the CT from a simulated user's clicks
(tests/bench/simulated_users.py) and builds with its bone and air as walls and the penetration
check on, as a user works; a refused muscle scores 0 and is counted.

Usage: python3 tests/bench/muscle_fidelity.py [--artists N] [--seed S] [--labels none|clicks]
       [--shapes rotated,fitted] [--out FILE.json]     (SINEW_ADDON_DIR=BUILD/addon)
Writes every artist's scores per muscle and shape, and prints the means and the worst muscle.
"""
import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.environ.get("SINEW_ADDON_DIR") or os.path.join(ROOT, "build", "addon"))
sys.path.insert(0, HERE)

import sinew  # noqa: E402
from sinew import modeling  # noqa: E402

DATA = os.path.join(os.path.dirname(ROOT), "shared", "data", "totalseg_abdomen")
MUSCLES = {80: "gluteus_maximus_left", 81: "gluteus_maximus_right", 82: "gluteus_medius_left",
           83: "gluteus_medius_right", 84: "gluteus_minimus_left", 85: "gluteus_minimus_right",
           86: "autochthon_left", 87: "autochthon_right", 88: "iliopsoas_left", 89: "iliopsoas_right"}
ROW_MM = 1.0      # the artist reads the outline on rows this far apart along the long axis
STROKE_MM = 3.0   # and puts a stroke point this far apart


def world_points(mask, A):
    k, j, i = np.nonzero(mask)
    idx = np.stack([i, j, k], axis=1).astype(float)
    return idx @ A[:3, :3].T + A[:3, 3]


def principal_axes(points):
    c = points.mean(axis=0)
    w, v = np.linalg.eigh(np.cov((points - c).T))
    return c, v[:, ::-1], np.sqrt(np.maximum(w[::-1], 0))  # long axis first


def rotate(v, axis, angle):
    axis = axis / np.linalg.norm(axis)
    return v * np.cos(angle) + np.cross(axis, v) * np.sin(angle) + axis * np.dot(axis, v) * (1 - np.cos(angle))


def smooth_noise(rng, n, amplitude):
    """A hand's tremor: noise smoothed over about 10 mm of stroke, scaled to `amplitude` (std)."""
    x = rng.normal(size=n + 8)
    x = np.convolve(x, np.ones(9) / 9, mode="valid")[:n]
    return amplitude * x / (x.std() + 1e-9)


def trace(rng, mask_volume, mask, A):
    """One artist's plane and two strokes along one muscle (see the module's docstring), or None
    where the plane cuts too little of it."""
    pts = world_points(mask, A)
    c, axes, spread = principal_axes(pts)
    long_axis, broad, thin = axes[:, 0], axes[:, 1], axes[:, 2]
    long_axis = rotate(long_axis, thin, np.radians(rng.uniform(-8, 8)))
    broad = rotate(broad - np.dot(broad, long_axis) * long_axis, long_axis, np.radians(rng.uniform(-30, 30)))
    broad /= np.linalg.norm(broad)
    normal = np.cross(long_axis, broad)
    origin = c + normal * rng.uniform(-0.2, 0.2) * 2 * np.sqrt(3) * spread[2]
    plane = sinew.SlicingPlane(origin, long_axis, broad)
    half_l = 2.2 * spread[0] + 10
    half_w = 2.2 * spread[1] + 10
    ns, nt = int(2 * half_l / ROW_MM), int(2 * half_w / ROW_MM)
    img = np.asarray(sinew.sample_plane(mask_volume, plane, [-half_l, -half_w], [half_l, half_w], [ns, nt],
                                        True, 0.0)) > 0.5  # (t rows, s columns)
    rows = []
    for si in range(ns):
        col = img[:, si]
        if not col.any():
            rows.append(None)
            continue
        # The longest run of the mask across the row.
        edges = np.flatnonzero(np.diff(np.concatenate([[0], col.astype(int), [0]])))
        starts, ends = edges[::2], edges[1::2]
        r = int(np.argmax(ends - starts))
        rows.append((starts[r], ends[r]))
    # The longest block of rows the plane cuts.
    best, cur = (0, 0), None
    for si, r in enumerate(rows + [None]):
        if r is not None and cur is None:
            cur = si
        if r is None and cur is not None:
            if si - cur > best[1] - best[0]:
                best = (cur, si)
            cur = None
    lo, hi = best
    if hi - lo < 12:
        return None
    trim = int((hi - lo) * rng.uniform(0, 0.05)), int((hi - lo) * rng.uniform(0, 0.05))
    lo, hi = lo + trim[0], hi - trim[1]
    s = -half_l + (np.arange(lo, hi) + 0.5) * ROW_MM
    t_lo = np.array([-half_w + rows[i][0] * (2 * half_w / nt) for i in range(lo, hi)])
    t_hi = np.array([-half_w + rows[i][1] * (2 * half_w / nt) for i in range(lo, hi)])
    every = max(1, int(STROKE_MM / ROW_MM))
    sides = [np.stack([s, t + smooth_noise(rng, len(t), rng.uniform(0.3, 1.5))], axis=1)[::every]
             for t in (t_hi, t_lo)]
    # The artist draws on the CT: rows whose ends fall outside it (a muscle running out of the
    # scan) are left out.
    inv = np.linalg.inv(A)
    dims = np.asarray(mask.shape[::-1])

    def inside(st):
        x = inv[:3, :3] @ np.asarray(plane.to_world(st)) + inv[:3, 3]
        return bool(np.all(x >= 1) and np.all(x <= dims - 2))  # a voxel inside its edge

    keep = [inside(a) and inside(b) for a, b in zip(*sides)]
    strokes = [[list(plane.to_world(p)) for p, k in zip(side, keep) if k] for side in sides]
    if len(strokes[0]) < 5:
        return None
    return {"plane": {"origin": list(origin), "u": list(long_axis), "v": list(broad)}, "strokes": strokes}


def thickness(points, thin_axis):
    return 2 * np.sqrt(3) * np.std(points @ thin_axis)


class Scorer:
    """Voxelizes one muscle's fibers, and scores the muscle grid against its mask."""

    def __init__(self, ct, upsample, tmp):
        self.ct = ct
        self.tmp = tmp
        self.dims, self.A = sinew.upsampled_space(ct, upsample)
        self.upsample = upsample
        vol = modeling.MUSCLE_VOLUME
        self.iso = sinew.surface_isovalue(float(vol["line_width_voxels"]), float(vol["sigma_voxels"]))

    def muscle_mask(self, bundle):
        """The CT's voxels at least half of whose fine voxels the muscle grid holds."""
        vol = modeling.MUSCLE_VOLUME
        mv = sinew.voxelize_fibers([bundle], self.dims, self.A, float(vol["line_width_voxels"]),
                                   float(vol["sigma_voxels"]), 0)
        # The grid comes back dense through a VDB file: the binding reads voxels one by one only.
        path = os.path.join(self.tmp, "m.vdb")
        sinew.write_muscle_vdb(path, mv)
        g = sinew.read_vdb(path, "muscle")
        fine = np.asarray(g.values) >= self.iso
        # Where the read grid's first voxel sits in the fine space.
        off = np.rint(np.linalg.solve(np.asarray(self.A), np.asarray(g.index_to_world)[:, 3])[:3]).astype(int)
        u = self.upsample
        full = np.zeros(tuple(int(d) for d in self.dims[::-1]), bool)
        z0, y0, x0 = off[2], off[1], off[0]
        sub = fine[: full.shape[0] - z0, : full.shape[1] - y0, : full.shape[2] - x0]
        full[z0:z0 + sub.shape[0], y0:y0 + sub.shape[1], x0:x0 + sub.shape[2]] = sub
        coarse = full.reshape(full.shape[0] // u, u, full.shape[1] // u, u, full.shape[2] // u, u).mean(axis=(1, 3, 5))
        return coarse >= 0.5, float(fine.sum()) / u ** 3

    def score(self, bundle, ref):
        """(scores, the modeled muscle's CT voxels)."""
        model, volume_voxels = self.muscle_mask(bundle)
        A = np.asarray(self.ct.index_to_world)
        inter = np.logical_and(model, ref).sum()
        dice = 2 * inter / (model.sum() + ref.sum())
        ref_pts = world_points(ref, A)
        _, axes, _ = principal_axes(ref_pts)
        model_pts = world_points(model, A)
        th = thickness(model_pts, axes[:, 2]) / thickness(ref_pts, axes[:, 2]) if len(model_pts) > 3 else 0.0
        return {"dice": float(dice), "volume_ratio": volume_voxels / float(ref.sum()), "thickness_ratio": float(th)}, model


def clicked_labels(seed):
    """The CT classified from one simulated user's clicks and corrections (simulated_users.py)."""
    import simulated_users as U
    data = U.dataset_ct()
    rng = np.random.default_rng(seed)
    user = U.draw_user(rng, "mixed", data)
    marks, taken = U.first_clicks(rng, data, user, "mixed")
    labels, _ = U.classify(data, marks, "default")
    budget = min(int(rng.integers(*U.CORRECTIONS, endpoint=True)), U.MAX_CLICKS - len(marks))
    marks += U.corrections(rng, data, user, labels, taken, budget)
    labels, _ = U.classify(data, marks, "default")
    return sinew.Volume(np.asarray(labels, np.float32), data.volume.index_to_world), {r["name"]: r["id"] for r in data.regions}


def run_artist(seed, ct, seg, masks, shapes, scorer, with_labels, fit, models=None):
    """One artist's scores per shape and muscle; `models` (a dict), when given, gets each shape's
    muscles as a label volume (muscle n at 1 + n in the artist's order) and the references'."""
    rng = np.random.default_rng(seed)
    order = list(rng.permutation(sorted(MUSCLES)))
    entries = []
    for mid in order:
        tr = trace(rng, masks[mid][0], masks[mid][1], np.asarray(seg.index_to_world))
        if tr is not None:
            entries.append({"name": MUSCLES[mid], "fit": fit, **tr})
    labels, regions = clicked_labels(seed) if with_labels else (None, {})
    out = {"seed": int(seed), "order": [MUSCLES[m] for m in order]}
    if models is not None:
        models["reference"] = np.zeros(masks[order[0]][1].shape, np.uint8)
        for i, e in enumerate(entries):
            models["reference"][masks[next(k for k, n in MUSCLES.items() if n == e["name"])][1]] = 1 + i
    for shape in shapes:
        if models is not None:
            models[shape] = np.zeros_like(models["reference"])
        walls = modeling.Walls(ct, labels, regions)
        for i, e in enumerate(entries):
            walls.outline(modeling.build_muscle(e, i, ct))
        res = {}
        for i, e in enumerate(entries):
            t = time.perf_counter()
            mid = next(k for k, n in MUSCLES.items() if n == e["name"])
            try:
                _, bundle, item = modeling._model_entry({**e, "shape": shape}, i, ct, walls,
                                                          {"upsample": scorer.upsample})
            except sinew.SinewError as err:  # refused: a collision (CollisionError), or strokes outside the CT
                res[e["name"]] = {"dice": 0.0, "volume_ratio": 0.0, "thickness_ratio": 0.0, "refused": str(err)}
                continue
            r, voxels = scorer.score(bundle, masks[mid][1])
            r["seconds"] = time.perf_counter() - t
            if models is not None:
                models[shape][voxels] = 1 + i
            res[e["name"]] = r
        out[shape] = res
    return out


def plot_slices(path, hu, models, slices):
    """The CT's axial slices with each muscle's outline, reference beside each shape (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(slices), len(models), figsize=(5 * len(models), 4.6 * len(slices)), squeeze=False)
    for row, k in zip(axes, slices):
        for ax, (name, lab) in zip(row, models.items()):
            ax.imshow(np.clip(hu[k], -200, 300), cmap="gray", origin="lower")
            for i in range(1, int(lab.max()) + 1):
                if (lab[k] == i).any():
                    ax.contour(lab[k] == i, levels=[0.5], colors=[plt.cm.tab10(i % 10)], linewidths=1.2, origin="lower")
            if name != "reference":
                ax.contour(models["reference"][k] > 0, levels=[0.5], colors="white", linewidths=0.5,
                           linestyles="dotted", origin="lower")
            ax.set_title(f"{name}, axial slice {k}")
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=60)
    plt.close(fig)


def summarise(results, shapes):
    table = {}
    for shape in shapes:
        rows = [r[shape][m] for r in results for m in r[shape]]
        per_muscle = {}
        for r in results:
            for m, v in r[shape].items():
                per_muscle.setdefault(m, []).append(v["dice"])
        table[shape] = {
            "mean_dice": float(np.mean([x["dice"] for x in rows])),
            "min_dice": float(np.min([x["dice"] for x in rows])),
            "mean_volume_ratio": float(np.mean([x["volume_ratio"] for x in rows])),
            "mean_thickness_ratio": float(np.mean([x["thickness_ratio"] for x in rows])),
            "refused": int(sum("refused" in x for x in rows)),
            "muscles": len(rows),
            "per_muscle_mean_dice": {m: float(np.mean(v)) for m, v in sorted(per_muscle.items())},
        }
    return table


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--artists", type=int, default=4)
    ap.add_argument("--seed", type=int, default=500)
    ap.add_argument("--labels", choices=("none", "clicks"), default="none")
    ap.add_argument("--shapes", default="rotated,fitted")
    ap.add_argument("--upsample", type=int, default=3)
    ap.add_argument("--fit", default="{}", help='the entries\' "fit" (JSON), to measure its settings')
    ap.add_argument("--out")
    ap.add_argument("--slices", help="PNG of the first artist's muscles on axial slices (reference dotted white)")
    args = ap.parse_args()
    shapes = args.shapes.split(",")
    ct = sinew.read_volume(os.path.join(DATA, "example_ct.nii.gz"))
    seg = sinew.read_volume(os.path.join(DATA, "example_seg_fast_force_split.nii.gz"))
    sv = np.asarray(seg.values)
    masks = {}
    for mid in MUSCLES:
        m = sv == mid
        masks[mid] = (sinew.Volume(m.astype(np.float32), seg.index_to_world), m)
    with tempfile.TemporaryDirectory(prefix="sinew_fidelity_") as tmp:
        scorer = Scorer(ct, args.upsample, tmp)
        models = {} if args.slices else None
        results = [run_artist(args.seed + a, ct, seg, masks, shapes, scorer, args.labels == "clicks",
                              json.loads(args.fit), models if a == 0 else None) for a in range(args.artists)]
    if args.slices:  # the hip joints, the iliac crests, the kidneys
        plot_slices(args.slices, np.asarray(ct.values), models, (20, 45, 75))
    table = summarise(results, shapes)
    for shape, t in table.items():
        print(f"{shape:8s} mean Dice {t['mean_dice']:.3f}  min {t['min_dice']:.3f}  volume x{t['mean_volume_ratio']:.2f}"
              f"  thickness x{t['mean_thickness_ratio']:.2f}  refused {t['refused']}/{t['muscles']}")
        print("         " + "  ".join(f"{m.replace('gluteus_', 'g')[:14]} {d:.2f}" for m, d in t["per_muscle_mean_dice"].items()))
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"labels": args.labels, "upsample": args.upsample, "summary": table, "artists": results}, f,
                      indent=1)


if __name__ == "__main__":
    main()
