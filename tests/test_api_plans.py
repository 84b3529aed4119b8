"""Plans through FastAPI's TestClient: ``POST /v1/plans`` equals ``planner.plan.plan`` for the
same inputs and seed, the plan is stored (and survives a restart), its best grasp is drawn as
a PNG and exported as a GLB scene, and every refused request is problem+json naming the
field."""

from __future__ import annotations

import io
import json
import threading

import numpy as np
import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")

import trimesh

from planner.hands.description import hand_to_dict, load_hand
from planner.plan import PlanOptions, plan
from planner.serialize import jsonable
from tests.test_api import BOX_STL, CUSTOM_TASK, assert_problem, make_client

FAST = {"candidates": 96, "refine": 0, "seed": 3}
BOX_PLAN = {"mesh": "sample:box", "hand": "three-finger", "task": "lift_and_place", "options": FAST}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
GLB = "model/gltf-binary"


@pytest.fixture
def client(tmp_path):
    with make_client(tmp_path) as c:
        yield c


def with_options(**changes) -> dict:
    return {**BOX_PLAN, "options": {**FAST, **changes}}


def post_plan(client, body: dict) -> dict:
    response = client.post("/v1/plans", json=body)
    assert response.status_code == 201, response.text
    assert response.headers["content-type"] == "application/json"
    return response.json()


def assert_same_grasp(served: dict, expected: dict) -> None:
    assert served["pm"] == expected["pm"]
    for a, b in zip(served["contacts"], expected["contacts"], strict=True):
        assert a["finger"] == b["finger"]
        np.testing.assert_allclose(a["point_O"], b["point_O"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(a["normal_O"], b["normal_O"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(served["q"], expected["q"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(served["X_PO"], expected["X_PO"], rtol=0, atol=1e-12)


def test_plan_equals_the_planner_and_is_stored(client):
    served = post_plan(client, BOX_PLAN)
    assert len(served["id"]) == 32 and int(served["id"], 16) >= 0  # uuid4 hex
    assert served["found"] is True and served["reason"] is None
    assert served["request"] == {
        "mesh": "sample:box",
        "hand": "three-finger",
        "task": "lift_and_place",
        "options": served["request"]["options"],
    }
    assert served["request"]["options"]["candidates"] == 96
    assert served["mesh"] == "sample:box" and served["task"] == "lift_and_place"

    options = PlanOptions(candidates=96, refine=0, seed=3)
    expected = plan("sample:box", "three-finger", "lift_and_place", options).to_dict()
    assert not expected["budget_exhausted"] and not served["budget_exhausted"]
    assert_same_grasp(served["grasp"], expected["grasp"])
    assert len(served["top"]) == len(expected["top"])
    assert served["counts"] == expected["counts"]

    again = client.get(f"/v1/plans/{served['id']}")
    assert again.status_code == 200 and again.json() == served


def test_render_is_a_png_and_scene_a_glb_with_the_object(client):
    served = post_plan(client, BOX_PLAN)
    render = client.get(f"/v1/plans/{served['id']}/render.png")
    assert render.status_code == 200, render.text
    assert render.headers["content-type"] == "image/png"
    assert render.content.startswith(PNG_SIGNATURE)
    # cached: the same bytes, from the store
    assert client.get(f"/v1/plans/{served['id']}/render.png").content == render.content

    scene = client.get(f"/v1/plans/{served['id']}/scene.glb")
    assert scene.status_code == 200, scene.text
    assert scene.headers["content-type"] == GLB
    loaded = trimesh.load(io.BytesIO(scene.content), file_type="glb")
    assert isinstance(loaded, trimesh.Scene)
    assert "object" in loaded.geometry
    # the object is drawn in its body frame O: centred at its centre of mass
    box = trimesh.creation.box(extents=loaded.geometry["object"].extents)
    np.testing.assert_allclose(
        loaded.geometry["object"].bounds, box.bounds, atol=1e-6
    )  # the sample box's principal axes are its edges


def test_plan_with_an_uploaded_mesh_and_an_uploaded_hand(client):
    mesh = client.post("/v1/meshes", files={"file": ("box.stl", BOX_STL)})
    assert mesh.status_code == 201, mesh.text
    description = json.loads(json.dumps(jsonable(hand_to_dict(load_hand("three-finger")))))
    hand = client.post("/v1/hands", json=description)
    assert hand.status_code == 201, hand.text
    custom = client.post("/v1/tasks", json=CUSTOM_TASK)
    assert custom.status_code == 201, custom.text
    body = {
        "mesh": mesh.json()["id"],
        "hand": hand.json()["id"],
        "task": "gentle_lift",
        "options": FAST,
    }
    served = post_plan(client, body)
    assert served["found"] is True, served["reason"]
    assert served["mesh"] == mesh.json()["id"] and served["task"] == "gentle_lift"
    scene = client.get(f"/v1/plans/{served['id']}/scene.glb")
    assert scene.status_code == 200 and scene.headers["content-type"] == GLB


def test_no_friction_is_a_plan_that_found_nothing(client):
    served = post_plan(client, with_options(mu=0.0))
    assert served["found"] is False and served["grasp"] is None and served["top"] == []
    assert "force closure" in served["reason"]
    # 409: the plan exists, but there is no grasp to draw (404 is kept for unknown ids)
    for view in ("render.png", "scene.glb"):
        response = client.get(f"/v1/plans/{served['id']}/{view}")
        assert_problem(response, 409, "found no grasp")


@pytest.mark.parametrize(
    ("change", "detail"),
    [
        ({"mesh": "f" * 64}, "mesh: unknown mesh id"),
        ({"mesh": "sample:nothing"}, "mesh: unknown sample"),
        ({"mesh": "/etc/passwd"}, "mesh: "),
        ({"mesh": "../x.stl"}, "mesh: "),
        ({"mesh": "meshes/box.stl"}, "mesh: Value error, expected an uploaded mesh id"),
        ({"hand": "no-such-hand"}, "hand: unknown hand"),
        ({"hand": "/etc/passwd"}, "hand: "),
        ({"hand": "0" * 64}, "hand: unknown hand"),
        ({"task": "no_such_task"}, "task: unknown task id"),
        ({"task": "../tasks"}, "task: "),
        ({"options": {"time_budget": 0}}, "options.time_budget"),
        ({"options": {"time_budget": 31}}, "options.time_budget: at most 30 s"),
        ({"options": {"candidates": 5000}}, "options.candidates: at most 4096"),
        ({"options": {"candidates": 0}}, "options.candidates"),
        ({"options": {"gamma": 2}}, "options.gamma"),
        ({"options": {"measure": "best"}}, "options.measure"),
        ({"options": {"cone_edges": 2}}, "options.cone_edges"),
        ({"options": {"pool_size": 16}}, "options.pool_size"),
        ({"mass": 1.0}, "mass"),
    ],
)
def test_bad_plans_are_422_naming_the_field(client, change, detail):
    body = {**BOX_PLAN, **change}
    if "options" in change:
        body["options"] = change["options"]
    response = client.post("/v1/plans", json=body)
    problem = assert_problem(response, 422, detail)
    field = detail.split(":")[0]
    assert problem["detail"].startswith(field)  # the detail names the field first


def test_planar_hand_is_422_with_the_planners_message(client):
    response = client.post("/v1/plans", json={**BOX_PLAN, "hand": "planar-two-finger"})
    assert_problem(response, 422, "planar")


def test_unknown_plan_id_is_404(client):
    for suffix in ("", "/render.png", "/scene.glb"):
        assert_problem(client.get(f"/v1/plans/{'0' * 32}{suffix}"), 404, "unknown plan id")


def test_plan_pool_full_is_429(tmp_path):
    with make_client(tmp_path, workers=1, queue_limit=0, retry_after=3) as c:
        release = threading.Event()
        blocker = c.app.state.pool.submit(release.wait, 10)
        try:
            response = c.post("/v1/plans", json=BOX_PLAN)
            assert_problem(response, 429, "busy")
            assert response.headers["retry-after"] == "3"
        finally:
            release.set()
            blocker.result(timeout=10)


def test_plan_survives_a_restart(tmp_path):
    with make_client(tmp_path) as c:
        served = post_plan(c, BOX_PLAN)
        png = c.get(f"/v1/plans/{served['id']}/render.png").content
    with make_client(tmp_path) as c:
        again = c.get(f"/v1/plans/{served['id']}")
        assert again.status_code == 200 and again.json() == served
        assert c.get(f"/v1/plans/{served['id']}/render.png").content == png  # the cached bytes
        scene = c.get(f"/v1/plans/{served['id']}/scene.glb")  # rebuilt after the restart
        assert scene.status_code == 200 and scene.headers["content-type"] == GLB


def test_openapi_lists_the_plan_operations(client):
    spec = client.get("/openapi.json").json()
    ids = {op["operationId"] for path in spec["paths"].values() for op in path.values()}
    assert {"create_plan", "get_plan", "get_plan_render", "get_plan_scene"} <= ids
    render = spec["paths"]["/v1/plans/{plan_id}/render.png"]["get"]["responses"]
    assert "image/png" in render["200"]["content"] and "409" in render
    scene = spec["paths"]["/v1/plans/{plan_id}/scene.glb"]["get"]["responses"]
    assert GLB in scene["200"]["content"]
