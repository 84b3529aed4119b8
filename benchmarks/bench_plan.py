"""Benchmark the grasp planner (:func:`planner.plan.plan`) on the YCB objects, three-finger hand.

For each object (the first ``--objects`` of the 78, in id order) and each task of ``--tasks``:

1. **Ours**: ``plan(obj, "three-finger", task, PlanOptions(seed=0))``, default options (time
   budget 5 s, 512 candidates, one CasADi refinement), with a WARM object cache: the object's
   pool and its friction are prepared untimed before (``planner.object_model.prepare_object`` and
   ``planner.grasp_scores.effective_mu``), and one untimed plan warms the imports. Reported: wall
   time per plan (median and 95th percentile), the found rate, and for the plans where a
   refinement ran the ratio refined PM / best sampled PM (``grasp.pm / best_sampled_pm``:
   mean and worst; >= 1 by construction, since the result is never worse than the best
   sampled grasp) and how many refinements were accepted.
2. **Baseline at equal time**: a plain random-sampling planner written here, given the wall
   time ours took on that object and task. One candidate at a time: three area-uniform surface
   points of the body-frame mesh (their outward face normals), force closure with the nominal
   mu (``planner.grasp.force_closure``), ``solve_ik_palm_free`` on that one set (default
   start, no restarts), ``planner.hands.collision.in_collision``, then the planner's own
   ``make_grasp`` / ``is_valid`` (the same checks and the same PM as ours, with mu_e); it keeps
   the best valid PM. No antipodal sampling, no reachability bounds, no IK batching, no
   refinement. Reported: the per-plan PM ratio ours / baseline (median over the plans where
   both found a grasp) and how often the baseline found nothing.

3. **Cold and warm** (``--cold``): per object, in its own subprocess with a new, empty cache
   directory (only the YCB meshes linked in) and the imports warmed on a sample mesh: the
   wall time of a first plan of the object (cold: the pool, its friction and the curvature
   field included), then of a second plan (warm: everything in memory), and, in the same
   process, the preparation of the pool's friction along the old path (the full field,
   every site fitted by eigendecomposition: ``ShapeOperatorField(reference=True)``) against
   the new one (the sites the pool's nodes reach, Cholesky fits; of it, the two sample
   clouds). Reported: median and p95 of cold and warm plans, and of the two preparations
   with their ratio; per object the sites and voxels of the field the cold plan evaluated.
   With ``--before REV`` also, in the same process and alternating (best of 2, CPU seconds,
   which a busy machine inflates less than wall time), the pool's node curvatures from a
   fresh field with ``planner/geometry/curvature.py`` as it was at git REV (loaded from
   ``git show``) against the code now, and whether the two give the same bits.

Run from the repository root (the YCB meshes must be fetched: ``grasp-planner meshes fetch
ycb``)::

    PYTHONPATH=. python benchmarks/bench_plan.py [--objects 78] [--tasks lift_and_place pour]
    PYTHONPATH=. python benchmarks/bench_plan.py --cold --objects 20
    PYTHONPATH=. python benchmarks/bench_plan.py --cold --objects 8 --before bcba342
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
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from machine import cpu_model  # noqa: E402  (benchmarks/machine.py, beside this script)

from planner.cache import mesh_key  # noqa: E402
from planner.contacts import contact_frames  # noqa: E402
from planner.geometry import ycb  # noqa: E402
from planner.geometry.conforming import disc_quadrature  # noqa: E402
from planner.geometry.mesh import load_mesh  # noqa: E402
from planner.geometry.surface import outward_face_normals  # noqa: E402
from planner.grasp import force_closure, grasp_map, primitive_contact_forces  # noqa: E402
from planner.grasp_scores import effective_mu  # noqa: E402
from planner.hands.collision import in_collision  # noqa: E402
from planner.hands.description import load_hand  # noqa: E402
from planner.hands.ik_palm_free import solve_ik_palm_free  # noqa: E402
from planner.object_model import prepare_object  # noqa: E402
from planner.plan import PlanOptions, is_valid, make_grasp, plan  # noqa: E402
from planner.problem import planning_problem  # noqa: E402
from planner.tolerances import IK_TOL, TIP_TOLERANCE  # noqa: E402

HAND = "three-finger"


def machine() -> dict:
    import casadi

    usable = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu_model(),
        "logical_cores": os.cpu_count(),
        "affinity": sorted(usable) if usable is not None else None,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "casadi": casadi.__version__,
    }


def warm(obj, hand, options: PlanOptions) -> None:
    """Prepare the object's pool and its friction, as plan() caches them."""
    model = prepare_object(obj, pool_size=options.pool_size, seed=options.seed, mass=options.mass)
    k = len(hand.fingers)
    effective_mu(model, hand, np.zeros((1, k), dtype=int), 1.0, options.curvature)


def baseline(problem, seconds: float, rng: np.random.Generator) -> dict:
    """Plain random sampling, one contact set at a time, for ``seconds`` of wall time."""
    hand, mesh_O = problem.hand, problem.model.mesh_O
    k = len(hand.fingers)
    areas = np.asarray(mesh_O.area_faces, dtype=float)
    cdf = np.cumsum(areas) / areas.sum()
    normals_all = outward_face_normals(mesh_O)
    triangles = np.asarray(mesh_O.triangles)
    F = primitive_contact_forces(
        k, problem.contact_model, problem.mu0, problem.mu_torsion0, problem.options.cone_edges
    )
    counts = {"tried": 0, "closure": 0, "ik": 0, "free": 0, "valid": 0}
    best = 0.0
    deadline = time.perf_counter() + seconds
    while time.perf_counter() < deadline:
        counts["tried"] += 1
        faces = np.minimum(np.searchsorted(cdf, rng.random(k)), len(cdf) - 1)
        u, v = rng.random(k), rng.random(k)
        flip = u + v > 1
        u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
        tri = triangles[faces]
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        points = a + u[:, None] * (b - a) + v[:, None] * (c - a)
        normals = normals_all[faces]
        G = grasp_map(points, contact_frames(normals, inward=False), problem.contact_model)
        if not force_closure(G, F).closure:
            continue
        counts["closure"] += 1
        ik = solve_ik_palm_free(
            hand, points[None], normals[None], tol=IK_TOL, restarts=0, seed=counts["tried"]
        )
        if not bool(ik.success[0]):
            continue
        counts["ik"] += 1
        q, X_PO = ik.q[0], ik.X_PO[0]
        if bool(in_collision(hand, q, mesh_O, X_PO, 0.0, tip_tolerance=TIP_TOLERANCE)):
            continue
        counts["free"] += 1
        grasp = make_grasp(problem, points, normals, faces, q, X_PO, "sampled")
        if not is_valid(problem, grasp)[0]:
            continue
        counts["valid"] += 1
        best = max(best, grasp.pm)
    return {"pm": best, "found": counts["valid"] > 0, "counts": counts}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=78, help="the first N YCB objects")
    parser.add_argument("--tasks", nargs="+", default=["lift_and_place"])
    parser.add_argument("--no-baseline", action="store_true")
    parser.add_argument("--json", metavar="FILE", help="also write every row to FILE")
    parser.add_argument("--cold", action="store_true", help="cold and warm plans (section 3)")
    parser.add_argument(
        "--before",
        metavar="REV",
        help="with --cold: also time the field of planner/geometry/curvature.py at git REV",
    )
    parser.add_argument("--cold-one", help=argparse.SUPPRESS)  # one object, in a subprocess
    args = parser.parse_args(argv)
    if args.cold_one:
        print(json.dumps(cold_one(args.cold_one, args.tasks[0], args.before)))
        return 0

    ids = ycb.ycb_ids()
    if not ids:
        print("YCB meshes not fetched: run `grasp-planner meshes fetch ycb`", file=sys.stderr)
        return 2
    ids = ids[: args.objects]
    print("Command:", "PYTHONPATH=. python benchmarks/bench_plan.py", *(argv or sys.argv[1:]))
    print("Machine:", machine())
    if args.cold:
        return cold_main(ids, args.tasks[0], args.before)
    hand = load_hand(HAND)
    options = PlanOptions(seed=0)
    first = load_mesh(f"ycb:{ids[0]}")
    plan(first, hand, args.tasks[0], options)  # untimed: imports, CasADi, the hand's bounds

    rows = []
    for n, ycb_id in enumerate(ids):
        obj = load_mesh(f"ycb:{ycb_id}")
        warm(obj, hand, options)
        for task in args.tasks:
            start = time.perf_counter()
            result = plan(obj, hand, task, options)
            seconds = time.perf_counter() - start
            ran = [r for r in result.refinements if not r.get("status", "").startswith("skipped")]
            row = {
                "object": ycb_id,
                "task": task,
                "seconds": seconds,
                "found": result.found,
                "reason": result.reason,
                "pm": result.grasp.pm if result.found else 0.0,
                "best_sampled_pm": result.best_sampled_pm,
                "refinements_ran": len(ran),
                "refinements_accepted": sum(bool(r.get("accepted")) for r in ran),
                "refinement_reasons": [r.get("reason", r.get("status")) for r in ran],
                "refine_seconds": result.timings.get("refine", 0.0),
                "budget_exhausted": result.budget_exhausted,
            }
            if not args.no_baseline:
                problem = planning_problem(obj, hand, task, options)
                rng = np.random.default_rng(1000 + n)
                b_start = time.perf_counter()
                base = baseline(problem, seconds, rng)
                row |= {
                    "baseline_pm": base["pm"],
                    "baseline_found": base["found"],
                    "baseline_counts": base["counts"],
                    "baseline_seconds": time.perf_counter() - b_start,
                }
            rows.append(row)
            line = (
                f"{ycb_id:28s} {task:15s} {seconds:6.2f} s found={row['found']!s:5s} "
                f"pm={row['pm']:.4f} sampled={row['best_sampled_pm']:.4f} "
                f"refined {row['refinements_accepted']}/{row['refinements_ran']}"
            )
            if not args.no_baseline:
                line += f" baseline pm={row['baseline_pm']:.4f} {row['baseline_counts']}"
            if not row["found"]:
                line += f" reason: {row['reason']}"
            print(line, flush=True)

    report(rows, not args.no_baseline)
    if args.json:
        with open(args.json, "w") as out:
            json.dump(rows, out, indent=1, default=float)
    return 0


def report(rows: list[dict], with_baseline: bool) -> None:
    seconds = np.array([r["seconds"] for r in rows])
    found = np.array([r["found"] for r in rows])
    print()
    print(f"plans: {len(rows)} ({len({r['object'] for r in rows})} objects x tasks)")
    print(
        f"wall time per plan: median {np.median(seconds):.2f} s, "
        f"p95 {np.percentile(seconds, 95):.2f} s, max {seconds.max():.2f} s"
    )
    print(f"found: {found.sum()}/{len(rows)} = {found.mean():.1%}")
    reasons: dict[str, int] = {}
    for r in rows:
        if not r["found"]:
            reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
    for reason, count in sorted(reasons.items(), key=lambda kv: -kv[1]):
        print(f"  not found x{count}: {reason}")
    refined = [r for r in rows if r["found"] and r["refinements_ran"] > 0]
    if refined:
        ratio = np.array([r["pm"] / r["best_sampled_pm"] for r in refined])
        accepted = sum(r["refinements_accepted"] for r in refined)
        ran = sum(r["refinements_ran"] for r in refined)
        print(
            f"refinement: ran in {len(refined)} plans; refined PM / best sampled PM mean "
            f"{ratio.mean():.3f}, worst (min) {ratio.min():.3f}, median {np.median(ratio):.3f}, "
            f"max {ratio.max():.3f}; accepted {accepted}/{ran}"
        )
    if with_baseline:
        both = [r for r in rows if r["found"] and r["baseline_found"]]
        nothing = sum(not r["baseline_found"] for r in rows)
        tried = np.array([r["baseline_counts"]["tried"] for r in rows])
        print(
            f"baseline (random sampling, one set at a time, equal wall time): found nothing in "
            f"{nothing}/{len(rows)} plans; contact sets tried per plan median "
            f"{np.median(tried):.0f}"
        )
        if both:
            ratio = np.array([r["pm"] / r["baseline_pm"] for r in both])
            print(
                f"PM ours / baseline over the {len(both)} plans where both found a grasp: "
                f"median {np.median(ratio):.2f}, min {ratio.min():.2f}, max {ratio.max():.2f}"
            )
        lost = [r for r in rows if not r["found"] and r["baseline_found"]]
        print(f"plans where only the baseline found a grasp: {len(lost)}")


def cold_one(ycb_id: str, task: str, before: str | None = None) -> dict:
    """Cold plan, warm plan and the two preparations of one object (in a fresh process)."""
    from planner.geometry import clouds, shape_field
    from planner.geometry.conforming import isotropic_conforming_coefficient

    hand = load_hand(HAND)
    options = PlanOptions(seed=0)
    plan("sample:torus", hand, task, options)  # untimed: imports, CasADi, the hand's bounds
    obj = load_mesh(f"ycb:{ycb_id}")
    start = time.perf_counter()
    cold = plan(obj, hand, task, options)
    cold_s = time.perf_counter() - start
    start = time.perf_counter()
    plan(obj, hand, task, options)
    warm_s = time.perf_counter() - start
    # the preparation of the pool's friction, new path and old path, on the same pool
    model = prepare_object(obj, pool_size=options.pool_size, seed=options.seed)
    tip = hand.fingers[0].fingertip
    a = tip.patch_radius
    field = shape_field._FIELD_CACHE.get((mesh_key(model.mesh_O), a / 3))
    sites, voxels = field.evaluated_sites, field.evaluated_voxels
    shape_field._FIELD_CACHE.clear()
    clouds._CLOUD_CACHE.clear()
    start = time.perf_counter()
    clouds.surface_cloud(model.mesh_O, a / 3, shape_field.SITES_PER_DISC, shape_field.FIELD_SEED)
    clouds.surface_cloud(model.mesh_O, a / 3)
    clouds_s = time.perf_counter() - start
    k_new = _Fresh(model).node_curvatures_from_field(a)
    new_s = time.perf_counter() - start
    clouds._CLOUD_CACHE.clear()
    start = time.perf_counter()
    field = shape_field.ShapeOperatorField(model.mesh_O, a / 3, reference=True)
    field.evaluate_all()
    shape_field._FIELD_CACHE.put((mesh_key(model.mesh_O), a / 3), field)
    k_old = _Fresh(model).node_curvatures_from_field(a)
    old_s = time.perf_counter() - start
    shape_field._FIELD_CACHE.clear()
    if before:
        row_before = before_and_now(model, a, before)
    c_new = isotropic_conforming_coefficient(k_new, 1 / tip.radius, a)
    c_old = isotropic_conforming_coefficient(k_old, 1 / tip.radius, a)
    return (row_before if before else {}) | {
        "object": ycb_id,
        "cold": cold_s,
        "cold_prepare": cold.timings.get("prepare", 0.0),
        "warm": warm_s,
        "found": cold.found,
        "prepare_new": new_s,
        "prepare_clouds": clouds_s,
        "sites": sites,
        "voxels": voxels,
        "prepare_old": old_s,
        "max_rel_c": float(np.max(np.abs(c_new - c_old) / np.maximum(np.abs(c_old), 1e-300))),
    }


def _module_at(rev: str, path: str, name: str):
    """The module of ``path`` (repository root relative) as it was at git ``rev``."""
    import importlib.util
    import subprocess
    import tempfile

    root = Path(__file__).resolve().parent.parent
    text = subprocess.run(
        ["git", "show", f"{rev}:{path}"], cwd=root, capture_output=True, text=True, check=True
    ).stdout
    with tempfile.TemporaryDirectory(prefix="bench-before-") as folder:
        target = Path(folder) / f"{name}.py"
        target.write_text(text)
        spec = importlib.util.spec_from_file_location(name, target)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up
        spec.loader.exec_module(module)
    return module


def before_and_now(model, a: float, rev: str, repeats: int = 2) -> dict:
    """CPU seconds (best of ``repeats``, alternating) of the pool's node curvatures from a
    fresh field (its clouds included) with planner/geometry/curvature.py at git ``rev`` and
    with the code now, on the same nodes, and whether the two give the same bits.

    ``rev`` must be older than the split of curvature.py (issue 16): from then on the field
    and its caches live in planner/geometry/shape_field.py and clouds.py, and the file alone
    no longer holds them."""
    from types import SimpleNamespace

    from planner.geometry import clouds, shape_field
    from planner.geometry.surface import tangent_basis

    old = _module_at(rev, "planner/geometry/curvature.py", "curvature_before")
    now = SimpleNamespace(  # the names the loop below takes from the module of before
        ShapeOperatorField=shape_field.ShapeOperatorField,
        _FIELD_CACHE=shape_field._FIELD_CACHE,
        _CLOUD_CACHE=clouds._CLOUD_CACHE,
        _CORNER_NORMALS=clouds._CORNER_NORMALS,
    )
    t1, t2 = tangent_basis(model.normals)
    nodes, _ = disc_quadrature()
    X = (
        model.points[:, None, :]
        + a * nodes[None, :, 0, None] * t1[:, None, :]
        + a * nodes[None, :, 1, None] * t2[:, None, :]
    ).reshape(-1, 3)
    seconds = {"before": [], "now": []}
    values = {}
    for _ in range(repeats):
        for name, module in (("before", old), ("now", now)):
            for cache in (module._FIELD_CACHE, module._CLOUD_CACHE, module._CORNER_NORMALS):
                cache.clear()
            start = time.process_time()
            values[name] = module.ShapeOperatorField(model.mesh_O, a / 3).principal_at(X)
            seconds[name].append(time.process_time() - start)
    return {
        "field_before_cpu": min(seconds["before"]),
        "field_now_cpu": min(seconds["now"]),
        "field_same_bits": bool(np.array_equal(values["before"], values["now"])),
    }


class _Fresh:
    """An object model's pool without its caches (to time the node curvatures again)."""

    def __init__(self, model):
        self.mesh_O, self.points, self.faces = model.mesh_O, model.points, model.faces

    def node_curvatures_from_field(self, a: float) -> np.ndarray:
        from planner.geometry.conforming import node_principal_curvatures

        return node_principal_curvatures(self.mesh_O, self.points, a, face_index=self.faces)


def report_before(rows: list[dict], rev: str) -> None:
    """The field at git ``rev`` against the field now, CPU seconds, per object and overall."""
    for r in rows:
        print(
            f"{r['object']:28s} field CPU: {rev} {r['field_before_cpu']:4.2f} s, now "
            f"{r['field_now_cpu']:4.2f} s, same bits {r['field_same_bits']}"
        )
    b = np.array([r["field_before_cpu"] for r in rows])
    n = np.array([r["field_now_cpu"] for r in rows])
    print(
        f"field CPU seconds {rev}: median {np.median(b):.2f}, p95 {np.percentile(b, 95):.2f}; "
        f"now: median {np.median(n):.2f}, p95 {np.percentile(n, 95):.2f}; {rev} / now median "
        f"{np.median(b / n):.2f}, min {np.min(b / n):.2f}; same bits on "
        f"{sum(r['field_same_bits'] for r in rows)}/{len(rows)}"
    )


def cold_main(ids: list[str], task: str, before: str | None = None) -> int:
    """Section 3: one subprocess per object, each with a new cache directory."""
    import shutil
    import subprocess
    import tempfile

    source = ycb.cache_root() / "ycb"
    rows = []
    for ycb_id in ids:
        with tempfile.TemporaryDirectory(prefix="bench-cold-") as cache:
            (Path(cache) / "ycb").mkdir()
            for f in source.glob(f"{ycb_id}*"):
                (Path(cache) / "ycb" / f.name).symlink_to(f)
            env = dict(os.environ, GRASP_PLANNER_CACHE=cache)
            out = subprocess.run(
                [sys.executable, __file__, "--cold-one", ycb_id, "--tasks", task]
                + (["--before", before] if before else []),
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            row = json.loads(out.stdout.strip().splitlines()[-1])
            shutil.rmtree(cache, ignore_errors=True)
        rows.append(row)
        print(
            f"{ycb_id:28s} cold {row['cold']:5.2f} s (prepare {row['cold_prepare']:4.2f} s) "
            f"warm {row['warm']:5.2f} s  friction: new {row['prepare_new']:4.2f} s, old "
            f"{row['prepare_old']:4.2f} s, max rel diff of c {row['max_rel_c']:.1e}; "
            f"of new: clouds {row['prepare_clouds']:4.2f} s; {row['sites']} sites, "
            f"{row['voxels']} voxels",
            flush=True,
        )
    names = ("cold", "cold_prepare", "warm", "prepare_new", "prepare_clouds", "prepare_old")
    for name in names:
        x = np.array([r[name] for r in rows])
        print(f"{name:13s} median {np.median(x):.2f} s, p95 {np.percentile(x, 95):.2f} s")
    ratio = np.array([r["prepare_old"] / r["prepare_new"] for r in rows])
    print(f"friction preparation old / new: median {np.median(ratio):.2f}, min {ratio.min():.2f}")
    if before:
        report_before(rows, before)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
