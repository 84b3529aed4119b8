"""Liveness, readiness and metrics (not under /v1; no API key): ``/healthz``, ``/readyz``
and ``/metrics`` with its collector (request counts, latency histograms, the gauges of both
worker pools labelled ``pool="default"`` and ``pool="plans"``, in the Prometheus text format)
and the ASGI middleware that feeds it."""

from __future__ import annotations

import threading
import time
from collections import defaultdict

from fastapi import APIRouter, Request
from fastapi.responses import PlainTextResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from api.errors import problem_response
from api.pool import WorkerPool
from api.store import StoreDep

__all__ = ["Metrics", "MetricsMiddleware", "router"]

router = APIRouter(tags=["health"])

PREFIX = "/v1"
BUCKETS = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0)


def _label(value: str) -> str:
    return value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")


class Metrics:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.requests: dict[tuple[str, str, int], int] = defaultdict(int)
        self.buckets: dict[tuple[str, str], list[int]] = {}
        self.sums: dict[tuple[str, str], float] = defaultdict(float)
        self.counts: dict[tuple[str, str], int] = defaultdict(int)

    def observe(self, method: str, route: str, status: int, seconds: float) -> None:
        key = (method, route)
        with self._lock:
            self.requests[(method, route, status)] += 1
            counts = self.buckets.setdefault(key, [0] * len(BUCKETS))
            for i, bound in enumerate(BUCKETS):
                if seconds <= bound:
                    counts[i] += 1
            self.sums[key] += seconds
            self.counts[key] += 1

    def render(self, *pools: WorkerPool) -> str:
        """The Prometheus text: requests, latencies and the gauges of ``pools`` (by name)."""
        lines = [
            "# HELP grasp_planner_requests_total HTTP requests by method, route and status.",
            "# TYPE grasp_planner_requests_total counter",
        ]
        with self._lock:
            for (method, route, status), n in sorted(self.requests.items()):
                lines.append(
                    f'grasp_planner_requests_total{{method="{method}",route="{_label(route)}",'
                    f'status="{status}"}} {n}'
                )
            lines += [
                "# HELP grasp_planner_request_duration_seconds Request latency.",
                "# TYPE grasp_planner_request_duration_seconds histogram",
            ]
            for (method, route), counts in sorted(self.buckets.items()):
                labels = f'method="{method}",route="{_label(route)}"'
                for bound, n in zip(BUCKETS, counts, strict=True):
                    name = "grasp_planner_request_duration_seconds_bucket"
                    lines.append(f'{name}{{{labels},le="{bound}"}} {n}')
                total = self.counts[(method, route)]
                lines += [
                    f'grasp_planner_request_duration_seconds_bucket{{{labels},le="+Inf"}} {total}',
                    f"grasp_planner_request_duration_seconds_sum{{{labels}}} "
                    f"{self.sums[(method, route)]:.6f}",
                    f"grasp_planner_request_duration_seconds_count{{{labels}}} {total}",
                ]
        lines += _pool_lines(pools)
        return "\n".join(lines) + "\n"


POOL_METRICS = (
    ("running", "gauge", "Jobs running, by worker pool.", lambda p: p.running),
    ("queue_depth", "gauge", "Jobs waiting, by worker pool.", lambda p: p.queued),
    ("capacity", "gauge", "Workers plus queue slots, by worker pool.", lambda p: p.capacity),
    ("rejected_total", "counter", "Jobs refused with 429, by worker pool.", lambda p: p.rejected),
)
"""``grasp_planner_pool_<name>``: type, help and value of each pool metric."""


def _pool_lines(pools: tuple[WorkerPool, ...]) -> list[str]:
    """Each pool metric once (HELP, TYPE), then one sample per pool, labelled by its name."""
    lines = []
    for name, kind, text, value in POOL_METRICS:
        metric = f"grasp_planner_pool_{name}"
        lines += [f"# HELP {metric} {text}", f"# TYPE {metric} {kind}"]
        lines += [f'{metric}{{pool="{_label(p.name)}"}} {value(p)}' for p in pools]
    return lines


def route_template(scope: Scope) -> str:
    """The matched route's template with its prefix (``/v1/meshes/{mesh_id}``), else
    ``unmatched``, so that the label set stays small."""
    context = scope.get("effective_route_context") or scope.get("route")
    template = getattr(context, "path", None)
    if not template:
        return "unmatched"
    # routers included under a prefix may report their own path only
    if scope["path"].startswith(PREFIX + "/") and not template.startswith(PREFIX + "/"):
        template = PREFIX + template
    return template


class MetricsMiddleware:
    """Pure ASGI: times each HTTP request and records it under its route template."""

    def __init__(self, app: ASGIApp, metrics: Metrics):
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = 500

        async def send_wrapper(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            path = route_template(scope)
            self.metrics.observe(scope["method"], path, status, time.perf_counter() - start)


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
    state = request.app.state
    text = state.metrics.render(state.pool, state.plan_pool)
    return PlainTextResponse(text, media_type="text/plain; version=0.0.4; charset=utf-8")
