r"""Finger kinematics of Section 2.2: the joint variables theta of (2.2-12) and their
couplings, forward kinematics (2.2-5) and the frame of every joint; the Jacobians (2.2-6) to
(2.2-12) are :mod:`planner.hands.jacobians`.

Conventions (docs/conventions.md#joint-order):

- Joint values ``q`` have shape (..., m), ordered as :attr:`Hand.joint_names` (finger by
  finger, chain order, fixed joints skipped): theta of (2.2-12). Every function is batched
  over the leading axes ``...`` in one numpy pass (loops run over fingers and joints only).
- Finger i's kinematics depend on its variables :math:`\theta_i` (..., n_i), the columns
  ``finger_columns(hand)[i]`` of q: its own actuated joints (``finger_slices(hand)[i]``) and,
  when a joint of it mimics a joint of another finger, that leader's column too. Per-finger
  Jacobians have one column per variable; :func:`~planner.hands.jacobians.hand_jacobian_at`
  puts them in place.
- Poses are ``X_PT`` (4, 4), the fingertip frame T in the palm frame P.
- Each joint's constant terms (its placement times its motion) and each finger's Jacobian
  terms are computed once. Fingers of one structure (the same joint types and couplings) are
  stacked on a finger axis and evaluated together, in one pass over their joints, for the
  fingertip poses here and the fingertip Jacobians of :mod:`planner.hands.jacobians`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.hands.model import Finger, Hand, Joint
from planner.transforms import skew

__all__ = [
    "coupled_values",
    "coupling_table",
    "finger_columns",
    "finger_slices",
    "fk_json",
    "forward_kinematics",
    "full_joint_values",
    "joint_frames",
    "joint_values",
]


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
