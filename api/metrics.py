"""The service's Prometheus metrics (``/metrics``), with prometheus_client.

Request counts by method, route and status, latency histograms by method and route, and the
gauges of the worker pools labelled ``pool="default"`` and ``pool="plans"``; the ASGI middleware
that counts the requests.

One process keeps its metrics in memory. Several processes of one server
(``grasp-planner serve --processes N``) report their totals instead: the supervisor gives
them a fresh folder of their own (:func:`server_directory`) in ``PROMETHEUS_MULTIPROC_DIR``,
read by prometheus_client as it is imported, so each process writes its values into files
there and ``/metrics``, whichever process answers, sums them (prometheus_client's
multiprocess mode). Counters and histograms keep the counts of processes that have exited;
the pool gauges add up the live processes only (``livesum``). The supervisor removes the folder
when it stops; when it was killed, its processes remove it as they stop
(:func:`leave_directory`).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest
from prometheus_client.multiprocess import MultiProcessCollector, mark_process_dead
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from api.pool import WorkerPool

__all__ = [
    "MULTIPROCESS_VARIABLE",
    "Metrics",
    "MetricsMiddleware",
    "leave_directory",
    "process_gone",
    "route_template",
    "server_directory",
]

MULTIPROCESS_VARIABLE = "PROMETHEUS_MULTIPROC_DIR"
"""prometheus_client's variable: the folder of the processes' metric files."""
PREFIX = "/v1"
BUCKETS = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0)
CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"


class _Own:
    """A collector of metrics registered nowhere else (each app has its own), without the
    ``_created`` samples: one process then exposes what several do."""

    def __init__(self, metrics: tuple[Counter | Gauge | Histogram, ...]):
        self._metrics = metrics

    def collect(self):
        for metric in self._metrics:
            for family in metric.collect():
                family.samples = [s for s in family.samples if not s.name.endswith("_created")]
                yield family


class Metrics:
    """The app's metrics; those of all the server's processes when ``PROMETHEUS_MULTIPROC_DIR``
    was set before this process imported prometheus_client."""

    def __init__(self) -> None:
        # registered nowhere: each app has metrics of its own
        self.requests = Counter(
            "grasp_planner_requests_total",
            "HTTP requests by method, route and status.",
            ("method", "route", "status"),
            registry=None,
        )
        self.durations = Histogram(
            "grasp_planner_request_duration_seconds",
            "Request latency.",
            ("method", "route"),
            buckets=BUCKETS,
            registry=None,
        )

        def pool_gauge(name: str, text: str) -> Gauge:  # summed over the live processes
            return Gauge(name, text, ("pool",), multiprocess_mode="livesum", registry=None)

        self.running = pool_gauge("grasp_planner_pool_running", "Jobs running, by worker pool.")
        self.queue_depth = pool_gauge(
            "grasp_planner_pool_queue_depth", "Jobs waiting, by worker pool."
        )
        self.capacity = pool_gauge(
            "grasp_planner_pool_capacity", "Workers plus queue slots, by worker pool."
        )
        self.rejected = Counter(
            "grasp_planner_pool_rejected_total",
            "Jobs refused with 429, by worker pool.",
            ("pool",),
            registry=None,
        )
        self.registry = CollectorRegistry(auto_describe=False)
        self.directory = os.environ.get(MULTIPROCESS_VARIABLE) or None
        if self.directory is None:
            mine = (self.requests, self.durations, self.running, self.queue_depth)
            self.registry.register(_Own((*mine, self.capacity, self.rejected)))
        else:
            MultiProcessCollector(self.registry, path=self.directory)

    def count(self, method: str, route: str, status: int) -> None:
        """One request answered ``status``."""
        self.requests.labels(method, route, str(status)).inc()

    def took(self, method: str, route: str, seconds: float) -> None:
        """A request took ``seconds``."""
        self.durations.labels(method, route).observe(seconds)

    def watch(self, pool: WorkerPool) -> None:
        """Keep the gauges of ``pool`` (labelled by its name) as it changes."""
        running = self.running.labels(pool.name)
        queued = self.queue_depth.labels(pool.name)
        rejected = self.rejected.labels(pool.name)
        self.capacity.labels(pool.name).set(pool.capacity)

        def changed(refused: bool) -> None:
            running.set(pool.running)
            queued.set(pool.queued)
            if refused:
                rejected.inc()

        changed(False)
        pool.listener = changed

    def render(self) -> str:
        """The Prometheus text format (version 0.0.4)."""
        return generate_latest(self.registry).decode()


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
    """Pure ASGI: counts each HTTP request under its route template and status as its answer
    starts (so a client that has an answer finds it counted), and times it to its end."""

    def __init__(self, app: ASGIApp, metrics: Metrics):
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        counted = False

        async def send_wrapper(message: Message) -> None:
            nonlocal counted
            if message["type"] == "http.response.start" and not counted:
                self.metrics.count(scope["method"], route_template(scope), message["status"])
                counted = True
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            route = route_template(scope)
            if not counted:  # an error the server's outermost layer answers with a 500
                self.metrics.count(scope["method"], route, 500)
            self.metrics.took(scope["method"], route, time.perf_counter() - start)


@contextmanager
def server_directory() -> Iterator[str]:
    """A fresh folder for the metric files of one server's processes, in
    ``PROMETHEUS_MULTIPROC_DIR`` for the processes started inside the block (they inherit the
    environment); removed, and the variable restored, after it."""
    directory = tempfile.mkdtemp(prefix="grasp-planner-metrics-")
    saved = os.environ.get(MULTIPROCESS_VARIABLE)
    os.environ[MULTIPROCESS_VARIABLE] = directory
    try:
        yield directory
    finally:
        if saved is None:
            os.environ.pop(MULTIPROCESS_VARIABLE, None)
        else:
            os.environ[MULTIPROCESS_VARIABLE] = saved
        shutil.rmtree(directory, ignore_errors=True)


def process_gone(directory: str, pid: int) -> None:
    """Drop the live gauges of the server process ``pid`` that has exited (its counts stay)."""
    mark_process_dead(pid, directory)


def leave_directory() -> None:
    """For a server process whose supervisor was killed (nothing else removes the folder):
    remove this process's metric files, and the folder once it is empty (the last to go)."""
    directory = os.environ.get(MULTIPROCESS_VARIABLE)
    if not directory:
        return
    for path in Path(directory).glob(f"*_{os.getpid()}.db"):
        path.unlink(missing_ok=True)
    try:
        os.rmdir(directory)
    except OSError:  # another process's files are still there, or it is gone already
        pass
