"""Floors of the simulated-user benchmark (tests/bench/simulated_users.py, issue 11), at default
settings, on a few randomised users: the full benchmark (20 users per protocol) is in
docs/benchmarks.md. Each floor lies below what those 20 users measured and above what the
paper's method (seeded merging) reaches, so it fails if the default method broke."""
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bench"))
import simulated_users as S  # noqa: E402

USERS = 6
# After the correction round, mean over the users (20-user means in docs/benchmarks.md).
FLOORS = {
    "limb_phantom": {"air": 0.95, "skin": 0.7, "fat": 0.82, "muscle": 0.8, "bone": 0.5},
    "example_ct_sm": {"skeletal_muscle": 0.55, "subcutaneous_fat": 0.5, "torso_fat": 0.5, "bone": 0.55,
                      "liver": 0.45, "kidney": 0.5},
}
# Floors at or below the 0.1 % quantile of a 6-user mean, bootstrapped from the 20-user runs (the
# limb phantom's fat and muscle from 40 users after the Cauchy class models: a few users there
# score 0.66, so 6-user means reach 0.83 / 0.82 about once in a thousand; its bone from the 20
# users of 2026-12-17, one of whom scores 0.21). Kidney since every user finds it (clipping).
# Regions where the default beats the paper's method in almost every draw of 5 users.
BEATS_PAPER = {"limb_phantom": ["air", "skin", "fat", "muscle", "bone"],
               "example_ct_sm": ["skeletal_muscle", "subcutaneous_fat", "liver"]}
PROTOCOL = {"limb_phantom": "mixed", "example_ct_sm": "front_side"}
# What one wrong click in ten costs, averaged over the regions and the users: the 99.9th percentile
# of a bootstrapped 6-user mean from 20 users (issue 11's target, 0.05, is not met; 20-user
# means 0.052 and 0.071, docs/benchmarks.md).
WRONG_CLICK_CEILING = {"limb_phantom": 0.18, "example_ct_sm": 0.15}


@pytest.fixture(scope="module", params=list(FLOORS))
def users(request):
    name = request.param
    if name != "limb_phantom" and not os.path.exists(os.path.join(S.DATA, "raw", "example_ct_sm.nhdr")):
        pytest.skip("TotalSegmentator example data not present")
    data = S.DATASETS[name]()
    seeds = np.random.default_rng().integers(0, 10_000, USERS)  # fresh users every run
    return name, [S.run_user(data, PROTOCOL[name], int(s), ["default", "paper", "wrong_clicks"]) for s in seeds]


def test_mean_dice_floors_at_default_settings(users):
    name, us = users
    for region, floor in FLOORS[name].items():
        mean = np.mean([u["default"]["after"][region] for u in us])
        assert mean >= floor, f"{name} {region}: mean Dice {mean:.3f} < {floor} (seeds {[u['seed'] for u in us]})"


def test_every_body_voxel_ends_with_a_region(users):
    _, us = users
    for u in us:
        for stage in ("before", "after"):
            assert u["default"][stage]["_unclassified_body"] == 0.0
            assert u["user"]["brush"] in range(1, 7)


def test_the_default_beats_the_papers_method(users):
    name, us = users
    for region in BEATS_PAPER[name]:
        default = np.mean([u["default"]["after"][region] for u in us])
        paper = np.mean([u["paper"]["after"][region] for u in us])
        assert default > paper, f"{name} {region}: default {default:.3f}, paper {paper:.3f}"


def test_one_wrong_click_in_ten_costs_little(users):
    name, us = users
    regions = [r for r in us[0]["default"]["after"] if not r.startswith("_")]
    cost = np.mean([[u["default"]["after"][r] - u["wrong_clicks"]["after"][r] for r in regions] for u in us])
    assert cost <= WRONG_CLICK_CEILING[name], f"{name}: wrong clicks cost {cost:.3f} (seeds {[u['seed'] for u in us]})"


def test_the_wrong_clicks_are_every_tenth_and_name_another_clicked_region():
    marks = [{"region": 1 + i % 3, "pixel": [i, i]} for i in range(25)]
    wrong = S.with_wrong_clicks(marks)
    changed = [i for i, (a, b) in enumerate(zip(marks, wrong)) if a["region"] != b["region"]]
    assert changed == [9, 19]
    assert all(wrong[i]["region"] in (1, 2, 3) and wrong[i]["pixel"] == marks[i]["pixel"] for i in changed)
    assert marks[9]["region"] == 1 + 9 % 3  # the user's own marks are left alone
