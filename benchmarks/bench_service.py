"""Load benchmark of the HTTP service (issue 6): ``POST /v1/evaluations`` under concurrency.

What it does, in one run:

1. **Baseline**: the same ``planner.evaluate.evaluate_grasp`` call made directly in a Python
   loop in this process (one thread) for ``--direct-seconds``: evaluations per second.
2. **Service**: ``uvicorn api.app:create_app --factory`` started in a subprocess on a free
   loopback port (as ``tests/test_api_e2e.py`` does), with ``--processes`` uvicorn worker
   processes, ``--pool-workers`` threads per process and ``--queue-limit``; ``--clients``
   concurrent clients (one asyncio loop, ``httpx.AsyncClient``, keep-alive) post the same
   grasp for ``--seconds``. A 429 is counted and the client waits its ``Retry-After`` (as a
   well-behaved client does) before trying again; transport errors and other statuses are
   counted as errors. Reported: evaluations/s (200 answers), p50/p95/p99 latency of the 200
   answers, 429s, errors, and the ratio service / direct.

Each answer's ``pm`` is checked against the direct call's; a mismatch exits with status 1.
The clients run on the same machine as the server and take some of its CPU (one core at
most, usually far less).

Grasps (``--grasp``): ``example_3_8`` (``docs/examples/example_3_8.json``: the planar
two-finger grasp of Example 3-8 with its J_h) or ``sphere`` (three contacts on a sphere with a
9 x 9 J_h and the lift_and_place task, ``docs/examples/sphere_three_fingers.json``).

Run from the repository root::

    python benchmarks/bench_service.py [--grasp example_3_8] [--clients 32] [--seconds 20]
        [--processes 1] [--pool-workers 2] [--queue-limit 16] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.machine import cpu_model  # noqa: E402
from planner.evaluate import evaluate_grasp  # noqa: E402

HOST = "127.0.0.1"
GRASPS = {
    "example_3_8": ROOT / "docs/examples/example_3_8.json",
    "sphere": ROOT / "docs/examples/sphere_three_fingers.json",
}
TARGET = 300.0
"""Evaluations per second the issue asks for on this 2-core machine."""


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def direct_rate(body: dict, seconds: float) -> tuple[float, float]:
    """Evaluations per second and the median seconds of one call, in this thread."""
    for _ in range(3):
        evaluate_grasp(body)
    times = []
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        t = time.perf_counter()
        evaluate_grasp(body)
        times.append(time.perf_counter() - t)
    return len(times) / (time.perf_counter() - start), float(np.median(times))


class Server:
    """The service in a subprocess; stopped on exit."""

    def __init__(self, storage: Path, processes: int, pool_workers: int, queue_limit: int):
        self.port = free_port()
        self.url = f"http://{HOST}:{self.port}"
        env = os.environ | {
            "GRASP_PLANNER_STORAGE_DIR": str(storage),
            "GRASP_PLANNER_WORKERS": str(pool_workers),
            "GRASP_PLANNER_QUEUE_LIMIT": str(queue_limit),
        }
        env.pop("GRASP_PLANNER_API_KEY", None)
        command = [sys.executable, "-m", "uvicorn", "api.app:create_app", "--factory"]
        command += ["--host", HOST, "--port", str(self.port), "--log-level", "warning"]
        command += ["--no-access-log", "--workers", str(processes)]
        self.log = (storage / "server.log").open("ab")
        self.process = subprocess.Popen(
            command, cwd=ROOT, env=env, stdout=self.log, stderr=subprocess.STDOUT
        )

    def __enter__(self) -> Server:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"server exited with {self.process.returncode}")
            try:
                if httpx.get(self.url + "/readyz", timeout=1.0).status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        self.__exit__()
        raise TimeoutError("server not ready after 60 s")

    def __exit__(self, *exc) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=15)
        self.log.close()


async def load(url: str, body: dict, clients: int, seconds: float, pm: float) -> dict:
    payload = json.dumps(body).encode()
    headers = {"content-type": "application/json"}
    latencies: list[float] = []
    statuses: Counter[int] = Counter()
    errors: Counter[str] = Counter()
    mismatches = 0
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=url, limits=limits, timeout=60.0) as client:
        # warm up: every worker process imports and compiles its first request
        for _ in range(4):
            await client.post("/v1/evaluations", content=payload, headers=headers)
        stop = time.perf_counter() + seconds

        async def one_client() -> None:
            nonlocal mismatches
            while time.perf_counter() < stop:
                t = time.perf_counter()
                try:
                    response = await client.post(
                        "/v1/evaluations", content=payload, headers=headers
                    )
                except httpx.HTTPError as exc:
                    errors[type(exc).__name__] += 1
                    continue
                statuses[response.status_code] += 1
                if response.status_code == 200:
                    latencies.append(time.perf_counter() - t)
                    if response.json()["pm"] != pm:
                        mismatches += 1
                elif response.status_code == 429:
                    await asyncio.sleep(float(response.headers.get("retry-after", "1")))
                else:
                    errors[f"HTTP {response.status_code}"] += 1

        start = time.perf_counter()
        await asyncio.gather(*(one_client() for _ in range(clients)))
        elapsed = time.perf_counter() - start
    lat = np.array(latencies) * 1e3 if latencies else np.array([np.nan])
    return {
        "seconds": elapsed,
        "ok": len(latencies),
        "rate": len(latencies) / elapsed,
        "p50_ms": float(np.percentile(lat, 50)),
        "p95_ms": float(np.percentile(lat, 95)),
        "p99_ms": float(np.percentile(lat, 99)),
        "status_429": statuses.get(429, 0),
        "errors": dict(errors),
        "pm_mismatches": mismatches,
    }


def machine() -> dict:
    load1, load5, _ = os.getloadavg()
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu_model(),
        "logical_cores": os.cpu_count(),
        "numpy": np.__version__,
        "loadavg_1_5_min_before": [round(load1, 2), round(load5, 2)],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grasp", choices=sorted(GRASPS), default="example_3_8")
    parser.add_argument("--clients", type=int, default=32)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--direct-seconds", type=float, default=10.0)
    parser.add_argument("--processes", type=int, default=1, help="uvicorn worker processes")
    parser.add_argument("--pool-workers", type=int, default=2, help="threads per process")
    parser.add_argument("--queue-limit", type=int, default=16)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    body = json.loads(GRASPS[args.grasp].read_text())
    info = machine()
    expected_pm = evaluate_grasp(body)["pm"]
    rate, median = direct_rate(body, args.direct_seconds)
    with tempfile.TemporaryDirectory(prefix="bench-service-") as folder:
        with Server(Path(folder), args.processes, args.pool_workers, args.queue_limit) as server:
            result = asyncio.run(load(server.url, body, args.clients, args.seconds, expected_pm))
    out = {
        "machine": info,
        "config": vars(args),
        "direct": {"rate": rate, "median_ms": median * 1e3},
        "service": result,
        "ratio_service_over_direct": result["rate"] / rate,
        "target": TARGET,
        "met": result["rate"] >= TARGET,
        "loadavg_1_min_after": round(os.getloadavg()[0], 2),
    }
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"Machine: {info}")
        print(
            f"config: grasp {args.grasp}, {args.clients} clients, {args.seconds:g} s, "
            f"{args.processes} uvicorn process(es) x {args.pool_workers} pool threads, "
            f"queue limit {args.queue_limit}"
        )
        print(f"direct: {rate:.1f} evaluations/s (median {median * 1e3:.2f} ms), one thread")
        print(
            f"service: {result['rate']:.1f} evaluations/s ({result['ok']} in "
            f"{result['seconds']:.1f} s); latency p50 {result['p50_ms']:.1f} ms, "
            f"p95 {result['p95_ms']:.1f} ms, p99 {result['p99_ms']:.1f} ms; "
            f"429s {result['status_429']}; errors {result['errors'] or 0}"
        )
        print(f"service / direct = {out['ratio_service_over_direct']:.2f}")
        verdict = "MET" if out["met"] else "NOT MET"
        print(f"target >= {TARGET:g} evaluations/s: {verdict}")
        print(f"load average (1 min) after: {out['loadavg_1_min_after']}")
    return 1 if result["pm_mismatches"] else 0


if __name__ == "__main__":
    sys.exit(main())
