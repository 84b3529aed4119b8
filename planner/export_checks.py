"""The checks of an export's inputs (:mod:`planner.export`): the plan document and the grasp
``top`` it names (:func:`planned_grasp`, which :func:`planner.evaluate.plan_evaluation_input`
uses too), the grasp's pose, joints, ``taking`` and the postures of :data:`POSTURES`, the
object frame of the plan, its coupled and idle joints, and the frame names, distances and
directions an export takes as arguments. Each returns the value checked (numpy arrays, lists
of names) or raises an InputError (:mod:`planner.errors`) that says what to do.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.tolerances import RIGID_TOL

__all__ = ["POSTURES", "planned_grasp"]


POSTURES = ("grasp", "squeeze", "pregrasp")
"""Hand postures an export can give: ``grasp`` the plan's q (the fingertips on the contacts),
``squeeze`` the squeeze targets ``taking["q_squeeze"]`` (q + K_p^-1 J_h^T x_0: the servo
targets of a position-controlled hand that press with the planned internal force),
``pregrasp`` the pre-grasp posture ``taking["q_pregrasp"]`` (fingertips backed off the
contacts along the normals)."""


def planned_grasp(plan: Any, top: int, purpose: str = "export") -> Mapping[str, Any]:
    """``plan["top"][top]``, after checking that ``plan`` is a plan document that found one
    (``purpose``, what the grasp is for, ends the message when there is none)."""
    if (
        not isinstance(plan, Mapping)
        or "found" not in plan
        or not isinstance(plan.get("top"), list)
    ):
        raise InputError(
            "plan: expected a plan document (grasp-planner plan --out, GET /v1/plans/{id}) "
            "with 'found' and 'top'"
        )
    if not plan["found"] or not plan["top"]:
        raise InputError(
            f"plan: no grasp was found ({plan.get('reason') or 'no reason given'}); there is "
            f"nothing to {purpose}"
        )
    n = len(plan["top"])
    if isinstance(top, bool) or not isinstance(top, int) or not 0 <= top < n:
        raise InputError(
            f"top: must be an integer in [0, {n - 1}] (the plan's grasps), got {top!r}"
        )
    grasp = plan["top"][top]
    if not isinstance(grasp, Mapping) or not {"joints", "q", "X_PO", "pm"} <= set(grasp):
        raise InputError(f"plan: top[{top}] is not a grasp (no joints, q, X_PO and pm)")
    return grasp


def _pose(value: Any, name: str) -> np.ndarray:
    """A 4x4 rigid transform, checked."""
    try:
        X = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a 4x4 matrix of numbers") from None
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise InputError(f"{name}: expected a finite 4x4 matrix, got shape {X.shape}")
    R = X[:3, :3]
    if (
        np.max(np.abs(R.T @ R - np.eye(3))) > RIGID_TOL
        or np.linalg.det(R) <= 0
        or np.max(np.abs(X[3] - [0.0, 0.0, 0.0, 1.0])) > 0
    ):
        raise InputError(f"{name}: not a rigid transform [[R, p], [0, 0, 0, 1]] with R a rotation")
    return X


def _inverse(X: np.ndarray) -> np.ndarray:
    """The inverse of a rigid transform, [[R^T, -R^T p], [0, 1]]."""
    out = np.eye(4)
    out[:3, :3] = X[:3, :3].T
    out[:3, 3] = -X[:3, :3].T @ X[:3, 3]
    return out


def _joints(grasp: Mapping, top: int) -> tuple[list[str], np.ndarray]:
    """The hand's joint names (the keys of ``joints``, in order) and q in that order."""
    joints = grasp["joints"]
    try:
        q = np.asarray(grasp["q"], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"plan: top[{top}].q: expected a list of numbers") from None
    if not isinstance(joints, Mapping) or q.shape != (len(joints),) or not np.all(np.isfinite(q)):
        raise InputError(f"plan: top[{top}]: 'q' must give a finite value to each of 'joints'")
    return [str(name) for name in joints], q


def _taking(grasp: Mapping, top: int, what: str) -> dict[str, Any]:
    """The grasp's ``taking`` with its pre-grasp and approach, or an InputError saying why not."""
    taking = grasp.get("taking")
    if not isinstance(taking, Mapping) or not {"q_pregrasp", "approach", "q_squeeze"} <= set(
        taking
    ):
        raise InputError(
            f"top[{top}]: the grasp has no taking (pre-grasp posture, squeeze targets, "
            f"approach), which {what} needs; only plans with a mesh and a spatial hand have one: "
            "plan it again (grasp-planner plan --mesh ... --out plan.json)"
        )
    return dict(taking)


def _posture(grasp: Mapping, top: int, posture: str, what: str) -> tuple[np.ndarray, list]:
    """Positions and efforts (N m or N; empty when unknown) of one of :data:`POSTURES`."""
    if posture not in POSTURES:
        raise InputError(f"posture: unknown {posture!r}; allowed: {', '.join(POSTURES)}")
    names, q = _joints(grasp, top)
    given = grasp.get("taking")
    taking: Mapping[str, Any] = given if isinstance(given, Mapping) else {}
    if posture == "grasp":
        positions = q
    else:
        taking = _taking(grasp, top, what)
        key = "q_squeeze" if posture == "squeeze" else "q_pregrasp"
        positions = np.asarray(taking[key], dtype=float)
        if positions.shape != q.shape or not np.all(np.isfinite(positions)):
            raise InputError(f"top[{top}]: taking.{key} does not give every joint a value")
    given = taking.get("forces")
    forces: Mapping[str, Any] = given if isinstance(given, Mapping) else {}
    squeeze = forces.get("squeeze_torques") if forces.get("feasible") else None
    if posture == "squeeze" and (squeeze is None or not taking.get("squeeze_within_limits")):
        why = taking.get("not_holdable_because") or "no squeeze within the joint limits"
        raise InputError(
            f"top[{top}]: the grasp has no squeeze to command ({why}); export the contact "
            "posture with posture 'grasp', or choose a holdable grasp (taking.holdable)"
        )
    effort: list = []
    if posture != "pregrasp" and isinstance(squeeze, list) and len(squeeze) == len(names):
        if all(isinstance(t, int | float) and math.isfinite(t) for t in squeeze):
            effort = [float(t) for t in squeeze]
    return positions, effort


def _frame_id(frame_id: Any) -> str:
    if not isinstance(frame_id, str) or not frame_id.strip():
        raise InputError(f"frame_id: expected a non-empty name, got {frame_id!r}")
    return frame_id


def _object_frame(plan: Mapping) -> tuple[np.ndarray, str]:
    """``X_MO`` and "M", or the identity and "O" for a plan without a mesh."""
    if plan.get("X_MO") is None:
        return np.eye(4), "O"
    return _pose(plan["X_MO"], "X_MO"), "M"


def _idle(plan: Mapping, *, coupled: bool) -> tuple[list[str], list[float]]:
    """The idle fingers' joints of a plan with some fingers (``plan["idle_joints"]``, then
    with ``coupled`` ``plan["idle_coupled"]``; none when absent) and their values."""
    names, values = [], []
    for key in ("idle_joints", "idle_coupled") if coupled else ("idle_joints",):
        table = plan.get(key) or {}
        if not isinstance(table, Mapping) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in table.values()
        ):
            raise InputError(f"plan: {key}: expected a mapping {{joint: value}}")
        names += [str(k) for k in table]
        values += [float(v) for v in table.values()]
    return names, values


def _coupled(plan: Mapping, names: list[str], q: np.ndarray) -> tuple[list[str], list[float]]:
    """The coupled joints of the plan's hand (``plan["couplings"]``, none when absent) and
    their values ``multiplier * q[leader] + offset`` at ``q`` (in the order of ``names``)."""
    table = plan.get("couplings") or {}
    if not isinstance(table, Mapping):
        raise InputError("plan: couplings: expected a mapping {joint: {joint, multiplier, offset}}")
    values = []
    for joint, coupling in table.items():
        try:
            leader = names.index(coupling["joint"])
            a, b = float(coupling["multiplier"]), float(coupling["offset"])
        except (TypeError, KeyError, ValueError):
            raise InputError(
                f"plan: couplings.{joint}: expected {{joint: one of {', '.join(names)}, "
                "multiplier, offset}"
            ) from None
        values.append(a * float(q[leader]) + b)
    return [str(joint) for joint in table], values


def _unit(value: Any, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    n = np.linalg.norm(v) if v.shape == (3,) and np.all(np.isfinite(v)) else 0.0
    if n < 1e-9:
        raise InputError(f"{name}: expected a non-zero 3-vector, got {value!r}")
    return v / n


def _distance(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
        raise InputError(f"{name}: expected a distance >= 0 (m), got {value!r}")
    if not math.isfinite(value):
        raise InputError(f"{name}: expected a finite distance (m), got {value!r}")
    return float(value)
