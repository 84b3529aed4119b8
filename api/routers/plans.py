"""Plans: ``POST /v1/plans`` runs ``planner.plan.plan`` in the worker pool and stores the
request and ``PlanResult.to_dict()``; the best grasp is drawn (PNG) or exported (GLB) on
request by ``planner.render``, from the stored grasp, and the bytes are cached in the store.

Only references reach the planner: an uploaded mesh id, ``sample:<name>`` or ``ycb:<id>``;
a built-in hand name or an uploaded hand id; a library or custom task id. A file path is
refused by the request model (422), so no request makes the server read one of its files.
"""

from __future__ import annotations

import tempfile
import uuid
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import JSONResponse, Response

from api.errors import Conflict, NotFound
from api.models import PlanRecord, PlanRequest, Problem
from api.pool import PoolDep
from api.settings import Settings, SettingsDep
from api.store import Store, StoreDep
from planner.geometry.body import body_frame, mesh_in_body_frame
from planner.geometry.mesh import MeshError, ObjectMesh, load_mesh, mesh_from_bytes
from planner.hands.description import HandError, builtin_hands, hand_from_dict, load_hand
from planner.hands.model import Hand
from planner.plan import PlanOptions, plan
from planner.render import grasp_scene, render_png, write_scene
from planner.tasks import Task, TaskError, task_from_dict, task_library

router = APIRouter(prefix="/plans", tags=["plans"])

PNG = "image/png"
GLB = "model/gltf-binary"
ARTIFACTS = {"render_png": (PNG, ".png"), "scene_glb": (GLB, ".glb")}


# --------------------------------------------------------------------------------------------
# references -> planner objects (lookups only)
# --------------------------------------------------------------------------------------------


def resolve_mesh(store: Store, settings: Settings, reference: str) -> ObjectMesh:
    """The object of an uploaded mesh id, ``sample:<name>`` or ``ycb:<id>``."""
    if reference.startswith(("sample:", "ycb:")):
        try:
            return load_mesh(reference, max_faces=settings.max_faces)
        except MeshError as exc:
            raise MeshError(f"mesh: {exc}") from None
    record = store.get_mesh(reference)
    content = None if record is None else store.get_mesh_content(reference)
    if record is None or content is None:
        raise MeshError(f"mesh: unknown mesh id {reference!r}; upload it with POST /v1/meshes")
    return mesh_from_bytes(
        content, record["format"], reference, scale=record["scale"], max_faces=settings.max_faces
    )


def resolve_hand(store: Store, reference: str) -> Hand:
    """A built-in hand by name, or an uploaded hand by id (never a file)."""
    if reference in builtin_hands():
        return load_hand(reference)
    description = store.get_hand_description(reference)
    if description is None:
        raise HandError(
            f"hand: unknown hand {reference!r}; built-in: {', '.join(builtin_hands())}; "
            "GET /v1/hands lists the uploaded ones"
        )
    return hand_from_dict(description, f"hand {reference}")


def resolve_task(store: Store, reference: str | None) -> Task | None:
    """A library task, a stored custom task, or None."""
    if reference is None:
        return None
    library = task_library()
    if reference in library:
        return library[reference]
    entry = store.get_task(reference)
    if entry is None:
        raise TaskError(f"task: unknown task id {reference!r}; GET /v1/tasks lists them")
    return task_from_dict(entry, source="store")


def check_limits(request: PlanRequest, settings: Settings) -> None:
    """The limits that depend on the settings (the fixed ones are in the model)."""
    options = request.options
    if options.time_budget > settings.max_plan_seconds:
        raise ValueError(
            f"options.time_budget: at most {settings.max_plan_seconds:g} s on this server "
            f"(GRASP_PLANNER_MAX_PLAN_SECONDS), got {options.time_budget:g}"
        )
    if options.candidates > settings.max_plan_candidates:
        raise ValueError(
            f"options.candidates: at most {settings.max_plan_candidates} on this server "
            f"(GRASP_PLANNER_MAX_PLAN_CANDIDATES), got {options.candidates}"
        )


# --------------------------------------------------------------------------------------------
# jobs for the pool
# --------------------------------------------------------------------------------------------


def make_plan(store: Store, settings: Settings, request: PlanRequest) -> dict[str, Any]:
    """Resolve, plan, store; the stored record (``{id, request, **result}``)."""
    obj = resolve_mesh(store, settings, request.mesh)
    hand = resolve_hand(store, request.hand)
    task = resolve_task(store, request.task)
    result = plan(obj, hand, task, PlanOptions(**request.options.model_dump())).to_dict()
    # the planner names the source of its cached object model, which is the first mesh of
    # the same geometry it prepared (an upload of sample:box's STL reports "sample:box")
    result["mesh"] = request.mesh
    plan_id = uuid.uuid4().hex
    data = request.model_dump()
    store.put_plan(plan_id, data, result)
    return {"id": plan_id, "request": data, **result}


def _drawing_args(store: Store, settings: Settings, record: dict[str, Any]) -> tuple:
    """What ``planner.render`` draws, rebuilt from the stored plan: the object in its body
    frame (same mesh, ``body_frame(obj, mass=stored mass)``), the hand and the best grasp."""
    request, result = record["request"], record["result"]
    obj = resolve_mesh(store, settings, request["mesh"])
    mesh_O = mesh_in_body_frame(obj, body_frame(obj, mass=result["mass"]))
    hand = resolve_hand(store, request["hand"])
    grasp = result["grasp"]
    contacts = grasp["contacts"]
    return (
        mesh_O,
        hand,
        np.asarray(grasp["q"], dtype=float),
        np.asarray(grasp["X_PO"], dtype=float),
        np.array([c["point_O"] for c in contacts], dtype=float),
        np.array([c["normal_O"] for c in contacts], dtype=float),
        np.array([c["mu_e"] for c in contacts], dtype=float),
    )


def make_artifact(store: Store, settings: Settings, record: dict[str, Any], kind: str) -> bytes:
    """The PNG or GLB of the plan's best grasp, cached in the store."""
    cached = store.get_plan_artifact(record["id"], kind)
    if cached is not None:
        return cached
    args = _drawing_args(store, settings, record)
    _, suffix = ARTIFACTS[kind]
    with tempfile.TemporaryDirectory(prefix="grasp-plan-") as folder:
        path = Path(folder) / f"grasp{suffix}"
        if kind == "render_png":
            result = record["result"]
            title = (
                f"{result['hand']} on {result['mesh']}, task {result['task']}: "
                f"PM = {result['grasp']['pm']:.4g}"
            )
            render_png(path, *args, title=title)
        else:
            write_scene(path, grasp_scene(*args))
        content = path.read_bytes()
    store.put_plan_artifact(record["id"], kind, content)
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


@router.post(
    "",
    operation_id="create_plan",
    summary="plan a grasp for a mesh, a hand and a task (planner.plan.plan)",
    status_code=201,
    response_model=PlanRecord,
    responses={422: {"model": Problem}, 429: {"model": Problem}},
)
async def create_plan(
    body: PlanRequest, pool: PoolDep, store: StoreDep, settings: SettingsDep
) -> Any:
    check_limits(body, settings)
    record = await pool.run(make_plan, store, settings, body)
    return JSONResponse(record, status_code=201)


@router.get(
    "/{plan_id}",
    operation_id="get_plan",
    summary="a stored plan",
    response_model=PlanRecord,
    responses={404: {"model": Problem}},
)
def get_plan(plan_id: PlanId, store: StoreDep) -> Any:
    record = _stored(store, plan_id)
    return JSONResponse({"id": record["id"], "request": record["request"], **record["result"]})


async def _artifact(
    plan_id: str, kind: str, pool: PoolDep, store: StoreDep, settings: SettingsDep
) -> Response:
    record = _stored(store, plan_id)
    media_type, _ = ARTIFACTS[kind]
    if not record["result"]["found"]:
        raise Conflict(
            f"plan {plan_id!r} found no grasp ({record['result']['reason']}); "
            "there is nothing to draw"
        )
    cached = store.get_plan_artifact(plan_id, kind)
    if cached is None:
        cached = await pool.run(make_artifact, store, settings, record, kind)
    return Response(cached, media_type=media_type)


ARTIFACT_RESPONSES: dict[int | str, dict[str, Any]] = {
    404: {"model": Problem, "description": "unknown plan id"},
    409: {"model": Problem, "description": "the plan found no grasp"},
    429: {"model": Problem},
}


@router.get(
    "/{plan_id}/render.png",
    operation_id="get_plan_render",
    summary="the best grasp drawn as a PNG (mesh, fingers, contacts, friction cones)",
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
    plan_id: PlanId, pool: PoolDep, store: StoreDep, settings: SettingsDep
) -> Response:
    return await _artifact(plan_id, "render_png", pool, store, settings)


@router.get(
    "/{plan_id}/scene.glb",
    operation_id="get_plan_scene",
    summary="the best grasp as a binary glTF scene (GLB), in the object frame O",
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
    plan_id: PlanId, pool: PoolDep, store: StoreDep, settings: SettingsDep
) -> Response:
    return await _artifact(plan_id, "scene_glb", pool, store, settings)
