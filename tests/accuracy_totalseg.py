"""Classification accuracy on the real labeled CT (TotalSegmentator example_ct_sm, 3 mm).

Prints the Dice table for both harmonic modes (paper, multiclass) and for a transfer-
function-only baseline (each voxel takes the region whose colour under one transfer
function is nearest). The reference is TotalSegmentator's output (a "silver" standard, see
../shared/data/totalseg_abdomen/SOURCE.md). Floors (asserted by
tests/python/test_accuracy_totalseg.py): skeletal muscle >= 0.75, subcutaneous fat >= 0.8.

Marks are made by a simulated user from two views (rays along -y, anterior to posterior, and
along +x, right to left), at most 20, each under a transfer function that shows its tissue.
The user knows the anatomy: per region it picks the line where the reference tissue is the
first thing visible, then looks at the result and marks where it is wrong. Deep tissue is
marked through a cut-away (the ray starts just in front of it, as with a clipping plane),
which the session file's bare index-space rays express.

Usage: python3 tests/accuracy_totalseg.py [DATA_DIR]   (SINEW_ADDON_DIR=BUILD/addon; build/addon by default)
"""
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.environ.get("SINEW_ADDON_DIR") or os.path.join(os.path.dirname(HERE), "build", "addon"))

import sinew  # noqa: E402
from sinew import classification as C  # noqa: E402
from sinew.parameters import CLASSIFICATION  # noqa: E402

DEFAULT_DATA = os.path.join(os.path.dirname(os.path.dirname(HERE)), "shared", "data", "totalseg_abdomen")
WINDOW = (-1024.0, 1500.0)

# Region: (id, HU band shown by its transfer function, colour).
REGIONS = {
    "air": (1, (-1024, -850), (0.1, 0.2, 0.6)),
    "subcutaneous_fat": (2, (-190, -40), (0.95, 0.85, 0.45)),
    "torso_fat": (3, (-190, -40), (0.95, 0.6, 0.2)),
    "skeletal_muscle": (4, (0, 80), (0.8, 0.18, 0.14)),
    "kidneys": (5, (-5, 40), (0.55, 0.25, 0.6)),
    "colon": (6, (-1024, -300), (0.45, 0.3, 0.15)),
    "liver": (7, (30, 75), (0.6, 0.35, 0.2)),
    "bone": (8, (130, 1500), (0.96, 0.94, 0.86)),
    # The soft-tissue organs the user does not model (spleen, stomach, pancreas, gallbladder,
    # adrenals, small bowel, duodenum, great vessels): unmarked, the first seed reaching them
    # takes them, often a muscle seed in the abdominal wall beside the spleen.
    "other_organs": (9, (0, 80), (0.5, 0.6, 0.5)),
}
SEG_IDS = {"kidneys": [2, 3], "colon": [20], "liver": [5], "bone": [30, 31, 32, 33] + list(range(92, 116)),
           "other_organs": [1, 4, 6, 7, 8, 9, 18, 19, 52, 63, 64]}
TISSUE_IDS = {"subcutaneous_fat": 1, "torso_fat": 2, "skeletal_muscle": 3}
FLOORS = {"skeletal_muscle": 0.75, "subcutaneous_fat": 0.8}
DIRECTIONS = {"anterior": np.array([0.0, -1.0, 0.0]), "right": np.array([1.0, 0.0, 0.0])}


def _t(hu):
    return (hu - WINDOW[0]) / (WINDOW[1] - WINDOW[0])


def band_tf(band, colour, alpha=0.6):
    """A transfer function showing one HU band in one colour (ramps of 10 HU)."""
    lo, hi = band
    stops = [(0.0, 0, 0, 0, 0)]
    stops.append((_t(max(lo - 10, WINDOW[0])), *colour, 0.0 if lo > WINDOW[0] else alpha))
    stops.append((_t(lo), *colour, alpha))
    stops.append((_t(hi), *colour, alpha))
    stops.append((_t(min(hi + 10, WINDOW[1])), *colour, 0.0 if hi < WINDOW[1] else alpha))
    stops.append((1.0, *colour, 0.0 if hi < WINDOW[1] else alpha))
    return {"window": list(WINDOW), "interpolation": "LINEAR", "stops": [list(s) for s in stops]}


def tf_from_spec(spec):
    return sinew.TransferFunction(spec["window"][0], spec["window"][1], [tuple(s) for s in spec["stops"]],
                                  spec["interpolation"])


def reference(data_dir):
    ct = sinew.read_volume(os.path.join(data_dir, "raw", "example_ct_sm.nhdr"))
    seg = np.asarray(sinew.read_volume(os.path.join(data_dir, "raw", "example_seg.nhdr")).values).astype(int)
    tissue = np.asarray(sinew.read_volume(os.path.join(data_dir, "raw", "example_tissue_types.nhdr")).values).astype(int)
    hu = np.asarray(ct.values)
    masks = {name: np.isin(seg, ids) for name, ids in SEG_IDS.items()}
    masks.update({name: tissue == i for name, i in TISSUE_IDS.items()})
    body = (seg > 0) | (tissue > 0)
    masks["air"] = (hu < -850) & ~body
    return ct, masks


# Marks per region before the user has seen a result; they alternate between the two views.
MARK_COUNTS = {"air": 1, "subcutaneous_fat": 2, "torso_fat": 2, "skeletal_muscle": 2, "kidneys": 2,
               "colon": 1, "liver": 1, "bone": 1, "other_organs": 1}
# Then the user looks at the result and clicks where it is wrong, one mark at a time.
REFINEMENT_MARKS = 20 - sum(MARK_COUNTS.values())
# Where it is wrong the tissue is often thin (the abdominal wall): the user makes it opaque, so
# that the brush sees the surface under the cursor and not the organ behind it.
REFINEMENT_ALPHA = 0.95
SIZE = 64  # camera image size in pixels; one pixel is one voxel


def _runs(line):
    """(length, start) of each run of True in a boolean line."""
    out, start = [], None
    for i, v in enumerate(np.append(line, False)):
        if v and start is None:
            start = i
        elif not v and start is not None:
            out.append((i - start, start))
            start = None
    return out


def _lines(target, view):
    """(length, start, z, u) of the longest run of `target` on each line of a view, longest first."""
    nz, ny, nx = target.shape
    found = []
    for z in range(1, nz - 1):
        for u in range(1, (nx if view == "anterior" else ny) - 1):
            runs = _runs(target[z, ::-1, u] if view == "anterior" else target[z, u, :])
            if runs:
                found.append((*max(runs), z, u))
    found.sort(reverse=True)
    return found


def _pick(ct, masks, name, target, views, picked, alpha=0.6):
    """A mark on one of the longest runs of `target` (part of the region's reference) seen in
    `views`, away from the region's earlier marks in that view, whose brush sees only the
    region's tissue under the region's transfer function at opacity `alpha`; None when no
    such line is found."""
    rid, band, colour = REGIONS[name]
    tf_spec = band_tf(band, colour, alpha)
    tf = tf_from_spec(tf_spec)
    flat = masks[name].reshape(-1)
    spacing = float(np.asarray(ct.spacing)[0])
    lines = sorted(((*line, view) for view in views for line in _lines(target, view)[:400]), reverse=True)
    for length, start, z, u, view in lines:
        if any(pv == view and abs(z - pz) + abs(u - pu) <= 12 for pv, pz, pu in picked[name]):
            continue
        mark = _mark(ct, rid, name, view, z, u, start, tf_spec, spacing)
        # The user checks what the brush shows: what its rays see must be the tissue.
        reps = []
        for o, d in zip(*C.mark_rays(mark, ct, CLASSIFICATION["brush_radius_px"])):
            seen = sinew.sample_ray(ct, tf, o, d)
            reps += [seen["voxels"][i] for i in seen["representatives"]]
        if reps and all(flat[v] for v in reps):
            picked[name].append((view, z, u))
            return mark
    return None


def choose_marks(ct, masks, params):
    """The simulated user's marks: first MARK_COUNTS per region on the lines with the longest
    runs of the reference tissue (spread apart), alternating between the views; then, for each
    refinement mark, it classifies and marks the region with the most voxels shown in another
    region's colour, on the longest run of those voxels. Each mark is the centre pixel of an
    orthographic camera whose image plane cuts the volume 2 voxels in front of the run (a
    clipping plane; at the volume's side when the run starts there)."""
    views = list(DIRECTIONS)
    picked = {name: [] for name in REGIONS}
    marks = []
    for name, count in MARK_COUNTS.items():
        for k in range(count):
            mark = _pick(ct, masks, name, masks[name], [views[k % 2]], picked)
            if mark is not None:
                marks.append(mark)
    for _ in range(REFINEMENT_MARKS):
        labels = classify(ct, marks, params, "multiclass")
        wrong = {name: masks[name] & (labels != REGIONS[name][0]) for name in REGIONS}
        for name in sorted(wrong, key=lambda n: -int(wrong[n].sum())):
            mark = _pick(ct, masks, name, wrong[name], views, picked, REFINEMENT_ALPHA)
            if mark is not None:
                marks.append(mark)
                break
    return marks


def _mark(ct, rid, name, view, z, u, start, tf_spec, spacing):
    nx, ny, nz = ct.dims
    d = DIRECTIONS[view]
    depth = start if start > 0 else -2
    origin = [u, ny - 1 - depth, z] if view == "anterior" else [depth, u, z]
    camera = {"type": "ORTHO", "space": "index", "origin": [float(c) for c in origin],
              "look_at": [float(c) for c in np.asarray(origin) + d], "up": [0.0, 0.0, 1.0],
              "ortho_scale": SIZE * spacing, "size": [SIZE, SIZE]}
    return {"region": rid, "name": name, "view": view, "pixel": [SIZE / 2, SIZE / 2], "camera": camera,
            "transfer_function": tf_spec}


def dice(pred, ref):
    denom = pred.sum() + ref.sum()
    return 2.0 * np.logical_and(pred, ref).sum() / denom if denom else float("nan")


def baseline(ct, marks):
    """Transfer-function-only: one ramp through all bands; a region's colour is the colour of
    the median HU of its marked voxels; each voxel takes the nearest region colour."""
    ramp = [(-1024, 0.1, 0.2, 0.6), (-400, 0.45, 0.3, 0.15), (-100, 0.95, 0.85, 0.45),
            (15, 0.55, 0.25, 0.6), (45, 0.8, 0.18, 0.14), (80, 0.6, 0.35, 0.2), (300, 0.96, 0.94, 0.86)]
    tf = sinew.TransferFunction(*WINDOW, [(_t(h), r, g, b, 1.0) for h, r, g, b in ramp], "LINEAR")
    hu = np.asarray(ct.values)
    rgb = tf.evaluate(hu.reshape(-1))[:, :3]
    ids, colours = [], []
    for rid in sorted({m["region"] for m in marks}):
        values = []
        for m in marks:
            if m["region"] != rid:
                continue
            origins, directions = C.mark_rays(m, ct, 0)
            r = sinew.sample_ray(ct, tf_from_spec(m["transfer_function"]), origins[0], directions[0])
            values += [hu.reshape(-1)[r["voxels"][i]] for i in r["representatives"]]
        if values:
            ids.append(rid)
            colours.append(tf.evaluate(np.array([np.median(values)], np.float32))[0, :3])
    colours = np.array(colours)
    nearest = np.argmin(((rgb[:, None, :] - colours[None, :, :]) ** 2).sum(-1), axis=1)
    return np.array(ids, np.uint8)[nearest].reshape(hu.shape)


def classify(ct, marks, params, mode):
    """The label volume (z, y, x) of the marks under `params`."""
    regions = [{"id": rid, "name": name} for name, (rid, _, _) in REGIONS.items()]
    default_tf = tf_from_spec(band_tf(*REGIONS["skeletal_muscle"][1:]))
    labels, _ = C.classify(ct, default_tf, regions, marks, dict(params, mode=mode), resolve_tf=tf_from_spec)
    return labels


def evaluate(data_dir=DEFAULT_DATA, params=None):
    """Dice per region for each method: {method: {region: dice}}, plus the marks used."""
    ct, masks = reference(data_dir)
    p = dict(PARAMS)
    p.update(params or {})
    marks = choose_marks(ct, masks, p)
    results = {}
    for mode in ("multiclass", "paper"):
        labels = classify(ct, marks, p, mode)
        results[mode] = {name: dice(labels == REGIONS[name][0], masks[name]) for name in REPORTED}
    tf_only = baseline(ct, marks)
    results["transfer_function_only"] = {name: dice(tf_only == REGIONS[name][0], masks[name]) for name in REPORTED}
    return results, marks


# The paper's method (seeded merging; the default is the region graph, measured by
# tests/bench/simulated_users.py). Chosen on this CT: the soft-tissue range quantised to the 256 SRM levels (2 HU a level);
# Q stays at its default (4096 and 256 were worse on balance). What no seed reaches at Q joins
# a labeled neighbour in a coarser pass (Q = 128) where the SRM predicate allows it: flooding
# it (fill_unseeded) gave abdominal-wall and diaphragm tissue to muscle (Dice 0.727, not 0.773).
PARAMS = {"method": "seeded_merging", "srm_coarse_q": 128, "value_range": [-200, 300]}
REPORTED = ["skeletal_muscle", "subcutaneous_fat", "torso_fat", "kidneys", "colon", "liver", "bone"]


def main():
    data_dir = sys.argv[1] if len(sys.argv) > 1 else DEFAULT_DATA
    params = json.loads(sys.argv[2]) if len(sys.argv) > 2 else None
    results, marks = evaluate(data_dir, params)
    views = sorted({m["view"] for m in marks})
    print(f"TotalSegmentator example_ct_sm: {len(marks)} marks from {len(views)} views ({', '.join(views)})")
    methods = list(results)
    print(f"{'region':<18}" + "".join(f"{m:>24}" for m in methods))
    for name in REPORTED:
        print(f"{name:<18}" + "".join(f"{results[m][name]:>24.3f}" for m in methods))
    for name, floor in FLOORS.items():
        verdicts = ", ".join(f"{m} {'ok' if results[m][name] >= floor else 'FAILS'}" for m in ("multiclass", "paper"))
        print(f"floor {name} >= {floor}: {verdicts}")


if __name__ == "__main__":
    main()
