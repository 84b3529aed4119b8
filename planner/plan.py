r"""The grasp planner: the grasp that maximises the task's PM (3.1-6) for a mesh, a hand and a
task, with every number needed to trust it.

``plan(mesh, hand, task, options)`` runs the two stages of
docs/architecture.md#the-data-flow-of-a-plan:

- **Stage 1** (:mod:`planner.stage1`, its tools in :mod:`planner.search`): contact sets
  sampled on the surface (antipodal-biased and weighted by the curvature-adjusted friction
  of Appendix A), rejected unless in force closure with :math:`\mu_e`, inverse kinematics
  with the palm free, collisions dropped, every survivor scored in batch.
- **Stage 2** (:mod:`planner.optimize`): the best few refined by a CasADi NLP (IPOPT) over the
  object pose in the palm, the joint angles and the contact positions on local quadric
  patches of the surface; each refined grasp is put back on the mesh, re-solved, re-checked
  and re-scored by the numpy code of stage 1, and kept only if it is valid and better. The
  result is never worse than the best sampled candidate.

Two more problem forms, as in Example 3-8: **fixed contacts** (``PlanOptions.contacts``, no contact
search; the mesh is then optional) and a **constrained object motion** (``PlanOptions.motion``: the
object pose in the palm moves only along given twists within bounds; it needs fixed contacts).

Frames (docs/conventions.md#frames-and-their-names): O is the object's body frame (centre of mass,
principal axes; :mod:`planner.geometry.body`), M the mesh file's frame, P the palm frame. ``X_PO``
is the object's pose in the palm, ``X_MO`` the body frame in the mesh frame. Contacts are reported
in O and in M. Task ellipsoids are given in the task's frame (``mesh_at_com``: M's axes at the
centre of mass; ``principal_axes``: O) and rotated into O.

Determinism: the same inputs and seed give the same result, to the last bit, however busy the
machine is, unless the time budget cut work short. No step is bounded by the clock (stage 1
samples whole batches, IPOPT stops on its iteration count); the budget only stops stage 1
between batches and skips whole refinements, and then ``PlanResult.budget_exhausted`` is true
and ``budget_cut`` says what was cut. Only ``timings`` differs from run to run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from planner.geometry.mesh import ObjectMesh, load_mesh
from planner.grasp_scores import effective_mu
from planner.hands.description import load_hand
from planner.hands.kinematics import coupling_table
from planner.hands.model import Hand
from planner.hands.subset import parse_fingers, subset_hand, subsets
from planner.optimize import refine_grasp
from planner.optimize import report as refinement_report
from planner.options import FixedContacts, ObjectMotion, PlanOptions
from planner.problem import Grasp, Problem, check_inputs, planning_problem
from planner.results import PlanResult
from planner.scoring import is_valid, make_grasp, score_grasps
from planner.search import StageCounts, contact_model_name
from planner.stage1 import VERIFY_POOL, Candidates, stage1_fixed, stage1_mesh, timed
from planner.tasks import Task

__all__ = [
    "PROGRESS_STAGES",
    "FixedContacts",
    "Grasp",
    "ObjectMotion",
    "PlanOptions",
    "PlanResult",
    "Problem",
    "check_inputs",
    "is_valid",
    "make_grasp",
    "plan",
    "score_grasps",
]

CHECK_FACTOR = 4
"""Ranked stage-1 grasps re-checked (fine collision samples, LP closure) per grasp wanted."""
STAGE1_SHARE = 0.6
"""Share of the time budget stage 1 may use when refinements are asked for."""


# --------------------------------------------------------------------------------------------
# stage 1
# --------------------------------------------------------------------------------------------


PROGRESS_STAGES = ("prepare", "candidates", "refinement", "verification", "done")
"""The stages :func:`plan` reports to its ``progress`` callback, in order ("refinement" only
with ``refine`` > 0 and a grasp to refine, "verification" only with ``verify``)."""

Progress = Callable[[dict[str, Any]], None]
"""A progress callback: called with ``{"stage", "done", "total", "elapsed_s"}``."""


class _Reporter:
    """Calls a progress callback (or nothing) with the stage, the work done of the stage's
    total and the seconds since the plan began. What it reports is read off the planner's own
    counters; nothing the planner decides depends on it."""

    def __init__(self, callback: Progress | None, start: float):
        self.callback = callback
        self.start = start

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.callback is not None:
            elapsed = time.perf_counter() - self.start
            self.callback(
                {"stage": stage, "done": int(done), "total": int(total), "elapsed_s": elapsed}
            )


# --------------------------------------------------------------------------------------------
# the planner
# --------------------------------------------------------------------------------------------


def _distinct_best(c: Candidates, count: int) -> np.ndarray:
    """Indices of the ``count`` best candidates by PM, one per distinct contact set."""
    order = np.argsort(-c.pm, kind="stable")
    seen, out = set(), []
    for i in order:
        key = tuple(np.round(c.points[i].ravel(), 6)) + tuple(np.round(c.X_PO[i, :3, 3], 4))
        if key in seen:
            continue
        seen.add(key)
        out.append(i)
        if len(out) == count:
            break
    return np.array(out, dtype=int)


def _refinements(
    problem: Problem, top: list[Grasp], end: float, budget_cut: list, report: _Reporter
) -> list[dict]:
    """Stage 2 on the best ``options.refine`` grasps of ``top``: one report per grasp (the
    keys of :data:`planner.optimize.REPORT_KEYS` and ``index``; an accepted one also carries
    its refined ``grasp``).

    A refinement is bounded by IPOPT's iterations, never by the clock; the time budget (ending
    at ``end``, a ``perf_counter`` time) only skips whole refinements: each one is started
    only when the time left exceeds the mean time of those before it. Skipped refinements are
    said in ``budget_cut``; ``report`` is told each refinement done."""
    out: list[dict[str, Any]] = []
    spent: list[float] = []
    skipped: list[int] = []
    chosen = top[: problem.options.refine]
    for i, grasp in enumerate(chosen):
        report("refinement", i, len(chosen))
        begin = time.perf_counter()
        if end - begin <= (np.mean(spent) if spent else 0.0):
            skipped.append(i)
            out.append(
                {"index": i} | refinement_report(grasp, "skipped", reason="time budget exhausted")
            )
            continue
        refined, rep = refine_grasp(problem, grasp)
        out.append({"index": i} | rep | ({"grasp": refined} if rep["accepted"] else {}))
        spent.append(time.perf_counter() - begin)
    report("refinement", len(chosen), len(chosen))
    if skipped:
        budget_cut.append(
            f"refinement{'s' if len(skipped) > 1 else ''} of grasp"
            f"{'s' if len(skipped) > 1 else ''} {', '.join(map(str, skipped))} skipped"
        )
    return out


def plan(
    mesh: ObjectMesh | str | None,
    hand: Hand | str,
    task: Task | str | None,
    options: PlanOptions | None = None,
    *,
    progress: Progress | None = None,
) -> PlanResult:
    """The grasp that maximises PM (3.1-6) for a mesh, a hand and a task (module docstring).

    Parameters
    ----------
    mesh : ObjectMesh, str or None
        The object (a path, ``sample:<name>``, ``ycb:<id>``); None only with fixed contacts.
    hand : Hand or str
        A hand or a built-in hand's name / a hand file.
    task : Task, str or None
        A task or a library task id; None plans with unit balls.
    options : PlanOptions, optional
    progress : callable, optional
        Called with a small dict ``{"stage", "done", "total", "elapsed_s"}`` at each stage
        boundary (:data:`PROGRESS_STAGES`, in order), after each batch of stage 1 (contact
        sets sampled of those planned; the total grows when stage 1 samples another round) and
        after each refinement and each grasp verified; last with ``{"stage": "done", "done":
        1, "total": 1}``. It only observes: the result is the same, to the bit, with or
        without it. An exception it raises is not caught: it ends the plan and propagates
        to the caller of ``plan``.

    Returns
    -------
    PlanResult
        ``found`` False, with ``reason``, when no grasp passed every check; never a grasp
        that failed one.

    Raises
    ------
    InputError
        Bad options, a task of the wrong dimension, a gravity task without a mass.
    """
    options = PlanOptions() if options is None else options
    if options.fingers != "all":  # a subset of the fingers, or "auto"
        return plan_fingers(mesh, hand, task, options, progress=progress)
    start = time.perf_counter()
    report = _Reporter(progress, start)
    report("prepare", 0, 1)
    timings: dict[str, float] = {}
    problem, budget_start = _prepared(mesh, hand, task, options, timings, start)
    found, counts, budget_cut = _candidates(problem, options, budget_start, timings, report)
    t = time.perf_counter()
    top = _checked(problem, options, found, counts)
    t = timed(timings, "check", t)
    best_sampled = top[0].pm if top else 0.0
    refinements: list[dict] = []
    refined: dict[int, Grasp] = {}
    if top and options.refine > 0:
        end = budget_start + options.time_budget
        refinements = _refinements(problem, top, end, budget_cut, report)
        refined = {id(r): r.pop("grasp") for r in refinements if r["accepted"]}
        top += list(refined.values())
        t = timed(timings, "refine", t)
    top, verification = _ordered(problem, options, top, timings, t, report)
    ranked = list(top)  # every checked grasp, with its taking, before the cut to top_k
    top = top[: options.top_k]
    for r in refinements:  # where each accepted refinement ended up in the ranking
        if r["accepted"]:
            r |= _placement(refined[id(r)], ranked, top)
    timings["total"] = time.perf_counter() - start
    report("done", 1, 1)
    return _plan_result(
        problem, options, top, verification, counts, refinements, timings, budget_cut, best_sampled
    )


def _prepared(
    mesh: ObjectMesh | str | None,
    hand: Hand | str,
    task: Task | str | None,
    options: PlanOptions,
    timings: dict[str, float],
    start: float,
) -> tuple[Problem, float]:
    """The planning problem, with the friction of its object's pool computed (cached with the
    object), and the ``perf_counter`` time preparing ended, from which the budget counts."""
    problem = planning_problem(mesh, hand, task, options)
    t = timed(timings, "prepare", start)
    if problem.model is not None:
        # the pool's friction is part of preparing the object (cached with it)
        k = len(problem.hand.fingers)
        effective_mu(problem.model, problem.hand, np.zeros((1, k), int), 1.0, options.curvature)
        t = timed(timings, "prepare", t)
    return problem, t


def _candidates(
    problem: Problem,
    options: PlanOptions,
    budget_start: float,
    timings: dict[str, float],
    report: _Reporter,
) -> tuple[Candidates, StageCounts, list[str]]:
    """Stage 1's candidates, its counts and what the time budget cut of it (``budget_cut``):
    stage 1 may use :data:`STAGE1_SHARE` of the budget when refinements are asked for."""
    share = STAGE1_SHARE if options.refine > 0 else 1.0
    deadline = budget_start + share * options.time_budget
    counts = StageCounts()
    rng = np.random.default_rng(options.seed)
    report("prepare", 1, 1)
    if options.contacts is not None:
        report("candidates", 0, 1)
        found, cut = stage1_fixed(problem, counts, timings, rng)
    else:
        found, cut = stage1_mesh(problem, deadline, counts, timings, rng, report)
    report("candidates", counts.sampled, counts.sampled)
    return found, counts, [] if cut is None else [cut]


def _checked(
    problem: Problem, options: PlanOptions, found: Candidates, counts: StageCounts
) -> list[Grasp]:
    """The best distinct candidates, by PM, that pass the fine checks, as many as the plan
    wants (``top_k``, ``refine``, the verification pool); each dropped one moves in ``counts``
    from ``scored`` to ``collision``."""
    wanted = max(options.top_k, options.refine, VERIFY_POOL if options.verify else 0)
    top = []
    for i in _distinct_best(found, CHECK_FACTOR * wanted):
        grasp = make_grasp(
            problem,
            found.points[i],
            found.normals[i],
            None if found.faces is None else found.faces[i],
            found.q[i],
            found.X_PO[i],
            "sampled",
        )
        if is_valid(problem, grasp)[0]:
            top.append(grasp)
        else:  # the fine check found what the screening did not: dropped here, not scored
            counts.scored -= 1
            counts.collision += 1
        if len(top) == wanted:
            break
    return top


def _ordered(
    problem: Problem,
    options: PlanOptions,
    top: list[Grasp],
    timings: dict[str, float],
    t: float,
    report: _Reporter,
) -> tuple[list[Grasp], dict | None]:
    """The checked grasps in the planner's order (by PM; on a mesh with their takings, those
    the hand can take first, and with ``verify`` verified by :func:`_verified`) and the
    verification's summary (None without it). ``top`` is sorted in place."""
    top.sort(key=lambda g: -g.pm)
    verification = None
    if problem.model is not None and not problem.planar:
        # the grasps the hand can take first (planner.taking): holdable, then those whose
        # approach and closing clear the object, each part by PM
        top = _with_takings(problem, top)
        top.sort(key=_taken_first)
        t = timed(timings, "taking", t)
        if options.verify is not None and top:
            top, verification = _verified(
                problem, top[:VERIFY_POOL], options.verify, options.top_k, report
            )
            t = timed(timings, "verify", t)
    return top, verification


def _plan_result(
    problem: Problem,
    options: PlanOptions,
    top: list[Grasp],
    verification: dict | None,
    counts: StageCounts,
    refinements: list[dict],
    timings: dict[str, float],
    budget_cut: list[str],
    best_sampled: float,
) -> PlanResult:
    """The plan's result: its first grasp that held (with ``verify``; else its first grasp),
    ``top`` and every number needed to trust them, or why none was found."""
    held = top if verification is None else top[: verification["held"]]
    reason = _not_found_reason(top, held, counts, budget_cut, verification)
    return PlanResult(
        found=bool(held),
        reason=reason,
        grasp=held[0] if held else None,
        top=top,
        hand=problem.hand.name,
        task=None if problem.task is None else problem.task.id,
        mesh=problem.source,
        measure=problem.measure,
        gamma=problem.gamma,
        contact_model=problem.contact_model,
        mu0=problem.mu0,
        mu_torsion0=problem.mu_torsion0,
        curvature=options.curvature,
        cone_edges=options.cone_edges,
        torque_scale=problem.torque_scale,
        X_MO=None if problem.model is None else problem.model.body.X_MO,
        mass=options.mass if problem.model is None else problem.model.body.mass,
        counts=counts,
        refinements=refinements,
        timings=timings,
        seed=options.seed,
        budget_exhausted=bool(budget_cut),
        budget_cut=budget_cut,
        best_sampled_pm=best_sampled,
        mesh_warnings=[] if problem.model is None else list(problem.model.obj.report.warnings),
        joint_names=problem.hand.joint_names,
        couplings=coupling_table(problem.hand),
        fingertip_only=not problem.hand.has_link_geometry,
        verification=verification,
        hand_model=problem.hand,
        object_model=problem.model,
    )


def _placement(grasp: Grasp, ranked: list[Grasp], top: list[Grasp]) -> dict[str, Any]:
    """Where a refined grasp ended up: its ``rank`` in ``top`` (None: cut by ``top_k``) and
    its taking's ``holdable`` and ``collision_free``. Grasps are matched by posture (the
    taking and the verification copy them)."""

    def same(g: Grasp) -> bool:
        return np.array_equal(g.q, grasp.q) and np.array_equal(g.X_PO, grasp.X_PO)

    out: dict[str, Any] = {"rank": next((i for i, g in enumerate(top) if same(g)), None)}
    taken = next((g for g in ranked if same(g)), None)
    if taken is not None and taken.taking is not None:
        out["holdable"] = bool(taken.taking["holdable"])
        out["collision_free"] = bool(taken.taking["collision_free"])
    return out


def _verified(
    problem: Problem, ranked: list[Grasp], verify: str, top_k: int, report: _Reporter
) -> tuple[list[Grasp], dict]:
    """Physics in the loop: the ranked grasps (each with its ``taking``) are verified in
    MuJoCo in rank order until one passes, for each tier of ``verify`` in turn
    (:func:`planner.physics.protocols.preference`: a grasp passes a tier when it holds under
    every protocol of it) until one passes it. A grasp is simulated under a protocol once.

    Returns the grasps to list and a summary. When one passes, it comes first, followed by
    the best ranked others (``top_k`` in all); each simulated grasp carries in its ``taking``
    the verdict that decided its last tier (``verification``: the first that failed, else the
    last) and whether it held under each protocol it was simulated under (``held_under``).
    The summary says which tier the chosen grasp passed (``protocol``, its protocols joined
    by ``+``; the last tier tried when none passed), the tiers in order (``protocols``), how
    many simulations were run (``tried``), how many ranked grasps could be tried
    (``ranked``), whether one passed (``held`` 1 or 0), its rank in the planner's order
    (holdable, collision-free, PM) (``chosen_rank``, None when none passed) and the number of
    convex pieces of the simulated object. ``report`` is told each simulation.
    """
    from planner.physics.decompose import convex_pieces
    from planner.physics.protocols import preference
    from planner.taking import verification

    model = problem.model
    assert model is not None  # only plans on a mesh are verified
    pieces = convex_pieces(model.mesh_O)
    tiers = preference(verify)
    bound = len(ranked) * len({name for tier in tiers for name in tier})
    verdicts: dict[tuple[int, str], dict] = {}  # (rank, protocol) -> verdict

    def verdict(rank: int, name: str) -> dict:
        if (rank, name) not in verdicts:
            report("verification", len(verdicts), bound)
            taken = ranked[rank].taking
            assert taken is not None  # _with_takings gave every ranked grasp one
            found = verification(
                problem.hand, taken, ranked[rank].X_PO, model.mesh_O, model.body.mass,
                problem.mu0, problem.mu_torsion0, protocol=name, pieces=pieces,
            )  # fmt: skip
            found.pop("wall_seconds")  # the plan's timings["verify"] has it; no clock
            verdicts[rank, name] = found
        return verdicts[rank, name]

    listed = list(ranked)
    chosen, used = None, tiers[0]
    for used in tiers:
        for rank, grasp in enumerate(ranked):
            deciding = next((v for v in (verdict(rank, n) for n in used) if not v["success"]), None)
            held = {n: verdicts[r, n]["success"] for r, n in verdicts if r == rank}
            last = verdicts[rank, used[-1]] if deciding is None else deciding
            assert grasp.taking is not None
            taken = grasp.taking | {"verification": last, "held_under": held}
            listed[rank] = replace(grasp, taking=taken)
            if deciding is None:
                chosen = rank
                break
        if chosen is not None:
            break
    report("verification", len(verdicts), len(verdicts))
    if chosen is None:  # the last tier simulated every ranked grasp
        top = listed[:top_k]
    else:
        top = [listed[chosen], *(listed[:chosen] + listed[chosen + 1 :])[: top_k - 1]]
    summary = {
        "protocol": "+".join(used),
        "protocols": ["+".join(tier) for tier in tiers],
        "tried": len(verdicts),
        "ranked": len(ranked),
        "held": int(chosen is not None),
        "chosen_rank": chosen,
        "pieces": len(pieces),
    }
    return top, summary


def _with_takings(problem: Problem, grasps: list[Grasp]) -> list[Grasp]:
    """The grasps with their forces, squeeze, pre-grasp and approach
    (:func:`planner.taking.takings`)."""
    from planner.taking import takings

    model = problem.model
    assert model is not None  # only plans on a mesh take their grasps
    found = takings(
        problem.hand, grasps, model.mesh_O, model.body.mass, problem.contact_model,
        problem.mu_torsion0, problem.mu0,
    )  # fmt: skip
    return [replace(g, taking=t) for g, t in zip(grasps, found, strict=True)]


def _not_found_reason(
    top: list[Grasp],
    held: list[Grasp],
    counts: StageCounts,
    budget_cut: list[str],
    verification: dict | None,
) -> str | None:
    """Why a plan found nothing (None when it found a grasp): what stage 1's counts say, or
    that no ranked grasp held in MuJoCo; and whether the time budget cut the search."""
    if held:
        return None
    if not top:
        reason = counts.reason() if counts.scored == 0 else "no scored grasp passed the checks"
        return reason + (" (the time budget ended the search early)" if budget_cut else "")
    assert verification is not None  # without it, held is top
    names = " or ".join(repr(n) for n in verification["protocols"])
    plural = "s" if len(verification["protocols"]) > 1 else ""
    reason = (
        f"none of the {verification['ranked']} best ranked grasps held in MuJoCo under the "
        f"{names} protocol{plural} (each grasp's taking.verification says why)"
    )
    if budget_cut:
        reason += "; the time budget ended the search early, so fewer were ranked"
    return reason


def _taken_first(grasp: Grasp) -> tuple[bool, bool]:
    """The sort key of grasps with a taking: holdable ones first, then collision-free ones."""
    assert grasp.taking is not None  # _with_takings gave it one
    return not grasp.taking["holdable"], not grasp.taking["collision_free"]


def with_options(options: PlanOptions, **changes: Any) -> PlanOptions:
    """A copy of ``options`` with some fields changed (validated when planning)."""
    return replace(options, **changes)


def plan_fingers(
    mesh: ObjectMesh | str | None,
    hand: Hand | str,
    task: Task | str | None,
    options: PlanOptions,
    *,
    progress: Progress | None = None,
) -> PlanResult:
    """:func:`plan` with ``options.fingers`` a list of finger names or "auto".

    A list: the plan of the hand restricted to those fingers
    (:func:`planner.hands.subset.subset_hand`; the others idle, held straight). "auto": the full
    hand's plan, and while it (then each subset) finds no grasp (with ``verify``: none that
    held), the plan of the next subset of :func:`planner.hands.subset.subsets`; the first
    that finds one is returned, else the full hand's. Each hand tried is a whole plan with
    the same seed and the same ``time_budget`` (the budget cuts within a unit, as in
    :func:`plan`, and is flagged in ``budget_cut`` with the unit's fingers); whether another
    unit is tried depends on what was found, never on the clock. ``fingers_tried`` lists the
    units; ``timings["fingers_<i>"]`` their seconds and ``timings["total"]`` the whole.
    ``progress`` sees each unit's stages, and "done" once, at the end.
    """
    start = time.perf_counter()
    hand = load_hand(hand) if not isinstance(hand, Hand) else hand
    check_inputs(hand, None, options, mesh=mesh is not None)
    contact_model = contact_model_name(hand, options.contact_model)
    choice = parse_fingers(hand, options.fingers, contact_model)
    units: list[tuple[str, ...] | None]
    if isinstance(choice, tuple):
        units = [choice]
    else:  # "auto" (or "all" spelt with spaces: the full hand only)
        units = [None, *subsets(hand, contact_model)] if choice == "auto" else [None]
    if mesh is not None and not isinstance(mesh, ObjectMesh):
        mesh = load_mesh(mesh)  # once for every unit

    def observe(event: dict[str, Any]) -> None:
        if progress is not None and event["stage"] != "done":
            progress(event)

    unit_options = replace(options, fingers="all")
    tried: list[dict[str, Any]] = []
    results: list[PlanResult] = []
    timings: dict[str, float] = {}
    for i, fingers in enumerate(units):
        unit_hand = hand if fingers is None else subset_hand(hand, fingers)
        result = plan(mesh, unit_hand, task, unit_options, progress=observe)
        results.append(result)
        names = [f.name for f in unit_hand.fingers]
        tried.append({"fingers": names, "found": result.found, "reason": result.reason})
        timings[f"fingers_{i}"] = result.timings["total"]
        if result.found:
            break
    chosen = results[-1] if results[-1].found else results[0]
    cuts = [
        f"fingers {', '.join(t['fingers'])}: {cut}"
        for t, r in zip(tried, results, strict=True)
        for cut in r.budget_cut
    ]
    reason = chosen.reason
    if not chosen.found and len(results) > 1:
        reason = f"{reason}; none of the {len(results) - 1} subsets of the fingers found one either"
    timings = chosen.timings | timings | {"total": time.perf_counter() - start}
    if progress is not None:
        _Reporter(progress, start)("done", 1, 1)
    return replace(
        chosen,
        reason=reason,
        budget_cut=cuts,
        budget_exhausted=bool(cuts),
        timings=timings,
        fingers_tried=tried,
    )
