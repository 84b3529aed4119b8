"""Parallel-jaw grippers and coupled joints (issue 15): patch contacts that put two pads in
force closure, a "found" that means a measure above 0, the built-in ``parallel-jaw`` taking a
box and holding it in MuJoCo, and couplings (:class:`planner.hands.model.Mimic`) through the
description, the Jacobian and the generated MuJoCo scene."""

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from planner.evaluate import evaluate_grasp
from planner.grasp_scores import primitive_wrenches
from planner.hands.description import HandError, hand_from_dict, load_hand
from planner.hands.description_writer import hand_to_dict
from planner.hands.ik_solver import joint_limits
from planner.hands.jacobians import tip_jacobian
from planner.hands.kinematics import coupled_values, forward_kinematics
from planner.hands.model import Mimic
from planner.physics.scene import build_scene
from planner.plan import PlanOptions, plan

HALF_WIDTH = 0.03
MU, PATCH = 0.5, 0.01
MU_TORSION = 2.0 / 3.0 * MU * PATCH  # a uniformly pressed disc of radius PATCH
PADS = {
    "contacts": [
        {"point": [0.0, HALF_WIDTH, 0.0], "normal": [0.0, 1.0, 0.0]},
        {"point": [0.0, -HALF_WIDTH, 0.0], "normal": [0.0, -1.0, 0.0]},
    ],
    "normals": "outward",
    "mu": MU,
    "mu_torsion": MU_TORSION,
}


def test_two_pads_are_in_force_closure_as_patch_contacts_not_as_points():
    soft = evaluate_grasp({**PADS, "contact_model": "soft"})
    point = evaluate_grasp({**PADS, "contact_model": "pcwf"})
    assert soft["force_closure"] and soft["epsilon_l1"] > 0
    # two point contacts cannot resist a torque about the line through them
    assert not point["force_closure"] and point["epsilon_l1"] == 0


def test_pad_wrench_supports_against_a_hand_computation():
    """The L1 wrench hull's support along the axes, by hand: a unit normal force at the pad
    at y = -w pushes +y (support 1); the torsion of a patch is mu_t per newton of normal
    force (support mu_t / r about y, torques divided by the torque scale r = w); a tangential
    force mu at y = +-w along z makes a torque w mu about x (support mu). epsilon_L1, the
    largest ball in the hull, is at most each of them."""
    points = np.array([c["point"] for c in PADS["contacts"]])[None]
    normals = np.array([c["normal"] for c in PADS["contacts"]])[None]
    mu, mu_t = np.full((1, 2), MU), np.full((1, 2), MU_TORSION)
    _, W, _ = primitive_wrenches(points, normals, "soft", mu, mu_t, 8, HALF_WIDTH)
    support = W[0].max(axis=1)  # (6,): f_x, f_y, f_z, tau_x, tau_y, tau_z (scaled)
    assert support[1] == pytest.approx(1.0)
    assert support[4] == pytest.approx(MU_TORSION / HALF_WIDTH)
    # the 8-edge cone is inscribed: between mu cos(pi / 8) and mu, whatever the tangent frame
    assert MU * np.cos(np.pi / 8) - 1e-12 <= support[3] <= MU + 1e-12
    soft = evaluate_grasp({**PADS, "contact_model": "soft"})
    assert soft["torque_scale"] == pytest.approx(HALF_WIDTH)
    assert 0 < soft["epsilon_l1"] <= support.min() + 1e-12


def test_the_built_in_parallel_jaw_defaults_to_patch_contacts_and_epsilon():
    hand = load_hand("parallel-jaw")
    assert hand.dof == 1 and hand.contact_model == "soft" and hand.default_measure == "epsilon"
    assert hand.joint_names == ["left_jaw"]
    assert hand.fingers[1].joints[0].mimic == Mimic("left_jaw", 1.0, 0.0)
    assert hand.mu_torsion == pytest.approx(2.0 / 3.0 * hand.mu * PATCH)
    # one motor: the pads are symmetric about the palm's mid-plane y = 0
    X = forward_kinematics(hand, [0.03])
    np.testing.assert_allclose(X[:, :3, 3], [[0, 0.03, 0.044], [0, -0.03, 0.044]], atol=1e-12)
    # the pads face each other: fingertip z (the pad's outward normal) along -y and +y
    np.testing.assert_allclose(X[:, :3, 2], [[0, -1, 0], [0, 1, 0]], atol=1e-12)
    assert hand_from_dict(hand_to_dict(hand)).default_measure == "epsilon"


@pytest.fixture(scope="module")
def jaw_plan():
    options = PlanOptions(candidates=128, time_budget=120.0, verify="dexgraspbench", seed=1)
    return plan("sample:box", "parallel-jaw", "lift_and_place", options)


def test_the_parallel_jaw_takes_a_box_and_it_holds_in_mujoco(jaw_plan):
    result = jaw_plan
    assert not result.budget_exhausted  # the answer does not depend on the machine's speed
    assert result.found and result.measure == "epsilon" and result.contact_model == "soft"
    g = result.grasp
    assert g.pm > 0 and g.measures["force_closure"]
    assert g.pm == pytest.approx(g.measures["epsilon_l1"])
    # the pads press on opposite faces: outward normals opposed
    assert np.dot(g.normals_O[0], g.normals_O[1]) < -0.95
    assert result.verification["held"] >= 1
    assert g.taking["verification"]["held"]
    # one joint variable: the jaws are equally open, the palm on their mid-plane
    assert len(g.q) == 1
    tips = forward_kinematics(load_hand("parallel-jaw"), g.q)[:, :3, 3]
    assert tips[0, 1] == pytest.approx(-tips[1, 1], abs=1e-12) and tips[0, 1] > 0


def test_a_measure_of_zero_is_not_a_grasp():
    """The jaws can neither impart nor resist object motion, so with gamma = 1 the task
    measure is mu_t = 0 for every grasp: nothing is found, and the reason says why."""
    options = PlanOptions(measure="task", gamma=1.0, candidates=64, refine=0, time_budget=120.0)
    result = plan("sample:box", "parallel-jaw", "lift_and_place", options)
    assert not result.budget_exhausted
    assert not result.found and result.grasp is None and result.top == []
    assert result.counts.zero_measure > 0 and result.counts.scored == 0
    assert f"each of the {result.counts.zero_measure} reachable" in result.reason
    assert "scored 0 on the chosen measure" in result.reason


# --------------------------------------------------------------------------------------------
# coupled joints
# --------------------------------------------------------------------------------------------

COUPLED = {
    "name": "coupled",
    "fingers": [
        {
            "name": "finger",
            "joints": [
                {
                    "name": "proximal",
                    "type": "revolute",
                    "axis": [0, 1, 0],
                    "limits": {"lower": -1.0, "upper": 1.0},
                    "link": {"capsules": [{"a": [0, 0, 0], "b": [0, 0, 0.04], "radius": 0.01}]},
                },
                {
                    "name": "distal",
                    "type": "revolute",
                    "axis": [0, 1, 0],
                    "origin": {"xyz": [0, 0, 0.05]},
                    "limits": {"lower": 0.0, "upper": 1.2},
                    "mimic": {"joint": "proximal", "multiplier": 0.8, "offset": 0.1},
                    "link": {"capsules": [{"a": [0, 0, 0], "b": [0, 0, 0.02], "radius": 0.01}]},
                },
            ],
            "tip": {
                "origin": {"xyz": [0, 0, 0.03]},
                "shape": "sphere",
                "radius": 0.01,
                "patch_radius": 0.004,
            },
        }
    ],
}


def _uncoupled(hand):
    finger = hand.fingers[0]
    joints = tuple(replace(j, mimic=None) for j in finger.joints)
    return replace(hand, fingers=(replace(finger, joints=joints),))


def test_a_coupled_joint_moves_with_its_leader_and_adds_its_column():
    """Two computations: the coupled hand at q, and the same chain with the coupling removed
    at (q, 0.8 q + 0.1). FK agrees; J's one column is the free chain's columns combined."""
    hand = hand_from_dict(COUPLED)
    free = _uncoupled(hand)
    assert hand.dof == 1 and hand.joint_names == ["proximal"] and free.dof == 2
    for q in (-0.7, 0.0, 0.4):
        full = [q, 0.8 * q + 0.1]
        np.testing.assert_allclose(forward_kinematics(hand, [q]), forward_kinematics(free, full))
        (J,) = tip_jacobian(hand, [q])
        (J_free,) = tip_jacobian(free, full)
        np.testing.assert_allclose(J[:, 0], J_free[:, 0] + 0.8 * J_free[:, 1], atol=1e-12)
    assert coupled_values(hand, [0.5])[0] == ["distal"]
    np.testing.assert_allclose(coupled_values(hand, [0.5])[1], [0.5])
    # distal in [0, 1.2] keeps proximal in [-0.125, 1.375], cut to its own [-1, 1]
    lower, upper = joint_limits(hand)
    np.testing.assert_allclose([lower[0], upper[0]], [-0.125, 1.0])
    again = hand_from_dict(hand_to_dict(hand))
    assert again.fingers[0].joints[1].mimic == Mimic("proximal", 0.8, 0.1)


def test_a_coupling_to_an_unknown_joint_is_refused_with_its_path():
    bad = {**COUPLED, "fingers": [dict(COUPLED["fingers"][0])]}
    joints = [dict(j) for j in bad["fingers"][0]["joints"]]
    joints[1]["mimic"] = {"joint": "thumb_base"}
    bad["fingers"][0]["joints"] = joints
    with pytest.raises(HandError, match=r"fingers\[0\]\.joints.*'thumb_base'.*actuated: proximal"):
        hand_from_dict(bad, "bad.yaml")
    joints[1]["mimic"] = {"joint": "proximal", "gain": 2}
    with pytest.raises(HandError, match=r"mimic"):
        hand_from_dict(bad, "bad.yaml")


def test_the_generated_mujoco_scene_holds_a_coupled_joint_to_its_leader():
    """No servo on the coupled joint, an equality instead: after the leader's servo moves it,
    the coupled joint follows at 0.8 q + 0.1, and set_posture puts it there directly."""
    hand = hand_from_dict(COUPLED)
    scene = build_scene(hand)
    m, d = scene.model, scene.data
    assert m.nu == 1 and m.neq == 1
    distal = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "distal")]
    scene.set_posture(np.array([0.3]))
    assert d.qpos[distal] == pytest.approx(0.8 * 0.3 + 0.1)
    d.ctrl[scene.actuators] = 0.6
    for _ in range(2000):
        mujoco.mj_step(m, d)
    q = d.qpos[scene.qpos_hand[0]]
    assert q == pytest.approx(0.6, abs=0.02)
    assert d.qpos[distal] == pytest.approx(0.8 * q + 0.1, abs=1e-3)
