"""``POST /v1/evaluations``: the request (the JSON schema of
``planner.evaluate.evaluate_grasp``), its contacts and the hand posture J_h may be computed
from, and the result."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from pydantic.config import JsonDict

from api.models.common import Matrix, Vector
from api.models.inline import HandChoice, InlineHand, hand_reference
from planner.limits import (
    MAX_CONE_EDGES,
    MAX_FRICTION,
    MAX_LENGTH,
    MAX_MASS,
    MAX_TORSION,
    MIN_LENGTH,
)

__all__ = ["Contact", "EvaluationRequest", "EvaluationResult", "Posture"]


EXAMPLE_3_8: JsonDict = {
    "planar": True,
    "contacts": [
        {"point": [1, 0], "normal": [-1, 0]},
        {"point": [-1, 0], "normal": [1, 0]},
    ],
    "normals": "inward",
    "contact_model": "pcwf",
    "mu": 0.5,
}


class Contact(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    point: Vector = Field(description="contact point in the object frame (2 or 3 numbers)")
    normal: Vector = Field(description="surface normal (inward or outward, see `normals`)")
    tangent: Vector | None = Field(None, description="first tangent direction (spatial only)")
    mu: float | None = Field(
        None,
        ge=0,
        le=MAX_FRICTION,
        description="this contact's Coulomb coefficient (replaces the top-level mu)",
    )
    mu_torsion: float | None = Field(
        None,
        ge=0,
        le=MAX_TORSION,
        description="this contact's torsional coefficient, m (replaces mu_torsion)",
    )


POSTURE_EXAMPLE: JsonDict = {
    "contacts": [
        {
            "point": [0.010492298930801969, -0.0017608151587272594, 0.019999999552965164],
            "normal": [0.0, 0.0, 1.0],
        },
        {
            "point": [-0.008131989162789299, 0.003745522837276337, 0.019999999552965164],
            "normal": [0.0, 0.0, 1.0],
        },
        {
            "point": [0.004995774703755028, -0.001192112987853055, -0.01999999955296516],
            "normal": [0.0, 0.0, -1.0],
        },
    ],
    "normals": "outward",
    "contact_model": "pcwf",
    "mu": 0.5,
    "task": "lift_and_place",
    "mass": 0.191999987125397,
    "posture": {
        "hand": "three-finger",
        "q": {
            "finger1_1": 0.7662681878777203,
            "finger1_2": 0.030492895790449236,
            "finger1_3": 0.9950584159387603,
            "finger2_1": -0.3727171461587873,
            "finger2_2": -0.0704277753532445,
            "finger2_3": 1.0022234555004998,
            "thumb_1": 0.01943335801203696,
            "thumb_2": -0.5514169233433828,
            "thumb_3": 0.7256950946042379,
        },
        "X_PO": [
            [0.05708188899592105, 0.15148190300922595, 0.9868104635690486, -0.021609107473216704],
            [0.9873550146703742, -0.1549828572157809, -0.033322499523563046, -0.006474803328483215],
            [0.14789094953350715, 0.9762343709529675, -0.1584131308198321, 0.09288994888555047],
            [0.0, 0.0, 0.0, 1.0],
        ],
    },
}
"""The best grasp of ``plan("sample:box", "three-finger", "lift_and_place",
PlanOptions(candidates=64, refine=0, seed=0, curvature=False))``: its contacts in O, joint
angles and X_PO (``docs/examples/posture_three_finger.json``); its PM is the plan's."""


class EvaluationRequest(BaseModel):
    """The JSON schema of ``planner.evaluate.evaluate_grasp`` (``grasp-planner evaluate``)."""

    model_config = ConfigDict(
        extra="forbid",
        strict=True,
        json_schema_extra={"examples": [EXAMPLE_3_8, POSTURE_EXAMPLE]},
    )

    planar: bool = False
    contacts: list[Contact] = Field(min_length=1)
    normals: Literal["inward", "outward"]
    contact_model: Literal["frictionless", "pcwf", "soft"] = "pcwf"
    mu: float = Field(0.5, ge=0, le=MAX_FRICTION)
    mu_torsion: float = Field(0.0, ge=0, le=MAX_TORSION, description="m")
    cone_edges: int = Field(8, ge=3, le=MAX_CONE_EDGES)
    center_of_mass: Vector | None = None
    torque_scale: float | None = Field(None, ge=MIN_LENGTH, le=MAX_LENGTH, description="m")
    task: str | dict[str, Any] | None = Field(
        None, description="a task id (library or custom) or an inline task entry"
    )
    gamma: float | None = Field(None, ge=0, le=1)
    mass: float | None = Field(None, gt=0, le=MAX_MASS, description="kg")
    task_frame_rotation: Matrix | None = None
    J_h: Matrix | None = Field(
        None,
        description="n x m hand Jacobian (2.2-10); rows per contact: normal, tangent x, "
        "tangent y, torsion. Not with `posture`",
    )
    posture: Posture | None = Field(
        None,
        description="the hand's posture, from which J_h is computed at the contacts (contact "
        "i on finger i); not with `J_h`",
    )
    measure: Literal["task", "minmax", "volume", "epsilon"] | None = Field(
        None,
        description="which PM `pm` is (a plan's `measure`); default task with a task, else minmax",
    )

    @model_validator(mode="after")
    def _jacobian_or_posture(self) -> EvaluationRequest:
        if self.J_h is not None and self.posture is not None:
            raise ValueError("posture: give either posture or J_h, not both")
        return self

    def to_planner(self) -> dict[str, Any]:
        """The plain mapping ``evaluate_grasp`` takes (fields left out stay out; an inline
        hand as given)."""
        data = self.model_dump(exclude_none=True)
        if self.posture is not None and isinstance(self.posture.hand, InlineHand):
            data["posture"]["hand"] = self.posture.hand.model_dump(exclude_unset=True)
        return data


class EvaluationResult(BaseModel):
    """The output of ``evaluate_grasp`` (without ``d``, its alias of ``dimension``); non-finite
    numbers are given as null."""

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
    pm_volume: float | None = None
    measure: str | None = Field(None, description="the PM family `pm` is")
    pm: float | None = None
    J_h: list[list[float | None]] | None = Field(
        None, description="with a posture: the hand Jacobian (2.2-10) computed from it"
    )
    tip_residual: float | None = Field(
        None,
        description="with a posture: the largest distance from a fingertip's contact point "
        "(forward kinematics) to its contact, in the units of the input",
    )
    joint_limit_violation: float | None = Field(
        None,
        description="with a posture: the largest amount by which q leaves its joint limits "
        "(rad or m); 0 inside them",
    )


class Posture(BaseModel):
    """A hand posture touching the contacts: contact i is on finger i (as many contacts as
    the hand has fingers). J_h (2.2-10) is computed from it in the contact frames of G; the
    grasp's `contact_model` and `mu` are used, not the hand's. Joint limits are reported
    (`joint_limit_violation`), not enforced; so is how far each fingertip is from its
    contact (`tip_residual`)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    hand: HandChoice = Field(
        description="a built-in or vendor hand's name or an uploaded hand's id (GET /v1/hands); "
        "or an inline hand description"
    )
    q: list[float] | dict[Annotated[str, Field(max_length=200)], float] = Field(
        description="joint values (rad, or m for prismatic joints): a list in the hand's joint "
        "order, or {joint name: value} naming every joint exactly (GET /v1/hands/{id})"
    )
    X_PO: list[Annotated[list[float], Field(min_length=3, max_length=4)]] = Field(
        min_length=3,
        max_length=4,
        description="the object's pose in the palm frame, 4x4 (planar hands: also SE(2) 3x3)",
    )

    _hand_reference = field_validator("hand")(hand_reference)


EvaluationRequest.model_rebuild()
