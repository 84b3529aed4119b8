"""Exact signed distances of a hand to an object and to itself, at a posture of its scene.

:func:`penetrations` puts a compiled :class:`~planner.physics.scene.Scene` at a posture and
measures, with MuJoCo's ``mj_geomDistance`` (the narrow phase of the simulation's contacts),
every hand geom against every convex piece of the object and every pair of hand geoms that
MuJoCo lets collide (:meth:`~planner.physics.scene.Scene.self_pairs`: not within one finger,
not a body with its parent, not in ``Hand.extra["collision_exclude"]``); :class:`Penetrations`
holds the signed distances (positive apart, negative the depth), per geom, per body and per
self pair, resolved up to :data:`DISTMAX`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from planner.errors import InputError
from planner.hands.model import Hand
from planner.physics.scene import Scene

__all__ = [
    "Penetrations",
    "penetrations",
]

DISTMAX = 1.0
"""m, the largest distance :func:`penetrations` resolves (farther pairs report this)."""


@dataclass(frozen=True)
class Penetrations:
    """Signed distances between the hand and the object, and within the hand, at one posture.

    Distances are MuJoCo's ``mj_geomDistance`` (positive apart, negative the penetration depth),
    resolved up to ``DISTMAX``. The object is a union of convex pieces; a geom's distance is
    the smallest over the pieces, so its depth is the deepest into any one piece (a lower bound
    of the depth into the union when a geom straddles pieces).

    Attributes
    ----------
    geoms : tuple of str
        Hand geom names, in the order of ``geom_distance``.
    geom_distance : ndarray, shape (G,)
        Each hand geom's signed distance to the object (m; ``DISTMAX`` without an object).
    bodies : tuple of str
        Hand bodies (links) carrying geoms.
    body_distance : ndarray, shape (B,)
        Each body's smallest signed distance to the object: its clearance, or minus its depth.
    self_pairs : tuple of (str, str)
        The hand geom pairs checked for self-collision.
    self_distance : ndarray, shape (S,)
        Their signed distances (m).
    """

    geoms: tuple[str, ...]
    geom_distance: np.ndarray
    bodies: tuple[str, ...]
    body_distance: np.ndarray
    self_pairs: tuple[tuple[str, str], ...]
    self_distance: np.ndarray

    @property
    def body_depth(self) -> np.ndarray:
        """Per body, the deepest penetration into the object (m, >= 0), shape (B,)."""
        return np.maximum(0.0, -self.body_distance)

    @property
    def depth(self) -> float:
        """The deepest penetration of any hand body into the object (m, >= 0)."""
        return float(self.body_depth.max(initial=0.0))

    @property
    def clearance(self) -> float:
        """The smallest signed distance of the hand to the object (m)."""
        return float(self.body_distance.min(initial=DISTMAX))

    @property
    def self_depth(self) -> float:
        """The deepest penetration between two hand geoms that may collide (m, >= 0)."""
        return float(np.maximum(0.0, -self.self_distance).max(initial=0.0))

    def self_penetrating(self) -> dict[str, float]:
        """``"geom1|geom2" -> depth`` (m) of the penetrating self pairs."""
        return {
            f"{a}|{b}": float(-d)
            for (a, b), d in zip(self.self_pairs, self.self_distance, strict=True)
            if d < 0
        }

    def bodies_within(self, distance: float) -> tuple[str, ...]:
        """The hand bodies closer to the object than ``distance`` (m), touching or inside."""
        return tuple(
            b for b, d in zip(self.bodies, self.body_distance, strict=True) if d < distance
        )

    def finger_distance(self, hand: Hand) -> dict[str, float]:
        """Per finger, the smallest signed distance of its bodies to the object (m)."""
        out = {}
        for finger in hand.fingers:
            own = [d for b, d in zip(self.bodies, self.body_distance, strict=True)
                   if b.startswith(f"{finger.name}/")]  # fmt: skip
            out[finger.name] = float(min(own, default=DISTMAX))
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types: per body its depth and distance, the penetrating self pairs."""
        return {
            "depth": self.depth,
            "clearance": self.clearance,
            "bodies": {
                name: {"depth": float(max(0.0, -d)), "distance": float(d)}
                for name, d in zip(self.bodies, self.body_distance, strict=True)
            },
            "self_depth": self.self_depth,
            "self_penetrating": self.self_penetrating(),
        }


def _distances(scene: Scene, pairs: np.ndarray, distmax: float) -> np.ndarray:
    m, d = scene.model, scene.data
    return np.array([mujoco.mj_geomDistance(m, d, int(a), int(b), distmax, None) for a, b in pairs])


def penetrations(
    scene: Scene,
    q: np.ndarray,
    X_PO: np.ndarray | None = None,
    *,
    distmax: float = DISTMAX,
) -> Penetrations:
    """Exact signed distances of the hand to the object and to itself at a posture.

    Each pair is one ``mujoco.mj_geomDistance`` call on the scene's own geoms: the same
    narrow phase (exact for primitives, GJK/EPA for meshes) the simulation's contacts use,
    but for every pair and at any distance up to ``distmax`` (a contact list from
    ``mj_collision`` would need a margin of that size and honour the contact filters).

    Parameters
    ----------
    scene : Scene
        Built once (:func:`~planner.physics.scene.build_scene`) and reused for many postures.
    q : array_like, shape (m,)
    X_PO : array_like, shape (4, 4), optional
        The object's pose; default where the scene has it.
    distmax : float
        m; pairs farther apart report ``distmax``.

    Returns
    -------
    Penetrations
    """
    hand = scene.hand
    q = np.asarray(q, dtype=float)
    if q.shape != (hand.dof,) or not np.all(np.isfinite(q)):
        raise InputError(
            f"q: expected {hand.dof} finite joint values for hand {hand.name!r}, got {q.shape}"
        )
    scene.set_posture(q, None if X_PO is None else np.asarray(X_PO, dtype=float))
    G = len(scene.hand_geoms)
    pairs = scene.hand_object_pairs()
    if len(pairs):
        d = _distances(scene, pairs, distmax).reshape(G, len(scene.object_geoms))
        geom_distance = d.min(axis=1)
    else:
        geom_distance = np.full(G, float(distmax))
    body_ids, bodies, body_names = scene.hand_bodies()
    body_distance = np.array([geom_distance[body_ids == b].min() for b in bodies])
    spairs = scene.self_pairs()
    return Penetrations(
        geoms=scene.hand_geom_names,
        geom_distance=geom_distance,
        bodies=body_names,
        body_distance=body_distance,
        self_pairs=scene.self_pair_names(),
        self_distance=_distances(scene, spairs, distmax),
    )
