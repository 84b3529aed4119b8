"""Jobs (issue 7, the service part): ``POST /v1/jobs`` takes a ``planner.batch`` manifest,
the service's runner plans every item once (each result equals ``planner.batch.run_item`` of
the item), results are JSON lines paged with offset and limit, a cancel stops new items, and
a server killed with SIGKILL finishes its job after a restart with every item recorded once."""

from __future__ import annotations

import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("fastapi")
httpx = pytest.importorskip("httpx")

from fastapi.testclient import TestClient  # noqa: E402

from api.app import create_app  # noqa: E402
from api.settings import Settings  # noqa: E402
from planner.batch import load_manifest, run_item  # noqa: E402
from planner.hands.description import load_hand  # noqa: E402
from planner.hands.description_writer import hand_to_dict  # noqa: E402
from planner.serialize import jsonable  # noqa: E402
from tests.test_api import BOX_STL, assert_problem  # noqa: E402
from tests.test_api_e2e import wait_ready  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FAST = {"candidates": 24, "refine": 0, "pool_size": 64, "top_k": 1, "time_budget": 30.0}
"""Small plans with a budget (the server's most) no busy machine reaches: results compared item
by item must not depend on the clock (a budget-cut plan is flagged and not reproducible)."""
SMALL = {
    "defaults": {"options": FAST},
    "product": {
        "mesh": ["sample:box", "sample:mug"],
        "hand": ["three-finger"],
        "task": ["lift_and_place", "pour"],
    },
}
JOB_TIMEOUT = 180.0
NDJSON = "application/x-ndjson"


def comparable(line: dict) -> dict:
    """A result line without what depends on the clock; a budget-cut one compares nothing."""
    out = json.loads(json.dumps(line))
    out.pop("seconds", None)
    if out.get("ok"):
        assert not out["result"]["budget_exhausted"], out["result"]["budget_cut"]
        out["result"].pop("timings", None)
    return out


def make_client(storage: Path, **overrides) -> TestClient:
    return TestClient(create_app(Settings(storage_dir=storage, **overrides)))


def post_job(client, manifest: dict) -> dict:
    response = client.post("/v1/jobs", json=manifest)
    assert response.status_code == 201, response.text
    return response.json()


def wait_for(
    client, job_id: str, ready, timeout: float = JOB_TIMEOUT, states=("queued", "running")
) -> dict:
    """Poll ``GET /v1/jobs/{id}`` until ``ready(job)``; meanwhile it is in one of ``states``."""
    deadline = time.monotonic() + timeout
    while True:
        response = client.get(f"/v1/jobs/{job_id}")
        assert response.status_code == 200, response.text
        job = response.json()
        if ready(job):
            return job
        assert job["state"] in states, job
        assert time.monotonic() < deadline, f"job not ready after {timeout} s: {job}"
        time.sleep(0.05)


def finished(job: dict) -> bool:
    return job["state"] not in ("queued", "running")


def results(client, job_id: str, **params) -> list[dict]:
    response = client.get(f"/v1/jobs/{job_id}/results", params=params or {"limit": 1000})
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == NDJSON
    assert response.text == "" or response.text.endswith("\n")
    return [json.loads(line) for line in response.text.splitlines()]


def assert_once_each(lines: list[dict]) -> dict[str, dict]:
    keys = [line["key"] for line in lines]
    assert len(keys) == len(set(keys)), "an item was recorded twice"
    return {line["key"]: comparable(line) for line in lines}


# --------------------------------------------------------------------------------------------
# a small job, run once for the module
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_job(tmp_path_factory):
    """The client (still open), the job after it is done and its result lines."""
    storage = tmp_path_factory.mktemp("jobs") / "store"
    with make_client(storage) as client:
        created = post_job(client, SMALL)
        job = wait_for(client, created["id"], finished)
        yield client, created, job, results(client, created["id"])


@pytest.fixture(scope="module")
def reference():
    """``run_item`` of every item of SMALL, by key, uninterrupted, in this process."""
    return {item["key"]: comparable(run_item(item)) for item in load_manifest(SMALL)}


def test_small_job_runs_to_done_and_equals_run_item(small_job, reference):
    _, created, job, lines = small_job
    assert set(created) == {"id", "state", "total"}
    assert created["state"] == "queued" and created["total"] == 4
    assert job["state"] == "done" and job["error"] is None
    assert (job["total"], job["done"], job["failed"]) == (4, 4, 0)
    assert job["found"] == sum(line["result"]["found"] for line in lines)
    assert job["progress"] == 1.0 and job["eta_seconds"] == 0.0 and job["rate"] > 0
    assert job["created"] <= job["started"] <= job["finished"]
    # one line per item, the keys of load_manifest of the same manifest
    recorded = assert_once_each(lines)
    assert set(recorded) == {item["key"] for item in load_manifest(SMALL)}
    assert recorded == reference
    assert job["found"] >= 2  # a meaningful job, not a list of failures


def test_results_are_paged_in_insertion_order(small_job):
    client, created, _, lines = small_job
    url = f"/v1/jobs/{created['id']}/results"
    pages = [results(client, created["id"], offset=o, limit=3) for o in (0, 3, 6)]
    assert [len(p) for p in pages] == [3, 1, 0]
    assert pages[0] + pages[1] == lines
    assert results(client, created["id"], offset=1, limit=2) == lines[1:3]
    assert results(client, created["id"]) == lines[:100]  # default limit 100
    as_json = client.get(url, headers={"accept": "application/json"})
    assert as_json.headers["content-type"] == "application/json" and as_json.json() == lines
    for bad in ({"limit": 0}, {"limit": 1001}, {"offset": -1}, {"limit": "x"}):
        assert_problem(client.get(url, params=bad), 422)


def test_cancel_of_a_done_job_is_409_and_jobs_are_listed(small_job):
    client, created, job, _ = small_job
    assert_problem(client.delete(f"/v1/jobs/{created['id']}"), 409, "is done")
    assert client.get(f"/v1/jobs/{created['id']}").json() == job
    listed = client.get("/v1/jobs").json()["jobs"]
    assert [j["id"] for j in listed] == [created["id"]] and listed[0] == job


def test_openapi_lists_the_job_operations(small_job):
    client = small_job[0]
    spec = client.get("/openapi.json").json()
    ids = {op["operationId"] for path in spec["paths"].values() for op in path.values()}
    assert {"create_job", "get_job", "get_job_results", "cancel_job", "list_jobs"} <= ids
    content = spec["paths"]["/v1/jobs/{job_id}/results"]["get"]["responses"]["200"]["content"]
    assert NDJSON in content


# --------------------------------------------------------------------------------------------
# refused manifests
# --------------------------------------------------------------------------------------------


def _one(**fields) -> dict:
    return {"items": [{"mesh": "sample:box", "task": "lift_and_place", "options": FAST, **fields}]}


@pytest.mark.parametrize(
    ("manifest", "detail"),
    [
        (_one(mesh="/etc/passwd"), "item 0: mesh: expected an uploaded mesh id"),
        (_one(mesh="meshes/box.stl"), "item 0: mesh: expected an uploaded mesh id"),
        (_one(mesh="../x.stl"), "item 0: mesh: expected an uploaded mesh id"),
        (_one(mesh=str(ROOT / "meshes/box.stl")), "item 0: mesh: expected an uploaded mesh id"),
        (_one(mesh="f" * 64), "item 0: mesh: unknown mesh id"),
        (_one(mesh="sample:nothing"), "item 0: mesh: unknown sample"),
        (_one(mesh="ycb:999_nothing"), "item 0: mesh: unknown YCB id"),
        (_one(hand="no-such-hand"), "item 0: hand: unknown hand"),
        (_one(hand=str(ROOT / "planner/hands/builtin/three-finger.yaml")), "item 0: hand:"),
        (_one(hand="0" * 64), "item 0: hand: unknown hand"),
        (_one(task="no_such_task"), "item 0: task: unknown library task id"),
        (_one(seed=-1), "item 0: seed"),
        (_one(seed=2**64), "item 0: seed: at most"),
        (_one(colour="red"), "item 0: unknown field(s) ['colour']"),
        (_one(options={"speed": 2}), "item 0: options: unknown field(s) ['speed']"),
        (_one(options={"candidates": 0}), "item 0: options.candidates"),
        (_one(options={"candidates": 5000}), "item 0: options.candidates: at most 4096"),
        (_one(options={"time_budget": 31}), "item 0: options.time_budget: at most 30 s"),
        (_one(options={"measure": "best"}), "item 0: options.measure"),
        (_one(options={"pool_size": 10**6}), "item 0: options.pool_size"),
        # checked against the item's hand, as POST /v1/plans checks them
        (
            _one(options={"fingers": "finger1,pinky"}),
            "item 0: options.fingers: hand 'three-finger' has no finger 'pinky'; allowed: ",
        ),
        (
            {
                "items": [
                    {"mesh": "sample:box"},
                    {"mesh": "sample:mug", "options": {"fingers": "x"}},
                ]
            },
            "item 1: options.fingers: hand 'three-finger' has no finger 'x'",
        ),
        (_one(options={"fingers": "thumb,thumb"}), "item 0: options.fingers: a finger is named"),
        (
            {"items": [{"mesh": "sample:box"}, {"mesh": "sample:mug", "hand": "/etc/passwd"}]},
            "item 1: hand:",
        ),
        ({"items": [{"mesh": "sample:box"}, {"mesh": "sample:box"}]}, "item 1: duplicates item 0"),
        ({"items": [{"task": "pour"}]}, "item 0: field 'mesh' is required"),
        ({"product": {"mesh": []}}, "product.mesh: expected a non-empty list"),
        ({}, "no items"),
        ({"jobs": []}, "jobs"),
        ({"items": "sample:box"}, "items"),
    ],
)
def test_bad_manifests_are_422_naming_the_field(tmp_path, manifest, detail):
    with make_client(tmp_path / "store") as client:
        problem = assert_problem(client.post("/v1/jobs", json=manifest), 422, detail)
        assert client.get("/v1/jobs").json() == {"jobs": []}  # nothing was stored
    if detail.startswith("item"):
        assert problem["detail"].startswith(detail.split(":")[0] + ":")
    assert not (tmp_path / "store" / "meshes").exists()


def test_too_many_items_is_413(tmp_path):
    with make_client(tmp_path / "store", max_job_items=3) as client:
        assert_problem(client.post("/v1/jobs", json=SMALL), 413, "at most 3 per job")
        # a product is counted before it is expanded
        huge = {"product": {"mesh": ["sample:box"] * 1000, "seed": list(range(1000))}}
        assert_problem(client.post("/v1/jobs", json=huge), 413, "1000000 items")


def test_unknown_job_id_is_404(tmp_path):
    with make_client(tmp_path / "store") as client:
        unknown = "0" * 32
        for response in (
            client.get(f"/v1/jobs/{unknown}"),
            client.get(f"/v1/jobs/{unknown}/results"),
            client.delete(f"/v1/jobs/{unknown}"),
        ):
            assert_problem(response, 404, "unknown job id")


# --------------------------------------------------------------------------------------------
# uploads, cancel, resume
# --------------------------------------------------------------------------------------------


def test_uploaded_mesh_and_hand_are_files_the_server_writes(tmp_path):
    storage = tmp_path / "store"
    with make_client(storage) as client:
        mesh = client.post("/v1/meshes", files={"file": ("box.stl", BOX_STL)}).json()["id"]
        description = json.loads(json.dumps(jsonable(hand_to_dict(load_hand("three-finger")))))
        hand = client.post("/v1/hands", json=description).json()["id"]
        manifest = {"items": [{"mesh": mesh, "hand": hand, "task": "lift_and_place", "seed": 1}]}
        manifest["defaults"] = {"options": FAST}
        created = post_job(client, manifest)
        job = wait_for(client, created["id"], finished)
        assert job["state"] == "done" and job["done"] == 1, job
        (line,) = results(client, created["id"])
    mesh_file = storage / "meshes" / f"{mesh}.stl"
    hand_file = storage / "job-hands" / f"{hand}.json"
    assert mesh_file.read_bytes() == BOX_STL
    assert json.loads(hand_file.read_text()) == description
    # the client sees its references, never the server's paths
    assert line["item"]["mesh"] == mesh and line["item"]["hand"] == hand
    assert line["ok"] and line["result"]["found"] and line["result"]["mesh"] == mesh
    (item,) = load_manifest(manifest)
    assert line["key"] == item["key"]
    expected = run_item({**item, "mesh": str(mesh_file), "hand": str(hand_file)})
    expected["result"]["mesh"], expected["item"] = mesh, line["item"]
    assert comparable(line) == comparable(expected)


@pytest.mark.slow  # about 10 s: the README's suite stays near five minutes
def test_cancel_stops_new_items_and_the_record_stays_consistent(tmp_path):
    manifest = {
        "defaults": {"options": FAST},
        "product": {
            "mesh": ["sample:box", "sample:mug"],
            "hand": ["three-finger", "four-finger"],
            "task": ["lift_and_place", "pour"],
            "seed": [0, 1, 2],
        },
    }
    keys = {item["key"] for item in load_manifest(manifest)}
    with make_client(tmp_path / "store", job_workers=1) as client:
        created = post_job(client, manifest)
        assert created["total"] == len(keys) == 24
        wait_for(client, created["id"], lambda job: job["done"] >= 1)
        cancel = client.delete(f"/v1/jobs/{created['id']}")
        assert cancel.status_code == 200, cancel.text
        assert cancel.json()["state"] == "cancelled"
        # the running items finish and are recorded; then the job has its finished time
        job = wait_for(
            client, created["id"], lambda job: job["finished"] is not None, states=("cancelled",)
        )
        assert job["state"] == "cancelled" and 1 <= job["done"] < job["total"], job
        lines = results(client, created["id"])
        recorded = assert_once_each(lines)
        assert len(recorded) == job["done"] and set(recorded) <= keys
        time.sleep(1.5)
        assert client.get(f"/v1/jobs/{created['id']}").json() == job  # unchanged
        assert results(client, created["id"]) == lines
        assert_problem(client.delete(f"/v1/jobs/{created['id']}"), 409, "is cancelled")
    # and after a restart: a cancelled job is not resumed
    with make_client(tmp_path / "store") as client:
        time.sleep(1.0)
        assert client.get(f"/v1/jobs/{created['id']}").json() == job
    by_key = {item["key"]: item for item in load_manifest(manifest)}
    for key, line in recorded.items():
        assert line == comparable(run_item(by_key[key]))


def test_a_stopped_job_is_resumed_at_startup_without_recording_an_item_twice(tmp_path):
    """A job left running with one item recorded (what a killed server leaves): the next
    start runs the three others and never records the first one again."""
    storage = tmp_path / "store"
    app = create_app(Settings(storage_dir=storage))  # no lifespan: the runner is not started
    store = app.state.store
    items = load_manifest(SMALL)
    store.put_job("a" * 32, SMALL, items, {})
    assert store.start_job("a" * 32)
    first = run_item(items[0])
    assert store.put_result("a" * 32, first)
    assert not store.put_result("a" * 32, {**first, "seconds": 0.0})  # INSERT OR IGNORE
    store.close()
    with make_client(storage) as client:
        job = wait_for(client, "a" * 32, finished)
        assert job["state"] == "done" and job["done"] == 4
        lines = results(client, "a" * 32)
    assert lines[0] == json.loads(json.dumps(first))  # the stored line, not a second run
    assert set(assert_once_each(lines)) == {item["key"] for item in items}


# --------------------------------------------------------------------------------------------
# a real server, SIGKILLed and restarted
# --------------------------------------------------------------------------------------------

HOST = "127.0.0.1"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


class Server:
    """``uvicorn api.app:create_app --factory`` in its own session (process group), so the
    server and the workers of its process pool are killed together."""

    def __init__(self, storage: Path, log: Path, port: int):
        self.url = f"http://{HOST}:{port}"
        env = os.environ | {
            "GRASP_PLANNER_STORAGE_DIR": str(storage),
            "GRASP_PLANNER_WORKERS": "1",
            "GRASP_PLANNER_JOB_WORKERS": "1",
        }
        env.pop("GRASP_PLANNER_API_KEY", None)
        command = [sys.executable, "-m", "uvicorn", "api.app:create_app", "--factory"]
        command += ["--host", HOST, "--port", str(port), "--log-level", "warning"]
        with log.open("ab") as out:
            self.process = subprocess.Popen(
                command,
                cwd=ROOT,
                env=env,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        try:
            wait_ready(self.process, self.url)
        except (RuntimeError, TimeoutError):
            self.kill()
            raise AssertionError(f"server not ready: {log.read_text()[-2000:]}") from None

    def kill(self) -> None:
        """SIGKILL the whole process group (the server and its pool's workers)."""
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.process.wait(timeout=10)


@pytest.mark.slow
def test_sigkilled_server_finishes_its_job_after_a_restart_exactly_once(tmp_path):
    manifest = {
        "defaults": {"options": FAST},
        "product": {
            "mesh": ["sample:box", "sample:mug"],
            "hand": ["three-finger", "four-finger"],
            "task": ["lift_and_place", "pour"],
        },
    }
    items = load_manifest(manifest)
    storage, log, port = tmp_path / "store", tmp_path / "server.log", free_port()
    server = Server(storage, log, port)
    try:
        with httpx.Client(base_url=server.url, timeout=20) as c:
            created = post_job(c, manifest)
            assert created["total"] == len(items) == 8
            before = wait_for(c, created["id"], lambda job: job["done"] >= 2)
    finally:
        server.kill()
    with sqlite3.connect(storage / "grasp-planner.sqlite3") as db:
        (partial,) = db.execute("SELECT COUNT(*) FROM job_results").fetchone()
        (state,) = db.execute("SELECT state FROM jobs").fetchone()
    assert 2 <= partial < len(items) and state == "running"

    server = Server(storage, log, port)  # the same port: nothing of the killed one holds it
    try:
        with httpx.Client(base_url=server.url, timeout=20) as c:
            job = wait_for(c, created["id"], finished)
            lines = results(c, created["id"])
    finally:
        server.kill()
    assert job["state"] == "done" and job["done"] == job["total"] == 8, job
    assert job["started"] == before["started"]  # resumed, not restarted
    recorded = assert_once_each(lines)
    assert set(recorded) == {item["key"] for item in items}
    assert recorded == {item["key"]: comparable(run_item(item)) for item in items}
