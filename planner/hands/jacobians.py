r"""The Jacobians of Section 2.2: the fingertip Jacobians :math:`\bar J_i` (2.2-6), the
contact-frame Jacobians :math:`J_i` (2.2-7) and the hand Jacobian :math:`J_h = B^T J`
(2.2-10) with J block diagonal (2.2-12) unless joints are coupled across fingers.

Conventions (docs/conventions.md#joint-order), with the joint values, the fingers' variables
and the forward kinematics (2.2-5) of :mod:`planner.hands.kinematics`:

- Joint values ``q`` have shape (..., m); every function is batched over the leading axes
  ``...``. Finger i's Jacobians have one column per variable :math:`\theta_i`, the columns
  ``finger_columns(hand)[i]`` of q; :func:`hand_jacobian_at` puts them in place.
- :math:`\bar J_i` maps joint rates to the **body twist** ``(v, omega)`` of the fingertip frame
  in fingertip coordinates, :math:`g^{-1}\dot g = [S(\omega), v; 0, 0]` (2.1-10). Planar
  hands use the rows ``(v_x, v_y, omega_z)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.errors import InputError
from planner.grasp import contact_jacobian, hand_jacobian
from planner.hands.kinematics import (
    _chain,
    _checked_q,
    _jacobian_terms,
    _stacked_chain,
    _stacked_q,
    _stacks,
    finger_columns,
)
from planner.hands.model import Finger, Hand
from planner.transforms import cross, planar_twist_transform, twist_transform

__all__ = [
    "PLANAR_ROWS",
    "contact_jacobians",
    "hand_jacobian_at",
    "hand_jacobian_from_object",
    "tip_jacobian",
    "tip_palm_jacobian",
    "tip_palm_jacobians",
    "tip_point_jacobian",
]

PLANAR_ROWS = (0, 1, 5)
"""Rows of a spatial twist ``(v, omega)`` kept by planar hands: ``(v_x, v_y, omega_z)``."""


def _palm_jacobian(finger: Finger, frames: list, p_tip: np.ndarray, n_i: int) -> np.ndarray:
    """Spatial Jacobian (..., 6, n_i) of the fingertip point, rows (v, omega) in the palm:
    joint j's column, plus ``multiplier`` times the column of each joint coupled to it."""
    return _jacobian_of(_jacobian_terms(finger, n_i), frames, p_tip)


def _jacobian_of(terms: tuple, frames: list, p_tip: np.ndarray) -> np.ndarray:
    """:func:`_palm_jacobian` from the chain's :func:`_jacobian_terms`, for one finger (axes
    (n_j, 3), frames (..., 4, 4), ``p_tip`` (..., 3)) or a stack of g fingers of one
    structure (:class:`_Stack`: axes (g, n_j, 3), frames (..., g, 4, 4), ``p_tip`` (..., g,
    3))."""
    moving, axes, revolute, select = terms
    if not moving:
        return np.zeros((*p_tip.shape[:-1], 6, select.shape[-1]))
    F = np.stack([frames[j] for j in moving], axis=-3)  # (..., n_j, 4, 4)
    w = (F[..., :3, :3] @ axes[..., None])[..., 0]  # (..., n_j, 3): the axes in the palm
    v = np.where(revolute[:, None], cross(w, p_tip[..., None, :] - F[..., :3, 3]), w)
    rows = np.concatenate([v, w * revolute[:, None]], axis=-1)  # (..., n_j, 6)
    return np.swapaxes(rows, -1, -2) @ select


def tip_palm_jacobians(hand: Hand, q: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`tip_palm_jacobian` of every finger at the hand's joint values ``q`` (..., m):
    per finger ``(X_PT (..., 4, 4), J (..., 6, n_i))``. Fingers of one structure (the same
    joint types and couplings, :class:`_Stack`) are evaluated together, in one pass over
    their joints (equal, to the bit, to one finger at a time)."""
    q = np.asarray(q, dtype=float)
    out: list[Any] = [None] * len(hand.fingers)
    for stack in _stacks(hand):
        frames, X_PT = _stacked_chain(stack, _stacked_q(hand, stack, q))
        J = _jacobian_of(stack.jacobian, frames, X_PT[..., :3, 3])
        for j, i in enumerate(stack.fingers):
            out[i] = (X_PT[..., j, :, :], J[..., j, :, :])
    return out


def tip_point_jacobian(finger: Finger, q_i: Any) -> tuple[np.ndarray, np.ndarray]:
    r"""The fingertip frame's origin and its Jacobian in palm coordinates, for one finger.

    Parameters
    ----------
    finger : Finger
    q_i : array_like, shape (..., n_i)
        The finger's variables :math:`\theta_i` (``q[..., finger_columns(hand)[i]]``).

    Returns
    -------
    p_PT : ndarray, shape (..., 3)
        The fingertip frame's origin (the sphere centre) in the palm.
    J_p : ndarray, shape (..., 3, n_i)
        :math:`\partial p_{PT} / \partial \theta_i`; equal to ``R_PT`` times the v rows of
        :math:`\bar J_i` (2.2-6).
    """
    X_PT, J = tip_palm_jacobian(finger, q_i)
    return X_PT[..., :3, 3], J[..., :3, :]


def tip_palm_jacobian(finger: Finger, q_i: Any) -> tuple[np.ndarray, np.ndarray]:
    r"""The fingertip frame and its spatial Jacobian in palm coordinates, for one finger.

    Parameters
    ----------
    finger : Finger
    q_i : array_like, shape (..., n_i)

    Returns
    -------
    X_PT : ndarray, shape (..., 4, 4)
    J : ndarray, shape (..., 6, n_i)
        Rows :math:`\partial p_{PT} / \partial \theta_i` (the fingertip centre's velocity)
        and the fingertip's angular velocity, both in palm coordinates: ``R_PT`` times the
        v and omega rows of :math:`\bar J_i` (2.2-6).
    """
    frames, X_PT = _chain(finger, np.asarray(q_i, dtype=float))
    return X_PT, _palm_jacobian(finger, frames, X_PT[..., :3, 3], len(finger.variables))


def _finger_body_jacobian(finger: Finger, q_i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:math:`\\bar J_i` (..., 6, n_i) in fingertip coordinates and ``X_PT`` (..., 4, 4)."""
    frames, X_PT = _chain(finger, q_i)
    J_palm = _palm_jacobian(finger, frames, X_PT[..., :3, 3], len(finger.variables))
    R_TP = np.swapaxes(X_PT[..., :3, :3], -1, -2)
    J_bar = np.concatenate([R_TP @ J_palm[..., :3, :], R_TP @ J_palm[..., 3:, :]], axis=-2)
    return J_bar, X_PT


def tip_jacobian(hand: Hand, q: Any) -> list[np.ndarray]:
    r"""The fingertip Jacobians :math:`\bar J_i(\theta_i)` of (2.2-6).

    :math:`(v, \omega) = \bar J_i \dot\theta_i` is the body twist (2.1-10) of fingertip frame
    i, in fingertip coordinates: with ``X = X_PT(q)``, :math:`X^{-1}\,\partial X/\partial
    \theta_{ij} = [S(\omega_j), v_j; 0, 0]` for column j.

    Parameters
    ----------
    hand : Hand
    q : array_like, shape (..., m)

    Returns
    -------
    J_bar : list of k ndarrays, shapes (..., 6, n_i), or (..., 3, n_i) for planar hands
        (rows ``(v_x, v_y, omega_z)``). A list, not a padded array, because fingers may have
        different numbers of joints; column j of finger i is column
        ``finger_columns(hand)[i][j]`` of q.
    """
    q = _checked_q(hand, q)
    out = []
    for finger, s in zip(hand.fingers, finger_columns(hand), strict=True):
        J_bar = _finger_body_jacobian(finger, q[..., s])[0]
        out.append(J_bar[..., list(PLANAR_ROWS), :] if hand.planar else J_bar)
    return out


def _contact_inputs(
    hand: Hand, q: np.ndarray, points: Any, frames: Any
) -> tuple[np.ndarray, np.ndarray]:
    points, frames = np.asarray(points, dtype=float), np.asarray(frames, dtype=float)
    k, dim = len(hand.fingers), 2 if hand.planar else 3
    if hand.planar and points.shape[-1:] == (3,):
        points = points[..., :2]
    if points.shape[-2:] != (k, dim) or frames.shape[-3:] != (k, dim, dim):
        raise InputError(
            f"contact points and frames: expected (..., {k}, {dim}) and (..., {k}, {dim}, {dim}) "
            f"for hand {hand.name!r}, got {points.shape} and {frames.shape}"
        )
    return points, frames


def contact_jacobians(
    hand: Hand, q: Any, contact_points_P: Any, contact_frames_P: Any
) -> list[np.ndarray]:
    r"""The finger Jacobians in their contact frames, :math:`J_i` of (2.2-7), at the contacts.

    The paper's contact frame and fingertip frame share their origin. Here the fingertip
    frame is at the centre of the fingertip sphere, so the twist is first moved, by the twist
    transform (2.1-13) with the fingertip frame's orientation and the offset :math:`r` from
    the sphere centre to the contact point (the point on the fingertip surface), to the
    fingertip-fixed point at the contact; then :math:`J_i = \mathrm{diag}(A^T, A^T)\bar J_i`
    rotates it into the contact frame (:func:`planner.grasp.contact_jacobian`).

    Parameters
    ----------
    hand : Hand
    q : array_like, shape (..., m)
    contact_points_P : array_like, shape (..., k, 3) or planar (..., k, 2)
        Contact points in the palm frame, one per finger (on its fingertip surface).
    contact_frames_P : array_like, shape (..., k, 3, 3) or planar (..., k, 2, 2)
        Contact frame orientations ``R_PC`` in the palm frame (columns as
        :func:`planner.contacts.contact_frames`: z, or the planar first axis, the inward
        normal of the object).

    Returns
    -------
    J : list of k ndarrays, shapes (..., 6, n_i) or planar (..., 3, n_i)
        Joint rates to the contact-frame twist of the fingertip point at the contact; the
        columns are those of q in ``finger_columns(hand)[i]``.
    """
    q = _checked_q(hand, q)
    points, frames = _contact_inputs(hand, q, contact_points_P, contact_frames_P)
    out = []
    for i, (finger, s) in enumerate(zip(hand.fingers, finger_columns(hand), strict=True)):
        J_bar, X_PT = _finger_body_jacobian(finger, q[..., s])
        if hand.planar:
            R_PT = X_PT[..., :2, :2]
            R_TP = np.swapaxes(R_PT, -1, -2)
            r_TC = np.einsum("...ij,...j->...i", R_TP, points[..., i, :] - X_PT[..., :2, 3])
            shift = planar_twist_transform(np.broadcast_to(np.eye(2), R_PT.shape), r_TC)
            J_at_c = shift @ J_bar[..., list(PLANAR_ROWS), :]
        else:
            R_PT = X_PT[..., :3, :3]
            R_TP = np.swapaxes(R_PT, -1, -2)
            r_TC = np.einsum("...ij,...j->...i", R_TP, points[..., i, :] - X_PT[..., :3, 3])
            J_at_c = twist_transform(np.broadcast_to(np.eye(3), R_PT.shape), r_TC) @ J_bar
        R_CT = np.swapaxes(frames[..., i, :, :], -1, -2) @ R_PT
        out.append(contact_jacobian(J_at_c, R_CT))
    return out


def hand_jacobian_at(
    hand: Hand,
    q: Any,
    contact_points_P: Any,
    contact_frames_P: Any,
    model: str | None = None,
) -> np.ndarray:
    r"""The hand Jacobian :math:`J_h(\theta) = B^T J(\theta)` (2.2-10) at given contacts.

    ``J`` is block diagonal in the :math:`J_i` of (2.2-7) (:func:`contact_jacobians`), as in
    (2.2-12), except that a joint coupled to a joint of another finger puts finger i's rows
    in that finger's column too (``finger_columns``), so that
    :math:`J_h\dot\theta = G^T (v, \omega)` (2.2-11) holds with the grasp map G (2.2-4) of
    the same contacts, frames and model.

    Parameters
    ----------
    hand : Hand
    q : array_like, shape (..., m)
    contact_points_P, contact_frames_P : see :func:`contact_jacobians`.
    model : {"frictionless", "pcwf", "soft"}, optional
        The contact model; default ``hand.contact_model``.

    Returns
    -------
    J_h : ndarray, shape (..., k n_i, m); rows per contact: normal, tangents, torsion.
    """
    model = hand.contact_model if model is None else model
    J = contact_jacobians(hand, q, contact_points_P, contact_frames_P)
    return hand_jacobian(J, model, hand.planar, finger_columns(hand), hand.dof)


def hand_jacobian_from_object(
    hand: Hand,
    q: Any,
    X_PO: Any,
    p_OC: Any,
    R_OC: Any,
    model: str | None = None,
) -> np.ndarray:
    """:func:`hand_jacobian_at` with the contacts given in the object frame.

    Parameters
    ----------
    X_PO : array_like, shape (..., 4, 4) (planar hands: also SE(2), (..., 3, 3))
        Object pose in the palm frame (planar hands: motions in the x-y plane).
    p_OC : array_like, shape (..., k, 3) (planar: (..., k, 2))
    R_OC : array_like, shape (..., k, 3, 3) (planar: (..., k, 2, 2))

    Returns
    -------
    J_h : ndarray, shape (..., k n_i, m)
    """
    X_PO, p_OC, R_OC = (np.asarray(a, dtype=float) for a in (X_PO, p_OC, R_OC))
    dim = 2 if hand.planar else 3
    column = 2 if X_PO.shape[-2:] == (3, 3) else 3  # SE(2) or SE(3)
    R_PO, p_PO = X_PO[..., None, :dim, :dim], X_PO[..., None, :dim, column]
    points = np.einsum("...ij,...j->...i", R_PO, p_OC[..., :dim]) + p_PO
    return hand_jacobian_at(hand, q, points, R_PO @ R_OC, model)
