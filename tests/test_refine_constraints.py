"""The refinement's finger-against-finger clearances (planner.nlp_terms.self_clearance): at
the start posture each constraint is the distance of its two closest spheres' centres, its
bound is their radii's sum (or the start's value, below it), its gradient is the numpy
distance's, and fingers far apart get none."""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from planner.hands.collision import _sample_points, _samples
from planner.hands.description import load_hand
from planner.hands.kinematics import finger_columns, forward_kinematics
from planner.nlp_terms import SELF_ACTIVE, finger_frames, self_clearance


@pytest.fixture(scope="module")
def hand():
    return load_hand("three-finger")


def _spheres(hand, q):
    """Every sphere of the hand at q: centres (N, 3), radii (N,), fingers (N,)."""
    samples = _samples(hand, None)
    x = np.vstack(
        [_sample_points(hand, q[None], samples)[0], forward_kinematics(hand, q)[:, :3, 3]]
    )
    r = np.r_[samples.radius, [f.fingertip.radius for f in hand.fingers]]
    f = np.r_[samples.finger, np.arange(len(hand.fingers))]
    return x, r, f


def _closest_gap(hand, q):
    x, r, f = _spheres(hand, q)
    gap = np.linalg.norm(x[:, None] - x[None], axis=-1) - r[:, None] - r[None]
    other = (f[:, None] != f[None]) & (f[:, None] >= 0) & (f[None] >= 0)
    return np.where(other, gap, np.inf).min()


def _symbolic(hand):
    q = ca.SX.sym("q", hand.dof)
    frames, tips = [], []
    for finger, cols in zip(hand.fingers, finger_columns(hand), strict=True):
        f, tip = finger_frames(finger, q[cols])
        frames.append(f)
        tips.append(tip[:3, 3])
    return q, frames, tips


def _posture_with_fingers_close(hand, rng):
    lo = np.array([j.lower for f in hand.fingers for j in f.moving_joints])
    hi = np.array([j.upper for f in hand.fingers for j in f.moving_joints])
    for _ in range(5000):
        q = lo + rng.uniform(0, 1, len(lo)) * (hi - lo)
        if 0.0 < _closest_gap(hand, q) < 0.5 * SELF_ACTIVE:
            return q
    raise AssertionError("no posture with two fingers near each other")


def test_each_constraint_is_the_distance_of_its_closest_spheres(hand):
    rng = np.random.default_rng(0)
    q0 = _posture_with_fingers_close(hand, rng)
    q_sym, frames, tips = _symbolic(hand)
    g, lower = self_clearance(SimpleNamespace(hand=hand), SimpleNamespace(q=q0), frames, tips)
    assert len(g) >= 1
    values = np.asarray(ca.Function("g", [q_sym], [ca.vertcat(*g)])(q0)).ravel()
    x, r, f = _spheres(hand, q0)
    d = np.linalg.norm(x[:, None] - x[None], axis=-1)
    gap = d - r[:, None] - r[None]
    # every value is a distance of two spheres of different fingers, its bound their radii
    # (a link's pieces share end points, so a distance may belong to several pairs)
    for v, b in zip(values, lower, strict=True):
        i, j = np.nonzero((np.abs(d - v) < 1e-12) & (f[:, None] != f[None]))
        assert len(i) > 0
        assert np.any(np.abs(np.minimum(r[i] + r[j], v) - b) < 1e-12)
    # the closest pair of the whole hand is among them, and feasible at the start
    other = (f[:, None] != f[None]) & (f[:, None] >= 0) & (f[None] >= 0)
    i, j = np.unravel_index(np.argmin(np.where(other, gap, np.inf)), gap.shape)
    assert np.any(np.abs(values - d[i, j]) < 1e-12)
    assert np.all(values >= lower - 1e-12)


def test_the_gradient_is_that_of_the_numpy_distance_along_the_start_direction(hand):
    rng = np.random.default_rng(1)
    q0 = _posture_with_fingers_close(hand, rng)
    q_sym, frames, tips = _symbolic(hand)
    g, _ = self_clearance(SimpleNamespace(hand=hand), SimpleNamespace(q=q0), frames, tips)
    jac = ca.Function("J", [q_sym], [ca.jacobian(ca.vertcat(*g), q_sym)])
    J = np.asarray(jac(q0))
    # central differences of the distance of the pair the first constraint holds: the
    # distance's gradient at the start is n . d(x_a - x_b)/dq, which is the constraint's
    x, _, _ = _spheres(hand, q0)
    value = float(ca.Function("g0", [q_sym], [g[0]])(q0))
    d = np.linalg.norm(x[:, None] - x[None], axis=-1)
    i, j = np.unravel_index(np.argmin(np.abs(d - value)), d.shape)
    h, fd = 1e-7, np.zeros(hand.dof)
    for c in range(hand.dof):
        e = np.zeros(hand.dof)
        e[c] = h
        xp, xm = _spheres(hand, q0 + e)[0], _spheres(hand, q0 - e)[0]
        fd[c] = (np.linalg.norm(xp[i] - xp[j]) - np.linalg.norm(xm[i] - xm[j])) / (2 * h)
    np.testing.assert_allclose(J[0], fd, rtol=1e-5, atol=1e-8)


def test_fingers_far_apart_get_no_constraint(hand):
    q0 = np.zeros(hand.dof)  # fingers straight and spread
    assert _closest_gap(hand, q0) > SELF_ACTIVE
    _, frames, tips = _symbolic(hand)
    g, lower = self_clearance(SimpleNamespace(hand=hand), SimpleNamespace(q=q0), frames, tips)
    assert g == [] and lower.size == 0
