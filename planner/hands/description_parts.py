"""The parts of a hand description (:mod:`planner.hands.description`) read into the hand model
(:mod:`planner.hands.model`): capsules, shapes (a mesh's vertices and faces), inertials,
joints (limits, actuator, ``mimic``), branch joints placed on the palm or on a joint listed
before them, fingertips and fingers, each checked field by field with the readers of
:mod:`planner.hands.description_values`; and the checks across the fingers (finger and joint
names unique over the hand, a planar hand's origins and axes in the palm's x-y plane).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from planner.contacts import ContactModel
from planner.hands.description_values import (
    MAX_HAND_VALUE,
    _choice,
    _Ctx,
    _length,
    _list,
    _mapping,
    _number,
    _origin,
    _positive,
    _string,
    _vector,
)
from planner.hands.model import (
    SHAPE_KINDS,
    Capsule,
    CouplingError,
    Finger,
    Fingertip,
    Inertial,
    Joint,
    Mimic,
    Shape,
)
from planner.limits import MAX_JOINT, MAX_LENGTH
from planner.tolerances import PLANAR_TOL

__all__ = ["JOINT_TYPES", "PALM", "TIP_SHAPES"]

JOINT_TYPES = ("revolute", "prismatic", "fixed")
TIP_SHAPES = ("sphere", "pad")
PALM = "palm"
"""The ``parent`` of a branch joint placed on the palm (no joint may be named so)."""
_FINGER_FIELDS = {"name": True, "joints": True, "tip": True, "branches": False}
_JOINT_FIELDS = {
    "name": True,
    "type": True,
    "axis": False,
    "origin": False,
    "limits": False,
    "link": False,
    "effort": False,
    "kp": False,
    "mimic": False,
}
_MIMIC_FIELDS = {"joint": True, "multiplier": False, "offset": False}
_LIMIT_FIELDS = {"lower": True, "upper": True}
_LINK_FIELDS = {"capsules": False, "shapes": False, "inertial": False}
_SHAPE_FIELDS = {"kind": True, "size": False, "origin": False, "vertices": False,
                 "faces": False, "name": False}  # fmt: skip
_CAPSULE_FIELDS = {"a": True, "b": True, "radius": True}
_INERTIAL_FIELDS = {"mass": True, "com": True, "inertia": True}
_INERTIA_FIELDS = {
    "ixx": True,
    "iyy": True,
    "izz": True,
    "ixy": False,
    "ixz": False,
    "iyz": False,
}
_TIP_FIELDS = {
    "origin": False,
    "shape": True,
    "radius": False,
    "patch_radius": True,
    "pad_direction": False,
    "pad_cone": False,
}


# --------------------------------------------------------------------------------------------
# parts
# --------------------------------------------------------------------------------------------


def _capsules(value: Any, path: str, ctx: _Ctx, joint: int) -> tuple[Capsule, ...]:
    out = []
    for i, item in enumerate(_list(value, path, ctx)):
        p = f"{path}[{i}]"
        item = _mapping(item, p, ctx, _CAPSULE_FIELDS)
        a = _vector(item["a"], f"{p}.a", ctx, maximum=MAX_LENGTH)
        b = _vector(item["b"], f"{p}.b", ctx, maximum=MAX_LENGTH)
        radius = _positive(item["radius"], f"{p}.radius", ctx, maximum=MAX_LENGTH)
        out.append(Capsule(joint, a, b, radius))
    return tuple(out)


def _shapes(value: Any, path: str, ctx: _Ctx, joint: int) -> tuple[Shape, ...]:
    out = []
    for i, item in enumerate(_list(value, path, ctx)):
        p = f"{path}[{i}]"
        item = _mapping(item, p, ctx, _SHAPE_FIELDS)
        kind = _choice(item["kind"], f"{p}.kind", ctx, SHAPE_KINDS)
        pose = _origin(item.get("origin"), f"{p}.origin", ctx)
        name = _string(item["name"], f"{p}.name", ctx) if "name" in item else ""
        if kind == "mesh":
            vertices = _rows(item.get("vertices"), f"{p}.vertices", ctx, 3, float)
            faces = _rows(item.get("faces"), f"{p}.faces", ctx, 3, int)
            if len(vertices) < 4:
                raise ctx.error(f"{p}.vertices", "a mesh shape needs at least 4 vertices")
            if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
                raise ctx.error(
                    f"{p}.faces", f"vertex indices must lie in [0, {len(vertices) - 1}]"
                )
            out.append(Shape(joint, kind, pose, np.ones(3), vertices, faces, name=name))
            continue
        if "size" not in item:
            raise ctx.error(f"{p}.size", f"missing (required for a {kind})")
        size = _vector(item["size"], f"{p}.size", ctx, maximum=MAX_LENGTH)
        needed = 2 if kind == "cylinder" else 3
        if np.any(size[:needed] <= 0):
            raise ctx.error(f"{p}.size", f"the first {needed} sizes of a {kind} must be > 0")
        out.append(Shape(joint, kind, pose, size, name=name))
    return tuple(out)


def _rows(value: Any, path: str, ctx: _Ctx, width: int, kind: type) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise ctx.error(path, f"must be a non-empty list of [{width} numbers]")
    bound = MAX_LENGTH if kind is float else MAX_HAND_VALUE
    rows = [_vector(row, f"{path}[{i}]", ctx, width, maximum=bound) for i, row in enumerate(value)]
    array = np.array(rows)
    if kind is int:
        if not np.all(array == np.round(array)):
            raise ctx.error(path, "must hold integer vertex indices")
        return array.astype(int)
    return array


def _inertial(value: Any, path: str, ctx: _Ctx, joint: int) -> Inertial:
    value = _mapping(value, path, ctx, _INERTIAL_FIELDS)
    mass = _positive(value["mass"], f"{path}.mass", ctx)
    com = _vector(value["com"], f"{path}.com", ctx, maximum=MAX_LENGTH)
    ip = f"{path}.inertia"
    given = _mapping(value["inertia"], ip, ctx, _INERTIA_FIELDS)
    e = {k: _number(given.get(k, 0.0), f"{ip}.{k}", ctx) for k in _INERTIA_FIELDS}
    inertia = np.array(
        [
            [e["ixx"], e["ixy"], e["ixz"]],
            [e["ixy"], e["iyy"], e["iyz"]],
            [e["ixz"], e["iyz"], e["izz"]],
        ]
    )
    if np.linalg.eigvalsh(inertia).min() < -1e-12 * max(1.0, np.abs(inertia).max()):
        raise ctx.error(ip, "must be positive semi-definite (a physical inertia tensor)")
    return Inertial(joint, mass, com, inertia)


def _joint(value: Any, path: str, ctx: _Ctx) -> Joint:
    value = _mapping(value, path, ctx, _JOINT_FIELDS)
    name = _string(value["name"], f"{path}.name", ctx)
    kind = _choice(value["type"], f"{path}.type", ctx, JOINT_TYPES)
    origin = _origin(value.get("origin"), f"{path}.origin", ctx)
    if kind == "fixed":
        for key in ("limits",):
            if key in value:
                raise ctx.error(f"{path}.{key}", "a fixed joint has no limits; remove the field")
        axis = np.array([1.0, 0.0, 0.0])
        if "axis" in value:
            axis = _unit_axis(value["axis"], f"{path}.axis", ctx)
        return Joint(name, kind, origin, axis)
    actuator: dict[str, Any] = {}
    if "effort" in value:
        actuator["effort"] = _positive(value["effort"], f"{path}.effort", ctx)
    if "kp" in value:
        actuator["kp"] = _positive(value["kp"], f"{path}.kp", ctx)
    for key in ("axis", "limits"):
        if key not in value:
            raise ctx.error(f"{path}.{key}", f"missing (required for a {kind} joint)")
    axis = _unit_axis(value["axis"], f"{path}.axis", ctx)
    lp = f"{path}.limits"
    limits = _mapping(value["limits"], lp, ctx, _LIMIT_FIELDS)
    lower = _number(limits["lower"], f"{lp}.lower", ctx, maximum=MAX_JOINT)
    upper = _number(limits["upper"], f"{lp}.upper", ctx, maximum=MAX_JOINT)
    if lower > upper:
        raise ctx.error(lp, f"lower ({lower:g}) must be <= upper ({upper:g})")
    if "mimic" in value:
        actuator["mimic"] = _mimic(value["mimic"], f"{path}.mimic", ctx)
    return Joint(name, kind, origin, axis, lower, upper, **actuator)


def _mimic(value: Any, path: str, ctx: _Ctx) -> Mimic:
    value = _mapping(value, path, ctx, _MIMIC_FIELDS)
    multiplier = _number(value.get("multiplier", 1.0), f"{path}.multiplier", ctx,
                         maximum=MAX_HAND_VALUE)  # fmt: skip
    offset = _number(value.get("offset", 0.0), f"{path}.offset", ctx, maximum=MAX_JOINT)
    return Mimic(_string(value["joint"], f"{path}.joint", ctx), multiplier, offset)


def _unit_axis(value: Any, path: str, ctx: _Ctx) -> np.ndarray:
    axis = _vector(value, path, ctx)
    norm = float(np.linalg.norm(axis))
    if norm < 1e-12:
        raise ctx.error(path, "must be a non-zero vector (the joint's axis)")
    return axis / norm


def _tip(value: Any, path: str, ctx: _Ctx) -> tuple[np.ndarray, Fingertip]:
    value = _mapping(value, path, ctx, _TIP_FIELDS)
    origin = _origin(value.get("origin"), f"{path}.origin", ctx)
    shape = _choice(value["shape"], f"{path}.shape", ctx, TIP_SHAPES)
    patch = _length(value["patch_radius"], f"{path}.patch_radius", ctx, minimum=0.0)
    if shape == "sphere":
        if "radius" not in value:
            raise ctx.error(f"{path}.radius", "missing (required for a sphere fingertip)")
        radius = _length(value["radius"], f"{path}.radius", ctx, minimum=0.0)
    else:
        radius = _number(value.get("radius", 0.0), f"{path}.radius", ctx)
        if radius != 0.0:
            raise ctx.error(f"{path}.radius", f"a pad is flat: radius must be 0, got {radius:g}")
    direction = None
    if "pad_direction" in value:
        x, y, z = (float(v) for v in _unit_axis(value["pad_direction"],
                                                f"{path}.pad_direction", ctx))  # fmt: skip
        direction = (x, y, z)
    cone = math.pi
    if "pad_cone" in value:
        cone = _number(value["pad_cone"], f"{path}.pad_cone", ctx)
        if not 0 < cone <= math.pi:
            raise ctx.error(f"{path}.pad_cone", f"must be an angle in (0, pi] rad, got {cone:g}")
    return origin, Fingertip(shape, radius, patch, direction, cone)


def _finger(value: Any, path: str, ctx: _Ctx) -> Finger:
    value = _mapping(value, path, ctx, _FINGER_FIELDS)
    name = _string(value["name"], f"{path}.name", ctx)
    joints: list[Joint] = []
    parts: tuple[list[Capsule], list[Inertial], list[Shape]] = ([], [], [])
    items = _list(value["joints"], f"{path}.joints", ctx, nonempty=True)
    branch_items = _list(value.get("branches", []), f"{path}.branches", ctx)
    paths = [f"{path}.joints[{j}]" for j in range(len(items))]
    paths += [f"{path}.branches[{b}]" for b in range(len(branch_items))]
    for j, (item, jp) in enumerate(zip([*items, *branch_items], paths, strict=True)):
        if j < len(items):
            joints.append(_joint(item, jp, ctx))
        else:
            joints.append(_branch_joint(item, jp, ctx, [x.name for x in joints]))
        _link(item, jp, ctx, j, parts)
    tip, fingertip = _tip(value["tip"], f"{path}.tip", ctx)
    try:
        return Finger(name, tuple(joints[: len(items)]), tip, fingertip, tuple(parts[0]),
                      tuple(parts[1]), tuple(parts[2]), tuple(joints[len(items) :]))  # fmt: skip
    except CouplingError as exc:  # a coupling to a joint of its own that is not actuated
        raise ctx.error(f"{paths[exc.joint]}.mimic.joint", str(exc)) from None


def _link(item: dict, path: str, ctx: _Ctx, j: int, parts: tuple) -> None:
    """Append the collision pieces and inertial of joint ``j``'s ``link`` to ``parts``."""
    link = _mapping(item.get("link", {}), f"{path}.link", ctx, _LINK_FIELDS)
    if "capsules" in link:
        parts[0].extend(_capsules(link["capsules"], f"{path}.link.capsules", ctx, j))
    if "inertial" in link:
        parts[1].append(_inertial(link["inertial"], f"{path}.link.inertial", ctx, j))
    if "shapes" in link:
        parts[2].extend(_shapes(link["shapes"], f"{path}.link.shapes", ctx, j))


def _branch_joint(value: Any, path: str, ctx: _Ctx, before: list[str]) -> Joint:
    """A branch joint: a joint with a ``parent``, "palm" or a joint named in ``before``."""
    value = _mapping(value, path, ctx, {**_JOINT_FIELDS, "parent": True})
    parent = _string(value["parent"], f"{path}.parent", ctx)
    if parent != PALM and parent not in before:
        raise ctx.error(
            f"{path}.parent",
            f"unknown {parent!r}; allowed: {PALM!r} or a joint of this finger listed before it "
            f"({', '.join(before)})",
        )
    joint = _joint({k: v for k, v in value.items() if k != "parent"}, path, ctx)
    return replace(joint, parent=-1 if parent == PALM else before.index(parent))


def _check_unique_names(fingers: tuple[Finger, ...], ctx: _Ctx) -> None:
    seen_fingers: dict[str, int] = {}
    seen_joints: dict[str, str] = {}
    for i, finger in enumerate(fingers):
        if finger.name in seen_fingers:
            raise ctx.error(
                f"fingers[{i}].name",
                f"duplicate finger name {finger.name!r} "
                f"(also fingers[{seen_fingers[finger.name]}])",
            )
        seen_fingers[finger.name] = i
        paths = [f"fingers[{i}].joints[{j}]" for j in range(len(finger.joints))]
        paths += [f"fingers[{i}].branches[{b}]" for b in range(len(finger.branches))]
        for path, joint in zip(paths, finger.all_joints, strict=True):
            if joint.name in seen_joints or joint.name == PALM:
                also = f"also {seen_joints[joint.name]}" if joint.name != PALM else "the palm's"
                raise ctx.error(f"{path}.name", f"duplicate joint name {joint.name!r} ({also})")
            seen_joints[joint.name] = path


def _check_planar(fingers: tuple[Finger, ...], model: str, ctx: _Ctx) -> None:
    """A planar hand moves in the palm's x-y plane: every origin is a rotation about z with no
    z offset, revolute axes are along +-z, prismatic axes lie in the plane."""
    if model == ContactModel.SOFT.value:
        raise ctx.error("contact_model", "'soft' has no planar form; use 'frictionless' or 'pcwf'")
    for i, finger in enumerate(fingers):
        frames = [(f"fingers[{i}].joints[{j}]", jt) for j, jt in enumerate(finger.joints)]
        for path, joint in frames:
            _check_planar_origin(joint.origin, f"{path}.origin", ctx)
            along_z = abs(abs(joint.axis[2]) - 1.0) < PLANAR_TOL
            if joint.type == "revolute" and not along_z:
                raise ctx.error(f"{path}.axis", "a planar hand's revolute axes must be +-z")
            if joint.type == "prismatic" and abs(joint.axis[2]) > PLANAR_TOL:
                raise ctx.error(f"{path}.axis", "a planar hand's prismatic axes must lie in x-y")
        _check_planar_origin(finger.tip, f"fingers[{i}].tip.origin", ctx)


def _check_planar_origin(X: np.ndarray, path: str, ctx: _Ctx) -> None:
    if abs(X[2, 2] - 1.0) > PLANAR_TOL or abs(X[2, 3]) > PLANAR_TOL:
        raise ctx.error(path, "a planar hand's origins must be rotations about z with z = 0")
