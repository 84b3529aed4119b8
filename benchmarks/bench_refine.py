"""Benchmark the CasADi refinement (stage 2): exact derivatives against finite differences.

For each object (the first ``--objects`` of the 78 YCB objects, in id order) the planner runs
stage 1 only (``PlanOptions(seed=0, refine=0, time_budget=120)``: never cut, so the same
grasps on every run; three-finger hand, ``--task``), and its best
``--grasps`` grasps are refined twice in this process, one after the other:

1. **exact**: ``planner.optimize.refine_grasp(problem, grasp)`` (PM lifted by
   :mod:`planner.lifted`, IPOPT with exact gradients and Hessians);
2. **finite differences** (the baseline): ``refine_grasp(..., derivatives="finite
   differences")`` (the numpy PM in a callback, batched central differences, L-BFGS).

Reported per variant: how often IPOPT ends ``Solve_Succeeded`` or
``Solved_To_Acceptable_Level``, the median iterations and seconds per refinement, how many
refinements were accepted (valid and better once back on the mesh), the mean of refined PM /
starting PM (1 when rejected), and for the exact variant the median and largest relative
|lifted PM - numpy PM| at converged solutions (the lifted form's exactness). The seconds ratio
exact / finite differences is per refinement, in the same process. Exit status 1 if a
converged exact refinement's lifted PM differs from the numpy PM by more than
:data:`GAP_LIMIT`.

Run from the repository root (the YCB meshes fetched)::

    PYTHONPATH=. python benchmarks/bench_refine.py [--objects 78] [--grasps 1] [--json out.json]
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import casadi  # noqa: E402
import numpy as np  # noqa: E402
from machine import cpu_model  # noqa: E402  (benchmarks/machine.py, beside this script)

from planner.geometry.ycb import ycb_ids  # noqa: E402
from planner.optimize import refine_grasp  # noqa: E402
from planner.plan import PlanOptions, plan  # noqa: E402
from planner.problem import planning_problem  # noqa: E402

CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
GAP_LIMIT = 1e-4
"""A converged lifted PM farther than this (relative) from the numpy PM means a wrong form
(an interior eigenvalue would be off by percents); below it, the gap is the equations'
residual (1e-12) amplified by the measure's conditioning (median 3e-13 on YCB, worst 7e-6)."""
VARIANTS = ("exact", "finite differences")


def _rows(objects: list[str], task: str, grasps: int) -> list[dict]:
    rows = []
    for name in objects:
        options = PlanOptions(seed=0, refine=0, top_k=grasps, time_budget=120.0)
        result = plan(f"ycb:{name}", "three-finger", task, options)
        problem = planning_problem(f"ycb:{name}", "three-finger", task, options)
        for rank, grasp in enumerate(result.top[:grasps]):
            row = {"object": name, "rank": rank}
            for variant in VARIANTS:
                start = time.perf_counter()
                _, report = refine_grasp(problem, grasp, derivatives=variant)
                row[variant] = report | {"seconds": time.perf_counter() - start}
            rows.append(row)
            print(json.dumps({k: row[k] for k in ("object", "rank")} | {
                v: {k: row[v][k] for k in ("status", "iterations", "seconds", "accepted")}
                for v in VARIANTS}), flush=True)  # fmt: skip
    return rows


def _gain(report: dict) -> float:
    """Refined PM / starting PM (1 when the refinement was rejected)."""
    return (report["pm_after"] if report["accepted"] else report["pm_before"]) / report["pm_before"]


def _summary(rows: list[dict]) -> dict:
    out = {}
    for variant in VARIANTS:
        reports = [r[variant] for r in rows]
        lifted = [r for r in reports if r["derivatives"] == "exact"]
        gaps = [
            abs(r["pm_lifted"] - r["pm_nlp"]) / max(abs(r["pm_nlp"]), 1e-300)
            for r in lifted
            if r["status"] in CONVERGED
        ]
        out[variant] = {
            "refinements": len(reports),
            "with exact derivatives": len(lifted),
            "converged": sum(r["status"] in CONVERGED for r in reports),
            "median iterations": float(np.median([r["iterations"] for r in reports])),
            "median seconds": float(np.median([r["seconds"] for r in reports])),
            "accepted": sum(r["accepted"] for r in reports),
            "mean refined / start PM": float(np.mean([_gain(r) for r in reports])),
            "relative |lifted - numpy| PM when converged, median": (
                float(np.median(gaps)) if gaps else None
            ),
            "relative |lifted - numpy| PM when converged, largest": max(gaps, default=None),
        }
    ratios = [r["exact"]["seconds"] / r["finite differences"]["seconds"] for r in rows]
    out["median seconds ratio exact / finite differences"] = float(np.median(ratios))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=78)
    parser.add_argument("--grasps", type=int, default=1, help="grasps refined per object")
    parser.add_argument("--task", default="lift_and_place")
    parser.add_argument("--json", help="write every row and the summary here")
    args = parser.parse_args(argv)
    rows = _rows(ycb_ids()[: args.objects], args.task, args.grasps)
    summary = _summary(rows)
    machine = {"cpu": cpu_model(), "cores": os.cpu_count(), "python": platform.python_version(),
               "numpy": np.__version__, "casadi": casadi.__version__}  # fmt: skip
    print(json.dumps({"machine": machine, "summary": summary}, indent=2))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "summary": summary}, f, indent=1, default=str)
    gap = summary["exact"]["relative |lifted - numpy| PM when converged, largest"]
    return 1 if gap is not None and gap > GAP_LIMIT else 0


if __name__ == "__main__":
    sys.exit(main())
