r"""A hand restricted to some of its fingers: the others held still, as fixed geometry.

Real dexterous grasps often use a subset of the fingers (thumb, index and middle) with the
others kept out of the way. :func:`subset_hand` returns a :class:`~planner.hands.model.Hand`
whose ``fingers`` are the chosen (*active*) ones, in the full hand's order, and whose *idle*
fingers are held at an idle posture and become part of the palm:

- every collision capsule and shape of an idle finger, its fingertip (a sphere capsule, or
  the thin plate MuJoCo models a pad with) and its visual shapes are moved by the full
  hand's forward kinematics at the idle posture into the palm frame and appended to
  ``palm_capsules``, ``palm_shapes`` and ``visuals`` (joint -1). The planner's collision
  checks against the object (palm pieces are never exempt) and its pictures then include
  them with no change;
- the idle joints and their values are recorded (``Hand.idle_joints``; coupled joints that
  became constants in ``Hand.idle_coupled``) and the full hand is kept (``Hand.base``):
  MuJoCo scenes (:func:`planner.physics.scene.build_scene`) are built from the full hand
  with the idle joints' servos and positions at their values, so that the self-collision
  checks see active against idle fingers exactly as the full hand has them, and the
  verification holds the idle fingers at their posture.

Couplings (:class:`~planner.hands.model.Mimic`): a joint of an active finger whose leader is
idle follows a constant, ``multiplier * idle_value + offset``; it becomes a fixed joint whose
origin includes that motion (its moving frame, hence every shape on it, is where the full
hand puts it). A joint of an idle finger that follows an active joint cannot be held still:
such a subset is refused.

**The idle posture** (:data:`IDLE_POSTURES`, default :data:`DEFAULT_IDLE`): ``"straight"``
puts every idle joint at the value within its limits nearest 0 (the file's zero posture: for
the Allegro hand a straight finger, spread 0; its thumb at the lower limit of its rotation),
``"tucked"`` curls it as far towards the limits of larger magnitude (flexion at the upper
limit; a joint with symmetric limits, such as a spread joint, at the value nearest 0) as it
can go while keeping 2 mm from the palm and the other idle fingers (fully curled, an
Allegro fingertip sits 4 mm, its thumb 22 mm, inside the palm box). Measured on the Allegro
hand with thumb, index and middle active and the ring finger idle, 256 contact sets on each
of five YCB objects (002, 003, 006, 011, 025; stage 1 only, seed 0): straight 341 postures
scored, 177 colliding with the object, tucked 304 and 208. The curled finger lies across the
palm's face, where the object is held; the straight one, beside the middle finger, is in
the way less often. Self-collisions were alike (271 and 277), all between active fingers.
Hence ``"straight"``.
"""

from __future__ import annotations

import itertools
import re
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from planner.errors import InputError
from planner.hands.ik_solver import joint_limits
from planner.hands.kinematics import (
    _motion,
    coupled_values,
    forward_kinematics,
    full_joint_values,
    joint_frames,
)
from planner.hands.model import PAD_HALF, Capsule, Finger, Hand, Shape, Visual

__all__ = [
    "DEFAULT_IDLE",
    "IDLE_POSTURES",
    "PAD_HALF",
    "full_joint_values",
    "idle_posture",
    "min_fingers",
    "parse_fingers",
    "subset_hand",
    "subsets",
    "thumb_of",
]

IDLE_POSTURES = ("straight", "tucked")
"""The idle postures :func:`idle_posture` knows (module docstring)."""
DEFAULT_IDLE = "straight"
"""The idle posture of :func:`subset_hand` by default (measured: module docstring)."""
TUCK_STEPS = tuple(np.round(np.linspace(1.0, 0.0, 21), 2))
"""Fractions of the way from straight to fully curled that ``"tucked"`` tries, in order."""
TUCK_CLEARANCE = 2e-3
"""m, what a tucked idle finger keeps from the palm and the other idle fingers."""
SYMMETRIC = 1e-9
"""Limits whose magnitudes differ by less than this are symmetric (``"tucked"``)."""
FINGER_CHOICES = ("all", "auto")
"""The words of the ``fingers`` plan option besides a list of finger names."""
_THUMB = re.compile(r"(^|[^a-z])th(umb)?([^a-z]|$)", re.IGNORECASE)
_CACHE: OrderedDict = OrderedDict()


def min_fingers(contact_model: str, planar: bool = False) -> int:
    """The fewest contacts that can be in force closure under a contact model: in 3-D, 3
    point contacts with friction (two cannot resist a torque about the line through them),
    2 soft fingers, 7 frictionless ones; in the plane 2 with friction, 4 without."""
    if planar:
        return 4 if contact_model == "frictionless" else 2
    return {"frictionless": 7, "pcwf": 3, "soft": 2}[contact_model]


def thumb_of(hand: Hand) -> int | None:
    """The index of the finger the hand names its thumb (a name ``thumb``, ``th``, ``th_tip``,
    ``lh_thumb``, ...: the word ``th`` or ``thumb``), or None."""
    for i, finger in enumerate(hand.fingers):
        if _THUMB.search(finger.name):
            return i
    return None


def idle_posture(hand: Hand, kind: str = DEFAULT_IDLE) -> np.ndarray:
    """Joint values (m,) of ``hand`` at the idle posture ``kind`` (module docstring), within
    :func:`planner.hands.ik_solver.joint_limits` (which keep coupled joints within theirs)."""
    if kind not in IDLE_POSTURES:
        raise InputError(f"idle: unknown posture {kind!r}; allowed: {', '.join(IDLE_POSTURES)}")
    lo, hi = joint_limits(hand)
    nearest_zero = np.clip(0.0, lo, hi)
    if kind == "straight":
        return nearest_zero
    larger = np.where(np.abs(hi) >= np.abs(lo), hi, lo)
    return np.where(np.abs(np.abs(hi) - np.abs(lo)) < SYMMETRIC, nearest_zero, larger)


def _tucked(hand: Hand, active: tuple[str, ...]) -> np.ndarray:
    """The idle joints curled as far as they go towards ``"tucked"`` (fraction
    :data:`TUCK_STEPS` of the way from straight) while every idle part keeps
    :data:`TUCK_CLEARANCE` from the palm and the other idle fingers (MuJoCo's distances):
    fully curled, an Allegro fingertip sits 4 mm (the thumb's 22 mm) inside the palm."""
    from planner.physics.penetrations import penetrations
    from planner.physics.scene import build_scene

    straight, curled = idle_posture(hand, "straight"), idle_posture(hand, "tucked")
    for t in TUCK_STEPS:
        q = straight + t * (curled - straight)
        sub = _restricted(hand, active, q)
        p = penetrations(build_scene(sub), 0.5 * np.add(*joint_limits(sub)))
        idle = [
            d
            for (a, b), d in zip(p.self_pairs, p.self_distance, strict=True)
            if not any(g.split("/")[0] in active for g in (a, b))
        ]
        if min(idle, default=np.inf) >= TUCK_CLEARANCE:
            return q
    return straight


def _finger_names(hand: Hand) -> str:
    return ", ".join(f.name for f in hand.fingers)


def parse_fingers(hand: Hand, value: str, contact_model: str) -> str | tuple[str, ...]:
    """The ``fingers`` option: ``"all"``, ``"auto"`` or the chosen finger names (in the hand's
    order), from ``"all"``, ``"auto"`` or a comma-separated list of the hand's finger names.

    Raises
    ------
    InputError
        Not a string, an unknown or repeated finger name, or fewer fingers than the contact
        model needs for force closure (:func:`min_fingers`); the message names the allowed
        values.
    """
    if not isinstance(value, str):
        raise InputError(f"fingers: expected 'all', 'auto' or finger names, got {value!r}")
    if value.strip() in FINGER_CHOICES:
        return value.strip()
    names = [n.strip() for n in value.split(",") if n.strip()]
    known = [f.name for f in hand.fingers]
    allowed = f"'all', 'auto' or a comma-separated list of {', '.join(known)}"
    if not names:
        raise InputError(f"fingers: expected {allowed}, got {value!r}")
    for name in names:
        if name not in known:
            raise InputError(
                f"fingers: hand {hand.name!r} has no finger {name!r}; allowed: {allowed}"
            )
    if len(set(names)) != len(names):
        raise InputError(f"fingers: a finger is named twice in {value!r}; allowed: {allowed}")
    least = min_fingers(contact_model, hand.planar)
    if len(names) < least:
        raise InputError(
            f"fingers: {len(names)} finger{'s' if len(names) > 1 else ''} ({', '.join(names)}) "
            f"cannot hold an object in force closure with the {contact_model!r} contact model, "
            f"which needs at least {least}; allowed: {allowed}"
        )
    return tuple(n for n in known if n in names)


def subsets(hand: Hand, contact_model: str) -> list[tuple[str, ...]]:
    """The finger subsets ``fingers="auto"`` tries after the full hand, in order: largest
    first, down to :func:`min_fingers`; within a size, those with the hand's thumb
    (:func:`thumb_of`) first, then in the order of the hand's fingers. Subsets whose idle
    finger follows an active joint (which cannot be held still) are left out."""
    k, least = len(hand.fingers), min_fingers(contact_model, hand.planar)
    thumb = thumb_of(hand)
    out = []
    for size in range(k - 1, least - 1, -1):
        combos = list(itertools.combinations(range(k), size))
        combos.sort(key=lambda c: thumb is not None and thumb not in c)  # stable
        for combo in combos:
            names = tuple(hand.fingers[i].name for i in combo)
            if _follower_of_active(hand, names) is None:
                out.append(names)
    return out


def _follower_of_active(hand: Hand, active: Sequence[str]) -> tuple[str, str, str] | None:
    """``(idle finger, joint, active leader)`` of an idle joint that follows an active one."""
    own = {j.name: f.name for f in hand.fingers for j in f.all_joints}
    for finger in hand.fingers:
        if finger.name in active:
            continue
        for joint in finger.all_joints:
            if joint.mimic is not None and own.get(joint.mimic.joint) in active:
                return finger.name, joint.name, joint.mimic.joint
    return None


def subset_hand(
    hand: Hand,
    fingers: Sequence[str],
    idle: str | Mapping[str, float] = DEFAULT_IDLE,
) -> Hand:
    """The hand restricted to ``fingers``, the others idle (module docstring).

    Parameters
    ----------
    hand : Hand
        The full hand (a subset hand's ``base`` is used in its place).
    fingers : sequence of str
        The active fingers' names (any order; the result keeps the hand's order). All of
        the hand's fingers: ``hand`` itself.
    idle : str or mapping
        An idle posture of :data:`IDLE_POSTURES`, or ``{joint: value}`` of every actuated
        joint of the idle fingers (as a plan's ``idle_joints`` gives them).

    Raises
    ------
    InputError
        An unknown or repeated finger name, no finger, a planar hand, an idle finger whose
        joint follows an active one, idle joint values missing, unknown or outside the
        limits.
    """
    hand = hand.base if hand.base is not None else hand
    known = [f.name for f in hand.fingers]
    unknown = [n for n in fingers if n not in known]
    if unknown or not fingers or len(set(fingers)) != len(fingers):
        raise InputError(
            f"fingers: expected distinct finger names of hand {hand.name!r} "
            f"({_finger_names(hand)}), got {', '.join(map(str, fingers)) or 'none'}"
        )
    if len(fingers) == len(known):
        return hand
    active = tuple(n for n in known if n in fingers)
    clash = _follower_of_active(hand, active)
    if clash is not None:
        raise InputError(
            f"fingers: finger {clash[0]!r} cannot be idle while {_finger_of(hand, clash[2])!r} "
            f"is active: its joint {clash[1]!r} follows {clash[2]!r} (a coupling); make "
            f"{clash[0]!r} active too"
        )
    key = (id(hand), active, idle if isinstance(idle, str) else tuple(sorted(idle.items())))
    cached = _CACHE.get(key)
    if cached is not None and cached.base is hand:
        _CACHE.move_to_end(key)
        return cached
    q = _idle_values(hand, active, idle)
    out = _restricted(hand, active, q)
    _CACHE[key] = out
    while len(_CACHE) > 32:
        _CACHE.popitem(last=False)
    return out


def _idle_values(
    hand: Hand, active: tuple[str, ...], idle: str | Mapping[str, float]
) -> np.ndarray:
    """The full hand's q (m,): idle joints at the idle posture, active ones at mid-range
    (they do not matter: no idle joint follows them)."""
    lo, hi = joint_limits(hand)
    q = 0.5 * (lo + hi)
    idle_columns = [
        c for c, name in enumerate(hand.joint_names) if _finger_of(hand, name) not in active
    ]
    if isinstance(idle, str):
        posture = _tucked(hand, active) if idle == "tucked" else idle_posture(hand, idle)
        q[idle_columns] = posture[idle_columns]
        return q
    if not isinstance(idle, Mapping):
        raise InputError(f"idle: expected a posture name or {{joint: value}}, got {idle!r}")
    names = [hand.joint_names[c] for c in idle_columns]
    extra = [n for n in idle if n not in names]
    missing = [n for n in names if n not in idle]
    if extra or missing:
        raise InputError(
            f"idle: expected a value for each idle joint ({', '.join(names)}); "
            f"{'unknown: ' + ', '.join(extra) if extra else 'missing: ' + ', '.join(missing)}"
        )
    for c, name in zip(idle_columns, names, strict=True):
        value = idle[name]
        if isinstance(value, bool) or not isinstance(value, int | float | np.number):
            raise InputError(f"idle: {name}: expected a number, got {value!r}")
        if not lo[c] - 1e-9 <= value <= hi[c] + 1e-9:
            raise InputError(
                f"idle: {name} = {value!r} is outside its limits [{lo[c]:g}, {hi[c]:g}]"
            )
        q[c] = float(value)
    return q


def _finger_of(hand: Hand, joint: str) -> str:
    return next(f.name for f in hand.fingers if any(j.name == joint for j in f.joints))


def _restricted(hand: Hand, active: tuple[str, ...], q: np.ndarray) -> Hand:
    """The hand restricted to the ``active`` fingers, the idle ones held at their values in the
    full hand's q (m,) (module docstring)."""
    frames = joint_frames(hand, q)
    tips = forward_kinematics(hand, q)
    coupled_names, coupled = coupled_values(hand, q)
    coupled_at = dict(zip(coupled_names, coupled.tolist(), strict=True))
    idle_index = [i for i, f in enumerate(hand.fingers) if f.name not in active]
    idle_joint_names = {j.name for i in idle_index for j in hand.fingers[i].all_joints}
    palm_capsules, palm_shapes = _palm_geometry(hand, idle_index, frames, tips)
    visuals = _restricted_visuals(hand, active, frames)
    fingers, fixed = _active_fingers(hand, active, idle_joint_names, coupled_at)
    idle_coupled = [
        (name, float(coupled_at[name])) for name in coupled_names if name in idle_joint_names
    ]
    idle_joints = tuple(
        (name, float(q[c])) for c, name in enumerate(hand.joint_names) if name in idle_joint_names
    )
    idle_names = ", ".join(hand.fingers[i].name for i in idle_index)
    return replace(
        hand,
        fingers=tuple(fingers),
        palm_capsules=tuple(palm_capsules),
        palm_shapes=tuple(palm_shapes),
        visuals=tuple(visuals),
        extra=_restricted_extra(hand, fingers),
        description=f"{hand.description} [fingers {', '.join(active)}; idle {idle_names}]",
        base=hand,
        idle_joints=idle_joints,
        idle_coupled=tuple(idle_coupled + [f for f in fixed if f not in idle_coupled]),
    )


def _frame_at(frames: list[np.ndarray], i: int, joint: int) -> np.ndarray:
    """The moving frame (4, 4) of joint ``joint`` of finger i in the palm frame (the identity
    for -1, the palm), from :func:`~planner.hands.kinematics.joint_frames`'s ``frames``."""
    return np.eye(4) if joint < 0 else frames[i][joint]


def _palm_geometry(
    hand: Hand, idle_index: list[int], frames: list[np.ndarray], tips: np.ndarray
) -> tuple[list[Capsule], list[Shape]]:
    """The palm's capsules and shapes followed by those of the idle fingers ``idle_index``
    (their collision geometry and fingertips, ``tips`` (k, 4, 4)) moved into the palm frame."""
    palm_capsules, palm_shapes = list(hand.palm_capsules), list(hand.palm_shapes)
    for i in idle_index:
        finger = hand.fingers[i]
        for c in finger.capsules:
            X = _frame_at(frames, i, c.joint)
            a = X[:3, :3] @ np.asarray(c.a, float) + X[:3, 3]
            b = X[:3, :3] @ np.asarray(c.b, float) + X[:3, 3]
            palm_capsules.append(Capsule(-1, a, b, c.radius))
        for s in finger.shapes:
            pose = _frame_at(frames, i, s.joint) @ np.asarray(s.pose, float)
            name = f"{finger.name}/{s.name}" if s.name else finger.name
            palm_shapes.append(replace(s, joint=-1, pose=pose, name=name))
        tip = finger.fingertip
        if tip.shape == "sphere" and tip.radius > 0:
            centre = tips[i, :3, 3].copy()
            palm_capsules.append(Capsule(-1, centre, centre.copy(), tip.radius))
        elif tip.shape == "pad" and tip.patch_radius > 0:
            inset = np.eye(4)
            inset[2, 3] = -PAD_HALF
            size = np.array([tip.patch_radius, tip.patch_radius, PAD_HALF])
            palm_shapes.append(Shape(-1, "box", tips[i] @ inset, size, name=f"{finger.name}/tip"))
    return palm_capsules, palm_shapes


def _restricted_visuals(
    hand: Hand, active: tuple[str, ...], frames: list[np.ndarray]
) -> list[Visual]:
    """The visual shapes: the palm's, the active fingers' renumbered, the idle fingers' moved
    into the palm frame."""
    visuals = []
    for visual in hand.visuals:
        if visual.finger < 0:
            visuals.append(visual)
        elif hand.fingers[visual.finger].name in active:
            new = active.index(hand.fingers[visual.finger].name)
            visuals.append(Visual(new, visual.shape))
        else:
            s = visual.shape
            pose = _frame_at(frames, visual.finger, s.joint) @ np.asarray(s.pose, float)
            visuals.append(Visual(-1, replace(s, joint=-1, pose=pose)))
    return visuals


def _active_fingers(
    hand: Hand,
    active: tuple[str, ...],
    idle_joint_names: set[str],
    coupled_at: dict[str, float],
) -> tuple[list[Finger], list[tuple[str, float]]]:
    """The active fingers, a joint that follows an idle one fixed at its value
    ``coupled_at`` (its origin moved by that motion), and the ``(joint, value)`` so fixed."""
    position = {f.name: i for i, f in enumerate(hand.fingers)}
    fingers, fixed = [], []
    for name in active:
        finger = hand.fingers[position[name]]
        joints, changed = [], False
        for joint in finger.all_joints:  # the chain, then the branches (their parents kept)
            if joint.mimic is not None and joint.mimic.joint in idle_joint_names:
                value = coupled_at[joint.name]
                origin = np.asarray(joint.origin, float) @ _motion(
                    joint.type, np.asarray(joint.axis, float), np.asarray(value)
                )
                joints.append(replace(joint, type="fixed", origin=origin, lower=value,
                                      upper=value, mimic=None))  # fmt: skip
                fixed.append((joint.name, float(value)))
                changed = True
            else:
                joints.append(joint)
        n = len(finger.joints)
        if changed:
            finger = replace(finger, joints=tuple(joints[:n]), branches=tuple(joints[n:]))
        fingers.append(finger)
    return fingers, fixed


def _restricted_extra(hand: Hand, fingers: list[Finger]) -> dict:
    """``hand.extra``, its ``collision_exclude`` pairs kept only where both bodies remain
    among the palm and the ``fingers``' joints."""
    extra = dict(hand.extra)
    bodies = {"palm"} | {f"{f.name}/{j.name}" for f in fingers for j in f.all_joints}
    if "collision_exclude" in extra:
        extra["collision_exclude"] = [
            pair for pair in extra["collision_exclude"] if all(b in bodies for b in pair)
        ]
    return extra
