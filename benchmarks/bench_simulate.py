"""Benchmark the Section 4.2 simulation (:mod:`planner.control.simulate`): simulated seconds
per wall-clock second for the planar two-finger example under the law (4.1-9).

One process, pinned to one core with one BLAS thread, runs:

1. the CasADi model (:func:`planner.control.dynamics.hand_dynamics`), 10 s simulated, 10 units
   of internal force, initial error (0.05, -0.05, 0.05), RK45 at rtol 1e-6 / atol 1e-8 (the
   defaults), best of ``--repeat``; also rtol 1e-8 / atol 1e-10;
2. baseline in the same run: the same simulation with the numpy finite-difference model
   (:class:`planner.control.dynamics.NumpyHandModel`) for plant and controller, over
   ``--baseline-duration`` simulated seconds.

Wall time includes everything ``simulate`` does (model build, initial posture, integration,
recording 401 samples). Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_simulate.py [--json]
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import casadi  # noqa: E402
import numpy as np  # noqa: E402
from machine import cpu_model  # noqa: E402  (benchmarks/machine.py, beside this script)

from planner.control.dynamics import NumpyHandModel  # noqa: E402
from planner.control.simulate import simulate  # noqa: E402

ERROR = (0.05, -0.05, 0.05)


def _run(duration: float, repeat: int, **kwargs) -> dict:
    best, sim = np.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        sim = simulate(10.0, duration, ERROR, **kwargs)
        best = min(best, time.perf_counter() - start)
    return {
        "simulated_s": duration,
        "wall_s": best,
        "sim_s_per_wall_s": duration / best,
        "rhs_evaluations": sim.nfev,
        "drift_max": float(sim.drift.max()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--baseline-duration", type=float, default=0.5)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    results = {
        "casadi_rtol1e-6": _run(args.duration, args.repeat),
        "casadi_rtol1e-8": _run(args.duration, args.repeat, rtol=1e-8, atol=1e-10),
        "numpy_fd_baseline": _run(args.baseline_duration, 1, plant=NumpyHandModel()),
    }
    ratio = (
        results["casadi_rtol1e-6"]["sim_s_per_wall_s"]
        / results["numpy_fd_baseline"]["sim_s_per_wall_s"]
    )
    machine = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu_model(),
        "logical_cores": os.cpu_count(),
        "affinity": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "numpy": np.__version__,
        "casadi": casadi.__version__,
    }
    if args.json:
        print(json.dumps({"machine": machine, "results": results, "speedup": ratio}, indent=2))
        return
    print(f"Machine: {machine}")
    for name, r in results.items():
        print(
            f"{name}: {r['simulated_s']:g} s simulated in {r['wall_s']:.3f} s wall = "
            f"{r['sim_s_per_wall_s']:.2f} sim s / wall s; {r['rhs_evaluations']} RHS "
            f"evaluations; max drift {r['drift_max']:.1e}"
        )
    met = results["casadi_rtol1e-6"]["wall_s"] < 2.0 * args.duration / 10.0
    print(f"target 10 s simulated in < 2 s wall: {'MET' if met else 'NOT MET'}")
    print(f"CasADi / numpy finite-difference baseline = {ratio:.0f}x")


if __name__ == "__main__":
    main()
