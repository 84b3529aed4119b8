"""The HTTP service (FastAPI): a thin layer over :mod:`planner`, which never imports it.

``api.app.create_app`` builds the application; run it with
``uvicorn api.app:create_app --factory`` (or ``grasp-planner serve``). Settings come from
:class:`api.settings.Settings` (environment variables prefixed ``GRASP_PLANNER_``).
"""
