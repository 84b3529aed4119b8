"""What a plan returns (:class:`PlanResult`) and how its pictures are titled: the result of
:func:`planner.plan.plan`, its JSON (``to_dict``) and the captions of its renders."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.hands.model import Hand
from planner.object_model import ObjectModel
from planner.problem import Grasp
from planner.search import StageCounts
from planner.serialize import jsonable

__all__ = ["GRID_DEFAULT", "PlanResult", "grasp_caption", "grid_count", "plan_title"]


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
        from planner.render.picture import render_png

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
        from planner.render.picture import render_grid_png

        count = grid_count(count, len(self.top))
        self._drawing_args(frame)  # nothing to draw: its error
        grasps = [self._drawing_args(frame, k) for k in range(count)]
        captions = [grasp_caption(k, g.pm, g.taking) for k, g in enumerate(self.top[:count])]
        title = plan_title(self.hand, self.mesh, self.task, None)
        render_grid_png(path, grasps, titles=captions, title=f"{title} (frame {frame})")

    def write_scene(self, path: str, frame: str = "O") -> None:
        """Write the best grasp as a GLB scene (any glTF viewer opens it), in the body frame
        O or the mesh file's frame M, with its pre-grasp posture, approach and squeeze forces
        (:func:`planner.render.scene.grasp_scene`)."""
        from planner.render.scene import grasp_scene, taking_overlays, write_scene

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
