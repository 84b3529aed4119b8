"""grasp-planner verify and hands export --mjcf, end to end."""

import json

import mujoco
import numpy as np
import pytest

from planner.cli import main
from planner.forces import weight_loads


def test_a_planned_box_grasp_carries_its_forces_and_holds_in_mujoco(tmp_path, capsys):
    out = tmp_path / "plan.json"
    assert main(["plan", "--mesh", "sample:box", "--task", "lift_and_place", "--candidates",
                 "128", "--refine", "0", "--out", str(out)]) == 0  # fmt: skip
    capsys.readouterr()
    plan = json.loads(out.read_text())
    grasp = plan["grasp"]
    forces = grasp["taking"]["forces"]
    assert forces["feasible"]
    G = np.asarray(grasp["G"])
    # G f = -w for the weight in six directions, tau = J_h^T f
    loads = weight_loads(plan["mass"])
    np.testing.assert_allclose(np.asarray(forces["forces"]) @ G.T, -loads, atol=1e-8)
    J_h = np.asarray(grasp["J_h"])
    np.testing.assert_allclose(forces["torques"], np.asarray(forces["forces"]) @ J_h, atol=1e-9)
    for protocol in ("dexgraspbench", "strict"):
        status = main(["verify", str(out), "--protocol", protocol])
        verdict = json.loads(capsys.readouterr().out)
        assert status == 0 and verdict["success"], verdict
        assert len(verdict["directions"]) == 6


def test_verify_refuses_a_plan_without_a_grasp(tmp_path, capsys):
    empty = tmp_path / "none.json"
    empty.write_text(json.dumps({"found": False, "top": []}))
    assert main(["verify", str(empty)]) == 2
    assert "no found grasp" in capsys.readouterr().err


def test_verify_names_what_it_needs_for_a_hand_or_mesh_it_cannot_find(tmp_path, capsys):
    plan = {"found": True, "top": [{"taking": {"q_pregrasp": [0.0]}}], "hand": "my_hand"}
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan))
    assert main(["verify", str(path)]) == 2
    assert "give its file with --hand" in capsys.readouterr().err
    path.write_text(json.dumps(plan | {"hand": "three-finger", "mesh": None}))
    assert main(["verify", str(path)]) == 2
    assert "give it with --mesh" in capsys.readouterr().err


def test_hands_export_writes_an_mjcf_mujoco_loads(tmp_path, capsys):
    path = tmp_path / "three.xml"
    assert main(["hands", "export", "three-finger", "--mjcf", str(path)]) == 0
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nu == 9 and model.njnt == 9
    assert main(["hands", "export", "three-finger"]) == 2


def test_plan_with_verify_returns_the_best_grasp_that_holds():
    from planner.plan import PlanOptions, plan

    options = PlanOptions(candidates=128, refine=0, seed=1, verify="dexgraspbench")
    result = plan("sample:box", "three-finger", "lift_and_place", options)
    summary = result.verification
    assert summary["tried"] == len(result.top) and summary["held"] >= 1
    verdicts = [g.taking["verification"] for g in result.top]
    first = next(i for i, v in enumerate(verdicts) if v["success"])
    assert summary["chosen_rank"] == first and result.grasp is result.top[first]
    assert all(len(v["directions"]) == 6 for v in verdicts)
    # the same request again: the same verdicts (no wall clock in the physics)
    again = plan("sample:box", "three-finger", "lift_and_place", options)
    assert [g.taking["verification"]["success"] for g in again.top] == [
        v["success"] for v in verdicts
    ]
    with pytest.raises(ValueError, match="verify: unknown protocol 'lenient'"):
        plan("sample:box", "three-finger", None, PlanOptions(candidates=8, verify="lenient"))
