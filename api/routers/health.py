"""Liveness, readiness and metrics (not under /v1; no API key): ``/healthz``, ``/readyz``
and ``/metrics`` (request counts, latency histograms, the gauges of both worker pools
labelled ``pool="default"`` and ``pool="plans"``, in the Prometheus text format; the totals of
all the server's processes: :mod:`api.metrics`)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import PlainTextResponse

from api.errors import problem_response
from api.metrics import CONTENT_TYPE
from api.store import StoreDep

__all__ = ["router"]

router = APIRouter(tags=["health"])


@router.get("/healthz", operation_id="healthz", summary="liveness")
def healthz() -> dict[str, str]:
    return {"status": "ok"}


@router.get("/readyz", operation_id="readyz", summary="readiness: the store answers")
def readyz(request: Request, store: StoreDep):
    if not store.ping():
        return problem_response(request, 503, "the store does not answer")
    return {"status": "ready"}


@router.get(
    "/metrics",
    operation_id="metrics",
    summary="Prometheus text format",
    response_class=PlainTextResponse,
)
def metrics(request: Request) -> PlainTextResponse:
    return PlainTextResponse(request.app.state.metrics.render(), media_type=CONTENT_TYPE)
