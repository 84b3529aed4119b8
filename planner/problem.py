"""The planning problem as stage 1 (:mod:`planner.stage1`) and stage 2 (:mod:`planner.optimize`)
both see it: the resolved :class:`Problem`, the checked and scored :class:`Grasp`, the
check of a constrained object motion, and the problem of a plan's inputs
(:func:`planning_problem`, with the checks :func:`check_options` and :func:`check_inputs`).

A leaf of the planning modules: it imports neither :mod:`planner.plan` nor
:mod:`planner.optimize`, which both import it (:mod:`planner.plan` re-exports its names).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg
import trimesh

from planner.errors import InputError
from planner.geometry.mesh import ObjectMesh, load_mesh
from planner.grasp_scores import TaskEllipsoids
from planner.hands.description import load_hand
from planner.hands.model import Hand
from planner.hands.subset import parse_fingers
from planner.limits import (
    MAX_CLEARANCE,
    MAX_CONE_EDGES,
    MAX_FRICTION,
    MAX_MASS,
    MAX_TORSION,
    check_number,
)
from planner.object_model import ObjectModel, prepare_object
from planner.options import ObjectMotion, PlanOptions
from planner.search import MEASURES, contact_model_name
from planner.serialize import jsonable
from planner.tasks import Task, get_task

__all__ = [
    "Grasp",
    "Problem",
    "check_inputs",
    "check_motion",
    "check_options",
    "planning_problem",
]


@dataclass(frozen=True)
class Problem:
    """One planning problem, resolved: hand, object, task ellipsoids in O, friction, options."""

    hand: Hand
    model: ObjectModel | None
    task: Task | None
    ellipsoids: TaskEllipsoids
    contact_model: str
    mu0: float
    mu_torsion0: float
    gamma: float
    options: PlanOptions
    torque_scale: float
    source: str | None = None
    """The mesh's source as given (the cached object model may carry another name for the
    same geometry)."""

    @property
    def mesh_O(self) -> trimesh.Trimesh | None:
        return None if self.model is None else self.model.mesh_O

    @property
    def measure(self) -> str:
        """The measures PM is made of: ``options.measure`` as :func:`planner.plan.plan`
        resolved it (given, or the hand's default)."""
        assert self.options.measure is not None, "make the problem with planner.plan"
        return self.options.measure

    @property
    def planar(self) -> bool:
        return self.hand.planar


@dataclass(frozen=True)
class Grasp:
    """One grasp, checked and scored.

    Attributes
    ----------
    fingers : list of str
        Finger names, in the order of every per-contact array.
    points_O, normals_O : ndarray, shape (k, 3)
        Contact points and outward unit normals in the body frame O.
    frames_O : ndarray, shape (k, 3, 3)
        Contact frames R_OC (columns x, y, z = inward normal; planar (k, 2, 2)).
    points_M, normals_M : ndarray, shape (k, 3)
        The same in the mesh file's frame M (None without a mesh).
    faces : ndarray of int, shape (k,) or None
        Mesh faces the contacts lie on.
    mu_e, mu_torsion_e, c, c_hat : ndarray, shape (k,)
        Effective friction (a-9) and torsional friction (m) narrowed alike, conforming
        coefficient (a-7), m, and c / (pi a).
    q : ndarray, shape (m,)
        Joint values, in ``Hand.joint_names`` order.
    X_PO : ndarray, shape (4, 4)
        The object's pose in the palm frame.
    G, J_h : ndarray
        Grasp map (d, n) (2.2-4) and hand Jacobian (n, m) (2.2-10), contact coordinates in the
        frames ``frames_O``.
    measures : dict of float
        Every measure of :func:`planner.grasp_scores.grasp_measures` plus ``force_closure_margin``
        (of :func:`planner.grasp.force_closure` with mu_e), ``link_clearance`` and
        ``tip_clearance`` (m), ``ik_residual`` (m).
    pm : float
        The PM that ranks grasps (the chosen measure family).
    stage : str
        "sampled" or "refined".
    taking : dict, optional
        How to take the grasp (:func:`planner.taking.taking`): the grasp forces for the
        object's weight in six directions, the squeeze targets, the pre-grasp posture and the
        approach, with their collision checks.
    """

    fingers: list[str]
    points_O: np.ndarray
    normals_O: np.ndarray
    frames_O: np.ndarray
    points_M: np.ndarray | None
    normals_M: np.ndarray | None
    faces: np.ndarray | None
    mu_e: np.ndarray
    mu_torsion_e: np.ndarray
    c: np.ndarray
    c_hat: np.ndarray
    q: np.ndarray
    X_PO: np.ndarray
    G: np.ndarray
    J_h: np.ndarray
    measures: dict[str, float]
    pm: float
    stage: str
    taking: dict[str, Any] | None = None

    def to_dict(self, joint_names: list[str], X_MO: np.ndarray | None) -> dict[str, Any]:
        """Plain JSON types; every pose and point names its frame."""
        contacts = []
        for i, finger in enumerate(self.fingers):
            entry = {
                "finger": finger,
                "point_O": self.points_O[i],
                "normal_O": self.normals_O[i],
                "frame_O": self.frames_O[i],
                "mu_e": self.mu_e[i],
                "mu_torsion_e": self.mu_torsion_e[i],
                "c": self.c[i],
                "c_hat": self.c_hat[i],
            }
            if self.points_M is not None and self.normals_M is not None:  # both or neither
                entry |= {"point_M": self.points_M[i], "normal_M": self.normals_M[i]}
            if self.faces is not None:
                entry["face"] = int(self.faces[i])
            contacts.append(entry)
        out = {
            "stage": self.stage,
            "pm": self.pm,
            "contacts": contacts,
            "joints": dict(zip(joint_names, self.q.tolist(), strict=True)),
            "q": self.q,
            "X_PO": self.X_PO,
            "G": self.G,
            "J_h": self.J_h,
            "measures": self.measures,
        }
        if X_MO is not None:
            out["X_PM"] = self.X_PO @ np.linalg.inv(X_MO)
        if self.taking is not None:
            out["taking"] = self.taking
        return jsonable(out)


def check_motion(motion: ObjectMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The twists xi (j, 6) and the bounds lower, upper (j,) of a constrained object motion,
    checked (shapes, finite, lower <= upper).

    Raises
    ------
    InputError
        A shape, a non-finite bound or lower > upper.
    """
    xi = np.atleast_2d(np.asarray(motion.directions, dtype=float))
    lo = np.atleast_1d(np.asarray(motion.lower, dtype=float))
    hi = np.atleast_1d(np.asarray(motion.upper, dtype=float))
    if xi.ndim != 2 or xi.shape[1] != 6 or len(xi) == 0:
        raise InputError(f"motion.directions: expected shape (j, 6) twists, got {xi.shape}")
    if lo.shape != (len(xi),) or hi.shape != (len(xi),):
        raise InputError(f"motion.lower/upper: expected shape ({len(xi)},) each")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo <= hi)):
        raise InputError("motion.lower/upper: must be finite with lower <= upper")
    return xi, lo, hi


# --------------------------------------------------------------------------------------------
# the inputs of a plan, resolved
# --------------------------------------------------------------------------------------------


def check_options(options: PlanOptions) -> None:
    """The options of a plan, each against its allowed values (:class:`InputError` naming
    what is wrong and what is allowed)."""
    if options.measure is not None and options.measure not in MEASURES:
        raise InputError(f"measure: unknown {options.measure!r}; allowed: {', '.join(MEASURES)}")
    for name, low in (("candidates", 1), ("refine", 0), ("top_k", 1), ("cone_edges", 3)):
        value = getattr(options, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InputError(f"{name}: expected an integer >= {low}, got {value!r}")
    if options.cone_edges > MAX_CONE_EDGES:
        raise InputError(
            f"cone_edges: expected an integer in [3, {MAX_CONE_EDGES}], got {options.cone_edges}"
        )
    budget = options.time_budget
    if not isinstance(budget, int | float) or not math.isfinite(budget) or budget <= 0:
        raise InputError(
            f"time_budget: expected a number of seconds > 0, got {budget!r} (a plan needs "
            "some time; use a small budget such as 0.5 for a quick answer)"
        )
    if options.gamma is not None and not 0.0 <= options.gamma <= 1.0:
        raise InputError(f"gamma: must lie in [0, 1], got {options.gamma!r}")
    for name, high, unit in (
        ("mu", MAX_FRICTION, ""),
        ("mu_torsion", MAX_TORSION, "m"),
        ("clearance", MAX_CLEARANCE, "m"),
    ):
        if getattr(options, name) is not None:
            check_number(getattr(options, name), name, high, unit=unit)
    if options.mass is not None:
        check_number(options.mass, "mass", MAX_MASS, strict_low=True, unit="kg")
    if options.verify is not None:
        from planner.physics.protocols import preference

        preference(options.verify)
    if options.motion is not None and options.contacts is None:
        raise InputError(
            "motion: a constrained object motion needs fixed contacts (PlanOptions.contacts), "
            "as in Example 3-8"
        )


def _task_ellipsoids(
    task: Task | None, d: int, R_OT: np.ndarray, mass: float | None
) -> TaskEllipsoids:
    if task is None:
        return TaskEllipsoids(np.eye(d), np.zeros(d), np.eye(d))
    if task.dimension != d:
        raise InputError(
            f"task: {task.id!r} is {'planar' if task.dimension == 3 else 'spatial'} "
            f"(d = {task.dimension}), the hand is {'planar' if d == 3 else 'spatial'} (d = {d})"
        )
    if d == 3:
        T = np.eye(3)
    else:
        T = scipy.linalg.block_diag(R_OT, R_OT)
    centre = task.wrench_centre(mass if task.gravity is not None else None)
    return TaskEllipsoids(T @ task.wrench_shape(), T @ centre, T @ task.twist_shape())


def check_inputs(hand: Hand, task: Task | None, options: PlanOptions, *, mesh: bool) -> None:
    """The checks of :func:`plan` that need no prepared object: the options, and whether the
    hand, the task and the presence of a mesh go together.

    A service calls it to refuse a request at once, before it queues the plan; :func:`plan`
    makes the same checks itself.

    Parameters
    ----------
    hand : Hand
    task : Task or None
    options : PlanOptions
    mesh : bool
        Whether an object mesh is given.

    Raises
    ------
    InputError
        Bad options; a mesh missing without fixed contacts; a hand without link geometry
        (unless ``fingertip_only``); a planar hand without fixed contacts; a task of the
        wrong dimension.
    """
    check_options(options)
    if options.fingers != "all":
        parse_fingers(hand, options.fingers, contact_model_name(hand, options.contact_model))
    if not mesh and options.contacts is None:
        raise InputError("mesh: needed unless the contacts are fixed (PlanOptions.contacts)")
    if mesh and not hand.has_link_geometry and not options.fingertip_only:
        raise InputError(
            f"hand: {hand.name!r} has no collision geometry on its palm or links "
            f"({', '.join(j.name for f in hand.fingers for j in f.joints)}), so nothing keeps "
            "them out of the object; import a hand file whose links have collision shapes, "
            "or plan a fingertip-only study explicitly (PlanOptions(fingertip_only=True))"
        )
    if hand.planar and options.contacts is None:
        raise InputError(
            f"hand: {hand.name!r} is planar; planar hands plan with fixed contacts "
            "(PlanOptions.contacts), as in Example 3-8"
        )
    d = 3 if hand.planar else 6
    if task is not None and task.dimension != d:
        _task_ellipsoids(task, d, np.eye(3), None)  # raises: the dimensions differ


def planning_problem(
    mesh: ObjectMesh | str | None, hand: Hand | str, task: Task | str | None, options: PlanOptions
) -> Problem:
    """The :class:`Problem` of :func:`planner.plan.plan`'s inputs: the hand, task and mesh
    loaded (by reference or as given), the inputs checked (:func:`check_inputs`), the
    object prepared (:func:`planner.object_model.prepare_object`: body frame, candidate pool,
    conforming coefficients), the task ellipsoids in O, friction and the PM's gamma."""
    check_options(options)
    hand = load_hand(hand) if not isinstance(hand, Hand) else hand
    options = replace(options, measure=options.measure or hand.default_measure or "task")
    task = get_task(task) if isinstance(task, str) else task
    if task is not None and not isinstance(task, Task):
        raise TypeError(f"task: expected a Task, a task id or None, got {type(task).__name__}")
    model = None
    obj = None if mesh is None else mesh if isinstance(mesh, ObjectMesh) else load_mesh(mesh)
    check_inputs(hand, task, options, mesh=obj is not None)
    if obj is not None:
        model = prepare_object(
            obj, pool_size=options.pool_size, seed=options.seed, mass=options.mass
        )
    name = contact_model_name(hand, options.contact_model)
    mu0 = hand.mu if options.mu is None else float(options.mu)
    mu_t0 = hand.mu_torsion if options.mu_torsion is None else float(options.mu_torsion)
    d = 3 if hand.planar else 6
    mass: float | None
    if model is not None:
        R_OM = model.body.R_MO.T
        R_OT = R_OM if (task is None or task.frame == "mesh_at_com") else np.eye(3)
        mass = model.body.mass
        torque_scale = model.torque_scale
    else:
        R_OT, mass = np.eye(3), options.mass
        assert options.contacts is not None  # no mesh: the contacts are fixed (check_inputs)
        pts = np.asarray(options.contacts.points, dtype=float)
        torque_scale = float(np.linalg.norm(pts, axis=-1).max()) or 1.0
    if task is not None and task.gravity is not None and mass is None:
        raise InputError(f"mass: task {task.id!r} has a gravity term; give the object's mass (kg)")
    gamma = options.gamma if options.gamma is not None else (task.gamma if task else 0.5)
    return Problem(
        hand=hand,
        model=model,
        task=task,
        ellipsoids=_task_ellipsoids(task, d, R_OT, mass),
        contact_model=name,
        mu0=mu0,
        mu_torsion0=mu_t0,
        gamma=float(gamma),
        options=options,
        torque_scale=torque_scale,
        source=None if obj is None else obj.report.source,  # a model exactly with a mesh
    )
