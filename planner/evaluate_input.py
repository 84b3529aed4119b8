"""The input of :func:`planner.evaluate.evaluate_grasp` read and checked, field by field (the
schema is :mod:`planner.evaluate`'s): the fields allowed and required at each level, the
contacts (points and contact frames, with the inward or outward normals), each contact's
friction coefficients, the task and its ellipsoids in the body frame (turned by
``task_frame_rotation``), a given ``J_h``, and a posture's hand, joint values and object pose.
Each returns the value checked (numpy arrays, a :class:`~planner.tasks.Task`, a
:class:`~planner.hands.model.Hand`) or raises an InputError naming the field; magnitudes are
bounded by :mod:`planner.limits`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from planner.contacts import contact_frames
from planner.errors import InputError
from planner.hands.description import HandError, hand_from_dict, load_hand
from planner.hands.kinematics import joint_values
from planner.hands.model import Hand
from planner.limits import (
    MAX_FRICTION,
    MAX_JACOBIAN,
    MAX_JOINT,
    MAX_LENGTH,
    MAX_MASS,
    MAX_TORSION,
    check_array,
    check_number,
)
from planner.schema import check_fields
from planner.tasks import Task, get_task, task_from_dict
from planner.tolerances import RIGID_TOL
from planner.transforms import planar_wrench_transform, wrench_transform

__all__: list[str] = []

FIELDS = {
    "planar",
    "contacts",
    "normals",
    "contact_model",
    "mu",
    "mu_torsion",
    "cone_edges",
    "center_of_mass",
    "torque_scale",
    "task",
    "gamma",
    "mass",
    "task_frame_rotation",
    "J_h",
    "posture",
    "measure",
}
CONTACT_FIELDS = {"point", "normal", "tangent", "mu", "mu_torsion"}
POSTURE_FIELDS = {"hand", "q", "X_PO"}


def _array(value: Any, field: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """A finite float array of the given shape (None: any length)."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{field}: expected numbers of shape {_shape_text(shape)}") from None
    if array.ndim != len(shape) or any(
        s is not None and s != a for s, a in zip(shape, array.shape, strict=True)
    ):
        raise InputError(f"{field}: expected shape {_shape_text(shape)}, got {list(array.shape)}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{field}: values must be finite (no NaN or infinity)")
    return array


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return "[" + ", ".join("any" if s is None else str(s) for s in shape) + "]"


def _check_fields(data: Any, allowed: set[str], field: str, required: set[str]) -> None:
    check_fields(
        data, sorted(allowed), sorted(required), where=field, error=InputError, kind="an object"
    )


FRICTION = {"mu": (0.5, MAX_FRICTION, ""), "mu_torsion": (0.0, MAX_TORSION, "m")}
"""Default, largest value and unit of the two friction coefficients."""


def _contact_friction(data: Mapping, key: str) -> np.ndarray:
    """``key`` ("mu" or "mu_torsion") per contact (k,): a contact's own, else the top-level
    one, else the default (:data:`FRICTION`)."""
    default, high, unit = FRICTION[key]
    default = check_number(data.get(key, default), key, high, unit=unit)
    return np.array(
        [
            check_number(c[key], f"contacts[{i}].{key}", high, unit=unit) if key in c else default
            for i, c in enumerate(data["contacts"])
        ]
    )


def _parse_contacts(data: Mapping, planar: bool) -> tuple[np.ndarray, np.ndarray]:
    contacts = data["contacts"]
    if not isinstance(contacts, list) or len(contacts) == 0:
        raise InputError("contacts: expected a non-empty list of {point, normal, tangent?}")
    dim = 2 if planar else 3
    if data.get("normals") not in ("inward", "outward"):
        raise InputError(f"normals: must be 'inward' or 'outward', got {data.get('normals')!r}")
    points, frames = [], []
    for i, contact in enumerate(contacts):
        _check_fields(contact, CONTACT_FIELDS, f"contacts[{i}]", {"point", "normal"})
        point = _array(contact["point"], f"contacts[{i}].point", (dim,))
        points.append(check_array(point, f"contacts[{i}].point", MAX_LENGTH, "m"))
        normal = _array(contact["normal"], f"contacts[{i}].normal", (dim,))
        tangent = None
        if "tangent" in contact:
            if planar:
                raise InputError(f"contacts[{i}].tangent: planar contacts take no tangent")
            tangent = _array(contact["tangent"], f"contacts[{i}].tangent", (3,))
        try:
            frames.append(contact_frames(normal, tangent, inward=data["normals"] == "inward"))
        except InputError as error:  # "normals: ..." -> "contacts[i].normal: ..."
            field, _, detail = str(error).partition(": ")
            raise InputError(f"contacts[{i}].{field.removesuffix('s')}: {detail}") from None
    return np.array(points), np.array(frames)


def _parse_task(data: Mapping, d: int) -> Task | None:
    if "task" not in data:
        return None
    spec = data["task"]
    if isinstance(spec, Task):
        task = spec
    elif isinstance(spec, str):
        task = get_task(spec)
    else:
        task = task_from_dict(spec, source="task")
    if task.dimension != d:
        raise InputError(f"task: {task.id!r} has dimension {task.dimension}, the grasp has d = {d}")
    return task


def _task_ellipsoids(data: Mapping, task: Task) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(D_A, c, D_B) of the task in body coordinates (object axes at the centre of mass)."""
    mass = None
    if "mass" in data:
        mass = check_number(data["mass"], "mass", MAX_MASS, strict_low=True, unit="kg")
    D_A, c, D_B = task.wrench_shape(), task.wrench_centre(mass), task.twist_shape()
    if "task_frame_rotation" in data:
        dim = 3 if task.dimension == 6 else 2
        R = _array(data["task_frame_rotation"], "task_frame_rotation", (dim, dim))
        if not np.allclose(R.T @ R, np.eye(dim), atol=1e-6) or np.linalg.det(R) < 0:
            raise InputError("task_frame_rotation: must be a rotation matrix (R^T R = I, det 1)")
        # a pure rotation acts alike on wrenches and twists: diag(R, R), planar diag(R, 1)
        T = (
            wrench_transform(R, np.zeros(3))
            if dim == 3
            else planar_wrench_transform(R, np.zeros(2))
        )
        D_A, c, D_B = T @ D_A, T @ c, T @ D_B
    elif task.frame == "principal_axes":
        raise InputError(
            f"task_frame_rotation: task {task.id!r} is given in the principal axes of inertia; "
            f"give their orientation in the object frame as task_frame_rotation "
            f"({'3x3' if task.dimension == 6 else '2x2'})"
        )
    return D_A, c, D_B


def _given_jacobian(data: Mapping, n: int) -> np.ndarray:
    """``J_h`` as given: (n, m), m >= 1."""
    J_h = check_array(_array(data["J_h"], "J_h", (n, None)), "J_h", MAX_JACOBIAN)
    if J_h.shape[1] == 0:
        raise InputError("J_h: needs at least one column (joint)")
    return J_h


def _posture_hand(spec: Any, planar: bool, k: int) -> Hand:
    """``posture.hand``: a Hand, a name or file for :func:`load_hand` (what ``grasp-planner
    plan --hand`` takes), or an inline description for :func:`hand_from_dict`; checked
    against the grasp (planar or not, one finger per contact)."""
    if isinstance(spec, Hand):
        hand = spec
    elif isinstance(spec, Mapping):
        hand = hand_from_dict(dict(spec), "posture.hand")
    elif isinstance(spec, str):
        try:
            hand = load_hand(spec)
        except HandError as exc:
            raise HandError(f"posture.hand: {exc}") from None
    else:
        raise InputError(
            "posture.hand: expected a hand's name (a string) or a hand description (an "
            f"object), got {type(spec).__name__}"
        )
    if hand.planar != planar:
        kind = ("spatial", "planar")
        raise InputError(
            f"posture.hand: the hand {hand.name!r} is {kind[hand.planar]}, the grasp is "
            f"{kind[planar]} (planar: {str(planar).lower()})"
        )
    if len(hand.fingers) != k:
        raise InputError(
            f"posture: the hand {hand.name!r} has {len(hand.fingers)} fingers, got {k} "
            f"contacts (contact i is touched by finger i: "
            f"{', '.join(f.name for f in hand.fingers)})"
        )
    return hand


def _posture_q(value: Any, hand: Hand) -> np.ndarray:
    """``posture.q`` (m,) in ``hand.joint_names`` order, finite (:func:`joint_values`)."""
    try:
        q = joint_values(hand, value)
    except InputError as exc:  # "q: ..." -> "posture.q: ..."
        raise InputError(f"posture.{exc}") from None
    return check_array(q, "posture.q", MAX_JOINT, "(rad or m)")


def _posture_pose(value: Any, planar: bool) -> np.ndarray:
    """``posture.X_PO`` as a rigid motion: (4, 4), or planar SE(2) (3, 3) (a planar 4x4
    must keep z: it is reduced to its SE(2) part)."""
    field = "posture.X_PO"
    X = _array(value, field, (None, None))
    allowed = [(4, 4), (3, 3)] if planar else [(4, 4)]
    if X.shape not in allowed:
        raise InputError(
            f"{field}: expected shape {' or '.join(_shape_text(a) for a in allowed)}"
            f"{' (SE(2))' if planar else ''}, got {list(X.shape)}"
        )
    if planar and X.shape == (4, 4):
        if not np.allclose(X[2], [0, 0, 1, 0], atol=RIGID_TOL) or not np.allclose(
            X[:2, 2], 0, atol=RIGID_TOL
        ):
            raise InputError(
                f"{field}: a planar hand's object pose must be a motion in the x-y plane "
                "(row 2 = [0, 0, 1, 0], column 2 = [0, 0, 1, 0]); or give the SE(2) 3x3"
            )
        X = X[np.ix_([0, 1, 3], [0, 1, 3])]
    dim = len(X) - 1
    check_array(X[:dim, dim], f"{field} translation", MAX_LENGTH, "m")
    R = X[:dim, :dim]
    if not np.allclose(R.T @ R, np.eye(dim), atol=RIGID_TOL) or np.linalg.det(R) < 0:
        raise InputError(
            f"{field}: the block X_PO[:{dim}, :{dim}] must be a rotation matrix (R^T R = I, det 1)"
        )
    last = np.eye(dim + 1)[dim]
    if not np.allclose(X[dim], last, atol=RIGID_TOL):
        raise InputError(f"{field}: the last row must be {last.astype(int).tolist()}")
    return X
