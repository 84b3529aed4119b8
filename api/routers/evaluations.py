"""POST /v1/evaluations: every measure of one grasp (``planner.evaluate.evaluate_grasp``)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from api.models import EvaluationRequest, EvaluationResult, Problem
from api.pool import PoolDep
from api.settings import SettingsDep
from api.store import StoreDep
from planner.evaluate import evaluate_grasp
from planner.serialize import jsonable

router = APIRouter(prefix="/evaluations", tags=["evaluations"])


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
        raise ValueError(
            f"contacts: at most {settings.max_contacts} contacts, got {len(body.contacts)}"
        )
    data = body.to_planner()
    if isinstance(body.task, str):
        custom = store.get_task(body.task)
        if custom is not None:
            data["task"] = custom
    result = jsonable(await pool.run(evaluate_grasp, data))
    # evaluate_grasp's ``d`` is ``dimension`` here: a property named ``d`` breaks the clients
    # openapi-python-client generates (it shadows the ``d`` of their ``from_dict``)
    return {"dimension": result.pop("d"), **result}
