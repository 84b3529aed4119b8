"""Inverse kinematics with the object pose fixed (:func:`solve_ik`): joint angles that put
every fingertip surface on its contact, the object pose X_PO in the palm given.

The fingers are independent, so each finger is solved on its own 3 x m_i problem, except that
fingers tied by a coupling across fingers (a joint of one mimics a joint of another) are solved
together, one 3g x n problem for the g fingers and the n joint variables of the group
(:func:`_groups`); a first round starts every problem at ``q0`` (default the middle of the
joint ranges), a second round restarts only the (problem, group) pairs that failed, from
``restarts`` postures at once (a Latin hypercube over the joint ranges), keeping the best, and
a third round does the same with four times as many. Targets outside a finger's reach ball
(its first joint's origin, radius the sum of the later link offsets) are not restarted: no
posture reaches them.

The residual, the batched Levenberg-Marquardt solver, the joint bounds and the check of the
result are :mod:`planner.hands.ik_solver`'s; with the palm free, see
:mod:`planner.hands.ik_palm_free`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.hands.ik_solver import (
    _GOAL,
    IKResult,
    _apply,
    _Bounds,
    _initial_q,
    _levenberg_marquardt,
    _object_targets,
    _pose,
    _random_q,
    _reach,
    _result,
)
from planner.hands.jacobians import tip_point_jacobian
from planner.hands.kinematics import finger_columns, finger_slices
from planner.hands.model import Finger, Hand

__all__ = [
    "solve_ik",
]

_LAST_ROUND = 4
"""The third round, for what two rounds left unsolved, tries this many times ``restarts``."""


# --------------------------------------------------------------------------------------------
# the groups of fingers solved together, and what a finger reaches
# --------------------------------------------------------------------------------------------


def _groups(hand: Hand) -> list[tuple[list[int], np.ndarray | slice]]:
    """The fingers tied by couplings across fingers, solved together with the palm fixed:
    per group, its fingers (in order) and the columns of q of their variables (a slice for a
    finger that is on its own)."""
    slices = finger_slices(hand)
    owner = np.concatenate([np.full(s.stop - s.start, i) for i, s in enumerate(slices)])
    parent = list(range(len(hand.fingers)))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i, cols in enumerate(finger_columns(hand)):
        for col in np.arange(hand.dof)[cols]:
            parent[root(int(owner[col]))] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(hand.fingers)):
        groups.setdefault(root(i), []).append(i)
    out: list[tuple[list[int], slice | np.ndarray]] = []
    for fingers in sorted(groups.values()):
        if len(fingers) == 1:
            out.append((fingers, slices[fingers[0]]))
        else:
            columns = np.concatenate([np.arange(hand.dof)[slices[i]] for i in fingers])
            out.append((fingers, columns))
    return out


def _reach_ball(finger: Finger) -> tuple[np.ndarray, float]:
    """A ball (centre in the palm, radius) that holds every fingertip position of the finger.

    The centre is the first moving joint's origin (fixed in the palm); the radius adds the
    later origin offsets, the tip offset and every prismatic joint's largest travel.
    """
    X, first = np.eye(4), None
    radius = float(np.linalg.norm(finger.tip[:3, 3]))
    for joint in finger.joints:
        if first is None:
            X = X @ joint.origin
            if joint.type != "fixed":
                first = X[:3, 3].copy()
        else:
            radius += float(np.linalg.norm(joint.origin[:3, 3]))
        if joint.type == "prismatic":
            radius += max(abs(joint.lower), abs(joint.upper))
    return (X[:3, 3] if first is None else first), radius


def _out_of_reach(finger: Finger, targets: np.ndarray) -> np.ndarray:
    """Targets (B, 3) that no posture of the finger reaches (outside its reach ball)."""
    centre, radius = _reach_ball(finger)
    return np.linalg.norm(targets - centre, axis=-1) > radius * (1 + 1e-9) + 1e-12


# --------------------------------------------------------------------------------------------
# fixed object pose
# --------------------------------------------------------------------------------------------


def _locations(hand: Hand, fingers: list[int], cols: slice | np.ndarray) -> list:
    """Per finger of a group, where its variables are among the group's columns ``cols``
    (all of them, ``slice(None)``, for a finger on its own)."""
    if len(fingers) == 1 and isinstance(cols, slice):
        return [slice(None)]
    position = {int(c): p for p, c in enumerate(np.arange(hand.dof)[cols])}
    return [
        np.array([position[int(c)] for c in np.arange(hand.dof)[finger_columns(hand)[i]]])
        for i in fingers
    ]


def _solve_group(
    hand: Hand,
    group: tuple[list[int], slice | np.ndarray],
    targets: np.ndarray,
    q_start: np.ndarray,
    goal: float,
    max_iter: int,
) -> np.ndarray:
    """Damped least squares for a group of fingers (:func:`_groups`): targets (B, g, 3),
    starts (B, n) of the group's columns -> q (B, n)."""
    fingers, cols = group
    bounds, where = _Bounds(hand, cols), _locations(hand, fingers, cols)

    def residual(s: dict) -> tuple[np.ndarray, np.ndarray]:
        e = np.zeros((len(s["q"]), 3 * len(fingers)))
        J = np.zeros((*e.shape, s["q"].shape[1]))
        for j, (i, loc) in enumerate(zip(fingers, where, strict=True)):
            p, J_p = tip_point_jacobian(hand.fingers[i], s["q"][:, loc])
            e[:, 3 * j : 3 * j + 3] = s["t"][:, j] - p
            J[:, 3 * j : 3 * j + 3, loc] = -J_p
        return e, J

    def update(s: dict, dz: np.ndarray) -> dict:
        return {"q": bounds.project(s["q"] + dz)}

    def limits(s: dict) -> tuple[np.ndarray, np.ndarray]:
        return bounds.at_limits(s["q"])

    state = {"q": q_start.copy(), "t": targets}
    scale = _reach(hand) ** 2
    return _levenberg_marquardt(state, residual, update, limits, goal, scale, max_iter)["q"]


def _restarted_group(
    hand: Hand,
    group: tuple[list[int], slice | np.ndarray],
    targets: np.ndarray,
    q_now: np.ndarray,
    restarts: int,
    rng: np.random.Generator,
    goal: float,
    max_iter: int,
) -> np.ndarray:
    """A group from ``restarts`` Latin-hypercube postures per problem; keep the best of
    those and ``q_now``. targets (b, g, 3), q_now (b, n) -> (b, n)."""
    b = len(targets)
    starts = _random_q(hand, rng, b, restarts, group[1])
    repeated = np.repeat(targets, restarts, axis=0)
    tried = _solve_group(hand, group, repeated, starts, goal, max_iter).reshape(b, restarts, -1)
    res = _group_residual(hand, group, tried.reshape(b * restarts, -1), repeated)
    best = np.argmin(res.reshape(b, restarts), axis=1)
    picked = tried[np.arange(b), best]
    better = res.reshape(b, restarts)[np.arange(b), best] < _group_residual(
        hand, group, q_now, targets
    )
    return np.where(better[:, None], picked, q_now)


def _group_residual(
    hand: Hand, group: tuple[list[int], slice | np.ndarray], q: np.ndarray, targets: np.ndarray
) -> np.ndarray:
    """The largest fingertip residual (B,) of a group at its columns' values q (B, n)."""
    fingers, cols = group
    out = None
    for j, (i, loc) in enumerate(zip(fingers, _locations(hand, fingers, cols), strict=True)):
        p, _ = tip_point_jacobian(hand.fingers[i], q[:, loc])
        r = np.linalg.norm(targets[:, j] - p, axis=-1)
        out = r if out is None else np.maximum(out, r)
    assert out is not None  # a group has at least one finger
    return out


def solve_ik(
    hand: Hand,
    X_PO: Any,
    contact_points_O: Any,
    contact_normals_O: Any,
    *,
    q0: Any = None,
    tol: float = 1e-6,
    max_iter: int = 50,
    restarts: int = 16,
    seed: int | None = 0,
) -> IKResult:
    """Joint angles putting each fingertip surface on its contact, the object pose fixed.

    Parameters
    ----------
    hand : Hand
    X_PO : array_like, shape (4, 4) or (..., 4, 4) (planar: also SE(2) (..., 3, 3))
        The object pose in the palm frame.
    contact_points_O, contact_normals_O : array_like, shape (..., k, 3) (planar: (..., k, 2))
        One contact per finger, in finger order: points and outward normals, object frame.
    q0 : array_like, shape (m,) or (..., m), optional
        Initial guess (default the middle of each joint range).
    tol : float
        Largest accepted residual (m).
    max_iter : int
        Iterations per round.
    restarts : int
        Random initial postures (a Latin hypercube over the joint ranges) tried at once, in
        a second round, for every (problem, finger) pair the first round left unsolved; a
        third round tries ``4 * restarts`` for what is still unsolved.
    seed : int or None
        Seed of the random restarts.

    Returns
    -------
    IKResult
    """
    c_O = _object_targets(hand, contact_points_O, contact_normals_O)
    X = _pose(X_PO, hand.planar)
    batch = np.broadcast_shapes(c_O.shape[:-2], X.shape[:-2])
    t = np.broadcast_to(_apply(X, c_O), (*batch, len(hand.fingers), 3)).reshape(
        -1, len(hand.fingers), 3
    )
    q = _initial_q(hand, q0, batch).reshape(-1, hand.dof)
    rng, goal = np.random.default_rng(seed), _GOAL * tol
    for group in _groups(hand):
        fingers, cols = group
        q[:, cols] = _solve_group(hand, group, t[:, fingers], q[:, cols], goal, max_iter)
        hopeless = np.any([_out_of_reach(hand.fingers[i], t[:, i]) for i in fingers], axis=0)
        for size in (restarts, _LAST_ROUND * restarts):
            unsolved = _group_residual(hand, group, q[:, cols], t[:, fingers]) >= goal
            failed = np.flatnonzero(unsolved & ~hopeless)
            if failed.size == 0 or size == 0:
                break
            rows = np.ix_(failed, np.arange(hand.dof)[cols])
            q[rows] = _restarted_group(
                hand, group, t[failed][:, fingers], q[rows], size, rng, goal, max_iter
            )
    X_full = np.broadcast_to(X, (*batch, 4, 4))
    return _result(hand, q.reshape(*batch, hand.dof), t.reshape(*batch, -1, 3), X_full, tol)
