r"""Stage 2 of the planner: a stage-1 grasp refined by a CasADi NLP solved with IPOPT.

Decision variables
    The object pose in the palm, :math:`X_{PO}(\xi) = \exp(\hat\xi)\,X_{PO}^{(1)}` with
    :math:`\xi = (v, \omega)` a palm-frame twist from the stage-1 pose (or, with a constrained
    motion, :math:`X_{PO}(s) = \exp(\sum_j s_j\hat\xi_j)X^0_{PO}`, s within its bounds); the
    joint angles :math:`\theta`; and, when contacts are searched, each contact's coordinates
    :math:`(u_i, v_i)` on a local quadric patch of the surface.
Surface
    Around each stage-1 contact :math:`p_i` (outward normal :math:`n_i`, tangents
    :math:`t_1, t_2`) the mesh vertices within :data:`PATCH_FACTOR` patch radii are fitted by
    :math:`h(u, v) = l_1 u + l_2 v + a u^2 + b uv + c v^2` (Appendix A's graph
    parametrisation (a-1)); the contact is :math:`p_i + u t_1 + v t_2 + h n_i`, its outward
    normal :math:`\propto n_i - h_u t_1 - h_v t_2`, and :math:`(u, v)` stays in the fitted
    disc (a trust region).
Constraints
    Fingertip centres at :math:`p_i + r_i N_i` (forward kinematics in CasADi); joint limits as
    bounds; no penetration: every link and palm axis sample that was within
    :data:`~planner.nlp_terms.ACTIVE_DISTANCE` of the object at the stage-1 posture keeps its
    capsule radius plus the clearance on the outer side of the tangent plane at its closest
    surface point (the surface is re-anchored at the start of each refinement); no finger
    against another: the closest spheres of two fingers' parts within
    :data:`~planner.nlp_terms.SELF_ACTIVE` keep their distance along its start direction
    (:func:`~planner.nlp_terms.self_clearance`); an internal force inside smooth, narrowed
    friction cones (:func:`~planner.nlp_terms.internal_force`). These terms are built in
    :mod:`planner.nlp_terms`.
Objective
    The reported PM itself. With ``derivatives="exact"`` (the default) G (2.2-4) and J_h
    (2.2-10) are CasADi expressions of the decision variables
    (:func:`~planner.nlp_terms.matrices_sx`) and PM is lifted (:mod:`planner.lifted`): the
    measure's smooth reformulation with extra variables and equations, so that IPOPT gets
    exact gradients and Hessians of everything.
    Where PM has no lifted form (the ``epsilon`` measure, planar hands, J_h not onto, a
    degenerate start) and with ``derivatives="finite differences"``, the numpy PM of stage 1
    (:func:`planner.grasp_scores.grasp_measures`) sits inside a :class:`casadi.Callback`
    (:mod:`planner.fd_objective`), its
    gradient by batched central differences, with a limited-memory Hessian. IPOPT stops on its
    iteration count (:data:`MAX_ITER_EXACT`, :data:`MAX_ITER`), never on the clock, so that the
    same grasp refines to the same grasp however busy the machine is. With exact derivatives
    a kept step is refined again from the kept grasp, re-anchored there, and a step no better on
    the mesh is tried again in a smaller trust region (:data:`ROUNDS`).
    Variables are of order 1: the translation in units of its largest step, (u, v) in patch
    radii.

Afterwards the refined grasp is **put back on the mesh** (each contact projected to its
closest surface point, the mesh's face normal taken), the inverse kinematics re-solved from the
NLP's solution, and the grasp re-checked and re-scored from scratch by
:func:`planner.scoring.make_grasp`; it is kept only when valid (force closure with mu_e, fingertips
on the contacts, no collision) and better than the grasp it started from.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner.contacts import wrench_basis
from planner.fd_objective import PMCallback, Values, pm_values
from planner.geometry.distance import closest_surface_points
from planner.geometry.surface import outward_face_normals
from planner.hands.ik import solve_ik
from planner.hands.ik_palm_free import solve_ik_palm_free
from planner.hands.ik_solver import joint_limits
from planner.hands.kinematics import finger_columns
from planner.lifted import (
    LiftedMeasure,
    lifted_pm,
    row_blocks,
)
from planner.nlp_terms import (
    finger_frames,
    initial_internal_force,
    internal_force,
    matrices_sx,
    no_penetration,
    patch_point,
    quadric_patch,
    se3_exp,
    self_clearance,
)
from planner.problem import Grasp, Problem, check_motion
from planner.scoring import is_valid, make_grasp

__all__ = ["refine_grasp"]

PATCH_FACTOR = 2.5
"""The quadric patch (and trust region) radius, in fingertip patch radii."""
MIN_PATCH = 2e-3
"""Smallest patch radius (m)."""
SAFETY = 1e-3
"""Extra clearance (m) in the linearised no-penetration constraints (the tangent planes
under-estimate how fast a curved surface comes closer)."""
MAX_ITER = 20
"""IPOPT iterations per refinement with finite differences (the only bound on its work)."""
MAX_ITER_EXACT = 300
"""IPOPT iterations per round of a refinement with exact derivatives."""
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
"""IPOPT's return statuses of a converged round."""
SHRINK = 0.5
"""Factor of the trust region after a round whose step, back on the mesh, was no better at
any length of :data:`BACKTRACK`."""
MIN_REGION = 0.25
"""Smallest trust region, relative to the full one (so at most two shrinks)."""
ROUNDS = 4
"""NLP rounds of a refinement with exact derivatives, at most. The NLP linearises the
clearances and anchors the surface patches and the lifted forms at its start, and its trust
region is small (:data:`POSE_STEP`, :data:`PATCH_FACTOR`): a kept step is followed by a
second round from the kept grasp, and later ones only while the last kept round stopped at
its iteration limit (maximising PM tends to points where the start's lifted forms are nearly
degenerate; the next round's are rebuilt there). A round whose step was no better on the
mesh (the NLP's model, quadric patches, stage-1 mu_e and linearised clearances, wrong that
far out) is followed, unless the grasp kept so far is a converged round's, by one from the
same grasp in a trust region :data:`SHRINK` times as large, down to :data:`MIN_REGION`, as
a trust-region method shrinks its radius when the model's prediction fails. On the 75 YCB
refinements of ``benchmarks/bench_refine.py`` this took IPOPT's converged rounds among the
returned grasps from 65 to 70 (BENCHMARKS.md)."""
BACKTRACK = (1.0, 0.5, 0.25, 0.125, 0.0625)
"""Fractions of the NLP's step tried, in turn, until one is valid and better."""
POSE_STEP = (0.02, 0.2)
"""Largest translation (m) and rotation (rad) of the object pose from the stage-1 pose."""
# --------------------------------------------------------------------------------------------
# the NLP
# --------------------------------------------------------------------------------------------


def _ipopt_options(exact: bool) -> dict:
    """IPOPT's options: bounded by iterations only (never the clock)."""
    options = {
        "ipopt.max_iter": MAX_ITER_EXACT if exact else MAX_ITER,
        "ipopt.tol": 1e-9 if exact else 1e-7,
        # the lifted equations are of order 1: satisfied this well, the lifted PM is the
        # numpy PM of the solution's geometry to 1e-9
        "ipopt.constr_viol_tol": 1e-12 if exact else 1e-4,
        # the start is the stage-1 grasp, feasible and with its measures exact: a small
        # barrier parameter keeps IPOPT from first trading PM for distance to the bounds
        "ipopt.mu_init": 1e-4 if exact else 0.1,
        # bounds as stated: relaxed (IPOPT's default, by 1e-8), the lifted epigraph slacks
        # go negative and the lifted PM overstates the measure by that much
        "ipopt.bound_relax_factor": 0.0,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
    }
    if not exact:
        options["ipopt.hessian_approximation"] = "limited-memory"
    return options


def _inverse(X: ca.SX) -> ca.SX:
    R, p = X[:3, :3], X[:3, 3]
    out = ca.SX.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -ca.mtimes(R.T, p)
    return out


def refine_grasp(
    problem: Problem, grasp: Grasp, *, derivatives: str = "exact"
) -> tuple[Grasp | None, dict[str, Any]]:
    """Refine one stage-1 grasp (module docstring).

    Parameters
    ----------
    problem : planner.problem.Problem
    grasp : planner.problem.Grasp
        A valid stage-1 grasp.
    derivatives : {"exact", "finite differences"}
        "exact": PM lifted (:mod:`planner.lifted`) where it has a lifted form, with IPOPT's
        exact Hessian; elsewhere (and always with "finite differences") the numpy PM through
        a callback with batched central differences and a limited-memory Hessian.

    Returns
    -------
    refined : Grasp or None
        The refined grasp, re-checked and re-scored, when it is valid and better.
    report : dict
        The keys of :data:`REPORT_KEYS`, whatever happened: ``status`` (IPOPT's return
        status), ``iterations``, ``pm_before``, ``pm_nlp`` (the NLP's PM at its solution,
        before projecting back onto the mesh; None when no NLP ran), ``pm_after`` (the
        re-scored PM, or None), ``step`` (the fraction of the NLP's step taken, None when
        none was kept), ``accepted``, ``reason`` and ``rounds`` (the NLP rounds that ran:
        :data:`ROUNDS`). No wall-clock figure: a report is the same on every run.
    """
    if problem.hand.planar and problem.options.motion is None:
        return None, report(
            grasp, "skipped", reason="planar hands refine only along a constrained motion"
        )
    kept, out = _refine_round(problem, grasp, derivatives)
    stepped, rounds, region = kept is not None, 1, 1.0
    while out["derivatives"] == "exact" and rounds < ROUNDS:
        if stepped:
            # a step kept: again from the kept grasp, the surface patches, linearised
            # clearances and lifted program re-anchored there; after the second round only
            # while the last one stopped at its iteration limit
            if rounds > 1 and out["status"] != "Maximum_Iterations_Exceeded":
                break
        else:
            # the last round's step, back on the mesh, was no better at any length: the
            # NLP's model (quadric patches, stage-1 mu_e, linearised clearances) was wrong
            # that far out, so the trust region shrinks, as in a trust-region method; unless
            # the grasp kept is a converged round's already
            region *= SHRINK
            if region < MIN_REGION or (kept is not None and out["status"] in CONVERGED):
                break
        again, last = _refine_round(problem, grasp if kept is None else kept, derivatives, region)
        rounds, stepped = rounds + 1, again is not None
        iterations = out["iterations"] + last["iterations"]
        if stepped:
            kept, out = again, last | {"iterations": iterations, "pm_before": grasp.pm}
        elif kept is None:  # nothing kept yet: the last round's report, of all the work
            out = last | {"iterations": iterations}
        else:  # the earlier round's grasp and report stand
            out = out | {"iterations": iterations}
    return kept, out | {"rounds": rounds}


def _refine_round(
    problem: Problem, grasp: Grasp, derivatives: str, region: float = 1.0
) -> tuple[Grasp | None, dict[str, Any]]:
    """One NLP round of :func:`refine_grasp` from ``grasp``, within ``region`` times the full
    trust region (:data:`POSE_STEP`, :data:`PATCH_FACTOR`): the refined grasp (or None) and
    its report (without ``rounds``)."""

    hand, opts = problem.hand, problem.options
    k, m = len(hand.fingers), hand.dof
    fixed = opts.contacts is not None
    # ---- decision variables: pose, joints, contact coordinates, internal force --------------
    s, X_PO, pose_lo, pose_hi, pose0 = _pose_variables(opts.motion, grasp, region)
    q = ca.SX.sym("theta", m)
    lo_q, hi_q = joint_limits(hand)
    uv = ca.SX.sym("uv", 0 if fixed else 2 * k)
    points, normals, bounds_uv = _surface_contacts(problem, grasp, uv, region)
    f = ca.SX.sym("f", 0 if fixed or problem.contact_model == "frictionless" else 3 * k)
    frames, g, lbg, ubg = _constraints(problem, grasp, q, X_PO, points, normals, f)

    # ---- start -----------------------------------------------------------------------------
    uv_b = np.repeat(bounds_uv, 2) if not fixed else np.zeros(0)
    f0 = initial_internal_force(problem, grasp) if f.numel() else np.zeros(0)
    lbx = np.r_[pose_lo, lo_q, -uv_b, np.full(f.numel(), -np.inf)]
    ubx = np.r_[pose_hi, hi_q, uv_b, np.full(f.numel(), np.inf)]
    x0 = np.clip(np.r_[pose0, grasp.q, np.zeros(len(uv_b)), f0], lbx, ubx)
    nlp = _NLP(ca.vertcat(s, q, uv, f), x0, lbx, ubx, g, lbg, ubg)

    # ---- objective: PM lifted (exact derivatives) or through the numpy callback -------------
    values, size = pm_values(problem, grasp)
    geometry = ca.vertcat(
        ca.reshape(X_PO[:3, :].T, 12, 1), q, *[p for p in points], *[n for n in normals]
    )
    lifted: LiftedMeasure | None = None
    why_not: str | None = "finite differences asked for"
    if derivatives == "exact" and not hand.planar:
        lifted, why_not = _lifted(problem, grasp, nlp, X_PO, frames, points, normals)
    elif hand.planar:
        why_not = "planar hands have no lifted form here"
    if lifted is not None:
        objective = -lifted.value(lifted.w)
    else:
        nlp.callback = PMCallback("neg_pm", size, values)  # alive as long as the solver
        objective = nlp.callback(geometry)
    z_opt, solved = _solve(nlp, objective, lifted, why_not, values, geometry)

    # ---- back on the mesh, re-solved, re-checked, re-scored ---------------------------------
    pose_fn = ca.Function("pose", [nlp.z], [X_PO, ca.horzcat(*points).T, ca.horzcat(*normals).T])
    back = _BackOnTheMesh(problem, grasp, pose_fn, slice(len(pose0), len(pose0) + m))
    # the NLP's cones use stage-1 mu_e and smooth normals, its clearances are linearised; on
    # the mesh a step may fail a check the NLP could not see, so it is shortened
    # (backtracking) before giving up
    for t in BACKTRACK:
        refined, why = back(nlp.x0 + t * (z_opt - nlp.x0))
        pm_after = None if refined is None else refined.pm
        if why == "valid and better":
            return refined, report(grasp, **solved, pm_after=pm_after, step=t, reason=why)
    return None, report(grasp, **solved, pm_after=pm_after, reason=why)


@dataclass
class _NLP:
    """The refinement's decision vector z with its start and bounds, and its constraints g
    with their bounds (numpy arrays beside the SX)."""

    z: ca.SX
    x0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    g: ca.SX
    lbg: np.ndarray
    ubg: np.ndarray
    callback: Any = None  # the objective's casadi.Callback, kept alive with the NLP

    def add(
        self, w: ca.SX, w0: np.ndarray, lower: np.ndarray, upper: np.ndarray, equations: ca.SX
    ) -> None:
        """Append variables w (start w0, bounds) and equations (= 0)."""
        self.z, self.x0 = ca.vertcat(self.z, w), np.r_[self.x0, w0]
        self.lbx, self.ubx = np.r_[self.lbx, lower], np.r_[self.ubx, upper]
        n = equations.numel()
        self.g = ca.vertcat(self.g, equations)
        self.lbg, self.ubg = np.r_[self.lbg, np.zeros(n)], np.r_[self.ubg, np.zeros(n)]


def _lifted(
    problem: Problem,
    grasp: Grasp,
    nlp: _NLP,
    X_PO: ca.SX,
    frames: list[list[ca.SX]],
    points: list[Any],
    normals: list[Any],
) -> tuple[LiftedMeasure | None, str | None]:
    """PM's lifted program (:func:`planner.lifted.lifted_pm`) at the start, its variables and
    equations added to ``nlp``; or None and why there is none."""
    hand = problem.hand
    G_sx, J_sx = matrices_sx(problem, grasp, X_PO, frames, points, normals)
    G0, J0 = (np.asarray(a) for a in ca.Function("GJ", [nlp.z], [G_sx, J_sx])(nlp.x0))
    n_i = wrench_basis(problem.contact_model).shape[1]
    blocks = row_blocks(finger_columns(hand), n_i, hand.dof)
    lifted, why_not = lifted_pm(problem.measure, problem.ellipsoids, problem.gamma, G0, J0, blocks)
    if lifted is not None:
        equations = lifted.constraints(G_sx, J_sx, lifted.w)
        nlp.add(lifted.w, lifted.w0, lifted.lower, lifted.upper, equations)
    return lifted, why_not


def _solve(
    nlp: _NLP,
    objective: ca.SX,
    lifted: LiftedMeasure | None,
    why_not: str | None,
    values: Values,
    geometry: ca.SX,
) -> tuple[np.ndarray, dict[str, Any]]:
    """IPOPT on the NLP from its start: the solution (p,) and what the report says of it."""
    options = _ipopt_options(lifted is not None)
    solver = ca.nlpsol("refine", "ipopt", {"x": nlp.z, "f": objective, "g": nlp.g}, options)
    sol = solver(x0=nlp.x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    stats = solver.stats()
    z_opt = np.asarray(sol["x"]).ravel()
    geometry_at = ca.Function("geometry", [nlp.z], [geometry])
    return z_opt, {
        "status": stats.get("return_status", "unknown"),
        "iterations": int(stats.get("iter_count", 0)),
        "pm_nlp": -float(values(np.asarray(geometry_at(z_opt)).reshape(1, -1))[0]),
        "pm_lifted": None if lifted is None else -float(sol["f"]),
        "derivatives": "exact" if lifted is not None else f"finite differences ({why_not})",
    }


def _pose_variables(
    motion: Any, grasp: Grasp, region: float = 1.0
) -> tuple[ca.SX, ca.SX, np.ndarray, np.ndarray, np.ndarray]:
    """The object pose's decision variables and X_PO (SX 4 x 4) of them, with their bounds
    and start: a constrained motion's coordinates s, or a palm-frame twist from the stage-1
    pose (the translation in units of its largest step: variables of order 1), within
    ``region`` times :data:`POSE_STEP`."""
    if motion is not None:
        xi_dirs, lo_s, hi_s = check_motion(motion)
        s = ca.SX.sym("s", len(lo_s))
        X0 = np.eye(4) if motion.X_PO0 is None else np.asarray(motion.X_PO0, dtype=float)
        X_PO = ca.mtimes(se3_exp(ca.mtimes(ca.DM(xi_dirs).T, s)), ca.DM(X0))
        s0 = np.linalg.lstsq(xi_dirs.T, _log_twist(grasp.X_PO @ np.linalg.inv(X0)), rcond=None)[0]
        return s, X_PO, lo_s, hi_s, s0
    s = ca.SX.sym("xi", 6)
    X_PO = ca.mtimes(se3_exp(ca.vertcat(POSE_STEP[0] * s[:3], s[3:])), ca.DM(grasp.X_PO))
    step = region * np.r_[np.ones(3), np.full(3, POSE_STEP[1])]
    return s, X_PO, -step, step, np.zeros(6)


def _surface_contacts(
    problem: Problem, grasp: Grasp, uv: ca.SX, region: float = 1.0
) -> tuple[list[Any], list[Any], list[float]]:
    """Each contact point and outward normal (SX (3,)) on its quadric patch, as functions of
    (u, v) in patch radii, with the (u, v) bound, ``region`` times the patch's (fixed
    contacts: the stage-1 ones)."""
    points: list[Any] = []
    normals: list[Any] = []
    bounds_uv: list[float] = []
    for i, finger in enumerate(problem.hand.fingers):
        p0, n0 = grasp.points_O[i], grasp.normals_O[i]
        if uv.numel() == 0:
            points.append(ca.DM(p0))
            normals.append(ca.DM(n0))
            continue
        radius = max(PATCH_FACTOR * finger.fingertip.patch_radius, MIN_PATCH)
        t1, t2, coeffs = quadric_patch(problem.mesh_O, p0, n0, radius)
        p, N = patch_point(p0, n0, t1, t2, coeffs, radius * uv[2 * i], radius * uv[2 * i + 1])
        points.append(p)
        normals.append(N)
        bounds_uv.append(region / np.sqrt(2))
    return points, normals, bounds_uv


def _constraints(
    problem: Problem,
    grasp: Grasp,
    q: ca.SX,
    X_PO: ca.SX,
    points: list[Any],
    normals: list[Any],
    f: ca.SX,
) -> tuple[list[list[ca.SX]], ca.SX, np.ndarray, np.ndarray]:
    """The joint frames (per finger, SX) and the NLP's constraints g with their bounds:
    fingertip centres on the contacts, force closure, no penetration of the object, no finger
    against another, the cones."""
    hand, opts = problem.hand, problem.options
    frames, tips = [], []
    for finger, cols in zip(hand.fingers, finger_columns(hand), strict=True):
        frame, tip = finger_frames(finger, q[cols])
        frames.append(frame)
        tips.append(tip[:3, 3])
    X_OP = _inverse(X_PO)
    dim = 2 if hand.planar else 3
    g_tips = []
    for i, finger in enumerate(hand.fingers):
        centre_O = points[i] + finger.fingertip.radius * normals[i]
        tip_O = ca.mtimes(X_OP[:3, :3], tips[i]) + X_OP[:3, 3]
        g_tips.append((tip_O - centre_O)[:dim])
    g_clear = no_penetration(problem, grasp, X_OP, frames) if problem.model is not None else []
    g_self, lb_self = self_clearance(problem, grasp, frames, tips)
    g_eq, g_cone = internal_force(problem, grasp, points, normals, f)
    g = ca.vertcat(*g_tips, *g_eq, *g_clear, *g_cone, *g_self)
    n_eq = dim * len(hand.fingers) + sum(int(e.numel()) for e in g_eq)
    lbg = np.r_[
        np.zeros(n_eq),
        np.full(len(g_clear), opts.clearance + SAFETY),
        np.zeros(len(g_cone)),
        lb_self,
    ]
    ubg = np.r_[np.zeros(n_eq), np.full(len(g_clear) + len(g_cone) + len(g_self), np.inf)]
    return frames, g, lbg, ubg


class _BackOnTheMesh:
    """An NLP point put back on the mesh: contacts projected to their closest surface points
    with the face normals, the inverse kinematics re-solved from the NLP's posture, the grasp
    re-scored and re-checked (:func:`planner.scoring.make_grasp`, :func:`is_valid`). Called
    with a decision vector, returns the grasp (or None) and why it is or is not kept."""

    def __init__(self, problem: Problem, grasp: Grasp, pose_fn: ca.Function, joints: slice):
        self.problem, self.grasp, self.pose_fn, self.joints = problem, grasp, pose_fn, joints

    def __call__(self, z: np.ndarray) -> tuple[Grasp | None, str]:
        problem, grasp, hand = self.problem, self.grasp, self.problem.hand
        X_new, p_new, n_new = (np.asarray(a) for a in self.pose_fn(z))
        q_new, faces = z[self.joints], grasp.faces
        if problem.options.contacts is None:
            assert problem.mesh_O is not None  # contacts are searched on a mesh
            p_new, faces, _ = closest_surface_points(problem.mesh_O, p_new)
            n_new = outward_face_normals(problem.mesh_O)[faces]
        else:
            p_new, n_new = grasp.points_O, grasp.normals_O
        if problem.options.motion is not None:
            dim = 2 if hand.planar else 3
            ik = solve_ik(hand, X_new, p_new[:, :dim], n_new[:, :dim], q0=q_new, restarts=0)
        else:
            ik = solve_ik_palm_free(hand, p_new, n_new, X_PO0=X_new, q0=q_new, restarts=0)
        if not bool(ik.success):
            return None, "the posture did not reach the projected contacts"
        refined = make_grasp(problem, p_new, n_new, faces, ik.q, ik.X_PO, "refined")
        valid, why = is_valid(problem, refined)
        if not valid:
            return refined, f"rejected after re-checking: {why}"
        if refined.pm <= grasp.pm:
            return refined, "not better than the grasp it started from"
        return refined, "valid and better"


REPORT_KEYS = (
    "status", "iterations", "derivatives", "pm_before", "pm_nlp", "pm_lifted", "pm_after",
    "step", "accepted", "reason", "rounds", "rank", "holdable", "collision_free",
)  # fmt: skip
"""The keys of every refinement report (:func:`refine_grasp`, and the planner's own for a
refinement the time budget skipped). ``rank``, ``holdable`` and ``collision_free`` are None
until the planner has ranked an accepted grasp (``planner.plan._placement``)."""


def report(
    grasp: Grasp,
    status: str,
    *,
    reason: str,
    iterations: int = 0,
    derivatives: str | None = None,
    pm_nlp: float | None = None,
    pm_lifted: float | None = None,
    pm_after: float | None = None,
    step: float | None = None,
) -> dict[str, Any]:
    """A refinement report with every key of :data:`REPORT_KEYS`; ``accepted`` is true
    exactly when a step was kept."""
    return {
        "status": status,
        "iterations": iterations,
        "derivatives": derivatives,
        "pm_before": grasp.pm,
        "pm_nlp": pm_nlp,
        "pm_lifted": pm_lifted,
        "pm_after": pm_after,
        "step": step,
        "accepted": step is not None,
        "reason": reason,
        "rounds": 0,
        "rank": None,
        "holdable": None,
        "collision_free": None,
    }


def _log_twist(X: np.ndarray) -> np.ndarray:
    """The palm-frame twist (6,) whose exponential is X (4, 4) (rotation angle < pi)."""
    from scipy.linalg import logm

    L = np.real(logm(X))
    return np.r_[L[:3, 3], L[2, 1], L[0, 2], L[1, 0]]
