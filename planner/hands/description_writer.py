"""A hand as JSON-ready mappings: its description (:func:`hand_to_dict`, the schema of
:mod:`planner.hands.description`, which :func:`planner.hands.description.hand_from_dict`
reads back to the same hand) and the summary ``grasp-planner hands show REF --json`` prints
(:func:`hand_summary`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.hands.description_parts import PALM
from planner.hands.description_values import xyz_rpy_from_origin
from planner.hands.model import Capsule, Finger, Hand, Inertial, Mimic, Shape

__all__ = ["hand_summary", "hand_to_dict"]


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
