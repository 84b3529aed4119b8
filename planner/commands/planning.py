"""The planning commands of ``grasp-planner``: ``plan`` (one mesh, hand and task: the plan, its
summary in words or its JSON, and with a grasp found its pictures and glTF scene; exit status
0 with a grasp, 1 without) and ``batch`` (every item of a manifest, resumably, in processes
or on Ray, under a progress bar).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from planner.commands.common import UsageError, _add_option_flags, _print_json
from planner.options import option_names

if TYPE_CHECKING:  # planner.plan is imported where a command plans
    from planner.plan import PlanResult
    from planner.problem import Grasp
    from planner.search import StageCounts


def _check_grid(args: argparse.Namespace) -> None:
    """--grid needs --render-grid and at most --top-k panels (checked before planning)."""
    if args.grid is None:
        return
    if not args.render_grid:
        raise UsageError("plan: --grid applies to --render-grid only")
    if not 1 <= args.grid <= args.top_k:
        raise UsageError(f"plan: --grid must be from 1 to --top-k ({args.top_k}), got {args.grid}")


def _plan(args: argparse.Namespace) -> int:
    from planner.plan import PlanOptions, plan

    _check_grid(args)
    options = PlanOptions(**{name: getattr(args, name) for name in option_names()})
    task = None if args.task in (None, "none") else args.task
    from planner.geometry.mesh import load_mesh

    obj = load_mesh(args.mesh, file_type=args.format, scale=args.scale)
    for warning in obj.report.warnings:  # before the search: a millimetre file says so now
        print(f"warning: {obj.report.source}: {warning}", file=sys.stderr)
    result = plan(obj, args.hand, task, options)
    data = result.to_dict()
    if args.out:
        Path(args.out).write_text(json.dumps(data, indent=2, allow_nan=False))
    if args.json:
        _print_json(data)
    else:
        _print_plan_summary(result)
    if result.found:
        if args.render:
            result.render_png(args.render)
        if args.scene:
            result.write_scene(args.scene, frame=args.scene_frame)
        if args.render_grid:
            result.render_grid_png(args.render_grid, args.grid)
    elif args.render or args.scene or args.render_grid:
        print("nothing drawn: no grasp was found", file=sys.stderr)
    return 0 if result.found else 1


def _print_plan_summary(result: PlanResult) -> None:
    """The plan in words: the problem, the search's stages, the best grasp and how it is
    taken, its verification and the time taken."""
    print(
        f"{result.hand} on {result.mesh}, task {result.task}, measure {result.measure}, "
        f"gamma {result.gamma:g}, seed {result.seed}"
    )
    _print_fingers(result.fingers_dict())
    _print_stage_1(result.counts)
    _print_refinements(result.refinements)
    if result.budget_cut:
        print(
            f"time budget: {'; '.join(result.budget_cut)} (another run may answer differently; "
            "a larger --time-budget makes the answer reproducible)"
        )
    if not result.found:
        print(f"no grasp found: {result.reason}")
        return
    g = result.grasp
    assert g is not None  # a found plan has its best grasp
    _print_best_grasp(g, _family(result))
    if g.taking is not None:
        _print_taking(g.taking)
        _print_ranking(result)
    if result.verification is not None:
        _print_verification(result.verification)
    t = result.timings
    print(f"time {t['total']:.2f} s (prepare {t.get('prepare', 0):.2f} s)")


def _print_stage_1(counts: StageCounts) -> None:
    """Stage 1 in one line: the contact sets sampled and tried, why each was dropped, and
    how many were scored."""
    print(
        f"stage 1: {counts.sampled} contact sets, {counts.tried} finger assignments, each "
        f"dropped once: {counts.unreachable} unreachable, {counts.not_closure} not in force "
        f"closure, {counts.ik_failed} without IK, {counts.off_pad} off a pad, "
        f"{counts.collision} colliding, {counts.self_collision} self-colliding, "
        f"{counts.zero_measure} with a measure of 0; "
        f"{counts.scored} scored"
    )


def _print_refinements(refinements: list[dict]) -> None:
    """A line per refinement: its status, PM before and after, why, and where it ranks."""
    for r in refinements:
        after = r.get("pm_after")
        where = ""
        if r["accepted"]:
            where = f", ranked {r['rank']}" if r.get("rank") is not None else ", not in the list"
            if r.get("rank") is None or not r.get("collision_free", True):
                where += _taking_words(r)
        print(
            f"refinement {r['index']}: {r['status']}, PM {r['pm_before']:.4g} -> "
            f"{'n/a' if after is None else f'{after:.4g}'}: {r['reason']}{where}"
        )


def _print_best_grasp(g: Grasp, family: str) -> None:
    """The best grasp's measures (``family``'s mu_t and mu_w) and a line per finger: its
    contact point, in frame M when the plan has it, and its mu_e."""
    m = g.measures
    print(
        f"best grasp ({g.stage}): PM {g.pm:.6g}  mu_t {m['mu_t_' + family]:.4g}  "
        f"mu_w {m['mu_w_' + family]:.4g}  epsilon_L1 {m['epsilon_l1']:.4g}  "
        f"closure margin {m['force_closure_margin']:.3g}"
    )
    for i, finger in enumerate(g.fingers):
        p = g.points_M[i] if g.points_M is not None else g.points_O[i]
        frame = "M" if g.points_M is not None else "O"
        print(
            f"  {finger:>10}: p_{frame} = ({p[0]: .4f}, {p[1]: .4f}, {p[2]: .4f}) m, "
            f"mu_e {g.mu_e[i]:.3f}"
        )


def _print_verification(v: dict) -> None:
    """The MuJoCo verification in one line: the grasp that held, or that none did."""
    if v["held"]:
        print(
            f"verified in MuJoCo ({v['protocol']}): the grasp ranked {v['chosen_rank']} held "
            f"in all six directions ({v['tried']} simulations, best ranked first)"
        )
    else:
        print(
            f"verified in MuJoCo ({' or '.join(v['protocols'])}): none of the {v['ranked']} "
            "best ranked grasps held in all six directions"
        )


def _print_fingers(fingers: dict) -> None:
    """Which fingers touch and the idle ones' joints (``fingers`` other than all)."""
    for t in fingers["fingers_tried"]:
        if not t["found"] and len(fingers["fingers_tried"]) > 1:
            print(f"fingers {', '.join(t['fingers'])}: no grasp ({t['reason']})")
    if fingers["idle_fingers"]:
        idle = ", ".join(f"{k} {v:.4g}" for k, v in fingers["idle_joints"].items())
        print(
            f"fingers touching: {', '.join(fingers['fingers'])}; idle: "
            f"{', '.join(fingers['idle_fingers'])}, held at {idle} (rad or m)"
        )


def _print_taking(t: dict) -> None:
    """How the grasp is taken (planner.taking), in two lines."""
    f = t["forces"]
    holdable = "holdable" if t["holdable"] else f"not holdable: {t['not_holdable_because']}"
    print(
        f"taking: squeeze up to {f['max_normal']:.3g} N per contact for the weight in six "
        f"directions (cones at {f['safety']:.3g} mu_e), {holdable}"
    )
    if "q_pregrasp" in t:
        free = "collision-free" if t["collision_free"] else "not collision-free"
        print(
            f"  pre-grasp {1e3 * t['pregrasp_clearance']:.0f} mm off the contacts, approach "
            f"{1e3 * t['approach']['distance']:.0f} mm along the palm's z, {free}"
        )


def _taking_words(r: dict) -> str:
    """ " (not holdable)" or " (not collision-free on its approach or closing)", or ""."""
    if r.get("holdable") is False:
        return " (not holdable as planned)"
    if r.get("collision_free") is False:
        return " (not collision-free on its approach or closing)"
    return ""


def _print_ranking(result: PlanResult) -> None:
    """Why the best grasp is first when another of the top list has a higher PM: grasps the
    hand can take (holdable, then a collision-free approach and closing) come first."""
    g = result.grasp
    assert g is not None  # called for a found plan
    higher = [o for o in result.top if o.pm > g.pm and o.taking is not None]
    if not higher:
        return
    other = max(higher, key=lambda o: o.pm)
    t = other.taking
    assert t is not None  # higher keeps the grasps with a taking
    if not t["holdable"]:
        why = f"not holdable ({t['not_holdable_because']})"
    else:
        why = "not collision-free on its approach or closing"
    print(
        f"  ranked first: a {other.stage} grasp with PM {other.pm:.4g} is {why}; grasps the "
        "hand can take come first"
    )


def _family(result: PlanResult) -> str:
    return "task" if result.measure in ("task", "epsilon") else result.measure


def _batch(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from planner.batch import ProcessExecutor, RayExecutor, load_manifest, run_batch

    items = load_manifest(args.manifest)
    executor: ProcessExecutor | RayExecutor
    if args.ray is not None:
        executor = RayExecutor(address=args.ray or None, workers=args.workers)
    else:
        executor = ProcessExecutor(args.workers)
    bar = tqdm(total=len(items), unit="item", desc="planning", disable=args.quiet)

    def progress(finished: int, total: int, line: dict) -> None:
        bar.n = finished
        state = "ok" if line["ok"] else "error"
        if line["ok"] and not line["result"]["found"]:
            state = "no grasp"
        bar.set_postfix_str(f"{Path(line['item']['mesh']).name}: {state}", refresh=False)
        bar.refresh()

    bar.n = 0
    try:
        summary = run_batch(items, args.out, executor, progress=progress)
    finally:  # an error is printed after the bar, not under a bar drawn again at exit
        bar.close()
    held = (
        f", {summary.held} held in MuJoCo" if any("verify" in i["options"] for i in items) else ""
    )
    print(
        f"{summary.total} items: {summary.skipped} already done, {summary.done} planned "
        f"({summary.failed} errors{held}) in {summary.seconds:.1f} s -> {args.out}"
    )
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Add ``plan`` and ``batch``, their flags and help, to the subcommands ``subparsers`` of
    :func:`planner.cli.build_parser`."""
    _add_plan_parser(subparsers)
    _add_batch_parser(subparsers)


def _add_plan_parser(subparsers: argparse._SubParsersAction) -> None:
    """``plan``: the mesh, hand and task, a flag per option of the table, and the outputs."""
    p = subparsers.add_parser("plan", help="plan the grasp that maximises a task's PM (3.1-6)")
    p.add_argument("--mesh", required=True, help="a mesh file, sample:<name> or ycb:<id>")
    p.add_argument(
        "--scale",
        type=float,
        default=1.0,
        help="multiplies the mesh's coordinates into metres (0.001 for a file in millimetres)",
    )
    p.add_argument(
        "--format", help="mesh file format when the suffix does not say (stl, obj, ply, off, glb)"
    )
    p.add_argument(
        "--hand",
        default="three-finger",
        help="a built-in or vendor hand (grasp-planner hands list) or a hand file",
    )
    p.add_argument("--task", help="a library task id (grasp-planner tasks list), or none")
    _add_option_flags(p)
    p.add_argument("--out", metavar="grasp.json", help="write the whole result as JSON")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--render", metavar="grasp.png", help="draw the best grasp (frame M)")
    p.add_argument(
        "--render-grid",
        metavar="grid.png",
        help="draw the top grasps side by side, one panel each (frame M)",
    )
    p.add_argument(
        "--grid",
        type=int,
        metavar="K",
        help="with --render-grid: the K best grasps, 1 to --top-k (default: all of top, at most 6)",
    )
    p.add_argument("--scene", metavar="grasp.glb", help="write the best grasp as a glTF scene")
    p.add_argument(
        "--scene-frame",
        choices=["O", "M"],
        default="O",
        help="the scene's frame: O, the body frame (default), or M, the mesh file's",
    )
    p.set_defaults(run=_plan)


def _add_batch_parser(subparsers: argparse._SubParsersAction) -> None:
    """``batch``: the manifest, the results file, and where the items run."""
    b = subparsers.add_parser("batch", help="plan every item of a manifest, resumably")
    b.add_argument("manifest", help="a YAML, JSON or JSON-lines manifest")
    b.add_argument("--out", required=True, metavar="results.jsonl", help="one line per item")
    b.add_argument("--workers", type=int, help="processes (default: every CPU)")
    b.add_argument(
        "--ray", nargs="?", const="", metavar="ADDRESS", help="run on Ray (local when no address)"
    )
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.set_defaults(run=_batch)
