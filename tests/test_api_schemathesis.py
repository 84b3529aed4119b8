"""Property test of the service from its own OpenAPI document (schemathesis): requests
generated for every GET endpoint (the plan endpoints included) and for ``POST /v1/evaluations``,
valid and invalid, are never answered 5xx, and every 4xx is ``application/problem+json``.
``POST /v1/plans`` is excluded: each valid plan runs for up to its time budget (seconds);
``tests/test_api_plans.py`` covers its error paths."""

from __future__ import annotations

import pytest

pytest.importorskip("schemathesis")
pytest.importorskip("httpx")

import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error

from api.app import create_app
from api.settings import Settings

PROBLEM = "application/problem+json"
UPLOADS = ["upload_mesh", "create_task", "create_hand", "upload_hand_description"]
UPLOADS += ["upload_hand_archive"]
SLOW = ["create_plan"]
MAX_EXAMPLES = 25
"""Examples per operation and generation mode."""


def check(case, response) -> None:
    case.validate_response(response, checks=[not_a_server_error])
    if 400 <= response.status_code < 500:
        where = f"{case.method} {case.formatted_path}: {response.status_code}"
        content_type = response.headers.get("content-type", [""])[0]
        assert content_type.startswith(PROBLEM), f"{where} {content_type}"
        body = response.json()
        assert body["status"] == response.status_code and body["detail"], where


@pytest.mark.slow
@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_no_5xx_and_every_4xx_is_a_problem(tmp_path, mode):
    app = create_app(Settings(storage_dir=tmp_path / "store"))
    # the GET endpoints and the evaluations; uploads are covered by their own tests
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    schema = schema.exclude(operation_id=UPLOADS + SLOW)
    operations = [result.ok() for result in schema.get_all_operations()]
    labels = {op.label for op in operations}
    assert "POST /v1/evaluations" in labels and "GET /v1/hands/{hand_id}" in labels
    assert not any(label.startswith("POST /v1/meshes") for label in labels)
    assert "GET /v1/plans/{plan_id}/render.png" in labels and "POST /v1/plans" not in labels
    tested: set[str] = set()
    with TestClient(app):  # runs the lifespan: the pool and store are shut down after
        for operation in operations:

            @given(case=operation.as_strategy(generation_mode=mode))
            @settings(
                max_examples=MAX_EXAMPLES,
                deadline=None,
                database=None,
                suppress_health_check=list(HealthCheck),
            )
            def run(case):
                check(case, case.call())

            try:
                run()
                tested.add(operation.label)
            except Unsatisfiable:  # no invalid request exists (no parameters, no body)
                assert mode == GenerationMode.NEGATIVE, operation.label
    assert "POST /v1/evaluations" in tested and "GET /v1/meshes/{mesh_id}" in tested
