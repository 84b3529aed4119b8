"""Exports of a plan's grasp (``planner.export``): the ROS messages as JSON, field for field:
the names and nesting of the message definitions (ROS 2: builtin_interfaces Time and Duration
have sec and nanosec), and the palm's pose relative to the object."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from api.models.common import Matrix

__all__ = ["MoveItGrasp", "PalmPose", "RosJointState"]


class RosMessage(BaseModel):
    """A ROS message's fields exactly: no others, JSON types as given."""

    model_config = ConfigDict(extra="forbid", strict=True)


class RosTime(RosMessage):
    """``builtin_interfaces/Time`` (zero: the latest available transform)."""

    sec: int
    nanosec: int = Field(ge=0, lt=1_000_000_000)


class RosDuration(RosMessage):
    """``builtin_interfaces/Duration``."""

    sec: int
    nanosec: int = Field(ge=0, lt=1_000_000_000)


class RosHeader(RosMessage):
    """``std_msgs/Header``."""

    stamp: RosTime
    frame_id: str


class RosJointTrajectoryPoint(RosMessage):
    """``trajectory_msgs/JointTrajectoryPoint``: values in the order of ``joint_names``."""

    positions: list[float] = Field(description="rad or m")
    velocities: list[float] = Field(description="empty: not specified")
    accelerations: list[float] = Field(description="empty: not specified")
    effort: list[float] = Field(description="N m or N; empty: not specified")
    time_from_start: RosDuration


class RosJointTrajectory(RosMessage):
    """``trajectory_msgs/JointTrajectory``."""

    header: RosHeader
    joint_names: list[str] = Field(description="the hand's joints, in the plan's order")
    points: list[RosJointTrajectoryPoint]


class RosPoint(RosMessage):
    """``geometry_msgs/Point`` (m)."""

    x: float
    y: float
    z: float


class RosQuaternion(RosMessage):
    """``geometry_msgs/Quaternion``: unit, w >= 0."""

    x: float
    y: float
    z: float
    w: float


class RosPose(RosMessage):
    """``geometry_msgs/Pose``."""

    position: RosPoint
    orientation: RosQuaternion


class RosPoseStamped(RosMessage):
    """``geometry_msgs/PoseStamped``."""

    header: RosHeader
    pose: RosPose


class RosVector3(RosMessage):
    """``geometry_msgs/Vector3``."""

    x: float
    y: float
    z: float


class RosVector3Stamped(RosMessage):
    """``geometry_msgs/Vector3Stamped``."""

    header: RosHeader
    vector: RosVector3


class MoveItGripperTranslation(RosMessage):
    """``moveit_msgs/GripperTranslation``: a straight motion of the palm."""

    direction: RosVector3Stamped = Field(description="unit, in the header's frame")
    desired_distance: float = Field(description="m")
    min_distance: float = Field(description="m")


class MoveItGrasp(RosMessage):
    """``moveit_msgs/Grasp`` of a plan's grasp (``planner.export.moveit_grasp``): the palm
    pose in the mesh frame M (the frame of the collision object made from the mesh file),
    the approach along the palm's +z, the retreats back along it, the pre-grasp posture and
    the grasp posture with the squeeze torques as efforts."""

    id: str
    pre_grasp_posture: RosJointTrajectory
    grasp_posture: RosJointTrajectory
    grasp_pose: RosPoseStamped = Field(description="the palm frame P in M: X_MO inv(X_PO)")
    grasp_quality: float = Field(description="the grasp's PM")
    pre_grasp_approach: MoveItGripperTranslation
    post_grasp_retreat: MoveItGripperTranslation
    post_place_retreat: MoveItGripperTranslation
    max_contact_force: float = Field(description="N; 0: no limit")
    allowed_touch_objects: list[str]


class RosJointState(RosMessage):
    """``sensor_msgs/JointState`` of one posture of a plan's grasp
    (``planner.export.joint_state``)."""

    header: RosHeader
    name: list[str] = Field(
        description="the hand's joint names (a URDF's, when imported), then its coupled joints"
    )
    position: list[float] = Field(description="rad or m, in the order of name")
    velocity: list[float]
    effort: list[float] = Field(
        description="the squeeze torques (N m; 0 for a coupled joint), or empty"
    )


class FramedPose(BaseModel):
    """The pose of frame ``child`` in frame ``parent`` (``name`` is ``X_<parent><child>``)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    parent: str
    child: str
    name: str
    matrix: Matrix = Field(description="4x4 homogeneous, row-major")
    position: RosPoint
    orientation: RosQuaternion


class PalmPose(BaseModel):
    """The palm's pose relative to the object (``planner.export.palm_pose``): in the mesh
    frame M, or the body frame O for a plan without a mesh (``frame``), and its inverse."""

    model_config = ConfigDict(extra="forbid", strict=True)

    hand: str | None
    mesh: str | None
    top: int
    pm: float
    frame: Literal["M", "O"]
    frames: dict[str, str] = Field(description="what each frame letter means")
    palm_in_object: FramedPose = Field(description="X_MP = X_MO inv(X_PO)")
    object_in_palm: FramedPose = Field(description="X_PM, the inverse")
    joints: dict[str, float] = Field(description="the grasp posture, joint name -> value")
