"""The API's documentation pages, offline: ``/docs`` (Swagger UI) and ``/redoc`` (ReDoc) with
their scripts, styles and icon served by this service from the ``fastapi-offline`` package
(PyPI, MIT), never from a CDN, so they work on a machine without internet access. No Google
fonts either. The service's own page, at ``/``, is :mod:`api.web`.
"""

from __future__ import annotations

from importlib import resources

from fastapi import FastAPI
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

__all__ = ["ASSETS", "install_docs"]

ASSETS = "/static/docs"
"""Where the documentation's assets are served."""


def _assets_folder() -> str:
    """The folder of the packaged Swagger UI and ReDoc bundles."""
    return str(resources.files("fastapi_offline") / "static")


def _serving(page: HTMLResponse):
    """An endpoint without parameters that answers ``page``."""

    def endpoint() -> HTMLResponse:
        return page

    return endpoint


def install_docs(app: FastAPI) -> None:
    """Serve ``/docs``, ``/redoc`` and their assets from this service.

    ``app`` must be built with ``docs_url=None, redoc_url=None`` (FastAPI's own pages load
    their assets from a CDN)."""
    app.mount(ASSETS, StaticFiles(directory=_assets_folder()), name="docs-assets")
    title = f"{app.title} {app.version}"
    openapi_url = app.openapi_url
    assert openapi_url is not None  # create_app keeps FastAPI's schema route

    swagger = get_swagger_ui_html(
        openapi_url=openapi_url,
        title=f"{title}: API",
        swagger_js_url=f"{ASSETS}/swagger-ui-bundle.js",
        swagger_css_url=f"{ASSETS}/swagger-ui.css",
        swagger_favicon_url=f"{ASSETS}/favicon.png",
    )
    reference = get_redoc_html(
        openapi_url=openapi_url,
        title=f"{title}: API reference",
        redoc_js_url=f"{ASSETS}/redoc.standalone.js",
        redoc_favicon_url=f"{ASSETS}/favicon.png",
        with_google_fonts=False,
    )
    for path, page in (("/docs", swagger), ("/redoc", reference)):
        app.add_api_route(path, _serving(page), include_in_schema=False)
