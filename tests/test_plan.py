"""The planner (issue 5): Example 3-8 as a planning problem, independent re-checks of planned
grasps, determinism, the time budget, Appendix A's edge avoidance, and every bad input."""

from __future__ import annotations

import itertools
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner.cli import main
from planner.errors import InputError
from planner.evaluate import evaluate_grasp
from planner.geometry.mesh import load_mesh
from planner.hands.description import hand_from_dict, load_hand
from planner.hands.description_writer import hand_to_dict
from planner.hands.kinematics import forward_kinematics
from planner.plan import FixedContacts, ObjectMotion, PlanOptions, plan
from planner.reproduce.figure11 import figure_11, measures
from planner.tasks import get_task, task_from_dict

# --------------------------------------------------------------------------------------------
# Example 3-8 as a planning problem
# --------------------------------------------------------------------------------------------


def example_3_8_hand():
    """The planar hand of Figure 12 with joint ranges on the branch of Figure 11
    (theta11 in [0, 90] deg, elbows bent towards the object)."""
    data = hand_to_dict(load_hand("planar-two-finger"))
    limits = iter([(0.0, np.pi / 2), (0.0, np.pi), (np.pi / 2, np.pi), (0.0, np.pi)])
    for finger in data["fingers"]:
        for joint in finger["joints"]:
            lower, upper = next(limits)
            joint["limits"] = {"lower": lower, "upper": upper}
    return hand_from_dict(data)


def example_3_8_options(gamma: float, **changes) -> PlanOptions:
    """Box of (3.1-7): contacts fixed at (+-1, 0); the object moves only vertically, alpha = 0;
    min-max measures with unit balls."""
    return PlanOptions(
        measure="minmax",
        gamma=gamma,
        contacts=FixedContacts([[1.0, 0.0], [-1.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]]),
        motion=ObjectMotion([[0, 1, 0, 0, 0, 0]], [0.0], [2.0]),
        candidates=16,
        **changes,
    )


@pytest.mark.parametrize("gamma", [1.0, 0.5, 0.75])
def test_example_3_8_optimum_of_pm(gamma):
    fig = figure_11()
    expected = {1.0: 30.0, 0.5: fig.continuous_argmax_deg["pm_0.5"]}
    expected[0.75] = fig.continuous_argmax_deg["pm_0.75"]
    result = plan(None, example_3_8_hand(), None, example_3_8_options(gamma, refine=1))
    assert result.found
    theta11 = np.degrees(result.grasp.q[0])
    assert theta11 == pytest.approx(expected[gamma], abs=0.5)
    # the posture is the symmetric one of Example 3-8 and the object sits at 2 sin(theta11)
    t11, t12, t21, t22 = result.grasp.q
    assert t12 == pytest.approx(np.pi - 2 * t11, abs=1e-5)
    assert t21 == pytest.approx(np.pi - t11, abs=1e-5)
    assert t22 == pytest.approx(t12, abs=1e-5)
    assert result.grasp.X_PO[1, 3] == pytest.approx(2 * np.sin(t11), abs=1e-5)
    # stage 2 (CasADi) found the continuous optimum the 16-point grid only approached
    assert result.grasp.stage == "refined"
    assert result.grasp.pm >= result.best_sampled_pm
    if gamma == 1.0:
        assert result.grasp.pm == pytest.approx(0.5, abs=1e-6)  # max mu_t of Figure 11


def test_example_3_8_stage_one_alone_is_the_grid_maximum():
    result = plan(None, example_3_8_hand(), None, example_3_8_options(1.0, refine=0))
    y = np.linspace(0.0, 2.0, 16)
    theta = np.arcsin(np.clip(y / 2, 0, 1))
    best = theta[np.argmax(measures(theta)["mu_t"])]  # gamma = 1: PM = mu_t (3.1-4)
    assert result.grasp.q[0] == pytest.approx(best, abs=1e-6)
    assert result.grasp.stage == "sampled"


# --------------------------------------------------------------------------------------------
# planned grasps, re-checked independently
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def mug_plan():
    obj = load_mesh("sample:mug")
    return obj, plan(obj, "three-finger", "pour", PlanOptions(candidates=256, seed=3))


def _link_samples_outside(hand, q, X_PO, mesh_O, points_O):
    """Trimesh signed distances (not the planner's libigl) of every link sample, minus its
    radius, skipping only the samples that reach into their finger's contact patch
    (collision module docstring)."""
    from planner.hands.collision import _excluded, _sample_points, _samples

    samples = _samples(hand, None)
    points_P = _sample_points(hand, q[None], samples)[0]
    contacts_P = points_O @ X_PO[:3, :3].T + X_PO[:3, 3]
    skip = _excluded(hand, points_P, contacts_P, samples)
    X_OP = np.linalg.inv(X_PO)
    points_O = points_P @ X_OP[:3, :3].T + X_OP[:3, 3]
    outside = -trimesh.proximity.signed_distance(mesh_O, points_O)
    return (outside - samples.radius)[~skip]


def test_planned_grasp_rechecked_independently(mug_plan):
    obj, result = mug_plan
    assert result.found, result.reason
    g, hand = result.grasp, load_hand("three-finger")
    # contacts on the file's mesh (frame M) and the same points in the body frame O
    _, distance, _ = trimesh.proximity.closest_point(obj.mesh, g.points_M)
    assert distance.max() < 1e-4
    X_MO = np.asarray(result.X_MO)
    np.testing.assert_allclose(g.points_M, g.points_O @ X_MO[:3, :3].T + X_MO[:3, 3], atol=1e-12)
    # fingertip sphere centres at point + r n
    tips_P = forward_kinematics(hand, g.q)[:, :3, 3]
    X_OP = np.linalg.inv(g.X_PO)
    tips_O = tips_P @ X_OP[:3, :3].T + X_OP[:3, 3]
    radii = np.array([f.fingertip.radius for f in hand.fingers])
    np.testing.assert_allclose(tips_O, g.points_O + radii[:, None] * g.normals_O, atol=1e-4)
    # no link inside the object
    mesh_O = result.object_model.mesh_O
    assert _link_samples_outside(hand, g.q, g.X_PO, mesh_O, g.points_O).min() > -1e-6
    # PM recomputed by the independent JSON evaluator
    task = get_task("pour")
    R_OT = X_MO[:3, :3].T if task.frame == "mesh_at_com" else np.eye(3)
    data = {
        "contacts": [
            {"point": p.tolist(), "normal": n.tolist()}
            for p, n in zip(g.points_O, g.normals_O, strict=True)
        ],
        "normals": "outward",
        "task": "pour",
        "gamma": result.gamma,
        "mass": result.mass,
        "task_frame_rotation": R_OT.tolist(),
        "J_h": g.J_h.tolist(),
    }
    assert evaluate_grasp(data)["pm_task"] == pytest.approx(g.pm, rel=1e-9)
    # and the reported measures are those of the evaluator too
    assert g.measures["force_closure"] and g.measures["force_closure_margin"] > 0


def test_result_is_never_worse_than_the_best_sample_and_ranked(mug_plan):
    _, result = mug_plan
    # ranked: the grasps the hand can squeeze as planned first, then those whose approach
    # and closing clear the object, each part by PM
    keys = [(not g.taking["holdable"], not g.taking["collision_free"], -g.pm) for g in result.top]
    assert keys == sorted(keys)
    assert result.top[0] is result.grasp
    for g in result.top:
        assert g.taking["holdable"] is (g.taking["not_holdable_because"] is None)
    # the best sampled grasp is listed or refined (or outranked only for being unholdable)
    assert result.grasp.pm >= result.best_sampled_pm or result.grasp.taking["holdable"]
    for report in result.refinements:
        assert report["status"]  # IPOPT's return status is reported
        assert report["accepted"] == (report["reason"] == "valid and better")


def test_same_seed_same_grasp():
    obj = load_mesh("sample:box")
    options = PlanOptions(candidates=128, refine=0, seed=7)
    a, b = (plan(obj, "three-finger", "lift_and_place", options) for _ in range(2))
    np.testing.assert_array_equal(a.grasp.points_O, b.grasp.points_O)
    np.testing.assert_array_equal(a.grasp.q, b.grasp.q)
    c = plan(obj, "three-finger", "lift_and_place", PlanOptions(candidates=128, refine=0, seed=8))
    assert not np.array_equal(a.grasp.points_O, c.grasp.points_O)


_DETERMINISM_OPTIONS = dict(candidates=128, refine=1, seed=5, time_budget=600.0)
"""A refinement and physics in the loop; a budget no busy machine exhausts (a cut would be
flagged, and would make the comparison meaningless)."""


def _plan_json(verify: str | None) -> dict:
    result = plan(
        "sample:box", "three-finger", "lift_and_place",
        PlanOptions(**_DETERMINISM_OPTIONS, verify=verify),
    )  # fmt: skip
    data = json.loads(json.dumps(result.to_dict()))
    data.pop("timings")  # the only clock in a result
    return data


def _progress_json(progress=None) -> dict:
    result = plan(
        "sample:box", "three-finger", "lift_and_place",
        PlanOptions(**{**_DETERMINISM_OPTIONS, "candidates": 300}, verify="dexgraspbench"),
        progress=progress,
    )  # fmt: skip
    data = json.loads(json.dumps(result.to_dict()))
    data.pop("timings")
    return data


def test_progress_reports_every_stage_in_order_and_changes_nothing():
    """The same plan with and without a progress callback gives the same JSON to the bit; the
    callback hears every stage in order, the work done never going back within a stage, and
    ``done`` last."""
    from planner.plan import PROGRESS_STAGES

    heard: list[dict] = []
    with_callback = _progress_json(heard.append)
    assert with_callback == _progress_json()
    assert with_callback["refinements"] and with_callback["verification"]["tried"] >= 1
    assert all(set(p) == {"stage", "done", "total", "elapsed_s"} for p in heard)
    stages = [p["stage"] for p in heard]
    assert [s for s in PROGRESS_STAGES if s in stages] == list(PROGRESS_STAGES)  # all of them
    order = [PROGRESS_STAGES.index(s) for s in stages]
    assert order == sorted(order)
    for before, after in itertools.pairwise(heard):
        assert 0 <= after["done"] <= after["total"]
        if before["stage"] == after["stage"]:
            assert after["done"] >= before["done"] and after["elapsed_s"] >= before["elapsed_s"]
    sampled = [p for p in heard if p["stage"] == "candidates"]
    assert len(sampled) >= 4  # 300 contact sets: three batches, reported after each
    assert sampled[-1]["done"] == with_callback["counts"]["sampled"] > 0
    assert heard[-1] == {**heard[-1], "stage": "done", "done": 1, "total": 1}


def test_an_exception_in_the_progress_callback_ends_the_plan():
    class Stop(Exception):
        pass

    def refuse(progress: dict) -> None:
        if progress["stage"] == "candidates":
            raise Stop(progress["stage"])

    with pytest.raises(Stop, match="candidates"):
        plan("sample:box", "three-finger", None, PlanOptions(candidates=96), progress=refuse)


def _burner() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


@pytest.mark.slow  # about 10 s: the README's suite stays near five minutes
def test_same_request_same_result_to_the_bit_idle_and_under_load(tmp_path):
    """Deterministic by construction: the same plan (stage 1, a CasADi refinement, MuJoCo
    verification), run here on an idle core and in another process (another hash seed) next
    to two CPU-burning processes, gives the same JSON to the last bit. No duration is
    asserted."""
    idle = _plan_json("dexgraspbench")
    assert not idle["budget_exhausted"] and idle["budget_cut"] == []
    assert idle["refinements"][0]["iterations"] > 0 and idle["verification"]["tried"] >= 1
    script = (
        "import json, sys; from tests.test_plan import _plan_json; "
        "json.dump(_plan_json('dexgraspbench'), open(sys.argv[1], 'w'))"
    )
    out = tmp_path / "loaded.json"
    burners = [_burner(), _burner()]
    try:
        env = os.environ | {"PYTHONHASHSEED": "12345"}
        subprocess.run(
            [sys.executable, "-c", script, str(out)], check=True, env=env, timeout=1200,
            cwd=Path(__file__).resolve().parents[1],
        )  # fmt: skip
    finally:
        for b in burners:
            b.kill()
            b.wait()
    assert json.loads(out.read_text()) == idle


def test_every_refinement_report_has_the_same_keys():
    """Refined, rejected or skipped by the budget, a report has the same keys; a skipped one
    is flagged in budget_cut."""
    from planner.optimize import MAX_ITER, MAX_ITER_EXACT, REPORT_KEYS, ROUNDS

    result = plan("sample:box", "three-finger", "lift_and_place", PlanOptions(
        candidates=64, refine=2, seed=1, time_budget=600.0))  # fmt: skip
    assert [r["index"] for r in result.refinements] == [0, 1]
    for r in result.refinements:
        assert set(r) == {"index", *REPORT_KEYS}
        assert r["accepted"] == (r["step"] is not None) == (r["reason"] == "valid and better")
        assert r["status"] != "Maximum_WallTime_Exceeded"
        exact = r["derivatives"] == "exact"
        assert r["iterations"] <= r["rounds"] * (MAX_ITER_EXACT if exact else MAX_ITER)
        assert 1 <= r["rounds"] <= (ROUNDS if exact else 1)
        assert exact  # the task measure of a 9-joint hand with 9 contact coordinates lifts
        if r["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            # at a solution, the lifted PM is the numpy PM of the solution's geometry, to the
            # lifted equations' residual (1e-12) amplified by the measure's conditioning
            assert r["pm_lifted"] == pytest.approx(r["pm_nlp"], rel=1e-8)
    assert not result.budget_exhausted


def test_a_refinement_the_budget_skips_is_reported_and_flagged(monkeypatch):
    """The budget skips whole refinements only: with the clock made to run out after stage 1,
    every refinement is skipped, reported with every key, and said in budget_cut."""
    import planner.plan as plan_module
    from planner.optimize import REPORT_KEYS

    real = plan_module._refinements

    def late(problem, top, end, budget_cut, report):
        return real(problem, top, end - 1e6, budget_cut, report)  # the budget ended long ago

    monkeypatch.setattr(plan_module, "_refinements", late)
    result = plan("sample:box", "three-finger", "lift_and_place", PlanOptions(
        candidates=64, refine=2, seed=1, time_budget=600.0))  # fmt: skip
    assert result.budget_exhausted
    assert result.budget_cut == ["refinements of grasps 0, 1 skipped"]
    for r in result.refinements:
        assert set(r) == {"index", *REPORT_KEYS}
        assert r["status"] == "skipped" and not r["accepted"] and r["iterations"] == 0
        assert r["rounds"] == 0
    assert result.found and result.grasp.stage == "sampled"


def test_none_held_under_a_cut_budget_says_the_budget_cut_the_ranking(monkeypatch):
    """With physics in the loop, when no ranked grasp holds and the budget cut the search,
    the reason says both (fewer grasps were ranked than a full search would have); without
    a cut it says only the first. MuJoCo is replaced by a verdict that never holds."""
    import planner.plan as plan_module
    import planner.taking as taking_module

    monkeypatch.setattr(
        taking_module, "verification", lambda *a, **k: {"success": False, "wall_seconds": 0.0}
    )
    options = PlanOptions(candidates=64, refine=1, seed=1, time_budget=600.0, verify="strict")
    uncut = plan("sample:box", "three-finger", "lift_and_place", options)
    real = plan_module._refinements

    def late(problem, top, end, budget_cut, report):
        return real(problem, top, end - 1e6, budget_cut, report)  # the budget ended long ago

    monkeypatch.setattr(plan_module, "_refinements", late)
    cut = plan("sample:box", "three-finger", "lift_and_place", options)
    for result in (uncut, cut):
        assert not result.found and result.grasp is None
        assert result.reason.startswith("none of the ")
        assert "held in MuJoCo under the 'strict' protocol" in result.reason
    assert not uncut.budget_exhausted and "time budget" not in uncut.reason
    assert cut.budget_exhausted and cut.reason.endswith(
        "the time budget ended the search early, so fewer were ranked"
    )


def test_a_search_cut_by_the_time_budget_says_so():
    """No wall-clock assertion (tests must pass on a busy machine): a search far larger than
    the budget allows is cut, and the result says so and still returns a checked grasp."""
    obj = load_mesh("sample:cylinder")
    result = plan(
        obj, "three-finger", "lift_and_place", PlanOptions(candidates=100000, time_budget=2.0)
    )
    assert result.budget_exhausted
    assert result.budget_cut[0].startswith("stage 1 stopped after ")
    assert result.counts.sampled < 100000
    assert result.found and result.grasp.measures["force_closure"]


def test_result_json_names_frames_and_round_trips(mug_plan):
    _, result = mug_plan
    data = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    contact = data["grasp"]["contacts"][0]
    assert {"point_O", "point_M", "normal_O", "normal_M", "frame_O", "mu_e", "c"} <= set(contact)
    np.testing.assert_allclose(
        np.array(data["grasp"]["X_PM"]), result.grasp.X_PO @ np.linalg.inv(result.X_MO)
    )
    assert data["counts"]["scored"] > 0 and data["seed"] == 3


DROPPED = (
    "unreachable",
    "not_closure",
    "ik_failed",
    "off_pad",
    "collision",
    "self_collision",
    "zero_measure",
)


@pytest.mark.parametrize("mesh", ["sample:mug", "sample:cylinder"])
def test_each_assignment_is_counted_once_by_the_check_that_dropped_it(mesh):
    """The stage-1 line once read '256 contact sets ... 233 not in force closure, 833
    colliding': postures retried from several start postures were counted at each try."""
    result = plan(mesh, "three-finger", "pour", PlanOptions(candidates=128, refine=0, seed=4))
    counts = result.counts.to_dict()
    assert counts["tried"] >= counts["sampled"] > 0
    assert sum(counts[key] for key in DROPPED) + counts["scored"] == counts["tried"]
    assert all(counts[key] <= counts["sampled"] * 3 for key in (*DROPPED, "scored"))


# --------------------------------------------------------------------------------------------
# Appendix A: the narrowed cones keep contacts off edges
# --------------------------------------------------------------------------------------------


def _edge_distance_box(p, extents):
    a = np.abs(p)
    face = np.argmax(a - np.asarray(extents) / 2, axis=1)
    return np.array(
        [
            min(extents[j] / 2 - x[j] for j in range(3) if j != f)
            for x, f in zip(a, face, strict=True)
        ]
    )


def _edge_distance_cylinder(p, radius=0.03, height=0.1):
    r, z = np.linalg.norm(p[:, :2], axis=1), np.abs(p[:, 2])
    side = np.abs(r - radius) < np.abs(z - height / 2)
    return np.where(side, height / 2 - z, radius - r)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["box", "cylinder"])
def test_curvature_adjustment_keeps_contacts_off_edges(name):
    """With the Ferrari-Canny measure (which sees friction), mu_e = g(c) mu_0 makes edge
    contacts poor, so the planner avoids them; without the adjustment it does not."""
    obj = load_mesh(f"sample:{name}")
    a = load_hand("three-finger").fingers[0].fingertip.patch_radius
    away = {}
    for curvature in (True, False):
        ok = []
        for seed in range(10):
            options = PlanOptions(
                measure="epsilon", curvature=curvature, seed=seed, refine=0, candidates=256
            )
            result = plan(obj, "three-finger", "lift_and_place", options)
            assert result.found, result.reason
            p = result.grasp.points_M
            d = (
                _edge_distance_box(p, obj.mesh.extents)
                if name == "box"
                else _edge_distance_cylinder(p)
            )
            ok.append(d.min() >= a)
        away[curvature] = np.mean(ok)
    assert away[True] >= 0.95
    assert away[False] < 0.95


# --------------------------------------------------------------------------------------------
# bad input: a clear error, or a result that says why nothing was found
# --------------------------------------------------------------------------------------------


def test_zero_friction_point_contacts_find_nothing_and_say_why():
    result = plan(
        "sample:box", "three-finger", "lift_and_place", PlanOptions(mu=0.0, candidates=64, refine=0)
    )
    assert not result.found and result.grasp is None
    assert "force closure" in result.reason


@pytest.mark.slow  # 6 to 17 s with a cold cache: the README's suite stays near five minutes
def test_object_the_hand_cannot_reach():
    big = trimesh.creation.box((1.0, 0.8, 0.6))
    from planner.geometry.mesh import mesh_from_bytes

    obj = mesh_from_bytes(big.export(file_type="stl"), "stl", "big box")
    result = plan(obj, "three-finger", None, PlanOptions(candidates=64, refine=0))
    assert not result.found
    assert "cannot reach" in result.reason


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"time_budget": 0.0}, "time_budget"),
        ({"time_budget": float("nan")}, "time_budget"),
        ({"measure": "best"}, "measure: unknown"),
        ({"gamma": 1.5}, "gamma"),
        ({"candidates": 0}, "candidates"),
        ({"mu": -0.1}, "mu"),
        ({"motion": ObjectMotion([[0, 1, 0, 0, 0, 0]], [0], [1])}, "needs fixed contacts"),
    ],
)
def test_bad_options_are_clear_errors(changes, match):
    with pytest.raises(ValueError, match=match):
        plan("sample:box", "three-finger", None, PlanOptions(**changes))


def test_degenerate_task_ellipsoid_is_refused_when_loaded():
    data = get_task("lift_and_place").to_dict()
    data["twist"]["radii"] = [0.0] * 6
    with pytest.raises(ValueError, match="radii"):
        task_from_dict(data)


def test_planar_hand_needs_fixed_contacts_and_tasks_must_match_the_hand():
    with pytest.raises(ValueError, match="planar"):
        plan("sample:box", "planar-two-finger", None)
    with pytest.raises(ValueError, match="planar"):
        plan(None, example_3_8_hand(), "lift_and_place", example_3_8_options(0.5))
    with pytest.raises(ValueError, match="mesh"):
        plan(None, "three-finger", None)
    with pytest.raises(ValueError, match=r"contacts\.points"):
        options = PlanOptions(contacts=FixedContacts([[1.0, 0.0]], [[1.0, 0.0]]))
        plan(None, example_3_8_hand(), None, options)


# --------------------------------------------------------------------------------------------
# the command line
# --------------------------------------------------------------------------------------------


def test_cli_plan_writes_json_picture_and_scene(tmp_path, capsys):
    out, png, glb = tmp_path / "g.json", tmp_path / "g.png", tmp_path / "g.glb"
    status = main(
        [
            "plan",
            "--mesh",
            "sample:box",
            "--task",
            "lift_and_place",
            "--candidates",
            "128",
            "--refine",
            "0",
            "--out",
            str(out),
            "--render",
            str(png),
            "--scene",
            str(glb),
        ]
    )
    assert status == 0
    data = json.loads(out.read_text())
    assert data["found"] and data["task"] == "lift_and_place"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    scene = trimesh.load(glb)
    assert "object" in scene.geometry
    assert "best grasp" in capsys.readouterr().out


def test_cli_plan_without_a_grasp_exits_one(capsys):
    status = main(
        ["plan", "--mesh", "sample:box", "--mu", "0", "--candidates", "32", "--refine", "0"]
    )
    assert status == 1
    assert "no grasp found" in capsys.readouterr().out


def test_cli_plan_bad_budget_is_a_usage_error(capsys):
    assert main(["plan", "--mesh", "sample:box", "--time-budget", "0"]) == 2
    assert "time_budget" in capsys.readouterr().err


@pytest.mark.slow  # 6 to 17 s with a cold cache: the README's suite stays near five minutes
def test_stage_one_samples_more_rounds_only_while_nothing_survives():
    from planner.stage1 import STAGE1_ROUNDS

    options = PlanOptions(candidates=64, refine=0, seed=0, time_budget=60)
    found = plan(load_mesh("sample:box"), "three-finger", "lift_and_place", options)
    assert found.found and found.counts.sampled <= options.candidates  # one round sufficed
    # a box twenty times larger than the hand's reach: nothing survives, every round is drawn
    huge = load_mesh("sample:box", scale=20.0)
    result = plan(huge, "three-finger", "lift_and_place", options)
    assert not result.found and not result.budget_exhausted
    assert result.counts.sampled == STAGE1_ROUNDS * options.candidates
    assert "cannot reach" in result.reason


@pytest.mark.parametrize("mesh", ["sample:mug", "sample:cylinder"])
def test_each_accepted_refinement_says_where_it_ranks(mesh):
    """ "valid and better" and yet not first (or not listed): the report says where it went
    and why (the grasps the hand can take come first)."""
    result = plan(mesh, "three-finger", "pour", PlanOptions(candidates=96, seed=1, top_k=2))
    accepted = [r for r in result.refinements if r["accepted"]]
    assert accepted, result.refinements
    for r in accepted:
        key = (not r["holdable"], not r["collision_free"])
        if r["rank"] is None:  # cut: top_k grasps at least as takeable came first
            assert len(result.top) == 2
            assert all((not g.taking["holdable"], not g.taking["collision_free"]) <= key
                       for g in result.top)  # fmt: skip
        else:
            g = result.top[r["rank"]]
            assert g.stage == "refined" and g.pm == pytest.approx(r["pm_after"], rel=1e-12)
            assert (g.taking["holdable"], g.taking["collision_free"]) == (
                r["holdable"],
                r["collision_free"],
            )


def test_cli_plan_draws_a_grid_of_the_top_grasps(tmp_path, capsys):
    import matplotlib.image

    grid = tmp_path / "grid.png"
    base = ["plan", "--mesh", "sample:box", "--task", "lift_and_place", "--candidates", "96",
            "--refine", "0", "--seed", "3", "--render-grid", str(grid)]  # fmt: skip
    assert main([*base, "--grid", "2"]) == 0
    assert matplotlib.image.imread(grid).shape[1] == 2 * 4.5 * 100  # two panels
    assert main([*base, "--grid", "9"]) == 2  # more than --top-k (5): refused before planning
    assert "--grid must be from 1 to --top-k (5), got 9" in capsys.readouterr().err
    assert main(["plan", "--mesh", "sample:box", "--grid", "2"]) == 2
    assert "--grid applies to --render-grid only" in capsys.readouterr().err


def _counting_verdicts(holds):
    """A MuJoCo stand-in: the verdict of the n-th simulation under a protocol (n from 0) is
    ``holds(protocol, n)``; the calls are recorded."""
    calls: list[str] = []

    def verdict(*args, protocol, **kwargs):
        n = calls.count(protocol)
        calls.append(protocol)
        return {"success": holds(protocol, n), "protocol": protocol, "wall_seconds": 0.0}

    return verdict, calls


@pytest.mark.parametrize(
    ("verify", "holds", "expected"),
    [
        # strict holds for the third ranked grasp: dexgraspbench is never simulated
        ("strict,dexgraspbench", lambda p, n: p == "strict" and n == 2, ("strict", 2, 3)),
        # strict holds for none: every ranked grasp is tried, then dexgraspbench from the top
        ("strict,dexgraspbench", lambda p, n: p == "dexgraspbench" and n == 1, ("dgb", 1, None)),
        # the first protocol that holds wins, whatever the other would say
        ("dexgraspbench, strict", lambda p, n: True, ("dexgraspbench", 0, 1)),
    ],
)
def test_verify_tries_the_protocols_in_order_of_preference(monkeypatch, verify, holds, expected):
    import planner.taking as taking_module

    verdict, calls = _counting_verdicts(holds)
    monkeypatch.setattr(taking_module, "verification", verdict)
    options = PlanOptions(candidates=64, refine=0, seed=1, time_budget=600.0, verify=verify)
    result = plan("sample:box", "three-finger", "lift_and_place", options)
    summary = result.verification
    protocol, rank, tried = expected
    protocol = "dexgraspbench" if protocol == "dgb" else protocol
    ranked = calls.count("strict") if tried is None else None
    assert summary["protocols"] == [p.strip() for p in verify.split(",")]
    assert summary["protocol"] == protocol and summary["chosen_rank"] == rank
    assert summary["held"] == 1 and result.found
    if tried is None:  # every ranked grasp under strict, then two under dexgraspbench
        assert ranked >= 2 and calls == ["strict"] * ranked + ["dexgraspbench"] * 2
        tried = ranked + 2
    assert summary["tried"] == len(calls) == tried
    first = result.top[0].taking["verification"]
    assert first["success"] and first["protocol"] == protocol
    # the grasps ranked above the chosen one carry the verdict that failed them last
    assert all(not g.taking["verification"]["success"] for g in result.top[1 : rank + 1])


def test_none_held_under_several_protocols_names_them_all(monkeypatch):
    import planner.taking as taking_module

    verdict, calls = _counting_verdicts(lambda p, n: False)
    monkeypatch.setattr(taking_module, "verification", verdict)
    options = PlanOptions(candidates=64, refine=0, seed=1, verify="strict,dexgraspbench")
    result = plan("sample:box", "three-finger", "lift_and_place", options)
    ranked = calls.count("strict")
    assert not result.found and calls.count("dexgraspbench") == ranked
    assert result.verification["tried"] == 2 * ranked and result.verification["chosen_rank"] is None
    assert result.reason.startswith(
        f"none of the {ranked} best ranked grasps held in MuJoCo under the 'strict' or "
        "'dexgraspbench' protocols"
    )


@pytest.mark.parametrize(
    ("verify", "message"),
    [
        ("lenient", "verify: unknown protocol 'lenient'; allowed: dexgraspbench, strict"),
        ("strict,", "verify: unknown protocol ''"),
        ("strict,strict", "verify: a tier is named twice in 'strict,strict'"),
        ("strict+strict", "verify: a protocol is named twice in 'strict+strict'"),
        ("strict+dexgraspbench,dexgraspbench+strict", "verify: a tier is named twice"),
        ("strict+lenient", "allowed: dexgraspbench, strict; several joined by '+'"),
    ],
)
def test_a_bad_verify_preference_is_refused_naming_the_allowed_protocols(verify, message):
    with pytest.raises(InputError, match=re.escape(message)):
        plan("sample:box", "three-finger", "lift_and_place", PlanOptions(verify=verify))


def test_a_tier_of_protocols_joined_by_plus_needs_every_one_to_hold(monkeypatch):
    """ "strict+dexgraspbench,dexgraspbench": ranks 0 and 1 hold under strict only, rank 2
    under both, so rank 2 passes the first tier; dexgraspbench is simulated only where strict
    held (each grasp under each protocol once), and each grasp says what it held under."""
    import planner.taking as taking_module

    verdict, calls = _counting_verdicts(lambda p, n: p == "strict" or n == 2)
    monkeypatch.setattr(taking_module, "verification", verdict)
    options = PlanOptions(
        candidates=64, refine=0, seed=1, verify="strict+dexgraspbench,dexgraspbench"
    )
    result = plan("sample:box", "three-finger", "lift_and_place", options)
    summary = result.verification
    assert calls == ["strict", "dexgraspbench"] * 3
    assert summary["protocols"] == ["strict+dexgraspbench", "dexgraspbench"]
    assert summary["protocol"] == "strict+dexgraspbench" and summary["chosen_rank"] == 0 + 2
    assert summary["tried"] == 6 and summary["ranked"] >= 3 and result.found
    chosen, above = result.top[0].taking, [g.taking for g in result.top[1:3]]
    assert chosen["held_under"] == {"strict": True, "dexgraspbench": True}
    assert all(t["held_under"] == {"strict": True, "dexgraspbench": False} for t in above)
    assert all(not t["verification"]["success"] for t in above)  # the verdict that failed it
    assert all("held_under" not in g.taking for g in result.top[3:])  # never simulated
