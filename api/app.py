"""The FastAPI application: ``create_app(settings)``; ``uvicorn api.app:create_app --factory``."""

from __future__ import annotations

import asyncio
import json
import logging
from contextlib import asynccontextmanager
from http import HTTPStatus
from typing import IO, Any

from fastapi import APIRouter, Depends, FastAPI
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from api.affinity import available_cores, claim_core, pin_thread
from api.docs import install_docs
from api.errors import PROBLEM_JSON, install_error_handlers, require_api_key
from api.jobs import JobRunner
from api.metrics import Metrics, MetricsMiddleware
from api.plan_runner import claim_owner, fail_orphaned_plans, prune_plans, release_owner
from api.pool import WorkerPool
from api.routers import evaluations, hands, health, jobs, meshes, plans, tasks
from api.settings import Settings, setting_warnings, store_line
from api.store import Store
from api.web import install_web

__all__ = ["create_app"]

log = logging.getLogger("api")


class BodyLimitMiddleware:
    """413 problem+json for a request body over the limit: at once when Content-Length says
    so; a body without Content-Length (chunked) is read up to the limit, then replayed."""

    def __init__(self, app: ASGIApp, limit: int):
        self.app = app
        self.limit = limit

    async def _reject(self, scope: Scope, send: Send) -> None:
        body = json.dumps(
            {
                "type": "about:blank",
                "title": HTTPStatus(413).phrase,
                "status": 413,
                "detail": f"the request body exceeds {self.limit} bytes",
                "instance": scope.get("path", ""),
            }
        ).encode()
        headers = [
            (b"content-type", PROBLEM_JSON.encode()),
            (b"content-length", str(len(body)).encode()),
        ]
        await send({"type": "http.response.start", "status": 413, "headers": headers})
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = dict(scope.get("headers", [])).get(b"content-length")
        if length is not None:
            if not length.isdigit() or int(length) > self.limit:
                await self._reject(scope, send)
                return
            await self.app(scope, receive, send)
            return
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] != "http.request":  # disconnected
                return
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            if size > self.limit:
                await self._reject(scope, send)
                return
            if not message.get("more_body", False):
                break
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": b"".join(chunks), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


UNAUTHORIZED = "missing or wrong X-API-Key header (only when the server sets GRASP_PLANNER_API_KEY)"
"""The 401 every ``/v1`` operation may answer (:func:`api.errors.require_api_key`)."""
BODY_ERRORS = {
    "400": "the body could not be parsed (not UTF-8, or broken multipart framing)",
    "413": "the request body exceeds MAX_UPLOAD_BYTES (and 64 KiB of framing)",
}
"""Answers to a request with a body that FastAPI or :class:`BodyLimitMiddleware` give before
the route runs."""
PROBLEM_SCHEMAS = ("#/components/schemas/Problem", "#/components/schemas/HTTPValidationError")


def _problem_media_types(schema: dict[str, Any]) -> dict[str, Any]:
    """Declare every error response as served: ``application/problem+json`` with the Problem
    schema. FastAPI declares a response ``model`` as ``application/json`` and the request
    validation errors (422) as its own ``HTTPValidationError``; both are problem+json here
    (:mod:`api.errors`). Operations with a body also declare :data:`BODY_ERRORS`, and those
    under ``/v1`` the 401 of the optional API key."""
    problem = {PROBLEM_JSON: {"schema": {"$ref": PROBLEM_SCHEMAS[0]}}}
    for path, operations in schema.get("paths", {}).items():
        for operation in operations.values():
            responses = operation.setdefault("responses", {})
            if path.startswith("/v1/"):
                responses.setdefault("401", {"description": UNAUTHORIZED, "content": problem})
            if "requestBody" in operation:  # answered before the route runs
                for status, description in BODY_ERRORS.items():
                    responses.setdefault(status, {"description": description, "content": problem})
            for response in responses.values():
                json_body = response.get("content", {}).get("application/json", {})
                if json_body.get("schema", {}).get("$ref") in PROBLEM_SCHEMAS:
                    response["content"] = problem
    components = schema.get("components", {}).get("schemas", {})
    if "HTTPValidationError" in components and "HTTPValidationError" not in json.dumps(
        schema.get("paths", {})
    ):
        del components["HTTPValidationError"]
        components.pop("ValidationError", None)
    return schema


def _environment_settings() -> Settings:
    """The settings read from the environment, the variables nothing reads and the store's
    folder logged."""
    for warning in setting_warnings():
        log.warning(warning)
    settings = Settings()
    log.info(store_line(settings))
    return settings


async def _started(
    app: FastAPI, settings: Settings, everywhere: frozenset[int]
) -> tuple[int, IO] | None:
    """The core the event loop is pinned to and the open lock file that claims it (None
    without ``pin_cpu``, or with no core free), once the lifespan's start is done: the
    orphaned plans failed, the old ones pruned, the job runner started."""
    # plans a stopped (or killed) process left queued or running: failed, never stuck
    await asyncio.to_thread(fail_orphaned_plans, app.state.store)
    # the retention settings may have changed since the last run
    await asyncio.to_thread(prune_plans, app.state.store, settings)
    # the job runner: resumes the jobs a stopped (or killed) server left queued or running
    app.state.jobs.start()  # before the pinning below: its thread keeps every core
    claim = claim_core(settings.storage_dir, everywhere) if settings.pin_cpu else None
    if claim is not None:
        app.state.cores = frozenset({claim[0]})
        pin_thread(app.state.cores)  # the event loop; the default pool's threads follow
    return claim


async def _stopped(app: FastAPI, claim: tuple[int, IO] | None) -> None:
    """Stop the job runner and the pools, release the plan owner, close the store and the
    core's claim: the lifespan's end."""
    await asyncio.to_thread(app.state.jobs.stop)  # the running items are recorded first
    app.state.pool.shutdown()
    app.state.plan_pool.shutdown()  # the plans it still runs are failed at the next start
    release_owner(app.state.store, app.state.plan_owner, app.state.plan_owner_lock)
    app.state.store.close()
    if claim is not None:
        claim[1].close()


def _default_pool(app: FastAPI, settings: Settings) -> WorkerPool:
    """The default worker pool, its threads pinned to the app's cores."""
    return WorkerPool(
        settings.workers,
        settings.queue_limit,
        settings.retry_after,
        initializer=lambda: pin_thread(app.state.cores),
    )


def _plan_pool(settings: Settings, everywhere: frozenset[int]) -> WorkerPool:
    """The plans' worker pool, its threads on every core."""
    return WorkerPool(
        settings.plan_workers,
        settings.plan_queue_limit,
        settings.retry_after,
        name="plans",
        busy="the planner is busy ({capacity} plans running or queued)",
        initializer=lambda: pin_thread(everywhere),  # started from the pinned event loop
    )


def _pool_metrics(pool: WorkerPool, plan_pool: WorkerPool) -> Metrics:
    """The service's metrics, watching both worker pools."""
    metrics = Metrics()
    metrics.watch(pool)
    metrics.watch(plan_pool)
    return metrics


def _include_routers(app: FastAPI) -> None:
    """Route the ``/v1`` operations (behind the optional API key), the health checks, the
    docs and the web pages."""
    v1 = APIRouter(prefix="/v1", dependencies=[Depends(require_api_key)])
    for module in (evaluations, meshes, tasks, hands, plans, jobs):
        v1.include_router(module.router)
    app.include_router(v1)
    app.include_router(health.router)
    install_docs(app)
    install_web(app)


def _install_openapi(app: FastAPI) -> None:
    """Serve FastAPI's OpenAPI schema with the error responses as served
    (:func:`_problem_media_types`), built once."""
    default_openapi = app.openapi

    def openapi() -> dict[str, Any]:
        schema = app.openapi_schema
        if schema is None:
            schema = default_openapi()  # FastAPI's, which keeps it as app.openapi_schema
            _problem_media_types(schema)
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def create_app(settings: Settings | None = None) -> FastAPI:
    """The service, with its own store, worker pools (default and plans) and metrics.

    Without ``settings`` (``uvicorn api.app:create_app --factory``) they are read from the
    environment, and the variables nothing reads and the store's folder are logged."""
    if settings is None:
        settings = _environment_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        claim = await _started(app, settings, everywhere)
        yield
        await _stopped(app, claim)

    app = FastAPI(
        title="grasp-planner",
        version="0.1.0",
        description="Task-oriented grasp evaluation after Li, Hsu & Sastry (1987).",
        lifespan=lifespan,
        docs_url=None,  # api.docs serves them with their assets: no CDN
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.store = Store(settings.storage_dir)
    # the plans this process runs are marked with its owner id, alive while its lock is held
    app.state.plan_owner, app.state.plan_owner_lock = claim_owner(app.state.store)
    everywhere = available_cores()
    app.state.cores = everywhere  # one core once the lifespan claims it (api.affinity)
    app.state.pool = _default_pool(app, settings)
    app.state.plan_pool = _plan_pool(settings, everywhere)
    app.state.metrics = _pool_metrics(app.state.pool, app.state.plan_pool)
    app.state.jobs = JobRunner(app.state.store, settings)
    install_error_handlers(app)
    _include_routers(app)
    _install_openapi(app)

    # multipart framing adds a little to the file itself
    app.add_middleware(BodyLimitMiddleware, limit=settings.max_upload_bytes + 64 * 1024)
    app.add_middleware(MetricsMiddleware, metrics=app.state.metrics)
    return app


app: FastAPI  # not bound here: built by __getattr__ on first access


def __getattr__(name: str) -> Any:
    """``api.app.app``: an application built on first access (``uvicorn api.app:app``)."""
    if name == "app":
        global app
        app = create_app()
        return app
    raise AttributeError(name)
