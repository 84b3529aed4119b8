"""The refinement's rounds (planner.optimize.refine_grasp): a kept step is refined again from
the kept grasp, a step no better on the mesh is tried again from the same grasp in a trust
region half as large (at most twice), and the report says what the returned grasp's round
did, with the iterations of every round. The rounds are scripted here (a fake
``_refine_round``), so the schedule itself is what is tested."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import planner.optimize as optimize

SOLVED, LIMIT = "Solve_Succeeded", "Maximum_Iterations_Exceeded"
PROBLEM = SimpleNamespace(hand=SimpleNamespace(planar=False), options=SimpleNamespace(motion=None))


def _scripted(monkeypatch, outcomes, derivatives="exact"):
    """Replace the NLP round by ``outcomes``, one (kept?, status, iterations) per round;
    returns the calls made: (start grasp's name, region)."""
    calls = []
    script = iter(outcomes)

    def fake_round(problem, grasp, how, region=1.0):
        kept, status, iterations = next(script)
        calls.append((grasp.name, region))
        refined = SimpleNamespace(name=f"round {len(calls)}", pm=grasp.pm + 1) if kept else None
        return refined, {
            "status": status, "iterations": iterations, "derivatives": derivatives,
            "pm_before": grasp.pm, "accepted": kept, "reason": f"round {len(calls)}",
        }  # fmt: skip

    monkeypatch.setattr(optimize, "_refine_round", fake_round)
    return calls


START = SimpleNamespace(name="start", pm=1.0)


def test_a_rejected_step_is_retried_in_a_trust_region_half_as_large(monkeypatch):
    calls = _scripted(monkeypatch, [(False, LIMIT, 300), (False, SOLVED, 40), (False, SOLVED, 9)])
    kept, report = optimize.refine_grasp(PROBLEM, START)
    assert kept is None
    assert calls == [("start", 1.0), ("start", 0.5), ("start", 0.25)]  # then no smaller one
    assert optimize.MIN_REGION == 0.25 and optimize.SHRINK == 0.5
    assert report["rounds"] == 3 and report["iterations"] == 349
    assert report["reason"] == "round 3"  # nothing kept: the last round's report


def test_after_a_kept_step_the_next_round_starts_from_the_kept_grasp(monkeypatch):
    calls = _scripted(
        monkeypatch,
        [(True, LIMIT, 300), (True, LIMIT, 300), (False, SOLVED, 80), (True, SOLVED, 50)],
    )
    kept, report = optimize.refine_grasp(PROBLEM, START)
    assert calls == [("start", 1.0), ("round 1", 1.0), ("round 2", 1.0), ("round 2", 0.5)]
    assert kept.name == "round 4" and len(calls) == optimize.ROUNDS
    # the returned grasp's round: its status, the start's PM, every round's iterations
    assert report["status"] == SOLVED and report["reason"] == "round 4"
    assert report["pm_before"] == START.pm and report["iterations"] == 730


def test_a_rejected_later_round_leaves_the_kept_grasp_and_its_report(monkeypatch):
    calls = _scripted(
        monkeypatch,
        [(True, LIMIT, 300), (False, SOLVED, 60), (False, LIMIT, 300), (False, SOLVED, 10)],
    )
    kept, report = optimize.refine_grasp(PROBLEM, START)
    assert calls == [("start", 1.0), ("round 1", 1.0), ("round 1", 0.5), ("round 1", 0.25)]
    assert kept.name == "round 1"
    assert report["status"] == LIMIT and report["reason"] == "round 1"
    assert report["iterations"] == 670 and report["rounds"] == 4


def test_a_converged_second_round_ends_the_refinement(monkeypatch):
    calls = _scripted(monkeypatch, [(True, SOLVED, 100), (True, SOLVED, 20), (True, SOLVED, 5)])
    kept, report = optimize.refine_grasp(PROBLEM, START)
    assert len(calls) == 2 and kept.name == "round 2" and report["rounds"] == 2


def test_finite_differences_run_one_round(monkeypatch):
    calls = _scripted(monkeypatch, [(False, LIMIT, 20)] * 3, derivatives="finite differences")
    _, report = optimize.refine_grasp(PROBLEM, START, derivatives="finite differences")
    assert calls == [("start", 1.0)] and report["rounds"] == 1


@pytest.mark.parametrize("region", [1.0, 0.5, 0.25])
def test_the_pose_bounds_scale_with_the_trust_region(region):
    grasp = SimpleNamespace(X_PO=np.eye(4))
    _, _, lo, hi, start = optimize._pose_variables(None, grasp, region)
    full = np.r_[np.ones(3), np.full(3, optimize.POSE_STEP[1])]
    np.testing.assert_array_equal(hi, region * full)
    np.testing.assert_array_equal(lo, -region * full)
    np.testing.assert_array_equal(start, np.zeros(6))


def test_no_smaller_region_once_a_converged_round_is_kept(monkeypatch):
    calls = _scripted(monkeypatch, [(True, SOLVED, 80), (False, LIMIT, 300), (True, SOLVED, 9)])
    kept, report = optimize.refine_grasp(PROBLEM, START)
    assert calls == [("start", 1.0), ("round 1", 1.0)]
    assert kept.name == "round 1" and report["status"] == SOLVED
    assert report["iterations"] == 380 and report["rounds"] == 2
