"""Errors at the edge: domain errors mapped to HTTP codes by one table, all as RFC 9457
problem+json (``type``, ``title``, ``status``, ``detail``, ``instance``).

Only the core's :class:`planner.errors.PlannerError` family (by :data:`STATUS_OF`) and the web
layer's own :class:`ApiError` are the client's errors (4xx, their message as ``detail``);
request validation is pydantic's 422. Any other exception, a bare ``ValueError`` from numpy
as much as a ``KeyError``, is a bug: it is logged with its traceback and answered 500 with
:data:`INTERNAL` as ``detail``, nothing of the exception itself."""

from __future__ import annotations

import logging
import secrets
from http import HTTPStatus
from typing import Annotated, Any

from fastapi import Depends, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.security import APIKeyHeader
from starlette.exceptions import HTTPException as StarletteHTTPException

from planner.batch import ManifestError
from planner.errors import PlannerError
from planner.geometry.mesh import MeshError
from planner.hands.description import HandError
from planner.hands.importing import HandImportError
from planner.tasks import TaskError

__all__ = [
    "PROBLEM_JSON",
    "ApiError",
    "Conflict",
    "InvalidArchive",
    "NotFound",
    "PayloadTooLarge",
    "PoolFull",
    "Unauthorized",
    "UnsupportedMediaType",
    "install_error_handlers",
    "is_client_error",
    "problem_of",
    "problem_response",
    "require_api_key",
]

log = logging.getLogger("api")

PROBLEM_JSON = "application/problem+json"


class ApiError(Exception):
    """An error of the web layer itself, with its HTTP status."""

    status = 400
    title: str | None = None
    """None: the status phrase (and the problem type ``about:blank``)."""

    def __init__(self, detail: str, headers: dict[str, str] | None = None):
        super().__init__(detail)
        self.detail = detail
        self.headers = headers or {}


class NotFound(ApiError):
    status = 404


class Conflict(ApiError):
    status = 409


class PayloadTooLarge(ApiError):
    status = 413


class Unauthorized(ApiError):
    status = 401


class UnsupportedMediaType(ApiError):
    status = 415


class InvalidArchive(ApiError):
    """An upload archive that is well formed enough to read but not acceptable (unsafe or
    unreadable members)."""

    status = 422
    title = "Invalid archive"


class PoolFull(ApiError):
    """A worker pool (the default one or the plans') and its queue are full; retry after
    ``retry_after`` seconds."""

    status = 429

    def __init__(self, detail: str, retry_after: int):
        super().__init__(detail, {"Retry-After": str(retry_after)})


PROBLEM_TYPE = "tag:grasp-planner,2026:{}"
"""Problem types of this service (RFC 9457 3.1.1: tag URIs, not meant to be dereferenced);
errors that are just their HTTP status use ``about:blank`` and the status phrase as title."""

# The one table: domain error (the PlannerError family of planner) -> (HTTP status, title).
# Looked up along the exception's MRO, so the most specific entry wins.
STATUS_OF: dict[type[BaseException], tuple[int, str]] = {
    MeshError: (422, "Invalid mesh"),
    TaskError: (422, "Invalid task"),
    HandError: (422, "Invalid hand"),
    HandImportError: (422, "Invalid hand model"),
    ManifestError: (422, "Invalid manifest"),
    PlannerError: (422, "Invalid input"),
}


def problem_response(
    request: Request,
    status: int,
    detail: str,
    *,
    title: str | None = None,
    problem_type: str = "about:blank",
    headers: dict[str, str] | None = None,
    extra: dict[str, Any] | None = None,
) -> JSONResponse:
    """An ``application/problem+json`` response."""
    phrase = HTTPStatus(status).phrase if status in HTTPStatus._value2member_map_ else "Error"
    body: dict[str, Any] = {
        "type": problem_type,
        "title": title or phrase,
        "status": status,
        "detail": detail,
        "instance": request.url.path,
    }
    if extra:
        body |= extra
    return JSONResponse(body, status_code=status, headers=headers, media_type=PROBLEM_JSON)


def _status_of(error: BaseException) -> tuple[int, str]:
    for cls in type(error).__mro__:
        if cls in STATUS_OF:
            return STATUS_OF[cls]
    return STATUS_OF[PlannerError]


def _slug(title: str) -> str:
    return title.lower().replace(" ", "-")


def _location(loc: tuple | list) -> str:
    parts = [str(p) for p in loc if p not in ("body",)] or [str(p) for p in loc]
    text = ""
    for p in parts:
        text += f"[{p}]" if p.isdigit() and text else (f".{p}" if text else p)
    return text


async def _validation(request: Request, error: RequestValidationError) -> JSONResponse:
    errors = error.errors()
    messages = [
        f"body: invalid JSON at character {e.get('loc', ('', '?'))[-1]}"
        if e.get("type") == "json_invalid"
        else f"{_location(e.get('loc', ()))}: {e.get('msg', 'invalid')}"
        for e in errors
    ]
    errors_out = [
        {"loc": [str(p) for p in e.get("loc", ())], "msg": str(e.get("msg", ""))} for e in errors
    ]
    return problem_response(
        request,
        422,
        "; ".join(messages) or "invalid request",
        title="Invalid request",
        problem_type=PROBLEM_TYPE.format("invalid-request"),
        extra={"errors": errors_out},
    )


async def _http(request: Request, error: StarletteHTTPException) -> JSONResponse:
    detail = error.detail if isinstance(error.detail, str) else HTTPStatus(error.status_code).phrase
    if error.status_code == 404 and detail == "Not Found":
        detail = f"no resource at {request.url.path}"
    elif error.status_code == 405 and detail == "Method Not Allowed":
        detail = f"{request.method} is not allowed on {request.url.path}"
    return problem_response(
        request, error.status_code, detail, headers=getattr(error, "headers", None)
    )


INTERNAL = "internal error; it has been logged"
"""The ``detail`` of every 500: the exception's text may hold internals (paths, values)."""


def is_client_error(error: BaseException) -> bool:
    """Whether ``error`` is the client's to fix (a 4xx: an :class:`ApiError` or a
    :class:`~planner.errors.PlannerError`); anything else is a bug, to be logged."""
    return isinstance(error, ApiError | PlannerError)


def problem_of(error: BaseException) -> dict[str, Any]:
    """The problem (``type``, ``title``, ``status``, ``detail``; no ``instance``) the handlers
    answer for ``error``: a web-layer error its own, a domain error (a
    :class:`~planner.errors.PlannerError`) by :data:`STATUS_OF`, anything else 500 with
    :data:`INTERNAL` (the caller logs it: see :func:`is_client_error`)."""
    if isinstance(error, ApiError):
        status, title, detail = error.status, error.title, error.detail
    elif isinstance(error, PlannerError):
        (status, title), detail = _status_of(error), str(error)
    else:
        status, title, detail = 500, None, INTERNAL
    return {
        "type": "about:blank" if title is None else PROBLEM_TYPE.format(_slug(title)),
        "title": title or HTTPStatus(status).phrase,
        "status": status,
        "detail": detail,
    }


def _answer(request: Request, error: BaseException, headers: dict[str, str] | None = None):
    problem = problem_of(error)
    return problem_response(
        request,
        problem["status"],
        problem["detail"],
        title=problem["title"],
        problem_type=problem["type"],
        headers=headers,
    )


async def _api(request: Request, error: ApiError) -> JSONResponse:
    return _answer(request, error, error.headers)


async def _domain(request: Request, error: PlannerError) -> JSONResponse:
    return _answer(request, error)


async def _unexpected(request: Request, error: Exception) -> JSONResponse:
    log.exception("unexpected error on %s %s", request.method, request.url.path)
    return _answer(request, error)


def install_error_handlers(app: FastAPI) -> None:
    """Register every handler: validation, HTTP, web-layer, domain and the last resort."""
    # Starlette types every handler as taking any Exception, not the class it is registered for
    app.add_exception_handler(RequestValidationError, _validation)  # type: ignore[arg-type]
    app.add_exception_handler(StarletteHTTPException, _http)  # type: ignore[arg-type]
    app.add_exception_handler(ApiError, _api)  # type: ignore[arg-type]
    app.add_exception_handler(PlannerError, _domain)  # type: ignore[arg-type]
    app.add_exception_handler(Exception, _unexpected)


API_KEY_HEADER = APIKeyHeader(
    name="X-API-Key", auto_error=False, description="needed when GRASP_PLANNER_API_KEY is set"
)


async def require_api_key(
    request: Request, given: Annotated[str | None, Depends(API_KEY_HEADER)] = None
) -> None:
    """401 unless the header X-API-Key matches the setting (when one is set)."""
    key = request.app.state.settings.api_key
    if key is None:
        return
    given = given or ""
    if not secrets.compare_digest(given.encode(), key.get_secret_value().encode()):
        raise Unauthorized("missing or wrong X-API-Key header", {"WWW-Authenticate": "X-API-Key"})
