"""Randomised simulated users classifying real CTs and the limb phantom at default settings.

Issue 11's benchmark. Each user is drawn from a seed: two or three views (front, side, top;
orthographic or perspective; an orthographic view may cut the volume at a clipping plane, as a
user clips the viewport to look inside), a brush radius of 1 to 6 px, and a handful of transfer
functions from the shipped presets and general ramps (soft tissue, skin, a ramp that shows air,
a bone ramp, a fat ramp). The user clicks wherever a tissue is plainly what the viewer sees: a
pixel whose composited colour comes mostly (>= PLAIN of its opacity) from one tissue, in a patch
of such pixels. Which tissue the user believes it is comes from the reference labels at the
first opaque sample (accumulated opacity 0.5) of the pixel's ray; the classifier never sees the
reference. Then one round of corrections: the user looks at the result where it shows at the
same pixels and clicks the tissue where it is visibly wrong. At most MAX_CLICKS clicks.

Scores are Dice per region against the references in ../shared/data/totalseg_abdomen
(see its SOURCE.md): `example_ct_sm` with TotalSegmentator's organs and tissue types,
`example_ct` with the manually checked `example_seg_fast_force_split` (only the voxels it
labels are scored, fat = -190..-30 HU outside every labeled structure), and the limb phantom.
Methods: the default classification, the paper's method (harmonic classifier in RGB space,
seeded region merging), a transfer-function-only baseline (each voxel takes the clicked region
whose clicked HU median is nearest), scikit-image's random_walker seeded with the voxels the
clicks label (method random_walker; slow, run it on few users), an HU-threshold oracle (bands
from the reference), and the default with every tenth click naming a wrong region (method
wrong_clicks: its cost against the same user's correct clicks is printed).

Usage: python3 tests/bench/simulated_users.py [--users N] [--datasets a,b] [--methods m,n]
       [--out FILE.json]      (SINEW_ADDON_DIR=BUILD/addon; build/addon by default)
Writes JSON with every user's Dice per region before and after the corrections, and prints the
table of means and worst users.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.environ.get("SINEW_ADDON_DIR") or os.path.join(ROOT, "build", "addon"))
sys.path.insert(0, os.path.join(ROOT, "tests", "python"))

import limb_phantom as P  # noqa: E402
import sinew  # noqa: E402
from sinew import classification as C  # noqa: E402
from sinew.presets import PRESETS  # noqa: E402

DATA = os.path.join(os.path.dirname(ROOT), "shared", "data", "totalseg_abdomen")
WINDOW = (-1024.0, 1500.0)
IMAGE = 160          # pixels of the larger image side
PLAIN = 0.6          # share of a pixel's opacity that one tissue must carry to be plainly seen
PATCH = 2            # the user clicks inside a patch of plain pixels of this radius
MIN_OPACITY = 0.3    # a pixel this transparent shows nothing plainly
MAX_CLICKS = 40
FIRST_CLICKS = (2, 4)   # clicks per region before the result is seen
CORRECTIONS = (6, 12)   # clicks of the correction round
WRONG_EVERY = 10        # method wrong_clicks: every tenth click names a wrong region
CLIP_DEEPER = (0.2, 0.4, 0.6, 0.7, 0.8)  # clipping depths a user tries to find a hidden organ


# ---- transfer functions: the shipped presets and general ramps ------------------------------
def _ramp(points):
    lo, hi = WINDOW
    return {"window": list(WINDOW), "interpolation": "LINEAR",
            "stops": [[(h - lo) / (hi - lo), r, g, b, a] for h, r, g, b, a in points]}


FAT, MUSCLE, BONE, AIR, SKIN = (0.95, 0.85, 0.45), (0.8, 0.18, 0.14), (0.96, 0.94, 0.86), (0.3, 0.5, 0.9), (0.93, 0.72, 0.6)
ORGAN = (0.6, 0.35, 0.2)
# The presets the floors were measured with (later presets would change the mixed users' draws).
RAMPS = {name: {k: PRESETS[name][k] for k in ("window", "interpolation", "stops")}
         for name in ("ct_skin", "ct_muscle", "ct_bone", "ct_skin_muscle_bone")}
RAMPS.update({
    # What a user builds by hand: fat yellow and faint, soft tissue red, bone white.
    "soft_tissue": _ramp([(-1024, 0, 0, 0, 0), (-250, *FAT, 0), (-120, *FAT, 0.03), (-40, *FAT, 0.03),
                          (0, *MUSCLE, 0.25), (80, *MUSCLE, 0.3), (200, *BONE, 0.6), (1500, *BONE, 0.9)]),
    # Organs brighter than muscle stand out (liver, kidney in a non-contrast CT).
    "organs": _ramp([(-1024, 0, 0, 0, 0), (-50, *FAT, 0), (20, *MUSCLE, 0.2), (45, *ORGAN, 0.6),
                     (120, *ORGAN, 0.6), (250, *BONE, 0.9), (1500, *BONE, 1.0)]),
    "fat": _ramp([(-1024, 0, 0, 0, 0), (-220, *FAT, 0), (-150, *FAT, 0.4), (-50, *FAT, 0.4), (-10, *MUSCLE, 0.05),
                  (1500, *MUSCLE, 0.05)]),
    # Air shown: everything below about -600 HU faintly blue, the body surface skin-coloured.
    "air": _ramp([(-1024, *AIR, 0.03), (-700, *AIR, 0.03), (-500, *SKIN, 0), (-300, *SKIN, 0.8), (1500, *SKIN, 0.8)]),
})


def tf_native(spec):
    return sinew.TransferFunction(spec["window"][0], spec["window"][1], [tuple(s) for s in spec["stops"]],
                                  spec["interpolation"])


# ---- datasets: volume, the user's regions, what each voxel is believed to be, scoring -------
class Dataset:
    """volume; regions [{id, name}]; belief (z, y, x) region id a user would name (0: nothing
    a user would name); scored {name: (reference mask, domain mask or None, region id)}."""


# Structures no user names when clicking these CTs: the lungs (no tissue of interest), and the
# great vessels and the spinal cord, which in these non-contrast scans have the values of the
# organs and muscles around them (a user sees liver where the reference says portal vein).
UNSEEN = list(range(10, 15)) + [52, 63, 64, 65, 66, 67, 68, 79]


def _read(name):
    return sinew.read_volume(os.path.join(DATA, name))


def _ids(seg, ids):
    return np.isin(seg, list(ids))


def dataset_ct_sm(labeled_only=False):
    """labeled_only: scored as example_ct is, only where the references label something (and
    in the air). They leave 22 % of the body unlabeled (55,531 voxels): the skin (a shell 1-2
    voxels deep, -440..+56 HU), which no region here names, so every classifier gives it to one
    of the scored ones, and tissue between the organs."""
    ct = _read("raw/example_ct_sm.nhdr")
    seg = np.asarray(_read("raw/example_seg.nhdr").values).astype(int)
    tissue = np.asarray(_read("raw/example_tissue_types.nhdr").values).astype(int)
    hu = np.asarray(ct.values)
    names = ["air", "subcutaneous_fat", "torso_fat", "skeletal_muscle", "bone", "liver", "kidney", "other"]
    rid = {n: i + 1 for i, n in enumerate(names)}
    ref = {"liver": _ids(seg, [5]), "kidney": _ids(seg, [2, 3]),
           "bone": _ids(seg, list(range(25, 51)) + list(range(92, 117))),
           "skeletal_muscle": (tissue == 3) | _ids(seg, range(80, 90)),
           "subcutaneous_fat": tissue == 1, "torso_fat": tissue == 2}
    belief = np.zeros(hu.shape, np.uint8)
    belief[(seg > 0) & ~_ids(seg, UNSEEN)] = rid["other"]
    for n in ("subcutaneous_fat", "torso_fat", "skeletal_muscle", "bone", "liver", "kidney"):
        belief[ref[n]] = rid[n]
    belief[(seg == 0) & (tissue == 0) & (hu < -850)] = rid["air"]
    d = Dataset()
    d.name, d.volume, d.hu = "example_ct_sm_labeled" if labeled_only else "example_ct_sm", ct, hu
    d.regions = [{"id": rid[n], "name": n} for n in names]
    d.belief = belief
    domain = (seg > 0) | (tissue > 0) | (hu < -850) if labeled_only else None
    d.scored = {n: (ref[n], domain, rid[n]) for n in ("skeletal_muscle", "subcutaneous_fat", "torso_fat", "bone",
                                                     "liver", "kidney")}
    d.body = (seg > 0) | (tissue > 0) | (hu > -500)
    d.ramps = {}
    return d


def dataset_ct():
    ct = _read("example_ct.nii.gz")
    seg = np.asarray(_read("example_seg_fast_force_split.nii.gz").values).astype(int)
    hu = np.asarray(ct.values)
    names = ["air", "fat", "muscle", "bone", "liver", "kidney", "other"]
    rid = {n: i + 1 for i, n in enumerate(names)}
    fat = (seg == 0) & (hu >= -190) & (hu <= -30)
    ref = {"muscle": _ids(seg, range(80, 90)), "liver": _ids(seg, [5]), "kidney": _ids(seg, [2, 3, 23, 24]),
           "bone": _ids(seg, list(range(25, 51)) + list(range(69, 79)) + list(range(91, 117))), "fat": fat}
    belief = np.zeros(hu.shape, np.uint8)
    belief[(seg > 0) & ~_ids(seg, UNSEEN)] = rid["other"]
    for n in ("muscle", "bone", "liver", "kidney", "fat"):
        belief[ref[n]] = rid[n]
    belief[(seg == 0) & (hu < -850)] = rid["air"]
    domain = (seg > 0) | fat  # only the voxels the reference labels (and the fat) are scored
    d = Dataset()
    d.name, d.volume, d.hu = "example_ct", ct, hu
    d.regions = [{"id": rid[n], "name": n} for n in names]
    d.belief = belief
    d.scored = {n: (ref[n], domain, rid[n]) for n in ("muscle", "fat", "bone", "liver", "kidney")}
    d.body = (seg > 0) | (hu > -500)
    d.ramps = {}
    return d


def dataset_limb():
    values, truth, affine = P.make_phantom()
    d = Dataset()
    d.name, d.volume, d.hu = "limb_phantom", sinew.Volume(values, affine, "HU"), values
    d.regions = P.REGIONS
    d.belief = np.where(truth == P.VESSEL, 0, truth).astype(np.uint8)
    d.scored = {n: (truth == c, None, c) for c, n in P.NAMES.items()}
    d.body = truth != P.AIR
    # The phantom's skin is denser than its muscle: the user also has the phantom's own ramps.
    d.ramps = {f"limb_{k}": v for k, v in P.TRANSFER_FUNCTIONS.items()}
    return d


DATASETS = {"example_ct_sm": dataset_ct_sm, "example_ct_sm_labeled": lambda: dataset_ct_sm(labeled_only=True),
            "example_ct": dataset_ct, "limb_phantom": dataset_limb}


# ---- views and what the viewer sees -----------------------------------------------------------
def camera(volume, view, kind, cut):
    """A session camera looking at the volume from `view` (front: from anterior, side: from the
    patient's right, top: from superior); `cut` in [0, 1): an orthographic view whose image plane
    (the clipping plane) lies that far into the volume along the view."""
    A = np.asarray(volume.index_to_world)
    dims = np.asarray(volume.dims, float)
    corners = np.array([[i, j, k] for i in (0, dims[0] - 1) for j in (0, dims[1] - 1) for k in (0, dims[2] - 1)])
    world = corners @ A[:3, :3].T + A[:3, 3]
    centre, half = world.mean(0), (world.max(0) - world.min(0)) / 2
    axis, up = {"front": (np.array([0, 1.0, 0]), [0, 0, 1.0]), "side": (np.array([-1.0, 0, 0]), [0, 0, 1.0]),
                "top": (np.array([0, 0, 1.0]), [0, 1.0, 0])}[view]
    extent = 2.2 * float(np.linalg.norm(half))
    size = [IMAGE, IMAGE]
    if kind == "ORTHO":
        depth = float(np.abs(half @ axis))
        origin = centre + axis * (depth * (1 - 2 * cut) if cut > 0 else 3 * extent)
        return {"type": "ORTHO", "origin": list(origin), "look_at": list(origin - axis), "up": up,
                "ortho_scale": 1.05 * extent / 1.1, "size": size}
    fov = 30.0
    dist = 0.5 * extent / np.tan(np.radians(fov / 2)) * 1.1
    return {"type": "PERSP", "origin": list(centre + axis * dist), "look_at": list(centre), "up": up,
            "fov_deg": fov, "size": size}


def pixel_rays(cam):
    """World rays of every pixel centre (the session's camera model, sinew.camera_rays)."""
    w, h = cam["size"]
    o, t, up = (np.asarray(cam[k], float) for k in ("origin", "look_at", "up"))
    f = (t - o) / np.linalg.norm(t - o)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    half = max(w, h) / 2
    py, px = np.mgrid[0:h, 0:w] + 0.5
    x, y = (px - w / 2) / half, (h / 2 - py) / half
    if cam["type"] == "PERSP":
        s = np.tan(np.radians(cam["fov_deg"]) / 2)
        d = f + s * (x[..., None] * r + y[..., None] * u)
        return np.broadcast_to(o, d.shape), d / np.linalg.norm(d, axis=-1, keepdims=True)
    s = cam["ortho_scale"] / 2
    return o + s * (x[..., None] * r + y[..., None] * u), np.broadcast_to(f, (h, w, 3))


def render(volume, belief, tf, cam, regions):
    """What the viewer sees per pixel: for each region, the share of the pixel's opacity its
    voxels carry (front-to-back compositing, nearest voxels, step 0.5 voxel), the accumulated
    opacity, and the voxel of the first opaque sample (accumulated opacity 0.5; -1: none)."""
    A = np.asarray(volume.index_to_world)
    Ainv = np.linalg.inv(A[:3, :3])
    o, d = pixel_rays(cam)
    o = (o.reshape(-1, 3) - A[:3, 3]) @ Ainv.T
    d = d.reshape(-1, 3) @ Ainv.T
    dn = d / np.linalg.norm(d, axis=1, keepdims=True)
    dims = np.asarray(volume.dims, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (-0.5 - o) / dn, (dims - 0.5 - o) / dn
    t0 = np.nan_to_num(np.max(np.minimum(ta, tb), 1), nan=-np.inf).clip(0)
    t1 = np.nan_to_num(np.min(np.maximum(ta, tb), 1), nan=np.inf)
    n = len(o)
    flat_b = belief.reshape(-1)
    rgba = tf.evaluate(np.asarray(volume.values).reshape(-1))  # per voxel colour and opacity
    alpha = 1.0 - (1.0 - rgba[:, 3]) ** 0.5  # step correction (half a voxel)
    acc = np.zeros(n)
    share = np.zeros((len(regions) + 1, n))
    first = np.full(n, -1, np.int64)
    nx, ny, nz = volume.dims
    span = np.subtract(t1, t0, out=np.zeros(n), where=t1 > t0)
    steps = int(np.ceil(span.max() / 0.5))
    for s in range(steps):
        t = t0 + (s + 0.5) * 0.5
        live = (t < t1) & (acc < 0.99)
        if not live.any():
            break
        p = np.rint(o[live] + t[live, None] * dn[live]).astype(np.int64)
        p[:, 0] = p[:, 0].clip(0, nx - 1)
        p[:, 1] = p[:, 1].clip(0, ny - 1)
        p[:, 2] = p[:, 2].clip(0, nz - 1)
        v = p[:, 0] + nx * (p[:, 1] + ny * p[:, 2])
        idx = np.flatnonzero(live)
        w = (1 - acc[idx]) * alpha[v]
        np.add.at(share, (flat_b[v], idx), w)
        before = acc[idx]
        acc[idx] += w
        crossed = (before < 0.5) & (acc[idx] >= 0.5)
        first[idx[crossed]] = v[crossed]
    h, wd = cam["size"][1], cam["size"][0]
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(acc > 0, share / acc, 0)
    return share.reshape(-1, h, wd), acc.reshape(h, wd), first.reshape(h, wd)


def _erode(mask, r):
    out = mask.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            if dx * dx + dy * dy <= r * r:
                out &= np.roll(np.roll(mask, dy, 0), dx, 1)
    return out


class View:
    def __init__(self, data, key, tf_name):
        (view, kind, cut) = key
        self.cam = camera(data.volume, view, kind, cut)
        self.tf_name = tf_name
        self.tf_spec = {**RAMPS, **data.ramps}[tf_name]
        share, acc, first = render(data.volume, data.belief, tf_native(self.tf_spec), self.cam, data.regions)
        self.first = first
        seen = np.where(first >= 0, data.belief.reshape(-1)[first.clip(0)], 0).astype(int)
        plain = (acc >= MIN_OPACITY) & (seen > 0) & (np.take_along_axis(share, seen[None], 0)[0] >= PLAIN)
        self.seen = np.where(plain, seen, 0)
        # Per region: pixels inside a patch where it is plainly seen.
        self.clickable = {r["id"]: _erode(self.seen == r["id"], PATCH) for r in data.regions}


_VIEWS = {}


def view(data, key, tf_name):
    k = (data.name, key, tf_name)
    if k not in _VIEWS:
        _VIEWS[k] = View(data, key, tf_name)
    return _VIEWS[k]


# ---- the users ----------------------------------------------------------------------------------
PROTOCOLS = {
    # The user: front and side, orthographic (each may be clipped), the default brush,
    # general ramps.
    "front_side": {"views": [("front", "ORTHO", 0), ("side", "ORTHO", 0)], "cuts": True, "brush": [3],
                   "ramps": ["soft_tissue", "organs", "air", "fat", "ct_bone"]},
    # Anything: two or three views of front/side/top, either camera, clipping planes, brush 1-6 px,
    # presets and general ramps.
    "mixed": {"views": None, "cuts": True, "brush": [1, 2, 3, 4, 5, 6], "ramps": list(RAMPS)},
}


def draw_user(rng, protocol, data):
    p = PROTOCOLS[protocol]
    if p["views"] is not None:
        views = [(name, kind, float(rng.choice([0.0, 0.3, 0.5])) if p["cuts"] else 0.0)
                 for name, kind, _ in p["views"]]
    else:
        names = list(rng.permutation(["front", "side", "top"])[: rng.integers(2, 4)])
        views = []
        for name in names:
            kind = str(rng.choice(["ORTHO", "PERSP"]))
            cut = float(rng.choice([0.0, 0.3, 0.5])) if kind == "ORTHO" and p["cuts"] else 0.0
            views.append((str(name), kind, cut))
    pool = p["ramps"] + list(data.ramps)
    ramps = list(rng.permutation(pool)[: rng.integers(3, len(pool) + 1)])
    return {"views": views, "ramps": [str(r) for r in ramps], "brush": int(rng.choice(p["brush"]))}


def _click(rng, v, mask, taken):
    ys, xs = np.nonzero(mask)
    if len(ys) == 0:
        return None
    for i in rng.permutation(len(ys))[:50]:
        y, x = int(ys[i]), int(xs[i])
        if all(abs(y - ty) + abs(x - tx) > 8 for ty, tx in taken.get(id(v), [])):
            taken.setdefault(id(v), []).append((y, x))
            return [x + 0.5, y + 0.5]
    return None


def _mark(v, region, pixel, brush):
    return {"region": int(region), "pixel": pixel, "camera": v.cam, "transfer_function": v.tf_spec,
            "brush_radius_px": brush}


def first_clicks(rng, data, user, protocol):
    # A tissue no chosen ramp shows plainly: the user switches to another ramp of the pool
    # that does (the user guide's advice), in random order; still hidden (an organ inside the
    # body), the user clips one of the views deeper until it shows (the user guide again).
    pool = PROTOCOLS[protocol]["ramps"] + list(data.ramps)
    for r in [r["id"] for r in data.regions]:
        if any(view(data, k, t).clickable[r].any() for k in user["views"] for t in user["ramps"]):
            continue
        for t in rng.permutation([t for t in pool if t not in user["ramps"]]):
            if any(view(data, k, str(t)).clickable[r].any() for k in user["views"]):
                user["ramps"].append(str(t))
                break
        else:
            names = sorted({k[0] for k in user["views"]})
            clipped = [(str(n), "ORTHO", float(c)) for n in rng.permutation(names) for c in CLIP_DEEPER]
            found = next((k for k in clipped if any(view(data, k, t).clickable[r].any() for t in user["ramps"])), None)
            if found is not None:
                user["views"].append(found)
    views = [view(data, k, t) for k in user["views"] for t in user["ramps"]]
    marks, taken = [], {}
    for r in rng.permutation([r["id"] for r in data.regions]):
        where = [v for v in views if v.clickable[r].any()]
        for _ in range(int(rng.integers(*FIRST_CLICKS, endpoint=True)) if where else 0):
            v = where[rng.integers(len(where))]
            px = _click(rng, v, v.clickable[r], taken)
            if px is not None:
                marks.append(_mark(v, r, px, user["brush"]))
    return marks[: MAX_CLICKS - CORRECTIONS[1]], taken


def corrections(rng, data, user, labels, taken, budget):
    """Clicks where the result shown at the user's pixels is visibly wrong: the region whose
    plainly seen pixels are most often shown as another one first."""
    views = [view(data, k, t) for k in user["views"] for t in user["ramps"]]
    flat = labels.reshape(-1)
    wrong = []
    for v in views:
        shown = np.where(v.first >= 0, flat[v.first.clip(0)], 0)
        for r in v.clickable:
            m = v.clickable[r] & (shown != r)
            if m.sum() >= 3:
                wrong.append((int(m.sum()), r, v, m))
    wrong.sort(key=lambda w: -w[0])
    marks = []
    for count, r, v, m in (wrong * budget)[: 4 * budget]:
        if len(marks) >= budget:
            break
        px = _click(rng, v, m, taken)
        if px is not None:
            marks.append(_mark(v, r, px, user["brush"]))
    return marks


# ---- methods ------------------------------------------------------------------------------------
def classify(data, marks, method):
    default_tf = tf_native(PRESETS["ct_muscle"])
    if method == "default":
        labels, report = C.classify(data.volume, default_tf, data.regions, marks, {}, resolve_tf=tf_native)
    elif method == "paper":
        labels, report = C.classify(data.volume, default_tf, data.regions, marks, PAPER, resolve_tf=tf_native)
    elif method == "wrong_clicks":
        labels, report = C.classify(data.volume, default_tf, data.regions, with_wrong_clicks(marks), {},
                                    resolve_tf=tf_native)
    elif method == "transfer_function_only":
        labels, report = tf_only(data, marks), {}
    elif method == "random_walker":
        labels, report = skimage_random_walker(data, marks), {}
    else:
        raise ValueError(method)
    return labels, report


def with_wrong_clicks(marks):
    """The same clicks, every tenth (the 10th, 20th, ...) naming another of the clicked regions
    (drawn from the click's index, so the same user makes the same mistakes)."""
    clicked = sorted({m["region"] for m in marks})
    out = list(marks)
    for i in range(WRONG_EVERY - 1, len(out), WRONG_EVERY):
        others = [r for r in clicked if r != out[i]["region"]]
        out[i] = {**out[i], "region": int(np.random.default_rng(i).choice(others))}
    return out


# The paper's method (harmonic classifier in RGB space, seeded region merging) at its defaults.
PAPER = {"method": "seeded_merging"}


def tf_only(data, marks):
    """Each voxel takes the region whose clicked voxels' median HU is nearest (the clicked
    voxels: the first opaque sample of each mark's pixel, what the user points at)."""
    hu = data.hu.reshape(-1)
    med = {}
    for m in marks:
        v = view_of_mark(data, m)
        x, y = int(m["pixel"][0]), int(m["pixel"][1])
        if v is not None and v.first[y, x] >= 0:
            med.setdefault(m["region"], []).append(hu[v.first[y, x]])
    ids = sorted(med)
    centres = np.array([np.median(med[i]) for i in ids])
    return np.array(ids, np.uint8)[np.argmin(np.abs(hu[:, None] - centres[None]), 1)].reshape(data.hu.shape)


def skimage_random_walker(data, marks):
    """scikit-image's random_walker (mode cg_j, beta 130, values scaled from the CT window to
    [0, 1] as in compare_random_walker.py) seeded with the voxels the clicks label (each brush
    ray's visible samples, the samples the default's votes come from; a later click wins)."""
    from skimage.segmentation import random_walker

    markers = np.zeros(data.hu.shape, np.int32)
    flat = markers.reshape(-1)
    for m in marks:
        tf = tf_native(m["transfer_function"])
        for o, d in zip(*C.mark_rays(m, data.volume, m["brush_radius_px"])):
            r = sinew.sample_ray(data.volume, tf, o, d)
            flat[[r["voxels"][i] for i in r["visible"]]] = m["region"]
    scaled = (np.clip(data.hu, *WINDOW) - WINDOW[0]) / (WINDOW[1] - WINDOW[0])
    return random_walker(scaled, markers, beta=130, mode="cg_j").astype(np.uint8)


def view_of_mark(data, mark):
    for (name, key, tf_name), v in _VIEWS.items():
        if name == data.name and v.cam is mark["camera"] and v.tf_spec is mark["transfer_function"]:
            return v
    return None


def oracle(data):
    """HU-threshold oracle: per scored region the HU band [5th, 95th percentile] of its reference
    voxels; each voxel takes the region whose band centre is nearest among those containing it."""
    hu = data.hu
    out = {}
    for name, (ref, domain, rid) in data.scored.items():
        lo, hi = np.percentile(hu[ref], [5, 95])
        pred = (hu >= lo) & (hu <= hi)
        out[name] = dice(pred, ref, domain)
    return out


def dice(pred, ref, domain=None):
    if domain is not None:
        pred = pred & domain
    denom = pred.sum() + ref.sum()
    return float(2.0 * np.logical_and(pred, ref).sum() / denom) if denom else float("nan")


def score(data, labels):
    s = {n: dice(labels == rid, ref, dom) for n, (ref, dom, rid) in data.scored.items()}
    s["_unclassified_body"] = float(((labels == 0) & data.body).sum() / data.body.sum())
    return s


def run_user(data, protocol, seed, methods):
    rng = np.random.default_rng(seed)
    user = draw_user(rng, protocol, data)
    marks, taken = first_clicks(rng, data, user, protocol)
    out = {"seed": seed, "protocol": protocol, "user": user, "clicks_first": len(marks)}
    labels, _ = classify(data, marks, "default")
    budget = min(int(rng.integers(*CORRECTIONS, endpoint=True)), MAX_CLICKS - len(marks))
    more = corrections(rng, data, user, labels, taken, budget)
    out["clicks_corrections"] = len(more)
    for method in methods:
        res = {}
        for stage, ms in (("before", marks), ("after", marks + more)):
            t = time.perf_counter()
            labels, report = classify(data, ms, method)
            res[stage] = score(data, labels)
            res[stage]["_seconds"] = time.perf_counter() - t
        out[method] = res
    return out


def summarise(results, methods):
    table = {}
    for dname, users in results.items():
        for protocol in sorted({u["protocol"] for u in users}):
            us = [u for u in users if u["protocol"] == protocol]
            for method in methods:
                for stage in ("before", "after"):
                    rows = {}
                    for region in us[0][method][stage]:
                        vals = np.array([u[method][stage][region] for u in us], float)
                        rows[region] = {"mean": float(np.nanmean(vals)), "worst": float(np.nanmin(vals))}
                    for region in rows:
                        if region.startswith("_"):
                            continue
                        if stage == "after":
                            drop = [u[method]["after"][region] - u[method]["before"][region] for u in us]
                            rows[region]["worst_change"] = float(np.nanmin(drop))
                        if method == "wrong_clicks" and "default" in methods:
                            # What the wrong clicks cost against the same user's correct ones.
                            cost = np.array([u["default"][stage][region] - u[method][stage][region] for u in us])
                            rows[region]["cost_mean"] = float(np.nanmean(cost))
                            rows[region]["cost_worst"] = float(np.nanmax(cost))
                    table.setdefault(dname, {}).setdefault(protocol, {}).setdefault(method, {})[stage] = rows
    return table


def print_table(table, oracles):
    for dname, protos in table.items():
        print(f"\n== {dname}   (HU-threshold oracle: " +
              ", ".join(f"{k} {v:.2f}" for k, v in oracles[dname].items()) + ")")
        for protocol, methods in protos.items():
            for method, stages in methods.items():
                regions = [r for r in stages["before"] if not r.startswith("_")]
                print(f"-- {protocol} / {method}: " + "  ".join(f"{r[:12]:>12}" for r in regions) +
                      "   unclass.body  seconds")
                for stage, rows in stages.items():
                    for k in ("mean", "worst"):
                        print(f"   {stage:>6} {k:<5}        " + "  ".join(f"{rows[r][k]:12.3f}" for r in regions) +
                              f"   {rows['_unclassified_body'][k if k == 'mean' else 'mean']:10.3f}"
                              f"  {rows['_seconds']['mean']:7.2f}")
                print("   worst change by the corrections " +
                      "  ".join(f"{stages['after'][r]['worst_change']:12.3f}" for r in regions))
                if "cost_mean" in stages["after"][regions[0]]:
                    for stage in stages:
                        print(f"   cost of the wrong clicks, {stage:>6} (mean / worst) " +
                              "  ".join(f"{stages[stage][r]['cost_mean']:5.3f}/{stages[stage][r]['cost_worst']:5.3f}"
                                        for r in regions))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--users", type=int, default=20)
    ap.add_argument("--datasets", default="limb_phantom,example_ct_sm,example_ct_sm_labeled,example_ct")
    ap.add_argument("--protocols", default="front_side,mixed")
    ap.add_argument("--methods", default="default,paper,transfer_function_only")
    ap.add_argument("--out", default=os.path.join(ROOT, "build", "bench", "simulated_users.json"))
    args = ap.parse_args()
    methods = args.methods.split(",")
    results, oracles = {}, {}
    t0 = time.perf_counter()
    for dname in args.datasets.split(","):
        data = DATASETS[dname]()
        oracles[dname] = oracle(data)
        results[dname] = [run_user(data, protocol, seed, methods)
                          for protocol in args.protocols.split(",") for seed in range(args.users)]
        print(f"{dname}: {len(results[dname])} users, {time.perf_counter() - t0:.0f} s", flush=True)
    table = summarise(results, methods)
    print_table(table, oracles)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"machine": os.uname().nodename, "cpus": os.cpu_count(), "table": table, "oracle": oracles,
                   "users": results}, f, indent=1)
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
