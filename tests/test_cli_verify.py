"""grasp-planner verify and hands export --mjcf, end to end."""

import json

import mujoco
import numpy as np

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


def test_hands_export_writes_an_mjcf_mujoco_loads(tmp_path, capsys):
    path = tmp_path / "three.xml"
    assert main(["hands", "export", "three-finger", "--mjcf", str(path)]) == 0
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nu == 9 and model.njnt == 9
    assert main(["hands", "export", "three-finger"]) == 2
