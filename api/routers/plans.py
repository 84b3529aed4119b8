"""Plans as resources: ``POST /v1/plans`` resolves and checks the request at once (in the default
pool, as a mesh upload is parsed; a bad request is a 4xx problem), stores the plan ``queued``
and answers 202 with its status and a Location; the plan then runs ``planner.plan.plan`` in the
plan pool (its own, apart from the pool of evaluations: :mod:`api.pool`), ``running`` with its
latest progress (:class:`api.plan_runner.ProgressWriter`), and ends ``done`` (the request and
``PlanResult.to_dict()`` stored) or ``failed`` (the problem a synchronous call would have
answered). ``GET /v1/plans/{id}`` polls: a :class:`api.models.plans.PlanStatus` until done, then
the full record. ``POST /v1/plans?wait=true`` is the synchronous form: everything in the plan
pool, 201 with the full record. A plan left queued or running by a process that is gone (a
restart, a crash) is failed at the next startup (:func:`api.plan_runner.fail_orphaned_plans`).

The best grasp is drawn (PNG) or exported (GLB) on request by ``planner.render``, from the
stored grasp, in the plan pool too (:mod:`api.plan_drawings`), and the bytes are cached in the
store (``rank=k`` draws ``top[k]`` and ``render.png?grid=K`` the K best side by side, on every
request). ``GET /v1/plans`` lists the stored plans with their status, newest first;
``DELETE /v1/plans/{id}`` cancels a queued or running plan (``cancelled``, 409 once it is
finished): the store says so at once, and the running plan stops at its next progress report,
where :class:`api.plan_runner.ProgressWriter` raises :class:`api.plan_runner.PlanCancelled` (in
this process at once, from another process sharing the store at its next progress write);
``DELETE ...?purge=true`` deletes a finished plan with its drawings (409 while it is queued or
running); artifacts of a plan not done are 409 too; the settings ``max_plans`` and
``plan_retention_days`` prune the finished ones (:func:`api.plan_runner.prune_plans`).

Only references or inline data reach the planner (:mod:`api.plan_requests`): an uploaded mesh
id, ``sample:<name>`` or ``ycb:<id>``, or an inline mesh file (base64), which is stored as an
upload would be (:func:`api.routers.meshes.store_mesh`) and named by its id from then on; a
built-in hand name, an uploaded hand id or an inline hand description (checked as
``POST /v1/hands`` checks one, :func:`api.routers.hands.description_hand`, so never one that
imports a file); a library or custom task id or an inline task entry. A file path is refused by
the request model (422), so no request makes the server read one of its files.
"""

from __future__ import annotations

import uuid
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, Request
from fastapi import Path as PathParam
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, Field

from api.errors import Conflict, NotFound, PoolFull
from api.models.common import Problem
from api.models.evaluations import EvaluationResult
from api.models.exports import MoveItGrasp, PalmPose, RosJointState
from api.models.inline import InlineMesh
from api.models.plans import PlanRecord, PlanRequest, PlanStatus
from api.plan_drawings import ARTIFACTS, GLB, PNG, _cached_kind, make_artifact
from api.plan_requests import check_limits, decode_inline_mesh, prepare_plan
from api.plan_runner import CANCELLED, QUEUED, done_record, make_plan, run_plan
from api.pool import PlanPoolDep, PoolDep, WorkerPool
from api.resolve import resolve_hand, resolve_task
from api.settings import Settings, SettingsDep
from api.store import Store, StoreDep
from api.store_plans import PLAN_ACTIVE
from planner.errors import InputError
from planner.evaluate import DIMENSION_ALIAS, evaluate_grasp, plan_evaluation_input
from planner.export import export
from planner.render.picture import MAX_GRID_PANELS
from planner.results import grid_count
from planner.serialize import jsonable

router = APIRouter(prefix="/plans", tags=["plans"])

RETRY_AFTER = "1"
"""The Retry-After (seconds) of a plan still queued or running."""

PlanId = Annotated[str, PathParam(max_length=100, description="the id POST /v1/plans gave")]


def _stored(store: Store, plan_id: str) -> dict[str, Any]:
    record = store.get_plan(plan_id)
    if record is None:
        raise NotFound(f"unknown plan id {plan_id!r}")
    return record


def _done(store: Store, plan_id: str, purpose: str) -> dict[str, Any]:
    """The stored plan, 409 unless it is done (there is nothing to ``purpose`` yet)."""
    record = _stored(store, plan_id)
    if record["status"] == "failed":
        raise Conflict(
            f"plan {plan_id!r} failed ({record['error']['detail']}); there is nothing to {purpose}"
        )
    if record["status"] == "cancelled":
        raise Conflict(f"plan {plan_id!r} was cancelled; there is nothing to {purpose}")
    if record["status"] != "done":
        raise Conflict(
            f"plan {plan_id!r} is {record['status']}, not done yet; there is nothing to "
            f"{purpose} until GET /v1/plans/{plan_id} says done",
            {"Retry-After": RETRY_AFTER},
        )
    return record


def _with_grasp(store: Store, plan_id: str, purpose: str) -> dict[str, Any]:
    """The stored plan, 409 unless it is done and found a grasp (there is nothing to
    ``purpose``)."""
    record = _done(store, plan_id, purpose)
    if not record["result"]["found"]:
        raise Conflict(
            f"plan {plan_id!r} found no grasp ({record['result']['reason']}); "
            f"there is nothing to {purpose}"
        )
    return record


def status_body(record: dict[str, Any]) -> dict[str, Any]:
    """A plan not done, as :class:`api.models.plans.PlanStatus` (``error`` only when failed)."""
    body = {key: record[key] for key in ("id", "status", "progress", "created")}
    body |= {"started": record["started"], "finished": record["finished"]}
    if record["status"] == "failed":
        body["error"] = record["error"]
    return body


Wait = Annotated[
    bool,
    Query(
        description="false (default): answer 202 with the plan's status at once and run it in "
        "the background (poll GET /v1/plans/{id}); true: answer 201 with the full record once "
        "it is done"
    ),
]


async def _queue_plan(
    request: Request,
    body: PlanRequest,
    content: bytes | None,
    pools: tuple[WorkerPool, WorkerPool],
    store: Store,
    settings: Settings,
) -> JSONResponse:
    """Resolve and check in the default pool, store the plan queued, submit it: the 202."""
    pool, plan_pool = pools
    inputs = await pool.run(prepare_plan, store, settings, body, content)
    plan_id = uuid.uuid4().hex
    created = store.queue_plan(plan_id, inputs.data, QUEUED, request.app.state.plan_owner)
    try:
        plan_pool.submit(run_plan, store, settings, plan_id, inputs)
    except (PoolFull, RuntimeError):
        store.delete_plan(plan_id, unfinished=True)
        raise
    record = {"id": plan_id, "status": "queued", "progress": QUEUED, "created": created}
    record |= {"started": None, "finished": None}
    return JSONResponse(record, status_code=202, headers={"Location": f"/v1/plans/{plan_id}"})


@router.post(
    "",
    operation_id="create_plan",
    summary="plan a grasp for a mesh, a hand and a task (planner.plan.plan): 202 and poll, or "
    "201 with wait=true",
    status_code=202,
    response_model=PlanStatus,
    responses={
        201: {"model": PlanRecord, "description": "wait=true: the plan, done"},
        202: {"model": PlanStatus, "description": "accepted, queued; poll the Location"},
        413: {"model": Problem},
        422: {"model": Problem},
        429: {"model": Problem},
    },
)
async def create_plan(
    request: Request,
    body: PlanRequest,
    pool: PoolDep,
    plan_pool: PlanPoolDep,
    store: StoreDep,
    settings: SettingsDep,
    wait: Wait = False,
) -> Any:
    check_limits(body, settings)
    content = decode_inline_mesh(body.mesh, settings) if isinstance(body.mesh, InlineMesh) else None
    if not wait:
        return await _queue_plan(request, body, content, (pool, plan_pool), store, settings)
    record = await plan_pool.run(make_plan, store, settings, body, content)
    return JSONResponse(record, status_code=201, headers={"Location": f"/v1/plans/{record['id']}"})


class PlanSummary(BaseModel):
    """One line of ``GET /v1/plans``."""

    id: str = Field(description="the id POST /v1/plans gave")
    created: float = Field(description="when the plan was accepted, Unix seconds")
    status: Literal["queued", "running", "done", "failed", "cancelled"]
    mesh: str | None = Field(None, description="the mesh reference planned for")
    hand: str | None = Field(
        description="the hand's name (not done: the request's reference, null when inline)"
    )
    task: str | None = None
    pm: float | None = Field(
        None, description="the best grasp's measure; null: none found, or not done"
    )


class PlanList(BaseModel):
    plans: list[PlanSummary] = Field(description="newest first")


MAX_PAGE = 100
"""Plans in one page of ``GET /v1/plans`` at most."""


@router.get(
    "",
    operation_id="list_plans",
    summary="the stored plans, newest first (paged)",
    response_model=PlanList,
)
def list_plans(
    store: StoreDep,
    offset: Annotated[int, Query(ge=0, le=2**62, description="plans to skip")] = 0,
    limit: Annotated[int, Query(ge=1, le=MAX_PAGE, description="plans at most")] = 20,
) -> Any:
    return {"plans": store.list_plans(offset, limit)}


@router.get(
    "/{plan_id}",
    operation_id="get_plan",
    summary="a plan: its status and progress until it is done (Retry-After while queued or "
    "running), then the full record",
    response_model=PlanRecord | PlanStatus,
    responses={404: {"model": Problem}},
)
def get_plan(plan_id: PlanId, store: StoreDep) -> Any:
    record = _stored(store, plan_id)
    if record["status"] == "done":
        return JSONResponse(done_record(record["id"], record["request"], record["result"]))
    active = record["status"] in PLAN_ACTIVE
    headers = {"Retry-After": RETRY_AFTER} if active else None
    return JSONResponse(status_body(record), headers=headers)


Purge = Annotated[
    bool,
    Query(
        description="false (default): cancel a queued or running plan (409 once it is "
        "finished); true: delete a finished plan (done, failed or cancelled) with its PNG and "
        "GLB (409 while it is queued or running)"
    ),
]


@router.delete(
    "/{plan_id}",
    operation_id="delete_plan",
    summary="cancel a queued or running plan (its status cancelled); with purge=true, delete a "
    "finished plan with its PNG and GLB",
    response_model=PlanStatus,
    responses={
        200: {"model": PlanStatus, "description": "cancelled: the plan's status"},
        204: {"description": "purge=true: deleted, with its PNG and GLB"},
        404: {"model": Problem, "description": "unknown plan id"},
        409: {
            "model": Problem,
            "description": "cancel: the plan is finished already (done, failed or cancelled); "
            "purge: it is still queued or running",
        },
    },
)
def delete_plan(plan_id: PlanId, store: StoreDep, purge: Purge = False) -> Response:
    record = _stored(store, plan_id)
    if purge:
        if record["status"] in PLAN_ACTIVE:
            raise Conflict(
                f"plan {plan_id!r} is {record['status']}; cancel it first (DELETE without "
                "purge), or delete it once it is finished",
                {"Retry-After": RETRY_AFTER},
            )
        if not store.delete_plan(plan_id):  # deleted meanwhile
            raise NotFound(f"unknown plan id {plan_id!r}")
        return Response(status_code=204)
    CANCELLED.add(plan_id)  # before the store: the runner's finally discards it
    if not store.cancel_plan(plan_id):
        CANCELLED.discard(plan_id)
        record = _stored(store, plan_id)  # finished meanwhile, or deleted
        raise Conflict(
            f"plan {plan_id!r} is {record['status']} already; only a queued or running plan "
            f"is cancelled (DELETE /v1/plans/{plan_id}?purge=true deletes it)"
        )
    return JSONResponse(status_body(_stored(store, plan_id)))


async def _artifact(
    plan_id: str,
    kind: str,
    pool: PlanPoolDep,
    store: StoreDep,
    settings: SettingsDep,
    frame: str = "O",
    rank: int = 0,
    grid: int | None = None,
) -> Response:
    record = _with_grasp(store, plan_id, "draw")
    count = len(record["result"].get("top") or [None])
    if rank >= count:
        raise InputError(f"rank: the plan has {count} grasps (0 to {count - 1}), got {rank}")
    if grid is not None:
        if rank != 0:
            raise InputError("rank: a grid draws the best grasps from rank 0; give grid or rank")
        grid_count(grid, count)
    media_type, _ = ARTIFACTS[kind]
    column = _cached_kind(kind, frame, rank, grid)
    content = None if column is None else store.get_plan_artifact(plan_id, column)
    if content is None:
        content = await pool.run(make_artifact, store, settings, record, kind, frame, rank, grid)
    return Response(content, media_type=media_type)


NOT_DONE = "the plan is not done yet (queued or running), failed, or found no grasp"

ARTIFACT_RESPONSES: dict[int | str, dict[str, Any]] = {
    404: {"model": Problem, "description": "unknown plan id"},
    409: {"model": Problem, "description": NOT_DONE},
    422: {
        "model": Problem,
        "description": "a bad frame, rank beyond the plan's grasps, or grid beyond them",
    },
    429: {"model": Problem},
}
Rank = Annotated[
    int, Query(ge=0, le=10_000, description="which grasp of top, best first (0: the best)")
]


@router.get(
    "/{plan_id}/render.png",
    operation_id="get_plan_render",
    summary="a planned grasp drawn as a PNG (mesh, fingers, contacts, friction cones), in the "
    "mesh file's frame M",
    response_class=Response,
    responses={
        200: {
            "content": {PNG: {"schema": {"type": "string", "format": "binary"}}},
            "description": "the PNG",
        },
        **ARTIFACT_RESPONSES,
    },
)
async def get_plan_render(
    plan_id: PlanId,
    pool: PlanPoolDep,
    store: StoreDep,
    settings: SettingsDep,
    rank: Rank = 0,
    grid: Annotated[
        int | None,
        Query(
            ge=1,
            le=MAX_GRID_PANELS,
            description="draw the K best grasps side by side instead, one panel each "
            "(1 to the plan's number of grasps)",
        ),
    ] = None,
) -> Response:
    return await _artifact(plan_id, "render_png", pool, store, settings, rank=rank, grid=grid)


@router.get(
    "/{plan_id}/scene.glb",
    operation_id="get_plan_scene",
    summary="a planned grasp as a binary glTF scene (GLB), in the body frame O (default) or "
    "the mesh file's frame M",
    response_class=Response,
    responses={
        200: {
            "content": {GLB: {"schema": {"type": "string", "format": "binary"}}},
            "description": "the GLB",
        },
        **ARTIFACT_RESPONSES,
    },
)
async def get_plan_scene(
    plan_id: PlanId,
    pool: PlanPoolDep,
    store: StoreDep,
    settings: SettingsDep,
    frame: Annotated[
        Literal["O", "M"],
        Query(description="O: the object's body frame; M: the mesh file's, upright as given"),
    ] = "O",
    rank: Rank = 0,
) -> Response:
    return await _artifact(plan_id, "scene_glb", pool, store, settings, frame, rank)


def plan_evaluation(store: Store, record: dict[str, Any], top: int) -> dict[str, Any]:
    """In the evaluation pool: ``evaluate_grasp`` of the plan's grasp ``top``, with the plan's
    own hand and task resolved from its request (:func:`planner.evaluate.plan_evaluation_input`:
    the plan's per-contact friction, torque scale and task frame, so its measures come back)."""
    request = record["request"]
    data = plan_evaluation_input(
        record["result"],
        top,
        hand=resolve_hand(store, request["hand"]),
        task=resolve_task(store, request["task"]),
    )
    result = jsonable(evaluate_grasp(data))
    result.pop(DIMENSION_ALIAS)  # a property named ``d`` breaks generated clients
    return result


@router.get(
    "/{plan_id}/evaluation",
    operation_id="evaluate_plan_grasp",
    summary="every measure of a planned grasp, as POST /v1/evaluations gives them (equal to "
    "the plan's own)",
    response_model=EvaluationResult,
    response_model_exclude_unset=True,
    responses={
        404: {"model": Problem, "description": "unknown plan id"},
        409: {"model": Problem, "description": NOT_DONE},
        422: {"model": Problem, "description": "top beyond the plan's grasps"},
        429: {"model": Problem},
    },
)
async def get_plan_evaluation(
    plan_id: PlanId,
    pool: PoolDep,
    store: StoreDep,
    top: Annotated[int, Query(ge=0, le=10_000, description="which grasp of top (0: first)")] = 0,
) -> Any:
    record = _with_grasp(store, plan_id, "evaluate")
    return await pool.run(plan_evaluation, store, record, top)


# --------------------------------------------------------------------------------------------
# exports for a robot (planner.export)
# --------------------------------------------------------------------------------------------

ExportFormat = Literal["moveit-grasp", "joint-state", "palm-pose"]
ExportPosture = Literal["grasp", "squeeze", "pregrasp"]
FRAME_ID_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_./-]*$"


@router.get(
    "/{plan_id}/export",
    operation_id="export_plan_grasp",
    summary="a planned grasp for a robot: moveit_msgs/Grasp, sensor_msgs/JointState or the "
    "palm's pose, in the mesh frame (planner.export)",
    response_model=MoveItGrasp | RosJointState | PalmPose,
    responses={
        200: {"description": "the export; its shape is the format's"},
        404: {"model": Problem, "description": "unknown plan id"},
        409: {"model": Problem, "description": NOT_DONE},
        422: {
            "model": Problem,
            "description": "a bad format, posture or frame id, top beyond the plan's grasps, "
            "or a grasp without the pre-grasp and squeeze the export needs",
        },
    },
)
def get_plan_export(
    plan_id: PlanId,
    store: StoreDep,
    export_format: Annotated[
        ExportFormat,
        Query(
            alias="format",
            description="moveit-grasp (default), joint-state or palm-pose",
        ),
    ] = "moveit-grasp",
    top: Annotated[int, Query(ge=0, le=10_000, description="which grasp of top (0: first)")] = 0,
    posture: Annotated[
        ExportPosture | None,
        Query(
            description="joint-state: grasp (default), squeeze or pregrasp; moveit-grasp: the "
            "grasp_posture, grasp (default) or squeeze"
        ),
    ] = None,
    frame_id: Annotated[
        str | None,
        Query(
            min_length=1,
            max_length=200,
            pattern=FRAME_ID_PATTERN,
            description="moveit-grasp: the object's name in the planning scene, whose frame is "
            "the mesh file's (default object)",
        ),
    ] = None,
) -> Any:
    record = _with_grasp(store, plan_id, "export")
    options: dict[str, Any] = {}
    if posture is not None:
        options["posture"] = posture
    if export_format == "moveit-grasp":
        options["grasp_id"] = f"{plan_id}/{top}"
        if frame_id is not None:
            options["frame_id"] = frame_id
    elif frame_id is not None:
        raise InputError("frame_id: applies to format moveit-grasp only")
    return export(record["result"], export_format, top, **options)
