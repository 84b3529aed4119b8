"""Benchmark one spatial evaluation, ``planner.evaluate.evaluate_grasp`` (issue 14).

Two grasps: ``sphere`` (``docs/examples/sphere_three_fingers.json``: 3 contacts x 8 edges,
a 9 x 9 J_h, lift_and_place; the ``--grasp sphere`` request of ``bench_service.py``) and
``example_3_8`` (``docs/examples/example_3_8.json``, planar). For each, in one process pinned
to one core (``os.sched_setaffinity``) with one BLAS thread (``OPENBLAS_NUM_THREADS`` and the
like default to 1, as in ``bench_ik.py``), evaluations per second of

* the current code, and
* the baseline: the same ``evaluate_grasp`` with the hull measures computed as before this
  change (:func:`baseline_epsilon_linf`, the L-infinity epsilon rebuilding its hull at each
  expansion, kept in this script; and ``epsilon_l1``, ``hull_volume`` and
  ``task_wrench_cone_scale`` each building their own hull),

timed in alternating rounds of ``--seconds`` each (the machine may be shared: the best round
of each path is reported, and the median), with their ratio; also ``epsilon_linf`` alone,
current against baseline. Every float of the two evaluations must agree to 1e-12 (relative)
or the script exits with status 1. Prints the machine (CPU, cores, the core used, Python,
numpy, scipy) and the load average before and after.

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_evaluate.py [--seconds 2] [--rounds 5] [--core N]
        [--json]
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Iterator  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import planner.evaluate as evaluate  # noqa: E402
import planner.wrench_space as wrench_space  # noqa: E402
from benchmarks.machine import cpu_model  # noqa: E402

GRASPS = {
    "sphere": ROOT / "docs/examples/sphere_three_fingers.json",
    "example_3_8": ROOT / "docs/examples/example_3_8.json",
}
TARGET = 300.0
"""Evaluations per second of the sphere grasp on one core that issue 14 asks for."""
RTOL = 1e-12
"""Largest relative difference allowed between the current and the baseline values."""


def baseline_epsilon_linf(W_contacts: list[np.ndarray], rtol: float = 1e-10) -> float:
    """``planner.wrench_space.epsilon_linf`` before issue 14's change (commit bcba342): every
    expansion rebuilds the inner hull (unverified "Q0"), confirmed on a verified rebuild."""
    if len(W_contacts) == 0:
        raise ValueError("epsilon_linf: at least one contact is needed")
    W_contacts = [np.asarray(W, dtype=float) for W in W_contacts]
    d = W_contacts[0].shape[0]
    tol = rtol * max(
        sum(float(np.abs(W).max(initial=0.0)) for W in W_contacts), wrench_space.ABS_ZERO
    )

    def support(U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """h(u) and a maximiser (a vertex of P) for each row u of U (m, d): every finger
        pushes its best primitive wrench when that helps, nothing otherwise."""
        h, points = np.zeros(len(U)), np.zeros((len(U), d))
        for W in W_contacts:
            values = U @ W  # (m, P_i)
            best = values.argmax(axis=1)
            top = values[np.arange(len(U)), best]
            helps = top > 0
            h += np.where(helps, top, 0.0)
            points += np.where(helps[:, None], W[:, best].T, 0.0)
        return h, points

    directions = np.vstack([np.eye(d), -np.eye(d), wrench_space._spread_directions(d)])
    for count in (2 * d, len(directions)):
        points = np.unique(support(directions[:count])[1], axis=0)
        hull = wrench_space._hull(points)
        if hull is not None:
            break
    else:  # P is not full-dimensional: the origin is on its boundary
        return 0.0
    previous, verified = None, True
    for _ in range(wrench_space.MAX_EXPANSIONS):
        a, b = hull.equations[:, :-1], -hull.equations[:, -1]
        # the nearest facet decides; the support points of a few more of the nearest are
        # vertices of P all the same, and expand the inner hull faster
        nearest = np.argsort(b)[: wrench_space.EXPAND_FACETS]
        h, new = support(a[nearest])
        if h[0] <= tol and verified:  # P lies in a . w <= 0: the origin is not inside
            return 0.0
        facet = hull.equations[nearest[0]]
        # done when the bracket closes, or when qhull kept the facet whose support point was
        # just added outside it: the point lies within qhull's own precision of the facet,
        # which bounds the bracket instead of tol
        if (
            h[0] <= tol
            or h[0] - b[nearest[0]] <= tol
            or (previous is not None and np.array_equal(facet, previous))
        ):
            if verified:
                return max(0.0, float(b[nearest[0]]))
            # the answer of an unverified hull is confirmed on a verified rebuild of the same
            # points (and the expansion goes on, verified, if its nearest facet moved)
            hull, previous, verified = wrench_space._hull(points), None, True
            continue
        previous = facet.copy()
        # rebuilt, not qhull's incremental mode (its hulls drifted on some YCB grasps: the
        # nearest facet moved inwards); unverified ("Q0", about 2.4x cheaper in 6-D) until
        # the answer is confirmed on a verified hull
        points = np.vstack([points, new])
        hull, verified = wrench_space._hull(points, first="Q0"), False
    raise RuntimeError(  # pragma: no cover - each step removes the nearest facet
        f"epsilon_linf: no convergence in {wrench_space.MAX_EXPANSIONS} expansions"
    )


def baseline_hull_measures(
    W: np.ndarray,
    scale: np.ndarray,
    D_A: np.ndarray | None = None,
    center: np.ndarray | None = None,
) -> dict[str, float]:
    """``wrench_space.wrench_space_measures`` as three hulls: the computation before the change."""
    W_scaled = scale[:, None] * W
    out = {
        "epsilon_l1": float(wrench_space.epsilon_l1(W_scaled)),
        "hull_volume": float(wrench_space.hull_volume(W_scaled)),
    }
    if D_A is not None:
        out["task_cone_scale"] = wrench_space.task_wrench_cone_scale(W, D_A, center)
    return out


@contextlib.contextmanager
def baseline() -> Iterator[None]:
    """``evaluate_grasp`` with the hull measures of before the change, while in the block."""
    saved = evaluate.epsilon_linf, evaluate.wrench_space_measures
    evaluate.epsilon_linf = baseline_epsilon_linf
    evaluate.wrench_space_measures = baseline_hull_measures
    try:
        yield
    finally:
        evaluate.epsilon_linf, evaluate.wrench_space_measures = saved


def disagreements(new: dict, old: dict) -> list[str]:
    """Keys whose values differ beyond :data:`RTOL` (floats) or at all (anything else)."""
    bad = []
    for key in sorted(set(new) | set(old)):
        a, b = new.get(key), old.get(key)
        if isinstance(a, float) and isinstance(b, float):
            if not (a == b or abs(a - b) <= RTOL * max(abs(a), abs(b))):
                bad.append(key)
        elif a != b:
            bad.append(key)
    return bad


def rate(call: Callable[[], object], seconds: float) -> float:
    """Calls per second of ``call`` over about ``seconds`` (at least one call)."""
    count, start = 0, time.perf_counter()
    while count == 0 or time.perf_counter() - start < seconds:
        call()
        count += 1
    return count / (time.perf_counter() - start)


def compare(current: Callable[[], object], old: Callable[[], object], args) -> dict:
    """Alternating rounds of the two paths: best and median calls per second of each."""
    current(), old()  # warm: imports, caches
    rates = {"current": [], "baseline": []}
    for _ in range(args.rounds):
        rates["current"].append(rate(current, args.seconds))
        rates["baseline"].append(rate(old, args.seconds))
    out = {}
    for path, values in rates.items():
        out[path] = {"best": max(values), "median": float(np.median(values))}
    out["ratio_best"] = out["current"]["best"] / out["baseline"]["best"]
    out["ratio_median"] = out["current"]["median"] / out["baseline"]["median"]
    return out


def linf_wrenches(body: dict) -> list[np.ndarray]:
    """The per-contact scaled primitive wrenches ``evaluate_grasp`` gives ``epsilon_linf``."""
    seen = {}

    def spy(W_contacts, *a, **k):
        seen["W"] = W_contacts
        return wrench_space.epsilon_linf(W_contacts, *a, **k)

    saved, evaluate.epsilon_linf = evaluate.epsilon_linf, spy
    try:
        evaluate.evaluate_grasp(body)
    finally:
        evaluate.epsilon_linf = saved
    return seen["W"]


def bench_grasp(name: str, args) -> dict:
    """Evaluations per second, current and baseline, and epsilon_linf alone, of one grasp."""
    body = json.loads(GRASPS[name].read_text())
    new = evaluate.evaluate_grasp(body)
    with baseline():
        old = evaluate.evaluate_grasp(body)
    out = {"grasp": name, "disagree": disagreements(new, old)}

    def baseline_call():
        with baseline():
            evaluate.evaluate_grasp(body)

    out["evaluate"] = compare(lambda: evaluate.evaluate_grasp(body), baseline_call, args)
    W = linf_wrenches(body)
    out["epsilon_linf"] = compare(
        lambda: wrench_space.epsilon_linf(W), lambda: baseline_epsilon_linf(W), args
    )
    return out


def machine_info(core: int) -> dict:
    """CPU, cores, the core used, versions and the load average now."""
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "core": core,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "load_average": os.getloadavg(),
    }


def report(machine: dict, results: list[dict], load_after: tuple) -> str:
    """The human-readable table."""
    lines = [
        f"Machine: {machine['cpu']}, {machine['cpu_count']} logical cores, pinned to core "
        f"{machine['core']}; {machine['platform']}; Python {machine['python']}, numpy "
        f"{machine['numpy']}, scipy {machine['scipy']}, OPENBLAS_NUM_THREADS "
        f"{machine['blas_threads']}",
        "Load average (1, 5, 15 min): before "
        + ", ".join(f"{x:.2f}" for x in machine["load_average"])
        + "; after "
        + ", ".join(f"{x:.2f}" for x in load_after),
        "",
        f"{'grasp':<13}{'what':<15}{'current /s':>20}{'baseline /s':>20}{'ratio':>14}",
        f"{'':<13}{'':<15}{'best (median)':>20}{'best (median)':>20}{'best (median)':>14}",
    ]
    for r in results:
        for what in ("evaluate", "epsilon_linf"):
            x = r[what]
            cur, base = x["current"], x["baseline"]
            lines.append(
                f"{r['grasp']:<13}{what:<15}"
                f"{cur['best']:>10.1f} ({cur['median']:>7.1f})"
                f"{base['best']:>10.1f} ({base['median']:>7.1f})"
                f"{x['ratio_best']:>6.2f} ({x['ratio_median']:>5.2f})"
            )
    sphere = next(r for r in results if r["grasp"] == "sphere")["evaluate"]["current"]["best"]
    verdict = "met" if sphere >= TARGET else "NOT met"
    lines += [
        "",
        f"Target (sphere evaluations/s on one core >= {TARGET:g}): {verdict} ({sphere:.1f}/s)",
    ]
    for r in results:
        lines.append(
            f"{r['grasp']}: current and baseline values agree to {RTOL:g}: "
            + ("yes" if not r["disagree"] else f"NO, {', '.join(r['disagree'])}")
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; exit status 1 if the current and baseline values disagree."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="seconds of one round")
    parser.add_argument("--rounds", type=int, default=5, help="rounds of each path")
    parser.add_argument("--core", type=int, default=None, help="the core (default: the last)")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    args = parser.parse_args(argv)
    if args.seconds <= 0 or args.rounds < 1:
        parser.error("--seconds must be > 0 and --rounds >= 1")
    core = max(os.sched_getaffinity(0)) if args.core is None else args.core
    os.sched_setaffinity(0, {core})
    machine = machine_info(core)
    results = [bench_grasp(name, args) for name in GRASPS]
    load_after = os.getloadavg()
    if args.json:
        print(
            json.dumps(
                {
                    "args": vars(args),
                    "machine": machine,
                    "results": results,
                    "load_average_after": load_after,
                },
                indent=2,
            )
        )
    else:
        print(
            f"bench_evaluate.py --seconds {args.seconds:g} --rounds {args.rounds} --core {core}\n"
        )
        print(report(machine, results, load_after))
    bad = [r["grasp"] for r in results if r["disagree"]]
    if bad:
        print(f"error: current and baseline values disagree for {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
