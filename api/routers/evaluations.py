"""POST /v1/evaluations: every measure of one grasp (``planner.evaluate.evaluate_grasp``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from fastapi import APIRouter

from api.models import EvaluationRequest, EvaluationResult, Problem
from api.pool import PoolDep
from api.settings import SettingsDep
from api.store import StoreDep
from planner.evaluate import evaluate_grasp

router = APIRouter(prefix="/evaluations", tags=["evaluations"])


def jsonable(value: Any) -> Any:
    """Plain JSON types; non-finite floats become None (JSON has no NaN or infinity)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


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
    return jsonable(await pool.run(evaluate_grasp, data))
