"""Benchmark the batched inverse kinematics of :mod:`planner.hands.ik` and
:mod:`planner.hands.ik_palm_free` (three-finger hand).

One process, pinned to one core (``os.sched_setaffinity``) with one BLAS thread, runs:

1. ``solve_ik`` (object pose fixed) on ``--n`` reachable contact sets, batched: solves per
   second (best of ``--repeat``), success rate, residuals. A reachable set comes from a
   random posture uniform within the joint limits: each fingertip's surface point along a
   random outward normal, in the frame of a random object pose. IK need not find the same
   posture, only one that reaches the contacts (residual < 1e-6 m) within the limits.
2. ``solve_ik`` on ``--n`` random contact sets (points uniform in a 12 x 12 x 10 cm box above
   the palm, random normals): most are out of reach, and each of those costs every restart.
3. ``solve_ik_palm_free`` on the reachable sets with the object pose unknown (default start).
4. Baseline in the same process: ``scipy.optimize.least_squares`` (bounded, 'trf'), one
   contact set and one finger at a time, from the same initial posture, then up to 80 random
   restarts (as many as ``solve_ik``'s 16 + 64), stopping at the first success, on the
   first ``--baseline-n`` reachable sets.

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_ik.py [--n 1000] [--json]
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from machine import cpu_model  # noqa: E402  (benchmarks/machine.py, beside this script)
from scipy.optimize import least_squares  # noqa: E402

from planner.hands.description import load_hand  # noqa: E402
from planner.hands.ik import solve_ik  # noqa: E402
from planner.hands.ik_palm_free import solve_ik_palm_free  # noqa: E402
from planner.hands.ik_solver import fingertip_targets, joint_limits  # noqa: E402
from planner.hands.jacobians import tip_point_jacobian  # noqa: E402
from planner.hands.kinematics import finger_slices, forward_kinematics  # noqa: E402

TARGET_RATE = 500.0
TOL = 1e-6


def machine() -> dict:
    usable = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "pinned_to": sorted(usable) if usable is not None else None,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "threads_env": {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")},
    }


def random_pose(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    X = np.eye(4)
    X[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    X[:3, 3] = [0.0, 0.0, 0.08] + rng.normal(size=3) * 0.01
    return X


def reachable_sets(hand, rng, n, X_PO):
    lower, upper = joint_limits(hand)
    q = rng.uniform(lower, upper, (n, hand.dof))
    centres = forward_kinematics(hand, q)[..., :3, 3]
    normals = rng.normal(size=centres.shape)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    radii = np.array([f.fingertip.radius for f in hand.fingers])[:, None]
    X_OP = np.linalg.inv(X_PO)
    points = (centres - radii * normals) @ X_OP[:3, :3].T + X_OP[:3, 3]
    return points, normals @ X_OP[:3, :3].T


def random_sets(hand, rng, n, X_PO):
    k = len(hand.fingers)
    points_P = rng.uniform([-0.06, -0.06, 0.0], [0.06, 0.06, 0.1], (n, k, 3))
    normals = rng.normal(size=(n, k, 3))
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    X_OP = np.linalg.inv(X_PO)
    return points_P @ X_OP[:3, :3].T + X_OP[:3, 3], normals @ X_OP[:3, :3].T


def timed(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def baseline(hand, X_PO, points, normals, restarts, seed=0):
    """scipy least_squares per set and per finger: the middle of the ranges, then up to
    ``restarts`` uniform random starts, stopping at the first that reaches the target."""
    targets = fingertip_targets(hand, X_PO, points, normals)
    lower, upper = joint_limits(hand)
    rng = np.random.default_rng(seed)
    solved = 0
    for t in targets:
        ok = True
        for i, cols in enumerate(finger_slices(hand)):
            finger, lo, hi = hand.fingers[i], lower[cols], upper[cols]

            def fun(x, finger=finger, target=t[i]):
                return tip_point_jacobian(finger, x)[0] - target

            def jac(x, finger=finger):
                return tip_point_jacobian(finger, x)[1]

            starts = [0.5 * (lo + hi)] + [rng.uniform(lo, hi) for _ in range(restarts)]
            best = np.inf
            for x0 in starts:
                res = least_squares(
                    fun,
                    x0,
                    jac=jac,
                    bounds=(lo, hi),
                    method="trf",
                    xtol=1e-15,
                    ftol=1e-15,
                    gtol=1e-15,
                )
                best = min(best, float(np.linalg.norm(res.fun)))
                if best < TOL:
                    break
            ok &= best < TOL
        solved += ok
    return solved


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--baseline-n", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-pin", action="store_true", help="do not pin to one core")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

    hand = load_hand("three-finger")
    rng = np.random.default_rng(args.seed)
    X_PO = random_pose(rng)
    points, normals = reachable_sets(hand, rng, args.n, X_PO)
    far_points, far_normals = random_sets(hand, rng, args.n, X_PO)
    solve_ik(hand, X_PO, points[:10], normals[:10])  # warm-up (imports, caches)

    t_fixed, fixed = timed(lambda: solve_ik(hand, X_PO, points, normals), args.repeat)
    t_rand, rand = timed(lambda: solve_ik(hand, X_PO, far_points, far_normals), args.repeat)
    t_free, free = timed(lambda: solve_ik_palm_free(hand, points, normals), args.repeat)
    bn = min(args.baseline_n, args.n)
    t_base, base_ok = timed(lambda: baseline(hand, X_PO, points[:bn], normals[:bn], restarts=80), 1)

    results = {
        "machine": machine(),
        "hand": hand.name,
        "n": args.n,
        "fixed": {
            "seconds": t_fixed,
            "solves_per_s": args.n / t_fixed,
            "success": float(fixed.success.mean()),
            "max_residual_m": float(fixed.residuals[fixed.success].max()),
        },
        "random_sets": {
            "seconds": t_rand,
            "solves_per_s": args.n / t_rand,
            "success": float(rand.success.mean()),
        },
        "palm_free": {
            "seconds": t_free,
            "solves_per_s": args.n / t_free,
            "success": float(free.success.mean()),
            "max_residual_m": float(free.residuals[free.success].max()),
        },
        "baseline_scipy": {
            "n": bn,
            "seconds": t_base,
            "solves_per_s": bn / t_base,
            "success": base_ok / bn,
        },
    }
    results["speedup_vs_baseline"] = (
        results["fixed"]["solves_per_s"] / results["baseline_scipy"]["solves_per_s"]
    )
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(report(results, args))
    ok = results["fixed"]["success"] > 0.99 and results["palm_free"]["success"] > 0.99
    return 0 if ok else 1


def report(r: dict, args) -> str:
    m = r["machine"]
    f, rs, pf, b = r["fixed"], r["random_sets"], r["palm_free"], r["baseline_scipy"]
    met = "MET" if f["solves_per_s"] >= TARGET_RATE else "NOT MET"
    return "\n".join(
        [
            f"bench_ik.py --n {args.n} --baseline-n {args.baseline_n} --repeat {args.repeat} "
            f"--seed {args.seed}",
            "",
            "Machine",
            f"  platform  {m['platform']} (Python {m['python']})",
            f"  CPU       {m['cpu']}; {m['cpu_count']} logical cores; pinned to {m['pinned_to']}",
            f"  numpy/scipy {m['numpy']} / {m['scipy']}; threads env {m['threads_env']}",
            "",
            f"hand {r['hand']} (9 joints, 3 fingertips), {r['n']} contact sets, tol 1e-6 m, "
            f"best of {args.repeat}",
            f"1. fixed object pose, reachable sets: {f['seconds']:.3f} s = "
            f"{f['solves_per_s']:.0f} solves/s (target >= {TARGET_RATE:.0f}: {met}); "
            f"success {f['success']:.4f}; max residual {f['max_residual_m']:.2e} m",
            f"2. fixed object pose, random sets (mostly unreachable): {rs['seconds']:.3f} s = "
            f"{rs['solves_per_s']:.0f} solves/s; success {rs['success']:.4f}",
            f"3. palm free (object pose solved too), reachable sets: {pf['seconds']:.3f} s = "
            f"{pf['solves_per_s']:.0f} solves/s; success {pf['success']:.4f}; max residual "
            f"{pf['max_residual_m']:.2e} m",
            f"4. baseline scipy least_squares per set and finger (first {b['n']} sets): "
            f"{b['seconds']:.3f} s = {b['solves_per_s']:.0f} solves/s; success "
            f"{b['success']:.4f}",
            f"   batched fixed-pose / baseline = {r['speedup_vs_baseline']:.1f}x",
        ]
    )


if __name__ == "__main__":
    raise SystemExit(main())
