r"""Collisions of the hand's links and palm with the object.

Every link (and the palm) is a union of capsules (:class:`planner.hands.model.Capsule`) and
shapes (:class:`planner.hands.model.Shape`: boxes, cylinders, ellipsoids, convex meshes), the
collision geometry of the hand's file. Each piece is covered by swept-sphere samples
(:func:`planner.hands.shapes.swept_samples`): capsule axis points with the capsule radius,
surface points of the other shapes with radius 0. The **clearance** of a piece is the
smallest, over its samples, of the object's signed distance (positive outside,
:func:`planner.geometry.distance.signed_distance`) minus the sample's radius. Negative
clearance is penetration depth (up to the sampling bound of :mod:`planner.hands.shapes`).

**Only the contact patch is exempt.** A fingertip is meant to touch the object at its
contact. The samples of finger i's pieces whose ball reaches within the contact patch of
contact i, ``|s - p_i| < rho_s + a_i`` (``rho_s`` the sample's radius, ``a_i`` the fingertip's
patch radius), are not counted; every other sample is, including those of the distal link
and of a tip capsule next to the fingertip. Without the contact points, ``p_i`` is the point
of the object closest to fingertip i's centre. How deep a fingertip sphere itself sits in
the object is :func:`fingertip_clearances` (0 when it just touches).

The mesh must be in the object frame O of ``X_PO`` (for the body frame of
:mod:`planner.geometry.body`, use :func:`planner.geometry.body.mesh_in_body_frame`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import trimesh

from planner.cache import LRU
from planner.geometry.distance import closest_surface_points, signed_distance
from planner.geometry.mesh import ObjectMesh
from planner.hands.kinematics import forward_kinematics, joint_frames
from planner.hands.model import Capsule, Hand, Shape
from planner.hands.shapes import swept_samples
from planner.transforms import se3_inverse

__all__ = [
    "capsule_names",
    "fingertip_clearances",
    "in_collision",
    "link_clearances",
    "piece_names",
]


GROUP_CELLS = (0.048, 0.024, 0.012)
"""Cell sizes (m) of the finer levels of the sample hierarchy (:class:`_Groups`), coarse to
fine: a piece's samples are grouped by the cells of a grid in the piece's frame."""


@dataclass(frozen=True)
class _Groups:
    """One level of the sample hierarchy: a partition of the samples into groups, each within
    one piece. ``group`` (S,) is each sample's group; per group, ``reps`` (G,) its
    representative sample (the one nearest the group's centroid) and ``spread`` (G,) the
    largest ``|s - rep| + rho_s`` over its samples: since a signed distance is 1-Lipschitz,
    every clearance of the group is at least ``sd(rep) - spread``. ``order`` (S,) lists the
    samples group by group, group g from ``starts[g]``."""

    group: np.ndarray
    reps: np.ndarray
    spread: np.ndarray
    order: np.ndarray
    starts: np.ndarray

    def any(self, flags: np.ndarray) -> np.ndarray:
        """Whether any sample of each group is flagged: (n, S) bool to (n, G) bool."""
        return np.logical_or.reduceat(flags[:, self.order], self.starts, axis=1)


@dataclass(frozen=True)
class _Samples:
    """Swept-sphere samples of every piece: ``local`` points (S, 3) in their joint's moving
    frame, ``radius`` (S,), ``owner`` piece index (S,), ``starts`` (n_pieces,) the first sample
    of each piece, and per piece ``(finger, joint)`` (finger -1 for the palm). ``levels`` is
    a hierarchy of groups (:class:`_Groups`), coarse to fine: the pieces themselves, then
    the cells of :data:`GROUP_CELLS` within each piece."""

    local: np.ndarray
    radius: np.ndarray
    owner: np.ndarray
    starts: np.ndarray
    pieces: tuple[tuple[int, int], ...]
    levels: tuple[_Groups, ...]

    @cached_property
    def finger(self) -> np.ndarray:
        """The finger of each sample (-1: palm), (S,)."""
        return np.array([f for f, _ in self.pieces], dtype=int).reshape(-1)[self.owner]


def _all_capsules(hand: Hand) -> tuple[tuple[int, Capsule], ...]:
    palm = tuple((-1, c) for c in hand.palm_capsules)
    return palm + tuple((i, c) for i, f in enumerate(hand.fingers) for c in f.capsules)


def _parts(hand: Hand) -> Iterator[tuple[int, tuple[Capsule, ...], tuple[Shape, ...]]]:
    """``(finger, capsules, shapes)`` for the palm (finger -1), then each finger."""
    yield -1, hand.palm_capsules, hand.palm_shapes
    for i, f in enumerate(hand.fingers):
        yield i, f.capsules, f.shapes


def capsule_names(hand: Hand) -> list[str]:
    """Labels of the capsules: ``palm[j]`` and ``<finger>.<joint>[j]`` (the joint whose
    moving frame carries it), palm capsules first."""
    return [n for n, kind in _labels(hand) if kind == "capsule"]


def piece_names(hand: Hand) -> list[str]:
    """Labels of every collision piece, in the order of :func:`link_clearances`' last axis:
    per part (palm, then each finger) its capsules then its shapes, as ``palm[j]``,
    ``palm.box[j]``, ``<finger>.<joint>[j]``, ``<finger>.<joint>.mesh[j]``."""
    return [n for n, _ in _labels(hand)]


def _labels(hand: Hand) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    count: dict[str, int] = {}
    for i, capsules, shapes in _parts(hand):
        pieces: tuple[Capsule | Shape, ...] = (*capsules, *shapes)
        for piece in pieces:
            base = (
                "palm"
                if i < 0
                else f"{hand.fingers[i].name}.{hand.fingers[i].all_joints[piece.joint].name}"
            )
            kind = "capsule" if isinstance(piece, Capsule) else piece.kind
            base = base if kind == "capsule" else f"{base}.{kind}"
            out.append((f"{base}[{count.get(base, 0)}]", kind))
            count[base] = count.get(base, 0) + 1
    return out


def _samples(hand: Hand, spacing: float | None, shape_spacing: float | None = None) -> _Samples:
    """The hand's swept-sphere samples (:func:`_sampled`), kept per hand object and spacings
    (the last eight): a mesh link's surface grid costs tens of ms to
    build and every collision query of a plan asks for the same one."""
    key = (id(hand), spacing, shape_spacing)
    entry = _SAMPLE_CACHE.get(key)
    if entry is None or entry[0] is not hand:  # an id can be reused
        entry = _SAMPLE_CACHE.put(key, (hand, _sampled(hand, spacing, shape_spacing)))
    return entry[1]


_SAMPLE_CACHE: LRU[tuple] = LRU(8)
"""Sample sets of :func:`_samples` by (id(hand), spacings), each with its hand."""


def _sampled(hand: Hand, spacing: float | None, shape_spacing: float | None) -> _Samples:
    local: list[np.ndarray] = []
    radius: list[np.ndarray] = []
    owner: list[np.ndarray] = []
    starts: list[int] = []
    pieces: list[tuple[int, int]] = []
    for finger, capsules, shapes in _parts(hand):
        for _, joint, points, radii in swept_samples(capsules, shapes, spacing, shape_spacing):
            starts.append(sum(len(p) for p in local))
            owner.append(np.full(len(points), len(pieces)))
            pieces.append((finger, joint))
            local.append(points)
            radius.append(radii)
    if not pieces:  # a hand without collision geometry: nothing to sample
        empty = np.zeros(0, dtype=int)
        return _Samples(np.zeros((0, 3)), np.zeros(0), empty, empty, (), ())
    local_, radius_, owner_ = (np.concatenate(a) for a in (local, radius, owner))
    levels = [_groups(local_, radius_, owner_)]
    for cell in GROUP_CELLS:  # the cells of each piece, numbered piece after piece
        cells = np.floor(local_ / cell).astype(np.int64)
        keys = np.column_stack([owner_, cells])
        _, group = np.unique(keys, axis=0, return_inverse=True)
        levels.append(_groups(local_, radius_, group.ravel()))
    arrays = [local_, radius_, owner_, np.array(starts)]
    arrays += [a for level in levels for a in vars(level).values()]
    for a in arrays:  # shared by every caller (:func:`_samples`)
        a.flags.writeable = False
    return _Samples(local_, radius_, owner_, np.array(starts), tuple(pieces), tuple(levels))


def _groups(local: np.ndarray, radius: np.ndarray, group: np.ndarray) -> _Groups:
    """The level of the hierarchy whose groups are given, ``group`` (S,) in 0..G-1 (points of
    one group in one frame)."""
    order = np.argsort(group, kind="stable")
    starts = np.flatnonzero(np.r_[True, np.diff(group[order]) != 0])
    reps, spread = [], []
    for members in np.split(order, starts[1:]):
        points = local[members]
        rep = int(np.argmin(np.linalg.norm(points - points.mean(axis=0), axis=1)))
        reps.append(members[rep])
        spread.append(float(np.max(np.linalg.norm(points - points[rep], axis=1) + radius[members])))
    return _Groups(group, np.array(reps), np.array(spread), order, starts)


def _sample_points(hand: Hand, q: np.ndarray, samples: _Samples) -> np.ndarray:
    """Sample points in the palm frame, (..., S, 3): each piece's local samples moved by its
    frame (one batched matrix product per piece; a piece's samples are contiguous)."""
    frames = joint_frames(hand, q)
    batch = q.shape[:-1]
    out = np.empty((*batch, len(samples.local), 3))
    ends = [*samples.starts[1:], len(samples.local)]
    for (finger, joint), start, end in zip(samples.pieces, samples.starts, ends, strict=True):
        local = samples.local[start:end]
        if finger < 0:  # the palm's samples are in the palm frame already
            out[..., start:end, :] = local
            continue
        X = frames[finger][..., joint, :, :]
        out[..., start:end, :] = local @ np.swapaxes(X[..., :3, :3], -1, -2) + X[..., None, :3, 3]
    return out


def _contacts_P(hand: Hand, q: np.ndarray, mesh: trimesh.Trimesh, X_PO: np.ndarray,
                contacts_O: np.ndarray | None) -> np.ndarray:  # fmt: skip
    """Contact points (..., k, 3) in the palm frame: the given ones, else the object's points
    closest to each fingertip centre."""
    X_PO = np.broadcast_to(X_PO, (*q.shape[:-1], 4, 4))
    if contacts_O is None:
        centres_P = forward_kinematics(hand, q)[..., :3, 3]
        X_OP = se3_inverse(X_PO)
        centres_O = np.einsum("...ij,...kj->...ki", X_OP[..., :3, :3], centres_P)
        centres_O = centres_O + X_OP[..., None, :3, 3]
        contacts_O, _, _ = closest_surface_points(mesh, centres_O.reshape(-1, 3))
        contacts_O = contacts_O.reshape(centres_O.shape)
    contacts_O = np.broadcast_to(
        np.asarray(contacts_O, dtype=float), (*q.shape[:-1], len(hand.fingers), 3)
    )
    return np.einsum("...ij,...kj->...ki", X_PO[..., :3, :3], contacts_O) + X_PO[..., None, :3, 3]


def _excluded(
    hand: Hand, points: np.ndarray, contacts_P: np.ndarray, samples: _Samples
) -> np.ndarray:
    """Samples whose ball reaches into their finger's contact patch (module docstring),
    (..., S) bool."""
    finger = samples.finger
    patches = np.array([f.fingertip.patch_radius for f in hand.fingers])
    reach = np.where(finger >= 0, samples.radius + patches[np.maximum(finger, 0)], -1.0)
    gap = points - contacts_P[..., np.maximum(finger, 0), :]
    return np.einsum("...i,...i->...", gap, gap) < reach * np.abs(reach)  # reach < 0: never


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
    contacts_O: Any = None,
    spacing: float | None = None,
    shape_spacing: float | None = None,
    cutoff: float | None = None,
    least: bool = False,
    decided_below: float | None = None,
) -> np.ndarray:
    """Clearance (m) of every collision piece of the links and the palm from the object.

    Parameters
    ----------
    hand : Hand
    q : array_like, shape (..., m)
    mesh : trimesh.Trimesh or ObjectMesh
        The object, in its frame O.
    X_PO : array_like, shape (4, 4) or (..., 4, 4)
        The object pose in the palm frame.
    contacts_O : array_like, shape (..., k, 3), optional
        The contact points in O, whose patches are exempt (module docstring); default the
        object's points closest to the fingertip centres.
    spacing, shape_spacing : float, optional
        Largest distance between capsule axis samples (m), default half of each capsule's
        radius, and between the other shapes' surface samples, default
        :data:`planner.hands.shapes.DEFAULT_SHAPE_SPACING`.
    cutoff : float, optional
        When given, samples whose distance to the object's bounding box already exceeds
        their radius plus ``cutoff``, and pieces whose lower bound (:class:`_Samples`) does,
        are not queried: their clearance is reported as a lower bound, at least ``cutoff``.
        For screening: which pieces come closer than ``cutoff`` is unchanged, and so is
        every clearance below it.
    least : bool
        Only the least clearance over the pieces is wanted (per posture): a piece whose
        lower bound exceeds the clearance of another piece's representative sample cannot
        hold it, so it is not queried and reports its lower bound. The least clearance is
        exact; the others are exact or lower bounds above it.
    decided_below : float, optional
        Only whether the least clearance is below this value matters (a screening): a
        posture where some piece's representative sample clears the object by less is
        decided and not queried further: its reported least clearance is then below
        ``decided_below`` but not exact. Other postures as without it.

    Returns
    -------
    clearance : ndarray, shape (..., n_pieces)
        Positive: free by that much; negative: penetrating. Order: :func:`piece_names`.
        ``+inf`` for a piece wholly inside its finger's contact patch.
    """
    q = np.asarray(q, dtype=float)
    X_PO = np.asarray(X_PO, dtype=float)
    batch = np.broadcast_shapes(q.shape[:-1], X_PO.shape[:-2])
    q = np.broadcast_to(q, (*batch, q.shape[-1]))
    samples = _samples(hand, spacing, shape_spacing)
    if samples.starts.size == 0:
        return np.zeros((*batch, 0))
    points_P = _sample_points(hand, q, samples)
    X_OP = np.broadcast_to(se3_inverse(X_PO), (*batch, 4, 4))
    points_O = points_P @ np.swapaxes(X_OP[..., :3, :3], -1, -2) + X_OP[..., None, :3, 3]
    tri = _trimesh(mesh)
    contacts_P = _contacts_P(hand, q, tri, X_PO, contacts_O)
    exempt = _excluded(hand, points_P, contacts_P, samples).reshape(-1, len(samples.local))
    flat = points_O.reshape(-1, 3)
    per_sample = _sample_clearances(tri, flat, exempt, samples, cutoff, least, decided_below)
    return np.minimum.reduceat(per_sample, samples.starts, axis=-1).reshape(*batch, -1)


def _sample_clearances(
    mesh: trimesh.Trimesh,
    flat: np.ndarray,
    exempt: np.ndarray,
    samples: _Samples,
    cutoff: float | None,
    least: bool,
    decided_below: float | None = None,
) -> np.ndarray:
    """Each sample's clearance (n, S) for n postures' sample points ``flat`` (n S, 3): exact
    where queried, a lower bound where :func:`link_clearances`'s ``cutoff`` or ``least``
    spared the query, ``+inf`` where ``exempt`` (n, S).

    The spared queries go down the hierarchy of :attr:`_Samples.levels`: at each level, the
    representative of every group with a sample still to decide is queried, which bounds the
    whole group (:class:`_Groups`); a group whose bound reaches ``cutoff``, or (``least``)
    exceeds the least clearance queried so far in its posture, is decided. With
    ``decided_below``, a posture where a queried sample clears the object by less is not
    queried further. The samples left are queried last."""
    n, count = exempt.shape
    radius = samples.radius
    points = flat.reshape(n, count, 3)
    need = ~exempt
    bound = np.full((n, count), -np.inf)
    distance = np.full((n, count), np.nan)  # the signed distances queried
    if cutoff is not None:  # the bounding box: farther than cutoff + rho_s spares a sample
        lo, hi = mesh.bounds
        gap = np.maximum(np.maximum(lo - flat, flat - hi), 0.0)
        reach = cutoff + radius
        spared = (reach >= 0) & (np.einsum("ij,ij->i", gap, gap).reshape(n, count) >= reach**2)
        need &= ~spared
        bound[spared] = cutoff  # a lower bound: the box distance minus rho_s is at least it
    if cutoff is not None or least or decided_below is not None:
        upper = np.full(n, np.inf)  # per posture, the least clearance is at most this
        for level in samples.levels:
            rows, group = np.nonzero(level.any(need))
            reps = level.reps[group]
            fresh = np.isnan(distance[rows, reps])
            distance[rows[fresh], reps[fresh]] = signed_distance(
                mesh, points[rows[fresh], reps[fresh]]
            )
            rep_distance = distance[rows, reps]
            clear = np.where(exempt[rows, reps], np.inf, rep_distance - radius[reps])
            np.minimum.at(upper, rows, clear)
            # less a nanometre, so that rounding never lifts a bound above its value
            group_bound = np.full((n, len(level.reps)), -np.inf)
            group_bound[rows, group] = rep_distance - level.spread[group] - 1e-9
            decided = np.zeros(group_bound.shape, dtype=bool)
            if cutoff is not None:
                decided |= group_bound >= cutoff
            if least:
                decided |= group_bound > upper[:, None]
            bound = np.maximum(bound, group_bound[:, level.group])
            need &= ~decided[:, level.group]
            need &= np.isnan(distance)
            if decided_below is not None:  # these postures' least clearance is below it
                need[upper < decided_below] = False
    rows, cols = np.nonzero(need)
    distance[rows, cols] = signed_distance(mesh, points[rows, cols])
    out = np.where(np.isnan(distance), bound, distance - radius)
    return np.where(exempt, np.inf, out)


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
    contacts_O: Any = None,
    spacing: float | None = None,
    tip_tolerance: float | None = None,
) -> np.ndarray:
    """Whether any link or palm piece comes closer to the object than ``clearance`` (m).

    The contact patches do not count (module docstring). With ``tip_tolerance`` (m), a
    fingertip sphere sitting deeper than that in the object counts too. Shapes and other
    parameters as :func:`link_clearances`; returns bool (...).
    """
    gaps = link_clearances(hand, q, mesh, X_PO, contacts_O=contacts_O, spacing=spacing)
    hit = np.any(gaps < clearance, axis=-1)
    if tip_tolerance is not None:
        hit = hit | np.any(fingertip_clearances(hand, q, mesh, X_PO) < -tip_tolerance, axis=-1)
    return hit
