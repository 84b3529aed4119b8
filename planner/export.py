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

The checks of the plan document and of the arguments are in :mod:`planner.export_checks`,
the ROS messages' building blocks in :mod:`planner.ros_messages`.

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

from planner.errors import InputError
from planner.export_checks import (
    _coupled,
    _distance,
    _frame_id,
    _idle,
    _inverse,
    _joints,
    _object_frame,
    _pose,
    _posture,
    _taking,
    _unit,
    planned_grasp,
)
from planner.ros_messages import _header, _trajectory, _translation, pose_message

__all__ = [
    "FORMATS",
    "export",
    "joint_state",
    "moveit_grasp",
    "palm_pose",
]


DEFAULT_POSTURE_TIME = 1.0
"""Seconds, the ``time_from_start`` of the single point of a posture trajectory."""


FRAME_NAMES = {
    "O": "object body frame: centre of mass, principal axes",
    "M": "the mesh file's frame",
    "P": "the palm frame of the hand description",
}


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


def _approach(taking: Mapping, top: int) -> tuple[Mapping, float, Mapping | None]:
    """The taking's approach, its distance (m) and its retreat (None when the taking gives
    none: the palm backs out along the approach)."""
    approach = taking["approach"]
    if not isinstance(approach, Mapping) or "distance" not in approach:
        raise InputError(f"top[{top}]: taking.approach has no distance; plan it again")
    desired = _distance(approach["distance"], "taking.approach.distance")
    retreat = taking.get("retreat") if isinstance(taking.get("retreat"), Mapping) else None
    return approach, desired, retreat


def _directions(
    approach: Mapping,
    retreat: Mapping | None,
    approach_frame: str,
    palm_frame_id: str,
    X_MO: np.ndarray,
    pose_frame: str,
) -> tuple[str, np.ndarray, np.ndarray]:
    """The frame of the approach and retreat directions, the approach's direction (unit) and
    the retreat's (the opposite of the approach's unless the taking gives a retreat), in the
    palm frame for ``approach_frame="palm"``, else in the grasp pose's frame."""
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
    return direction_frame, along, back


def _distances(
    desired: float,
    retreat: Mapping | None,
    retreat_distance: float | None,
    min_distance: float | None,
) -> tuple[float, float, float]:
    """The retreat distance (default the taking's retreat's, else the approach distance
    ``desired``), the retreats' least distance (half of it) and the approach's least distance
    (default half of ``desired``, at most ``desired``), each in m."""
    if retreat_distance is None:
        retreat_distance = retreat.get("distance", desired) if retreat is not None else desired
    retreat_distance = _distance(retreat_distance, "retreat_distance")
    half = 0.5 * retreat_distance
    least = _distance(0.5 * desired if min_distance is None else min_distance, "min_distance")
    if least > desired:
        raise InputError(
            f"min_distance: at most the approach distance {desired:g} m, got {least:g}"
        )
    return retreat_distance, half, least


def _contact_force_limit(max_contact_force: float | None, taking: Mapping, grasp: Mapping) -> float:
    """The given ``max_contact_force`` (N, checked finite), by default the largest planned
    contact force (:func:`_max_contact_force`)."""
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
    return max_contact_force


def _touch_objects(allowed_touch_objects: list[str] | None, frame_id: str) -> list[str]:
    """The given ``allowed_touch_objects`` (checked a list of names), by default
    ``[frame_id]``: the grasped object."""
    if allowed_touch_objects is None:
        allowed_touch_objects = [frame_id]
    if not isinstance(allowed_touch_objects, list) or not all(
        isinstance(name, str) for name in allowed_touch_objects
    ):
        raise InputError("allowed_touch_objects: expected a list of object names")
    return allowed_touch_objects


def _grasp_id(grasp_id: str | None, plan: Mapping, top: int) -> str:
    """The given ``grasp_id`` (checked a string), by default ``"<hand>/<mesh>/<task>/<top>"``
    (``none`` for a missing part)."""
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
    return grasp_id


def _with_idle(
    plan: Mapping, names: list[str], pre: np.ndarray, closed: np.ndarray, effort: list
) -> tuple[list[str], np.ndarray, np.ndarray, list]:
    """The postures' joint names, pre-grasp and grasp positions and efforts with the plan's
    idle fingers' actuated joints after the plan's, held at their values (effort 0)."""
    idle, idle_values = _idle(plan, coupled=False)  # idle fingers: held at their values
    if idle:
        names = names + idle
        pre = np.concatenate([pre, idle_values])
        closed = np.concatenate([closed, idle_values])
        effort = effort + [0.0] * len(idle) if effort else []
    return names, pre, closed, effort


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
        :data:`~planner.export_checks.POSTURES`: the plan's q (default), the squeeze targets
        or the pre-grasp posture; the last two need the grasp's ``taking``.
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

    approach, desired, retreat = _approach(taking, top)
    direction_frame, along, back = _directions(
        approach, retreat, approach_frame, palm_frame_id, X_MO, pose_frame
    )
    retreat_distance, half, least = _distances(desired, retreat, retreat_distance, min_distance)
    max_contact_force = _contact_force_limit(max_contact_force, taking, grasp)
    allowed_touch_objects = _touch_objects(allowed_touch_objects, frame_id)
    grasp_id = _grasp_id(grasp_id, plan, top)
    names, pre, closed, effort = _with_idle(plan, names, pre, closed, effort)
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
