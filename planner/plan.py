r"""The grasp planner: the grasp that maximises the task's PM (3.1-6) for a mesh, a hand and a
task, with every number needed to trust it.

``plan(mesh, hand, task, options)`` runs the two stages of
docs/architecture.md#the-data-flow-of-a-plan:

- **Stage 1** (:mod:`planner.search`): contact sets sampled on the surface (antipodal-biased
  and weighted by the curvature-adjusted friction of Appendix A), rejected unless in force
  closure with :math:`\mu_e`, inverse kinematics with the palm free, collisions dropped,
  every survivor scored in batch.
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

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.linalg

from planner.errors import InputError
from planner.geometry.mesh import ObjectMesh, load_mesh
from planner.hands.description import load_hand
from planner.hands.ik import joint_limits, solve_ik, solve_ik_palm_free
from planner.hands.kinematics import coupling_table, forward_kinematics
from planner.hands.model import Hand
from planner.hands.subset import parse_fingers, subset_hand, subsets
from planner.limits import (
    MAX_CLEARANCE,
    MAX_CONE_EDGES,
    MAX_FRICTION,
    MAX_LENGTH,
    MAX_MASS,
    MAX_TORSION,
    check_array,
    check_grasp_size,
    check_number,
)
from planner.optimize import refine_grasp
from planner.optimize import report as refinement_report
from planner.options import FixedContacts, ObjectMotion, PlanOptions
from planner.problem import Grasp, Problem, check_motion
from planner.scoring import friction_at as _friction_at  # the former private name
from planner.scoring import is_valid, make_grasp, score_grasps
from planner.scoring import self_penetration as _self_penetration  # the former private name
from planner.search import (
    MEASURES,
    ObjectModel,
    StageCounts,
    TaskEllipsoids,
    approach_poses,
    closure_epsilon,
    contact_model_name,
    effective_mu,
    hand_geometry,
    off_pad,
    posture_clearances,
    prepare_object,
    reachable_distances,
    sample_contact_sets,
)
from planner.serialize import jsonable
from planner.tasks import Task, get_task
from planner.tolerances import IK_TOL, SELF_TOLERANCE, TIP_TOLERANCE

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

IK_ITERATIONS = 30
"""Levenberg-Marquardt iterations per stage-1 inverse kinematics problem (per phase: the
pads, then the positions). A set not reached within them is tried from the next start
posture; at 60, the first ten YCB objects with the three-finger hand and four with the
Allegro gave the same grasps (PM to 1e-5) and stage 1 spent 25-40% more in the IK."""
BATCH = 128
"""Contact sets per stage-1 batch (the time budget is checked between batches)."""
START_POSTURES = tuple(
    (curl, np.radians(angle))
    for curl, angle in [
        (0.5, 0),
        (0.3, 0),
        (0.5, 60),
        (0.5, -60),
        (0.3, 60),
        (0.3, -60),
        (0.5, 120),
        (0.5, -120),
        (0.5, 180),
        (0.15, 0),
    ]
)
"""Initial postures of the stage-1 inverse kinematics, tried in turn for the contact sets no
earlier one solved without collision: (curl, angle), the joints at ``lower + curl (upper -
lower)`` and the palm turned by ``angle`` about the opposition axis
(:func:`planner.search.approach_poses`). Half-curled fingers suit the three-finger hand,
straighter ones the four-finger hand (measured on YCB objects)."""
ENOUGH_SURVIVORS = 64
"""With this many scored grasps, only the first four start postures are tried."""
CHECK_FACTOR = 4
"""Ranked stage-1 grasps re-checked (fine collision samples, LP closure) per grasp wanted."""
VERIFY_POOL = 12
"""With ``verify``: the best ranked grasps tried in MuJoCo, at most, before the plan says
that none holds."""
STAGE1_ROUNDS = 4
"""With a mesh, stage 1 samples up to this many rounds of ``candidates`` contact sets while
none has survived (with ``verify``: fewer than :data:`VERIFY_POOL`, the grasps physics may
need to try): small or intricate objects (clamps, a chain, Lego bricks) often need more
than one round. Whether another round runs depends on what was found, never on the clock
(the time budget still ends the search, flagged as ``budget_exhausted``)."""
STAGE1_SHARE = 0.6
"""Share of the time budget stage 1 may use when refinements are asked for."""


# --------------------------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------------------------


def _check_options(options: PlanOptions) -> None:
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


# --------------------------------------------------------------------------------------------
# the result
# --------------------------------------------------------------------------------------------


@dataclass
class PlanResult:
    """What :func:`plan` found, and how.

    Attributes
    ----------
    found : bool
    reason : str or None
        Why no grasp was found.
    grasp : Grasp or None
        The best grasp.
    top : list of Grasp
        Up to ``top_k`` grasps, best first (``top[0] is grasp``): with a mesh, the grasps
        the hand can squeeze as planned (``taking["holdable"]``) before the others, then
        by a collision-free approach and closing (``taking["collision_free"]``), each part
        by PM; with ``verify``, the grasp that held first.
    hand, task, mesh : str
        What was planned for (``mesh`` the mesh source, or None).
    measure : str
    gamma : float
    contact_model : str
    mu0, mu_torsion0 : float
    curvature : bool
    cone_edges : int
        Edges of each linearised friction cone.
    torque_scale : float
    X_MO : ndarray (4, 4) or None
        The body frame O in the mesh frame M.
    mass : float or None
    counts : StageCounts
    refinements : list of dict
        Per refined grasp: the solver's status, iterations, PM before and after, whether it
        was accepted and why; an accepted one also its ``rank`` in ``top`` (None: ranked
        below ``top_k``, behind grasps the hand can take) and, with a mesh, ``holdable`` and
        ``collision_free`` (its taking).
    timings : dict of float
        Seconds per step (prepare, sample, closure, ik, collision, score, refine, total).
    seed : int
    budget_exhausted : bool
        Whether the time budget cut any work; the answer is then not reproducible (the same
        request on a machine as fast and as idle gives it).
    budget_cut : list of str
        What the budget cut: stage-1 contact sets not sampled, refinements skipped.
    best_sampled_pm : float
    mesh_warnings : list of str
        What loading the mesh found doubtful (units, holes, pieces: ``MeshReport``
        warnings), so that a millimetre file planned as metres says so.
    fingers_tried : list of dict
        With ``fingers`` other than "all" (:func:`plan_fingers`): per hand tried, in order,
        its ``fingers``, whether it ``found`` a grasp and why not (``reason``).
    couplings : dict
        The hand's coupled joints (no variable in q; :func:`planner.hands.kinematics.
        coupling_table`): ``{joint: {"joint": leader, "multiplier": m, "offset": o}}``, so
        that a plan document gives every joint's value (:func:`planner.export.joint_state`).
    """

    found: bool
    reason: str | None
    grasp: Grasp | None
    top: list[Grasp]
    hand: str
    task: str | None
    mesh: str | None
    measure: str
    gamma: float
    contact_model: str
    mu0: float
    mu_torsion0: float
    curvature: bool
    cone_edges: int
    torque_scale: float
    X_MO: np.ndarray | None
    mass: float | None
    counts: StageCounts
    refinements: list[dict]
    timings: dict[str, float]
    seed: int
    budget_exhausted: bool
    best_sampled_pm: float
    budget_cut: list[str] = field(default_factory=list)
    mesh_warnings: list[str] = field(default_factory=list)
    joint_names: list[str] = field(default_factory=list)
    couplings: dict[str, dict] = field(default_factory=dict)
    fingertip_only: bool = False
    verification: dict[str, Any] | None = None
    fingers_tried: list[dict[str, Any]] = field(default_factory=list)
    hand_model: Hand | None = field(default=None, repr=False)
    object_model: ObjectModel | None = field(default=None, repr=False)

    def _drawn(self) -> tuple[Grasp, ObjectModel, Hand, np.ndarray]:
        """The best grasp, the object, the hand and X_MO of a plan with something to draw."""
        if (
            self.grasp is None
            or self.object_model is None
            or self.hand_model is None
            or self.X_MO is None  # None exactly without a mesh
        ):
            raise InputError("nothing to draw: no grasp was found, or the plan had no mesh")
        return self.grasp, self.object_model, self.hand_model, self.X_MO

    def _drawing_args(self, frame: str = "O", rank: int = 0) -> tuple:
        """What :mod:`planner.render` draws of grasp ``top[rank]`` (0: the best), in frame
        ``frame`` ("O", or "M": the mesh file's frame, the object upright as the user's file
        has it)."""
        grasp, object_model, hand_model, X_MO = self._drawn()
        if frame not in ("O", "M"):
            raise InputError(f"frame: expected 'O' (body frame) or 'M' (mesh file), got {frame!r}")
        g = self.top[rank] if self.top else grasp
        if frame == "M":
            X_PM = g.X_PO @ np.linalg.inv(X_MO)
            mesh = object_model.obj.mesh
            return (mesh, hand_model, g.q, X_PM, g.points_M, g.normals_M, g.mu_e)
        mesh = object_model.mesh_O
        return (mesh, hand_model, g.q, g.X_PO, g.points_O, g.normals_O, g.mu_e)

    def render_png(self, path: str, title: str | None = None, frame: str = "M") -> None:
        """Draw the best grasp (mesh, fingers, contacts, friction cones) to a PNG, in the
        mesh file's frame M (the object as the file stands it) or the body frame O."""
        from planner.render import render_png

        if title is None:
            title = plan_title(self.hand, self.mesh, self.task, self._drawn()[0].pm)
        render_png(path, *self._drawing_args(frame), title=f"{title} (frame {frame})")

    def render_grid_png(self, path: str, count: int | None = None, frame: str = "M") -> None:
        """Draw the ``count`` best grasps of ``top`` side by side in one PNG, one panel per
        grasp titled by :func:`grasp_caption` (default: all of ``top``, at most
        :data:`GRID_DEFAULT`), under the plan's title (:func:`plan_title`).

        Raises
        ------
        InputError
            Nothing to draw, or ``count`` not in [1, len(top)].
        """
        from planner.render import render_grid_png

        count = grid_count(count, len(self.top))
        self._drawing_args(frame)  # nothing to draw: its error
        grasps = [self._drawing_args(frame, k) for k in range(count)]
        captions = [grasp_caption(k, g.pm, g.taking) for k, g in enumerate(self.top[:count])]
        title = plan_title(self.hand, self.mesh, self.task, None)
        render_grid_png(path, grasps, titles=captions, title=f"{title} (frame {frame})")

    def write_scene(self, path: str, frame: str = "O") -> None:
        """Write the best grasp as a GLB scene (any glTF viewer opens it), in the body frame
        O or the mesh file's frame M, with its pre-grasp posture, approach and squeeze forces
        (:func:`planner.render.grasp_scene`)."""
        from planner.render import grasp_scene, taking_overlays, write_scene

        g, _, _, X_MO = self._drawn()
        args = self._drawing_args(frame)
        R = X_MO[:3, :3] if frame == "M" else None  # the overlays' vectors are in O
        overlays = taking_overlays(g.taking, g.G, len(g.fingers), R)
        write_scene(path, grasp_scene(*args, **overlays))

    def fingers_dict(self) -> dict[str, Any]:
        """Which fingers touch (``fingers``, in the order of every grasp's contacts), the idle
        fingers' joint values (``idle_joints``: actuated joints held still; ``idle_coupled``:
        coupled joints made constant) and, with ``fingers`` "auto" or a list, the hands tried
        (``fingers_tried``)."""
        hand = self.hand_model
        active = [] if hand is None else [f.name for f in hand.fingers]
        base = None if hand is None else hand.base
        idle = [] if base is None else [f.name for f in base.fingers if f.name not in active]
        return {
            "fingers": active,
            "idle_fingers": idle,
            "idle_joints": {} if hand is None else dict(hand.idle_joints),
            "idle_coupled": {} if hand is None else dict(hand.idle_coupled),
            "fingers_tried": self.fingers_tried,
        }

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (the schema of ``grasp-planner plan --out``)."""
        return jsonable(
            {
                "found": self.found,
                "reason": self.reason,
                "grasp": None
                if self.grasp is None
                else self.grasp.to_dict(self.joint_names, self.X_MO),
                "top": [g.to_dict(self.joint_names, self.X_MO) for g in self.top],
                "hand": self.hand,
                "task": self.task,
                "mesh": self.mesh,
                "measure": self.measure,
                "gamma": self.gamma,
                "contact_model": self.contact_model,
                "mu0": self.mu0,
                "mu_torsion0": self.mu_torsion0,
                "curvature": self.curvature,
                "cone_edges": self.cone_edges,
                "torque_scale": self.torque_scale,
                "X_MO": self.X_MO,
                "mass": self.mass,
                "counts": self.counts.to_dict(),
                "refinements": self.refinements,
                "timings": self.timings,
                "seed": self.seed,
                "budget_exhausted": self.budget_exhausted,
                "budget_cut": self.budget_cut,
                "best_sampled_pm": self.best_sampled_pm,
                "mesh_warnings": self.mesh_warnings,
                "couplings": self.couplings,
                "fingertip_only": self.fingertip_only,
                "verification": self.verification,
                **self.fingers_dict(),
                "frames": {
                    "O": "object body frame: centre of mass, principal axes",
                    "M": "the mesh file's frame",
                    "P": "the palm frame",
                },
            }
        )


def plan_title(hand: str, mesh: str | None, task: str | None, pm: float | None) -> str:
    """A picture's title: the hand, the mesh (a path by its file name, a long id cut short),
    the task and the PM (None: no PM, a grid's panels carry theirs)."""
    name = "no mesh" if mesh is None else mesh.replace("\\", "/").rsplit("/", 1)[-1]
    if len(name) > 32:
        name = name[:12] + "..."
    text = f"{hand} on {name}, task {task or 'none'}"
    return text if pm is None else f"{text}: PM = {pm:.4g}"


GRID_DEFAULT = 6
"""Panels of a grid of the top grasps when the count is not given, at most."""


def grid_count(count: int | None, available: int) -> int:
    """The panels of a grid of the top grasps: ``count`` checked against the ``available``
    grasps, or all of them up to :data:`GRID_DEFAULT` when None.

    Raises
    ------
    InputError
        ``count`` not an integer in [1, ``available``] (or no grasp at all).
    """
    if available < 1:
        raise InputError("grid: nothing to draw, the plan found no grasp")
    if count is None:
        return min(available, GRID_DEFAULT)
    if isinstance(count, bool) or not isinstance(count, int | np.integer):
        raise InputError(f"grid: expected an integer from 1 to {available}, got {count!r}")
    if not 1 <= count <= available:
        raise InputError(
            f"grid: the plan has {available} grasp{'s' if available != 1 else ''} in top, so "
            f"a grid of 1 to {available}; got {count}"
        )
    return int(count)


def grasp_caption(rank: int, pm: float, taking: dict | None) -> str:
    """A grid panel's title: the grasp's rank, its PM, whether the hand can hold it as
    planned (``taking["holdable"]``) and, when it was verified in MuJoCo, whether it held."""
    parts = [f"rank {rank}: PM = {pm:.4g}"]
    if taking and "holdable" in taking:
        parts.append("holdable" if taking["holdable"] else "not holdable")
    verdict = (taking or {}).get("verification")
    if verdict is not None:
        parts.append("verified: held" if verdict.get("success") else "verified: did not hold")
    return ", ".join(parts)


# --------------------------------------------------------------------------------------------
# the problem, as stage 1 and stage 2 see it
# --------------------------------------------------------------------------------------------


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
    _check_options(options)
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


def _problem(
    mesh: ObjectMesh | str | None, hand: Hand | str, task: Task | str | None, options: PlanOptions
) -> Problem:
    _check_options(options)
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


# --------------------------------------------------------------------------------------------
# stage 1
# --------------------------------------------------------------------------------------------


@dataclass
class Candidates:
    """Stage-1 survivors: contacts (B, k, 3), faces (B, k) or None, postures, friction, PM."""

    points: np.ndarray
    normals: np.ndarray
    faces: np.ndarray | None
    q: np.ndarray
    X_PO: np.ndarray
    pm: np.ndarray
    kept: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Rows of the input that survived (set by the collision filter)."""

    @classmethod
    def empty(cls, k: int, m: int, dim: int) -> Candidates:
        return cls(
            np.zeros((0, k, dim)),
            np.zeros((0, k, dim)),
            np.zeros((0, k), dtype=int),
            np.zeros((0, m)),
            np.zeros((0, 4, 4)),
            np.zeros(0),
        )

    def extend(self, other: Candidates) -> Candidates:
        faces = None
        if self.faces is not None and other.faces is not None:
            faces = np.concatenate([self.faces, other.faces])
        return Candidates(
            np.concatenate([self.points, other.points]),
            np.concatenate([self.normals, other.normals]),
            faces,
            np.concatenate([self.q, other.q]),
            np.concatenate([self.X_PO, other.X_PO]),
            np.concatenate([self.pm, other.pm]),
        )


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


def _timed(timings: dict, key: str, start: float) -> float:
    now = time.perf_counter()
    timings[key] = timings.get(key, 0.0) + now - start
    return now


OUTCOMES = ("ik_failed", "off_pad", "collision", "self_collision", "zero_measure", "scored")
"""What became of an IK attempt, in the order of the checks (an index into this tuple)."""


def _count_outcomes(counts: StageCounts, outcome: np.ndarray) -> None:
    """Add each row's outcome (indices into :data:`OUTCOMES`) to its count, once."""
    for code, name in enumerate(OUTCOMES):
        setattr(counts, name, getattr(counts, name) + int((outcome == code).sum()))


def _surviving(
    problem: Problem,
    points: np.ndarray,
    normals: np.ndarray,
    faces: np.ndarray | None,
    q: np.ndarray,
    X_PO: np.ndarray,
    mu: np.ndarray,
    mu_t: np.ndarray,
    eps: np.ndarray,
    timings: dict[str, float],
) -> tuple[Candidates, np.ndarray]:
    """Collision filter and scores of IK-feasible postures: the Candidates kept, and each
    posture's outcome (B,) (an index into :data:`OUTCOMES`, never 0: IK succeeded)."""
    t = time.perf_counter()
    wrong_side = off_pad(problem.hand, q, X_PO, points, normals) if len(q) else np.zeros(0, bool)
    outcome = np.full(len(q), OUTCOMES.index("scored"))
    outcome[wrong_side] = OUTCOMES.index("off_pad")
    if problem.model is not None and len(q):
        clearance = problem.options.clearance
        link, tip = posture_clearances(
            problem.hand,
            q,
            X_PO,
            problem.mesh_O,
            contacts_O=points,
            cutoff=clearance + 1e-3,
            decided_below=clearance,
        )
        free = (link >= clearance) & (tip >= -TIP_TOLERANCE)
    else:
        free = np.ones(len(q), dtype=bool)
    outcome[~free & ~wrong_side] = OUTCOMES.index("collision")
    free &= ~wrong_side
    if problem.hand.has_link_geometry and not problem.planar:
        for b in np.flatnonzero(free):
            if _self_penetration(problem.hand, q[b]) > SELF_TOLERANCE:
                free[b] = False
                outcome[b] = OUTCOMES.index("self_collision")
    t = _timed(timings, "collision", t)
    keep = np.flatnonzero(free)
    pm = np.zeros(0)
    if keep.size:
        s = score_grasps(
            problem,
            points[keep],
            normals[keep],
            None,
            q[keep],
            X_PO[keep],
            mu[keep],
            mu_t[keep],
            eps[keep],
        )
        pm = s["pm"]
        nothing = ~(pm > 0)  # a measure of 0 (or NaN) is no grasp (see is_valid)
        outcome[keep[nothing]] = OUTCOMES.index("zero_measure")
        keep, pm = keep[~nothing], pm[~nothing]
    _timed(timings, "score", t)
    kept = Candidates(
        points[keep],
        normals[keep],
        None if faces is None else faces[keep],
        q[keep],
        X_PO[keep],
        pm,
        keep,
    )
    return kept, outcome


def _stage1_mesh(
    problem: Problem,
    deadline: float,
    counts: StageCounts,
    timings: dict[str, float],
    rng: np.random.Generator,
    report: _Reporter,
) -> tuple[Candidates, str | None]:
    """Stage 1 with sampled contacts and the palm free; ``report`` is told the contact sets
    sampled of those planned after each batch."""
    hand, model, opts = problem.hand, problem.model, problem.options
    assert model is not None  # stage 1 on a mesh
    geometry = hand_geometry(hand)
    k = len(hand.fingers)
    _, g_pool = effective_mu(model, hand, np.arange(len(model))[:, None].repeat(k, 1), 1.0, True)
    weights = g_pool.mean(axis=1) if opts.curvature else np.ones(len(model))
    weights = np.maximum(weights, 1e-6)
    found = Candidates.empty(k, hand.dof, 3)
    lo, hi = joint_limits(hand)
    start_postures = {}
    for curl, _ in START_POSTURES:
        q0 = lo + curl * (hi - lo)
        start_postures[curl] = (q0, forward_kinematics(hand, q0)[:, :3, 3])
    same_tips = len({f.fingertip for f in hand.fingers}) == 1
    cut = None
    remaining, rounds = opts.candidates, 1
    enough = VERIFY_POOL if opts.verify else 1  # survivors that end the rounds
    batch_index = 0
    while True:
        if remaining == 0:
            if rounds == STAGE1_ROUNDS or len(found.pm) >= enough:
                break
            remaining, rounds = opts.candidates, rounds + 1  # nothing yet: sample again
        report("candidates", counts.sampled, counts.sampled + remaining)
        if time.perf_counter() > deadline:
            cut = (
                f"stage 1 stopped after {counts.sampled} contact sets, in round {rounds} "
                f"of at most {STAGE1_ROUNDS} ({remaining} of its {opts.candidates} not sampled)"
            )
            break
        t = time.perf_counter()
        size = min(BATCH, remaining)
        remaining -= size
        sets = sample_contact_sets(model, geometry, size, weights, rng)
        counts.sampled += len(sets)
        unique = np.ones(sets.shape[:2], dtype=bool)
        unique[:, 1] = np.any(sets[:, 0] != sets[:, 1], axis=-1)
        idx = sets[unique]
        counts.tried += len(idx)
        points, normals = model.points[idx], model.normals[idx]
        reach = reachable_distances(geometry, points, normals)
        counts.unreachable += int((~reach).sum())
        idx, points, normals = idx[reach], points[reach], normals[reach]
        t = _timed(timings, "sample", t)
        mu, g = effective_mu(model, hand, idx, problem.mu0, opts.curvature)
        mu_t = g * problem.mu_torsion0
        # with identical fingertips a set's closure does not depend on the finger order
        key = np.sort(idx, axis=1) if same_tips else idx
        _, first, back = np.unique(key, axis=0, return_index=True, return_inverse=True)
        eps = closure_epsilon(
            points[first],
            normals[first],
            problem.contact_model,
            mu[first],
            mu_t[first],
            opts.cone_edges,
            problem.torque_scale,
        )[back.ravel()]
        closed = eps > 0
        counts.not_closure += int((~closed).sum())
        keep = (idx, points, normals, mu, mu_t, eps)
        idx, points, normals, mu, mu_t, eps = (a[closed] for a in keep)
        t = _timed(timings, "closure", t)
        if len(idx) == 0:
            continue
        centres = points + geometry.radii[:, None] * normals
        open_sets = np.arange(len(idx))
        # each assignment counted once, by the furthest check any start posture reached
        furthest = np.zeros(len(idx), dtype=int)  # 0: no start posture's IK succeeded
        for a, (curl, angle) in enumerate(START_POSTURES):
            if open_sets.size == 0 or (a >= 4 and len(found.pm) >= ENOUGH_SURVIVORS):
                break
            q0, rest = start_postures[curl]
            X0 = approach_poses(
                replace(geometry, rest_tips=rest), centres[open_sets], np.array([angle])
            )
            t = time.perf_counter()
            ik = solve_ik_palm_free(
                hand,
                points[open_sets],
                normals[open_sets],
                X_PO0=X0[:, 0],
                q0=q0,
                tol=IK_TOL,
                max_iter=IK_ITERATIONS,
                restarts=0,
                seed=opts.seed + batch_index,
            )
            ok = ik.success
            rows = open_sets[ok]
            t = _timed(timings, "ik", t)
            survivors, outcome = _surviving(
                problem,
                points[rows],
                normals[rows],
                idx[rows],
                ik.q[ok],
                ik.X_PO[ok],
                mu[rows],
                mu_t[rows],
                eps[rows],
                timings,
            )
            furthest[rows] = np.maximum(furthest[rows], outcome)
            found = found.extend(survivors)
            done = np.zeros(len(idx), dtype=bool)
            done[rows[survivors.kept]] = True
            open_sets = open_sets[~done[open_sets]]
        _count_outcomes(counts, furthest)
        batch_index += 1
    if found.faces is not None and len(found.faces):
        found.faces = model.faces[found.faces]
    return found, cut


def _motion_poses(motion: ObjectMotion, s: np.ndarray) -> np.ndarray:
    """X_PO(s) (B, 4, 4) of :class:`ObjectMotion` at parameters s (B, j)."""
    xi = np.asarray(motion.directions, dtype=float)
    X0 = np.eye(4) if motion.X_PO0 is None else np.asarray(motion.X_PO0, dtype=float)
    twist = s @ xi  # (B, 6)
    hat = np.zeros((len(s), 4, 4))
    w = twist[:, 3:]
    hat[:, 0, 1], hat[:, 0, 2], hat[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    hat[:, 1, 0], hat[:, 2, 0], hat[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    hat[:, :3, 3] = twist[:, :3]
    return scipy.linalg.expm(hat) @ X0


def _fixed_contacts(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    c = problem.options.contacts
    assert c is not None  # planned with fixed contacts
    k = len(problem.hand.fingers)
    dim = 2 if problem.planar else 3
    points = np.asarray(c.points, dtype=float)
    normals = np.asarray(c.normals, dtype=float)
    for name, a in (("points", points), ("normals", normals)):
        if a.shape != (k, dim):
            raise InputError(
                f"contacts.{name}: expected shape ({k}, {dim}) (one per finger of "
                f"{problem.hand.name!r}), got {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise InputError(f"contacts.{name}: must be finite")
    check_array(points, "contacts.points", MAX_LENGTH, "m")
    check_grasp_size(points, np.zeros(dim), "contacts.points")
    norms = np.linalg.norm(normals, axis=1)
    if np.any(norms < 1e-12):
        raise InputError("contacts.normals: must be non-zero")
    normals = normals / norms[:, None]
    if dim == 2:
        points = np.hstack([points, np.zeros((k, 1))])
        normals = np.hstack([normals, np.zeros((k, 1))])
    return points, normals


def _stage1_fixed(
    problem: Problem, counts: StageCounts, timings: dict[str, float], rng: np.random.Generator
) -> tuple[Candidates, None]:
    """Stage 1 with fixed contacts: object poses sampled along the motion, or palm free."""
    hand, opts = problem.hand, problem.options
    k = len(hand.fingers)
    points, normals = _fixed_contacts(problem)
    faces = None
    if problem.model is not None:
        from planner.geometry.distance import closest_surface_points

        _, faces, _ = closest_surface_points(problem.mesh_O, points)
    mu, mu_t, _, _ = _friction_at(problem, points, faces)
    counts.sampled = counts.tried = 1
    eps = closure_epsilon(
        points[None],
        normals[None],
        problem.contact_model,
        mu[None],
        mu_t[None],
        opts.cone_edges,
        problem.torque_scale,
        planar=problem.planar,
    )
    if eps[0] <= 0:
        counts.not_closure = 1
        return Candidates.empty(k, hand.dof, 3), None
    t = time.perf_counter()
    if opts.motion is not None:
        _, lo, hi = check_motion(opts.motion)
        n = opts.candidates
        if len(lo) == 1:
            s = np.linspace(lo, hi, n)
        else:
            s = lo + rng.random((n, len(lo))) * (hi - lo)
        X = _motion_poses(opts.motion, s)
        P = np.broadcast_to(points, (n, k, 3))
        N = np.broadcast_to(normals, (n, k, 3))
        dim = 2 if problem.planar else 3
        ik = solve_ik(hand, X, P[..., :dim], N[..., :dim], tol=IK_TOL, seed=opts.seed)
    else:
        n = opts.candidates
        P = np.broadcast_to(points, (1, k, 3))
        N = np.broadcast_to(normals, (1, k, 3))
        ik = solve_ik_palm_free(hand, P, N, tol=IK_TOL, restarts=max(16, n), seed=opts.seed)
    ok = ik.success
    counts.tried = len(ok)
    counts.ik_failed += int((~ok).sum())
    t = _timed(timings, "ik", t)
    B = int(ok.sum())
    out, outcome = _surviving(
        problem,
        np.broadcast_to(points, (len(ok), k, 3))[ok],
        np.broadcast_to(normals, (len(ok), k, 3))[ok],
        None if faces is None else np.broadcast_to(faces, (len(ok), k))[ok],
        ik.q[ok],
        ik.X_PO[ok],
        np.broadcast_to(mu, (len(ok), k))[:B] if B else np.zeros((0, k)),
        np.broadcast_to(mu_t, (len(ok), k))[:B] if B else np.zeros((0, k)),
        np.full(B, eps[0]),
        timings,
    )
    _count_outcomes(counts, outcome)
    return out, None  # one unit of work, never cut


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
    problem = _problem(mesh, hand, task, options)
    t = _timed(timings, "prepare", start)
    if problem.model is not None:
        # the pool's friction is part of preparing the object (cached with it)
        k = len(problem.hand.fingers)
        effective_mu(problem.model, problem.hand, np.zeros((1, k), int), 1.0, options.curvature)
        t = _timed(timings, "prepare", t)
    budget_start = t
    share = STAGE1_SHARE if options.refine > 0 else 1.0
    deadline = budget_start + share * options.time_budget
    counts = StageCounts()
    rng = np.random.default_rng(options.seed)
    report("prepare", 1, 1)
    if options.contacts is not None:
        report("candidates", 0, 1)
        found, cut = _stage1_fixed(problem, counts, timings, rng)
    else:
        found, cut = _stage1_mesh(problem, deadline, counts, timings, rng, report)
    report("candidates", counts.sampled, counts.sampled)
    budget_cut = [] if cut is None else [cut]
    t = time.perf_counter()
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
    t = _timed(timings, "check", t)
    best_sampled = top[0].pm if top else 0.0
    refinements: list[dict] = []
    refined: dict[int, Grasp] = {}
    if top and options.refine > 0:
        end = budget_start + options.time_budget
        refinements = _refinements(problem, top, end, budget_cut, report)
        refined = {id(r): r.pop("grasp") for r in refinements if r["accepted"]}
        top += list(refined.values())
        t = _timed(timings, "refine", t)
    top.sort(key=lambda g: -g.pm)
    verification = None
    if problem.model is not None and not problem.planar:
        # the grasps the hand can take first (planner.taking): holdable, then those whose
        # approach and closing clear the object, each part by PM
        top = _with_takings(problem, top)
        top.sort(key=_taken_first)
        t = _timed(timings, "taking", t)
        if options.verify is not None and top:
            top, verification = _verified(
                problem, top[:VERIFY_POOL], options.verify, options.top_k, report
            )
            t = _timed(timings, "verify", t)
    ranked = list(top)  # every checked grasp, with its taking, before the cut to top_k
    top = top[: options.top_k]
    for r in refinements:  # where each accepted refinement ended up in the ranking
        if r["accepted"]:
            r |= _placement(refined[id(r)], ranked, top)
    timings["total"] = time.perf_counter() - start
    report("done", 1, 1)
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
