r"""Finger kinematics of Section 2.2: forward kinematics (2.2-5), the fingertip Jacobians
:math:`\bar J_i` (2.2-6), the contact-frame Jacobians :math:`J_i` (2.2-7) and the hand
Jacobian :math:`J_h = B^T J` (2.2-10) with J block diagonal (2.2-12) unless joints are
coupled across fingers.

Conventions (docs/conventions.md#joint-order):

- Joint values ``q`` have shape (..., m), ordered as :attr:`Hand.joint_names` (finger by
  finger, chain order, fixed joints skipped): theta of (2.2-12). Every function is batched
  over the leading axes ``...`` in one numpy pass (loops run over fingers and joints only).
- Finger i's kinematics depend on its variables :math:`\theta_i` (..., n_i), the columns
  ``finger_columns(hand)[i]`` of q: its own actuated joints (``finger_slices(hand)[i]``) and,
  when a joint of it mimics a joint of another finger, that leader's column too. Per-finger
  Jacobians have one column per variable; :func:`hand_jacobian_at` puts them in place.
- Poses are ``X_PT`` (4, 4), the fingertip frame T in the palm frame P.
- :math:`\bar J_i` maps joint rates to the **body twist** ``(v, omega)`` of the fingertip frame
  in fingertip coordinates, :math:`g^{-1}\dot g = [S(\omega), v; 0, 0]` (2.1-10). Planar
  hands use the rows ``(v_x, v_y, omega_z)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.grasp import contact_jacobian, hand_jacobian
from planner.hands.model import Finger, Hand, Joint
from planner.transforms import cross, planar_twist_transform, skew, twist_transform

__all__ = [
    "PLANAR_ROWS",
    "contact_jacobians",
    "coupled_values",
    "coupling_table",
    "finger_columns",
    "finger_slices",
    "fk_json",
    "forward_kinematics",
    "full_joint_values",
    "hand_jacobian_at",
    "hand_jacobian_from_object",
    "joint_frames",
    "joint_values",
    "tip_jacobian",
    "tip_palm_jacobian",
    "tip_palm_jacobians",
    "tip_point_jacobian",
]

PLANAR_ROWS = (0, 1, 5)
"""Rows of a spatial twist ``(v, omega)`` kept by planar hands: ``(v_x, v_y, omega_z)``."""


def finger_slices(hand: Hand) -> list[slice]:
    """For each finger, the slice of ``q`` of its own actuated joints: its variables
    :math:`\\theta_i`, unless it follows a joint of another finger (:func:`finger_columns`)."""
    out, start = [], 0
    for finger in hand.fingers:
        m_i = len(finger.moving_joints)
        out.append(slice(start, start + m_i))
        start += m_i
    return out


def finger_columns(hand: Hand) -> tuple[slice | np.ndarray, ...]:
    """For each finger, the columns of ``q`` of its variables :math:`\theta_i`
    (:attr:`~planner.hands.model.Finger.variables`): the finger's slice when it follows no
    joint of another finger (then equal to :func:`finger_slices`), else an int array (n_i,)."""
    return hand.finger_columns


def coupled_values(hand: Hand, q: Any) -> tuple[list[str], np.ndarray]:
    """The names of the coupled joints (:class:`~planner.hands.model.Mimic`) and their
    values (..., c) at joint values ``q`` (..., m): ``multiplier * q_source + offset``."""
    q = _checked_q(hand, q)
    names, values = [], []
    for finger, s in zip(hand.fingers, finger_columns(hand), strict=True):
        for joint, column in zip(finger.all_joints, finger.all_columns, strict=True):
            if joint.mimic is not None and column is not None:
                col, a, b = column
                names.append(joint.name)
                values.append(a * q[..., s][..., col] + b)
    return names, np.stack(values, axis=-1) if values else np.zeros((*q.shape[:-1], 0))


def full_joint_values(hand: Hand, q: Any) -> np.ndarray:
    """The full hand's joint values (..., m_base) of a subset hand's ``q`` (..., m): the active
    joints from ``q``, the idle ones at their values (``q`` itself for a full hand)."""
    q = np.asarray(q, dtype=float)
    if hand.base is None:
        return q
    idle = dict(hand.idle_joints)
    own = {name: c for c, name in enumerate(hand.joint_names)}
    out = np.empty((*q.shape[:-1], hand.base.dof))
    for c, name in enumerate(hand.base.joint_names):
        out[..., c] = q[..., own[name]] if name in own else idle[name]
    return out


def coupling_table(hand: Hand) -> dict[str, dict[str, Any]]:
    """``{joint: {"joint": leader, "multiplier": m, "offset": o}}`` for the coupled joints,
    in the order of :func:`coupled_values` (plain JSON types)."""
    return {
        j.name: {"joint": j.mimic.joint, "multiplier": float(j.mimic.multiplier),
                 "offset": float(j.mimic.offset)}
        for f in hand.fingers
        for j in f.driven_joints
        if j.mimic is not None
    }  # fmt: skip


def _checked_q(hand: Hand, q: Any) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != hand.dof:
        raise InputError(
            f"q: expected shape (..., {hand.dof}) for hand {hand.name!r} "
            f"(joints {', '.join(hand.joint_names)}), got {q.shape}"
        )
    if not np.all(np.isfinite(q)):
        raise InputError("q: joint values must be finite")
    return q


def _motion(joint_type: str, axis: np.ndarray, value: np.ndarray) -> np.ndarray:
    """The joint's motion (..., 4, 4): rotation about / translation along ``axis``."""
    M = np.zeros((*value.shape, 4, 4))
    M[..., 3, 3] = 1.0
    if joint_type == "prismatic":
        M[..., :3, :3] = np.eye(3)
        M[..., :3, 3] = value[..., None] * axis
        return M
    K, KK = _rodrigues_terms(np.asarray(axis, float).tobytes())
    s, c = np.sin(value)[..., None, None], np.cos(value)[..., None, None]
    M[..., :3, :3] = np.eye(3) + s * K + (1.0 - c) * KK
    return M


@lru_cache(maxsize=1024)
def _rodrigues_terms(axis: bytes) -> tuple[np.ndarray, np.ndarray]:
    """S(axis) and S(axis)^2 (3, 3) of Rodrigues' formula, for the axis's float64 bytes (a
    joint's axis is fixed: computed once, not at every evaluation of the chain)."""
    K = skew(np.frombuffer(axis))
    KK = K @ K
    K.flags.writeable = KK.flags.writeable = False  # shared by every call
    return K, KK


@lru_cache(maxsize=4096)
def _joint_terms(kind: str, origin: bytes, axis: bytes) -> tuple[np.ndarray, ...]:
    r"""The joint's placement times its motion, :math:`O\,M(v)`, as constant (4, 4) terms:
    ``(O, O D_1, O D_2)`` with :math:`M(v) = I + \sin v\, D_1 + (1 - \cos v) D_2` about a
    revolute axis (Rodrigues: :math:`D_1 = S(a)`, :math:`D_2 = S(a)^2`, padded to 4 x 4) or
    :math:`M(v) = I + v D_1` along a prismatic one (:math:`D_1` the axis in the translation
    column), for the float64 bytes of ``origin`` (4, 4) and ``axis`` (3,): computed once
    per joint, not at every evaluation of the chain."""
    base = np.frombuffer(origin).reshape(4, 4).copy()
    a = np.frombuffer(axis)
    D1, D2 = np.zeros((4, 4)), np.zeros((4, 4))
    if kind == "prismatic":
        D1[:3, 3] = a
    else:
        D1[:3, :3] = skew(a)
        D2[:3, :3] = D1[:3, :3] @ D1[:3, :3]
    terms = (base, base @ D1, base @ D2)
    for t in terms:
        t.flags.writeable = False  # shared by every call
    return terms


def _moved(
    X: np.ndarray | None, joint: Joint, column: tuple[int, float, float] | None, q_i: np.ndarray
) -> np.ndarray:
    """The moving frame of ``joint`` placed on the parent frame ``X`` (..., 4, 4) (None: the
    palm, the identity)."""
    terms = _joint_terms(
        joint.type,
        np.asarray(joint.origin, float).tobytes(),
        np.asarray(joint.axis, float).tobytes(),
    )
    T = _placed_motion(joint.type, column, terms, q_i)
    return T if X is None else X @ T


def _placed_motion(
    kind: str, column: tuple[int, float, float] | None, terms: tuple, q: np.ndarray
) -> np.ndarray:
    r""":math:`O\,M(v)` (..., 4, 4) from a joint's :func:`_joint_terms` (4, 4) each, or a
    stack's (g, 4, 4) each with ``q`` (..., g, n_i), at the value of its ``column`` of the
    variables ``q`` (a fixed joint, column None: O)."""
    base, OD1, OD2 = terms
    if column is None:
        return np.broadcast_to(base, (*q.shape[:-1], 4, 4))
    col, a, b = column
    value = q[..., col] if (a, b) == (1.0, 0.0) else a * q[..., col] + b
    if kind == "prismatic":
        return base + value[..., None, None] * OD1
    return (
        base + np.sin(value)[..., None, None] * OD1 + (1.0 - np.cos(value))[..., None, None] * OD2
    )


def _chain(finger: Finger, q_i: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Moving frames of every joint of ``finger``'s chain and the fingertip frame, in the
    palm.

    ``q_i`` (..., n_i), the finger's variables. Returns a list of (..., 4, 4) arrays, one
    per joint (fixed ones included), and ``X_PT`` (..., 4, 4).
    """
    X = None
    frames = []
    for joint, column in zip(finger.joints, finger.joint_columns, strict=True):
        X = _moved(X, joint, column, q_i)
        frames.append(X)
    if X is None:
        X = np.broadcast_to(np.eye(4), (*q_i.shape[:-1], 4, 4))
    return frames, X @ finger.tip


def _all_frames(finger: Finger, q_i: np.ndarray) -> list[np.ndarray]:
    """The chain's frames (:func:`_chain`), then each branch joint's, placed on its parent's
    (the palm's for parent -1): one (..., 4, 4) per joint of ``finger.all_joints``."""
    frames = _chain(finger, q_i)[0]
    columns = finger.all_columns[len(finger.joints) :]
    for joint, column in zip(finger.branches, columns, strict=True):
        parent = joint.parent
        assert parent is not None  # every branch joint names its parent (Finger checks it)
        frames.append(_moved(None if parent < 0 else frames[parent], joint, column, q_i))
    return frames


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


_JACOBIAN_TERMS: dict[int, tuple[Finger, int, tuple]] = {}
"""id(finger) -> (the finger, n_i, its :func:`_jacobian_terms`); the finger is kept, so an id
is never reused while its entry lives, and checked by identity."""


def _jacobian_terms(
    finger: Finger, n_i: int
) -> tuple[tuple[int, ...], np.ndarray, np.ndarray, np.ndarray]:
    """The chain joints with a variable, their axes (n_j, 3) in their own frames, whether
    each is revolute (n_j,), and the multipliers (n_j, n_i) that put each joint's twist in
    its variable's column (a coupled joint adds ``multiplier`` times its own); computed once
    per finger."""
    entry = _JACOBIAN_TERMS.get(id(finger))
    if entry is not None and entry[0] is finger and entry[1] == n_i:
        return entry[2]
    columns = finger.joint_columns
    moving = tuple(j for j, c in enumerate(columns) if c is not None)
    select = np.zeros((len(moving), n_i))
    for row, j in enumerate(moving):
        column = columns[j]
        assert column is not None  # moving joints have a column
        select[row, column[0]] = column[1]
    axes = np.array([np.asarray(finger.joints[j].axis, float) for j in moving]).reshape(-1, 3)
    revolute = np.array([finger.joints[j].type != "prismatic" for j in moving], dtype=bool)
    for array in (axes, revolute, select):
        array.flags.writeable = False
    terms = (moving, axes, revolute, select)
    if len(_JACOBIAN_TERMS) >= 4096:  # bounded: forget everything (rebuilt on demand)
        _JACOBIAN_TERMS.clear()
    _JACOBIAN_TERMS[id(finger)] = (finger, n_i, terms)
    return terms


def forward_kinematics(hand: Hand, q: Any) -> np.ndarray:
    """Fingertip poses :math:`g_{pf_i}(\\theta_i)` of (2.2-5) for every finger.

    Parameters
    ----------
    hand : Hand
    q : array_like, shape (..., m)

    Returns
    -------
    X_PT : ndarray, shape (..., k, 4, 4)
        Fingertip frames (the centre of each fingertip sphere or pad face) in the palm frame.
    """
    q = _checked_q(hand, q)
    tips: list[Any] = [None] * len(hand.fingers)
    for stack in _stacks(hand):
        X_PT = _stacked_chain(stack, _stacked_q(hand, stack, q))[1]
        for j, i in enumerate(stack.fingers):
            tips[i] = X_PT[..., j, :, :]
    return np.stack(tips, axis=-3)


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


@dataclass(frozen=True)
class _Stack:
    """Fingers of one structure (``fingers``, indices into the hand's) with their chains'
    constant terms stacked on a finger axis: per chain joint its type, its column
    ``(variable, multiplier, offset)`` or None and :func:`_joint_terms` (g, 4, 4) each;
    the tip offsets (g, 4, 4) and the :func:`_jacobian_terms` (axes (g, n_j, 3))."""

    fingers: tuple[int, ...]
    joints: tuple[tuple[str, tuple[int, float, float] | None, tuple[np.ndarray, ...]], ...]
    tip: np.ndarray
    jacobian: tuple


def _structure(finger: Finger) -> tuple:
    """What fingers must share to be stacked: the variables, the joint types and columns."""
    kinds = tuple(j.type for j in finger.joints)
    return len(finger.variables), kinds, tuple(finger.joint_columns)


_STACKS: dict[int, tuple[Hand, tuple[_Stack, ...]]] = {}
"""id(hand) -> (the hand, its stacks); the hand is kept, so an id is never reused while its
entry lives, and checked by identity."""


def _stacks(hand: Hand) -> tuple[_Stack, ...]:
    """The hand's fingers grouped by :func:`_structure`, in order of their first finger;
    computed once per hand."""
    entry = _STACKS.get(id(hand))
    if entry is not None and entry[0] is hand:
        return entry[1]
    groups: dict[tuple, list[int]] = {}
    for i, finger in enumerate(hand.fingers):
        groups.setdefault(_structure(finger), []).append(i)
    stacks = tuple(_stack(hand, members) for members in groups.values())
    if len(_STACKS) >= 1024:  # bounded: forget everything (rebuilt on demand)
        _STACKS.clear()
    _STACKS[id(hand)] = (hand, stacks)
    return stacks


def _stack(hand: Hand, members: list[int]) -> _Stack:
    fingers = [hand.fingers[i] for i in members]
    first = fingers[0]
    joints = []
    for position, (joint, column) in enumerate(zip(first.joints, first.joint_columns, strict=True)):
        terms = [
            _joint_terms(
                f.joints[position].type,
                np.asarray(f.joints[position].origin, float).tobytes(),
                np.asarray(f.joints[position].axis, float).tobytes(),
            )
            for f in fingers
        ]
        stacked = tuple(_frozen(np.stack(t)) for t in zip(*terms, strict=True))
        joints.append((joint.type, column, stacked))
    n_i = len(first.variables)
    per_finger = [_jacobian_terms(f, n_i) for f in fingers]
    moving, _, revolute, select = per_finger[0]
    axes = _frozen(np.stack([t[1] for t in per_finger]).reshape(len(fingers), -1, 3))
    tip = _frozen(np.stack([np.asarray(f.tip, float) for f in fingers]))
    return _Stack(tuple(members), tuple(joints), tip, (moving, axes, revolute, select))


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False  # shared by every call
    return a


def _stacked_q(hand: Hand, stack: _Stack, q: np.ndarray) -> np.ndarray:
    """The stacked fingers' variables (..., g, n_i) from the hand's ``q`` (..., m)."""
    columns = finger_columns(hand)
    return np.stack([q[..., columns[i]] for i in stack.fingers], axis=-2)


def _stacked_chain(stack: _Stack, q_g: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """:func:`_chain` of a stack: every chain joint's moving frame (..., g, 4, 4) and the
    fingertip frames (..., g, 4, 4), for the stacked variables ``q_g`` (..., g, n_i)."""
    X = None
    frames = []
    for kind, column, terms in stack.joints:
        T = _placed_motion(kind, column, terms, q_g)
        X = T if X is None else X @ T
        frames.append(X)
    if X is None:
        X = np.broadcast_to(np.eye(4), (*q_g.shape[:-1], 4, 4))
    return frames, X @ stack.tip


def joint_frames(hand: Hand, q: Any) -> list[np.ndarray]:
    """The moving frame of every joint in the palm frame, for collision geometry.

    Returns
    -------
    frames : list of k ndarrays, shapes (..., n_joints_i, 4, 4)
        Finger i's frames in the order of ``Finger.all_joints`` (the chain, fixed joints
        included, then the branch joints): the frames that
        :class:`~planner.hands.model.Capsule`, ``Shape`` and ``Inertial`` refer to by index.
    """
    q = _checked_q(hand, q)
    return [
        np.stack(_all_frames(f, q[..., s]), axis=-3)
        for f, s in zip(hand.fingers, finger_columns(hand), strict=True)
    ]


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


def joint_values(hand: Hand, q: Any) -> np.ndarray:
    """Joint values (m,) from a mapping joint name -> value or a list in ``joint_names`` order.

    Raises
    ------
    InputError
        Naming an unknown or missing joint, or the expected length.
    """
    names = hand.joint_names
    if isinstance(q, Mapping):
        unknown = [k for k in q if k not in names]
        if unknown:
            raise InputError(
                f"q: unknown joint {unknown[0]!r} for hand {hand.name!r}; "
                f"joints: {', '.join(names)}"
            )
        missing = [n for n in names if n not in q]
        if missing:
            raise InputError(f"q: missing joint {missing[0]!r} (every joint needs a value)")
        values = [q[n] for n in names]
    elif isinstance(q, Sequence | np.ndarray) and not isinstance(q, str):
        values = list(q)
        if len(values) != len(names):
            raise InputError(
                f"q: expected {len(names)} values in the order {', '.join(names)}, "
                f"got {len(values)}"
            )
    else:
        raise InputError("q: expected a mapping joint name -> value or a list of values")
    for name, v in zip(names, values, strict=True):
        if isinstance(v, bool) or not isinstance(v, int | float | np.number):
            raise InputError(f"q: {name}: expected a number, got {v!r}")
    return _checked_q(hand, np.array(values, dtype=float))


def fk_json(hand: Hand, q: Any) -> dict:
    """JSON-ready forward kinematics for ``grasp-planner hands fk REF --q Q.json``.

    ``q`` is a mapping joint name -> value or a list in ``hand.joint_names`` order
    (:func:`joint_values`). Returns the joint values, whether each is within its limits, the
    coupled joints' values (``coupled``, :func:`coupled_values`), and per finger the fingertip
    pose ``X_PT`` (4x4), its position and, for a sphere fingertip, its radius.
    """
    values = joint_values(hand, q)
    X_PT = forward_kinematics(hand, values)
    names, coupled = coupled_values(hand, values)
    joints = [j for f in hand.fingers for j in f.moving_joints]
    fingers = []
    for i, finger in enumerate(hand.fingers):
        fingers.append(
            {
                "name": finger.name,
                "X_PT": X_PT[i].tolist(),
                "position": X_PT[i, :3, 3].tolist(),
                "fingertip_radius": float(finger.fingertip.radius),
            }
        )
    return {
        "hand": hand.name,
        "q": {j.name: float(v) for j, v in zip(joints, values, strict=True)},
        "within_limits": {
            j.name: bool(j.lower <= v <= j.upper) for j, v in zip(joints, values, strict=True)
        },
        "coupled": dict(zip(names, (float(v) for v in coupled), strict=True)),
        "fingers": fingers,
    }
