"""Benchmark the batched grasp quality measures of :mod:`planner.quality` and
:mod:`planner.wrench_space`.

One process run does three things on random spatial grasps with three point contacts with
friction ("pcwf"):

1. ``singular_value_measures(G, J_h)`` on a stack of N grasps, timed against its bound (the
   two bare ``numpy.linalg.svd(..., compute_uv=False)`` calls on the same stacks; target:
   at most 2x) and against a naive Python loop that computes the same quantities one grasp
   at a time (target: the loop at least 50x slower per grasp). The loop's numbers must equal
   the batched ones, or the script exits with status 1.
2. The Ferrari-Canny ``epsilon_l1`` with 8-edge friction cones (mu = 0.5) on ``--eps-n``
   grasps: grasps per second on one core (target: at least 2000), the fraction in force
   closure, and where the time goes (the rank pre-check of ``_hull``, qhull itself, rest).
3. A table of results and of the machine (CPU, cores, numpy/scipy, BLAS and the
   ``OPENBLAS_*`` environment), or the same as JSON with ``--json``.

Random grasps: each grasp has its own object, an ellipsoid centred at the origin (its centre
of mass) with semi-axes drawn uniformly from [0.5, 1.5]; the three contact points are
uniform directions scaled onto its surface, the inward normals are the ellipsoid's exact
surface normals, and the contact frames come from ``contact_frames`` (default tangents).
J_h is (N, 9, 9) with independent standard normal entries (full rank almost surely). The
torque scale of a grasp is its largest contact distance from the centre.

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_measures.py [--n 100000] [--json]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import platform
import sys
import time

import numpy as np
import scipy
from machine import cpu_model  # benchmarks/machine.py, beside this script
from scipy.spatial import ConvexHull, QhullError

from planner.contacts import contact_frames
from planner.grasp import grasp_map, primitive_contact_forces
from planner.quality import singular_value_measures
from planner.tolerances import ABS_ZERO, HULL_PLANE_TOL, RANK_RTOL
from planner.wrench_space import epsilon_l1

MU = 0.5
EDGES = 8
CONTACTS = 3
TARGET_BOUND_RATIO = 2.0
TARGET_LOOP_RATIO = 50.0
TARGET_EPS_RATE = 2000.0
ENV_VARS = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")
MEASURE_KEYS = (
    "rank_G",
    "stable",
    "sigma_min_G",
    "isotropy",
    "wrench_volume",
    "rank_J_h",
    "mu_t_minmax",
    "mu_w_minmax",
    "mu_t_volume",
    "mu_w_volume",
)


def random_grasps(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """N random three-contact spatial grasps, each on its own random ellipsoid.

    Parameters
    ----------
    n : int
        Number of grasps.
    rng : numpy.random.Generator

    Returns
    -------
    dict
        ``p`` contact points (n, 3, 3), ``normals`` (n, 3, 3), ``R`` contact frames
        (n, 3, 3, 3), ``G`` grasp maps (n, 6, 9), ``J_h`` hand Jacobians (n, 9, 9) and
        ``torque_scale`` (n,).
    """
    axes = rng.uniform(0.5, 1.5, size=(n, 1, 3))
    u = rng.standard_normal((n, CONTACTS, 3))
    p = axes * u / np.linalg.norm(u, axis=-1, keepdims=True)
    normals = -p / axes**2  # inward surface normals of the ellipsoid (not unit)
    R = contact_frames(normals)
    G = grasp_map(p, R, "pcwf")
    J_h = rng.standard_normal((n, G.shape[-1], G.shape[-1]))
    torque_scale = np.linalg.norm(p, axis=-1).max(-1)
    return {"p": p, "normals": normals, "R": R, "G": G, "J_h": J_h, "torque_scale": torque_scale}


def best_time(func, repeat: int) -> float:
    """The shortest of ``repeat`` wall-clock times (``time.perf_counter``) of ``func()``.

    Parameters
    ----------
    func : callable
    repeat : int

    Returns
    -------
    float
        Seconds.
    """
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - start)
    return best


def bare_svds(G: np.ndarray, J_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two LAPACK calls that bound ``singular_value_measures``."""
    return np.linalg.svd(G, compute_uv=False), np.linalg.svd(J_h, compute_uv=False)


def naive_measures(G: np.ndarray, J_h: np.ndarray) -> dict[str, np.ndarray]:
    """The quantities of ``singular_value_measures``, one grasp at a time in Python.

    Same definitions and tolerances (``RANK_RTOL``, ``ABS_ZERO``), with
    ``numpy.linalg.svd`` on each 2-D matrix.

    Parameters
    ----------
    G : ndarray, shape (N, d, n)
    J_h : ndarray, shape (N, n, m)

    Returns
    -------
    dict of ndarray, shape (N,)
    """
    d, n = G.shape[-2:]
    out = {key: np.zeros(len(G)) for key in MEASURE_KEYS}

    def ratio(num: float, den: float) -> float:
        return num / den if den > ABS_ZERO else 0.0

    for i in range(len(G)):
        sG = np.linalg.svd(G[i], compute_uv=False)
        sJ = np.linalg.svd(J_h[i], compute_uv=False)
        rank_G = int(np.sum((sG > RANK_RTOL * sG[0]) & (sG[0] > ABS_ZERO)))
        rank_J = int(np.sum((sJ > RANK_RTOL * sJ[0]) & (sJ[0] > ABS_ZERO)))
        stable, onto = rank_G == d, rank_J == n
        delta_min = float(sG[d - 1]) if stable else 0.0
        sigma_min = float(sJ[n - 1]) if onto else 0.0
        prod_G, prod_J = float(np.prod(sG)), float(np.prod(sJ))
        both = stable and onto
        values = {
            "rank_G": rank_G,
            "stable": stable,
            "sigma_min_G": delta_min,
            "isotropy": ratio(delta_min, sG[0]),
            "wrench_volume": np.sqrt(prod_G) if stable else 0.0,
            "rank_J_h": rank_J,
            "mu_t_minmax": ratio(sigma_min, sG[0]),
            "mu_w_minmax": ratio(delta_min, sJ[0]),
            "mu_t_volume": ratio(prod_J, prod_G) if both else 0.0,
            "mu_w_volume": ratio(prod_G, prod_J) if both else 0.0,
        }
        for key, value in values.items():
            out[key][i] = value
    return out


def bench_singular_values(grasps: dict, repeat: int, loop_n: int) -> dict:
    """Time the batched measures, their SVD bound and the naive loop; compare the values.

    Parameters
    ----------
    grasps : dict from :func:`random_grasps`
    repeat : int
        Repeats per timing (best kept).
    loop_n : int
        Grasps given to the naive loop (the first ones of the stack).

    Returns
    -------
    dict
    """
    G, J_h = grasps["G"], grasps["J_h"]
    n = len(G)
    t_batched = best_time(lambda: singular_value_measures(G, J_h), repeat)
    t_bare = best_time(lambda: bare_svds(G, J_h), repeat)
    loop_n = min(loop_n, n)
    loop_repeat = max(1, min(repeat, 3))
    t_loop = best_time(lambda: naive_measures(G[:loop_n], J_h[:loop_n]), loop_repeat)
    # The floor of any per-grasp loop: only the two SVD calls, nothing computed from them.
    t_loop_svd = best_time(lambda: [bare_svds(G[i], J_h[i]) for i in range(loop_n)], loop_repeat)

    batched = singular_value_measures(G[:loop_n], J_h[:loop_n])
    looped = naive_measures(G[:loop_n], J_h[:loop_n])
    mismatched = [
        key
        for key in MEASURE_KEYS
        if not np.allclose(looped[key], np.asarray(batched[key], dtype=float), rtol=1e-10, atol=0)
    ]
    full = singular_value_measures(G, J_h)
    per_batched, per_loop = t_batched / n, t_loop / loop_n
    return {
        "n": n,
        "loop_n": loop_n,
        "repeat": repeat,
        "batched_s": t_batched,
        "bare_svd_s": t_bare,
        "loop_s": t_loop,
        "loop_svd_only_s": t_loop_svd,
        "batched_us_per_grasp": per_batched * 1e6,
        "bare_svd_us_per_grasp": t_bare / n * 1e6,
        "loop_us_per_grasp": per_loop * 1e6,
        "loop_svd_only_us_per_grasp": t_loop_svd / loop_n * 1e6,
        "ratio_batched_over_bare": t_batched / t_bare,
        "ratio_loop_over_batched": per_loop / per_batched,
        "ratio_loop_svd_only_over_bare": (t_loop_svd / loop_n) / (t_bare / n),
        "loop_matches_batched": not mismatched,
        "mismatched_keys": mismatched,
        "fraction_stable": float(np.mean(full["stable"])),
        "fraction_J_h_onto": float(np.mean(full["rank_J_h"] == G.shape[-1])),
    }


def wrench_stack(grasps: dict, count: int) -> np.ndarray:
    """Primitive wrenches W = G F (count, 6, 24), torques divided by the torque scale."""
    F = primitive_contact_forces(CONTACTS, "pcwf", MU, edges=EDGES)
    W = grasps["G"][:count] @ F
    W[:, 3:, :] /= grasps["torque_scale"][:count, None, None]
    return W


def bench_epsilon(grasps: dict, eps_n: int, repeat: int) -> dict:
    """Time ``epsilon_l1`` per grasp, on all grasps and on the force-closure ones alone.

    The baseline, timed in the same run, is one ``scipy.spatial.ConvexHull`` per grasp with
    qhull's default options (the textbook Ferrari-Canny computation). ``epsilon_l1`` first
    certifies, in one batched pass, the grasps whose origin lies outside the hull (epsilon 0),
    then runs an unmerged, qhull-verified hull ("Q0 Tv") on the rest.

    Parameters
    ----------
    grasps : dict from :func:`random_grasps`
    eps_n : int
    repeat : int

    Returns
    -------
    dict
    """
    W = wrench_stack(grasps, eps_n)
    eps_n = len(W)
    t_eps = best_time(lambda: epsilon_l1(W), repeat)
    eps = epsilon_l1(W)
    closed = W[eps > 0]
    t_closed = best_time(lambda: epsilon_l1(closed), repeat) if len(closed) else float("nan")

    def textbook(stack: np.ndarray) -> np.ndarray:
        out = []
        for w in stack:
            try:
                hull = ConvexHull(w.T)
            except QhullError:
                out.append(0.0)
                continue
            out.append(max(0.0, float(-hull.equations[:, -1].max())))
        return np.array(out)

    t_base = best_time(lambda: textbook(W), repeat)
    base = textbook(W)
    agree = bool(np.allclose(np.where(base > HULL_PLANE_TOL, base, 0.0), eps, atol=1e-12))
    return {
        "eps_n": eps_n,
        "repeat": repeat,
        "mu": MU,
        "edges": EDGES,
        "points_per_hull": W.shape[-1],
        "epsilon_s": t_eps,
        "grasps_per_s": eps_n / t_eps,
        "us_per_grasp": t_eps / eps_n * 1e6,
        "closure_n": len(closed),
        "closure_grasps_per_s": len(closed) / t_closed if len(closed) else float("nan"),
        "textbook_grasps_per_s": eps_n / t_base,
        "speedup_over_textbook": t_base / t_eps,
        "agrees_with_textbook": agree,
        "fraction_force_closure": float(np.mean(eps > 0)),
        "median_epsilon_in_closure": float(np.median(eps[eps > 0])) if np.any(eps > 0) else 0.0,
    }


def _openblas_runtime() -> dict:
    """Core type and thread count reported by the loaded OpenBLAS, when it exposes them."""
    try:
        with open("/proc/self/maps") as f:
            libs = sorted({line.split()[-1] for line in f if "openblas" in line.lower()})
    except OSError:
        return {}
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for prefix in ("scipy_openblas_", "openblas_"):
            for suffix in ("64_", ""):
                try:
                    corename = getattr(lib, f"{prefix}get_corename{suffix}")
                    threads = getattr(lib, f"{prefix}get_num_threads{suffix}")
                except AttributeError:
                    continue
                corename.restype = ctypes.c_char_p
                return {
                    "library": os.path.basename(path),
                    "corename": corename().decode(),
                    "num_threads": int(threads()),
                }
    return {}


def machine_info() -> dict:
    """Platform, CPU, cores, library versions, BLAS and the OPENBLAS_* environment."""
    info = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "env": {name: os.environ.get(name) for name in ENV_VARS},
    }
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        info["blas"] = {
            "name": blas.get("name"),
            "version": blas.get("version"),
            "config": " ".join(str(blas.get("openblas configuration", "")).split()),
        }
    except Exception:  # show_config's layout is not a stable API
        info["blas"] = {}
    info["openblas_runtime"] = _openblas_runtime()
    try:
        from threadpoolctl import threadpool_info

        info["threadpoolctl"] = threadpool_info()
    except ImportError:
        info["threadpoolctl"] = None
    return info


def _verdict(ok: bool) -> str:
    return "MET" if ok else "NOT MET"


def report(machine: dict, sv: dict, eps: dict, setup: dict) -> str:
    """The human-readable table of all results."""
    env = ", ".join(f"{k}={v if v is not None else '(unset)'}" for k, v in machine["env"].items())
    rt = machine["openblas_runtime"]
    loop_label = f"naive loop (first {sv['loop_n']} grasps)"
    lines = [
        "Machine",
        f"  platform     {machine['platform']} (Python {machine['python']})",
        f"  CPU          {machine['cpu']}; {machine['cpu_count']} logical cores, "
        f"{machine['cpus_usable']} usable",
        f"  numpy/scipy  {machine['numpy']} / {machine['scipy']}",
        f"  BLAS         {machine['blas'].get('name')} {machine['blas'].get('version')} "
        f"({machine['blas'].get('config')})",
        f"  OpenBLAS     core {rt.get('corename', '?')}, {rt.get('num_threads', '?')} threads"
        if rt
        else "  OpenBLAS     runtime query not available",
        f"  environment  {env}",
        "               (OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE, when set, choose OpenBLAS's "
        "kernels and blocking: figures are for this setting)",
        "",
        f"Setup ({sv['n']} grasps): contact_frames {setup['frames_s'] * 1e3:.1f} ms, "
        f"grasp_map {setup['grasp_map_s'] * 1e3:.1f} ms; stable {sv['fraction_stable']:.4f}, "
        f"J_h onto {sv['fraction_J_h_onto']:.4f}",
        "",
        f"1. singular_value_measures(G (N,6,9), J_h (N,9,9)), N = {sv['n']}, "
        f"best of {sv['repeat']}",
        f"   {'path':<40}{'total s':>10}{'us/grasp':>11}",
        f"   {'batched singular_value_measures':<40}{sv['batched_s']:>10.4f}"
        f"{sv['batched_us_per_grasp']:>11.3f}",
        f"   {'bare svd(G) + svd(J_h), compute_uv=False':<40}{sv['bare_svd_s']:>10.4f}"
        f"{sv['bare_svd_us_per_grasp']:>11.3f}",
        f"   {loop_label:<40}{sv['loop_s']:>10.4f}{sv['loop_us_per_grasp']:>11.3f}",
        f"   {'loop of the two svd calls only':<40}{sv['loop_svd_only_s']:>10.4f}"
        f"{sv['loop_svd_only_us_per_grasp']:>11.3f}",
        f"   batched / bare SVD  = {sv['ratio_batched_over_bare']:.2f}x  "
        f"(target <= {TARGET_BOUND_RATIO:g}x: "
        f"{_verdict(sv['ratio_batched_over_bare'] <= TARGET_BOUND_RATIO)})",
        f"   loop / batched      = {sv['ratio_loop_over_batched']:.1f}x per grasp  "
        f"(target >= {TARGET_LOOP_RATIO:g}x: "
        f"{_verdict(sv['ratio_loop_over_batched'] >= TARGET_LOOP_RATIO)})",
        f"   loop of svd calls only / bare batched SVD = "
        f"{sv['ratio_loop_svd_only_over_bare']:.1f}x per grasp (LAPACK's own work, shared by "
        f"both paths, is most of a grasp's cost)",
        f"   loop values equal batched (allclose, rtol 1e-10): {sv['loop_matches_batched']}"
        + (f" MISMATCH in {sv['mismatched_keys']}" if sv["mismatched_keys"] else ""),
        "",
        f"2. epsilon_l1, {CONTACTS} contacts x {eps['edges']} edges (mu = {eps['mu']}), "
        f"{eps['eps_n']} grasps, best of {eps['repeat']}, one process, one thread",
        f"   total {eps['epsilon_s']:.3f} s = {eps['us_per_grasp']:.0f} us/grasp = "
        f"{eps['grasps_per_s']:.0f} grasps/s  (target >= {TARGET_EPS_RATE:g}: "
        f"{_verdict(eps['grasps_per_s'] >= TARGET_EPS_RATE)})",
        f"   force-closure grasps only ({eps['closure_n']}): "
        f"{eps['closure_grasps_per_s']:.0f} grasps/s",
        f"   textbook baseline (default qhull per grasp): {eps['textbook_grasps_per_s']:.0f} "
        f"grasps/s; epsilon_l1 is {eps['speedup_over_textbook']:.1f}x faster; values agree: "
        f"{eps['agrees_with_textbook']}",
        f"   in force closure (epsilon > 0): {eps['fraction_force_closure']:.4f}; "
        f"median epsilon there {eps['median_epsilon_in_closure']:.4g}",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run every benchmark; exit status 1 if a baseline disagrees with the measured path."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=100_000, help="grasps in the stack")
    parser.add_argument("--seed", type=int, default=0, help="seed of numpy.random.default_rng")
    parser.add_argument("--loop-n", type=int, default=2000, help="grasps for the naive loop")
    parser.add_argument("--eps-n", type=int, default=2000, help="grasps for epsilon_l1")
    parser.add_argument("--repeat", type=int, default=5, help="repeats of each SVD timing")
    parser.add_argument("--eps-repeat", type=int, default=3, help="repeats of epsilon timings")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    args = parser.parse_args(argv)
    if min(args.n, args.loop_n, args.eps_n, args.repeat, args.eps_repeat) < 1:
        parser.error("--n, --loop-n, --eps-n, --repeat and --eps-repeat must be >= 1")

    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    grasps = random_grasps(args.n, rng)
    total_setup = time.perf_counter() - start
    setup = {
        "total_s": total_setup,
        "frames_s": best_time(lambda: contact_frames(grasps["normals"]), 1),
        "grasp_map_s": best_time(lambda: grasp_map(grasps["p"], grasps["R"], "pcwf"), 1),
    }
    sv = bench_singular_values(grasps, args.repeat, args.loop_n)
    eps = bench_epsilon(grasps, min(args.eps_n, args.n), args.eps_repeat)
    machine = machine_info()
    targets = {
        "batched_over_bare_le_2": sv["ratio_batched_over_bare"] <= TARGET_BOUND_RATIO,
        "loop_over_batched_ge_50": sv["ratio_loop_over_batched"] >= TARGET_LOOP_RATIO,
        "epsilon_grasps_per_s_ge_2000": eps["grasps_per_s"] >= TARGET_EPS_RATE,
    }
    if args.json:
        results = {
            "args": vars(args),
            "machine": machine,
            "setup": setup,
            "singular_value_measures": sv,
            "epsilon_l1": eps,
            "targets_met": targets,
        }
        print(json.dumps(results, indent=2, default=str))
    else:
        print(
            f"bench_measures.py --n {args.n} --seed {args.seed} --loop-n {args.loop_n} "
            f"--eps-n {args.eps_n} --repeat {args.repeat} --eps-repeat {args.eps_repeat}\n"
        )
        print(report(machine, sv, eps, setup))
    if not sv["loop_matches_batched"]:
        print(
            f"error: naive loop and batched path disagree on {sv['mismatched_keys']}",
            file=sys.stderr,
        )
        return 1
    if not eps["agrees_with_textbook"]:
        print("error: epsilon_l1 disagrees with the textbook qhull computation", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
