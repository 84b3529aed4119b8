"""ROS messages as plain JSON types (dicts, lists, str, int, float), the building blocks of
the exports (:mod:`planner.export`): a unit quaternion, a ``geometry_msgs/Pose``, a
``builtin_interfaces`` time or duration, a ``std_msgs/Header``, a one-point
``trajectory_msgs/JointTrajectory`` and a ``moveit_msgs/GripperTranslation``.

Quaternions are (x, y, z, w), unit, with w >= 0 (:class:`scipy.spatial.transform.Rotation`).
Stamps are zero (ROS: "the latest available transform"); durations split into ``sec`` and
``nanosec`` as ``builtin_interfaces`` (ROS 2) has them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from planner.errors import InputError

__all__ = ["pose_message", "quaternion_xyzw"]


def quaternion_xyzw(R: Any) -> list[float]:
    """The unit quaternion (x, y, z, w), w >= 0, of a rotation matrix.

    Parameters
    ----------
    R : array_like, shape (3, 3)
        A rotation matrix (orthonormalised by scipy if slightly off).

    Returns
    -------
    list of float, length 4
        ``[x, y, z, w]`` (ROS's ``geometry_msgs/Quaternion`` order), norm 1, ``w >= 0``.
    """
    quat = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat(canonical=True)
    quat = quat / np.linalg.norm(quat)
    return [float(v) for v in quat]


def pose_message(X: Any) -> dict[str, Any]:
    """A ``geometry_msgs/Pose`` of a rigid transform X_AB: B's origin and axes in A.

    Parameters
    ----------
    X : array_like, shape (4, 4)

    Returns
    -------
    dict
        ``{"position": {x, y, z}, "orientation": {x, y, z, w}}``, the quaternion as
        :func:`quaternion_xyzw`.
    """
    X = np.asarray(X, dtype=float)
    x, y, z, w = quaternion_xyzw(X[:3, :3])
    p = X[:3, 3]
    return {
        "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
        "orientation": {"x": x, "y": y, "z": z, "w": w},
    }


def _time(seconds: float) -> dict[str, int]:
    """``builtin_interfaces/Time`` or ``Duration``: whole seconds and nanoseconds."""
    if not math.isfinite(seconds) or seconds < 0:
        raise InputError(f"time_from_start: expected seconds >= 0, got {seconds!r}")
    nanoseconds = round(seconds * 1e9)
    return {"sec": int(nanoseconds // 1_000_000_000), "nanosec": int(nanoseconds % 1_000_000_000)}


def _header(frame_id: str) -> dict[str, Any]:
    """``std_msgs/Header`` with a zero stamp."""
    return {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame_id}


def _trajectory(
    names: list[str], positions: np.ndarray, effort: list, seconds: float
) -> dict[str, Any]:
    """A one-point ``trajectory_msgs/JointTrajectory`` (the header's frame is empty: joint
    values have none)."""
    return {
        "header": _header(""),
        "joint_names": list(names),
        "points": [
            {
                "positions": [float(v) for v in positions],
                "velocities": [],
                "accelerations": [],
                "effort": list(effort),
                "time_from_start": _time(seconds),
            }
        ],
    }


def _vector(v: np.ndarray) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _translation(direction: np.ndarray, frame_id: str, desired: float, least: float) -> dict:
    """``moveit_msgs/GripperTranslation``."""
    return {
        "direction": {"header": _header(frame_id), "vector": _vector(direction)},
        "desired_distance": float(desired),
        "min_distance": float(least),
    }
