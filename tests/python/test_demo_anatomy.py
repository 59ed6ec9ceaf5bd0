"""The demo's muscles where an anatomist expects them on the bundled leg CT (issue 13, item 5).

Runs data/demo/leg_session.json through the real headless pipeline (load, classify from the
session's marks, model every muscle with its penetration check, fibers.json) and asserts on
what it wrote: the calf muscles by name, each inside muscle and fat, the heads of the
gastrocnemius and the soleus converging into one calcaneal tendon at the bottom of the
volume, the tibialis anterior in front of the tibia and the fibularis along the fibula.
The CT is a right leg in LPS millimetres: x grows medially, y posteriorly, z up."""
import os

import numpy as np
import pytest

from sinew import modeling
from sinew.session import load_session, run_session

from conftest import ROOT

DEMO = os.path.join(ROOT, "data", "demo", "leg_session.json")
CALCANEAL = ("gastrocnemius_lateral", "gastrocnemius_medial", "soleus")


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    session, base = load_session(DEMO)
    session["output"]["export"] = []  # the exports have their own tests; fibers.json comes with the muscles
    out = str(tmp_path_factory.mktemp("demo"))
    report, ct, _, labels = run_session(session, base, out, log=lambda *_: None)
    fibers = {name: (pts, tendon) for name, pts, tendon in modeling.read_fibers_json(report["muscles"]["files"]["fibers"])}
    bone = next(r["id"] for r in session["regions"] if r["name"] == "bone")
    return session, report, ct, labels, fibers, bone


def axis(fibers, name):
    """The muscle's medial axis from its fibers (the sunflower pattern is centred on it), knee first."""
    return fibers[name][0].mean(axis=0)


def largest_bone(labels, bone, z):
    """The centroid (world mm) of the largest 4-connected bone component in the axial slice at z:
    the tibia where it is apart from the fibula, both where they meet above the ankle."""
    A = np.asarray(labels.index_to_world)
    k = int(round((z - A[2, 3]) / A[2, 2]))
    mask = np.asarray(labels.values)[k] == bone
    seen = np.zeros_like(mask)
    best = []
    for start in zip(*np.nonzero(mask)):
        if seen[start]:
            continue
        seen[start] = True
        todo, comp = [start], []
        while todo:
            j, i = todo.pop()
            comp.append((j, i))
            for jj, ii in ((j + 1, i), (j - 1, i), (j, i + 1), (j, i - 1)):
                if 0 <= jj < mask.shape[0] and 0 <= ii < mask.shape[1] and mask[jj, ii] and not seen[jj, ii]:
                    seen[jj, ii] = True
                    todo.append((jj, ii))
        if len(comp) > len(best):
            best = comp
    j, i = np.mean(best, axis=0)
    return (A @ [i, j, k, 1.0])[:3]


def at_height(line, z):
    return line[np.argmin(np.abs(line[:, 2] - z))]


def test_demo_models_the_calf_muscles_by_name_each_clear_of_bone_skin_and_air(demo):
    session, report, *_ = demo
    names = [m["name"] for m in report["muscles"]["muscles"]]
    assert len(names) >= 4
    assert {"gastrocnemius_lateral", "gastrocnemius_medial", "soleus", "tibialis_anterior"} <= set(names)
    assert {"fibularis_longus", "extensor_digitorum_longus"} & set(names)
    for entry in session["muscles"]:
        # The check as the demo ships it: a collision stops the run, only muscle and fat allowed.
        assert entry.get("on_collision", "error") == "error"
        assert entry["allowed_regions"] == ["muscle", "fat"]
    for m in report["muscles"]["muscles"]:
        assert m["penetration"]["ok"], (m["name"], m["penetration"]["message"])
        assert "shrunk_to_fit" not in m


def test_gastrocnemius_heads_and_soleus_converge_into_the_calcaneal_tendon(demo):
    session, report, ct, labels, fibers, bone = demo
    bottom = np.asarray(ct.index_to_world)[2, 3]  # the lowest slice's z
    ends = {name: axis(fibers, name)[-1] for name in CALCANEAL}
    for name, end in ends.items():
        assert end[2] - bottom < 10.0, (name, end)  # down to the heel end of the volume
        assert fibers[name][1][:, -1].all(), name  # and tendon there
    for a in CALCANEAL:
        for b in CALCANEAL:
            assert np.linalg.norm(ends[a] - ends[b]) < 15.0, (a, b, ends[a], ends[b])
    # One tendon behind the ankle: posterior of the tibia and fibula above the ankle joint.
    ankle = largest_bone(labels, bone, ends["soleus"][2] + 2.0)
    for end in ends.values():
        assert end[1] > ankle[1] + 25.0
    # The two heads: from behind the knee, the lateral one lateral (lower x) of the medial one,
    # both posterior of the soleus in the upper calf, converging as they go down.
    lateral, medial, soleus = (axis(fibers, n) for n in CALCANEAL)
    for z in (440.0, 400.0, 360.0):
        assert at_height(lateral, z)[0] + 15.0 < at_height(medial, z)[0]
        assert at_height(lateral, z)[1] > at_height(soleus, z)[1]
        assert at_height(medial, z)[1] > at_height(soleus, z)[1]
    gap = [at_height(medial, z)[0] - at_height(lateral, z)[0] for z in (420.0, 300.0, 200.0)]
    assert gap[0] > gap[1] > gap[2]
    # The bellies in the upper half of the calf, the soleus' reaching lower.
    belly_end = {n: axis(fibers, n)[np.argmax(fibers[n][1].any(axis=0)), 2] for n in CALCANEAL}
    middle = bottom + 0.5 * (np.asarray(ct.dims)[2] - 1) * np.asarray(ct.index_to_world)[2, 2]
    assert belly_end["gastrocnemius_lateral"] > middle - 40.0 and belly_end["gastrocnemius_medial"] > middle - 40.0
    assert belly_end["soleus"] < min(belly_end["gastrocnemius_lateral"], belly_end["gastrocnemius_medial"])


def test_tibialis_anterior_runs_in_front_of_the_tibia_to_the_ankle(demo):
    session, report, ct, labels, fibers, bone = demo
    bottom = np.asarray(ct.index_to_world)[2, 3]
    ta = axis(fibers, "tibialis_anterior")
    end = ta[-1]
    assert end[2] - bottom < 10.0
    assert fibers["tibialis_anterior"][1][:, -1].all()
    tibia = largest_bone(labels, bone, end[2] + 2.0)
    assert end[1] < tibia[1] - 10.0  # anterior of the tibia's centre above the ankle
    # The belly lateral (lower x) and anterior of the tibia's shaft, the tendon coming medially.
    for z in (400.0, 350.0, 300.0):
        shaft = largest_bone(labels, bone, z)
        p = at_height(ta, z)
        assert p[0] < shaft[0] - 10.0 and p[1] < shaft[1] + 15.0, (z, p, shaft)
    assert end[0] > at_height(ta, 350.0)[0] + 20.0


def test_fibularis_runs_lateral_along_the_fibula_behind_the_lateral_malleolus(demo):
    session, report, ct, labels, fibers, bone = demo
    name = next(n for n in ("fibularis_longus", "extensor_digitorum_longus") if n in fibers)
    if name != "fibularis_longus":
        pytest.skip("the demo models the extensor digitorum longus instead")
    fl = axis(fibers, name)
    ta = axis(fibers, "tibialis_anterior")
    for z in (400.0, 350.0, 300.0):
        shaft = largest_bone(labels, bone, z)  # the tibia
        p = at_height(fl, z)
        assert p[0] < shaft[0] - 15.0 and p[1] > shaft[1] + 15.0, (z, p, shaft)  # lateral and behind it
        assert p[1] > at_height(ta, z)[1] + 15.0  # behind the anterior compartment
    bottom = np.asarray(ct.index_to_world)[2, 3]
    assert fl[-1][2] - bottom < 10.0
    assert fibers[name][1][:, -1].all()
    # Behind the ankle on the lateral side: posterior of the tibia's centre, lateral of the calcaneal tendon.
    ankle = largest_bone(labels, bone, fl[-1][2] + 2.0)
    assert fl[-1][1] > ankle[1] + 15.0
    assert fl[-1][0] < axis(fibers, "soleus")[-1][0] - 15.0


def test_the_report_times_the_modeling_stage_once(demo):
    """report.json's muscles time is the stage's total, not its parts and total added up."""
    _, report, *_ = demo
    parts = report["muscles"]["timings_s"]
    assert report["timings_s"]["muscles"] == parts["total"]
    assert sum(v for k, v in parts.items() if k != "total") <= parts["total"] * 1.001
