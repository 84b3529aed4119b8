"""A Python client generated from the service's OpenAPI document (openapi-python-client),
used against a real uvicorn server: the document is complete enough for a typed client, and
what the client reads equals what the planner computes for the same input."""

from __future__ import annotations

import importlib
import io
import json
import math
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("openapi_python_client")
pytest.importorskip("httpx")

import httpx

from api.app import create_app
from api.routers.meshes import mesh_id
from api.settings import Settings
from planner.evaluate import evaluate_grasp
from planner.hands.description import load_hand
from planner.hands.description_writer import hand_summary
from planner.tasks import task_library
from tests.test_api import as_served, close
from tests.test_api_e2e import Server
from tests.test_hand_import import TOY_URDF

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_3_8 = json.loads((ROOT / "docs/examples/example_3_8.json").read_text())
BOX_STL = (ROOT / "meshes/box.stl").read_bytes()
PLANAR_YAML = (ROOT / "planner/hands/builtin/planar-two-finger.yaml").read_bytes()
PACKAGE = "grasp_planner_client"
BINARY_TYPES = {
    "image/png": "application/octet-stream",
    "model/gltf-binary": "application/octet-stream",
}


@pytest.fixture
def generated(tmp_path):
    """The generated client package, imported from ``tmp_path``."""
    spec = tmp_path / "openapi.json"
    app = create_app(Settings(storage_dir=tmp_path / "spec-store"))
    spec.write_text(json.dumps(app.openapi()))
    app.state.store.close()
    command = [sys.executable, "-m", "openapi_python_client", "generate", "--path", str(spec)]
    command += ["--meta", "none", "--output-path", str(tmp_path / PACKAGE)]
    # the generator reads binary bodies as application/octet-stream only: the PNG and GLB
    # of a plan (GET /v1/plans/{id}/render.png, /scene.glb) are declared as such to it
    config = tmp_path / "generator.json"
    config.write_text(json.dumps({"content_type_overrides": BINARY_TYPES}))
    command += ["--config", str(config)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    # a schema the generator cannot type fully is reported as a warning: there must be none
    assert "Warning" not in result.stdout + result.stderr, result.stdout + result.stderr
    sys.path.insert(0, str(tmp_path))
    try:
        yield importlib.import_module(PACKAGE)
    finally:
        sys.path.remove(str(tmp_path))
        for name in [m for m in sys.modules if m == PACKAGE or m.startswith(PACKAGE + ".")]:
            del sys.modules[name]


def module(name: str):
    return importlib.import_module(f"{PACKAGE}.{name}")


def poll_plan(get_plan, plan_id: str, client, models, deadline_s: float = 600.0):
    """get_plan until the plan is done (a PlanRecord) or failed (the test fails)."""
    end = time.monotonic() + deadline_s
    while True:
        status = get_plan.sync(plan_id=plan_id, client=client)
        if isinstance(status, models.PlanRecord):
            return status
        assert isinstance(status, models.PlanStatus), status
        assert status.status.value in ("queued", "running"), status.to_dict()
        assert time.monotonic() < end, status.to_dict()
        time.sleep(0.05)


@pytest.mark.slow
def test_generated_client_against_a_real_server(generated, tmp_path):
    models, types = module("models"), module("types")
    list_tasks = module("api.tasks.list_tasks")
    upload_mesh = module("api.meshes.upload_mesh")
    get_mesh = module("api.meshes.get_mesh")
    evaluate = module("api.evaluations.evaluate_grasp")
    upload_description = module("api.hands.upload_hand_description")
    upload_archive = module("api.hands.upload_hand_archive")
    get_hand = module("api.hands.get_hand")
    list_hands = module("api.hands.list_hands")
    create_plan = module("api.plans.create_plan")
    get_plan = module("api.plans.get_plan")
    get_plan_render = module("api.plans.get_plan_render")

    with Server(tmp_path / "store", tmp_path / "server.log") as server:
        client = generated.AuthenticatedClient(
            base_url=server.url,
            token="unused",  # the server has no key set; the scheme is declared
            prefix="",
            auth_header_name="X-API-Key",
            raise_on_unexpected_status=True,
            timeout=httpx.Timeout(30.0),
        )
        with client:
            tasks = list_tasks.sync(client=client)
            assert isinstance(tasks, models.TaskList)
            assert {t.id for t in tasks.tasks} == set(task_library())

            body = models.BodyUploadMesh(
                file=types.File(payload=io.BytesIO(BOX_STL), file_name="box.stl")
            )
            response = upload_mesh.sync_detailed(client=client, body=body)
            assert response.status_code == 201, response.content
            record = response.parsed
            assert isinstance(record, models.MeshRecord)
            assert record.id == mesh_id(BOX_STL, "stl", 1.0) and record.size == len(BOX_STL)
            assert record.summary.to_dict()["report"]["faces"] == 12
            assert get_mesh.sync(mesh_id=record.id, client=client).id == record.id

            request = models.EvaluationRequest.from_dict(EXAMPLE_3_8)
            result = evaluate.sync(client=client, body=request)
            assert isinstance(result, models.EvaluationResult)
            expected = evaluate_grasp(EXAMPLE_3_8)
            assert result.force_closure is expected["force_closure"] is True
            measures = {
                "force_closure_margin": "force_closure_margin",
                "sigma_min_g": "sigma_min_G",
            }
            measures |= {"mu_t_minmax": "mu_t_minmax", "pm": "pm", "epsilon_l1": "epsilon_l1"}
            for name, key in measures.items():
                assert math.isclose(getattr(result, name), expected[key], rel_tol=1e-12), key
            assert result.rank_g == expected["rank_G"] and result.dimension == expected["dimension"]
            assert result.to_dict() == as_served(json.loads(json.dumps(expected)))

            body = models.BodyUploadHandDescription(
                file=types.File(payload=io.BytesIO(PLANAR_YAML), file_name="pinch.yaml")
            )
            response = upload_description.sync_detailed(client=client, body=body)
            assert response.status_code == 201, response.content
            hand = response.parsed
            assert isinstance(hand, models.HandRecord) and len(hand.id) == 64
            summary = get_hand.sync(hand_id=hand.id, client=client)
            assert isinstance(summary, models.HandSummary)
            expected_hand = json.loads(json.dumps(hand_summary(load_hand("planar-two-finger"))))
            assert close(summary.to_dict(), expected_hand)
            assert summary.dof == 4 and summary.joint_names == expected_hand["joint_names"]

            buffer = io.BytesIO()
            with zipfile.ZipFile(buffer, "w") as archive:
                archive.writestr("toy/toy.urdf", TOY_URDF)
            body = models.BodyUploadHandArchive(
                archive=types.File(payload=io.BytesIO(buffer.getvalue()), file_name="toy.zip"),
                model="toy/toy.urdf",
                palm="palm",
                tips=["a_tip", "b_tip"],
                tip_radius=0.008,
            )
            response = upload_archive.sync_detailed(client=client, body=body)
            assert response.status_code == 201, response.content
            imported = response.parsed
            # k2 mimics k1: three joint variables
            assert imported.summary.dof == 3 and imported.summary.source == "toy/toy.urdf"

            listed = list_hands.sync(client=client)
            uploaded = [h.id for h in listed.hands if h.origin.value == "uploaded"]
            assert uploaded == [hand.id, imported.id]

            # an error is answered with the Problem model the document declares
            missing = get_hand.sync_detailed(hand_id="0" * 64, client=client)
            assert missing.status_code == 404 and isinstance(missing.parsed, models.Problem)
            assert "unknown hand" in missing.parsed.detail

            request = models.PlanRequest.from_dict(
                {
                    "mesh": record.id,
                    "hand": "three-finger",
                    "task": "lift_and_place",
                    "options": {"candidates": 64, "refine": 0, "seed": 1},
                }
            )
            # 202: queued; the plan is polled until it is done (the web page's contract)
            response = create_plan.sync_detailed(client=client, body=request)
            assert response.status_code == 202, response.content
            accepted = response.parsed
            assert isinstance(accepted, models.PlanStatus)
            assert accepted.status.value == "queued" and accepted.progress.stage.value == "queued"
            assert response.headers["location"] == f"/v1/plans/{accepted.id}"
            planned = poll_plan(get_plan, accepted.id, client, models)
            assert isinstance(planned, models.PlanRecord) and planned.found is True
            assert planned.request.options.candidates == 64 and planned.mesh == record.id
            # wait=true: the synchronous form, 201 with the same record
            response = create_plan.sync_detailed(client=client, body=request, wait=True)
            assert response.status_code == 201, response.content
            waited = response.parsed
            assert isinstance(waited, models.PlanRecord) and waited.id != planned.id
            assert waited.top[0].to_dict() == planned.top[0].to_dict()
            again = get_plan.sync(plan_id=planned.id, client=client)
            assert again.to_dict() == planned.to_dict()
            png = get_plan_render.sync_detailed(plan_id=planned.id, client=client)
            assert png.status_code == 200 and png.content.startswith(b"\x89PNG")
