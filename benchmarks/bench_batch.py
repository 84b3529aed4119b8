"""Batch planning throughput (issue 7): items per minute with 1 and 2 local worker processes
and with a local Ray, the parallel efficiency from 1 to 2 workers, and Ray's overhead per
item against the process pool.

    python benchmarks/bench_batch.py [--objects N] [--tasks T1,T2,...]

Items: the first N YCB objects (default all 78) x the tasks (default lift_and_place, pour,
hand_over) with the three-finger hand and default plan options. Every configuration plans
the same items from a warm disk cache of the objects' conforming coefficients (one untimed
pass first), into its own output file; the results of all configurations must be equal
(same seeds, same grasps), which the script checks.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import cpu_model

from planner.batch import ProcessExecutor, RayExecutor, load_manifest, run_batch
from planner.geometry.ycb import fetch_ycb, ycb_ids


def _results(path: Path) -> dict[str, dict]:
    out = {}
    for line in path.read_text().splitlines():
        record = json.loads(line)
        record["_seconds"] = record.pop("seconds", None)
        if record["ok"]:
            record["result"].pop("timings", None)
            for refinement in record["result"]["refinements"]:
                refinement.pop("seconds", None)
        out[record["key"]] = record
    return out


def _run(name: str, items: list, executor, folder: Path) -> tuple[float, dict]:
    out = folder / f"{name}.jsonl"
    start = time.perf_counter()
    summary = run_batch(items, out, executor)
    seconds = time.perf_counter() - start
    rate = 60.0 * summary.done / seconds
    print(f"{name:>10}: {summary.done} items in {seconds:7.1f} s = {rate:6.1f} items/min")
    return seconds, _results(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=78)
    parser.add_argument("--tasks", default="lift_and_place,pour,hand_over")
    args = parser.parse_args()
    fetch_ycb()
    meshes = [f"ycb:{i}" for i in ycb_ids()[: args.objects]]
    tasks = args.tasks.split(",")
    items = load_manifest({"product": {"mesh": meshes, "hand": ["three-finger"], "task": tasks}})
    print(f"machine: {cpu_model()}; {len(items)} items ({len(meshes)} objects x {len(tasks)})")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        warm = load_manifest(
            {
                "defaults": {"options": {"candidates": 1, "refine": 0}},
                "product": {"mesh": meshes, "hand": ["three-finger"]},
            }
        )
        run_batch(warm, folder / "warm.jsonl", ProcessExecutor(2))  # fills the disk cache
        t1, r1 = _run("1 process", items, ProcessExecutor(1), folder)
        t2, r2 = _run("2 processes", items, ProcessExecutor(2), folder)
        tr, rr = _run("ray (2)", items, RayExecutor(workers=2), folder)
    for name, run in (("1 process", r1), ("2 processes", r2), ("ray (2)", rr)):
        seconds = [r.pop("_seconds") for r in run.values()]
        cut = sum(r["ok"] and r["result"]["budget_exhausted"] for r in run.values())
        mean = sum(seconds) / len(seconds)
        print(f"{name:>12}: mean {mean:.2f} s per item; {cut} cut by the time budget")
    differ = [k for k in r1 if not r1[k] == r2.get(k) == rr.get(k)]
    cut_any = [
        k
        for k in differ
        if any(run[k]["ok"] and run[k]["result"]["budget_exhausted"] for run in (r1, r2, rr))
    ]
    print(
        f"results equal across the three runs: {len(r1) - len(differ)}/{len(r1)} items; of the "
        f"{len(differ)} that differ, {len(cut_any)} were cut by the time budget in some run"
    )
    print(f"parallel efficiency 1 -> 2 processes: {t1 / (2 * t2):.1%} (target >= 85%)")
    print(f"ray overhead per item vs 2 processes: {(tr - t2) / len(items) * 1000:+.0f} ms")
    found = sum(r["ok"] and r["result"]["found"] for r in r1.values())
    print(f"grasps found: {found} of {len(items)}")


if __name__ == "__main__":
    main()
