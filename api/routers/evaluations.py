"""POST /v1/evaluations: every measure of one grasp (``planner.evaluate.evaluate_grasp``)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from api.models.common import Problem
from api.models.evaluations import EvaluationRequest, EvaluationResult
from api.pool import PoolDep
from api.resolve import resolve_hand
from api.settings import SettingsDep
from api.store import Store, StoreDep
from planner.errors import InputError
from planner.evaluate import DIMENSION_ALIAS, evaluate_grasp
from planner.serialize import jsonable
from planner.tasks import task_library

router = APIRouter(prefix="/evaluations", tags=["evaluations"])


def _evaluate(store: Store, data: dict[str, Any]) -> dict[str, Any]:
    """In the pool: a custom task id replaced by its stored entry (the SQLite read stays off
    the event loop; library ids go to the planner as they are), a posture's hand resolved
    (:func:`api.resolve.resolve_hand`: built-in, uploaded or inline, never a file), then
    ``evaluate_grasp``."""
    task = data.get("task")
    if isinstance(task, str) and task not in task_library():
        custom = store.get_task(task)
        if custom is not None:
            data["task"] = custom
    posture = data.get("posture")
    if posture is not None:
        posture["hand"] = resolve_hand(store, posture["hand"], "posture.hand")
    return jsonable(evaluate_grasp(data))


@router.post(
    "",
    operation_id="evaluate_grasp",
    summary="evaluate one grasp",
    response_model=EvaluationResult,
    response_model_exclude_unset=True,
    responses={422: {"model": Problem}, 429: {"model": Problem}},
)
async def evaluate(
    body: EvaluationRequest,
    pool: PoolDep,
    store: StoreDep,
    settings: SettingsDep,
) -> dict[str, Any]:
    if len(body.contacts) > settings.max_contacts:
        raise InputError(
            f"contacts: at most {settings.max_contacts} contacts, got {len(body.contacts)}"
        )
    result = await pool.run(_evaluate, store, body.to_planner())
    result.pop(DIMENSION_ALIAS)  # a property named ``d`` breaks generated clients
    return result
