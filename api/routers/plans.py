"""Plans as resources: ``POST /v1/plans`` resolves and checks the request at once (in the default
pool, as a mesh upload is parsed; a bad request is a 4xx problem), stores the plan ``queued``
and answers 202 with its status and a Location; the plan then runs ``planner.plan.plan`` in the
plan pool (its own, apart from the pool of evaluations: :mod:`api.pool`), ``running`` with its
latest progress (:class:`ProgressWriter`), and ends ``done`` (the request and
``PlanResult.to_dict()`` stored) or ``failed`` (the problem a synchronous call would have
answered). ``GET /v1/plans/{id}`` polls: a :class:`api.models.PlanStatus` until done, then the
full record. ``POST /v1/plans?wait=true`` is the synchronous form: everything in the plan pool,
201 with the full record. A plan left queued or running by a process that is gone (a restart, a
crash) is failed at the next startup (:func:`fail_orphaned_plans`).

The best grasp is drawn (PNG) or exported (GLB) on request by ``planner.render``, from the
stored grasp, in the plan pool too, and the bytes are cached in the store (``rank=k``
draws ``top[k]`` and ``render.png?grid=K`` the K best side by side, on every request).
``GET /v1/plans`` lists the stored plans with their status, newest first;
``DELETE /v1/plans/{id}`` cancels a queued or running plan (``cancelled``, 409 once it is
finished): the store says so at once, and the running plan stops at its next progress report,
where :class:`ProgressWriter` raises :class:`PlanCancelled` (in this process at once, from
another process sharing the store at its next progress write); ``DELETE ...?purge=true``
deletes a finished plan with its drawings (409 while it is queued or running); artifacts of a
plan not done are 409 too; the settings ``max_plans`` and ``plan_retention_days`` prune the
finished ones (:func:`prune_plans`).

Only references or inline data reach the planner: an uploaded mesh id, ``sample:<name>`` or
``ycb:<id>``, or an inline mesh file (base64), which is stored as an upload would be
(:func:`api.routers.meshes.store_mesh`) and named by its id from then on; a built-in hand name,
an uploaded hand id or an inline hand description (checked as ``POST /v1/hands`` checks one,
:func:`api.routers.hands.description_hand`, so never one that imports a file); a library or
custom task id or an inline task entry. A file path is refused by the request model (422), so
no request makes the server read one of its files.
"""

from __future__ import annotations

import base64
import logging
import math
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import APIRouter, Query, Request
from fastapi import Path as PathParam
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, Field

from api.errors import (
    Conflict,
    NotFound,
    PayloadTooLarge,
    PoolFull,
    is_client_error,
    problem_of,
)
from api.models import (
    EvaluationResult,
    InlineMesh,
    MoveItGrasp,
    PalmPose,
    PlanRecord,
    PlanRequest,
    PlanStatus,
    Problem,
    RosJointState,
)
from api.pool import PlanPoolDep, PoolDep, WorkerPool
from api.resolve import in_options, is_upload_id, resolve_hand, resolve_mesh, resolve_task
from api.routers.meshes import store_mesh
from api.settings import Settings, SettingsDep
from api.store import Store, StoreDep, try_lock
from api.store_plans import PLAN_ACTIVE
from planner.errors import InputError
from planner.evaluate import DIMENSION_ALIAS, evaluate_grasp, plan_evaluation_input
from planner.export import export
from planner.geometry.body import body_frame, mesh_in_body_frame
from planner.geometry.mesh import MeshError, ObjectMesh
from planner.hands.model import Hand
from planner.plan import PlanOptions, Progress, check_inputs, plan
from planner.render.picture import MAX_GRID_PANELS, render_grid_png, render_png
from planner.render.scene import grasp_scene, taking_overlays, write_scene
from planner.results import grasp_caption, grid_count, plan_title
from planner.serialize import jsonable
from planner.tasks import Task

router = APIRouter(prefix="/plans", tags=["plans"])
log = logging.getLogger("api")

PNG = "image/png"
GLB = "model/gltf-binary"
ARTIFACTS = {"render_png": (PNG, ".png"), "scene_glb": (GLB, ".glb")}


# --------------------------------------------------------------------------------------------
# references -> planner objects (lookups only)
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# jobs for the pool
# --------------------------------------------------------------------------------------------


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


def run_planner(inputs: PlanInputs, progress: Progress | None = None) -> dict[str, Any]:
    """``planner.plan.plan(...).to_dict()`` of the inputs, naming the mesh as requested."""
    result = plan(inputs.obj, inputs.hand, inputs.task, inputs.options, progress=progress)
    data = result.to_dict()
    # the planner names the source of its cached object model, which is the first mesh of
    # the same geometry it prepared (an upload of sample:box's STL reports "sample:box")
    data["mesh"] = inputs.data["mesh"]
    return data


def done_record(plan_id: str, request: dict[str, Any], result: dict[str, Any]) -> dict[str, Any]:
    """The full record of a done plan, as ``GET /v1/plans/{id}`` answers it."""
    return {"id": plan_id, "status": "done", "request": request, **result}


def make_plan(
    store: Store, settings: Settings, request: PlanRequest, mesh_content: bytes | None = None
) -> dict[str, Any]:
    """Resolve, plan, store (``?wait=true``, in the plan pool); the stored record."""
    inputs = prepare_plan(store, settings, request, mesh_content)
    result = run_planner(inputs)
    plan_id = uuid.uuid4().hex
    store.put_plan(plan_id, inputs.data, result)
    prune_plans(store, settings)
    return done_record(plan_id, inputs.data, result)


# --------------------------------------------------------------------------------------------
# plans run in the background: status, progress, restarts
# --------------------------------------------------------------------------------------------

QUEUED = {"stage": "queued", "done": 0, "total": 0, "elapsed_s": 0.0}
"""The progress of a plan waiting for the plan pool."""
PROGRESS_INTERVAL = 0.25
"""Seconds between two progress writes of a plan at least (a new stage is written at once)."""
RETRY_AFTER = "1"
"""The Retry-After (seconds) of a plan still queued or running."""
RESTARTED = {
    "type": "about:blank",
    "title": "Service Unavailable",
    "status": 503,
    "detail": "the service restarted before the plan finished; post it again",
}
"""The error of a plan left queued or running by a process that is gone."""


class PlanCancelled(Exception):
    """Raised by a plan's progress callback once the plan is cancelled: it ends
    ``planner.plan.plan``, which does not catch what its callback raises."""


CANCELLED: set[str] = set()
"""The plans this process was asked to cancel and may still be running (the fast path of
:class:`ProgressWriter`; the store's status is the truth across processes)."""


class ProgressWriter:
    """The progress callback of one plan: keeps the latest report and writes it to the store
    when its stage is new or ``interval`` seconds have passed since the last write (the final
    report is stored with the result, so none is lost). A failing write (the store closed or
    full) raises, which ends the plan (``planner.plan.plan`` does not catch it). A cancelled
    plan (:data:`CANCELLED`, or a write the store refuses because the plan is no longer
    running) raises :class:`PlanCancelled`.

    Parameters
    ----------
    store, plan_id
        Where the plan is kept.
    interval
        Seconds between writes at least.
    clock
        Monotonic seconds (a test's fake clock).
    """

    def __init__(
        self, store: Store, plan_id: str, interval: float = PROGRESS_INTERVAL, clock=time.monotonic
    ):
        self.store, self.plan_id, self.interval, self.clock = store, plan_id, interval, clock
        self.latest: dict[str, Any] | None = None
        self.writes = 0
        self._stage: str | None = None
        self._written = -math.inf

    def __call__(self, progress: dict[str, Any]) -> None:
        if self.plan_id in CANCELLED:
            raise PlanCancelled(self.plan_id)
        self.latest = dict(progress)
        now = self.clock()
        if progress["stage"] != self._stage or now - self._written >= self.interval:
            if not self.store.set_plan_progress(self.plan_id, self.latest):
                raise PlanCancelled(self.plan_id)  # not running: cancelled by another process
            self._stage, self._written = progress["stage"], now
            self.writes += 1


def run_plan(store: Store, settings: Settings, plan_id: str, inputs: PlanInputs) -> str:
    """In the plan pool: queued -> running -> done (its result) or failed (the problem a
    synchronous call would have answered; an unexpected error is logged as 500). The final
    status, ``"cancelled"`` (before it started, or at a progress report), or ``"gone"`` when
    the plan was no longer queued (failed by a restart) or could not be recorded (the store
    closed under it)."""
    try:
        if not store.start_plan(plan_id):
            return "cancelled" if store.plan_status(plan_id) == "cancelled" else "gone"
        writer = ProgressWriter(store, plan_id)
        try:
            result = run_planner(inputs, writer)
        except PlanCancelled:  # the store says cancelled already
            log.info("plan %s: cancelled at %s", plan_id, writer.latest)
            return "cancelled"
        except Exception as error:  # recorded as the plan's error
            if store.closed:
                raise  # the service stopped under the plan (its progress could not be written)
            if not is_client_error(error):  # a bug: its problem says only INTERNAL
                log.exception("plan %s: unexpected error", plan_id)
            store.fail_plan(plan_id, problem_of(error), writer.latest)
            return "failed"
        prune_plans(store, settings)  # first: a plan seen done has pruned the others
        if not store.finish_plan(plan_id, result, writer.latest):  # cancelled after its last report
            return "cancelled"
        return "done"
    except Exception:  # the store itself: nothing can record it; the next startup fails it
        if store.closed:  # the service stopped under a running plan
            log.warning("plan %s: the service stopped before it finished", plan_id)
        else:
            log.exception("plan %s: could not be recorded", plan_id)
        return "gone"
    finally:
        CANCELLED.discard(plan_id)


def owner_lock_path(store: Store, owner: str) -> Path:
    """The file whose flock says the process that runs ``owner``'s plans is alive."""
    return store.directory / "plan-owners" / f"{owner}.lock"


def _lock_owner(store: Store, owner: str) -> Any:
    """The owner's lock, open and held; None when another open file holds it."""
    path = owner_lock_path(store, owner)
    path.parent.mkdir(parents=True, exist_ok=True)
    return try_lock(path)


def claim_owner(store: Store) -> tuple[str, Any]:
    """A new owner id for this process's plans and the open lock that keeps it alive."""
    owner = uuid.uuid4().hex
    return owner, _lock_owner(store, owner)


def release_owner(store: Store, owner: str, lock: Any) -> None:
    """Close the owner's lock and remove its file (its plans are orphans from now on)."""
    if lock is not None:
        lock.close()
    owner_lock_path(store, owner).unlink(missing_ok=True)


def fail_orphaned_plans(store: Store) -> int:
    """Fail the plans left queued or running by a process that is gone (its owner lock is
    free), with :data:`RESTARTED`; the plans of a live process sharing the store are kept.
    The number failed."""
    failed = 0
    for owner in store.unfinished_plan_owners():
        lock = None if owner is None else _lock_owner(store, owner)
        if owner is not None and lock is None:  # held: its process still runs them
            continue
        failed += store.fail_plans_of(owner, RESTARTED)
        if owner is not None:
            release_owner(store, owner, lock)
    return failed


def prune_plans(store: Store, settings: Settings) -> int:
    """Delete the stored plans beyond ``max_plans`` and older than ``plan_retention_days``
    (after each stored plan and at startup); the number deleted."""
    if settings.max_plans is None and settings.plan_retention_days is None:
        return 0
    return store.prune_plans(settings.max_plans, settings.plan_retention_days)


def _ranked(result: dict[str, Any], rank: int) -> dict[str, Any]:
    """The grasp ``top[rank]`` of a plan's result (rank 0: the best, ``grasp``)."""
    return result["top"][rank] if result.get("top") else result["grasp"]


def _drawing_args(
    store: Store, settings: Settings, record: dict[str, Any], frame: str = "O", rank: int = 0
) -> tuple:
    """What ``planner.render`` draws, rebuilt from the stored plan: the object (in the mesh
    file's frame M, upright as the file has it, or in its body frame O: the same mesh,
    ``body_frame(obj, mass=stored mass)``), the hand and the grasp ``top[rank]`` (rank 0:
    the best) in that frame."""
    return _grid_args(store, settings, record, frame, [rank])[0]


def _grid_args(
    store: Store, settings: Settings, record: dict[str, Any], frame: str, ranks: list[int]
) -> list[tuple]:
    """:func:`_drawing_args` of each grasp ``top[rank]`` of ``ranks``, the mesh and the hand
    resolved once."""
    request, result = record["request"], record["result"]
    obj = resolve_mesh(store, settings, request["mesh"])
    hand = resolve_hand(store, request["hand"])
    if frame == "M":
        mesh, X_OF = obj.mesh, np.linalg.inv(np.asarray(result["X_MO"], dtype=float))
    else:
        mesh, X_OF = mesh_in_body_frame(obj, body_frame(obj, mass=result["mass"])), np.eye(4)
    return [_grasp_args(mesh, hand, _ranked(result, rank), X_OF, frame) for rank in ranks]


def _grasp_args(mesh, hand: Hand, grasp: dict[str, Any], X_OF: np.ndarray, frame: str) -> tuple:
    """The positional arguments of ``planner.render`` for one stored grasp in ``frame``
    (``X_OF`` the frame F in O)."""
    contacts = grasp["contacts"]
    X_PF = np.asarray(grasp["X_PO"], dtype=float) @ X_OF
    return (
        mesh,
        hand,
        np.asarray(grasp["q"], dtype=float),
        X_PF,
        np.array([c[f"point_{frame}"] for c in contacts], dtype=float),
        np.array([c[f"normal_{frame}"] for c in contacts], dtype=float),
        np.array([c["mu_e"] for c in contacts], dtype=float),
    )


def _mesh_label(store: Store, reference: str) -> str:
    """How a picture names the mesh: an upload by its file name, else the reference."""
    if is_upload_id(reference):
        stored = store.get_mesh(reference)
        if stored is not None and stored.get("filename"):
            return str(stored["filename"])
    return reference


def _draw(
    store: Store, settings: Settings, record: dict[str, Any], kind: str, frame: str, rank: int
) -> bytes:
    """The PNG (always in M) or the GLB (in ``frame``) of the plan's grasp ``top[rank]``."""
    result, grasp = record["result"], _ranked(record["result"], rank)
    _, suffix = ARTIFACTS[kind]
    with tempfile.TemporaryDirectory(prefix="grasp-plan-") as folder:
        path = Path(folder) / f"grasp{suffix}"
        if kind == "render_png":  # upright, as the user's file stands the object
            args = _drawing_args(store, settings, record, "M", rank)
            mesh = _mesh_label(store, record["request"]["mesh"])
            title = plan_title(result["hand"], mesh, result["task"], grasp["pm"])
            render_png(path, *args, title=f"{title} (frame M)")
        else:
            args = _drawing_args(store, settings, record, frame, rank)
            R = np.asarray(result["X_MO"], dtype=float)[:3, :3] if frame == "M" else None
            overlays = taking_overlays(grasp.get("taking"), grasp["G"], len(grasp["contacts"]), R)
            write_scene(path, grasp_scene(*args, **overlays))
        return path.read_bytes()


def _cached_kind(kind: str, frame: str, rank: int, grid: int | None = None) -> str | None:
    """The store's column caching this drawing: only the default ones (the best grasp; the
    GLB in O) are cached, the others (other ranks, frame M, grids) are drawn on every
    request."""
    default = rank == 0 and grid is None and (kind == "render_png" or frame == "O")
    return kind if default else None


def _draw_grid(store: Store, settings: Settings, record: dict[str, Any], grid: int) -> bytes:
    """The PNG of the plan's ``grid`` best grasps, one panel each, in the mesh file's frame
    M, titled by the plan (never an id) and each panel by its grasp's rank, PM, holdable and
    verified."""
    result = record["result"]
    top = result.get("top") or [result["grasp"]]
    args = _grid_args(store, settings, record, "M", list(range(grid)))
    captions = [grasp_caption(k, g["pm"], g.get("taking")) for k, g in enumerate(top[:grid])]
    mesh = _mesh_label(store, record["request"]["mesh"])
    title = plan_title(result["hand"], mesh, result["task"], None)
    with tempfile.TemporaryDirectory(prefix="grasp-plan-") as folder:
        path = Path(folder) / "grid.png"
        render_grid_png(path, args, titles=captions, title=f"{title} (frame M)")
        return path.read_bytes()


def make_artifact(
    store: Store,
    settings: Settings,
    record: dict[str, Any],
    kind: str,
    frame: str = "O",
    rank: int = 0,
    grid: int | None = None,
) -> bytes:
    """The PNG or GLB of the plan's grasp ``top[rank]`` (the GLB in ``frame``), or the PNG
    of its ``grid`` best grasps, from the store's cache when it is there
    (:func:`_cached_kind`)."""
    column = _cached_kind(kind, frame, rank, grid)
    cached = None if column is None else store.get_plan_artifact(record["id"], column)
    if cached is not None:
        return cached
    if grid is not None:
        content = _draw_grid(store, settings, record, grid)
    else:
        content = _draw(store, settings, record, kind, frame, rank)
    if column is not None:
        store.put_plan_artifact(record["id"], column, content)
    return content


# --------------------------------------------------------------------------------------------
# routes
# --------------------------------------------------------------------------------------------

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
    """A plan not done, as :class:`api.models.PlanStatus` (``error`` only when failed)."""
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
