"""Plans: what to plan for (references or inline objects, and the options), the stored record
of a done plan, and the status and progress of one not done yet (or failed, or cancelled)."""

from __future__ import annotations

import re
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic.config import JsonDict

from api.models.common import Matrix
from api.models.inline import HandChoice, MeshChoice, TaskChoice, hand_reference
from api.models.options import PlanOptionsModel
from api.resolve import MESH_REFERENCE, TASK_REFERENCE

__all__ = ["PlanError", "PlanProgress", "PlanRecord", "PlanRequest", "PlanStatus"]


PLAN_EXAMPLE: JsonDict = {
    "mesh": "sample:box",
    "hand": "three-finger",
    "task": "lift_and_place",
    "options": {"candidates": 128, "refine": 0, "time_budget": 5, "seed": 0},
}


class PlanRequest(BaseModel):
    """What to plan for: references to stored or built-in things, or inline objects (no file
    paths)."""

    model_config = ConfigDict(
        extra="forbid", strict=True, json_schema_extra={"examples": [PLAN_EXAMPLE]}
    )

    mesh: MeshChoice = Field(
        description="an uploaded mesh id (POST /v1/meshes), sample:<name> or ycb:<id>; or an "
        "inline mesh file {data: base64, format, scale}, stored as an upload"
    )
    hand: HandChoice = Field(
        description="a built-in or vendor hand's name or an uploaded hand's id; or an inline "
        "hand description"
    )
    task: TaskChoice = Field(
        None, description="a library or custom task id, or an inline task entry; null: unit balls"
    )
    options: PlanOptionsModel = Field(default_factory=PlanOptionsModel)

    @field_validator("mesh")
    @classmethod
    def _mesh_reference(cls, value: Any) -> Any:
        if isinstance(value, str) and not re.fullmatch(MESH_REFERENCE, value):
            raise ValueError(
                "expected an uploaded mesh id (64 hex digits, from POST /v1/meshes), "
                "sample:<name> or ycb:<id>, or an inline mesh {data, format, scale}; "
                "file paths are not accepted"
            )
        return value

    _hand_reference = field_validator("hand")(hand_reference)

    @field_validator("task")
    @classmethod
    def _task_reference(cls, value: Any) -> Any:
        if isinstance(value, str) and not re.fullmatch(TASK_REFERENCE, value):
            raise ValueError(
                "expected a task id (GET /v1/tasks lists them), an inline task entry or null"
            )
        return value


class PlanRecord(BaseModel):
    """A stored plan: its id, the request and ``PlanResult.to_dict()`` (the schema of
    ``grasp-planner plan --out``); ``found`` false is an answer, with its ``reason``."""

    model_config = ConfigDict(extra="allow")

    id: str = Field(description="uuid4 hex, given when the plan was made")
    status: Literal["done"] = Field(
        "done", description="always done: a plan still queued, running or failed is a PlanStatus"
    )
    request: PlanRequest
    found: bool
    reason: str | None = Field(None, description="why no grasp was found")
    grasp: dict[str, Any] | None = Field(
        None, description="the best grasp: contacts in O and M, joints, q, X_PO, G, J_h, ..."
    )
    top: list[dict[str, Any]] = Field(description="up to top_k grasps, best first")
    hand: str = Field(description="the hand's name")
    task: str | None = None
    mesh: str | None = Field(None, description="the mesh reference planned for")
    measure: str
    gamma: float
    contact_model: str
    mu0: float
    mu_torsion0: float
    curvature: bool
    cone_edges: int | None = Field(None, description="edges of each linearised friction cone")
    torque_scale: float | None = None
    X_MO: Matrix | None = Field(None, description="the body frame O in the mesh frame M")
    mass: float | None = None
    counts: dict[str, Any]
    refinements: list[dict[str, Any]]
    timings: dict[str, float | None]
    seed: int
    budget_exhausted: bool = Field(
        description="whether the time budget cut work (the answer is then not reproducible)"
    )
    budget_cut: list[str] = Field(
        default_factory=list,
        description="what the time budget cut: stage-1 contact sets, refinements skipped",
    )
    best_sampled_pm: float | None = None
    mesh_warnings: list[str] = Field(
        default_factory=list,
        description="what loading the mesh found doubtful (e.g. 'is the file in millimetres?')",
    )
    couplings: dict[str, dict[str, Any]] = Field(
        default_factory=dict,
        description=(
            "the hand's coupled joints (no variable in q), {joint: {joint: leader, multiplier, "
            "offset}}: value = multiplier * q[leader] + offset"
        ),
    )
    fingertip_only: bool = False
    verification: dict[str, Any] | None = Field(
        None,
        description=(
            "with verify: the protocol the returned grasp held under (or the last one tried), "
            "the protocols in order of preference, how many simulations were run (the ranked "
            "grasps in rank order until one held, under each protocol in turn), held (1 or 0), "
            "the rank of the one returned first in top (chosen_rank), the convex pieces "
            "simulated"
        ),
    )
    fingers: list[str] = Field(
        default_factory=list,
        description="the fingers that touch, in the order of every grasp's contacts",
    )
    idle_fingers: list[str] = Field(
        default_factory=list,
        description="with the fingers option: the hand's other fingers, held still",
    )
    idle_joints: dict[str, float] = Field(
        default_factory=dict,
        description="the idle fingers' actuated joints and the values they are held at",
    )
    idle_coupled: dict[str, float] = Field(
        default_factory=dict,
        description="coupled joints made constant by idle fingers, and their values",
    )
    fingers_tried: list[dict[str, Any]] = Field(
        default_factory=list,
        description="with fingers auto or a list: per hand tried, its fingers, found, reason",
    )
    frames: dict[str, str]


class PlanProgress(BaseModel):
    """How far a plan has come: the latest ``progress`` the planner reported
    (``planner.plan.plan(progress=...)``), written at most a few times a second."""

    stage: Literal["queued", "prepare", "candidates", "refinement", "verification", "done"] = Field(
        description="queued (waiting for the plan pool), then the planner's stages in order: "
        "prepare (the object), candidates (stage 1), refinement (only with refine > 0), "
        "verification (only with verify), done"
    )
    done: int = Field(ge=0, description="work done in the stage (contact sets, grasps, ...)")
    total: int = Field(
        ge=0, description="the stage's work as now known; stage 1 may add rounds (it grows)"
    )
    elapsed_s: float = Field(ge=0, description="seconds since the planner started")


class PlanError(BaseModel):
    """Why a plan failed: the problem a synchronous ``POST /v1/plans?wait=true`` would have
    answered, with its HTTP status (e.g. 422 for input only the planner refuses; 503 for a plan
    the service restarted under; 500 for an internal error, which is logged)."""

    type: str = "about:blank"
    title: str
    status: int = Field(ge=400, le=599)
    detail: str


class PlanStatus(BaseModel):
    """A plan not done yet (``queued``, ``running``), ``failed`` or ``cancelled``: what
    ``POST /v1/plans`` answers (202), ``GET /v1/plans/{id}`` until the plan is done (then a
    PlanRecord) and ``DELETE /v1/plans/{id}`` of a queued or running plan (cancelled)."""

    id: str = Field(description="uuid4 hex; poll GET /v1/plans/{id}")
    status: Literal["queued", "running", "failed", "cancelled"]
    progress: PlanProgress
    created: float = Field(description="when the plan was accepted, Unix seconds")
    started: float | None = Field(None, description="when it started running, Unix seconds")
    finished: float | None = Field(
        None, description="when it failed or was cancelled, Unix seconds"
    )
    error: PlanError | None = Field(None, description="failed: why (else absent)")
