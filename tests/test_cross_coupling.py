"""Couplings across fingers (issue 15 item 1): a joint of finger b mimics a joint of finger a.

Truths checked, each against an independent computation: forward kinematics, every joint
frame and the Jacobians equal those of the same hand with the couplings removed, evaluated at
the coupled values, with the columns combined by the chain rule (J = J_free A for q_free =
A q + c); the fingertip Jacobians and J_h equal central differences of forward kinematics and
of contact-point motion; the joint limits are the closed-form intersection; IK with the palm
fixed (the tied fingers solved together) and free reaches postures of the coupled hand; the
CasADi J_h and frames of the refinement equal the numpy ones; the Lagrangian dynamics are the
free hand's reduced by A (M = A^T M_free A, N = A^T N_free); MuJoCo's equality keeps the
coupled joint on its leader under simulation; the description refuses couplings to joints
that are not actuated, naming the field.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import mujoco
import numpy as np
import pytest

from planner.contacts import contact_frames
from planner.control.dynamics import hand_dynamics
from planner.grasp import wrench_basis
from planner.hands.description import HandError, hand_from_dict
from planner.hands.description_writer import hand_to_dict
from planner.hands.ik import _groups, solve_ik
from planner.hands.ik_palm_free import solve_ik_palm_free
from planner.hands.ik_solver import joint_limits
from planner.hands.jacobians import hand_jacobian_at, tip_jacobian
from planner.hands.kinematics import (
    coupled_values,
    finger_columns,
    finger_slices,
    forward_kinematics,
    joint_frames,
)
from planner.lifted import hand_jacobian_sx
from planner.nlp_terms import finger_frames
from planner.physics.scene import build_scene
from planner.transforms import se3_inverse, unskew

H = 1e-6
A1 = (-0.6, 0.2)  # b2 = -0.6 a1 + 0.2: finger b follows finger a
B1 = (0.01, 0.01)  # b3 = 0.01 b1 + 0.01: and a coupling within finger b


def _inertial(com):
    return {"mass": 0.02, "com": com, "inertia": {"ixx": 2e-6, "iyy": 3e-6, "izz": 1e-6}}


def _link(length):
    return {
        "capsules": [{"a": [0, 0, 0], "b": [0, 0, length], "radius": 0.006}],
        "inertial": _inertial([0, 0, length / 2]),
    }


def _tip(length):
    return {"origin": {"xyz": [0, 0, length]}, "shape": "sphere", "radius": 0.008,
            "patch_radius": 0.003}  # fmt: skip


CROSS = {
    "name": "cross",
    "fingers": [
        {
            "name": "a",
            "joints": [
                {"name": "a1", "type": "revolute", "axis": [0, 1, 0],
                 "origin": {"xyz": [0.02, 0, 0]}, "limits": {"lower": -1.0, "upper": 1.0},
                 "link": _link(0.05)},
                {"name": "a2", "type": "revolute", "axis": [1, 0, 0],
                 "origin": {"xyz": [0, 0, 0.05], "rpy": [0, 0, 0.3]},
                 "limits": {"lower": -1.0, "upper": 1.2}, "link": _link(0.03)},
            ],
            "tip": _tip(0.03),
        },
        {
            "name": "b",
            "joints": [
                {"name": "b1", "type": "revolute", "axis": [0, 0, 1],
                 "origin": {"xyz": [-0.02, 0, 0]}, "limits": {"lower": -1.0, "upper": 1.0},
                 "link": _link(0.01)},
                {"name": "b2", "type": "revolute", "axis": [0, 1, 0],
                 "origin": {"xyz": [0, 0, 0.01], "rpy": [0.2, 0, 0]},
                 "limits": {"lower": -0.2, "upper": 1.5},
                 "mimic": {"joint": "a1", "multiplier": A1[0], "offset": A1[1]},
                 "link": _link(0.04)},
                {"name": "b3", "type": "prismatic", "axis": [0, 0, 1],
                 "origin": {"xyz": [0, 0, 0.04]}, "limits": {"lower": 0.0, "upper": 0.03},
                 "mimic": {"joint": "b1", "multiplier": B1[0], "offset": B1[1]},
                 "link": _link(0.02)},
            ],
            "tip": _tip(0.02),
        },
    ],
}  # fmt: skip

# q = (a1, a2, b1); the free hand's q_free = (a1, a2, b1, b2, b3) = A q + c
A = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [A1[0], 0, 0], [0, 0, B1[0]]], float)
C = np.array([0, 0, 0, A1[1], B1[1]])


@pytest.fixture(scope="module")
def hand():
    return hand_from_dict(CROSS)


@pytest.fixture(scope="module")
def free(hand):
    fingers = tuple(
        replace(f, joints=tuple(replace(j, mimic=None) for j in f.joints)) for f in hand.fingers
    )
    return replace(hand, fingers=fingers)


def _postures(hand, rng, n):
    lower, upper = joint_limits(hand)
    return lower + (upper - lower) * rng.uniform(0.05, 0.95, (n, hand.dof))


def _full(hand, J):
    """Per-finger Jacobians (..., r, n_i) placed in the columns of q: (..., k, r, m)."""
    out = np.zeros((*J[0].shape[:-1][:-1], len(J), J[0].shape[-2], hand.dof))
    for i, (J_i, cols) in enumerate(zip(J, finger_columns(hand), strict=True)):
        out[..., i, :, np.arange(hand.dof)[cols]] = np.moveaxis(J_i, -1, 0)
    return out


def test_the_structure_of_a_coupling_across_fingers(hand, free):
    assert hand.dof == 3 and hand.joint_names == ["a1", "a2", "b1"] and free.dof == 5
    assert hand.fingers[1].variables == ("b1", "a1") and hand.fingers[1].leaders == ("a1",)
    assert finger_slices(hand) == [slice(0, 2), slice(2, 3)]
    assert finger_columns(hand)[0] == slice(0, 2)
    np.testing.assert_array_equal(finger_columns(hand)[1], [2, 0])
    assert free.finger_columns == (slice(0, 2), slice(2, 5))  # uncoupled: the slices
    names, values = coupled_values(hand, [0.5, 0.1, -0.4])
    assert names == ["b2", "b3"]
    np.testing.assert_allclose(values, [A1[0] * 0.5 + A1[1], B1[0] * -0.4 + B1[1]])
    # b2 = -0.6 a1 + 0.2 >= -0.2 keeps a1 <= 2/3; b3 in [0, 0.03] keeps b1 in [-1, 2]
    lower, upper = joint_limits(hand)
    np.testing.assert_allclose(lower, [-1.0, -1.0, -1.0])
    np.testing.assert_allclose(upper, [2 / 3, 1.2, 1.0])
    assert _groups(hand)[0][0] == [0, 1]  # the tied fingers are one IK problem
    assert [g[0] for g in _groups(free)] == [[0], [1]]
    again = hand_from_dict(hand_to_dict(hand))
    assert again.fingers[1].joints[1].mimic == hand.fingers[1].joints[1].mimic


def test_kinematics_equal_the_uncoupled_hand_at_the_coupled_values(hand, free, rng):
    """FK, every joint frame (what the collision checks use), the fingertip Jacobians and J_h
    of the coupled hand at q are the free hand's at A q + c, with J = J_free A."""
    q = _postures(hand, rng, 4)
    q_free = q @ A.T + C
    np.testing.assert_allclose(forward_kinematics(hand, q), forward_kinematics(free, q_free))
    for F, F_free in zip(joint_frames(hand, q), joint_frames(free, q_free), strict=True):
        np.testing.assert_allclose(F, F_free, atol=1e-15)
    J = _full(hand, tip_jacobian(hand, q))
    J_free = _full(free, tip_jacobian(free, q_free))
    np.testing.assert_allclose(J, J_free @ A, atol=1e-14)
    assert np.min(np.abs(J[:, 1, :, 0]).max(axis=-1)) > 1e-3  # finger b moves with a1
    tips = forward_kinematics(hand, q)[..., :3, 3]
    frames = contact_frames(rng.normal(size=(4, 2, 3)))
    J_h = hand_jacobian_at(hand, q, tips, frames, "soft")
    J_h_free = hand_jacobian_at(free, q_free, tips, frames, "soft")
    assert J_h.shape == (4, 8, 3)
    np.testing.assert_allclose(J_h, J_h_free @ A, atol=1e-14)


def test_tip_jacobians_equal_central_differences(hand, rng):
    """(2.1-10) by differences, column by column of q: finger b's twist has a column in a1."""
    for q in _postures(hand, rng, 3):
        X = forward_kinematics(hand, q)
        J = _full(hand, tip_jacobian(hand, q))
        for j in range(hand.dof):
            step = np.zeros(hand.dof)
            step[j] = H
            dX = (forward_kinematics(hand, q + step) - forward_kinematics(hand, q - step)) / (2 * H)
            M = se3_inverse(X) @ dX
            twist = np.concatenate([M[..., :3, 3], unskew(M[..., :3, :3])], axis=-1)
            np.testing.assert_allclose(J[..., j], twist, atol=1e-8)


def test_hand_jacobian_equals_differences_of_contact_motion(hand, rng):
    """J_h theta-dot = B^T (v_C, omega_C): the contact-frame velocity of the fingertip point
    at each contact and the fingertip's angular velocity, both by central differences."""
    for model in ("pcwf", "soft"):
        q = _postures(hand, rng, 1)[0]
        X = forward_kinematics(hand, q)
        n = rng.normal(size=(2, 3))
        n /= np.linalg.norm(n, axis=-1, keepdims=True)  # outward object normals
        points = X[:, :3, 3] - 0.008 * n  # on the fingertip spheres
        R_PC = contact_frames(-n)
        p_T = np.einsum("kji,kj->ki", X[:, :3, :3], points - X[:, :3, 3])
        J_h = hand_jacobian_at(hand, q, points, R_PC, model)
        B_T = wrench_basis(model).T
        for j in range(hand.dof):
            step = np.zeros(hand.dof)
            step[j] = H
            E = [forward_kinematics(hand, q + s) for s in (step, -step)]
            moved = [np.einsum("kij,kj->ki", e[:, :3, :3], p_T) + e[:, :3, 3] for e in E]
            v = (moved[0] - moved[1]) / (2 * H)
            W = (E[0][:, :3, :3] - E[1][:, :3, :3]) / (2 * H) @ np.swapaxes(X[:, :3, :3], 1, 2)
            twist_C = np.concatenate(
                [np.einsum("kji,kj->ki", R_PC, v), np.einsum("kji,kj->ki", R_PC, unskew(W))], -1
            )
            expected = np.concatenate([B_T @ t for t in twist_C])
            np.testing.assert_allclose(J_h[:, j], expected, atol=1e-8)


def _contacts(hand, q, X_PO, rng):
    """Contacts in O that the fingertips touch at q: points and outward normals."""
    tips = forward_kinematics(hand, q)[:, :3, 3]
    n_P = rng.normal(size=(2, 3))
    n_P /= np.linalg.norm(n_P, axis=-1, keepdims=True)
    points_P = tips - 0.008 * n_P
    X_OP = se3_inverse(X_PO)
    return points_P @ X_OP[:3, :3].T + X_OP[:3, 3], n_P @ X_OP[:3, :3].T


def test_ik_with_the_palm_fixed_reaches_postures_of_the_coupled_hand(hand, free, rng):
    """The two tied fingers solved as one problem: every fingertip on its target, within the
    limits; the free hand at the coupled values of the answer puts its tips there too."""
    q_true = _postures(hand, rng, 6)
    X_PO = np.eye(4)
    X_PO[:3, 3] = [0.0, 0.01, 0.06]
    cases = [_contacts(hand, q, X_PO, rng) for q in q_true]
    points, normals = np.array([c[0] for c in cases]), np.array([c[1] for c in cases])
    result = solve_ik(hand, X_PO, points, normals, tol=1e-7)
    assert result.success.all() and result.residuals.max() < 1e-7
    targets = forward_kinematics(hand, q_true)[..., :3, 3]
    tips_free = forward_kinematics(free, result.q @ A.T + C)[..., :3, 3]
    np.testing.assert_allclose(tips_free, targets, atol=1e-7)


def test_ik_with_the_palm_free_reaches_postures_of_the_coupled_hand(hand, rng):
    q_true = _postures(hand, rng, 3)
    X_PO = np.eye(4)
    X_PO[:3, 3] = [0.0, 0.01, 0.06]
    cases = [_contacts(hand, q, X_PO, rng) for q in q_true]
    points, normals = np.array([c[0] for c in cases]), np.array([c[1] for c in cases])
    result = solve_ik_palm_free(hand, points, normals, tol=1e-7)
    assert result.success.all()
    tips = forward_kinematics(hand, result.q)[..., :3, 3]
    centres = np.einsum("nij,nkj->nki", result.X_PO[..., :3, :3], points + 0.008 * normals)
    np.testing.assert_allclose(tips, centres + result.X_PO[:, None, :3, 3], atol=1e-7)


def test_the_casadi_frames_and_hand_jacobian_equal_the_numpy_ones(hand, rng):
    q = _postures(hand, rng, 1)[0]
    frames = [
        finger_frames(f, ca.DM(q[cols]))[0]
        for f, cols in zip(hand.fingers, finger_columns(hand), strict=True)
    ]
    for F, F_np in zip(frames, joint_frames(hand, q), strict=True):
        np.testing.assert_allclose(np.array([np.asarray(ca.evalf(X)) for X in F]), F_np)
    X = forward_kinematics(hand, q)
    points = X[:, :3, 3] + [[0, 0, 0.008], [0.008, 0, 0]]
    R_PC = contact_frames(rng.normal(size=(2, 3)))
    J_sx = hand_jacobian_sx(hand, frames, [ca.DM(p) for p in points],
                            [ca.DM(R) for R in R_PC], "soft")  # fmt: skip
    np.testing.assert_allclose(
        np.asarray(ca.evalf(J_sx)), hand_jacobian_at(hand, q, points, R_PC, "soft"), atol=1e-14
    )


def test_the_dynamics_are_the_free_hands_reduced_by_the_coupling(hand, free, rng):
    """q_free = A q + c: M = A^T M_free A, N = A^T N_free(q_free, A qd), J = J_free A."""
    coupled, loose = hand_dynamics(hand), hand_dynamics(free)
    q, qd = _postures(hand, rng, 1)[0], rng.normal(size=3)
    M, N, p, J, _ = coupled.terms(q, qd)
    M_f, N_f, p_f, J_f, _ = loose.terms(A @ q + C, A @ qd)
    np.testing.assert_allclose(M, A.T @ M_f @ A, atol=1e-15)
    np.testing.assert_allclose(N, A.T @ N_f, atol=1e-12)
    np.testing.assert_allclose(p, p_f, atol=1e-15)
    np.testing.assert_allclose(J, J_f @ A, atol=1e-14)
    assert abs(M[0, 2]) + abs(M[2, 0]) > 0  # finger b's inertia couples a1 and b1


def test_the_mujoco_scene_holds_the_coupled_joint_to_its_leader_on_another_finger(hand):
    """Servos only on a1, a2, b1; equalities (global joint names) move b2 with a1 and b3 with
    b1 under simulation, and set_posture puts them there directly."""
    scene = build_scene(hand)
    m, d = scene.model, scene.data
    assert m.nu == 3 and m.neq == 2
    adr = {n: m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]
           for n in ("b2", "b3")}  # fmt: skip
    scene.set_posture(np.array([0.3, 0.0, 0.5]))
    assert d.qpos[adr["b2"]] == pytest.approx(A1[0] * 0.3 + A1[1])
    assert d.qpos[adr["b3"]] == pytest.approx(B1[0] * 0.5 + B1[1])
    d.ctrl[scene.actuators] = [-0.5, 0.4, -0.6]
    for _ in range(3000):
        mujoco.mj_step(m, d)
    a1, _, b1 = d.qpos[scene.qpos_hand]
    assert a1 == pytest.approx(-0.5, abs=0.02) and b1 == pytest.approx(-0.6, abs=0.02)
    assert d.qpos[adr["b2"]] == pytest.approx(A1[0] * a1 + A1[1], abs=1e-3)
    assert d.qpos[adr["b3"]] == pytest.approx(B1[0] * b1 + B1[1], abs=1e-4)


@pytest.mark.parametrize(
    ("leader", "why"),
    [
        ("c1", r"'c1', which is not an actuated joint of the hand \(actuated: a1, a2, b1\)"),
        ("b3", r"'b3', which is not an actuated joint"),  # coupled itself, on its own finger
    ],
)
def test_a_coupling_to_a_joint_that_is_not_actuated_is_refused_with_its_path(leader, why):
    bad = hand_to_dict(hand_from_dict(CROSS))
    bad["fingers"][1]["joints"][1]["mimic"]["joint"] = leader
    with pytest.raises(HandError, match=r"bad\.yaml: fingers\[1\]\.joints\[1\]\.mimic\.joint: "
                       + r".*'b2' mimics " + why):  # fmt: skip
        hand_from_dict(bad, "bad.yaml")


def test_a_coupling_to_a_coupled_joint_of_another_finger_is_refused():
    bad = hand_to_dict(hand_from_dict(CROSS))
    bad["fingers"][0]["joints"][1]["mimic"] = {"joint": "b2"}  # a2 -> b2, itself coupled
    with pytest.raises(HandError, match=r"fingers\[0\]\.joints\[1\]\.mimic\.joint: .*'b2'"):
        hand_from_dict(bad, "bad.yaml")


def test_the_hand_summary_shows_the_couplings(hand):
    from planner.hands.description_writer import hand_summary

    summary = hand_summary(hand)
    assert summary["dof"] == 3 and [f["dof"] for f in summary["fingers"]] == [2, 1]
    b2 = summary["fingers"][1]["joints"][1]
    assert b2["mimic"] == {"joint": "a1", "multiplier": A1[0], "offset": A1[1]}
    assert "mimic" not in summary["fingers"][0]["joints"][0]


def test_hands_fk_gives_the_coupled_joints_values(hand):
    from planner.hands.kinematics import fk_json

    out = fk_json(hand, {"a1": 0.5, "a2": 0.0, "b1": -0.4})
    assert list(out["q"]) == ["a1", "a2", "b1"]
    assert out["coupled"] == pytest.approx({"b2": A1[0] * 0.5 + A1[1], "b3": B1[0] * -0.4 + B1[1]})
    tips = forward_kinematics(hand, [0.5, 0.0, -0.4])
    np.testing.assert_allclose(out["fingers"][1]["X_PT"], tips[1])


def test_the_model_refuses_a_leader_that_is_not_an_actuated_joint_of_the_hand(hand):
    """Hand (not only the description) checks leaders on other fingers, with the indices of
    the coupled joint; a Finger alone takes an unknown name as a leader on another finger."""
    from planner.hands.model import CouplingError, Mimic

    a, b = hand.fingers
    lone = replace(b, joints=(b.joints[0], replace(b.joints[1], mimic=replace(
        b.joints[1].mimic, joint="elsewhere")), b.joints[2]))  # fmt: skip
    assert lone.leaders == ("elsewhere",) and lone.variables == ("b1", "elsewhere")
    with pytest.raises(CouplingError, match=r"'b2' mimics 'elsewhere'") as caught:
        replace(hand, fingers=(a, lone))
    assert (caught.value.finger, caught.value.joint) == (1, 1)
    with pytest.raises(CouplingError, match=r"'b2' mimics 'a1', .*\(actuated: b1\)"):
        replace(hand, fingers=(b,))  # finger a, with a1, gone
    with pytest.raises(CouplingError, match=r"'b3' mimics 'b2'.*actuated here: b1") as caught:
        replace(b, joints=(*b.joints[:2], replace(b.joints[2], mimic=Mimic("b2"))))
    assert (caught.value.finger, caught.value.joint) == (None, 2)


def test_limits_that_no_value_of_a_leader_on_another_finger_meets_are_refused(hand):
    a, b = hand.fingers
    # b2 = -0.6 a1 + 0.2 within [1.4, 1.5] needs a1 <= -2, outside a1's [-1, 1]
    narrow = replace(b, joints=(b.joints[0], replace(b.joints[1], lower=1.4), b.joints[2]))
    with pytest.raises(ValueError, match=r"finger 'b': no value of joint 'a1' keeps its "
                       r"coupled joint 'b2' within \[1.4, 1.5\]"):  # fmt: skip
        joint_limits(replace(hand, fingers=(a, narrow)))


def test_hand_jacobian_takes_columns_and_m_together():
    from planner.grasp import hand_jacobian

    J = [np.ones((6, 1)), np.ones((6, 1))]
    with pytest.raises(ValueError, match=r"columns .* and m together"):
        hand_jacobian(J, "pcwf", columns=[slice(0, 1), np.array([0])])
    with pytest.raises(ValueError, match=r"columns .* and m together"):
        hand_jacobian(J, "pcwf", columns=[slice(0, 1)], m=1)
    shared = hand_jacobian(J, "pcwf", columns=[slice(0, 1), np.array([0])], m=1)
    np.testing.assert_array_equal(shared, np.ones((6, 1)))  # both contacts in column 0


def test_link_clearances_are_the_uncoupled_hands_at_the_coupled_values(hand, free, rng):
    """The collision checks move finger b's links with a1: the clearances of every piece from
    a box equal the free hand's at A q + c, and they change when only a1 moves."""
    import trimesh

    from planner.hands.collision import link_clearances

    box = trimesh.creation.box(extents=[0.04, 0.04, 0.02])
    X_PO = np.eye(4)
    X_PO[:3, 3] = [0.0, 0.0, 0.09]
    q = _postures(hand, rng, 3)
    ours = link_clearances(hand, q, box, X_PO)
    np.testing.assert_allclose(ours, link_clearances(free, q @ A.T + C, box, X_PO), atol=1e-12)
    moved = q.copy()
    moved[:, 0] += 0.2
    b_pieces = slice(-3, None)  # finger b's three capsules come last
    assert np.all(np.abs(link_clearances(hand, moved, box, X_PO)[:, b_pieces] - ours[:, b_pieces])
                  .max(axis=-1) > 1e-4)  # fmt: skip
