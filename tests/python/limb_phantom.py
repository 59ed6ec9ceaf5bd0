"""A generated limb phantom with ground truth, and the marks a user would make on it.

Cross-section along z (1 mm voxels): air, skin (4 mm), subcutaneous fat (6 mm), muscle
with three fat septa, a long bone (cortex and fatty marrow), two vessels. Realistic HU,
Gaussian noise, partial volume by 3x3 supersampling in the slice. Ground-truth classes:
AIR, SKIN, FAT (septa included), MUSCLE, BONE (cortex and marrow), VESSEL (scored as none).
"""
import numpy as np

AIR, SKIN, FAT, MUSCLE, BONE, VESSEL = 1, 2, 3, 4, 5, 6
NAMES = {AIR: "air", SKIN: "skin", FAT: "fat", MUSCLE: "muscle", BONE: "bone"}
HU = {AIR: -1000.0, SKIN: 80.0, FAT: -100.0, MUSCLE: 50.0, BONE: 1300.0, VESSEL: 40.0}
MARROW_HU = -60.0
NOISE_HU = 12.0
DIMS = (96, 96, 48)  # x, y, z
CENTRE = (48.0, 48.0)
BONE_CENTRE = (54.0, 52.0)
BONE_R, MARROW_R = 9.0, 5.5
VESSELS = [((33.0, 58.0), 2.5), ((60.0, 30.0), 2.5)]
SEPTA_DEG = (30.0, 150.0, 270.0)
WINDOW = (-1024.0, 1500.0)


def outer_radius(z):
    return 40.0 + 2.0 * np.sin(z / 15.0)


def _classes(x, y, z):
    """Ground-truth class and HU at continuous positions (arrays)."""
    dx, dy = x - CENTRE[0], (y - CENTRE[1]) / 0.85
    r = np.hypot(dx, dy)
    R = outer_radius(z)
    cls = np.full(x.shape, MUSCLE, np.int32)
    hu = np.full(x.shape, HU[MUSCLE])
    bx, by = x - BONE_CENTRE[0], y - BONE_CENTRE[1]
    rb = np.hypot(bx, by)
    # Fat septa: thin radial sheets from the bone to the subcutaneous fat.
    ang = np.degrees(np.arctan2(by, bx)) % 360.0
    for a in SEPTA_DEG:
        d = np.abs((ang - a + 180.0) % 360.0 - 180.0)
        sheet = (d < 90) & (np.abs(rb * np.sin(np.radians(d))) < 0.8) & (rb > BONE_R)
        cls[sheet], hu[sheet] = FAT, HU[FAT]
    for (vx, vy), vr in VESSELS:
        v = np.hypot(x - vx, y - vy) < vr
        cls[v], hu[v] = VESSEL, HU[VESSEL]
    cortex = rb < BONE_R
    cls[cortex], hu[cortex] = BONE, HU[BONE]
    marrow = rb < MARROW_R
    hu[marrow] = MARROW_HU
    fat = (r > R - 10) & (r <= R - 4)
    cls[fat], hu[fat] = FAT, HU[FAT]
    skin = (r > R - 4) & (r <= R)
    cls[skin], hu[skin] = SKIN, HU[SKIN]
    air = r > R
    cls[air], hu[air] = AIR, HU[AIR]
    return cls, hu


def make_phantom(seed=1):
    """(values (z, y, x) float32 HU, ground truth (z, y, x) int32, index_to_world 4x4)."""
    nx, ny, nz = DIMS
    z, y, x = np.meshgrid(np.arange(nz, dtype=float), np.arange(ny, dtype=float),
                          np.arange(nx, dtype=float), indexing="ij")
    truth, _ = _classes(x, y, z)
    values = np.zeros(truth.shape)
    for sy in (-1 / 3, 0, 1 / 3):  # partial volume: mean HU over 3x3 subsamples
        for sx in (-1 / 3, 0, 1 / 3):
            values += _classes(x + sx, y + sy, z)[1] / 9.0
    values += np.random.default_rng(seed).normal(0.0, NOISE_HU, values.shape)
    affine = np.eye(4)
    affine[:3, 3] = (-48.0, -48.0, 0.0)  # world origin at the limb axis
    return values.astype(np.float32), truth, affine


def _stops(points):
    lo, hi = WINDOW
    return [((hu - lo) / (hi - lo), r, g, b, a) for hu, r, g, b, a in points]


# Three transfer functions a user would switch between (the paper's incremental marking).
SKIN_COLOUR, FAT_COLOUR, MUSCLE_COLOUR, BONE_COLOUR = (0.93, 0.72, 0.6), (0.95, 0.85, 0.45), (0.8, 0.18, 0.14), (0.96, 0.94, 0.86)
AIR_COLOUR = (0.1, 0.2, 0.6)
TRANSFER_FUNCTIONS = {
    "surface": {"window": list(WINDOW), "interpolation": "LINEAR", "stops": _stops([
        (-1024, *AIR_COLOUR, 0.02), (-900, *AIR_COLOUR, 0.02), (-700, 0, 0, 0, 0), (-400, *SKIN_COLOUR, 0),
        (-250, *SKIN_COLOUR, 0.95), (1500, *SKIN_COLOUR, 0.95)])},
    "fat": {"window": list(WINDOW), "interpolation": "LINEAR", "stops": _stops([
        (-1024, 0, 0, 0, 0), (-200, *FAT_COLOUR, 0), (-160, *FAT_COLOUR, 0.15), (-40, *FAT_COLOUR, 0.15),
        (-20, *FAT_COLOUR, 0), (1500, *FAT_COLOUR, 0)])},
    "muscle": {"window": list(WINDOW), "interpolation": "LINEAR", "stops": _stops([
        (-1024, 0, 0, 0, 0), (30, *MUSCLE_COLOUR, 0), (36, *MUSCLE_COLOUR, 0.4), (58, *MUSCLE_COLOUR, 0.4),
        (63, *MUSCLE_COLOUR, 0), (1500, *MUSCLE_COLOUR, 0)])},
    "bone": {"window": list(WINDOW), "interpolation": "LINEAR", "stops": _stops([
        (-1024, 0, 0, 0, 0), (250, *BONE_COLOUR, 0), (400, *BONE_COLOUR, 0.8), (1500, *BONE_COLOUR, 0.8)])},
}

REGIONS = [{"id": AIR, "name": "air"}, {"id": SKIN, "name": "skin"}, {"id": FAT, "name": "fat"},
           {"id": MUSCLE, "name": "muscle"}, {"id": BONE, "name": "bone"}]


def cameras():
    """Two views (world, mm): from the front (-y) and from the side (+x)."""
    common = {"type": "PERSP", "look_at": [0, 0, 24], "up": [0, 0, 1], "fov_deg": 30, "size": [400, 400]}
    return {"front": dict(common, origin=[0, -300, 24]), "side": dict(common, origin=[300, 0, 24])}


def project(camera, point):
    """The pixel a world point appears at (the inverse of the session camera model)."""
    o, t, up = (np.asarray(camera[k], float) for k in ("origin", "look_at", "up"))
    f = (t - o) / np.linalg.norm(t - o)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    v = np.asarray(point, float) - o
    s = np.tan(np.radians(camera["fov_deg"]) / 2)
    w, h = camera["size"]
    half = max(w, h) / 2
    return [w / 2 + (v @ r) / (v @ f) / s * half, h / 2 - (v @ u) / (v @ f) / s * half]


def marks():
    """Ten marks from two views: two per region, each under the transfer function that shows it."""
    cams = cameras()
    out = []

    def mark(region, view, point_index, tf):
        # point_index: a point in index space (x, y, z); world = index - (48, 48, 0).
        world = np.asarray(point_index, float) - np.array([48.0, 48.0, 0.0])
        cam = cams[view]
        out.append({"region": region, "pixel": project(cam, world), "camera": cam,
                    "transfer_function": TRANSFER_FUNCTIONS[tf]})

    R = outer_radius(24)
    mark(SKIN, "front", (48, 48, 16), "surface")
    mark(SKIN, "side", (48, 48, 32), "surface")
    mark(AIR, "front", (48 + R + 5, 48, 20), "surface")
    mark(AIR, "side", (48, 48 - 0.85 * R - 5, 28), "surface")
    mark(FAT, "front", (48 + R - 6, 48, 24), "fat")
    mark(FAT, "side", (48, 48 - 0.85 * (R - 6), 20), "fat")
    mark(MUSCLE, "front", (33, 48, 24), "muscle")
    mark(MUSCLE, "side", (48, 40, 30), "muscle")
    mark(BONE, "front", (BONE_CENTRE[0], 48, 24), "bone")
    mark(BONE, "side", (48, BONE_CENTRE[1], 18), "bone")
    return out


def dice(pred, truth, cls):
    p, t = pred == cls, truth == cls
    denom = p.sum() + t.sum()
    return 2.0 * np.logical_and(p, t).sum() / denom if denom else float("nan")
