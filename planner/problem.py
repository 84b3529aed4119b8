"""The planning problem as stage 1 (:mod:`planner.plan`) and stage 2 (:mod:`planner.optimize`)
both see it: the resolved :class:`Problem`, the checked and scored :class:`Grasp`, and the
check of a constrained object motion.

A leaf of the planning modules: it imports neither :mod:`planner.plan` nor
:mod:`planner.optimize`, which both import it (:mod:`planner.plan` re-exports its names).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from planner.errors import InputError
from planner.hands.model import Hand
from planner.options import ObjectMotion, PlanOptions
from planner.search import ObjectModel, TaskEllipsoids
from planner.serialize import jsonable
from planner.tasks import Task

__all__ = ["Grasp", "Problem", "check_motion"]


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
        Every measure of :func:`planner.search.grasp_measures` plus ``force_closure_margin``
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
