"""Seeded region merging against scikit-image's random_walker (mode cg_j), same seeds.

On ../shared/data/vhf_lower_limb/vhf_legs_2mm (134x118x250, 3.95 M voxels) with four labels
(air, fat, muscle, bone) seeded at 4,000 random voxels by HU range. Prints both times, the
speed ratio, peak memory growth and how well the two label volumes agree. random_walker
takes about two minutes here, so this is not part of the default test run:

    python3 tests/bench/compare_random_walker.py   (SINEW_ADDON_DIR=BUILD/addon; build/addon by default)
"""
import os
import resource
import sys
import json
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.environ.get("SINEW_ADDON_DIR")
                or os.path.join(os.path.dirname(os.path.dirname(HERE)), "build", "addon"))

import sinew  # noqa: E402
from skimage.segmentation import random_walker  # noqa: E402

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(HERE))), "shared", "data",
                    "vhf_lower_limb", "vhf_legs_2mm.nhdr")


def peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def hu_seeds(hu, count=4000, seed=5):
    rng = np.random.default_rng(seed)
    voxels = rng.choice(hu.size, size=count, replace=False)
    v = hu.reshape(-1)[voxels]
    regions = np.where(v < -400, 1, np.where(v < -30, 2, np.where(v < 150, 3, 4)))
    return voxels, regions


def main(out_path=None):
    volume = sinew.read_volume(DATA)
    hu = np.asarray(volume.values)
    voxels, regions = hu_seeds(hu)
    print(f"{DATA}: {volume.dims[0]}x{volume.dims[1]}x{volume.dims[2]} = {hu.size / 1e6:.2f} M voxels, "
          f"{len(voxels)} seeds, labels {sorted(set(regions.tolist()))}")

    rss0 = peak_rss_mb()
    t0 = time.perf_counter()
    ours = sinew.region_merging(volume, voxels.tolist(), regions.tolist(), fill_unseeded=True,
                                value_range=[-1024.0, 1500.0])
    t_ours = time.perf_counter() - t0
    rss1 = peak_rss_mb()

    markers = np.zeros(hu.shape, np.int32)
    markers.reshape(-1)[voxels] = regions
    data = (np.clip(hu, -1024, 1500) + 1024) / 2524.0
    t0 = time.perf_counter()
    theirs = random_walker(data, markers, beta=130, mode="cg_j")
    t_theirs = time.perf_counter() - t0
    rss2 = peak_rss_mb()

    agree = float(np.mean(ours == theirs))
    print(f"seeded SRM (sinew):        {t_ours:8.2f} s   peak RSS growth {rss1 - rss0:8.0f} MB")
    print(f"random_walker (cg_j):      {t_theirs:8.2f} s   peak RSS growth {rss2 - rss1:8.0f} MB")
    print(f"speed ratio:               {t_theirs / t_ours:8.1f} x")
    print(f"voxel agreement:           {agree:8.3f}")
    dice = {}
    for r, name in zip(range(1, 5), ("air", "fat", "muscle", "bone")):
        a, b = ours == r, theirs == r
        d = dice[name] = float(2 * np.logical_and(a, b).sum() / max(a.sum() + b.sum(), 1))
        print(f"  Dice {name:<7} SRM vs random_walker {d:.3f}  (voxels {a.sum():8d} / {b.sum():8d})")
    if out_path:
        with open(out_path, "w") as f:
            json.dump({"data": DATA, "seconds_srm": t_ours, "seconds_random_walker": t_theirs,
                       "speed_ratio": t_theirs / t_ours, "agreement": agree, "dice": dice,
                       "rss_growth_mb": {"srm": rss1 - rss0, "random_walker": rss2 - rss1}}, f, indent=2)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="seeded SRM against skimage random_walker")
    parser.add_argument("--out", help="JSON file for the figures")
    main(parser.parse_args().out)
