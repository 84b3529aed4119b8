"""Inverse kinematics: fingertip surfaces on given contacts, fixed object pose or palm free."""

import numpy as np
import pytest

from planner.hands.description import builtin_hands, load_hand
from planner.hands.ik import solve_ik
from planner.hands.ik_palm_free import solve_ik_palm_free
from planner.hands.ik_solver import fingertip_targets, joint_limits
from planner.hands.kinematics import forward_kinematics
from tests.conftest import random_rotation

TOL = 1e-6


def random_pose(rng, planar=False, scale=0.05):
    X = np.eye(4)
    if planar:
        c, s = np.cos(a := rng.uniform(-np.pi, np.pi)), np.sin(a)
        X[:2, :2] = [[c, -s], [s, c]]
        X[:2, 3] = rng.normal(size=2) * scale
    else:
        X[:3, :3], X[:3, 3] = random_rotation(rng), rng.normal(size=3) * scale
    return X


def reachable_contacts(hand, rng, n, X_PO):
    """Contacts from random postures within the limits: the fingertip surface point along a
    random outward normal, expressed in the object frame of X_PO."""
    lower, upper = joint_limits(hand)
    q = rng.uniform(np.maximum(lower, -np.pi), np.minimum(upper, np.pi), (n, hand.dof))
    centres = forward_kinematics(hand, q)[..., :3, 3]
    normals = rng.normal(size=centres.shape)
    if hand.planar:
        normals[..., 2] = 0
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    radii = np.array([f.fingertip.radius for f in hand.fingers])[:, None]
    points_P = centres - radii * normals
    X_OP = np.linalg.inv(X_PO)
    points_O = points_P @ X_OP[:3, :3].T + X_OP[:3, 3]
    return q, points_O, normals @ X_OP[:3, :3].T


@pytest.mark.parametrize("name", builtin_hands())
def test_reachable_contacts_are_reached(name, rng):
    hand = load_hand(name)
    X_PO = random_pose(rng, hand.planar)
    _, p_O, n_O = reachable_contacts(hand, rng, 60, X_PO)
    result = solve_ik(hand, X_PO, p_O, n_O, tol=TOL)
    assert result.success.all()
    assert result.residuals.shape == (60, len(hand.fingers)) and result.residuals.max() < TOL
    lower, upper = joint_limits(hand)
    assert np.all((result.q >= lower) & (result.q <= upper))
    # independently: the fingertip sphere centres sit at p + r n, so the surfaces touch p
    centres = forward_kinematics(hand, result.q)[..., :3, 3]
    assert np.allclose(centres, fingertip_targets(hand, X_PO, p_O, n_O), atol=TOL)


def test_planar_inputs_and_example_3_8_grasp():
    """Planar hands take 2-vectors and SE(2) poses; the Example 3-8 grasp is found."""
    hand = load_hand("planar-two-finger")
    theta11 = np.radians([18.0, 30.0, 60.0])
    X_PO = np.tile(np.eye(3), (3, 1, 1))
    X_PO[:, 1, 2] = 2 * np.sin(theta11)
    points = np.array([[1.0, 0.0], [-1.0, 0.0]])
    result = solve_ik(hand, X_PO, np.broadcast_to(points, (3, 2, 2)), points)
    assert result.success.all() and result.X_PO.shape == (3, 4, 4)
    tips = forward_kinematics(hand, result.q)[..., :2, 3]
    assert np.allclose(tips[:, :, 1], 2 * np.sin(theta11)[:, None])
    assert np.allclose(tips[:, :, 0], [1.0, -1.0])


def test_far_away_contacts_fail_with_their_residuals():
    hand = load_hand("three-finger")
    p = np.array([[0.5, 0, 0.1], [-0.5, 0, 0.1], [0, 0.5, 0.1]])
    n = p / np.linalg.norm(p, axis=-1, keepdims=True)
    result = solve_ik(hand, np.eye(4), p, n)
    assert result.success.shape == () and not result.success
    assert np.all(result.residuals > 0.2)
    free = solve_ik_palm_free(hand, p, n)  # 1 m apart: no palm pose helps
    assert not free.success and free.residuals.max() > 0.1


def test_unreached_posture_is_never_a_success(rng):
    """With no iterations the solver returns its start: reported unsolved, residuals those of
    the returned joints."""
    hand = load_hand("four-finger")
    _, p, n = reachable_contacts(hand, rng, 10, np.eye(4))
    result = solve_ik(hand, np.eye(4), p, n, max_iter=0, restarts=0)
    assert not result.success.any()
    expected = np.linalg.norm(
        forward_kinematics(hand, result.q)[..., :3, 3] - fingertip_targets(hand, np.eye(4), p, n),
        axis=-1,
    )
    assert np.allclose(result.residuals, expected)


def test_batch_shapes_and_broadcast_pose(rng):
    hand = load_hand("three-finger")
    _, p, n = reachable_contacts(hand, rng, 6, np.eye(4))
    result = solve_ik(hand, np.eye(4), p.reshape(2, 3, 3, 3), n.reshape(2, 3, 3, 3))
    assert result.q.shape == (2, 3, 9) and result.success.shape == (2, 3)
    assert result.residuals.shape == (2, 3, 3) and result.X_PO.shape == (2, 3, 4, 4)
    assert result.success.all()
    with pytest.raises(ValueError, match=r"contact_points_O: expected shape \(\.\.\., 3, 3\)"):
        solve_ik(hand, np.eye(4), p[:, :2], n[:, :2])
    with pytest.raises(ValueError, match="every normal must be non-zero"):
        solve_ik(hand, np.eye(4), p, 0 * n)


@pytest.mark.parametrize("name", ["three-finger", "four-finger", "planar-two-finger"])
def test_palm_free_reaches_what_the_fixed_palm_cannot(name, rng):
    hand = load_hand(name)
    _, p, n = reachable_contacts(hand, rng, 20, np.eye(4))
    far = np.eye(4)
    far[:2, 3] = [3.0, 1.0] if hand.planar else [0.3, 0.1]  # the object moved out of reach
    fixed = solve_ik(hand, far, p, n, restarts=2)
    assert not fixed.success.any()
    free = solve_ik_palm_free(hand, p, n, X_PO0=far)
    assert free.success.all() and free.residuals.max() < TOL
    # check the reported pose independently: fingertip centres at X_PO (p + r n)
    centres = forward_kinematics(hand, free.q)[..., :3, 3]
    assert np.allclose(centres, fingertip_targets(hand, free.X_PO, p, n), atol=TOL)
    R = free.X_PO[:, :3, :3]
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12)
    if hand.planar:  # the pose stays in the plane
        assert np.allclose(free.X_PO[:, 2, :], [0, 0, 1, 0]) and np.allclose(R[:, :2, 2], 0)
    default_start = solve_ik_palm_free(hand, p, n)
    assert default_start.success.all()
