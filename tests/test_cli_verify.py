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
    assert summary["held"] == 1 and result.found and result.grasp is result.top[0]
    chosen, tried = summary["chosen_rank"], summary["tried"]
    assert tried == chosen + 1  # verified in rank order, up to the first that holds
    assert result.grasp.taking["verification"]["success"] is True
    # the better ranked grasps tried before it dropped, and follow it in the list
    before = [g.taking["verification"] for g in result.top[1 : 1 + chosen]]
    assert all(not v["success"] and len(v["directions"]) in (0, 6) for v in before)
    assert all(g.pm >= result.grasp.pm for g in result.top[1 : 1 + chosen])
    assert len(result.grasp.taking["verification"]["directions"]) == 6
    # the same request again: the same grasp and verdict (no wall clock in the physics)
    again = plan("sample:box", "three-finger", "lift_and_place", options)
    assert again.verification == summary
    assert np.array_equal(again.grasp.q, result.grasp.q)
    with pytest.raises(ValueError, match="verify: unknown protocol 'lenient'"):
        plan("sample:box", "three-finger", None, PlanOptions(candidates=8, verify="lenient"))


def _with_kp(hand, factor):
    """The hand with every servo gain scaled by ``factor``."""
    from dataclasses import replace

    from planner.physics.hand_mjcf import joint_gains

    gains = iter(joint_gains(hand) * factor)
    fingers = []
    for finger in hand.fingers:
        joints = tuple(
            replace(j, kp=float(next(gains))) if j.type != "fixed" else j for j in finger.joints
        )
        fingers.append(replace(finger, joints=joints))
    return replace(hand, fingers=tuple(fingers))


def test_a_squeeze_beyond_the_servo_range_is_not_holdable():
    from planner.hands.description import load_hand
    from planner.hands.ik_solver import joint_limits
    from planner.plan import PlanOptions, plan
    from planner.taking import taking

    options = PlanOptions(candidates=128, refine=0)
    result = plan("sample:box", "three-finger", "lift_and_place", options)
    g, hand = result.grasp, load_hand("three-finger")
    args = (g, result.object_model.mesh_O, result.mass, result.contact_model, result.mu_torsion0,
            result.mu0)  # fmt: skip
    firm = taking(hand, *args)
    assert firm["holdable"] and firm["not_holdable_because"] is None
    assert firm["squeeze_within_limits"] and firm["within_effort"]
    torques = np.asarray(firm["forces"]["squeeze_torques"])
    np.testing.assert_allclose(firm["q_squeeze"], g.q + torques / np.asarray(firm["kp"]))
    # servos a thousand times softer need targets a thousand times further: beyond the limits
    soft = taking(_with_kp(hand, 1e-3), *args)
    lower, upper = joint_limits(hand)
    q_soft = np.asarray(soft["q_squeeze"])
    assert np.any((q_soft < lower) | (q_soft > upper))
    assert not soft["holdable"] and not soft["squeeze_within_limits"]
    assert "beyond the joint limits" in soft["not_holdable_because"]
    np.testing.assert_allclose(soft["forces"]["squeeze"], firm["forces"]["squeeze"])


def test_the_squeeze_is_sized_for_the_protocols_load():
    from planner.hands.description import load_hand
    from planner.plan import PlanOptions, plan
    from planner.taking import verification

    options = PlanOptions(candidates=128, refine=0)
    result = plan("sample:box", "three-finger", "lift_and_place", options)
    g, hand = result.grasp, load_hand("three-finger")
    mesh_O = result.object_model.mesh_O
    for protocol, force in (("dexgraspbench", 0.1 * 10.0), ("strict", result.mass * 9.81)):
        verdict = verification(hand, g.taking, g.X_PO, mesh_O, result.mass, result.mu0,
                               result.mu_torsion0, protocol=protocol)  # fmt: skip
        assert verdict["force"] == pytest.approx(force)
        assert verdict["squeeze_scale"] == pytest.approx(force / (result.mass * 9.81), rel=1e-12)


@pytest.mark.slow  # about 10 s: the README's suite stays near five minutes
def test_a_grasp_near_its_joint_limits_gets_the_nearest_open_posture_within_them():
    """Ranked cylinder grasps near their joint limits: no posture within them backs every
    fingertip off along its normal, so the pre-grasp is the nearest one within the limits
    that clears the object, with the clearance measured."""
    from planner.hands.collision import fingertip_clearances
    from planner.hands.description import load_hand
    from planner.hands.ik import solve_ik
    from planner.hands.ik_solver import joint_limits
    from planner.plan import PlanOptions, plan
    from planner.taking import MIN_PREGRASP_CLEARANCE, PREGRASP_CLEARANCES

    result = plan("sample:cylinder", "three-finger", "lift_and_place", PlanOptions(top_k=10))
    hand = load_hand("three-finger")

    def out_of_reach(g):  # no exact back-off within the limits
        backed_off = (g.points_O + c * g.normals_O for c in PREGRASP_CLEARANCES)
        return not any(
            np.all(solve_ik(hand, g.X_PO, p, g.normals_O, q0=g.q).success) for p in backed_off
        )

    near = [g for g in result.top if out_of_reach(g)]
    opened = [g for g in near if g.taking["pregrasp_clearance"] >= MIN_PREGRASP_CLEARANCE]
    assert opened, "some ranked cylinder grasps sit near their limits and still open"
    g = opened[0]
    t = g.taking
    q_pre = np.asarray(t["q_pregrasp"])
    lower, upper = joint_limits(hand)
    assert np.all((q_pre >= lower) & (q_pre <= upper))
    tips = fingertip_clearances(hand, q_pre, result.object_model.mesh_O, g.X_PO)
    assert t["pregrasp_clearance"] == pytest.approx(tips.min(), abs=1e-12)
    assert t["pregrasp_clearance"] >= MIN_PREGRASP_CLEARANCE
    assert t["collision_free"] and t["closing_clearance"] >= 0


def test_takings_in_one_batch_are_the_takings_one_by_one():
    """The batched inverse kinematics and path checks of :func:`planner.taking.takings` give
    every grasp the taking it gets on its own (each problem of the batch is solved alone)."""
    from planner.hands.description import load_hand
    from planner.plan import PlanOptions, plan
    from planner.taking import taking, takings

    result = plan("sample:cylinder", "three-finger", "lift_and_place", PlanOptions(top_k=6))
    hand = load_hand("three-finger")
    args = (result.object_model.mesh_O, result.mass, result.contact_model, result.mu_torsion0,
            result.mu0)  # fmt: skip
    batch = takings(hand, result.top, *args)
    assert len(batch) == len(result.top) >= 4
    for g, together in zip(result.top, batch, strict=True):
        alone = taking(hand, g, *args)
        assert together.keys() == alone.keys()
        for key in ("q_pregrasp", "q_squeeze", "pregrasp_clearance", "closing_clearance",
                    "approach_clearance"):  # fmt: skip
            np.testing.assert_allclose(together[key], alone[key], rtol=0, atol=1e-12)
        assert together["collision_free"] == alone["collision_free"]
        assert together["holdable"] == alone["holdable"]
    assert takings(hand, [], *args) == []
