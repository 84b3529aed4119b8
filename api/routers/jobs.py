"""Jobs: ``POST /v1/jobs`` takes a ``planner.batch`` manifest, checks it whole (422 naming the
item and field) and queues it; the service's job runner (:mod:`api.jobs`) plans its items in a
process pool and records one result line per item, exactly once, across restarts.
``GET /v1/jobs/{id}`` gives the progress, ``/results`` the lines (JSON lines, paged),
``DELETE`` cancels."""

from __future__ import annotations

import uuid
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi import Path as PathParam
from fastapi.responses import JSONResponse, Response

from api.errors import Conflict, NotFound
from api.jobs import job_view, resolve_manifest
from api.models.common import Problem
from api.models.jobs import JobCreated, JobList, JobManifest, JobRecord
from api.settings import SettingsDep
from api.store import Store, StoreDep

router = APIRouter(prefix="/jobs", tags=["jobs"])

NDJSON = "application/x-ndjson"
MAX_PAGE = 1000
"""Result lines (or jobs) in one page at most."""

JobId = Annotated[str, PathParam(max_length=100, description="the id POST /v1/jobs gave")]
Offset = Annotated[int, Query(ge=0, le=2**62, description="lines (or jobs) to skip")]
Limit = Annotated[int, Query(ge=1, le=MAX_PAGE, description="lines (or jobs) at most")]


def _stored(store: Store, job_id: str) -> dict[str, Any]:
    row = store.get_job(job_id)
    if row is None:
        raise NotFound(f"unknown job id {job_id!r}")
    return row


@router.post(
    "",
    operation_id="create_job",
    summary="queue a batch of plans (a planner.batch manifest); 201 with the job's id",
    status_code=201,
    response_model=JobCreated,
    responses={413: {"model": Problem}, 422: {"model": Problem}},
)
def create_job(body: JobManifest, request: Request, store: StoreDep, settings: SettingsDep) -> Any:
    manifest = body.model_dump(exclude_none=True)
    items, refs = resolve_manifest(manifest, store, settings)
    job_id = uuid.uuid4().hex
    store.put_job(job_id, manifest, items, refs)
    request.app.state.jobs.wake()
    return JSONResponse(
        {"id": job_id, "state": "queued", "total": len(items)},
        status_code=201,
        headers={"Location": f"/v1/jobs/{job_id}"},
    )


@router.get("", operation_id="list_jobs", summary="the jobs, oldest first", response_model=JobList)
def list_jobs(store: StoreDep, offset: Offset = 0, limit: Limit = 100) -> Any:
    return {"jobs": [job_view(row) for row in store.list_jobs(offset, limit)]}


@router.get(
    "/{job_id}",
    operation_id="get_job",
    summary="a job's state and progress (done, failed, found, rate, ETA)",
    response_model=JobRecord,
    responses={404: {"model": Problem}},
)
def get_job(job_id: JobId, store: StoreDep) -> Any:
    return job_view(_stored(store, job_id))


@router.get(
    "/{job_id}/results",
    operation_id="get_job_results",
    summary="the recorded result lines, in the order they were recorded (JSON lines, paged)",
    response_class=Response,
    responses={
        200: {
            "content": {
                NDJSON: {"schema": {"type": "string"}},
                "application/json": {
                    "schema": {"type": "array", "items": {"type": "object"}},
                },
            },
            "description": "one line per finished item, "
            '{"key", "item", "ok", "result" | "error", "seconds"} (planner.batch.run_item); '
            "JSON lines, or a JSON array when the request accepts application/json and not "
            "application/x-ndjson",
        },
        404: {"model": Problem},
    },
)
def get_job_results(
    job_id: JobId, request: Request, store: StoreDep, offset: Offset = 0, limit: Limit = 100
) -> Response:
    _stored(store, job_id)
    lines = store.job_results(job_id, offset, limit)
    accept = request.headers.get("accept", "")
    headers = {"Vary": "Accept"}
    if "application/json" in accept and NDJSON not in accept:
        body = "[" + ",".join(lines) + "]"
        return Response(body, media_type="application/json", headers=headers)
    return Response("".join(line + "\n" for line in lines), media_type=NDJSON, headers=headers)


@router.delete(
    "/{job_id}",
    operation_id="cancel_job",
    summary="cancel a job: no new items start; the running ones finish and are recorded",
    response_model=JobRecord,
    responses={404: {"model": Problem}, 409: {"model": Problem}},
)
def cancel_job(job_id: JobId, store: StoreDep) -> Any:
    _stored(store, job_id)
    if not store.cancel_job(job_id):
        state = _stored(store, job_id)["state"]
        raise Conflict(f"job {job_id!r} is {state}; only a queued or running job can be cancelled")
    return job_view(_stored(store, job_id))
