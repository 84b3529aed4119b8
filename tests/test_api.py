"""The HTTP service through FastAPI's TestClient: every endpoint and every error path."""

from __future__ import annotations

import json
import math
import threading
from http import HTTPStatus
from pathlib import Path

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")

from fastapi.testclient import TestClient

from api.app import create_app
from api.routers.evaluations import jsonable
from api.settings import Settings
from planner.evaluate import DIMENSION_ALIAS, evaluate_grasp
from planner.hands.description import load_hand
from planner.hands.description_writer import hand_to_dict
from planner.tasks import task_library

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_3_8 = json.loads((ROOT / "docs/examples/example_3_8.json").read_text())
SPHERE = json.loads((ROOT / "docs/examples/sphere_three_fingers.json").read_text())
POSTURE = json.loads((ROOT / "docs/examples/posture_three_finger.json").read_text())
THREE_FINGER = json.loads(json.dumps(jsonable(hand_to_dict(load_hand("three-finger")))))
BOX_STL = (ROOT / "meshes/box.stl").read_bytes()
PROBLEM = "application/problem+json"

CUSTOM_TASK = {
    "id": "gentle_lift",
    "title": "Gentle lift",
    "description": "Lift a light object slowly.",
    "dimension": 6,
    "axes": "z up",
    "wrench": {"radii": [1, 1, 2, 0.05, 0.05, 0.05]},
    "twist": {"radii": [0.1, 0.1, 0.1, 0.5, 0.5, 0.5]},
    "gamma": 0.5,
    "rationale": "small forces, mostly vertical",
}


def make_client(tmp_path: Path, **overrides) -> TestClient:
    settings = Settings(storage_dir=tmp_path / "store", **overrides)
    return TestClient(create_app(settings))


@pytest.fixture
def client(tmp_path):
    with make_client(tmp_path) as c:
        yield c


def assert_problem(response, status: int, detail_part: str = "") -> dict:
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith(PROBLEM)
    body = response.json()
    assert {"type", "title", "status", "detail", "instance"} <= set(body)
    assert body["status"] == status
    assert detail_part in body["detail"]
    if body["type"] == "about:blank":  # RFC 9457 4.2.1: the title is the status phrase
        assert body["title"] == HTTPStatus(status).phrase
    else:
        assert body["type"].startswith("tag:grasp-planner,")
    return body


def as_served(result: dict) -> dict:
    """``evaluate_grasp``'s output as the service answers it (without the alias ``d``)."""
    return {k: v for k, v in result.items() if k != DIMENSION_ALIAS}


def close(a, b) -> bool:
    if isinstance(a, dict):
        return set(a) == set(b) and all(close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            return a is b
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)
    return a == b


# health ----------------------------------------------------------------------------------------


def test_health_and_readiness(client):
    assert client.get("/healthz").json() == {"status": "ok"}
    assert client.get("/readyz").json() == {"status": "ready"}


def test_openapi_has_the_stable_operation_ids(client):
    spec = client.get("/openapi.json").json()
    ids = {op["operationId"] for path in spec["paths"].values() for op in path.values()}
    assert {
        "evaluate_grasp",
        "upload_mesh",
        "list_meshes",
        "get_mesh",
        "list_tasks",
        "get_task",
        "create_task",
        "list_hands",
        "get_hand",
        "create_hand",
        "upload_hand_description",
        "upload_hand_archive",
    } <= ids


# evaluations -----------------------------------------------------------------------------------


@pytest.mark.parametrize("example", [EXAMPLE_3_8, SPHERE], ids=["example_3_8", "sphere"])
def test_evaluation_equals_the_library(client, example):
    response = client.post("/v1/evaluations", json=example)
    assert response.status_code == 200, response.text
    expected = json.loads(json.dumps(evaluate_grasp(example)))
    assert close(response.json(), as_served(expected))


def test_evaluation_with_a_custom_task_by_id(client):
    assert client.post("/v1/tasks", json=CUSTOM_TASK).status_code == 201
    grasp = {k: v for k, v in SPHERE.items() if k != "task"} | {"task": "gentle_lift"}
    response = client.post("/v1/evaluations", json=grasp)
    assert response.status_code == 200, response.text
    expected = evaluate_grasp(grasp | {"task": CUSTOM_TASK})
    assert response.json()["task"] == "gentle_lift"
    assert math.isclose(response.json()["pm"], expected["pm"], rel_tol=1e-12)


@pytest.mark.parametrize(
    ("body", "detail"),
    [
        ({**EXAMPLE_3_8, "colour": "red"}, "colour"),
        ({**EXAMPLE_3_8, "mu": "lots"}, "mu"),
        ({**EXAMPLE_3_8, "mu": "NaN"}, "mu"),
        ({**EXAMPLE_3_8, "planar": "yes"}, "planar"),
        ({**EXAMPLE_3_8, "contacts": []}, "contacts"),
        ({**EXAMPLE_3_8, "normals": "sideways"}, "normals"),
        ({**EXAMPLE_3_8, "cone_edges": 2}, "cone_edges"),
        ({**SPHERE, "cone_edges": 10**9}, "cone_edges"),
        ({"contacts": [{"point": [0, 0, 1]}], "normals": "inward"}, "normal"),
        ({"contacts": [{"point": [0, 0, 1], "normal": [0, 0, 0]}], "normals": "outward"}, "zero"),
        (
            {"contacts": [{"point": [0, "NaN", 1], "normal": [0, 0, 1]}], "normals": "inward"},
            "contacts[0].point[1]",
        ),
        ({"contacts": [{"point": [0, 1], "normal": [0, 1]}], "normals": "inward"}, "shape"),
        ({**EXAMPLE_3_8, "J_h": [[1.0]]}, "J_h"),
        ({**EXAMPLE_3_8, "task": "no_such_task"}, "unknown task"),
        ({**EXAMPLE_3_8, "task": {"id": "x"}}, "task"),
        ([1, 2, 3], "body"),
    ],
)
def test_bad_evaluations_are_422_naming_the_field(client, body, detail):
    assert_problem(client.post("/v1/evaluations", json=body), 422, detail)


def test_posture_evaluation_equals_the_library(client):
    response = client.post("/v1/evaluations", json=POSTURE)
    assert response.status_code == 200, response.text
    served = response.json()
    assert close(served, as_served(json.loads(json.dumps(jsonable(evaluate_grasp(POSTURE))))))
    assert len(served["J_h"]) == 9 and served["tip_residual"] < 1e-7
    assert served["joint_limit_violation"] == 0.0


def test_openapi_posture_example_is_the_docs_file(client):
    spec = client.get("/openapi.json").json()
    request = spec["components"]["schemas"]["EvaluationRequest"]
    assert POSTURE in request["examples"]
    posture = spec["components"]["schemas"]["Posture"]
    assert set(posture["required"]) == {"hand", "q", "X_PO"} and posture["description"]
    result = spec["components"]["schemas"]["EvaluationResult"]["properties"]
    assert {"J_h", "tip_residual", "joint_limit_violation"} <= set(result)


def test_posture_with_an_uploaded_or_inline_hand(client):
    expected = client.post("/v1/evaluations", json=POSTURE).json()["J_h"]
    uploaded = client.post("/v1/hands", json=THREE_FINGER | {"name": "my-three"})
    assert uploaded.status_code == 201, uploaded.text
    for hand in (uploaded.json()["id"], THREE_FINGER | {"name": "inline-three"}):
        body = POSTURE | {"posture": POSTURE["posture"] | {"hand": hand}}
        response = client.post("/v1/evaluations", json=body)
        assert response.status_code == 200, response.text
        assert response.json()["J_h"] == expected


def _posture(**changes) -> dict:
    return POSTURE | {"posture": POSTURE["posture"] | changes}


@pytest.mark.parametrize(
    ("body", "status", "detail"),
    [
        (POSTURE | {"J_h": [[1.0] * 9] * 9}, 422, "posture: give either posture or J_h, not both"),
        (POSTURE | {"posture": [1]}, 422, "posture: Input should be a valid dictionary"),
        (_posture(colour="red"), 422, "posture.colour: Extra inputs are not permitted"),
        (_posture(hand="six-finger"), 422, "posture.hand: unknown hand 'six-finger'"),
        (_posture(hand="../hand.yaml"), 422, "posture.hand: Value error"),
        (_posture(hand=3), 422, "posture.hand: expected a reference (a string) or an inline"),
        (_posture(hand={"name": "x", "fingers": []}), 422, "posture.hand: fingers"),
        (_posture(hand=THREE_FINGER | {"source": {"urdf": "/etc/x.urdf"}}), 422,
         "posture.hand: source: a description that imports"),
        (_posture(hand="planar-two-finger"), 422, "posture.hand: the hand 'planar-two-finger'"),
        (POSTURE | {"contacts": POSTURE["contacts"][:2]}, 422, "has 3 fingers, got 2 contacts"),
        (_posture(q=[0.1] * 8), 422, "posture.q: expected 9 values"),
        (_posture(q={"wrist": 0.1}), 422, "posture.q: unknown joint 'wrist'"),
        (_posture(q={"finger1_1": 0.1}), 422, "posture.q: missing joint 'finger1_2'"),
        (_posture(q="open"), 422, "posture.q"),
        (_posture(q=[True] * 9), 422, "posture.q"),
        (_posture(X_PO=[[1, 0, 0], [0, 1, 0], [0, 0, 1]]), 422, "posture.X_PO: expected shape"),
        (_posture(X_PO=[[1, 0, 0, 0]] * 2), 422, "posture.X_PO: List should have at least 3"),
        (_posture(X_PO=[[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), 422,
         "posture.X_PO: the block X_PO[:3, :3] must be a rotation matrix"),
        (_posture(X_PO="identity"), 422, "posture.X_PO"),
        ({k: v for k, v in POSTURE.items() if k != "posture"} | {"posture": {"hand": "x"}},
         422, "posture.q: Field required"),
    ],
)  # fmt: skip
def test_bad_postures_are_problems_naming_the_field(client, body, status, detail):
    assert_problem(client.post("/v1/evaluations", json=body), status, detail)


@pytest.mark.parametrize("number", [b"NaN", b"Infinity", b"-1e999"])
def test_non_finite_posture_numbers_are_422(client, number):
    body = json.dumps(POSTURE).replace("0.7662681878777203", "%s").encode() % number
    response = client.post(
        "/v1/evaluations", content=body, headers={"content-type": "application/json"}
    )
    assert_problem(response, 422, "posture.q: joint values must be finite")
    body = json.dumps(POSTURE).replace("0.09288994888555047", "%s").encode() % number
    response = client.post(
        "/v1/evaluations", content=body, headers={"content-type": "application/json"}
    )
    assert_problem(response, 422, "posture.X_PO: values must be finite")


@pytest.mark.parametrize("number", [b"NaN", b"Infinity", b"-1e999", b"1e400"])
def test_non_finite_numbers_are_422(client, number):
    # JSON has no NaN; Python's parser reads these tokens anyway: the planner refuses them
    body = b'{"contacts": [{"point": [0, %s, 1], "normal": [0, 0, 1]}], "normals": "inward"}'
    response = client.post(
        "/v1/evaluations", content=body % number, headers={"content-type": "application/json"}
    )
    assert_problem(response, 422, "contacts[0].point: values must be finite")
    mu = b'{"contacts": [{"point": [0, 0, 1], "normal": [0, 0, 1]}], "normals": "inward", '
    response = client.post(
        "/v1/evaluations",
        content=mu + b'"mu": %s}' % number,
        headers={"content-type": "application/json"},
    )
    assert_problem(response, 422, "mu")


@pytest.mark.parametrize(
    "body",
    [
        {"contacts": [{"point": [0, 0, 0], "normal": [0, 0, 1]}], "normals": "inward"},
        {"contacts": [{"point": [1e3, 0, 0], "normal": [1e300, 0, 1]}] * 3, "normals": "inward"},
        {**EXAMPLE_3_8, "J_h": [[0.0] * 4] * 4},
        {**EXAMPLE_3_8, "torque_scale": 1e-6},
        {**EXAMPLE_3_8, "mass": 1e-300},
    ],
)
def test_degenerate_grasps_are_answered_not_500(client, body):
    response = client.post("/v1/evaluations", json=body)
    assert response.status_code == 200, response.text
    expected = json.loads(json.dumps(jsonable(evaluate_grasp(body))))
    assert close(response.json(), as_served(expected))


@pytest.mark.parametrize(
    ("body", "detail"),
    [
        (
            {"contacts": [{"point": [1e300, 0, 0], "normal": [0, 0, 1]}], "normals": "inward"},
            "contacts[0].point: entries must be at most 1000 m in magnitude; entry [0] is 1e+300",
        ),
        (
            {
                "contacts": [{"point": [1, 0, 0], "normal": [1e300, 0, 1]}] * 9,
                "normals": "inward",
                "J_h": [[1e300] * 3] * 27,
            },
            "J_h: entries must be at most 1e+06 in magnitude",
        ),
        ({**EXAMPLE_3_8, "torque_scale": 1e-300}, "torque_scale: Input should be greater"),
        (
            {
                "contacts": [
                    {"point": [s * 1e-9, t * 1e-9, 0], "normal": [s, t, 0]}
                    for s, t in ((1, 0), (-1, 0), (0, 1))
                ],
                "normals": "outward",
            },
            "contacts: every contact lies within 1e-09 m of the centre of mass",
        ),
    ],
)
def test_magnitudes_the_measures_cannot_represent_are_422(client, body, detail):
    assert_problem(client.post("/v1/evaluations", json=body), 422, detail)


def test_bad_json_is_422(client):
    response = client.post(
        "/v1/evaluations", content=b"{bad", headers={"content-type": "application/json"}
    )
    assert_problem(response, 422, "invalid JSON")


def test_too_many_contacts_is_422(tmp_path):
    with make_client(tmp_path, max_contacts=1) as c:
        assert_problem(c.post("/v1/evaluations", json=EXAMPLE_3_8), 422, "at most 1")


def test_body_too_large_is_413(tmp_path):
    with make_client(tmp_path, max_upload_bytes=100) as c:
        big = {**EXAMPLE_3_8, "J_h": [[0.0] * 10_000] * 4}
        assert_problem(c.post("/v1/evaluations", json=big), 413, "exceeds")
        assert_problem(c.post("/v1/meshes", files={"file": ("b.stl", BOX_STL)}), 413)

        def chunks():  # no Content-Length: streamed
            yield b'{"contacts": ['
            yield b" " * 70_000
            yield b"]}"

        streamed = c.post(
            "/v1/evaluations", content=chunks(), headers={"content-type": "application/json"}
        )
        assert_problem(streamed, 413, "exceeds")
        small = c.post("/v1/evaluations", content=iter([b"[1", b"]"]))
        assert_problem(small, 422)


def test_upload_limit_is_the_file_size(tmp_path):
    with make_client(tmp_path, max_upload_bytes=len(BOX_STL) - 1) as c:
        # the request fits the allowance for multipart framing, the file does not
        response = c.post("/v1/meshes", files={"file": ("b.stl", BOX_STL)})
        assert_problem(response, 413, f"exceeds {len(BOX_STL) - 1} bytes")


def test_pool_full_is_429_with_retry_after(tmp_path):
    with make_client(tmp_path, workers=1, queue_limit=0, retry_after=7) as c:
        release = threading.Event()
        pool = c.app.state.pool
        blocker = pool.submit(release.wait, 10)  # the slow job holds the only slot
        try:
            response = c.post("/v1/evaluations", json=EXAMPLE_3_8)
            assert_problem(response, 429, "busy")
            assert response.headers["retry-after"] == "7"
            metrics = c.get("/metrics").text
            assert 'grasp_planner_pool_running{pool="default"} 1' in metrics
            assert 'grasp_planner_pool_rejected_total{pool="default"} 1' in metrics
        finally:
            release.set()
            blocker.result(timeout=10)
        assert c.post("/v1/evaluations", json=EXAMPLE_3_8).status_code == 200


# meshes ----------------------------------------------------------------------------------------


def test_mesh_upload_and_read_back(client):
    response = client.post("/v1/meshes", files={"file": ("box.stl", BOX_STL)})
    assert response.status_code == 201, response.text
    record = response.json()
    assert len(record["id"]) == 64 and record["format"] == "stl" and record["size"] == len(BOX_STL)
    assert record["summary"]["report"]["faces"] == 12
    assert record["summary"]["body_frame"]["volume"] > 0
    again = client.get(f"/v1/meshes/{record['id']}")
    assert again.status_code == 200 and again.json() == record
    # same bytes, format and scale: the same id, answered 200 from the store
    repeat = client.post("/v1/meshes", files={"file": ("other.stl", BOX_STL)})
    assert repeat.status_code == 200 and repeat.json()["id"] == record["id"]
    scaled = client.post(
        "/v1/meshes", files={"file": ("box.stl", BOX_STL)}, data={"scale": "0.5", "format": "STL"}
    )
    assert scaled.status_code == 201 and scaled.json()["id"] != record["id"]


def test_sample_mesh_reference(client):
    response = client.get("/v1/meshes/sample:box")
    assert response.status_code == 200 and response.json()["summary"]["report"]["faces"] == 12
    assert_problem(client.get("/v1/meshes/sample:nothing"), 404, "unknown sample")


@pytest.mark.parametrize(
    ("files", "data", "detail"),
    [
        ({"file": ("x.stl", b"random bytes \x00\x01\x02")}, {}, "not a valid STL"),
        ({"file": ("x.bin", BOX_STL)}, {}, "format"),
        ({"file": ("x.stl", BOX_STL)}, {"format": "xyz"}, "xyz"),
        ({"file": ("x.stl", BOX_STL)}, {"scale": "nan"}, "scale"),
        ({"file": ("x.stl", BOX_STL)}, {"scale": "-1"}, "scale"),
        ({"file": ("x.stl", BOX_STL)}, {"scale": "big"}, "scale"),
        ({}, {"format": "stl"}, "file"),
        ({"file": ("x.stl", b"")}, {}, ""),
        ({"file": ("x.glb", b"glTF" + bytes(range(256)))}, {}, ""),
        ({"file": ("x.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 3\n")}, {}, ""),
        ({"file": ("x.stl", BOX_STL)}, {"scale": "1e400"}, "scale"),
    ],
)
def test_bad_uploads_are_422(client, files, data, detail):
    assert_problem(client.post("/v1/meshes", files=files or None, data=data), 422, detail)


def test_mesh_errors_carry_the_mesh_error_message(client):
    from planner.geometry.mesh import MeshError, load_mesh

    junk = b"random bytes \x00\x01\x02"
    with pytest.raises(MeshError) as expected:
        load_mesh(junk, file_type="stl")
    body = assert_problem(client.post("/v1/meshes", files={"file": ("x.stl", junk)}), 422)
    assert body["detail"] == str(expected.value)
    assert body["title"] == "Invalid mesh"
    assert body["type"] == "tag:grasp-planner,2026:invalid-mesh"


def test_face_limit_is_422(tmp_path):
    with make_client(tmp_path, max_faces=4) as c:
        assert_problem(c.post("/v1/meshes", files={"file": ("b.stl", BOX_STL)}), 422, "4")


def test_unknown_and_malformed_mesh_ids(client):
    assert_problem(client.get("/v1/meshes/" + "0" * 64), 404, "unknown mesh")
    assert_problem(client.get("/v1/meshes/not-hex"), 422, "mesh_id")
    assert_problem(client.get("/v1/meshes/" + "A" * 64), 422, "mesh_id")


# tasks -----------------------------------------------------------------------------------------


def test_task_library_and_custom_tasks(client):
    listed = client.get("/v1/tasks").json()["tasks"]
    assert {t["id"] for t in listed} == set(task_library())
    one = client.get("/v1/tasks/lift_and_place").json()
    assert one["origin"] == "library"
    assert one["entry"] == task_library()["lift_and_place"].to_dict()

    created = client.post("/v1/tasks", json=CUSTOM_TASK)
    assert created.status_code == 201 and created.json()["origin"] == "custom"
    assert client.get("/v1/tasks/gentle_lift").json()["entry"]["title"] == "Gentle lift"
    assert "gentle_lift" in {t["id"] for t in client.get("/v1/tasks").json()["tasks"]}
    assert_problem(client.post("/v1/tasks", json=CUSTOM_TASK), 409, "exists")
    library_id = {**CUSTOM_TASK, "id": "lift_and_place"}
    assert_problem(client.post("/v1/tasks", json=library_id), 409, "library")


def test_custom_tasks_survive_a_new_app(tmp_path):
    with make_client(tmp_path) as c:
        assert c.post("/v1/tasks", json=CUSTOM_TASK).status_code == 201
        mesh_id = c.post("/v1/meshes", files={"file": ("b.stl", BOX_STL)}).json()["id"]
    with make_client(tmp_path) as c:
        assert c.get("/v1/tasks/gentle_lift").json()["origin"] == "custom"
        assert c.get(f"/v1/meshes/{mesh_id}").status_code == 200


@pytest.mark.parametrize(
    ("entry", "detail"),
    [
        ({**CUSTOM_TASK, "colour": "red"}, "colour"),
        ({**CUSTOM_TASK, "gamma": 2}, "gamma"),
        ({**CUSTOM_TASK, "id": "Bad Id"}, "id"),
        ({k: v for k, v in CUSTOM_TASK.items() if k != "twist"}, "twist"),
        ({**CUSTOM_TASK, "wrench": {"radii": [1, 1, 1]}}, "wrench.radii"),
    ],
)
def test_bad_tasks_are_422(client, entry, detail):
    assert_problem(client.post("/v1/tasks", json=entry), 422, detail)


def test_unknown_and_malformed_task_ids(client):
    assert_problem(client.get("/v1/tasks/no_such_task"), 404, "unknown task")
    assert_problem(client.get("/v1/tasks/Not-Valid"), 422, "task_id")


# hands -----------------------------------------------------------------------------------------


def test_hands(client):
    from planner.hands.description import builtin_hands, load_hand
    from planner.hands.description_writer import hand_summary

    listed = client.get("/v1/hands").json()["hands"]
    from planner.hands.catalogue import VENDOR_CATALOGUE

    assert [(h["id"], h["origin"]) for h in listed] == [(n, "builtin") for n in builtin_hands()] + [
        (n, "vendor") for n in VENDOR_CATALOGUE
    ]
    for name in builtin_hands():
        response = client.get(f"/v1/hands/{name}")
        assert response.status_code == 200
        assert close(response.json(), json.loads(json.dumps(hand_summary(load_hand(name)))))
    assert_problem(client.get("/v1/hands/no-such-hand"), 404, "unknown hand")
    # a path is not a hand name: nothing is read from disk
    assert_problem(client.get("/v1/hands/..%2Fpyproject.toml"), 404)


# the edge --------------------------------------------------------------------------------------


def test_unknown_route_and_wrong_method_are_problems(client):
    assert_problem(client.get("/v1/nothing"), 404, "/v1/nothing")
    assert_problem(client.delete("/v1/tasks"), 405, "DELETE")
    assert_problem(client.put("/v1/evaluations", json={}), 405)


def test_api_key(tmp_path):
    with make_client(tmp_path, api_key="s3cret") as c:
        assert_problem(c.get("/v1/tasks"), 401, "X-API-Key")
        assert_problem(c.get("/v1/hands", headers={"X-API-Key": "wrong"}), 401)
        assert c.get("/v1/tasks", headers={"X-API-Key": "s3cret"}).status_code == 200
        assert c.get("/healthz").status_code == 200  # probes need no key
    with make_client(tmp_path) as c:
        assert c.get("/v1/tasks").status_code == 200


def test_openapi_declares_the_401_of_every_v1_operation(tmp_path):
    """Each /v1 operation declares the key's 401 as problem+json, the probes do not; and each
    operation really answers 401 without the key (a GET or a POST with an empty body)."""
    with make_client(tmp_path, api_key="s3cret") as c:
        spec = c.get("/openapi.json").json()
        checked = 0
        for path, operations in spec["paths"].items():
            for method, operation in operations.items():
                declared = operation["responses"].get("401")
                if not path.startswith("/v1/"):
                    assert declared is None, (method, path)
                    continue
                assert list(declared["content"]) == ["application/problem+json"], (method, path)
                concrete = path.replace("{", "").replace("}", "")  # any id: the key comes first
                response = c.request(method.upper(), concrete)
                assert_problem(response, 401, "X-API-Key")
                checked += 1
        assert checked >= 15


def test_unexpected_errors_are_a_problem_500(tmp_path):
    settings = Settings(storage_dir=tmp_path / "store")
    app = create_app(settings)

    @app.get("/boom")
    def boom():
        raise RuntimeError("bug")

    with TestClient(app, raise_server_exceptions=False) as c:
        assert_problem(c.get("/boom"), 500, "internal error")


def test_metrics(client):
    client.get("/v1/hands")
    client.get("/v1/meshes/" + "0" * 64)
    text = client.get("/metrics").text
    assert 'grasp_planner_requests_total{method="GET",route="/v1/hands",status="200"} 1' in text
    assert (
        'grasp_planner_requests_total{method="GET",route="/v1/meshes/{mesh_id}",status="404"} 1'
        in text
    )
    assert "# TYPE grasp_planner_request_duration_seconds histogram" in text
    assert 'grasp_planner_pool_queue_depth{pool="default"} 0' in text


def test_readiness_fails_when_the_store_is_gone(tmp_path):
    with make_client(tmp_path) as c:
        c.app.state.store.close()
        assert_problem(c.get("/readyz"), 503, "store")
        assert c.get("/healthz").status_code == 200


# the plan pool -------------------------------------------------------------------------------

QUICK_PLAN = {
    "mesh": "sample:box",
    "hand": "three-finger",
    "task": "lift_and_place",
    "options": {"candidates": 96, "refine": 0, "seed": 3},
}


class Held:
    """Jobs that hold slots of a worker pool until :meth:`release` (use in a finally)."""

    def __init__(self, pool, n: int = 1):
        self._release = threading.Event()
        self._started = threading.Semaphore(0)
        self.futures = [pool.submit(self._hold) for _ in range(n)]

    def _hold(self) -> None:
        self._started.release()
        self._release.wait(10)

    def wait_started(self, n: int = 1) -> None:
        """Until ``n`` of the jobs run (the pool counts them as running before they start)."""
        for _ in range(n):
            assert self._started.acquire(timeout=10)

    def release(self) -> None:
        self._release.set()
        for future in self.futures:
            future.result(timeout=10)


def pool_metric(text: str, name: str, pool: str) -> float:
    """The sample ``grasp_planner_pool_<name>{pool="<pool>"}`` of /metrics."""
    prefix = f'grasp_planner_pool_{name}{{pool="{pool}"}} '
    (line,) = [line for line in text.splitlines() if line.startswith(prefix)]
    return float(line.removeprefix(prefix))


def test_full_plan_pool_is_429_while_evaluations_answer(tmp_path):
    with make_client(tmp_path, plan_workers=1, plan_queue_limit=0, retry_after=5) as c:
        held = Held(c.app.state.plan_pool)
        try:
            held.wait_started()
            response = c.post("/v1/plans", json=QUICK_PLAN)
            assert_problem(response, 429, "the planner is busy (1 plans running or queued)")
            assert response.headers["retry-after"] == "5"
            assert c.post("/v1/evaluations", json=EXAMPLE_3_8).status_code == 200
            text = c.get("/metrics").text
            assert pool_metric(text, "rejected_total", "plans") == 1
            assert pool_metric(text, "rejected_total", "default") == 0
        finally:
            held.release()


def test_full_default_pool_says_the_service_is_busy(tmp_path):
    with make_client(tmp_path, workers=1, queue_limit=0) as c:
        held = Held(c.app.state.pool)
        try:
            response = c.post("/v1/evaluations", json=EXAMPLE_3_8)
            assert_problem(response, 429, "the service is busy (1 jobs running or queued)")
        finally:
            held.release()


def test_metrics_report_both_pools(tmp_path):
    settings = {"workers": 2, "queue_limit": 3, "plan_workers": 1, "plan_queue_limit": 2}
    with make_client(tmp_path, **settings) as c:
        held = Held(c.app.state.plan_pool, 2)  # one runs, one waits
        try:
            held.wait_started()
            text = c.get("/metrics").text
        finally:
            held.release()
        expected = {
            ("running", "default"): 0,
            ("queue_depth", "default"): 0,
            ("capacity", "default"): 5,
            ("rejected_total", "default"): 0,
            ("running", "plans"): 1,
            ("queue_depth", "plans"): 1,
            ("capacity", "plans"): 3,
            ("rejected_total", "plans"): 0,
        }
        for (name, pool), value in expected.items():
            assert pool_metric(text, name, pool) == value, (name, pool)
        for name in ("running", "queue_depth", "capacity", "rejected_total"):
            assert text.count(f"# TYPE grasp_planner_pool_{name} ") == 1
        after = c.get("/metrics").text
        assert pool_metric(after, "running", "plans") == 0
        assert pool_metric(after, "queue_depth", "plans") == 0


def test_plan_pool_settings_from_the_environment(monkeypatch):
    monkeypatch.setenv("GRASP_PLANNER_PLAN_WORKERS", "3")
    monkeypatch.setenv("GRASP_PLANNER_PLAN_QUEUE_LIMIT", "0")
    settings = Settings()
    assert (settings.plan_workers, settings.plan_queue_limit) == (3, 0)
    assert Settings.model_fields["plan_workers"].description
    assert Settings.model_fields["plan_queue_limit"].description
