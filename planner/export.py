r"""Robot-ready exports of a plan's grasp: a MoveIt grasp, a joint state, the palm's pose.

Each function takes a plan document (``PlanResult.to_dict()``, the JSON of
``grasp-planner plan --out``) and the index ``top`` of one of its grasps (``plan["top"][top]``,
0: the best) and returns plain JSON types (dicts, lists, str, int, float), ready for
``json.dumps`` or a ROS message converter (``rosidl_runtime_py.set_message_fields``,
``rospy_message_converter``):

- :func:`moveit_grasp`: a ``moveit_msgs/Grasp``: palm pose, approach and retreats, pre-grasp
  and grasp postures (as ``trajectory_msgs/JointTrajectory``), quality.
- :func:`joint_state`: a ``sensor_msgs/JointState`` of the grasp, squeeze or pre-grasp
  posture.
- :func:`palm_pose`: the palm's pose relative to the object, as a 4x4 matrix, a position and
  a quaternion, and its inverse, each naming its frames.

Frames
------
O is the object's body frame (centre of mass, principal axes), M the frame of the user's mesh
file, P the palm frame of the hand description (the frame its fingers' chains start from).
A plan gives ``X_PO`` (O in P) per grasp and ``X_MO`` (O in M; null without a mesh). Poses
are exported in M, the frame of the file the user holds, the one a MoveIt collision object
made from that file has: :math:`X_{MP} = X_{MO} X_{PO}^{-1}`. A plan without a mesh (fixed
contacts) has no M: its poses are in O, and the frame ids say so (``<frame_id>_body``).

Quaternions are (x, y, z, w), unit, with w >= 0 (:class:`scipy.spatial.transform.Rotation`).
Stamps are zero (ROS: "the latest available transform"); durations split into ``sec`` and
``nanosec`` as ``builtin_interfaces`` (ROS 2) has them.

MoveIt's grasp pose is the pose of its end effector's parent link (the IK link). This is the
palm frame P of the hand description; when the robot's end-effector link is another frame of
the hand, compose the pose with the fixed transform from P to that link.

Coupled joints
--------------
A joint coupled to another (a mimic joint: ``multiplier * q[leader] + offset``, the plan's
``couplings``) has no variable in q. :func:`joint_state` lists it after the actuated joints,
as a robot's ``joint_states`` lists every joint; the MoveIt grasp's postures and
:func:`palm_pose`'s ``joints`` give the actuated joints only, the commands a controller takes
(MoveIt and the robot's driver move mimic joints with their leaders).

Idle fingers
------------
A plan with some of the fingers (``fingers``, :mod:`planner.hands.subset`) holds the others
still: ``idle_joints`` (actuated) and ``idle_coupled`` (coupled joints made constant) give
their values. :func:`joint_state` lists them last, the MoveIt grasp's postures list the
actuated idle joints after the plan's, at their values in both postures (effort 0).

Errors are InputErrors (:mod:`planner.errors`) with a message that says what to do: not a
plan document, a plan that found no grasp, ``top`` out of range, a grasp without the
``taking`` (pre-grasp, squeeze, approach; :mod:`planner.taking`) that an export needs.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from planner.errors import InputError
from planner.tolerances import RIGID_TOL

__all__ = [
    "FORMATS",
    "POSTURES",
    "export",
    "joint_state",
    "moveit_grasp",
    "palm_pose",
    "planned_grasp",
    "pose_message",
    "quaternion_xyzw",
]

POSTURES = ("grasp", "squeeze", "pregrasp")
"""Hand postures an export can give: ``grasp`` the plan's q (the fingertips on the contacts),
``squeeze`` the squeeze targets ``taking["q_squeeze"]`` (q + K_p^-1 J_h^T x_0: the servo
targets of a position-controlled hand that press with the planned internal force),
``pregrasp`` the pre-grasp posture ``taking["q_pregrasp"]`` (fingertips backed off the
contacts along the normals)."""

DEFAULT_POSTURE_TIME = 1.0
"""Seconds, the ``time_from_start`` of the single point of a posture trajectory."""


FRAME_NAMES = {
    "O": "object body frame: centre of mass, principal axes",
    "M": "the mesh file's frame",
    "P": "the palm frame of the hand description",
}


# --------------------------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# ROS building blocks
# --------------------------------------------------------------------------------------------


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


def _unit(value: Any, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    n = np.linalg.norm(v) if v.shape == (3,) and np.all(np.isfinite(v)) else 0.0
    if n < 1e-9:
        raise InputError(f"{name}: expected a non-zero 3-vector, got {value!r}")
    return v / n


def _translation(direction: np.ndarray, frame_id: str, desired: float, least: float) -> dict:
    """``moveit_msgs/GripperTranslation``."""
    return {
        "direction": {"header": _header(frame_id), "vector": _vector(direction)},
        "desired_distance": float(desired),
        "min_distance": float(least),
    }


def _distance(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
        raise InputError(f"{name}: expected a distance >= 0 (m), got {value!r}")
    if not math.isfinite(value):
        raise InputError(f"{name}: expected a finite distance (m), got {value!r}")
    return float(value)


def _max_contact_force(taking: Mapping, k: int) -> float:
    """The largest contact force (N, normal and tangential) of the planned grasp forces, 0
    when they are unknown or infeasible."""
    forces = taking.get("forces") or {}
    if not forces.get("feasible") or not forces.get("forces") or k == 0:
        return 0.0
    x = np.asarray(forces["forces"], dtype=float)  # (loads, n), per contact normal, tx, ty, ...
    if x.ndim != 2 or x.shape[1] % k or not np.all(np.isfinite(x)):
        return 0.0
    per = x.reshape(len(x), k, x.shape[1] // k)[..., :3]
    return float(np.linalg.norm(per, axis=-1).max())


# --------------------------------------------------------------------------------------------
# exports
# --------------------------------------------------------------------------------------------


def palm_pose(plan: Mapping, top: int = 0) -> dict[str, Any]:
    """The palm's pose relative to the object, in the user's mesh frame M, and its inverse.

    Parameters
    ----------
    plan : mapping
        A plan document (``PlanResult.to_dict()``).
    top : int
        Which grasp of ``plan["top"]`` (0: the best).

    Returns
    -------
    dict
        ``frame`` ("M", or "O" for a plan without a mesh) and ``frames`` (what each letter
        means); ``palm_in_object``: the palm frame P in that frame, :math:`X_{MP} = X_{MO}
        X_{PO}^{-1}`; ``object_in_palm``: its inverse :math:`X_{PM}`. Each pose has
        ``parent`` and ``child`` (the frame letters: the child's origin and axes are given in
        the parent), ``name`` (``"X_MP"``...), ``matrix`` (4x4, row-major lists), ``position``
        {x, y, z} (m) and ``orientation`` {x, y, z, w} (unit, w >= 0). Also ``hand``,
        ``mesh``, ``top``, ``pm`` and ``joints`` ({name: value}, the grasp posture).
    """
    grasp = planned_grasp(plan, top)
    X_PO = _pose(grasp["X_PO"], f"top[{top}].X_PO")
    X_MO, frame = _object_frame(plan)
    X_MP = X_MO @ _inverse(X_PO)
    X_PM = _inverse(X_MP)
    names, q = _joints(grasp, top)

    def entry(parent: str, child: str, X: np.ndarray) -> dict[str, Any]:
        return {
            "parent": parent,
            "child": child,
            "name": f"X_{parent}{child}",
            "matrix": [[float(v) for v in row] for row in X],
            **pose_message(X),
        }

    return {
        "hand": plan.get("hand"),
        "mesh": plan.get("mesh"),
        "top": top,
        "pm": float(grasp["pm"]),
        "frame": frame,
        "frames": {letter: FRAME_NAMES[letter] for letter in (frame, "P")},
        "palm_in_object": entry(frame, "P", X_MP),
        "object_in_palm": entry("P", frame, X_PM),
        "joints": dict(zip(names, (float(v) for v in q), strict=True)),
    }


def joint_state(
    plan: Mapping, top: int = 0, *, posture: str = "grasp", frame_id: str = ""
) -> dict[str, Any]:
    """A ``sensor_msgs/JointState`` of one posture of a plan's grasp.

    Parameters
    ----------
    plan : mapping
        A plan document (``PlanResult.to_dict()``).
    top : int
        Which grasp of ``plan["top"]`` (0: the best).
    posture : {"grasp", "squeeze", "pregrasp"}
        :data:`POSTURES`: the plan's q (default), the squeeze targets or the pre-grasp
        posture; the last two need the grasp's ``taking``.
    frame_id : str
        The header's frame (joint states have none; default empty).

    Returns
    -------
    dict
        ``header`` {stamp {sec, nanosec}, frame_id}; ``name``: the hand's joint names, in the
        plan's joint order (the keys of ``joints``: a hand imported from a URDF or MJCF keeps
        the file's joint names), then its coupled joints (the plan's ``couplings``: a robot's
        joint states list every joint, mimic joints too); ``position`` (rad or m), in that
        order, a coupled joint's ``multiplier * q[leader] + offset``; ``velocity`` empty;
        ``effort``: with the grasp and squeeze postures, the joint torques of the squeeze
        :math:`J_h^T x_0` (N m or N) when the plan's taking has them, and 0 for each coupled
        joint (it has no actuator of its own: its leader's torque includes what it takes),
        else empty.
    """
    grasp = planned_grasp(plan, top)
    if not isinstance(frame_id, str):
        raise InputError(f"frame_id: expected a string, got {frame_id!r}")
    names, _ = _joints(grasp, top)
    positions, effort = _posture(grasp, top, posture, f"the {posture} posture")
    coupled, values = _coupled(plan, names, positions)
    idle, idle_values = _idle(plan, coupled=True)
    held = coupled + idle
    return {
        "header": _header(frame_id),
        "name": names + held,
        "position": [float(v) for v in positions] + values + idle_values,
        "velocity": [],
        "effort": effort + [0.0] * len(held) if effort else [],
    }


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


def moveit_grasp(
    plan: Mapping,
    top: int = 0,
    *,
    frame_id: str = "object",
    grasp_id: str | None = None,
    posture: str = "grasp",
    approach_frame: str = "object",
    palm_frame_id: str = "palm",
    min_distance: float | None = None,
    retreat_distance: float | None = None,
    time_from_start: float = DEFAULT_POSTURE_TIME,
    max_contact_force: float | None = None,
    allowed_touch_objects: list[str] | None = None,
) -> dict[str, Any]:
    """A ``moveit_msgs/Grasp`` of a plan's grasp (needs the grasp's ``taking``).

    Parameters
    ----------
    plan : mapping
        A plan document (``PlanResult.to_dict()``) with a grasp that has a ``taking``.
    top : int
        Which grasp of ``plan["top"]`` (0: the best).
    frame_id : str
        The name of the object's frame M in the planning scene: the id of the collision
        object made from the same mesh file (its frame is the file's). A plan without a mesh
        gives poses in the body frame O, named ``<frame_id>_body``.
    grasp_id : str, optional
        The message's ``id``; default ``"<hand>/<mesh>/<task>/<top>"``.
    posture : {"grasp", "squeeze"}
        The ``grasp_posture`` positions. "grasp" (default): the plan's q, the fingertips on
        the contacts, with the squeeze torques as efforts (MoveIt: "positions and efforts
        are used"), for hands commanded by position and effort. "squeeze": the squeeze
        targets ``taking["q_squeeze"]``, what a purely position-controlled hand is commanded
        to so that it presses with the planned internal force (computed with the gains
        ``taking["kp"]``: the hand description's, which the robot's servos must match);
        refused when the plan found no squeeze within the joint limits.
    approach_frame : {"object", "palm"}
        The frame of the approach and retreat directions: "object" (default) the frame of
        ``grasp_pose`` (``frame_id``); "palm" the palm frame, named ``palm_frame_id``, where
        the approach is +z (MoveIt reads a direction in the end-effector's frame when the
        header names the IK link, else in the named frame).
    palm_frame_id : str
        The palm's link name, for ``approach_frame="palm"``.
    min_distance, retreat_distance : float, optional
        m; the least approach (default half the planned approach distance: any pre-grasp
        pose from there on lies on the approach line the plan checked for collisions) and
        the retreat distance (default the approach distance; the retreats' least distance
        is half of it).
    time_from_start : float
        s, the time of the single point of each posture trajectory.
    max_contact_force : float, optional
        N; default the largest contact force (normal and tangential) of the planned grasp
        forces that hold the object's weight in six directions (``taking.forces``), or 0
        (MoveIt: no limit) when they are infeasible.
    allowed_touch_objects : list of str, optional
        Default ``[frame_id]``: the grasped object.

    Returns
    -------
    dict
        Exactly the fields of ``moveit_msgs/Grasp``:

        - ``id`` (str);
        - ``pre_grasp_posture``: ``taking["q_pregrasp"]`` (fingertips backed off the
          contacts), one point, no efforts;
        - ``grasp_posture``: per ``posture``, one point, efforts the squeeze torques
          :math:`J_h^T x_0` (N m) when the plan has them;
        - ``grasp_pose`` (``geometry_msgs/PoseStamped``): the palm frame P in M,
          :math:`X_{MP} = X_{MO} X_{PO}^{-1}`, header ``frame_id``;
        - ``grasp_quality``: the grasp's PM;
        - ``pre_grasp_approach``: the direction the palm moves in to reach the grasp pose
          (its +z, ``taking["approach"]``), unit, over ``taking["approach"]["distance"]``;
        - ``post_grasp_retreat``, ``post_place_retreat``: the opposite direction (the palm
          backs out along its -z), unless the taking gives a retreat;
        - ``max_contact_force``, ``allowed_touch_objects``.

        The joint trajectories name the hand's joints in the plan's order (the keys of
        ``joints``).
    """
    grasp = planned_grasp(plan, top)
    frame_id = _frame_id(frame_id)
    taking = _taking(grasp, top, "a MoveIt grasp")
    if posture not in ("squeeze", "grasp"):
        raise InputError(f"posture: the grasp posture is 'grasp' or 'squeeze', got {posture!r}")
    if approach_frame not in ("object", "palm"):
        raise InputError(f"approach_frame: 'object' or 'palm', got {approach_frame!r}")
    names, _ = _joints(grasp, top)
    pre, _ = _posture(grasp, top, "pregrasp", "a MoveIt grasp")
    closed, effort = _posture(grasp, top, posture, "a MoveIt grasp")

    X_PO = _pose(grasp["X_PO"], f"top[{top}].X_PO")
    X_MO, frame = _object_frame(plan)
    X_MP = X_MO @ _inverse(X_PO)
    pose_frame = frame_id if frame == "M" else f"{frame_id}_body"

    approach = taking["approach"]
    if not isinstance(approach, Mapping) or "distance" not in approach:
        raise InputError(f"top[{top}]: taking.approach has no distance; plan it again")
    desired = _distance(approach["distance"], "taking.approach.distance")
    retreat = taking.get("retreat") if isinstance(taking.get("retreat"), Mapping) else None
    if approach_frame == "palm":
        direction_frame = _frame_id(palm_frame_id)
        along = _unit(approach["direction_P"], "taking.approach.direction_P")
        back = -along if retreat is None else _unit(retreat["direction_P"], "taking.retreat")
    else:
        direction_frame = pose_frame
        along = X_MO[:3, :3] @ _unit(approach["direction_O"], "taking.approach.direction_O")
        back = (
            -along
            if retreat is None
            else X_MO[:3, :3] @ _unit(retreat["direction_O"], "taking.retreat.direction_O")
        )
    if retreat_distance is None:
        retreat_distance = retreat.get("distance", desired) if retreat is not None else desired
    retreat_distance = _distance(retreat_distance, "retreat_distance")
    half = 0.5 * retreat_distance
    least = _distance(0.5 * desired if min_distance is None else min_distance, "min_distance")
    if least > desired:
        raise InputError(
            f"min_distance: at most the approach distance {desired:g} m, got {least:g}"
        )
    if max_contact_force is None:
        max_contact_force = _max_contact_force(taking, len(grasp.get("contacts") or []))
    elif (
        isinstance(max_contact_force, bool)
        or not isinstance(max_contact_force, int | float)
        or not math.isfinite(max_contact_force)
    ):
        raise InputError(
            f"max_contact_force: expected a finite number (N), got {max_contact_force!r}"
        )
    if allowed_touch_objects is None:
        allowed_touch_objects = [frame_id]
    if not isinstance(allowed_touch_objects, list) or not all(
        isinstance(name, str) for name in allowed_touch_objects
    ):
        raise InputError("allowed_touch_objects: expected a list of object names")
    if grasp_id is None:
        grasp_id = (
            "/".join(
                str(plan.get(key) if plan.get(key) is not None else "none")
                for key in ("hand", "mesh", "task")
            )
            + f"/{top}"
        )
    if not isinstance(grasp_id, str):
        raise InputError(f"grasp_id: expected a string, got {grasp_id!r}")
    idle, idle_values = _idle(plan, coupled=False)  # idle fingers: held at their values
    if idle:
        names = names + idle
        pre = np.concatenate([pre, idle_values])
        closed = np.concatenate([closed, idle_values])
        effort = effort + [0.0] * len(idle) if effort else []
    return {
        "id": grasp_id,
        "pre_grasp_posture": _trajectory(names, pre, [], time_from_start),
        "grasp_posture": _trajectory(names, closed, effort, time_from_start),
        "grasp_pose": {"header": _header(pose_frame), "pose": pose_message(X_MP)},
        "grasp_quality": float(grasp["pm"]),
        "pre_grasp_approach": _translation(along, direction_frame, desired, least),
        "post_grasp_retreat": _translation(back, direction_frame, retreat_distance, half),
        "post_place_retreat": _translation(back, direction_frame, retreat_distance, half),
        "max_contact_force": float(max_contact_force),
        "allowed_touch_objects": list(allowed_touch_objects),
    }


FORMATS = {"moveit-grasp": moveit_grasp, "joint-state": joint_state, "palm-pose": palm_pose}
"""The export formats by name (the CLI's ``--format``, the service's ``format``)."""


def export(plan: Mapping, format: str, top: int = 0, **options: Any) -> dict[str, Any]:
    """One of :data:`FORMATS` of grasp ``top`` of ``plan``; ``options`` go to its function
    (an InputError names any it does not take)."""
    if format not in FORMATS:
        raise InputError(f"format: unknown {format!r}; allowed: {', '.join(FORMATS)}")
    function = FORMATS[format]
    taken = inspect.signature(function).parameters
    unknown = sorted(set(options) - {n for n, p in taken.items() if p.kind == p.KEYWORD_ONLY})
    if unknown:
        raise InputError(f"{format}: does not take {', '.join(unknown)}")
    return function(plan, top, **options)
