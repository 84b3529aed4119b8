"""Request and response models (pydantic v2). The planner validates the content again and
names the field in its errors; these models give the OpenAPI document its typed schemas."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "Contact",
    "EvaluationRequest",
    "EvaluationResult",
    "HandInfo",
    "HandList",
    "HandRecord",
    "HandSummary",
    "MeshRecord",
    "Problem",
    "TaskInfo",
    "TaskList",
]

MAX_CONE_EDGES = 256
"""Edges of a linearised cone at most (memory grows with contacts x edges)."""

Vector = list[float]
Matrix = list[list[float]]

EXAMPLE_3_8 = {
    "planar": True,
    "contacts": [
        {"point": [1, 0], "normal": [-1, 0]},
        {"point": [-1, 0], "normal": [1, 0]},
    ],
    "normals": "inward",
    "contact_model": "pcwf",
    "mu": 0.5,
}


class Problem(BaseModel):
    """RFC 9457 problem details (``application/problem+json``)."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str
    instance: str


class Contact(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    point: Vector = Field(description="contact point in the object frame (2 or 3 numbers)")
    normal: Vector = Field(description="surface normal (inward or outward, see `normals`)")
    tangent: Vector | None = Field(None, description="first tangent direction (spatial only)")


class EvaluationRequest(BaseModel):
    """The JSON schema of ``planner.evaluate.evaluate_grasp`` (``grasp-planner evaluate``)."""

    model_config = ConfigDict(
        extra="forbid", strict=True, json_schema_extra={"examples": [EXAMPLE_3_8]}
    )

    planar: bool = False
    contacts: list[Contact] = Field(min_length=1)
    normals: Literal["inward", "outward"]
    contact_model: Literal["frictionless", "pcwf", "soft"] = "pcwf"
    mu: float = Field(0.5, ge=0)
    mu_torsion: float = Field(0.0, ge=0)
    cone_edges: int = Field(8, ge=3, le=MAX_CONE_EDGES)
    center_of_mass: Vector | None = None
    torque_scale: float | None = Field(None, gt=0)
    task: str | dict[str, Any] | None = Field(
        None, description="a task id (library or custom) or an inline task entry"
    )
    gamma: float | None = Field(None, ge=0, le=1)
    mass: float | None = Field(None, gt=0)
    task_frame_rotation: Matrix | None = None
    J_h: Matrix | None = Field(None, description="n x m hand Jacobian")

    def to_planner(self) -> dict[str, Any]:
        """The plain mapping ``evaluate_grasp`` takes (fields left out stay out)."""
        return self.model_dump(exclude_none=True)


class EvaluationResult(BaseModel):
    """The output of ``evaluate_grasp`` (its ``d`` named ``dimension``); non-finite numbers
    are given as null."""

    dimension: int = Field(description="d, the dimension of the wrench space: 3 planar, 6 spatial")
    n: int
    rank_G: int
    stable: bool
    force_closure: bool
    force_closure_margin: float | None
    epsilon_l1: float | None
    epsilon_linf: float | None
    hull_volume: float | None
    sigma_min_G: float | None
    isotropy: float | None
    wrench_volume: float | None
    torque_scale: float | None
    G: list[list[float | None]]
    task: str | None = None
    task_epsilon: float | None = None
    rank_J_h: int | None = None
    manipulable: bool | None = None
    mu_t_minmax: float | None = None
    mu_w_minmax: float | None = None
    mu_t_volume: float | None = None
    mu_w_volume: float | None = None
    mu_t_task: float | None = None
    mu_w_task: float | None = None
    mu_w_task_cone: float | None = None
    gamma: float | None = None
    pm_minmax: float | None = None
    pm_task: float | None = None
    pm: float | None = None


class MeshRecord(BaseModel):
    """A stored mesh: its id, how it was read and its summary (``mesh_summary``)."""

    id: str = Field(description="sha256 hex of content, format and scale; or sample:<name>")
    format: str
    scale: float
    filename: str | None = None
    size: int | None = Field(None, description="bytes uploaded")
    summary: dict[str, Any] = Field(description="source, report and body_frame")


class TaskInfo(BaseModel):
    id: str
    origin: Literal["library", "custom"]
    title: str
    dimension: int
    entry: dict[str, Any] = Field(description="the task entry (tasks_library schema)")


class TaskList(BaseModel):
    tasks: list[TaskInfo]


class HandSummary(BaseModel):
    """``planner.hands.description.hand_summary``."""

    model_config = ConfigDict(extra="allow")

    name: str
    description: str | None = None
    planar: bool
    dof: int
    joint_names: list[str]
    contact_model: str
    mu: float
    mu_torsion: float
    source: str | None = Field(
        None, description="the model file inside the uploaded archive, if imported"
    )
    palm_capsules: int = 0
    fingers: list[dict[str, Any]]


class HandInfo(BaseModel):
    """One entry of ``GET /v1/hands``."""

    id: str = Field(description="a built-in name, or the sha256 hex id of an uploaded hand")
    origin: Literal["builtin", "uploaded"]
    format: Literal["description", "urdf", "mjcf"] = Field(
        description="what it was read from: a hand description, or a URDF or MJCF model"
    )
    name: str
    dof: int


class HandList(BaseModel):
    hands: list[HandInfo] = Field(description="the built-in hands, then the uploaded ones")


class HandRecord(BaseModel):
    """An uploaded hand: its id, what it was read from and its summary."""

    id: str = Field(description="sha256 hex of what was uploaded and the import parameters")
    origin: Literal["uploaded"] = "uploaded"
    format: Literal["description", "urdf", "mjcf"]
    filename: str | None = Field(None, description="the uploaded file's name")
    size: int = Field(description="bytes uploaded (the description or the archive)")
    parameters: dict[str, Any] = Field(
        description="the import parameters (model file, palm, tips, ...); empty for descriptions"
    )
    summary: HandSummary
