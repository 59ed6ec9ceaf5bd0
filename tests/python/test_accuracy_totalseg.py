"""Floors of the real-CT accuracy script (tests/accuracy_totalseg.py) as tests."""
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import accuracy_totalseg as A  # noqa: E402


@pytest.fixture(scope="module")
def results():
    data = A.DEFAULT_DATA
    if not os.path.exists(os.path.join(data, "raw", "example_ct_sm.nhdr")):
        pytest.skip("TotalSegmentator example data not present")
    return A.evaluate(data)


def test_marks_respect_the_budget(results):
    _, marks = results
    assert len(marks) <= 20
    assert len({m["view"] for m in marks}) <= 2


@pytest.mark.parametrize("mode", ["multiclass", "paper"])
def test_subcutaneous_fat_floor(results, mode):
    assert results[0][mode]["subcutaneous_fat"] >= A.FLOORS["subcutaneous_fat"]


@pytest.mark.parametrize("mode", ["multiclass", "paper"])
def test_skeletal_muscle_floor(results, mode):
    assert results[0][mode]["skeletal_muscle"] >= A.FLOORS["skeletal_muscle"]


def test_classification_beats_the_transfer_function_alone_on_muscle_and_fat(results):
    r = results[0]
    for name in ("skeletal_muscle", "subcutaneous_fat", "torso_fat"):
        assert r["multiclass"][name] > r["transfer_function_only"][name]
