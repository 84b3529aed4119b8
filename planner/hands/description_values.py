r"""The checked readers of a hand description (:mod:`planner.hands.description`): each takes a
value, its dotted path (``fingers[1].joints[0].axis``) and a :class:`_Ctx` (the source label),
and returns the value checked, or raises :class:`~planner.errors.HandError` naming the source
and the path and saying what is allowed. Mappings (with their allowed and required fields),
strings, finite numbers and lengths within :mod:`planner.limits`, booleans, vectors, lists
and choices; and origins, URDF's ``xyz`` and ``rpy`` (fixed-axis roll, pitch, yaw, ``R =
Rz(yaw) Ry(pitch) Rx(roll)``) or a 4x4 nested list, to and from the (4, 4) pose.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from planner.errors import HandError
from planner.limits import MAX_JOINT, MAX_LENGTH
from planner.schema import closest_field, missing_fields, unknown_fields
from planner.tolerances import RIGID_TOL
from planner.transforms import rotation_about, se3

__all__ = ["MAX_HAND_VALUE", "origin_from_xyz_rpy", "xyz_rpy_from_origin"]

_ORIGIN_FIELDS = {"xyz": False, "rpy": False}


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
