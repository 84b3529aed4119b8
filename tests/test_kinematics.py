"""Finger kinematics: (2.2-5) to (2.2-12) against finite differences and Example 3-8."""

import json

import numpy as np
import pytest

from planner.contacts import contact_frames
from planner.grasp import hand_jacobian
from planner.hands.description import builtin_hands, load_hand
from planner.hands.ik_solver import joint_limits
from planner.hands.jacobians import (
    PLANAR_ROWS,
    contact_jacobians,
    hand_jacobian_at,
    hand_jacobian_from_object,
    tip_jacobian,
    tip_palm_jacobian,
    tip_palm_jacobians,
    tip_point_jacobian,
)
from planner.hands.kinematics import (
    finger_columns,
    finger_slices,
    fk_json,
    forward_kinematics,
    joint_frames,
)
from planner.reproduce.figure11 import (
    example_3_8_grasp_map,
    example_3_8_hand_jacobian,
    finger_angles,
)
from planner.transforms import se3_inverse, unskew
from tests.conftest import random_rotation

H = 1e-6


def random_postures(hand, rng, n):
    lower, upper = joint_limits(hand)
    return rng.uniform(np.maximum(lower, -np.pi), np.minimum(upper, np.pi), (n, hand.dof))


def body_twist_by_differences(hand, q, j):
    """(2.1-10): X^-1 dX/dq_j by central differences -> (..., k, 6) twists (v, omega)."""
    step = np.zeros(hand.dof)
    step[j] = H
    X = forward_kinematics(hand, q)
    dX = (forward_kinematics(hand, q + step) - forward_kinematics(hand, q - step)) / (2 * H)
    xi_hat = se3_inverse(X) @ dX
    return np.concatenate([xi_hat[..., :3, 3], unskew(xi_hat[..., :3, :3])], axis=-1)


@pytest.mark.parametrize("name", builtin_hands())
def test_tip_jacobian_is_the_derivative_of_forward_kinematics(name, rng):
    hand = load_hand(name)
    q = random_postures(hand, rng, 6)
    J_bar = tip_jacobian(hand, q)
    for i, cols in enumerate(finger_columns(hand)):
        cols = np.arange(hand.dof)[cols]  # its own joints, and those it follows (Mimic)
        rows = 3 if hand.planar else 6
        assert J_bar[i].shape == (6, rows, len(cols))
        for c, j in enumerate(cols):
            twist = body_twist_by_differences(hand, q, j)[:, i]
            if hand.planar:
                twist = twist[:, list(PLANAR_ROWS)]
            assert np.allclose(J_bar[i][..., c], twist, atol=1e-7), (name, i, j)
        for other in set(range(hand.dof)) - set(cols):  # nor with other fingers' joints
            assert np.allclose(body_twist_by_differences(hand, q, other)[:, i], 0, atol=1e-9)


@pytest.mark.parametrize("name", builtin_hands())
def test_batched_equals_one_posture_at_a_time(name, rng):
    hand = load_hand(name)
    q = random_postures(hand, rng, 3).reshape(3, 1, hand.dof)
    X = forward_kinematics(hand, q)
    frames = joint_frames(hand, q)
    assert X.shape == (3, 1, len(hand.fingers), 4, 4)
    for n in range(3):
        assert np.allclose(X[n, 0], forward_kinematics(hand, q[n, 0]))
        for i, J in enumerate(tip_jacobian(hand, q)):
            assert np.allclose(J[n, 0], tip_jacobian(hand, q[n, 0])[i])
        for i, F in enumerate(frames):
            assert F.shape[-3] == len(hand.fingers[i].joints)
            assert np.allclose(F[n, 0], joint_frames(hand, q[n, 0])[i])


@pytest.mark.parametrize("name", builtin_hands())
def test_fingers_of_one_structure_stacked_equal_one_finger_at_a_time(name, rng):
    """``tip_palm_jacobians`` and ``forward_kinematics`` evaluate the fingers of one
    structure together: the same bits as each finger's own chain."""
    from planner.hands.kinematics import _chain, _stacks

    hand = load_hand(name)
    q = random_postures(hand, rng, 10).reshape(2, 5, hand.dof)
    stacked = tip_palm_jacobians(hand, q)
    for i, (finger, cols) in enumerate(zip(hand.fingers, finger_columns(hand), strict=True)):
        X_PT, J = tip_palm_jacobian(finger, q[..., cols])
        np.testing.assert_array_equal(stacked[i][0], X_PT)
        np.testing.assert_array_equal(stacked[i][1], J)
        np.testing.assert_array_equal(forward_kinematics(hand, q)[..., i, :, :],
                                      _chain(finger, q[..., cols])[1])  # fmt: skip
    groups = [stack.fingers for stack in _stacks(hand)]
    assert sorted(i for g in groups for i in g) == list(range(len(hand.fingers)))
    if name in ("three-finger", "four-finger"):  # identical fingers: one stack
        assert groups == [tuple(range(len(hand.fingers)))]


def test_tip_point_jacobian_is_the_rotated_velocity_rows(rng):
    hand = load_hand("four-finger")
    q = random_postures(hand, rng, 4)
    X = forward_kinematics(hand, q)
    for i, cols in enumerate(finger_slices(hand)):
        p, J_p = tip_point_jacobian(hand.fingers[i], q[:, cols])
        assert np.allclose(p, X[:, i, :3, 3])
        assert np.allclose(J_p, X[:, i, :3, :3] @ tip_jacobian(hand, q)[i][:, :3])


def test_contact_jacobian_at_the_fingertip_surface(rng):
    """(2.2-7) with the offset (2.1-13): J_i gives the contact-frame velocity of the fingertip
    point at the contact (on the sphere, r from its centre) and the fingertip's rotation."""
    hand = load_hand("three-finger")
    q = random_postures(hand, rng, 5)
    X = forward_kinematics(hand, q)
    n = rng.normal(size=(5, 3, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)  # outward object normals, in the palm
    r = np.array([f.fingertip.radius for f in hand.fingers])[:, None]
    points = X[..., :3, 3] - r * n  # the fingertip surface point touching the object
    R_PC = contact_frames(-n)  # z along the inward normal
    J = contact_jacobians(hand, q, points, R_PC)
    p_T = np.einsum("...ji,...j->...i", X[..., :3, :3], points - X[..., :3, 3])  # tip frame
    for i, cols in enumerate(finger_slices(hand)):
        for c, j in enumerate(range(cols.start, cols.stop)):
            step = np.zeros(hand.dof)
            step[j] = H
            ends = [forward_kinematics(hand, q + s)[:, i] for s in (step, -step)]
            moved = [np.einsum("nij,nj->ni", E[:, :3, :3], p_T[:, i]) + E[:, :3, 3] for E in ends]
            v_P = (moved[0] - moved[1]) / (2 * H)
            v_C = np.einsum("nji,nj->ni", R_PC[:, i], v_P)
            w_T = tip_jacobian(hand, q)[i][:, 3:, c]
            w_C = np.einsum("nji,njk,nk->ni", R_PC[:, i], X[:, i, :3, :3], w_T)
            assert np.allclose(J[i][:, :3, c], v_C, atol=1e-7)
            assert np.allclose(J[i][:, 3:, c], w_C, atol=1e-12)


@pytest.mark.parametrize("model", ["frictionless", "pcwf", "soft"])
def test_hand_jacobian_is_b_transpose_j(model, rng):
    """(2.2-10), (2.2-12): the batched J_h equals planner.grasp.hand_jacobian posture by
    posture, and the object-frame entry point equals the palm-frame one."""
    hand = load_hand("three-finger")
    q = random_postures(hand, rng, 4)
    X_PO = np.eye(4)
    X_PO[:3, :3], X_PO[:3, 3] = random_rotation(rng), rng.normal(size=3) * 0.05
    p_OC = rng.normal(size=(4, 3, 3)) * 0.03
    R_OC = contact_frames(rng.normal(size=(4, 3, 3)))
    J_h = hand_jacobian_from_object(hand, q, X_PO, p_OC, R_OC, model)
    p_PC = p_OC @ X_PO[:3, :3].T + X_PO[:3, 3]
    R_PC = X_PO[:3, :3] @ R_OC
    assert np.allclose(J_h, hand_jacobian_at(hand, q, p_PC, R_PC, model))
    for n in range(4):
        J = contact_jacobians(hand, q[n], p_PC[n], R_PC[n])
        assert np.allclose(J_h[n], hand_jacobian(J, model))
        assert np.allclose(J_h[n], hand_jacobian_at(hand, q[n], p_PC[n], R_PC[n], model))


def example_3_8_contacts(theta11):
    """Object centred at (0, 2 sin theta11), alpha = 0; contacts (+-r, 0), r = 1, inward
    planar frames of planner.contacts.contact_frames: (normal, tangent)."""
    p_OC = np.array([[1.0, 0.0], [-1.0, 0.0]])
    R_OC = contact_frames(-p_OC)
    centre = np.stack([np.zeros_like(theta11), 2 * np.sin(theta11)], axis=-1)
    return p_OC + centre[..., None, :], np.broadcast_to(R_OC, (*theta11.shape, 2, 2, 2))


def test_example_3_8_hand_jacobian_identity():
    r"""J_h of (3.1-8)-(3.1-10) at the Example 3-8 postures, as an exact matrix identity.

    Our rows are contact coordinates (normal, tangent) in the planar frames of
    planner.contacts.contact_frames: contact 1 at (+1, y) has R_PC1 = [(-1, 0), (0, -1)] =
    -I, contact 2 at (-1, y) has R_PC2 = I, so J_i = R_PCi^T (d p_i / d theta_i). The
    paper's J_1 is R(alpha) (d p_1 / d theta_1), its J_2 is -R(alpha) (d p_2 / d theta_2),
    with alpha = 0. Hence J_h(ours) = diag(R_PC1^T, R_PC2^T) diag(I, -I) J_h(paper) = -J_h(paper).
    """
    hand = load_hand("planar-two-finger")
    theta11 = np.radians(np.linspace(1, 89, 45))
    q = np.stack(finger_angles(theta11), axis=-1)
    points, frames = example_3_8_contacts(theta11)
    ours = hand_jacobian_at(hand, q, points, frames)
    paper = example_3_8_hand_jacobian(theta11)
    X_PO = np.tile(np.eye(3), (len(theta11), 1, 1))  # SE(2): centre (0, 2 sin theta11)
    X_PO[:, 1, 2] = 2 * np.sin(theta11)
    p_OC = np.array([[1.0, 0.0], [-1.0, 0.0]])
    from_object = hand_jacobian_from_object(hand, q, X_PO, p_OC, contact_frames(-p_OC))
    assert np.allclose(from_object, ours)
    P = np.zeros((4, 4))
    P[:2, :2] = frames[0, 0].T @ np.eye(2)  # contact 1: R_PC1^T (paper's J_1 is palm x, y)
    P[2:, 2:] = frames[0, 1].T @ -np.eye(2)  # contact 2: R_PC2^T (-I) (paper's J_2 is -(x, y))
    assert np.allclose(P, -np.eye(4))
    assert np.allclose(ours, P @ paper, atol=1e-14)


def test_example_3_8_velocity_constraint_2_2_11():
    """J_h theta_dot = G^T (v, omega) (2.2-11) with G of (3.1-7): moving the object up at
    y_dot = 2 cos(theta11) theta11_dot, alpha = 0, needs theta_dot = (1, -2, -1, -2)
    theta11_dot. Our J_h satisfies it; the paper's J_h gives -G^T (v, omega)."""
    hand = load_hand("planar-two-finger")
    theta11 = np.radians(np.linspace(5, 85, 17))
    q = np.stack(finger_angles(theta11), axis=-1)
    points, frames = example_3_8_contacts(theta11)
    theta_dot = np.array([1.0, -2.0, -1.0, -2.0])
    twist = np.stack([0 * theta11, 2 * np.cos(theta11), 0 * theta11], axis=-1)
    G = example_3_8_grasp_map()
    lam = twist @ G
    assert np.allclose(hand_jacobian_at(hand, q, points, frames) @ theta_dot, lam)
    assert np.allclose(example_3_8_hand_jacobian(theta11) @ theta_dot, -lam)


def test_planar_finger_jacobians_are_the_papers_brackets(rng):
    """Off the Example 3-8 constraint too: the palm-frame velocity rows of our fingertip
    Jacobians are the right-hand factors of (3.1-9) and (3.1-10) (l1 = l2 = 1)."""
    hand = load_hand("planar-two-finger")
    q = rng.uniform(-np.pi, np.pi, (20, 4))
    t11, t12, t21, t22 = q.T
    finger1 = np.stack(
        [
            np.stack([-np.sin(t11) - np.sin(t11 + t12), -np.sin(t11 + t12)], -1),
            np.stack([np.cos(t11) + np.cos(t11 + t12), np.cos(t11 + t12)], -1),
        ],
        -2,
    )
    finger2 = np.stack(
        [
            np.stack([-np.sin(t21) - np.sin(t21 - t22), np.sin(t21 - t22)], -1),
            np.stack([np.cos(t21) + np.cos(t21 - t22), -np.cos(t21 - t22)], -1),
        ],
        -2,
    )
    X = forward_kinematics(hand, q)
    J_bar = tip_jacobian(hand, q)
    for i, expected in enumerate((finger1, finger2)):
        assert np.allclose(X[:, i, :2, :2] @ J_bar[i][:, :2], expected, atol=1e-14)
        assert np.allclose(J_bar[i][:, 2], [1, 1] if i == 0 else [1, -1])  # omega_z


def test_fk_json_and_its_errors():
    hand = load_hand("planar-two-finger")
    out = fk_json(hand, {"theta11": 0.5, "theta12": 0.0, "theta21": np.pi, "theta22": 0.0})
    assert json.loads(json.dumps(out)) == out
    assert np.allclose(out["fingers"][0]["position"], [1 + 2 * np.cos(0.5), 2 * np.sin(0.5), 0])
    assert np.allclose(out["fingers"][1]["position"], [-3, 0, 0], atol=1e-12)
    assert out["within_limits"]["theta21"]
    assert fk_json(hand, [0.5, 0.0, np.pi, 0.0]) == out
    with pytest.raises(ValueError, match="unknown joint 'theta13'"):
        fk_json(hand, {"theta11": 0, "theta12": 0, "theta13": 0, "theta22": 0})
    with pytest.raises(ValueError, match="missing joint 'theta22'"):
        fk_json(hand, {"theta11": 0, "theta12": 0, "theta21": 0})
    with pytest.raises(ValueError, match="expected 4 values in the order theta11"):
        fk_json(hand, [0, 0, 0])
    with pytest.raises(ValueError, match="theta12: expected a number"):
        fk_json(hand, [0, "x", 0, 0])
    with pytest.raises(ValueError, match=r"q: expected shape \(\.\.\., 4\)"):
        forward_kinematics(hand, np.zeros(5))
