"""A plan request resolved and checked before anything runs: its references looked up
(:mod:`api.resolve`), the limits that depend on the settings and everything
:func:`planner.plan.check_inputs` checks without a prepared object applied (a bad request is a
4xx problem at once), and an inline mesh decoded and stored as an upload would be
(:func:`api.routers.meshes.store_mesh`), named by its id from then on. :class:`PlanInputs` is
what the planner is then called with (:mod:`api.plan_runner`)."""

from __future__ import annotations

import base64
from dataclasses import dataclass
from typing import Any

from api.errors import PayloadTooLarge
from api.models.inline import InlineMesh
from api.models.plans import PlanRequest
from api.resolve import in_options, resolve_hand, resolve_mesh, resolve_task
from api.routers.meshes import store_mesh
from api.settings import Settings
from api.store import Store
from planner.errors import InputError
from planner.geometry.mesh import MeshError, ObjectMesh
from planner.hands.model import Hand
from planner.plan import PlanOptions, check_inputs
from planner.tasks import Task

__all__ = [
    "PlanInputs",
    "check_limits",
    "decode_inline_mesh",
    "prepare_plan",
    "request_data",
    "store_inline_mesh",
]


def decode_inline_mesh(mesh: InlineMesh, settings: Settings) -> bytes:
    """The bytes of an inline mesh: base64 (whitespace ignored), at most MAX_UPLOAD_BYTES."""
    text = "".join(mesh.data.split())
    try:
        content = base64.b64decode(text, validate=True)
    except ValueError as exc:  # binascii.Error, or non-ASCII text
        raise InputError(f"mesh.data: not valid base64 ({exc})") from None
    if len(content) > settings.max_upload_bytes:
        raise PayloadTooLarge(
            f"mesh.data: the decoded mesh is {len(content)} bytes; it exceeds "
            f"{settings.max_upload_bytes} bytes (GRASP_PLANNER_MAX_UPLOAD_BYTES)"
        )
    return content


def store_inline_mesh(store: Store, settings: Settings, mesh: InlineMesh, content: bytes) -> str:
    """Parse and store an inline mesh as an upload (``POST /v1/meshes``); its id."""
    try:
        record, _ = store_mesh(store, content, mesh.format, mesh.scale, None, settings.max_faces)
    except MeshError as exc:  # named "<bytes>" by load_mesh, as an upload's summary is
        raise MeshError(f"mesh.data: {str(exc).removeprefix('<bytes>: ')}") from None
    return record["id"]


def request_data(request: PlanRequest) -> dict[str, Any]:
    """The request as stored: defaults filled in, inline hands and tasks as given."""
    data = request.model_dump()
    for field in ("mesh", "hand", "task"):
        value = getattr(request, field)
        if not isinstance(value, str | None):
            data[field] = value.model_dump(exclude_unset=True)
    return data


def check_limits(request: PlanRequest, settings: Settings) -> None:
    """The limits that depend on the settings (the fixed ones are in the model)."""
    options = request.options
    if options.time_budget > settings.max_plan_seconds:
        raise InputError(
            f"options.time_budget: at most {settings.max_plan_seconds:g} s on this server "
            f"(GRASP_PLANNER_MAX_PLAN_SECONDS), got {options.time_budget:g}"
        )
    if options.candidates > settings.max_plan_candidates:
        raise InputError(
            f"options.candidates: at most {settings.max_plan_candidates} on this server "
            f"(GRASP_PLANNER_MAX_PLAN_CANDIDATES), got {options.candidates}"
        )


@dataclass(frozen=True)
class PlanInputs:
    """A request resolved and checked: what the planner is called with."""

    data: dict[str, Any]
    """The request as stored (an inline mesh named by its stored id)."""
    obj: ObjectMesh
    hand: Hand
    task: Task | None
    options: PlanOptions


def prepare_plan(
    store: Store, settings: Settings, request: PlanRequest, mesh_content: bytes | None = None
) -> PlanInputs:
    """Resolve the references and check everything the planner checks without a prepared
    object (:func:`planner.plan.check_inputs`); a bad request raises here, as a 4xx. An inline
    mesh (its decoded ``mesh_content``) is stored once the rest is known good, and the stored
    request names its id."""
    data = request_data(request)
    hand = resolve_hand(store, data["hand"])
    task = resolve_task(store, data["task"])
    options = PlanOptions(**request.options.model_dump())
    try:
        check_inputs(hand, task, options, mesh=True)
    except InputError as exc:
        raise in_options(exc) from None
    if isinstance(request.mesh, InlineMesh):
        if mesh_content is None:
            mesh_content = decode_inline_mesh(request.mesh, settings)
        data["mesh"] = store_inline_mesh(store, settings, request.mesh, mesh_content)
    obj = resolve_mesh(store, settings, data["mesh"])
    return PlanInputs(data, obj, hand, task, options)
