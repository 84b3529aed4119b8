r"""Collisions of the hand's links and palm with the object.

Every link (and the palm) is a union of capsules (:class:`planner.hands.model.Capsule`). The
**clearance** of a capsule is the smallest distance from its surface to the object: points
are sampled along its axis segment (no more than ``spacing`` apart, by default half the
capsule radius, both ends included), the object's signed distance at each is taken
(:func:`planner.geometry.distance.signed_distance`, positive outside), and the
capsule radius is subtracted. Negative clearance is penetration depth along the axis samples.

**The fingertip contact is not a collision.** The fingertip sphere is the contact body: it
is meant to touch the object and is not checked. The part of a finger's links that overlaps
its fingertip ball is treated as part of the fingertip: axis samples of finger i's capsules
within ``r_i + margin`` of the fingertip centre (``r_i`` the fingertip radius, ``margin`` by
default that capsule's radius, i.e. the capsule ball at the sample overlaps the fingertip
ball) are skipped. Give ``tip_margin=0`` to skip only samples inside the fingertip sphere.
A capsule with every sample skipped has clearance ``+inf``. How deep a fingertip itself sits
in the object is :func:`fingertip_clearances` (0 when it just touches); :func:`in_collision`
checks it only when given ``tip_tolerance`` (then a fingertip deeper than that collides).

The mesh must be in the object frame O of ``X_PO`` (for the body frame of
:mod:`planner.geometry.body`, use :func:`planner.geometry.body.mesh_in_body_frame`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from planner.geometry.distance import signed_distance
from planner.geometry.mesh import ObjectMesh
from planner.hands.kinematics import forward_kinematics, joint_frames
from planner.hands.model import Capsule, Hand
from planner.transforms import se3_inverse

__all__ = ["capsule_names", "fingertip_clearances", "in_collision", "link_clearances"]


@dataclass(frozen=True)
class _Samples:
    """Axis samples of every capsule: ``t`` parameters (S,), ``owner`` capsule index (S,),
    ``starts`` (n_capsules,) the first sample of each capsule, and per capsule its finger
    (-1 for the palm), joint index and radius."""

    t: np.ndarray
    owner: np.ndarray
    starts: np.ndarray
    capsules: tuple[tuple[int, Capsule], ...]


def _all_capsules(hand: Hand) -> tuple[tuple[int, Capsule], ...]:
    palm = tuple((-1, c) for c in hand.palm_capsules)
    return palm + tuple((i, c) for i, f in enumerate(hand.fingers) for c in f.capsules)


def capsule_names(hand: Hand) -> list[str]:
    """Labels of the capsules, in the order of :func:`link_clearances`' last axis:
    ``palm[j]`` and ``<finger>.<joint>[j]`` (the joint whose moving frame carries it)."""
    names, count = [], {}
    for i, c in _all_capsules(hand):
        base = "palm" if i < 0 else f"{hand.fingers[i].name}.{hand.fingers[i].joints[c.joint].name}"
        names.append(f"{base}[{count.get(base, 0)}]")
        count[base] = count.get(base, 0) + 1
    return names


def _samples(hand: Hand, spacing: float | None) -> _Samples:
    capsules = _all_capsules(hand)
    ts, owners, starts = [], [], []
    for index, (_, c) in enumerate(capsules):
        step = 0.5 * c.radius if spacing is None else spacing
        length = float(np.linalg.norm(np.asarray(c.b) - np.asarray(c.a)))
        n = max(2, math.ceil(length / step) + 1) if length > 0 else 1
        starts.append(sum(len(t) for t in ts))
        ts.append(np.linspace(0.0, 1.0, n))
        owners.append(np.full(n, index))
    if not capsules:  # a hand without collision geometry: nothing to sample
        return _Samples(np.zeros(0), np.zeros(0, dtype=int), np.zeros(0, dtype=int), ())
    return _Samples(np.concatenate(ts), np.concatenate(owners), np.array(starts), capsules)


def _sample_points(hand: Hand, q: np.ndarray, samples: _Samples) -> np.ndarray:
    """Axis sample points in the palm frame, (..., S, 3)."""
    frames = joint_frames(hand, q)
    batch = q.shape[:-1]
    ends = []
    for finger, c in samples.capsules:
        X = (
            np.broadcast_to(np.eye(4), (*batch, 4, 4))
            if finger < 0
            else frames[finger][..., c.joint, :, :]
        )
        a = np.einsum("...ij,j->...i", X[..., :3, :3], c.a) + X[..., :3, 3]
        b = np.einsum("...ij,j->...i", X[..., :3, :3], c.b) + X[..., :3, 3]
        ends.append((a, b))
    a = np.stack([e[0] for e in ends], axis=-2)[..., samples.owner, :]
    b = np.stack([e[1] for e in ends], axis=-2)[..., samples.owner, :]
    t = samples.t[:, None]
    return (1.0 - t) * a + t * b


def _excluded(
    hand: Hand, q: np.ndarray, points: np.ndarray, samples: _Samples, tip_margin: float | None
) -> np.ndarray:
    """Samples in a finger's fingertip region (see the module docstring), (..., S) bool."""
    tips = forward_kinematics(hand, q)[..., :3, 3]  # (..., k, 3)
    finger = np.array([f for f, _ in samples.capsules])[samples.owner]
    radius = np.array([c.radius for _, c in samples.capsules])[samples.owner]
    tip_r = np.array([hand.fingers[f].fingertip.radius if f >= 0 else 0.0 for f in finger])
    reach = tip_r + (radius if tip_margin is None else tip_margin)
    near = np.linalg.norm(points - tips[..., np.maximum(finger, 0), :], axis=-1) < reach
    return near & (finger >= 0)


def _trimesh(mesh: Any) -> trimesh.Trimesh:
    if isinstance(mesh, ObjectMesh):
        return mesh.mesh
    if isinstance(mesh, trimesh.Trimesh):
        return mesh
    raise TypeError(f"mesh: expected a trimesh.Trimesh or ObjectMesh, got {type(mesh).__name__}")


def link_clearances(
    hand: Hand,
    q: Any,
    mesh: Any,
    X_PO: Any,
    *,
    spacing: float | None = None,
    tip_margin: float | None = None,
    cutoff: float | None = None,
) -> np.ndarray:
    """Clearance (m) of every link capsule and palm capsule from the object.

    Parameters
    ----------
    hand : Hand
    q : array_like, shape (..., m)
    mesh : trimesh.Trimesh or ObjectMesh
        The object, in its frame O.
    X_PO : array_like, shape (4, 4) or (..., 4, 4)
        The object pose in the palm frame.
    spacing : float, optional
        Largest distance between axis samples (m); default half of each capsule's radius.
    tip_margin : float, optional
        The fingertip region's margin (m); default each capsule's radius (module docstring).
    cutoff : float, optional
        When given, samples whose distance to the object's bounding box already exceeds
        their radius plus ``cutoff`` are not queried: their clearance is reported as that
        lower bound (still >= cutoff). For screening: which capsules come closer than
        ``cutoff`` is unchanged, and so is every clearance below it.

    Returns
    -------
    clearance : ndarray, shape (..., n_capsules)
        Positive: free by that much; negative: penetrating. Order: :func:`capsule_names`
        (palm capsules first, then each finger's). ``+inf`` for a capsule wholly in its
        fingertip region.
    """
    q = np.asarray(q, dtype=float)
    X_PO = np.asarray(X_PO, dtype=float)
    batch = np.broadcast_shapes(q.shape[:-1], X_PO.shape[:-2])
    q = np.broadcast_to(q, (*batch, q.shape[-1]))
    samples = _samples(hand, spacing)
    if samples.starts.size == 0:
        return np.zeros((*batch, 0))
    points_P = _sample_points(hand, q, samples)
    X_OP = np.broadcast_to(se3_inverse(X_PO), (*batch, 4, 4))
    points_O = np.einsum("...ij,...sj->...si", X_OP[..., :3, :3], points_P) + X_OP[..., None, :3, 3]
    radius = np.array([c.radius for _, c in samples.capsules])[samples.owner]
    flat = points_O.reshape(-1, 3)
    outside = _box_distance(_trimesh(mesh), flat)
    if cutoff is None:
        near = np.ones(len(flat), dtype=bool)
    else:
        near = outside - np.broadcast_to(radius, points_O.shape[:-1]).ravel() < cutoff
    outside[near] = signed_distance(_trimesh(mesh), flat[near])
    per_sample = outside.reshape(points_O.shape[:-1]) - radius
    per_sample = np.where(_excluded(hand, q, points_P, samples, tip_margin), np.inf, per_sample)
    return np.minimum.reduceat(per_sample, samples.starts, axis=-1)


def _box_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Distance (N,) from points to the mesh's axis-aligned bounding box, a lower bound of
    the distance to the mesh (0 inside the box)."""
    lo, hi = mesh.bounds
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.linalg.norm(gap, axis=1)


def fingertip_clearances(hand: Hand, q: Any, mesh: Any, X_PO: Any) -> np.ndarray:
    """Clearance (m) of each fingertip sphere from the object: the signed distance of its
    centre minus its radius; 0 when it touches, negative when it sits inside.

    Returns
    -------
    clearance : ndarray, shape (..., k)
    """
    q, X_PO = np.asarray(q, dtype=float), np.asarray(X_PO, dtype=float)
    batch = np.broadcast_shapes(q.shape[:-1], X_PO.shape[:-2])
    centres_P = forward_kinematics(hand, np.broadcast_to(q, (*batch, q.shape[-1])))[..., :3, 3]
    X_OP = np.broadcast_to(se3_inverse(X_PO), (*batch, 4, 4))
    centres = np.einsum("...ij,...sj->...si", X_OP[..., :3, :3], centres_P) + X_OP[..., None, :3, 3]
    outside = signed_distance(_trimesh(mesh), centres.reshape(-1, 3))
    radii = np.array([f.fingertip.radius for f in hand.fingers])
    return outside.reshape(centres.shape[:-1]) - radii


def in_collision(
    hand: Hand,
    q: Any,
    mesh: Any,
    X_PO: Any,
    clearance: float = 0.0,
    *,
    spacing: float | None = None,
    tip_margin: float | None = None,
    tip_tolerance: float | None = None,
) -> np.ndarray:
    """Whether any link or palm capsule comes closer to the object than ``clearance`` (m).

    The fingertips touching their contacts do not count (module docstring). With
    ``tip_tolerance`` (m), a fingertip sphere sitting deeper than that in the object counts
    too. Shapes and other parameters as :func:`link_clearances`; returns bool (...).
    """
    gaps = link_clearances(hand, q, mesh, X_PO, spacing=spacing, tip_margin=tip_margin)
    hit = np.any(gaps < clearance, axis=-1)
    if tip_tolerance is not None:
        hit = hit | np.any(fingertip_clearances(hand, q, mesh, X_PO) < -tip_tolerance, axis=-1)
    return hit
