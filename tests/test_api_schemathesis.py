"""Property test of the service from its own OpenAPI document (schemathesis): requests
generated for every GET endpoint (the plan endpoints included) and for ``POST /v1/evaluations``,
valid and invalid, are never answered 5xx, every 4xx is ``application/problem+json``, and
every response matches the document: its status code and content type are declared for the
operation and its body validates against the declared schema.
``POST /v1/plans`` is excluded from the generated requests: each valid plan runs for up to its
time budget (seconds); one plan with inline inputs, its stored record and drawing, and a few
of its error answers are checked against the document instead (``tests/test_api_plans.py``
covers its error paths)."""

from __future__ import annotations

import base64
import json

import pytest

pytest.importorskip("schemathesis")
pytest.importorskip("httpx")

import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_schema_conformance,
    status_code_conformance,
)

from api.app import create_app
from api.settings import Settings

PROBLEM = "application/problem+json"
UPLOADS = ["upload_mesh", "create_task", "create_hand", "upload_hand_description"]
UPLOADS += ["upload_hand_archive"]
SLOW = ["create_plan"]
MAX_EXAMPLES = 25
"""Examples per operation and generation mode."""


CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
]
"""No 5xx; every status code and content type is declared for the operation, and every body
matches the declared schema (problem+json bodies the Problem model)."""


def check(case, response) -> None:
    case.validate_response(response, checks=CHECKS)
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


def three_finger() -> dict:
    from planner.hands.description import load_hand
    from planner.hands.description_writer import hand_to_dict
    from planner.serialize import jsonable

    return json.loads(json.dumps(jsonable(hand_to_dict(load_hand("three-finger")))))


@pytest.mark.slow
def test_plans_with_inline_inputs_match_their_schemas(tmp_path):
    """A plan exists only after a POST, which the generated requests above skip: one is made
    here (an inline mesh, hand and task), accepted (202) and polled until done, and once more
    with wait=true (201); the answers of create_plan, get_plan (queued or running, then done)
    and get_plan_render are checked against the document, as are the POST's error answers."""
    import time

    from planner.geometry.samples import sample_stl_bytes
    from planner.tasks import get_task

    app = create_app(Settings(storage_dir=tmp_path / "store"))
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    create = schema["/v1/plans"]["POST"]
    box = base64.b64encode(sample_stl_bytes("box")).decode("ascii")
    body = {
        "mesh": {"data": box, "format": "stl"},
        "hand": three_finger(),
        "task": get_task("lift_and_place").to_dict(),
        "options": {"candidates": 64, "refine": 0, "seed": 1},
    }
    with TestClient(app):
        case = create.Case(body=body, media_type="application/json")
        response = case.call()
        assert response.status_code == 202, response.text
        check(case, response)
        plan_id = response.json()["id"]
        get = schema["/v1/plans/{plan_id}"]["GET"]
        end = time.monotonic() + 600.0  # a deadline, never an expectation
        while True:
            case = get.Case(path_parameters={"plan_id": plan_id})
            response = case.call()
            check(case, response)
            if response.json()["status"] == "done":
                break
            assert response.json()["status"] in ("queued", "running"), response.text
            assert time.monotonic() < end, response.text
            time.sleep(0.05)
        case = create.Case(body=body, media_type="application/json", query={"wait": True})
        response = case.call()
        assert response.status_code == 201, response.text
        check(case, response)
        for path in ("/v1/plans/{plan_id}", "/v1/plans/{plan_id}/render.png"):
            case = schema[path]["GET"].Case(path_parameters={"plan_id": plan_id})
            response = case.call()
            assert response.status_code == 200, response.text
            check(case, response)
        for change in (
            {"mesh": {"data": "not base64!", "format": "stl"}},
            {"mesh": {"data": base64.b64encode(b"no mesh").decode(), "format": "stl"}},
            {"hand": {**three_finger(), "fingertips": 3}},
            {"task": {**body["task"], "twist": {"radii": [0] * 6}}},
        ):
            case = create.Case(body={**body, **change}, media_type="application/json")
            response = case.call()
            assert response.status_code == 422, response.text
            check(case, response)
