r"""Verification of a grasp in MuJoCo under a named protocol (``physics-protocol.md``).

:func:`verify_grasp` builds the scene (:func:`planner.physics.scene.build_scene`: the hand's
generated model with its palm fixed at the world origin, the object as a free body of convex
pieces at ``X_PO``), then:

1. **Initial penetration.** The exact signed distances at the grasp posture
   (:func:`planner.physics.penetrations.penetrations`): a hand body deeper in the object, or
   two hand geoms deeper in each other, than the protocol's ``max_penetration`` fail the grasp
   without simulating. The pre-grasp posture, where the simulation starts, is held to the same limit
   (a hand starting deep in the object or in itself is thrown apart by the contact solver).
   Pre-grasp and grasp joint values must lie within the joint limits (InputError otherwise).
2. **Closing.** From rest at the pre-grasp posture (servo targets = pre-grasp, no applied
   force), the servo targets move linearly to the grasp posture over ``approach_duration``,
   then, as a separate linear stage, to the squeeze posture over ``squeeze_duration``.
3. **Disturbances.** For each of the six directions -x, +x, -y, +y, -z, +z of the object frame
   O at its initial pose, a force of ``protocol.force(mass)`` newtons is applied at the
   object's centre of mass along it and held for ``hold_duration``, checking every
   ``check_every`` steps that the centre of mass has moved less than ``max_translation`` and the
   object turned less than ``max_rotation`` from its **initial** pose ``X_PO``; the first failed
   check ends that direction.

Steps 1 and 2 do not depend on the direction, so they are simulated once and the simulator's
complete state (``mujoco.mj_copyData``: positions, velocities, controls, warm start, time) is
saved at the end of the squeeze and restored for each direction. MuJoCo is deterministic, so
this is identical to resetting and re-running the ramps for every direction, and six times
cheaper. No decision depends on the wall clock (``wall_seconds`` is reported for information).

Masses, friction and force follow the protocol: its mass (or the object's real ``mass``), its
friction (or the plan's ``mu``, ``mu_torsion``), the object's inertia that of the uniform solid
of ``mesh_O`` with that mass (:func:`planner.geometry.body.body_frame`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass
from functools import partial
from typing import Any

import mujoco
import numpy as np
import trimesh

from planner.errors import InputError
from planner.geometry.body import body_frame
from planner.hands.ik_solver import joint_limits
from planner.hands.model import Hand
from planner.physics.decompose import convex_pieces
from planner.physics.penetrations import Penetrations, penetrations
from planner.physics.protocols import Protocol
from planner.physics.protocols import protocol as get_protocol
from planner.physics.scene import Scene, build_scene
from planner.tolerances import POSTURE_LIMIT_TOL as LIMIT_TOL

__all__ = ["DIRECTIONS", "DirectionResult", "Verification", "verify_grasp"]

DIRECTIONS = (
    ("-x", (-1.0, 0.0, 0.0)),
    ("+x", (1.0, 0.0, 0.0)),
    ("-y", (0.0, -1.0, 0.0)),
    ("+y", (0.0, 1.0, 0.0)),
    ("-z", (0.0, 0.0, -1.0)),
    ("+z", (0.0, 0.0, 1.0)),
)
"""The disturbance directions, in the object frame O at its initial pose."""


@dataclass(frozen=True)
class DirectionResult:
    """The hold under one disturbance direction.

    Attributes
    ----------
    direction : str
        "-x", ..., "+z" (of O at its initial pose).
    force_P : ndarray, shape (3,)
        The applied force in the palm frame (N).
    held : bool
    translation : float
        m, of the centre of mass from its initial place, at the last check.
    rotation : float
        deg, from the initial orientation, at the last check.
    contacts_squeeze, contacts_end : int
        Hand geoms touching the object at the end of the squeeze and at the last check.
    failed_at : float or None
        s after the force was applied, at the check that failed.
    steps : int
        Steps simulated under the force.
    """

    direction: str
    force_P: np.ndarray
    held: bool
    translation: float
    rotation: float
    contacts_squeeze: int
    contacts_end: int
    failed_at: float | None
    steps: int

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types."""
        return {
            "direction": self.direction,
            "force_P": [float(v) for v in self.force_P],
            "held": self.held,
            "translation": self.translation,
            "rotation": self.rotation,
            "contacts_squeeze": self.contacts_squeeze,
            "contacts_end": self.contacts_end,
            "failed_at": self.failed_at,
            "steps": self.steps,
        }


@dataclass(frozen=True)
class Verification:
    """The verdict of :func:`verify_grasp`.

    Attributes
    ----------
    success : bool
        Held in all six directions (and not rejected before simulating).
    reason : str or None
        Why it failed: the initial penetration, or the directions that dropped.
    protocol : Protocol
    mass : float
        kg, of the simulated object.
    friction : (float, float)
        Tangential and torsional (m) coefficients used.
    force : float
        N, the disturbance.
    penetration : Penetrations
        At the grasp posture: per hand body its depth in the object, self-penetrations.
    pregrasp_penetration : Penetrations
        The same at the pre-grasp posture, where the simulation starts.
    bodies_in_contact : tuple of str
        Hand bodies within the protocol's ``contact_distance`` of the object at the grasp.
    finger_distances : dict of str to float
        Per finger, its smallest signed distance to the object at the grasp (m).
    squeeze_translation, squeeze_rotation : float or None
        m and deg the object moved during closing, before any force (None when rejected).
    directions : tuple of DirectionResult
        Empty when rejected before simulating.
    steps : int
        Simulated steps in all (the shared closing ramps once, plus every hold).
    wall_seconds : float
        Information only.
    idle_deviation : float or None
        For a hand restricted to some fingers (:mod:`planner.hands.subset`): the largest
        distance (rad or m) of an idle joint from its value, after closing and at the end of
        every hold (their servos hold them); None for a full hand.
    """

    success: bool
    reason: str | None
    protocol: Protocol
    mass: float
    friction: tuple[float, float]
    force: float
    penetration: Penetrations
    pregrasp_penetration: Penetrations
    bodies_in_contact: tuple[str, ...]
    finger_distances: dict[str, float]
    squeeze_translation: float | None
    squeeze_rotation: float | None
    directions: tuple[DirectionResult, ...]
    steps: int
    wall_seconds: float
    idle_deviation: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types."""
        idle = {} if self.idle_deviation is None else {"idle_deviation": self.idle_deviation}
        return idle | {
            "success": self.success,
            "reason": self.reason,
            "protocol": self.protocol.to_dict(),
            "mass": self.mass,
            "friction": list(self.friction),
            "force": self.force,
            "initial_penetration": self.penetration.to_dict(),
            "pregrasp_penetration": self.pregrasp_penetration.to_dict(),
            "bodies_in_contact": list(self.bodies_in_contact),
            "finger_distances": self.finger_distances,
            "squeeze_translation": self.squeeze_translation,
            "squeeze_rotation": self.squeeze_rotation,
            "directions": [d.to_dict() for d in self.directions],
            "held": {d.direction: d.held for d in self.directions},
            "steps": self.steps,
            "wall_seconds": self.wall_seconds,
        }


# --------------------------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------------------------


def _posture(hand: Hand, q: Any, name: str) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (hand.dof,):
        raise InputError(
            f"{name}: expected shape ({hand.dof},) for hand {hand.name!r} (joints "
            f"{', '.join(hand.joint_names)}), got {q.shape}"
        )
    if not np.all(np.isfinite(q)):
        raise InputError(f"{name}: joint values must be finite")
    return q


def _within_limits(hand: Hand, q: np.ndarray, name: str) -> None:
    lower, upper = joint_limits(hand)
    outside = np.flatnonzero((q < lower - LIMIT_TOL) | (q > upper + LIMIT_TOL))
    if outside.size:
        i = int(outside[0])
        raise InputError(
            f"{name}: joint {hand.joint_names[i]!r} = {q[i]:.6g} is outside its limits "
            f"[{lower[i]:.6g}, {upper[i]:.6g}] (the simulation starts and closes within them; "
            "only the squeeze targets may lie beyond, MuJoCo clamps them)"
        )


def _postures(
    hand: Hand, q_pregrasp: Any, q_grasp: Any, q_squeeze: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pre-grasp, grasp and squeeze postures as arrays, the first two within the limits."""
    q_pre, q_grasp, q_sq = (
        _posture(hand, q, name)
        for q, name in ((q_pregrasp, "q_pregrasp"), (q_grasp, "q_grasp"), (q_squeeze, "q_squeeze"))
    )
    _within_limits(hand, q_pre, "q_pregrasp")
    _within_limits(hand, q_grasp, "q_grasp")
    return q_pre, q_grasp, q_sq


def _pose(X_PO: Any) -> np.ndarray:
    X = np.asarray(X_PO, dtype=float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise InputError(f"X_PO: expected a finite (4, 4) pose, got shape {X.shape}")
    R = X[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
        raise InputError("X_PO: the rotation block is not a rotation matrix")
    if not np.allclose(X[3], [0, 0, 0, 1]):
        raise InputError("X_PO: the last row must be [0, 0, 0, 1]")
    return X


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.number):
        raise InputError(f"{name}: expected a number, got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"{name}: expected a finite number >= 0, got {value!r}")
    return float(value)


def _check_inputs(hand: Hand, mesh_O: Any) -> None:
    if not isinstance(hand, Hand):
        raise InputError(f"hand: expected a Hand, got {type(hand).__name__}")
    if hand.planar:
        raise InputError(f"hand {hand.name!r} is planar: physics verification needs a spatial hand")
    if not isinstance(mesh_O, trimesh.Trimesh) or len(mesh_O.faces) == 0:
        raise InputError(
            "mesh_O: expected a trimesh.Trimesh in the object frame O "
            "(planner.geometry.body.mesh_in_body_frame)"
        )


# --------------------------------------------------------------------------------------------
# simulation
# --------------------------------------------------------------------------------------------


def _rotation_deg(R0: np.ndarray, R: np.ndarray) -> float:
    c = (np.trace(R0.T @ R) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _displacement(scene: Scene, p0: np.ndarray, R0: np.ndarray) -> tuple[float, float]:
    """Translation (m) of the centre of mass and rotation (deg) of the object from its start."""
    d, b = scene.data, scene.object_body
    translation = float(np.linalg.norm(d.xipos[b] - p0))
    return translation, _rotation_deg(R0, d.xmat[b].reshape(3, 3))


def _contacts(scene: Scene) -> int:
    """Distinct hand geoms in contact with the object."""
    d = scene.data
    objects = set(scene.object_geoms.tolist())
    touching = set()
    for i in range(d.ncon):
        g1, g2 = int(d.contact.geom1[i]), int(d.contact.geom2[i])
        if g1 in objects and g2 not in objects:
            touching.add(g2)
        elif g2 in objects and g1 not in objects:
            touching.add(g1)
    return len(touching)


def _ramp(scene: Scene, start: np.ndarray, end: np.ndarray, steps: int) -> None:
    """Move the servo targets linearly from ``start`` to ``end`` over ``steps`` steps."""
    m, d = scene.model, scene.data
    for i in range(1, steps + 1):
        d.ctrl[scene.actuators] = start + (end - start) * (i / steps)
        mujoco.mj_step(m, d)


def _reset(scene: Scene, q: np.ndarray, X_PO: np.ndarray) -> None:
    m, d = scene.model, scene.data
    mujoco.mj_resetData(m, d)
    scene.set_posture(q, X_PO)
    d.ctrl[scene.actuators] = q
    mujoco.mj_forward(m, d)


def _hold(scene: Scene, settings: Protocol, force_P: np.ndarray, p0, R0) -> tuple:
    """Hold the force; returns held, translation, rotation, failed_at, steps."""
    m, d = scene.model, scene.data
    d.xfrc_applied[:] = 0.0
    d.xfrc_applied[scene.object_body, :3] = force_P
    steps = 0
    translation = rotation = 0.0
    for _ in range(settings.hold_steps // settings.check_every):
        for _ in range(settings.check_every):
            mujoco.mj_step(m, d)
        steps += settings.check_every
        translation, rotation = _displacement(scene, p0, R0)
        moved = translation >= settings.max_translation or rotation >= settings.max_rotation
        if moved or not np.all(np.isfinite(d.qpos)):
            return False, translation, rotation, steps * settings.timestep, steps
    return True, translation, rotation, None, steps


def _idle_drift(scene: Scene) -> list[float]:
    """The largest distance (rad or m) of an idle joint from its value now, as a list of one;
    empty for a full hand."""
    if not len(scene.qpos_idle):
        return []
    values = scene.idle_values[: len(scene.qpos_idle)]
    return [float(np.abs(scene.data.qpos[scene.qpos_idle] - values).max())]


def _saved(scene: Scene) -> mujoco.MjData:
    """A copy of the simulator's complete state (module docstring)."""
    saved = mujoco.MjData(scene.model)
    mujoco.mj_copyData(saved, scene.model, scene.data)
    return saved


# --------------------------------------------------------------------------------------------
# the verification
# --------------------------------------------------------------------------------------------


def _too_deep(p: Penetrations, posture: str, settings: Protocol) -> str | None:
    """Why the posture fails the penetration limit, or None."""
    depth = max(p.depth, p.self_depth)
    if depth <= settings.max_penetration:
        return None
    what = "the object" if p.depth >= p.self_depth else "itself"
    return (
        f"the hand penetrates {what} by {depth * 1e3:.1f} mm at the {posture} posture "
        f"(limit {settings.max_penetration * 1e3:.1f} mm)"
    )


def _resolved(settings: Protocol, mesh_O, mass, mu, mu_torsion, hand):
    """The simulated mass, friction and the object's body frame."""
    if settings.mass is not None:
        used_mass = float(settings.mass)
    elif mass is not None:
        used_mass = _positive(mass, "mass")
        if used_mass == 0:
            raise InputError("mass: must be > 0")
    else:
        used_mass = body_frame(mesh_O).mass  # the planner's default: a uniform solid of water
    if settings.friction is not None:
        friction = tuple(float(v) for v in settings.friction)
    else:
        friction = (
            _positive(hand.mu if mu is None else mu, "mu"),
            _positive(hand.mu_torsion if mu_torsion is None else mu_torsion, "mu_torsion"),
        )
    return used_mass, friction, body_frame(mesh_O, mass=used_mass)


def _object_scene(
    hand: Hand,
    mesh_O: trimesh.Trimesh,
    X_PO: np.ndarray,
    pieces: list[np.ndarray] | None,
    settings: Protocol,
    mass: float,
    body: Any,
    friction: tuple[float, float],
) -> Scene:
    """The scene of the hand holding the object of convex pieces (by default ``mesh_O``'s) at
    ``X_PO``, with the simulated mass, the body frame's inertia and the friction."""
    pieces = convex_pieces(mesh_O) if pieces is None else pieces
    return build_scene(
        hand,
        pieces,
        X_PO,
        mass=mass,
        inertia=body.inertia,
        center_of_mass=body.center_of_mass,
        friction=friction,
        settings=settings,
    )


def _closed(
    scene: Scene,
    settings: Protocol,
    X_PO: np.ndarray,
    q_pre: np.ndarray,
    q_grasp: np.ndarray,
    q_sq: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Close the hand from rest at the pre-grasp posture to the grasp, then to the squeeze
    (step 2 of the module docstring); return the object's initial centre of mass and rotation."""
    _reset(scene, q_pre, X_PO)
    p0 = scene.data.xipos[scene.object_body].copy()
    R0 = X_PO[:3, :3].copy()
    _ramp(scene, q_pre, q_grasp, settings.approach_steps)
    _ramp(scene, q_grasp, q_sq, settings.squeeze_steps)
    return p0, R0


def _directions(
    scene: Scene,
    settings: Protocol,
    force: float,
    saved: mujoco.MjData,
    p0: np.ndarray,
    R0: np.ndarray,
    squeezed: int,
) -> tuple[list[DirectionResult], list[float]]:
    """The hold under each disturbance direction, each from the ``saved`` state at the end of
    the squeeze, and the idle joints' drift at the end of each (:func:`_idle_drift`)."""
    results: list[DirectionResult] = []
    idle: list[float] = []
    for name, e_O in DIRECTIONS:
        mujoco.mj_copyData(scene.data, scene.model, saved)
        force_P = force * (R0 @ np.array(e_O))
        held, translation, rotation, failed_at, n = _hold(scene, settings, force_P, p0, R0)
        idle += _idle_drift(scene)
        results.append(
            DirectionResult(
                direction=name,
                force_P=force_P,
                held=held,
                translation=translation,
                rotation=rotation,
                contacts_squeeze=squeezed,
                contacts_end=_contacts(scene),
                failed_at=failed_at,
                steps=n,
            )
        )
    return results, idle


def _verdict(
    hand: Hand,
    settings: Protocol,
    mass: float,
    friction: tuple[float, float],
    force: float,
    initial: Penetrations,
    start_posture: Penetrations,
    start: float,
    success: bool,
    reason: str | None,
    shift: tuple[float, float] | None,
    directions: Iterable[DirectionResult],
    steps: int,
    idle: list[float],
) -> Verification:
    """The :class:`Verification` of the outcome (``shift`` the closing's, None when rejected
    before simulating; ``idle`` the idle joints' drifts), its wall time since ``start``."""
    return Verification(
        success=success,
        reason=reason,
        protocol=settings,
        mass=mass,
        friction=friction,
        force=force,
        penetration=initial,
        pregrasp_penetration=start_posture,
        bodies_in_contact=initial.bodies_within(settings.contact_distance),
        finger_distances=initial.finger_distance(hand),
        squeeze_translation=None if shift is None else shift[0],
        squeeze_rotation=None if shift is None else shift[1],
        directions=tuple(directions),
        steps=steps,
        wall_seconds=time.perf_counter() - start,
        idle_deviation=None if hand.base is None else max(idle, default=0.0),
    )


def verify_grasp(
    hand: Hand,
    mesh_O: trimesh.Trimesh,
    X_PO: Any,
    q_pregrasp: Any,
    q_grasp: Any,
    q_squeeze: Any,
    *,
    protocol: str | Protocol = "dexgraspbench",
    mass: float | None = None,
    mu: float | None = None,
    mu_torsion: float | None = None,
    pieces: list[np.ndarray] | None = None,
) -> Verification:
    """Whether a grasp holds the object in MuJoCo under a protocol (module docstring).

    Parameters
    ----------
    hand : Hand
        A spatial hand.
    mesh_O : trimesh.Trimesh
        The object in its frame O (origin at the centre of mass,
        :func:`planner.geometry.body.mesh_in_body_frame`).
    X_PO : array_like, shape (4, 4)
        The object's pose in the palm frame at the grasp.
    q_pregrasp, q_grasp, q_squeeze : array_like, shape (m,)
        Joint values (servo targets) of the three postures, in ``hand.joint_names`` order.
        Pre-grasp and grasp must lie within the joint limits; the squeeze may lie beyond
        (MuJoCo clamps servo targets to ``ctrlrange``, the limits).
    protocol : str or Protocol
        ``"dexgraspbench"`` or ``"strict"`` (:data:`planner.physics.protocols.PROTOCOLS`).
    mass : float, optional
        The object's real mass (kg), used when the protocol has none; default a uniform solid
        of water density, as the planner assumes.
    mu, mu_torsion : float, optional
        The plan's friction, used when the protocol has none; default the hand's.
    pieces : list of ndarray, shapes (V_i, 3), optional
        Convex pieces of ``mesh_O`` (:func:`planner.physics.decompose.convex_pieces`, which
        is the default, cached).

    Returns
    -------
    Verification

    Raises
    ------
    InputError
        An unknown protocol, a planar hand, postures of the wrong shape, a bad pose or mass.
    """
    start = time.perf_counter()
    settings = get_protocol(protocol)
    _check_inputs(hand, mesh_O)
    X_PO = _pose(X_PO)
    q_pre, q_grasp, q_sq = _postures(hand, q_pregrasp, q_grasp, q_squeeze)
    used_mass, friction, body = _resolved(settings, mesh_O, mass, mu, mu_torsion, hand)
    scene = _object_scene(hand, mesh_O, X_PO, pieces, settings, used_mass, body, friction)
    force = settings.force(used_mass)
    start_posture = penetrations(scene, q_pre, X_PO)
    initial = penetrations(scene, q_grasp, X_PO)
    verdict = partial(
        _verdict, hand, settings, used_mass, friction, force, initial, start_posture, start
    )
    reason = _too_deep(initial, "grasp", settings) or _too_deep(
        start_posture, "pre-grasp", settings
    )
    if reason:
        return verdict(False, reason, None, (), 0, [])

    p0, R0 = _closed(scene, settings, X_PO, q_pre, q_grasp, q_sq)
    steps = settings.approach_steps + settings.squeeze_steps
    shift = _displacement(scene, p0, R0)
    idle = _idle_drift(scene)
    squeezed = _contacts(scene)
    saved = _saved(scene)
    results, drifts = _directions(scene, settings, force, saved, p0, R0, squeezed)
    steps += sum(r.steps for r in results)
    dropped = [r.direction for r in results if not r.held]
    reason = f"dropped under the force along {', '.join(dropped)}" if dropped else None
    return verdict(not dropped, reason, shift, results, steps, idle + drifts)
