r"""Hand descriptions: a strict YAML/JSON schema for :class:`planner.hands.model.Hand`.

A description is a mapping; every field is checked, and an unknown field, a missing required
field or a wrong value raises :class:`HandError` naming the file and the field's dotted path
(``fingers[1].joints[0].axis``), saying what is allowed. The format (``?`` marks optional
fields, with their defaults)::

    name: three-finger                 # str
    description?: ""                   # str
    planar?: false                     # bool: revolute axes along the palm's z, in-plane origins
    contact_model?: pcwf               # frictionless | pcwf | soft (not soft when planar)
    mu?: 0.5                           # Coulomb coefficient, >= 0
    mu_torsion?: 0.0                   # torsional coefficient (m), >= 0
    default_measure?: null             # task | minmax | volume | epsilon: plans' default PM
    imported_from?: null               # str: the file an imported hand came from
    extra?: {}                         # free-form mapping, kept as is
    subset?:                           # the hand restricted to some of its fingers
      fingers: [index, thumb, ...]     # the active fingers' names (non-empty, distinct)
      idle_joints: {joint: value, ...} # every actuated joint of the other fingers, held still
    palm?:
      capsules?: [capsule, ...]        # in the palm frame
      shapes?: [shape, ...]
    fingers:                           # non-empty list
      - name: index                    # str, unique
        joints:                        # the serial chain palm -> tip (2.2-5), non-empty
          - name: index_0              # str, unique over the hand
            type: revolute             # revolute | prismatic | fixed
            axis: [0, 0, 1]            # moving joints: non-zero; normalised on load
            origin?: {xyz?: [0, 0, 0], rpy?: [0, 0, 0]}   # or a 4x4 nested list
            limits: {lower: -1.0, upper: 1.0}              # moving joints: lower <= upper
            link?:                     # the link this joint moves
              capsules?: [capsule, ...]                    # in this joint's moving frame
              shapes?: [shape, ...]
              inertial?: {mass: 1.0, com: [0, 0, 0],
                          inertia: {ixx: .., iyy: .., izz: .., ixy?: 0, ixz?: 0, iyz?: 0}}
        branches?:                     # links off the chain (a four-bar's second crank)
          - {name: .., type: .., parent: palm | <joint of this finger listed before>, ...}
                                       # a joint as above, fixed or with a mimic, placed in
                                       # its parent's moving frame (Finger.branches)
        tip:
          origin?: {xyz: [...], rpy: [...]}   # fingertip frame in the last joint's frame
          shape: sphere                # sphere | pad
          radius: 0.009                # sphere: >= 0 (0: a point finger); pad: 0 or omitted
          patch_radius: 0.004          # contact patch radius a of Appendix A, >= 0

    capsule: {a: [x, y, z], b: [x, y, z], radius: r}   # r > 0
    shape: {kind: box | cylinder | ellipsoid | mesh, origin?: {xyz, rpy},
            size: [..],             # box half-extents; cylinder [radius, half-length, 0];
                                    # ellipsoid semi-axes (MuJoCo's sizes); not for a mesh
            vertices: [[x, y, z], ..], faces: [[i, j, k], ..],   # mesh only (its convex hull
                                    # is what collides)
            name?: ""}

Joints may give ``effort`` (the actuator's largest torque or force, > 0), ``kp`` (its
position gain, > 0) and ``mimic: {joint: name, multiplier?: 1, offset?: 0}`` (a coupled joint:
it moves by ``multiplier * q[name] + offset`` of an actuated joint of the same or of another
finger and has no joint variable, :class:`planner.hands.model.Mimic`); fingertips
``pad_direction`` (the usable side, a direction in the fingertip frame) and ``pad_cone`` (its
half-angle in (0, pi] rad; default pi).

Origins follow URDF: ``rpy`` are fixed-axis roll, pitch, yaw, ``R = Rz(yaw) Ry(pitch)
Rx(roll)``, and ``xyz`` the translation, the pose of the joint frame in the previous frame.

With ``subset``, the rest of the description is the full hand and the hand built is
:func:`planner.hands.subset.subset_hand` of it, ``fingers`` active and the idle fingers at
``idle_joints`` (radians or metres, within the limits): what :func:`hand_to_dict` writes for
a subset hand, so that its idle fingers, their posture and the full hand survive.

A description written by the URDF/MJCF importer may carry, instead of ``fingers`` (and
``palm``), a ``source`` block::

    source: {format: urdf, file: hand.urdf, palm: palm_link, tips: [a_tip, b_tip],
             tip_radius?: 0.01, patch_radius?: .., tip_offset?: [..], pad_direction?: [..],
             pad_cone?: .., root?: ..}

``file`` (and ``root``) are relative to the description's folder; the hand is then built by
``planner.hands.urdf.hand_from_urdf(file, palm=, tips=, ...)`` (or
``planner.hands.mjcf.hand_from_mjcf``) with the optional keys passed only when given, and the
description's own ``name``, ``description``, ``contact_model``, ``mu``, ``mu_torsion`` and
``default_measure`` (when given) override the imported ones; its ``extra`` is merged over the
imported one.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from dataclasses import replace
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from planner.contacts import ContactModel
from planner.errors import HandError, InputError, PlannerError
from planner.hands.catalogue import (
    BUILTIN_HANDS,
    VENDOR_CATALOGUE,
    VendorHand,
    closest_name,
    vendor_hand,
)
from planner.hands.model import (
    SHAPE_KINDS,
    Capsule,
    CouplingError,
    Finger,
    Fingertip,
    Hand,
    Inertial,
    Joint,
    Mimic,
    Shape,
)
from planner.hands.vendor import complete_wheels, vendor_dir
from planner.limits import MAX_FRICTION, MAX_JOINT, MAX_LENGTH, MAX_TORSION
from planner.quality import MEASURES
from planner.schema import closest_field, missing_fields, unknown_fields
from planner.tolerances import PLANAR_TOL, RIGID_TOL
from planner.transforms import rotation_about, se3

__all__ = [
    "BUILTIN_HANDS",
    "HandError",
    "builtin_hands",
    "hand_entries",
    "hand_from_dict",
    "hand_summary",
    "hand_to_dict",
    "load_hand",
    "origin_from_xyz_rpy",
    "xyz_rpy_from_origin",
]

JOINT_TYPES = ("revolute", "prismatic", "fixed")
TIP_SHAPES = ("sphere", "pad")
SOURCE_FORMATS = ("urdf", "mjcf")

_TOP_FIELDS = {
    "name": True,
    "description": False,
    "planar": False,
    "contact_model": False,
    "mu": False,
    "mu_torsion": False,
    "default_measure": False,
    "imported_from": False,
    "extra": False,
    "palm": False,
    "fingers": True,
    "subset": False,
}
_SOURCE_TOP_FIELDS = {
    "name": False,
    "description": False,
    "contact_model": False,
    "mu": False,
    "mu_torsion": False,
    "default_measure": False,
    "extra": False,
    "source": True,
    "subset": False,
}
_SOURCE_FIELDS = {
    "format": True,
    "file": True,
    "palm": True,
    "tips": True,
    "tip_radius": False,
    "patch_radius": False,
    "tip_offset": False,
    "pad_direction": False,
    "pad_cone": False,
    "root": False,
}
_PALM_FIELDS = {"capsules": False, "shapes": False}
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
_ORIGIN_FIELDS = {"xyz": False, "rpy": False}
_SUBSET_FIELDS = {"fingers": True, "idle_joints": True}


# --------------------------------------------------------------------------------------------
# small checked readers: each takes the value, its dotted path and the source label
# --------------------------------------------------------------------------------------------


class _Ctx:
    """Where a value came from: the source label, for error messages."""

    def __init__(self, source: str):
        self.source = source

    def error(self, path: str, message: str) -> HandError:
        where = f"{self.source}: {path}" if path else self.source
        return HandError(f"{where}: {message}")


def _mapping(value: Any, path: str, ctx: _Ctx, fields: dict[str, bool]) -> dict:
    """Check ``value`` is a mapping with only ``fields`` and all the required ones."""
    if not isinstance(value, dict):
        raise ctx.error(path, f"must be a mapping, got {_kind(value)}")
    unknown = unknown_fields(value, fields)
    if unknown:
        hint = closest_field(unknown[0], fields)
        did_you_mean = f" (did you mean {hint!r}?)" if hint else ""
        raise ctx.error(
            _join(path, str(unknown[0])),
            f"unknown field{did_you_mean}; allowed fields: {', '.join(fields)}",
        )
    missing = missing_fields(value, [key for key, required in fields.items() if required])
    if missing:
        raise ctx.error(_join(path, missing[0]), "missing (required field)")
    return value


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(value), type(value).__name__
    )


def _string(value: Any, path: str, ctx: _Ctx) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ctx.error(path, f"must be a non-empty string, got {_kind(value)}")
    return value


MAX_HAND_VALUE = 1e9
"""Any other number of a hand description (masses, inertias, efforts, gains) at most, in
magnitude."""


def _number(
    value: Any,
    path: str,
    ctx: _Ctx,
    *,
    minimum: float | None = None,
    maximum: float = MAX_HAND_VALUE,
    unit: str = "",
) -> float:
    """A finite number, at most ``maximum`` in magnitude (:mod:`planner.limits`)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ctx.error(path, f"must be a number, got {_kind(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise ctx.error(path, f"must be finite, got {value}")
    if minimum is not None and value < minimum:
        raise ctx.error(path, f"must be >= {minimum:g}, got {value:g}")
    if abs(value) > maximum:
        raise ctx.error(path, f"must be at most {maximum:g}{unit} in magnitude, got {value:g}")
    return value


def _length(value: Any, path: str, ctx: _Ctx, *, minimum: float | None = None) -> float:
    """A length in metres, at most :data:`MAX_LENGTH`."""
    return _number(value, path, ctx, minimum=minimum, maximum=MAX_LENGTH, unit=" m")


def _positive(value: Any, path: str, ctx: _Ctx, *, maximum: float = MAX_HAND_VALUE) -> float:
    value = _number(value, path, ctx, maximum=maximum)
    if value <= 0:
        raise ctx.error(path, f"must be > 0, got {value:g}")
    return value


def _bool(value: Any, path: str, ctx: _Ctx) -> bool:
    if not isinstance(value, bool):
        raise ctx.error(path, f"must be true or false, got {_kind(value)}")
    return value


def _vector(
    value: Any, path: str, ctx: _Ctx, n: int = 3, *, maximum: float = MAX_HAND_VALUE
) -> np.ndarray:
    if not isinstance(value, list | tuple) or len(value) != n:
        got = f"{len(value)} values" if isinstance(value, list | tuple) else _kind(value)
        raise ctx.error(path, f"must be a list of {n} numbers, got {got}")
    unit = " m" if maximum == MAX_LENGTH else ""
    return np.array(
        [_number(v, f"{path}[{i}]", ctx, maximum=maximum, unit=unit) for i, v in enumerate(value)]
    )


def _list(value: Any, path: str, ctx: _Ctx, *, nonempty: bool = False) -> list:
    if not isinstance(value, list):
        raise ctx.error(path, f"must be a list, got {_kind(value)}")
    if nonempty and not value:
        raise ctx.error(path, "must not be empty")
    return value


def _choice(value: Any, path: str, ctx: _Ctx, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ctx.error(path, f"must be one of {', '.join(allowed)}; got {value!r}")
    return value


# --------------------------------------------------------------------------------------------
# origins
# --------------------------------------------------------------------------------------------


def origin_from_xyz_rpy(xyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """The URDF origin: ``R = Rz(yaw) Ry(pitch) Rx(roll)``, translation ``xyz``; (4, 4)."""
    roll, pitch, yaw = np.asarray(rpy, dtype=float)
    R = rotation_about([0, 0, 1], yaw) @ rotation_about([0, 1, 0], pitch)
    return se3(R @ rotation_about([1, 0, 0], roll), np.asarray(xyz, dtype=float))


def xyz_rpy_from_origin(X: np.ndarray) -> tuple[list[float], list[float]]:
    """The inverse of :func:`origin_from_xyz_rpy` (yaw taken as 0 at gimbal lock)."""
    R = np.asarray(X, dtype=float)[:3, :3]
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if math.hypot(R[2, 1], R[2, 2]) < 1e-12:  # gimbal lock: only roll -/+ yaw is defined
        roll, yaw = math.atan2(-R[1, 2], R[1, 1]), 0.0
    else:
        roll, yaw = math.atan2(R[2, 1], R[2, 2]), math.atan2(R[1, 0], R[0, 0])
    return [float(v) for v in X[:3, 3]], [roll, pitch, yaw]


def _origin(value: Any, path: str, ctx: _Ctx) -> np.ndarray:
    if value is None:
        return np.eye(4)
    if isinstance(value, list):
        return _matrix_origin(value, path, ctx)
    value = _mapping(value, path, ctx, _ORIGIN_FIELDS)
    xyz = np.zeros(3)
    if "xyz" in value:
        xyz = _vector(value["xyz"], f"{path}.xyz", ctx, maximum=MAX_LENGTH)
    rpy = np.zeros(3)
    if "rpy" in value:
        rpy = _vector(value["rpy"], f"{path}.rpy", ctx, maximum=MAX_JOINT)
    return origin_from_xyz_rpy(xyz, rpy)


def _matrix_origin(value: list, path: str, ctx: _Ctx) -> np.ndarray:
    if len(value) != 4:
        raise ctx.error(path, "a matrix origin must be 4 rows of 4 numbers")
    X = np.array([_vector(row, f"{path}[{i}]", ctx, 4) for i, row in enumerate(value)])
    for i in range(3):
        _length(X[i, 3], f"{path}[{i}][3]", ctx)
    if not np.allclose(X[3], [0, 0, 0, 1], atol=1e-12):
        raise ctx.error(path, f"the last row of a 4x4 origin must be [0, 0, 0, 1], got {X[3]}")
    R = X[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > RIGID_TOL or np.linalg.det(R) < 0:
        raise ctx.error(path, "the upper-left 3x3 block must be a rotation (orthonormal, det +1)")
    return X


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


# --------------------------------------------------------------------------------------------
# the public readers
# --------------------------------------------------------------------------------------------


def hand_from_dict(
    data: Any, source: str = "<dict>", *, base_dir: str | Path | None = None
) -> Hand:
    """Build a :class:`~planner.hands.model.Hand` from a parsed description.

    Parameters
    ----------
    data : mapping
        The description (see the module docstring for the schema).
    source : str
        The file (or other label) it came from; every error message starts with it.
    base_dir : path, optional
        Folder against which a ``source.file`` of an importer description is resolved
        (default: the current directory).

    Raises
    ------
    HandError
        Naming ``source`` and the dotted path of the offending field.
    """
    ctx = _Ctx(source)
    if not isinstance(data, dict):
        raise ctx.error(
            "", f"a hand description must be a mapping (name:, fingers:), got {_kind(data)}"
        )
    if "subset" in data:
        full = hand_from_dict(
            {k: v for k, v in data.items() if k != "subset"}, source, base_dir=base_dir
        )
        return _subset(full, data["subset"], ctx)
    if "source" in data:
        return _imported_hand(data, ctx, Path(base_dir) if base_dir is not None else Path("."))
    data = _mapping(data, "", ctx, _TOP_FIELDS)
    common = {**_DEFAULTS, **_common_fields(data, ctx)}
    planar = _bool(data.get("planar", False), "planar", ctx)
    fingers = tuple(
        _finger(item, f"fingers[{i}]", ctx)
        for i, item in enumerate(_list(data["fingers"], "fingers", ctx, nonempty=True))
    )
    _check_unique_names(fingers, ctx)
    if planar:
        _check_planar(fingers, common["contact_model"], ctx)
    palm = _mapping(data.get("palm", {}), "palm", ctx, _PALM_FIELDS)
    palm_capsules = _capsules(palm.get("capsules", []), "palm.capsules", ctx, -1)
    palm_shapes = _shapes(palm.get("shapes", []), "palm.shapes", ctx, -1)
    imported = data.get("imported_from")
    if imported is not None:
        imported = _string(imported, "imported_from", ctx)
    try:
        return Hand(
            fingers=fingers,
            planar=planar,
            palm_capsules=palm_capsules,
            palm_shapes=palm_shapes,
            source=imported,
            **common,
        )
    except CouplingError as exc:  # a coupling to a joint that is not an actuated one
        assert exc.finger is not None  # the hand's check names the finger
        chain = len(fingers[exc.finger].joints)
        where = f"joints[{exc.joint}]" if exc.joint < chain else f"branches[{exc.joint - chain}]"
        raise ctx.error(f"fingers[{exc.finger}].{where}.mimic.joint", str(exc)) from None


_DEFAULTS = {"description": "", "contact_model": "pcwf", "mu": 0.5, "mu_torsion": 0.0}


def _subset(full: Hand, value: Any, ctx: _Ctx) -> Hand:
    """``full`` restricted as the ``subset`` field says (module docstring)."""
    from planner.hands.subset import subset_hand  # it imports the hand model, not this module

    value = _mapping(value, "subset", ctx, _SUBSET_FIELDS)
    fingers = [
        _string(name, f"subset.fingers[{i}]", ctx)
        for i, name in enumerate(_list(value["fingers"], "subset.fingers", ctx, nonempty=True))
    ]
    idle = value["idle_joints"]
    if not isinstance(idle, dict):
        raise ctx.error("subset.idle_joints", f"must be a mapping, got {_kind(idle)}")
    idle = {
        str(name): _number(v, f"subset.idle_joints.{name}", ctx, maximum=MAX_JOINT)
        for name, v in idle.items()
    }
    try:
        return subset_hand(full, fingers, idle=idle)
    except InputError as exc:
        raise ctx.error("subset", str(exc)) from None


def _common_fields(data: dict, ctx: _Ctx) -> dict:
    """The fields of ``data`` among name, description, contact model, friction and extra."""
    out: dict[str, Any] = {}
    if "name" in data:
        out["name"] = _string(data["name"], "name", ctx)
    if "description" in data:
        if not isinstance(data["description"], str):
            raise ctx.error("description", f"must be a string, got {_kind(data['description'])}")
        out["description"] = data["description"]
    if "contact_model" in data:
        models = tuple(m.value for m in ContactModel)
        out["contact_model"] = _choice(data["contact_model"], "contact_model", ctx, models)
    for key, maximum, unit in (("mu", MAX_FRICTION, ""), ("mu_torsion", MAX_TORSION, " m")):
        if key in data:
            out[key] = _number(data[key], key, ctx, minimum=0.0, maximum=maximum, unit=unit)
    if "default_measure" in data:
        out["default_measure"] = _choice(data["default_measure"], "default_measure", ctx,
                                         MEASURES)  # fmt: skip
    if "extra" in data:
        if not isinstance(data["extra"], dict):
            raise ctx.error("extra", f"must be a mapping, got {_kind(data['extra'])}")
        out["extra"] = dict(data["extra"])
    return out


def _imported_hand(data: dict, ctx: _Ctx, base_dir: Path) -> Hand:
    """A description with a ``source`` block: call the URDF/MJCF importer, then override."""
    data = _mapping(data, "", ctx, _SOURCE_TOP_FIELDS)
    src = _mapping(data["source"], "source", ctx, _SOURCE_FIELDS)
    fmt = _choice(src["format"], "source.format", ctx, SOURCE_FORMATS)
    path = Path(_string(src["file"], "source.file", ctx))
    path = path if path.is_absolute() else base_dir / path
    if not path.is_file():
        raise ctx.error("source.file", f"no such file: {path}")
    palm = _string(src["palm"], "source.palm", ctx)
    tips = [
        _string(t, f"source.tips[{i}]", ctx)
        for i, t in enumerate(_list(src["tips"], "source.tips", ctx, nonempty=True))
    ]
    kwargs: dict[str, Any] = {"palm": palm, "tips": tips}
    if "tip_radius" in src:
        kwargs["tip_radius"] = _tip_radius(src["tip_radius"], len(tips), ctx)
    if "patch_radius" in src:
        kwargs["patch_radius"] = _length(
            src["patch_radius"], "source.patch_radius", ctx, minimum=0.0
        )
    for key in ("tip_offset", "pad_direction", "pad_cone"):
        if key in src:
            kwargs[key] = src[key]  # checked by the importer
    if "root" in src:
        root = Path(_string(src["root"], "source.root", ctx))
        kwargs["root"] = str(root if root.is_absolute() else base_dir / root)
    if fmt == "urdf":
        from planner.hands.urdf import hand_from_urdf as importer
    else:
        from planner.hands.mjcf import hand_from_mjcf as importer
    try:
        hand = importer(str(path), **kwargs)
    except HandError:
        raise
    except (PlannerError, OSError) as exc:  # the importer's own; anything else is a bug
        raise ctx.error("source", f"importing {path} ({fmt}) failed: {exc}") from exc
    overrides = _common_fields(data, ctx)
    if "extra" in overrides:
        overrides["extra"] = {**hand.extra, **overrides["extra"]}
    return replace(hand, **overrides)


def _tip_radius(value: Any, n: int, ctx: _Ctx) -> float | list[float]:
    if isinstance(value, list):
        if len(value) != n:
            raise ctx.error("source.tip_radius", f"a list must have one radius per tip ({n})")
        return [
            _length(v, f"source.tip_radius[{i}]", ctx, minimum=0.0) for i, v in enumerate(value)
        ]
    return _length(value, "source.tip_radius", ctx, minimum=0.0)


def _parse_text(text: str, label: str, suffix: str) -> Any:
    if suffix == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise HandError(
                f"{label}: not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}"
            ) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise HandError(f"{label}: not valid YAML: {problem}{where}") from None


def builtin_hands() -> list[str]:
    """Names of the built-in hands, for :func:`load_hand`."""
    return list(BUILTIN_HANDS)


@cache
def _builtin_hand(name: str) -> Hand:
    """A built-in hand, parsed once per process (a Hand is immutable)."""
    text = resources.files("planner.hands.builtin").joinpath(f"{name}.yaml").read_text()
    return hand_from_dict(_parse_text(text, name, ".yaml"), f"builtin:{name}")


def load_hand(ref: str | Path | Hand) -> Hand:
    """Load a hand: a built-in name (:func:`builtin_hands`), a vendor hand's name
    (:data:`planner.hands.catalogue.VENDOR_CATALOGUE`, once fetched) or a
    ``.yaml``/``.yml``/``.json`` description file. A :class:`Hand` is returned unchanged.

    Raises
    ------
    HandError
        Unknown name or missing file (with the known names and the closest one), a vendor hand
        not fetched (naming ``grasp-planner hands fetch NAME``), unreadable or invalid content.
    """
    if isinstance(ref, Hand):
        return ref
    if isinstance(ref, str) and ref in BUILTIN_HANDS:
        return _builtin_hand(ref)
    if isinstance(ref, str) and ref in VENDOR_CATALOGUE:
        return vendor_hand(ref)
    path = Path(ref)
    if path.suffix.lower() not in (".yaml", ".yml", ".json"):
        hint = closest_name(str(ref))
        did_you_mean = f" (did you mean {hint!r}?)" if hint else ""
        raise HandError(
            f"{ref}: not a built-in hand ({', '.join(BUILTIN_HANDS)}), a vendor hand "
            f"({', '.join(VENDOR_CATALOGUE)}){did_you_mean} nor a .yaml, .yml or "
            ".json description file"
        )
    if not path.is_file():
        raise HandError(f"{ref}: no such file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise HandError(f"{ref}: cannot be read: {exc}") from None
    data = _parse_text(text, str(path), path.suffix.lower())
    return hand_from_dict(data, str(path), base_dir=path.parent)


# --------------------------------------------------------------------------------------------
# the list
# --------------------------------------------------------------------------------------------


def hand_entries(cache_dir: str | os.PathLike | None = None) -> list[dict[str, Any]]:
    """Every named hand, built-in then vendor, as JSON-ready mappings (what
    ``grasp-planner hands list --json`` prints and ``GET /v1/hands`` builds on).

    Parameters
    ----------
    cache_dir : path-like, optional
        Where the vendor models are (:func:`planner.cache.cache_root`).

    Returns
    -------
    list of dict
        Each with ``name``, ``kind`` (``"builtin"`` or ``"vendor"``), ``format``
        (``"description"``, ``"mjcf"`` or ``"urdf"``), ``fingers``, ``dof``,
        ``description``, ``fetched`` (whether the model's wheel is in the cache; always True
        for a built-in hand), ``source`` and ``licence`` (None for a built-in hand).
    """
    fetched = complete_wheels(vendor_dir(cache_dir))
    return [*({**_builtin_entry(name)} for name in BUILTIN_HANDS),
            *(_vendor_entry(entry, entry.wheel_key in fetched)
              for entry in VENDOR_CATALOGUE.values())]  # fmt: skip


@cache
def _builtin_entry(name: str) -> dict[str, Any]:
    hand = load_hand(name)
    return {
        "name": name,
        "kind": "builtin",
        "format": "description",
        "fingers": len(hand.fingers),
        "dof": hand.dof,
        "description": hand.description,
        "fetched": True,
        "source": f"builtin:{name}",
        "licence": None,
    }


def _vendor_entry(entry: VendorHand, fetched: bool) -> dict[str, Any]:
    return {
        "name": entry.name,
        "kind": "vendor",
        "format": entry.format,
        "fingers": entry.fingers,
        "dof": entry.dof,
        "description": entry.description,
        "fetched": fetched,
        "source": entry.source,
        "licence": entry.licence,
    }


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------


def _origin_dict(X: np.ndarray) -> dict:
    xyz, rpy = xyz_rpy_from_origin(X)
    return {"xyz": xyz, "rpy": rpy}


def _capsule_dict(c: Capsule) -> dict:
    return {"a": c.a.tolist(), "b": c.b.tolist(), "radius": float(c.radius)}


def _shape_dict(shape: Shape) -> dict:
    out: dict[str, Any] = {"kind": shape.kind, "origin": _origin_dict(shape.pose)}
    if shape.kind == "mesh":
        out["vertices"] = np.asarray(shape.vertices, dtype=float).tolist()
        out["faces"] = np.asarray(shape.faces, dtype=int).tolist()
    else:
        out["size"] = np.asarray(shape.size, dtype=float).tolist()
    if shape.name:
        out["name"] = shape.name
    return out


def _inertial_dict(inertial: Inertial) -> dict:
    inertia = inertial.inertia
    names = {
        "ixx": (0, 0),
        "iyy": (1, 1),
        "izz": (2, 2),
        "ixy": (0, 1),
        "ixz": (0, 2),
        "iyz": (1, 2),
    }
    return {
        "mass": float(inertial.mass),
        "com": np.asarray(inertial.com, dtype=float).tolist(),
        "inertia": {k: float(inertia[ij]) for k, ij in names.items()},
    }


def _joint_dict(finger: Finger, j: int) -> dict:
    joint = finger.all_joints[j]
    out: dict[str, Any] = {"name": joint.name, "type": joint.type}
    if joint.parent is not None:
        out["parent"] = PALM if joint.parent < 0 else finger.all_joints[joint.parent].name
    out["axis"] = np.asarray(joint.axis, dtype=float).tolist()
    out["origin"] = _origin_dict(joint.origin)
    if joint.type != "fixed":
        out["limits"] = {"lower": float(joint.lower), "upper": float(joint.upper)}
        if math.isfinite(joint.effort):
            out["effort"] = float(joint.effort)
        if joint.kp is not None:
            out["kp"] = float(joint.kp)
        if joint.mimic is not None:
            out["mimic"] = _mimic_dict(joint.mimic)
    link: dict[str, Any] = {}
    capsules = [_capsule_dict(c) for c in finger.capsules if c.joint == j]
    if capsules:
        link["capsules"] = capsules
    shapes = [_shape_dict(sh) for sh in finger.shapes if sh.joint == j]
    if shapes:
        link["shapes"] = shapes
    inertials = [i for i in finger.inertials if i.joint == j]
    if inertials:
        link["inertial"] = _inertial_dict(inertials[0])
    if link:
        out["link"] = link
    return out


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def hand_to_dict(hand: Hand) -> dict:
    """The description of ``hand`` as a JSON/YAML-ready mapping; ``hand_from_dict`` of it
    rebuilds the same hand (origins pass through xyz/rpy, exact to rounding), except its
    visual meshes (``Hand.visuals``), left out on purpose: they only draw the hand, and
    their meshes would make a description (a stored upload, ``GET /v1/hands/{id}``) many
    times larger. A hand imported from its file (a vendor hand, a ``source`` description)
    has them; a hand rebuilt from a written description draws its collision geometry.

    A hand restricted to some fingers (:func:`planner.hands.subset.subset_hand`) is written
    as its full hand (``Hand.base``) with a ``subset`` field: the active fingers and the idle
    joints' values (``Hand.idle_joints``), from which the reader rebuilds it (its idle
    geometry, ``idle_coupled`` and ``base``)."""
    if hand.base is not None:
        full = hand_to_dict(hand.base)
        full["subset"] = {
            "fingers": [f.name for f in hand.fingers],
            "idle_joints": {name: float(value) for name, value in hand.idle_joints},
        }
        return full
    fingers = []
    for finger in hand.fingers:
        tip = {
            "origin": _origin_dict(finger.tip),
            "shape": finger.fingertip.shape,
            "radius": float(finger.fingertip.radius),
            "patch_radius": float(finger.fingertip.patch_radius),
        }
        if finger.fingertip.pad_direction is not None:
            tip["pad_direction"] = list(finger.fingertip.pad_direction)
            tip["pad_cone"] = float(finger.fingertip.pad_cone)
        joints = [_joint_dict(finger, j) for j in range(len(finger.all_joints))]
        entry = {"name": finger.name, "joints": joints[: len(finger.joints)], "tip": tip}
        if finger.branches:
            entry["branches"] = joints[len(finger.joints) :]
        fingers.append(entry)
    out: dict[str, Any] = {
        "name": hand.name,
        "description": hand.description,
        "planar": bool(hand.planar),
        "contact_model": str(getattr(hand.contact_model, "value", hand.contact_model)),
        "mu": float(hand.mu),
        "mu_torsion": float(hand.mu_torsion),
    }
    if hand.default_measure is not None:
        out["default_measure"] = hand.default_measure
    if hand.source is not None:
        out["imported_from"] = str(hand.source)
    if hand.extra:
        out["extra"] = _jsonable(hand.extra)
    palm: dict[str, Any] = {}
    if hand.palm_capsules:
        palm["capsules"] = [_capsule_dict(c) for c in hand.palm_capsules]
    if hand.palm_shapes:
        palm["shapes"] = [_shape_dict(sh) for sh in hand.palm_shapes]
    if palm:
        out["palm"] = palm
    out["fingers"] = fingers
    return out


def _mimic_dict(m: Mimic) -> dict:
    return {"joint": m.joint, "multiplier": float(m.multiplier), "offset": float(m.offset)}


def hand_summary(hand: Hand) -> dict:
    """A JSON-ready summary for ``grasp-planner hands show REF --json``: fingers, joints with
    types, axes, limits and couplings (``mimic``; a finger's ``dof`` counts its own actuated
    joints), fingertips, contact model, friction, and the joint order of theta
    (2.2-12)."""
    fingers = []
    for finger in hand.fingers:
        joints = [
            {
                "name": j.name,
                "type": j.type,
                "axis": np.asarray(j.axis, dtype=float).tolist(),
                **({"lower": float(j.lower), "upper": float(j.upper)} if j.type != "fixed" else {}),
                **({"mimic": _mimic_dict(j.mimic)} if j.mimic is not None else {}),
            }
            for j in finger.joints
        ]
        fingers.append(
            {
                "name": finger.name,
                "dof": len(finger.moving_joints),
                "joints": joints,
                "fingertip": {
                    "shape": finger.fingertip.shape,
                    "radius": float(finger.fingertip.radius),
                    "patch_radius": float(finger.fingertip.patch_radius),
                },
                "capsules": len(finger.capsules),
                "shapes": len(finger.shapes),
            }
        )
    return {
        "name": hand.name,
        "description": hand.description,
        "planar": bool(hand.planar),
        "dof": hand.dof,
        "joint_names": hand.joint_names,
        "contact_model": str(getattr(hand.contact_model, "value", hand.contact_model)),
        "mu": float(hand.mu),
        "mu_torsion": float(hand.mu_torsion),
        "source": hand.source,
        "palm_capsules": len(hand.palm_capsules),
        "palm_shapes": len(hand.palm_shapes),
        "link_geometry": hand.has_link_geometry,
        "fingers": fingers,
    }
