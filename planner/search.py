r"""The tools of stage 1 (:mod:`planner.stage1` runs it): candidate contact sets on the mesh,
force closure with the curvature-adjusted friction of Appendix A, inverse kinematics with the
palm free, collision checks, and every quality measure of Section 3 scored in batch.

This is Section 3.1's procedure (1)-(3) on a real mesh
(docs/architecture.md#the-data-flow-of-a-plan):

1. **Candidates.** A pool of surface points is drawn once per mesh
   (:func:`planner.object_model.prepare_object`):
   area-uniform samples and, for each, the exit point of its inward normal ray (its
   *antipode*), so that antipodal sets cost nothing later. A contact set assigns one pool
   point to each finger. The hand's *opposing* finger (the thumb: the finger whose rest
   fingertip lies farthest from the others', :class:`HandGeometry`) takes a point drawn with
   probability proportional to :math:`\mu_e/\mu_0 = g(\hat c)` (a-8), so that edges and
   corners, where Appendix A says grasps are poor, are rarely tried; the other fingers take
   distinct pool points near its antipode (within the spread of the hand's other fingertips),
   again weighted by g, and kept as far apart as the hand's fingertips must be (among the
   antipode's :data:`NEIGHBOURS` nearest pool points, or its :data:`WIDE_NEIGHBOURS` nearest
   where those lie too close together, as on thin objects). A fraction
   :data:`UNIFORM_FRACTION` of the sets is drawn without the antipodal bias. Each set is
   tried in two finger orders (the hand's chirality). The other source of sets places the
   hand first (:mod:`planner.posture_sampling`).
2. **Cheap rejections.** The fingertip centres :math:`p_i + r_i n_i` must be at distances
   that the hand's fingertips can take at all (bounds from forward kinematics of random
   postures); the set must be in force closure with the effective friction
   :math:`\mu_e = g(\hat c)\mu_0` (a-9) at each contact: Ferrari-Canny
   :math:`\epsilon_{L1} > 0` for the linearised cones, batched
   (:func:`planner.wrench_space.epsilon_l1`).
3. **Postures.** Inverse kinematics with the palm free
   (:func:`planner.hands.ik_palm_free.solve_ik_palm_free`), started from the rigid fit (Kabsch)
   of the rest fingertip centres onto the targets; postures whose links or palm come closer to
   the object than the clearance, or whose fingertip sinks into it, are dropped (exact signed
   distances, :mod:`planner.geometry.distance`).
4. **Scores.** G (2.2-4), J_h (2.2-10), the task measures of Definitions 3-5 and 3-6 (or the
   min-max (3.1-4), (3.1-5), the volume measures, or the classic epsilon) and PM (3.1-6), for
   all survivors at once (:func:`planner.grasp_scores.grasp_measures`).

Every count of what was dropped and why is kept (:class:`StageCounts`), so that a plan that
finds nothing says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.contacts import contact_model
from planner.hands.collision import _all_capsules as _capsules
from planner.hands.collision import fingertip_clearances, link_clearances
from planner.hands.ik_solver import joint_limits
from planner.hands.kinematics import forward_kinematics
from planner.hands.model import Hand
from planner.hands.shapes import SCREEN_SHAPE_SPACING
from planner.object_model import ObjectModel
from planner.quality import (
    MEASURES,
)

__all__ = [
    "MEASURES",
    "UNIFORM_FRACTION",
    "HandGeometry",
    "StageCounts",
    "approach_poses",
    "hand_geometry",
    "kabsch_poses",
    "off_pad",
    "sample_contact_sets",
    "weighted_choice",
]

UNIFORM_FRACTION = 0.25
"""Share of contact sets drawn without the antipodal bias."""
NEIGHBOURS = 64
"""Pool points considered around an antipode."""
WIDE_NEIGHBOURS = 512
"""Pool points considered around an antipode whose nearest ``NEIGHBOURS`` hold no
fingertip placements far enough apart (a dense pool on a small or thin object: on the
adjustable wrench's handle the nearest 64 lie within about 1 cm of the antipode, while the
fingertips keep 1.8 cm apart)."""
FK_SAMPLES = 4096
"""Random postures behind the fingertip distance bounds."""
DISTANCE_SLACK = 0.05
"""Relative widening of those bounds (they come from samples)."""


# --------------------------------------------------------------------------------------------
# the hand: which finger opposes, how far apart fingertips can be
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HandGeometry:
    """What the contact sampler needs to know of a hand.

    Attributes
    ----------
    opposer : int
        The finger whose rest fingertip is farthest from the mean of the others' (the thumb).
    others : tuple of int
        The other fingers, sorted along the principal direction of their rest fingertips.
    radii : ndarray, shape (k,)
        Fingertip sphere radii (m).
    rest_tips : ndarray, shape (k, 3)
        Fingertip centres in the palm frame at the middle of the joint ranges.
    lower, upper : ndarray, shape (k, k)
        Bounds of the distance between fingertip centres over the joint ranges (widened by
        :data:`DISTANCE_SLACK`).
    spread : float
        Radius (m) around an antipode where the other fingers' contacts are looked for.
    opposition, approach : ndarray, shape (3,)
        Unit vectors in the palm frame: from the opposing finger's base to the mean of the
        others' bases, and the direction the fingers reach out of the palm (the mean
        direction from the palm origin to the rest fingertips, made orthogonal to
        ``opposition``).
    """

    opposer: int
    others: tuple[int, ...]
    radii: np.ndarray
    rest_tips: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    spread: float
    opposition: np.ndarray
    approach: np.ndarray


def hand_geometry(hand: Hand, seed: int = 0) -> HandGeometry:
    """The :class:`HandGeometry` of a hand (forward kinematics of random postures)."""
    lo, hi = joint_limits(hand)
    rng = np.random.default_rng(seed)
    q = lo + rng.random((FK_SAMPLES, hand.dof)) * (hi - lo)
    tips = forward_kinematics(hand, np.vstack([q, 0.5 * (lo + hi)]))[..., :3, 3]
    rest, tips = tips[-1], tips[:-1]
    k = len(hand.fingers)
    dist = np.linalg.norm(tips[:, :, None] - tips[:, None, :], axis=-1)
    radii = np.array([f.fingertip.radius for f in hand.fingers])
    # two fingertip spheres cannot overlap, whatever the random postures passed through
    touching = radii[:, None] + radii[None, :]
    np.fill_diagonal(touching, 0.0)
    lower = np.maximum(dist.min(axis=0) * (1 - DISTANCE_SLACK), touching)
    upper = dist.max(axis=0) * (1 + DISTANCE_SLACK)
    reach = rest.mean(axis=0)
    if k == 1:
        z = reach / max(np.linalg.norm(reach), 1e-12)
        return HandGeometry(0, (), radii, rest, lower, upper, 0.0, _perpendicular(z), z)
    away = [np.linalg.norm(rest[i] - np.delete(rest, i, axis=0).mean(axis=0)) for i in range(k)]
    opposer = int(np.argmax(away))
    others = [i for i in range(k) if i != opposer]
    bases = np.array([f.joints[0].origin[:3, 3] for f in hand.fingers])
    opposition = bases[others].mean(axis=0) - bases[opposer]
    if np.linalg.norm(opposition) < 1e-9:
        opposition = rest[others].mean(axis=0) - rest[opposer]
    opposition = opposition / np.linalg.norm(opposition)
    approach = reach - (reach @ opposition) * opposition
    if np.linalg.norm(approach) < 1e-9:
        approach = _perpendicular(opposition)
    approach = approach / np.linalg.norm(approach)
    pts = rest[others]
    if len(others) > 1:
        centred = pts - pts.mean(axis=0)
        axis = np.linalg.svd(centred)[2][0]
        others = [others[j] for j in np.argsort(centred @ axis, kind="stable")]
        spread_max = float(np.linalg.norm(pts[:, None] - pts[None], axis=-1).max())
        spread = max(0.75 * spread_max, 4.0 * radii.max(), 1e-3)
    else:
        spread = max(4.0 * radii.max(), 0.1 * float(upper.max()))
    return HandGeometry(
        opposer, tuple(others), radii, rest, lower, upper, spread, opposition, approach
    )


def _perpendicular(v: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to v (3,)."""
    e = np.eye(3)[np.argmin(np.abs(v))]
    u = e - (e @ v) * v
    return u / np.linalg.norm(u)


def approach_poses(geometry: HandGeometry, centres_O: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Initial object poses X_PO (B, A, 4, 4) for the inverse kinematics: the palm outside.

    For a set of fingertip-centre targets (B, k, 3) in O (origin at the centre of mass), the
    palm's opposition axis is put along the line from the opposing finger's target to the
    mean of the others', and the palm's approach axis along the direction from the targets'
    centroid towards the centre of mass (made perpendicular to that line), turned about the
    line by each of ``angles`` (A,) rad; the targets' centroid goes where the rest
    fingertips' centroid is. Angle 0 reaches in from outside, over the grasped region.
    """
    others = list(geometry.others)
    m = centres_O.mean(axis=1)
    a = centres_O[:, others].mean(axis=1) - centres_O[:, geometry.opposer]
    a /= np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    inward = -m - np.sum(-m * a, axis=1, keepdims=True) * a
    small = np.linalg.norm(inward, axis=1) < 1e-9
    if np.any(small):
        inward[small] = np.array([_perpendicular(v) for v in a[small]])
    inward /= np.linalg.norm(inward, axis=1, keepdims=True)
    side = np.cross(a, inward)
    # frames (columns: opposition, approach, their cross product) in O, one per angle
    c, s = np.cos(angles), np.sin(angles)
    app = c[None, :, None] * inward[:, None] + s[None, :, None] * side[:, None]
    F_O = np.stack([np.broadcast_to(a[:, None], app.shape), app, np.cross(a[:, None], app)], -1)
    F_P = np.stack(
        [geometry.opposition, geometry.approach, np.cross(geometry.opposition, geometry.approach)],
        -1,
    )
    R = F_P @ np.swapaxes(F_O, -1, -2)  # R_PO
    X = np.zeros((*R.shape[:2], 4, 4))
    X[..., :3, :3], X[..., 3, 3] = R, 1.0
    X[..., :3, 3] = geometry.rest_tips.mean(axis=0) - np.einsum("baij,bj->bai", R, m)
    return X


# --------------------------------------------------------------------------------------------
# contact sets
# --------------------------------------------------------------------------------------------


def weighted_choice(rng: np.random.Generator, weights: np.ndarray, size: int) -> np.ndarray:
    """``size`` pool indices drawn with replacement, with probability proportional to
    ``weights`` (N,)."""
    p = weights / weights.sum()
    return rng.choice(len(weights), size=size, p=p)


def sample_contact_sets(
    model: ObjectModel,
    geometry: HandGeometry,
    count: int,
    weights: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """Contact sets as pool indices, one column per finger (module docstring, step 1).

    Parameters
    ----------
    model : ObjectModel
    geometry : HandGeometry
    count : int
        Sets to draw (fewer come back when an antipode has too few neighbours).
    weights : ndarray, shape (N,)
        Sampling weight of each pool point (g(c_hat) with the curvature adjustment, else 1).
    rng : numpy.random.Generator

    Returns
    -------
    sets : ndarray of int, shape (count', 2 or 1, k)
        ``sets[s, a, f]``: the pool point of finger f in assignment a of set s; antipodal sets
        come in two assignments (the second reverses the other fingers' order), uniform sets
        repeat their single assignment.
    """
    k = len(geometry.radii)
    others = list(geometry.others)
    n_uniform = round(UNIFORM_FRACTION * count) if k > 1 else count
    n_anti = count - n_uniform
    out = []
    if n_anti > 0:
        first = weighted_choice(rng, weights, n_anti)
        anchor = model.partner[first]
        has = anchor >= 0
        first, anchor = first[has], anchor[has]
        separation = _separation(geometry)
        nbr, keys = _neighbour_keys(model, geometry, first, anchor, NEIGHBOURS, weights, rng)
        chosen, enough = _separated_picks(model.points, nbr, keys, len(others), separation)
        plain, plain_enough = _separated_picks(model.points, nbr, keys, len(others), 0.0)
        short = np.flatnonzero(~enough)
        if short.size and len(model) > NEIGHBOURS:
            # a dense pool on a small or thin object: the nearest neighbours lie too close
            # together for separated fingertips, but the spread may hold some further out
            nbr, keys = _neighbour_keys(
                model, geometry, first[short], anchor[short], WIDE_NEIGHBOURS, weights, rng
            )
            wide, wide_enough = _separated_picks(model.points, nbr, keys, len(others), separation)
            chosen[short[wide_enough]] = wide[wide_enough]
            enough[short[wide_enough]] = True
        chosen = np.where(enough[:, None], chosen, plain)  # separated where it can be
        enough |= plain_enough
        first, chosen = first[enough], chosen[enough]
        chosen = _sorted_along_spread(model.points, chosen)
        sets = np.empty((len(first), 2, k), dtype=int)
        sets[:, :, geometry.opposer] = first[:, None]
        sets[:, 0, others] = chosen
        sets[:, 1, others] = chosen[:, ::-1]
        out.append(sets)
    if n_uniform > 0:
        idx = np.stack([weighted_choice(rng, weights, n_uniform) for _ in range(k)], axis=1)
        distinct = np.all(np.diff(np.sort(idx, axis=1), axis=1) > 0, axis=1) if k > 1 else None
        if distinct is not None:
            idx = idx[distinct]
        out.append(np.repeat(idx[:, None, :], 2, axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2, k), dtype=int)


def _neighbour_keys(
    model: ObjectModel,
    geometry: HandGeometry,
    first: np.ndarray,
    anchor: np.ndarray,
    count: int,
    weights: np.ndarray,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` pool points nearest each antipode ``anchor`` (S,) and their random
    sampling keys (S, count), ``u ** (1 / weight)`` for a uniform u (weighted sampling
    without replacement, by decreasing key), -1 for those that may not be taken: further
    than the hand's spread from the antipode, or facing the same way as ``first``."""
    m = min(count, len(model))
    dist, nbr = model.tree.query(model.points[anchor], k=m)
    nbr = np.asarray(nbr)  # (s, m) indices: scipy's stub also allows a scalar
    valid = dist <= geometry.spread
    valid &= np.einsum("snj,sj->sn", model.normals[nbr], model.normals[first]) < 0.0
    return nbr, np.where(valid, rng.random(nbr.shape) ** (1.0 / weights[nbr]), -1.0)


def _separation(geometry: HandGeometry) -> float:
    """The smallest distance (m) the hand's non-opposing fingertip centres keep from each
    other (:attr:`HandGeometry.lower`; at least the sum of two fingertip radii)."""
    others = list(geometry.others)
    if len(others) < 2:
        return 0.0
    sub = geometry.lower[np.ix_(others, others)]
    return float(sub[~np.eye(len(others), dtype=bool)].min())


def _separated_picks(
    points: np.ndarray, nbr: np.ndarray, keys: np.ndarray, count: int, separation: float
) -> tuple[np.ndarray, np.ndarray]:
    """For each row, ``count`` neighbours taken greedily in decreasing key order (keys < 0
    are not allowed), each at least ``separation`` from those already taken: (S, count) pool
    indices and whether the row found enough (S,). The sampler prefers separated sets (the
    fingertips cannot come closer than their radii) and falls back to the plain ones."""
    order = np.argsort(-keys, axis=1)
    candidates = np.take_along_axis(nbr, order, axis=1)
    allowed = np.take_along_axis(keys, order, axis=1) >= 0
    where = points[candidates]  # (S, m, 3)
    rows = np.arange(len(nbr))
    picks, enough = [], np.ones(len(nbr), dtype=bool)
    for _ in range(count):
        j = np.argmax(allowed, axis=1)
        enough &= allowed[rows, j]
        picks.append(candidates[rows, j])
        taken = where[rows, j]
        allowed &= np.linalg.norm(where - taken[:, None], axis=-1) >= separation
    return np.stack(picks, axis=1), enough


def _sorted_along_spread(points: np.ndarray, chosen: np.ndarray) -> np.ndarray:
    """Each row of pool indices sorted along the principal direction of its points."""
    if chosen.shape[1] < 2:
        return chosen
    p = points[chosen]
    centred = p - p.mean(axis=1, keepdims=True)
    axis = np.linalg.svd(centred)[2][:, 0]
    order = np.argsort(np.einsum("sji,si->sj", centred, axis), axis=1, kind="stable")
    return np.take_along_axis(chosen, order, axis=1)


def reachable_distances(
    geometry: HandGeometry, points: np.ndarray, normals: np.ndarray
) -> np.ndarray:
    """Whether every pair of fingertip centres ``p + r n`` is at a distance the hand can take.

    points, normals : (B, k, 3) in finger order; returns bool (B,).
    """
    centres = points + geometry.radii[:, None] * normals
    dist = np.linalg.norm(centres[:, :, None] - centres[:, None, :], axis=-1)
    k = points.shape[1]
    off = ~np.eye(k, dtype=bool)
    ok = (dist >= geometry.lower) & (dist <= geometry.upper)
    return np.all(ok | ~off, axis=(1, 2))


def kabsch_poses(tips_P: np.ndarray, targets_O: np.ndarray) -> np.ndarray:
    """The rigid X_PO (B, 4, 4) that best maps targets (B, k, 3) in O onto tips (k, 3) in P.

    Least squares (Kabsch): minimises :math:`\\sum_i |X_{PO} c_i - t_i|^2`, det R = +1.
    """
    a = targets_O - targets_O.mean(axis=1, keepdims=True)
    b = tips_P - tips_P.mean(axis=0)
    H = np.einsum("bki,kj->bij", a, b)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.swapaxes(Vt, 1, 2) @ np.swapaxes(U, 1, 2)))
    D = np.broadcast_to(np.eye(3), H.shape).copy()
    D[:, 2, 2] = np.where(d == 0, 1.0, d)
    R = np.swapaxes(Vt, 1, 2) @ D @ np.swapaxes(U, 1, 2)
    X = np.zeros((len(a), 4, 4))
    X[:, :3, :3], X[:, 3, 3] = R, 1.0
    X[:, :3, 3] = tips_P.mean(axis=0) - np.einsum("bij,bj->bi", R, targets_O.mean(axis=1))
    return X


# --------------------------------------------------------------------------------------------
# collisions
# --------------------------------------------------------------------------------------------


def posture_clearances(
    hand: Hand,
    q: np.ndarray,
    X_PO: np.ndarray,
    mesh_O: Any,
    *,
    contacts_O: np.ndarray | None = None,
    fine: bool = False,
    cutoff: float | None = None,
    decided_below: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The smallest link/palm clearance (B,) and the deepest fingertip clearance (B,), m.

    Signed distances (:mod:`planner.hands.collision`) at capsule axis samples no farther
    apart than the thinnest capsule's radius and shape surface samples
    :data:`planner.hands.shapes.SCREEN_SHAPE_SPACING` apart, exact below ``cutoff`` (see
    :func:`planner.hands.collision.link_clearances`) (``fine``: the defaults of
    :func:`planner.hands.collision.link_clearances`); the patches of ``contacts_O`` (B, k, 3)
    are exempt; ``+inf`` for a hand without collision geometry. Only the least clearance is
    wanted, so pieces that cannot hold it are spared (``least`` of
    :func:`~planner.hands.collision.link_clearances`): the value is exact all the same;
    with ``decided_below`` (a screening), a link clearance below it is not exact.
    """
    spacing = None if fine else min((c.radius for _, c in _capsules(hand)), default=None)
    shape_spacing = None if fine else SCREEN_SHAPE_SPACING
    links = link_clearances(
        hand, q, mesh_O, X_PO, contacts_O=contacts_O, spacing=spacing,
        shape_spacing=shape_spacing, cutoff=cutoff, least=True, decided_below=decided_below,
    )  # fmt: skip
    tips = fingertip_clearances(hand, q, mesh_O, X_PO)
    link_min = links.min(axis=-1) if links.shape[-1] else np.full(len(q), np.inf)
    return link_min, tips.min(axis=-1)


def off_pad(
    hand: Hand, q: np.ndarray, X_PO: np.ndarray, points_O: np.ndarray, normals_O: np.ndarray
) -> np.ndarray:
    """Whether some contact lies off its fingertip's usable side (B,) bool: the direction from
    the fingertip centre to the contact point, in the fingertip frame, more than ``pad_cone``
    from ``pad_direction`` (:class:`planner.hands.model.Fingertip`; fingertips without a pad
    direction accept every side). A flat pad's centre is the contact point itself, so its
    direction to the contact is the inward surface normal ``-n`` (``normals_O`` (B, k, 3))."""
    pads = [f.fingertip.pad_direction for f in hand.fingers]
    if all(p is None for p in pads):
        return np.zeros(len(q), dtype=bool)
    X_PT = forward_kinematics(hand, q)  # (B, k, 4, 4)
    p_P = np.einsum("bij,bkj->bki", X_PO[:, :3, :3], points_O) + X_PO[:, None, :3, 3]
    toward = np.einsum("bkji,bkj->bki", X_PT[..., :3, :3], p_P - X_PT[..., :3, 3])
    flat = np.array([f.fingertip.shape == "pad" for f in hand.fingers])
    if flat.any():
        inward = -np.einsum("bij,bkj->bki", X_PO[:, :3, :3], normals_O)
        inward = np.einsum("bkji,bkj->bki", X_PT[..., :3, :3], inward)
        toward = np.where(flat[None, :, None], inward, toward)
    toward /= np.maximum(np.linalg.norm(toward, axis=-1, keepdims=True), 1e-12)
    bad = np.zeros(len(q), dtype=bool)
    for i, (pad, finger) in enumerate(zip(pads, hand.fingers, strict=True)):
        if pad is not None:
            bad |= toward[:, i] @ np.asarray(pad) < np.cos(finger.fingertip.pad_cone) - 1e-9
    return bad


# --------------------------------------------------------------------------------------------
# bookkeeping
# --------------------------------------------------------------------------------------------


@dataclass
class StageCounts:
    """How many candidates each step of stage 1 saw, and dropped.

    ``sampled`` contact sets (with their finger assignments ``tried``), and each assignment
    counted once, by the check that dropped it: ``unreachable`` (fingertip distances the hand
    cannot take), ``not_closure`` (not in force closure with mu_e), ``ik_failed`` (no start
    posture's IK reached it), ``off_pad`` (a contact off its fingertip's usable side),
    ``collision`` (link or palm too close, or a fingertip inside the object), ``self_collision``
    (two parts of the hand overlapping), ``zero_measure`` (the chosen measure is 0: the grasp
    cannot resist or impart some direction the measure asks for, so it is no grasp),
    ``scored`` (the survivors). An assignment tried from several start postures counts by the
    furthest check any of them reached, so the eight counts sum to ``tried``.
    """

    sampled: int = 0
    tried: int = 0
    unreachable: int = 0
    not_closure: int = 0
    ik_failed: int = 0
    off_pad: int = 0
    collision: int = 0
    self_collision: int = 0
    zero_measure: int = 0
    scored: int = 0

    def add(self, other: StageCounts) -> None:
        for name in self.__dataclass_fields__:
            setattr(self, name, getattr(self, name) + getattr(other, name))

    def to_dict(self) -> dict[str, int]:
        return {name: int(getattr(self, name)) for name in self.__dataclass_fields__}

    def reason(self) -> str:
        """Why nothing survived, from the counts (for a plan that found no grasp)."""
        if self.sampled == 0:
            return "no contact set could be sampled on the surface"
        if self.tried == self.unreachable:
            return (
                "the hand cannot reach: no sampled contact set had fingertip distances the "
                "hand's fingers can take (object too large or too small for this hand)"
            )
        if self.not_closure == self.tried - self.unreachable:
            return (
                "no reachable contact set was in force closure with the effective friction "
                "mu_e (too little friction for this contact model, or too few contacts)"
            )
        if self.ik_failed + self.not_closure + self.unreachable == self.tried:
            return "inverse kinematics reached no force-closure contact set"
        if self.off_pad + self.ik_failed + self.not_closure + self.unreachable == self.tried:
            return (
                "every posture that reached a force-closure contact set touched it off a "
                "fingertip's usable side (pad_direction, pad_cone of the hand)"
            )
        if self.zero_measure:  # the furthest any posture got: name that, not the collisions
            return (
                f"each of the {self.zero_measure} reachable, collision-free grasps scored 0 on "
                "the chosen measure: the contacts cannot resist (or the hand cannot impart) "
                "some direction the measure asks for; try a softer contact model, more "
                "fingers or another measure"
            )
        if self.self_collision and not self.collision:
            return (
                "every posture that reached a force-closure contact set crossed two parts of "
                "the hand (fingers with each other or with the palm)"
            )
        return (
            "every posture that reached a force-closure contact set collided with the object "
            "or with itself"
        )


def contact_model_name(hand: Hand, override: str | None) -> str:
    """The contact model's name: the override, else the hand's; checked."""
    return contact_model(hand.contact_model if override is None else override).value


def finite(value: float) -> float | None:
    """``value`` as a float, or None when it is not finite (for JSON)."""
    return float(value) if math.isfinite(value) else None
