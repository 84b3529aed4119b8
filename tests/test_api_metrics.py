"""``/metrics``: one process's counts in memory, and the totals of all the processes of one
``grasp-planner serve --processes 2`` whichever process answers the scrape."""

from __future__ import annotations

import asyncio
import os
import shutil
import signal
import socket
from pathlib import Path

import pytest
from prometheus_client import CollectorRegistry, generate_latest
from prometheus_client.multiprocess import MultiProcessCollector

from api.app import create_app
from api.metrics import MULTIPROCESS_VARIABLE, Metrics, MetricsMiddleware, server_directory
from api.settings import Settings
from tests.test_api_e2e import wait_ready
from tests.test_api_server import HOST, free_port, servers, start, wait_gone

httpx = pytest.importorskip("httpx")
fastapi_testclient = pytest.importorskip("fastapi.testclient")
TestClient = fastapi_testclient.TestClient

HEALTHZ = 'grasp_planner_requests_total{method="GET",route="/healthz",status="200"}'
UNMATCHED = 'grasp_planner_requests_total{{method="GET",route="unmatched",status="{}"}}'


def sample(text: str, name: str) -> float | None:
    """The value of the sample ``name`` (with its labels) of a Prometheus text, if any."""
    values = [float(line.rsplit(" ", 1)[1]) for line in text.splitlines() if line.startswith(name)]
    assert len(values) <= 1, values
    return values[0] if values else None


def test_one_process_counts_in_memory(tmp_path, monkeypatch):
    monkeypatch.delenv(MULTIPROCESS_VARIABLE, raising=False)
    app = create_app(Settings(storage_dir=tmp_path / "store", workers=2, queue_limit=1))
    assert app.state.metrics.directory is None
    with TestClient(app) as c:
        for _ in range(7):
            assert c.get("/healthz").status_code == 200
        response = c.get("/metrics")
    assert response.headers["content-type"] == "text/plain; version=0.0.4; charset=utf-8"
    text = response.text
    assert sample(text, HEALTHZ) == 7
    assert sample(
        text, 'grasp_planner_request_duration_seconds_count{method="GET",route="/healthz"}'
    )
    assert sample(text, 'grasp_planner_pool_capacity{pool="default"}') == 3
    for name, kind in [
        ("grasp_planner_requests_total", "counter"),
        ("grasp_planner_request_duration_seconds", "histogram"),
        ("grasp_planner_pool_running", "gauge"),
        ("grasp_planner_pool_queue_depth", "gauge"),
        ("grasp_planner_pool_capacity", "gauge"),
        ("grasp_planner_pool_rejected_total", "counter"),
    ]:
        assert text.count(f"# TYPE {name} {kind}\n") == 1, name
    assert "_created" not in text


def test_apps_in_one_process_count_apart(tmp_path, monkeypatch):
    monkeypatch.delenv(MULTIPROCESS_VARIABLE, raising=False)
    with TestClient(create_app(Settings(storage_dir=tmp_path / "a"))) as a:
        a.get("/healthz")
        with TestClient(create_app(Settings(storage_dir=tmp_path / "b"))) as b:
            assert sample(b.get("/metrics").text, HEALTHZ) is None
        assert sample(a.get("/metrics").text, HEALTHZ) == 1


def test_a_request_is_counted_before_its_answer_leaves(monkeypatch):
    """The counter moves as the answer starts, so a scrape after an answer always counts it
    (in any process); an error with no answer yet counts as the 500 it becomes."""
    monkeypatch.delenv(MULTIPROCESS_VARIABLE, raising=False)
    metrics = Metrics()
    seen = []

    async def app(scope, receive, send):
        if scope["path"] == "/boom":
            raise RuntimeError("bug")
        await send({"type": "http.response.start", "status": 204, "headers": []})
        await send({"type": "http.response.body", "body": b""})

    async def receive():
        return {"type": "http.request", "body": b""}

    async def send(message):
        if message["type"] == "http.response.start":  # what the client gets first
            seen.append(sample(metrics.render(), UNMATCHED.format(204)))

    middleware = MetricsMiddleware(app, metrics)
    asyncio.run(middleware({"type": "http", "method": "GET", "path": "/x"}, receive, send))
    assert seen == [1]
    with pytest.raises(RuntimeError):
        asyncio.run(middleware({"type": "http", "method": "GET", "path": "/boom"}, receive, send))
    text = metrics.render()
    assert sample(text, UNMATCHED.format(500)) == 1
    assert (
        sample(text, 'grasp_planner_request_duration_seconds_count{method="GET",route="unmatched"}')
        == 2
    )


def test_each_server_gets_a_fresh_folder_removed_after_it(monkeypatch, tmp_path):
    monkeypatch.setenv(MULTIPROCESS_VARIABLE, str(tmp_path))
    with server_directory() as one, server_directory() as two:
        assert one != two
        assert Path(one).is_dir() and Path(two).is_dir() and not os.listdir(one)
        assert os.environ[MULTIPROCESS_VARIABLE] == two
    assert not Path(one).exists() and not Path(two).exists()
    assert os.environ[MULTIPROCESS_VARIABLE] == str(tmp_path)


def metrics_folder(pid: int) -> Path:
    """The metric folder a server process was given (its environment)."""
    environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    (entry,) = [e for e in environ if e.startswith(MULTIPROCESS_VARIABLE.encode() + b"=")]
    return Path(entry.split(b"=", 1)[1].decode())


def counted_by(folder: Path, pid: int, scratch: Path) -> float:
    """The GET /healthz that the process ``pid`` alone counted (its counter file only)."""
    shutil.rmtree(scratch, ignore_errors=True)
    scratch.mkdir()
    shutil.copy(folder / f"counter_{pid}.db", scratch)
    registry = CollectorRegistry()
    MultiProcessCollector(registry, path=str(scratch))
    return sample(generate_latest(registry).decode(), HEALTHZ) or 0.0


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
@pytest.mark.skipif(not hasattr(socket, "SO_REUSEPORT"), reason="no SO_REUSEPORT")
def test_two_processes_report_their_totals_in_every_scrape(tmp_path, monkeypatch):
    """Requests spread over both processes (each counts some); every scrape, whichever process
    answers it, gives their sum. A folder in the environment is not used: each server makes
    its own and removes it when it stops."""
    shared = tmp_path / "not-this-one"
    shared.mkdir()
    monkeypatch.setenv(MULTIPROCESS_VARIABLE, str(shared))  # start() passes os.environ on
    port = free_port()
    process = start(tmp_path / "store", port, processes=2)
    monkeypatch.delenv(MULTIPROCESS_VARIABLE)
    url = f"http://{HOST}:{port}"
    try:
        wait_ready(process, url)
        pids = servers(process.pid)
        assert len(pids) == 2
        (folder,) = {metrics_folder(pid) for pid in pids}
        assert folder != shared and folder.is_dir()
        made = 0
        # fresh connections, spread by the kernel over both: until each process counted some
        while made < 400:
            for _ in range(10):
                with httpx.Client(base_url=url, timeout=20) as c:
                    assert c.get("/healthz").status_code == 200
                made += 1
            each = {pid: counted_by(folder, pid, tmp_path / "one") for pid in pids}
            if all(each.values()):
                break
        assert all(each.values()), each
        assert sum(each.values()) == made
        for _ in range(8):  # fresh connections: both processes answer scrapes
            with httpx.Client(base_url=url, timeout=20) as c:
                text = c.get("/metrics").text
            assert sample(text, HEALTHZ) == made
            assert text.count("# TYPE grasp_planner_requests_total counter\n") == 1
            # the gauges add up the live processes: WORKERS 1 + QUEUE_LIMIT 16 each
            assert sample(text, 'grasp_planner_pool_capacity{pool="default"}') == 34
        assert not os.listdir(shared)
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=60) == 0
        assert not folder.exists()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
@pytest.mark.skipif(not hasattr(socket, "SO_REUSEPORT"), reason="no SO_REUSEPORT")
def test_servers_of_a_killed_supervisor_remove_their_folder(tmp_path):
    port = free_port()
    process = start(tmp_path / "store", port, processes=2)
    try:
        wait_ready(process, f"http://{HOST}:{port}")
        pids = servers(process.pid)
        (folder,) = {metrics_folder(pid) for pid in pids}
        assert folder.is_dir()
        process.kill()  # SIGKILL: the supervisor removes nothing
        process.wait()
        assert wait_gone(pids, 60) == set()
        assert not folder.exists()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
