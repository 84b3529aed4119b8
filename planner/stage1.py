r"""Stage 1 of the plan (docs/architecture.md#the-data-flow-of-a-plan): contact sets sampled on
the surface (antipodal-biased and weighted by the curvature-adjusted friction of Appendix A),
rejected unless in force closure with :math:`\mu_e`, inverse kinematics with the palm free
from a few start postures, collisions with the object and of the hand with itself dropped,
every survivor scored in batch (:func:`planner.scoring.score_grasps`); or, with fixed
contacts, object poses along a constrained motion. The tools (sampling, closure, reach,
clearances) are in :mod:`planner.search`; :func:`planner.plan.plan` orchestrates.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg

from planner.errors import InputError
from planner.grasp_scores import closure_epsilon, effective_mu
from planner.hands.ik import solve_ik
from planner.hands.ik_palm_free import solve_ik_palm_free
from planner.hands.ik_solver import joint_limits
from planner.hands.kinematics import forward_kinematics
from planner.limits import MAX_LENGTH, check_array, check_grasp_size
from planner.options import ObjectMotion
from planner.posture_sampling import posture_contact_sets
from planner.problem import Problem, check_motion
from planner.scoring import friction_at, score_grasps, self_penetration
from planner.search import (
    HandGeometry,
    StageCounts,
    approach_poses,
    hand_geometry,
    off_pad,
    posture_clearances,
    reachable_distances,
    sample_contact_sets,
)
from planner.tolerances import IK_TOL, SELF_TOLERANCE, TIP_TOLERANCE

__all__ = [
    "BATCH",
    "ENOUGH_SURVIVORS",
    "IK_ITERATIONS",
    "OUTCOMES",
    "POSTURE_SHARE",
    "STAGE1_ROUNDS",
    "START_POSTURES",
    "VERIFY_POOL",
    "Candidates",
    "stage1_fixed",
    "stage1_mesh",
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
POSTURE_SHARE = (0.0625, 0.9375)
"""Least and largest share of stage 1's contact sets drawn by the posture-first sampler
(:meth:`_Batcher.posture_share`); the first batch is split evenly, later ones go whole to one
sampler (:meth:`_Batcher.placed`)."""
VERIFY_POOL = 12
"""With ``verify``: the best ranked grasps tried in MuJoCo, at most, before the plan says
that none holds."""
STAGE1_ROUNDS = 4
"""With a mesh, stage 1 samples up to this many rounds of ``candidates`` contact sets while
none has survived (with ``verify``: fewer than :data:`VERIFY_POOL`, the grasps physics may
need to try): small or intricate objects (clamps, a chain, Lego bricks) often need more
than one round. Whether another round runs depends on what was found, never on the clock
(the time budget still ends the search, flagged as ``budget_exhausted``)."""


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


def timed(timings: dict, key: str, start: float) -> float:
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
            if self_penetration(problem.hand, q[b]) > SELF_TOLERANCE:
                free[b] = False
                outcome[b] = OUTCOMES.index("self_collision")
    t = timed(timings, "collision", t)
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
    timed(timings, "score", t)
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


@dataclass
class _Batcher:
    """What every stage-1 batch on a mesh shares: the sampler's hand geometry and weights,
    the start postures, and per sampler (contact-first, posture-first) the sets drawn, the
    IK problems tried and the survivors they gave (:meth:`placed`)."""

    problem: Problem
    geometry: HandGeometry
    weights: np.ndarray
    start_postures: dict[float, tuple[np.ndarray, np.ndarray]]
    same_tips: bool
    tried: list[int] = field(default_factory=lambda: [0, 0])
    survived: list[int] = field(default_factory=lambda: [0, 0])
    given: list[int] = field(default_factory=lambda: [0, 0])

    @classmethod
    def of(cls, problem: Problem) -> _Batcher:
        hand, model, opts = problem.hand, problem.model, problem.options
        assert model is not None  # stage 1 on a mesh
        k = len(hand.fingers)
        _, g_pool = effective_mu(
            model, hand, np.arange(len(model))[:, None].repeat(k, 1), 1.0, True
        )
        weights = g_pool.mean(axis=1) if opts.curvature else np.ones(len(model))
        lo, hi = joint_limits(hand)
        start_postures = {}
        for curl, _ in START_POSTURES:
            q0 = lo + curl * (hi - lo)
            start_postures[curl] = (q0, forward_kinematics(hand, q0)[:, :3, 3])
        same_tips = len({f.fingertip for f in hand.fingers}) == 1
        return cls(
            problem, hand_geometry(hand), np.maximum(weights, 1e-6), start_postures, same_tips
        )

    def posture_share(self) -> float:
        """The share of the sets the posture-first sampler should draw: in proportion to each
        sampler's survivors per IK problem so far (one more survivor in eight more problems
        than seen, so that a sampler with none yet still gets a share), within
        :data:`POSTURE_SHARE`; 0 for planar hands or a single finger."""
        if self.problem.planar or len(self.problem.hand.fingers) < 2:
            return 0.0
        rate = [(s + 1) / (t + 8) for s, t in zip(self.survived, self.tried, strict=True)]
        return float(np.clip(rate[1] / (rate[0] + rate[1]), *POSTURE_SHARE))

    def placed(self, size: int) -> int:
        """How many of the next batch of ``size`` sets the posture-first sampler draws: half
        of the first batch (each sampler's first evidence), then whole batches, to whichever
        sampler has drawn less than its share (:meth:`posture_share`) of the sets so far,
        so that a batch's inverse kinematics runs for one sampler only."""
        share = self.posture_share()
        if share == 0.0:
            placed = 0
        elif sum(self.given) == 0:
            placed = size // 2
        else:
            placed = size if self.given[1] < share * sum(self.given) else 0
        self.given[0] += size - placed
        self.given[1] += placed
        return placed

    def tally(self, sampler: int, tried: int, survived: int) -> None:
        self.tried[sampler] += tried
        self.survived[sampler] += survived


def stage1_mesh(
    problem: Problem,
    deadline: float,
    counts: StageCounts,
    timings: dict[str, float],
    rng: np.random.Generator,
    report: Callable[[str, int, int], None],
) -> tuple[Candidates, str | None]:
    """Stage 1 with sampled contacts and the palm free; ``report`` is told the contact sets
    sampled of those planned after each batch. Each batch's sets come from the contact-first
    sampler (:func:`planner.search.sample_contact_sets`, IK from :data:`START_POSTURES`) and
    the posture-first one (:func:`planner.posture_sampling.posture_contact_sets`, IK from
    the posture that made the set), shared by :meth:`_Batcher.placed`."""
    hand, model, opts = problem.hand, problem.model, problem.options
    assert model is not None  # stage 1 on a mesh
    batcher = _Batcher.of(problem)
    found = Candidates.empty(len(hand.fingers), hand.dof, 3)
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
        size = min(BATCH, remaining)
        remaining -= size
        placed = batcher.placed(size)
        found = _posture_batch(batcher, placed, found, counts, timings, rng)
        found = _contact_batch(batcher, size - placed, found, counts, timings, rng, batch_index)
        batch_index += 1
    if found.faces is not None and len(found.faces):
        found.faces = model.faces[found.faces]
    return found, cut


def _closed(
    batcher: _Batcher, idx: np.ndarray, counts: StageCounts, timings: dict[str, float]
) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """The contact sets ``idx`` (S, k) that the fingertips can reach and that are in force
    closure with mu_e: their rows, and (idx, points, normals, mu, mu_t, eps) of those."""
    problem, model, geometry = batcher.problem, batcher.problem.model, batcher.geometry
    assert model is not None  # stage 1 on a mesh
    t = time.perf_counter()
    counts.tried += len(idx)
    points, normals = model.points[idx], model.normals[idx]
    reach = reachable_distances(geometry, points, normals)
    counts.unreachable += int((~reach).sum())
    rows = np.flatnonzero(reach)
    idx, points, normals = idx[rows], points[rows], normals[rows]
    t = timed(timings, "sample", t)
    mu, g = effective_mu(model, problem.hand, idx, problem.mu0, problem.options.curvature)
    mu_t = g * problem.mu_torsion0
    # with identical fingertips a set's closure does not depend on the finger order
    key = np.sort(idx, axis=1) if batcher.same_tips else idx
    _, first, back = np.unique(key, axis=0, return_index=True, return_inverse=True)
    eps = closure_epsilon(
        points[first],
        normals[first],
        problem.contact_model,
        mu[first],
        mu_t[first],
        problem.options.cone_edges,
        problem.torque_scale,
    )[back.ravel()]
    closed = eps > 0
    counts.not_closure += int((~closed).sum())
    timed(timings, "closure", t)
    return rows[closed], tuple(a[closed] for a in (idx, points, normals, mu, mu_t, eps))


def _attempt(
    batcher: _Batcher,
    closed: tuple[np.ndarray, ...],
    rows: np.ndarray,
    X0: np.ndarray,
    q0: np.ndarray,
    timings: dict[str, float],
    seed: int = 0,
) -> tuple[Candidates, np.ndarray, np.ndarray]:
    """Inverse kinematics of the closed sets ``rows`` (of :func:`_closed`'s arrays) from the
    object poses X0 (len(rows), 4, 4) and postures q0 ((m,) or (len(rows), m)), then the
    collision filter and the scores (:func:`_surviving`): the survivors, the rows the IK
    solved and each one's outcome (an index into :data:`OUTCOMES`)."""
    idx, points, normals, mu, mu_t, eps = closed
    t = time.perf_counter()
    ik = solve_ik_palm_free(
        batcher.problem.hand,
        points[rows],
        normals[rows],
        X_PO0=X0,
        q0=q0,
        tol=IK_TOL,
        max_iter=IK_ITERATIONS,
        restarts=0,
        seed=seed,
    )
    ok = ik.success
    solved = rows[ok]
    timed(timings, "ik", t)
    survivors, outcome = _surviving(
        batcher.problem, points[solved], normals[solved], idx[solved], ik.q[ok], ik.X_PO[ok],
        mu[solved], mu_t[solved], eps[solved], timings,
    )  # fmt: skip
    return survivors, solved, outcome


def _posture_batch(
    batcher: _Batcher,
    size: int,
    found: Candidates,
    counts: StageCounts,
    timings: dict[str, float],
    rng: np.random.Generator,
) -> Candidates:
    """``size`` posture-first sets, each tried once, from the posture that made it."""
    if size == 0:
        return found
    problem, model = batcher.problem, batcher.problem.model
    assert model is not None  # stage 1 on a mesh
    t = time.perf_counter()
    sets, q0, X0 = posture_contact_sets(model, problem.hand, batcher.geometry, size,
                                        batcher.weights, rng)  # fmt: skip
    # a draw the hand cannot close across (posture_contact_sets) is an unreachable set
    counts.sampled += size
    counts.tried += size - len(sets)
    counts.unreachable += size - len(sets)
    timed(timings, "sample", t)
    rows, closed = _closed(batcher, sets, counts, timings)
    if len(rows) == 0:
        return found
    survivors, solved, outcome = _attempt(batcher, closed, np.arange(len(rows)), X0[rows],
                                          q0[rows], timings)  # fmt: skip
    furthest = np.zeros(len(rows), dtype=int)  # 0: the IK did not succeed
    furthest[solved] = outcome
    _count_outcomes(counts, furthest)
    batcher.tally(1, len(rows), len(survivors.pm))
    return found.extend(survivors)


def _contact_batch(
    batcher: _Batcher,
    size: int,
    found: Candidates,
    counts: StageCounts,
    timings: dict[str, float],
    rng: np.random.Generator,
    batch_index: int,
) -> Candidates:
    """``size`` contact-first sets, each tried from the start postures in turn until one
    survives."""
    if size == 0:
        return found
    problem, model, geometry = batcher.problem, batcher.problem.model, batcher.geometry
    assert model is not None  # stage 1 on a mesh
    t = time.perf_counter()
    sets = sample_contact_sets(model, geometry, size, batcher.weights, rng)
    counts.sampled += len(sets)
    unique = np.ones(sets.shape[:2], dtype=bool)
    unique[:, 1] = np.any(sets[:, 0] != sets[:, 1], axis=-1)
    timed(timings, "sample", t)
    _, closed = _closed(batcher, sets[unique], counts, timings)
    points, normals = closed[1], closed[2]
    if len(points) == 0:
        return found
    centres = points + geometry.radii[:, None] * normals
    open_sets = np.arange(len(points))
    # each assignment counted once, by the furthest check any start posture reached
    furthest = np.zeros(len(points), dtype=int)  # 0: no start posture's IK succeeded
    for a, (curl, angle) in enumerate(START_POSTURES):
        if open_sets.size == 0 or (a >= 4 and len(found.pm) >= ENOUGH_SURVIVORS):
            break
        q0, rest = batcher.start_postures[curl]
        X0 = approach_poses(
            replace(geometry, rest_tips=rest), centres[open_sets], np.array([angle])
        )
        seed = problem.options.seed + batch_index
        survivors, rows, outcome = _attempt(batcher, closed, open_sets, X0[:, 0], q0, timings, seed)
        furthest[rows] = np.maximum(furthest[rows], outcome)
        batcher.tally(0, len(open_sets), len(survivors.pm))
        found = found.extend(survivors)
        done = np.zeros(len(points), dtype=bool)
        done[rows[survivors.kept]] = True
        open_sets = open_sets[~done[open_sets]]
    _count_outcomes(counts, furthest)
    return found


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


def stage1_fixed(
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
    mu, mu_t, _, _ = friction_at(problem, points, faces)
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
    t = timed(timings, "ik", t)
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
