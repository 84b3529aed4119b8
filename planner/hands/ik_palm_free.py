r"""Inverse kinematics with the palm free (:func:`solve_ik_palm_free`): joint angles and an
object pose X_PO that put every fingertip surface on its contact.

The object pose X_PO is optimised with the joints, on SE(3) (planar hands: SE(2)), the step
:math:`\xi = (v, \omega)` a body twist of the object applied as
:math:`X_{PO} \leftarrow X_{PO}\,(\exp\hat\omega, v)`; the 3k x (m + 6) problem couples all
fingers.

A fingertip with a usable side (spatial hands) is first turned towards its contact: the least
squares has a pad row per such fingertip (:data:`PAD_WEIGHT`), which asks for a turn while the
direction to the contact lies outside :data:`PAD_GOAL` of the fingertip's ``pad_cone``; then
the positions are solved exactly without those rows, from there. The problems the first round
left unsolved are restarted from ``restarts`` random joints and random object orientations at
once, keeping the best.

The residual, the batched Levenberg-Marquardt solver, the joint bounds and the check of the
result are :mod:`planner.hands.ik_solver`'s; with the object pose fixed, see
:mod:`planner.hands.ik`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from planner.hands.ik_solver import (
    _GOAL,
    IKResult,
    Limits,
    Residual,
    Update,
    _apply,
    _Bounds,
    _initial_q,
    _levenberg_marquardt,
    _object_targets,
    _pose,
    _random_q,
    _reach,
    _result,
    _worst,
)
from planner.hands.jacobians import tip_palm_jacobians
from planner.hands.kinematics import finger_columns, forward_kinematics
from planner.hands.model import Hand
from planner.transforms import rotation_about, skew

__all__ = [
    "solve_ik_palm_free",
]

_PLANAR_TWIST = (0, 1, 5)
PAD_GOAL = 0.8
"""With the palm free, a fingertip with a usable side is turned until the direction to its
contact lies within this share of its ``pad_cone`` of the pad direction."""
PAD_WEIGHT = 0.02
"""Metres per unit of pad misalignment in the palm-free least squares (the pad rows weigh
like a 2 cm position error per radian, roughly)."""


# --------------------------------------------------------------------------------------------
# free palm: the object pose is a variable too
# --------------------------------------------------------------------------------------------


def _pads(hand: Hand) -> list[tuple[int, np.ndarray, float]]:
    """(finger, pad direction in the fingertip frame, cosine of the goal cone) of the
    fingertips with a usable side (spatial hands only)."""
    if hand.planar:
        return []
    return [
        (i, np.asarray(f.fingertip.pad_direction, float), np.cos(PAD_GOAL * f.fingertip.pad_cone))
        for i, f in enumerate(hand.fingers)
        if f.fingertip.pad_direction is not None
    ]


def _pad_rows(
    hand: Hand,
    pads: list[tuple[int, np.ndarray, float]],
    s: dict,
    tips: list[tuple[np.ndarray, np.ndarray]],
    slices: Sequence[slice | np.ndarray],
    m: int,
    twist: list[int],
    e: np.ndarray,
    J: np.ndarray,
) -> None:
    """Fill the pad rows (after the 3k position rows) of ``e`` and ``J`` in place: for finger
    i, ``PAD_WEIGHT (t_i - u_i)`` while the angle between the pad direction
    :math:`t_i = R_{PT_i} d_i` and the direction to the contact :math:`u_i = -R_{PO} n_i` is
    wider than the goal cone, else 0 (the row then asks nothing). ``tips`` has each
    finger's :func:`~planner.hands.kinematics.tip_palm_jacobian`."""
    R_PO, k = s["X"][:, :3, :3], len(hand.fingers)
    for j, (i, d, cos_goal) in enumerate(pads):
        rows = slice(3 * k + 3 * j, 3 * k + 3 * j + 3)
        X_PT, J_palm = tips[i]
        t = X_PT[:, :3, :3] @ d
        n = s["n"][:, i]
        u = -np.einsum("bij,bj->bi", R_PO, n)
        off = (np.einsum("bi,bi->b", t, u) < cos_goal)[:, None]
        e[:, rows] = PAD_WEIGHT * (t - u) * off
        J_w = J_palm[:, 3:, :]  # angular velocity of the fingertip, palm coordinates
        J[:, rows, slices[i]] = PAD_WEIGHT * (-skew(t) @ J_w) * off[..., None]
        dU = np.concatenate([np.zeros((len(n), 3, 3)), R_PO @ skew(n)], axis=-1)  # du / d xi
        J[:, rows, m:] = -PAD_WEIGHT * dU[..., twist] * off[..., None]


def _palm_free_functions(hand: Hand, with_pads: bool = False) -> tuple[Residual, Update, Limits]:
    bounds = _Bounds(hand, slice(0, hand.dof))
    slices, k, m = finger_columns(hand), len(hand.fingers), hand.dof
    twist = list(_PLANAR_TWIST) if hand.planar else list(range(6))
    pads = _pads(hand) if with_pads else []

    def residual(s: dict) -> tuple[np.ndarray, np.ndarray]:
        R, c = s["X"][:, :3, :3], s["c"]
        b = len(R)
        J = np.zeros((b, 3 * k + 3 * len(pads), m + len(twist)))
        e = np.zeros((b, 3 * k + 3 * len(pads)))
        tips = tip_palm_jacobians(hand, s["q"])
        for i, cols in enumerate(slices):
            X_PT, J_palm = tips[i]
            e[:, 3 * i : 3 * i + 3] = (
                np.einsum("bij,bj->bi", R, c[:, i]) + s["X"][:, :3, 3] - X_PT[:, :3, 3]
            )
            J[:, 3 * i : 3 * i + 3, cols] = -J_palm[:, :3, :]
            dT = np.concatenate([R, -R @ skew(c[:, i])], axis=-1)  # d target / d xi (3, 6)
            J[:, 3 * i : 3 * i + 3, m:] = dT[..., twist]
        if pads:
            _pad_rows(hand, pads, s, tips, slices, m, twist, e, J)
        return e, J

    def update(s: dict, dz: np.ndarray) -> dict:
        xi = np.zeros((len(dz), 6))
        xi[:, twist] = dz[:, m:]
        return {
            "q": bounds.project(s["q"] + dz[:, :m]),
            "X": _retract(s["X"], xi),
        }

    def limits(s: dict) -> tuple[np.ndarray, np.ndarray]:
        at_lower, at_upper = bounds.at_limits(s["q"])
        free = np.zeros((len(at_lower), len(twist)), bool)
        return np.hstack([at_lower, free]), np.hstack([at_upper, free])

    return residual, update, limits


def _retract(X: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """``X (exp(omega^), v)``: rotate by the body rotation vector, translate by ``R v``."""
    w = xi[:, 3:]
    angle = np.linalg.norm(w, axis=-1)
    axis = np.where(angle[:, None] > 0, w, [0.0, 0.0, 1.0])
    out = X.copy()
    out[:, :3, :3] = X[:, :3, :3] @ rotation_about(axis, angle)
    out[:, :3, 3] = X[:, :3, 3] + np.einsum("bij,bj->bi", X[:, :3, :3], xi[:, :3])
    return out


def _centred_pose(hand: Hand, q: np.ndarray, R: np.ndarray, c_O: np.ndarray) -> np.ndarray:
    """Object poses with rotation R whose contact targets' centroid is at the fingertips'."""
    tips = forward_kinematics(hand, q)[..., :3, 3].mean(axis=-2)
    X = np.zeros((len(q), 4, 4))
    X[:, :3, :3], X[:, 3, 3] = R, 1.0
    X[:, :3, 3] = tips - np.einsum("bij,bj->bi", R, c_O.mean(axis=-2))
    return X


def _random_rotations(rng: np.random.Generator, n: int, planar: bool) -> np.ndarray:
    if planar:
        return rotation_about(np.array([0.0, 0.0, 1.0]), rng.uniform(-np.pi, np.pi, n))
    w, x, y, z = rng.normal(size=(4, n))
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return np.moveaxis(np.array(rows), -1, 0)


def solve_ik_palm_free(
    hand: Hand,
    contact_points_O: Any,
    contact_normals_O: Any,
    *,
    X_PO0: Any = None,
    q0: Any = None,
    tol: float = 1e-6,
    max_iter: int = 100,
    restarts: int = 16,
    seed: int | None = 0,
) -> IKResult:
    """Joint angles and an object pose X_PO (the palm free) putting each fingertip surface on
    its contact.

    Parameters
    ----------
    contact_points_O, contact_normals_O : array_like, shape (..., k, 3) (planar: (..., k, 2))
    X_PO0 : array_like, shape (4, 4) or (..., 4, 4), optional
        Initial object pose; default: identity rotation, translated so that the contacts'
        centre-targets have the centroid of the fingertips at ``q0``.
    q0, tol, max_iter, restarts, seed :
        As :func:`solve_ik`; the restarts draw random joints and random object orientations
        (re-centred as for the default ``X_PO0``) for the problems the first round left
        unsolved.

    Returns
    -------
    IKResult
        With the solved ``X_PO`` (..., 4, 4).
    """
    c_O = _object_targets(hand, contact_points_O, contact_normals_O)
    n_O = np.asarray(contact_normals_O, dtype=float)
    n_O = n_O / np.linalg.norm(n_O, axis=-1, keepdims=True)
    batch = (
        c_O.shape[:-2]
        if X_PO0 is None
        else np.broadcast_shapes(c_O.shape[:-2], _pose(X_PO0, hand.planar).shape[:-2])
    )
    k = len(hand.fingers)
    c = np.broadcast_to(c_O, (*batch, k, 3)).reshape(-1, k, 3)
    normals = np.broadcast_to(n_O, (*batch, *n_O.shape[-2:])).reshape(-1, *n_O.shape[-2:])
    q = _initial_q(hand, q0, batch).reshape(-1, hand.dof)
    if X_PO0 is None:
        X = _centred_pose(hand, q, np.broadcast_to(np.eye(3), (len(q), 3, 3)), c)
    else:
        X = np.broadcast_to(_pose(X_PO0, hand.planar), (*batch, 4, 4)).reshape(-1, 4, 4).copy()
    residual, update, limits = _palm_free_functions(hand)
    goal, scale = _GOAL * tol, _reach(hand) ** 2

    def solved(state: dict) -> dict:
        """Least squares with the pad rows (turning the fingertips' usable sides towards
        their contacts), then without them from there (the positions exactly)."""
        if _pads(hand):
            padded = _palm_free_functions(hand, with_pads=True)[0]
            state = _levenberg_marquardt(state, padded, update, limits, goal, scale, max_iter)
        return _levenberg_marquardt(state, residual, update, limits, goal, scale, max_iter)

    state = solved({"q": q, "X": X, "c": c, "n": normals})
    failed = np.flatnonzero(_worst(residual(state)[0]) >= goal)
    if failed.size and restarts > 0:
        rng = np.random.default_rng(seed)
        n = failed.size * restarts
        q_r = _random_q(hand, rng, failed.size, restarts, slice(0, hand.dof))
        c_r = np.repeat(c[failed], restarts, axis=0)
        n_r = np.repeat(normals[failed], restarts, axis=0)
        X_r = _centred_pose(hand, q_r, _random_rotations(rng, n, hand.planar), c_r)
        tried = solved({"q": q_r, "X": X_r, "c": c_r, "n": n_r})
        e_r = residual(tried)[0]
        cost = np.einsum("br,br->b", e_r, e_r).reshape(failed.size, restarts)
        best = np.argmin(cost, axis=1)
        rows = np.arange(failed.size) * restarts + best
        e_now = residual({key: v[failed] for key, v in state.items()})[0]
        better = cost[np.arange(failed.size), best] < np.einsum("br,br->b", e_now, e_now)
        for key in ("q", "X"):
            state[key][failed[better]] = tried[key][rows[better]]
    X_sol = state["X"].reshape(*batch, 4, 4)
    targets = _apply(X_sol, c.reshape(*batch, k, 3))
    return _result(hand, state["q"].reshape(*batch, hand.dof), targets, X_sol, tol)
