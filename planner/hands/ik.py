r"""Inverse kinematics: joint angles that put every fingertip surface on its contact.

Fingertip i is a sphere of radius :math:`r_i` centred at the fingertip frame's origin. To
touch contact point :math:`p_i` with outward object normal :math:`n_i` (both in the object
frame O), its centre must be at :math:`c_i = p_i + r_i n_i`; then the sphere's surface point
closest to the object is :math:`p_i` and the sphere's normal there is :math:`-n_i`. The
residual of finger i is :math:`|X_{PO} c_i - p_{PT_i}(\theta_i)|` (m), the distance between
where the centre must be and where it is; it is also the distance between the contact and
the fingertip surface point along :math:`-n_i`.

Method: damped least squares (Levenberg-Marquardt) with per-sample adaptive damping,
projected onto the joint limits after each step, batched over every problem and every
restart in one numpy pass per iteration.

- Fixed object pose (:func:`solve_ik`): the fingers are independent, so each finger is
  solved on its own 3 x m_i problem, except that fingers tied by a coupling across fingers
  (a joint of one mimics a joint of another) are solved together, one 3g x n problem for the
  g fingers and the n joint variables of the group; a first round starts every problem at
  ``q0`` (default the middle of the joint ranges), a second round restarts only the
  (problem, group) pairs that failed, from ``restarts`` postures at once (a Latin
  hypercube over the joint ranges), keeping the best, and a third round does the same with
  four times as many.
  Targets outside a finger's reach ball (its first joint's origin, radius the sum of the
  later link offsets) are not restarted: no posture reaches them.
- Free palm (:func:`solve_ik_palm_free`): the object pose X_PO is optimised with the joints,
  on SE(3) (planar hands: SE(2)), the step :math:`\xi = (v, \omega)` a body twist of the
  object applied as :math:`X_{PO} \leftarrow X_{PO}\,(\exp\hat\omega, v)`; the 3k x (m + 6)
  problem couples all fingers.

Whatever the solver did, the result is checked afresh from the returned joints (and pose):
``success`` is true only when every residual is below ``tol`` and every joint within its
limits, so an unreached posture is never reported as a success. Pads are treated like sphere
fingertips of radius 0 (the pad's centre on the contact); pad orientation is not constrained.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.hands.jacobians import tip_palm_jacobians, tip_point_jacobian
from planner.hands.kinematics import finger_columns, finger_slices, forward_kinematics
from planner.hands.model import Finger, Hand, Joint
from planner.transforms import rotation_about, skew

__all__ = [
    "IKResult",
    "fingertip_targets",
    "joint_limits",
    "solve_ik",
    "solve_ik_palm_free",
]

_GOAL = 0.05
"""The solver iterates until residuals fall below ``_GOAL * tol`` (a margin under tol)."""
_LAMBDA0, _LAMBDA_MIN, _LAMBDA_MAX = 1e-3, 1e-14, 1e4
"""Initial, smallest and largest damping, relative to the squared reach of the hand."""
_STALL = 1e-6
"""A sample whose accepted step lowers its cost by less than this fraction has stalled (a
local minimum above the goal): it stops."""
_PLANAR_TWIST = (0, 1, 5)
PAD_GOAL = 0.8
"""With the palm free, a fingertip with a usable side is turned until the direction to its
contact lies within this share of its ``pad_cone`` of the pad direction."""
PAD_WEIGHT = 0.02
"""Metres per unit of pad misalignment in the palm-free least squares (the pad rows weigh
like a 2 cm position error per radian, roughly)."""
_LAST_ROUND = 4
"""The third round, for what two rounds left unsolved, tries this many times ``restarts``."""


@dataclass(frozen=True)
class IKResult:
    """The result of :func:`solve_ik` or :func:`solve_ik_palm_free`.

    Attributes
    ----------
    q : ndarray, shape (..., m)
        Joint values, always within the limits (they are projected onto them).
    success : ndarray of bool, shape (...)
        Every residual below ``tol`` and every joint within its limits.
    residuals : ndarray, shape (..., k)
        Distance (m) from each fingertip centre to where it must be, recomputed from ``q``
        (and ``X_PO``) by forward kinematics.
    X_PO : ndarray, shape (..., 4, 4)
        The object pose in the palm: as given (fixed pose) or as solved (free palm).
    tol : float
    """

    q: np.ndarray
    success: np.ndarray
    residuals: np.ndarray
    X_PO: np.ndarray
    tol: float


# --------------------------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------------------------


def _couplings(hand: Hand) -> Iterator[tuple[Finger, Joint, int, float, float]]:
    """Every coupled joint of the hand: ``(finger, joint, column of q, multiplier, offset)``,
    the column that of its leader (:attr:`Hand.finger_columns`)."""
    for finger, cols in zip(hand.fingers, finger_columns(hand), strict=True):
        index = np.arange(hand.dof)[cols]
        for joint, column in zip(finger.all_joints, finger.all_columns, strict=True):
            if joint.mimic is not None and column is not None:
                yield finger, joint, int(index[column[0]]), column[1], column[2]


def joint_limits(hand: Hand) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits (m,) of the joint variables, in ``hand.joint_names`` order.

    A joint that others are coupled to (:class:`~planner.hands.model.Mimic`), on its finger
    or on another, keeps only the values for which every coupled joint is within its own
    limits too.

    Raises
    ------
    InputError
        When no value of an actuated joint keeps its coupled joints within their limits.
    """
    actuated = [j for f in hand.fingers for j in f.moving_joints]
    lo = np.array([j.lower for j in actuated], float)
    hi = np.array([j.upper for j in actuated], float)
    for finger, joint, col, a, b in _couplings(hand):
        ends = sorted(((joint.lower - b) / a, (joint.upper - b) / a)) if a else None
        if ends is None and not joint.lower <= b <= joint.upper:
            ends = [np.inf, -np.inf]
        if ends is not None:
            lo[col], hi[col] = max(lo[col], ends[0]), min(hi[col], ends[1])
        if lo[col] > hi[col]:
            raise InputError(
                f"finger {finger.name!r}: no value of joint {actuated[col].name!r} keeps its "
                f"coupled joint {joint.name!r} within [{joint.lower:g}, {joint.upper:g}]"
            )
    return lo, hi


def _coupled_columns(hand: Hand) -> np.ndarray:
    """Whether each joint variable (m,) drives a coupled joint."""
    driving = np.zeros(hand.dof, bool)
    for _, _, col, _, _ in _couplings(hand):
        driving[col] = True
    return driving


def _groups(hand: Hand) -> list[tuple[list[int], np.ndarray | slice]]:
    """The fingers tied by couplings across fingers, solved together with the palm fixed:
    per group, its fingers (in order) and the columns of q of their variables (a slice for a
    finger that is on its own)."""
    slices = finger_slices(hand)
    owner = np.concatenate([np.full(s.stop - s.start, i) for i, s in enumerate(slices)])
    parent = list(range(len(hand.fingers)))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i, cols in enumerate(finger_columns(hand)):
        for col in np.arange(hand.dof)[cols]:
            parent[root(int(owner[col]))] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(hand.fingers)):
        groups.setdefault(root(i), []).append(i)
    out: list[tuple[list[int], slice | np.ndarray]] = []
    for fingers in sorted(groups.values()):
        if len(fingers) == 1:
            out.append((fingers, slices[fingers[0]]))
        else:
            columns = np.concatenate([np.arange(hand.dof)[slices[i]] for i in fingers])
            out.append((fingers, columns))
    return out


def _pose(X: Any, planar: bool) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.shape[-2:] == (3, 3):  # SE(2) for planar hands
        out = np.zeros((*X.shape[:-2], 4, 4))
        out[..., :2, :2], out[..., :2, 3], out[..., 2, 2], out[..., 3, 3] = (
            X[..., :2, :2],
            X[..., :2, 2],
            1.0,
            1.0,
        )
        X = out
    if X.shape[-2:] != (4, 4):
        raise InputError(f"X_PO: expected shape (..., 4, 4) (planar: (..., 3, 3)), got {X.shape}")
    return X


def _points(values: Any, name: str, hand: Hand) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    k = len(hand.fingers)
    if hand.planar and v.shape[-1:] == (2,):
        v = np.concatenate([v, np.zeros((*v.shape[:-1], 1))], axis=-1)
    if v.ndim < 2 or v.shape[-2:] != (k, 3):
        raise InputError(f"{name}: expected shape (..., {k}, 3), one per finger, got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{name}: values must be finite")
    return v


def _object_targets(hand: Hand, contact_points_O: Any, contact_normals_O: Any) -> np.ndarray:
    """Sphere-centre targets :math:`c_i = p_i + r_i n_i` in the object frame, (..., k, 3)."""
    p = _points(contact_points_O, "contact_points_O", hand)
    n = _points(contact_normals_O, "contact_normals_O", hand)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise InputError("contact_normals_O: every normal must be non-zero")
    radii = np.array([f.fingertip.radius for f in hand.fingers])[:, None]
    return p + radii * n / norm


def _apply(X: np.ndarray, c: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...kj->...ki", X[..., :3, :3], c) + X[..., None, :3, 3]


def fingertip_targets(
    hand: Hand, X_PO: Any, contact_points_O: Any, contact_normals_O: Any
) -> np.ndarray:
    """Where each fingertip centre must be, in the palm: :math:`X_{PO}(p_i + r_i n_i)`.

    Parameters
    ----------
    X_PO : array_like, shape (..., 4, 4) (planar: also (..., 3, 3))
    contact_points_O, contact_normals_O : array_like, shape (..., k, 3) (planar: (..., k, 2))
        Contact points and outward normals (need not be unit) in the object frame.

    Returns
    -------
    c_P : ndarray, shape (..., k, 3)
    """
    c = _object_targets(hand, contact_points_O, contact_normals_O)
    return _apply(_pose(X_PO, hand.planar), c)


def _reach(hand: Hand) -> float:
    """A length scale of the hand: the longest chain of origin offsets (for the damping)."""
    lengths = [
        sum(np.linalg.norm(j.origin[:3, 3]) for j in f.joints) + np.linalg.norm(f.tip[:3, 3])
        for f in hand.fingers
    ]
    return max(max(lengths), 1e-3)


def _reach_ball(finger: Finger) -> tuple[np.ndarray, float]:
    """A ball (centre in the palm, radius) that holds every fingertip position of the finger.

    The centre is the first moving joint's origin (fixed in the palm); the radius adds the
    later origin offsets, the tip offset and every prismatic joint's largest travel.
    """
    X, first = np.eye(4), None
    radius = float(np.linalg.norm(finger.tip[:3, 3]))
    for joint in finger.joints:
        if first is None:
            X = X @ joint.origin
            if joint.type != "fixed":
                first = X[:3, 3].copy()
        else:
            radius += float(np.linalg.norm(joint.origin[:3, 3]))
        if joint.type == "prismatic":
            radius += max(abs(joint.lower), abs(joint.upper))
    return (X[:3, 3] if first is None else first), radius


def _out_of_reach(finger: Finger, targets: np.ndarray) -> np.ndarray:
    """Targets (B, 3) that no posture of the finger reaches (outside its reach ball)."""
    centre, radius = _reach_ball(finger)
    return np.linalg.norm(targets - centre, axis=-1) > radius * (1 + 1e-9) + 1e-12


def _initial_q(hand: Hand, q0: Any, batch: tuple[int, ...]) -> np.ndarray:
    lower, upper = joint_limits(hand)
    if q0 is None:
        lo, hi = np.maximum(lower, -np.pi), np.minimum(upper, np.pi)
        return np.broadcast_to(0.5 * (lo + hi), (*batch, hand.dof)).copy()
    q0 = np.asarray(q0, dtype=float)
    if q0.shape[-1:] != (hand.dof,):
        raise InputError(f"q0: expected shape (..., {hand.dof}), got {q0.shape}")
    return np.clip(np.broadcast_to(q0, (*batch, hand.dof)), lower, upper).copy()


def _random_q(
    hand: Hand, rng: np.random.Generator, n: int, restarts: int, cols: slice | np.ndarray
) -> np.ndarray:
    """Restart postures (n * restarts, m_c): for each of the n problems, a Latin hypercube of
    ``restarts`` samples over the joint ranges (each joint's range cut into ``restarts``
    strata, one sample in each), so that narrow parts of every range are tried."""
    lower, upper = joint_limits(hand)
    lo, hi = np.maximum(lower[cols], -np.pi), np.minimum(upper[cols], np.pi)
    strata = np.argsort(rng.random((n, restarts, lo.size)), axis=1)
    u = (strata + rng.random((n, restarts, lo.size))) / restarts
    return (lo + u * (hi - lo)).reshape(n * restarts, lo.size)


# --------------------------------------------------------------------------------------------
# the batched Levenberg-Marquardt loop
# --------------------------------------------------------------------------------------------

Residual = Callable[[dict], tuple[np.ndarray, np.ndarray]]
Update = Callable[[dict, np.ndarray], dict]
Limits = Callable[[dict], tuple[np.ndarray, np.ndarray]]


class _Bounds:
    """Joint limits of some columns of q: projection, with full-turn revolute joints (range
    of at least 2 pi) wrapped into their range instead of clipped; and the at-limit masks."""

    def __init__(self, hand: Hand, cols: slice | np.ndarray):
        actuated = [j for f in hand.fingers for j in f.moving_joints]
        joints = [actuated[c] for c in np.arange(hand.dof)[cols]]
        lower, upper = joint_limits(hand)
        self.lower, self.upper = lower[cols], upper[cols]
        self.wrap = (
            np.array(
                [j.type == "revolute" and j.upper - j.lower >= 2 * np.pi for j in joints], bool
            )
            & ~_coupled_columns(hand)[cols]
        )

    def project(self, q: np.ndarray) -> np.ndarray:
        wrapped = self.lower + np.mod(q - self.lower, 2 * np.pi)
        return np.where(self.wrap, wrapped, np.clip(q, self.lower, self.upper))

    def at_limits(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (q <= self.lower) & ~self.wrap, (q >= self.upper) & ~self.wrap


def _levenberg_marquardt(
    state: dict,
    residual: Residual,
    update: Update,
    limits: Limits,
    goal: float,
    scale: float,
    max_iter: int,
) -> dict:
    r"""Minimise :math:`|e(z)|^2` for a batch: :math:`\Delta z = -J^T (J J^T + \lambda I)^{-1} e`.

    ``state`` maps names to arrays with the batch on axis 0; ``residual(state)`` returns
    ``e`` (B, r) and its Jacobian (B, r, n); ``update(state, dz)`` the stepped variables (the
    other entries of ``state`` are constants, such as the targets). A step
    is kept when it lowers the cost (then lambda shrinks), else lambda grows. A sample stops
    when its residual, taken per 3-vector, is below ``goal``, when lambda exceeds its maximum,
    or when an accepted step lowers its cost by less than the fraction ``_STALL``.
    Lambda is relative to ``scale``, the squared length scale of the hand. Bounds: ``limits(
    state)`` says which variables sit at their lower or upper limit (B, n) each; a step that
    would push such a variable outwards is recomputed without it (an active set), so that the
    others move along the boundary instead of being cut off by the projection.
    """
    e, J = residual(state)
    cost = np.einsum("br,br->b", e, e)
    lam = np.full(len(cost), _LAMBDA0 * scale)
    active = np.flatnonzero(_worst(e) >= goal)
    eye = np.eye(e.shape[1])
    for _ in range(max_iter):
        if active.size == 0:
            break
        e_a, J_a, lam_a = e[active], J[active], lam[active]
        sub = {k: v[active] for k, v in state.items()}
        dz = _damped_step(J_a, e_a, lam_a, eye)
        at_lower, at_upper = limits(sub)
        blocked = (at_lower & (dz < 0)) | (at_upper & (dz > 0))
        rows = np.flatnonzero(blocked.any(axis=1))
        if rows.size:
            J_free = J_a[rows] * ~blocked[rows, None, :]
            dz[rows] = _damped_step(J_free, e_a[rows], lam_a[rows], eye)
        stepped = update(sub, dz)
        e_c, J_c = residual({**sub, **stepped})
        cost_c = np.einsum("br,br->b", e_c, e_c)
        better = cost_c < cost[active]
        stalled = better & (cost[active] - cost_c < _STALL * cost[active])
        kept = active[better]
        for key, value in stepped.items():
            state[key][kept] = value[better]
        e[kept], J[kept], cost[kept] = e_c[better], J_c[better], cost_c[better]
        lam_a = np.where(better, np.maximum(0.3 * lam_a, _LAMBDA_MIN * scale), 10 * lam_a)
        lam[active] = lam_a
        done = (_worst(e[active]) < goal) | (lam_a > _LAMBDA_MAX * scale) | stalled
        active = active[~done]
    return state


def _damped_step(J: np.ndarray, e: np.ndarray, lam: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """The damped least-squares step ``-J^T (J J^T + lam I)^-1 e``, (b, n)."""
    A = J @ np.swapaxes(J, 1, 2) + lam[:, None, None] * eye
    return -np.einsum("bri,br->bi", J, np.linalg.solve(A, e[..., None])[..., 0])


def _worst(e: np.ndarray) -> np.ndarray:
    """Largest norm of the 3-vectors of each residual row (B, 3k) -> (B,)."""
    return np.linalg.norm(e.reshape(len(e), -1, 3), axis=-1).max(axis=-1)


# --------------------------------------------------------------------------------------------
# fixed object pose
# --------------------------------------------------------------------------------------------


def _locations(hand: Hand, fingers: list[int], cols: slice | np.ndarray) -> list:
    """Per finger of a group, where its variables are among the group's columns ``cols``
    (all of them, ``slice(None)``, for a finger on its own)."""
    if len(fingers) == 1 and isinstance(cols, slice):
        return [slice(None)]
    position = {int(c): p for p, c in enumerate(np.arange(hand.dof)[cols])}
    return [
        np.array([position[int(c)] for c in np.arange(hand.dof)[finger_columns(hand)[i]]])
        for i in fingers
    ]


def _solve_group(
    hand: Hand,
    group: tuple[list[int], slice | np.ndarray],
    targets: np.ndarray,
    q_start: np.ndarray,
    goal: float,
    max_iter: int,
) -> np.ndarray:
    """Damped least squares for a group of fingers (:func:`_groups`): targets (B, g, 3),
    starts (B, n) of the group's columns -> q (B, n)."""
    fingers, cols = group
    bounds, where = _Bounds(hand, cols), _locations(hand, fingers, cols)

    def residual(s: dict) -> tuple[np.ndarray, np.ndarray]:
        e = np.zeros((len(s["q"]), 3 * len(fingers)))
        J = np.zeros((*e.shape, s["q"].shape[1]))
        for j, (i, loc) in enumerate(zip(fingers, where, strict=True)):
            p, J_p = tip_point_jacobian(hand.fingers[i], s["q"][:, loc])
            e[:, 3 * j : 3 * j + 3] = s["t"][:, j] - p
            J[:, 3 * j : 3 * j + 3, loc] = -J_p
        return e, J

    def update(s: dict, dz: np.ndarray) -> dict:
        return {"q": bounds.project(s["q"] + dz)}

    def limits(s: dict) -> tuple[np.ndarray, np.ndarray]:
        return bounds.at_limits(s["q"])

    state = {"q": q_start.copy(), "t": targets}
    scale = _reach(hand) ** 2
    return _levenberg_marquardt(state, residual, update, limits, goal, scale, max_iter)["q"]


def _restarted_group(
    hand: Hand,
    group: tuple[list[int], slice | np.ndarray],
    targets: np.ndarray,
    q_now: np.ndarray,
    restarts: int,
    rng: np.random.Generator,
    goal: float,
    max_iter: int,
) -> np.ndarray:
    """A group from ``restarts`` Latin-hypercube postures per problem; keep the best of
    those and ``q_now``. targets (b, g, 3), q_now (b, n) -> (b, n)."""
    b = len(targets)
    starts = _random_q(hand, rng, b, restarts, group[1])
    repeated = np.repeat(targets, restarts, axis=0)
    tried = _solve_group(hand, group, repeated, starts, goal, max_iter).reshape(b, restarts, -1)
    res = _group_residual(hand, group, tried.reshape(b * restarts, -1), repeated)
    best = np.argmin(res.reshape(b, restarts), axis=1)
    picked = tried[np.arange(b), best]
    better = res.reshape(b, restarts)[np.arange(b), best] < _group_residual(
        hand, group, q_now, targets
    )
    return np.where(better[:, None], picked, q_now)


def _group_residual(
    hand: Hand, group: tuple[list[int], slice | np.ndarray], q: np.ndarray, targets: np.ndarray
) -> np.ndarray:
    """The largest fingertip residual (B,) of a group at its columns' values q (B, n)."""
    fingers, cols = group
    out = None
    for j, (i, loc) in enumerate(zip(fingers, _locations(hand, fingers, cols), strict=True)):
        p, _ = tip_point_jacobian(hand.fingers[i], q[:, loc])
        r = np.linalg.norm(targets[:, j] - p, axis=-1)
        out = r if out is None else np.maximum(out, r)
    assert out is not None  # a group has at least one finger
    return out


def solve_ik(
    hand: Hand,
    X_PO: Any,
    contact_points_O: Any,
    contact_normals_O: Any,
    *,
    q0: Any = None,
    tol: float = 1e-6,
    max_iter: int = 50,
    restarts: int = 16,
    seed: int | None = 0,
) -> IKResult:
    """Joint angles putting each fingertip surface on its contact, the object pose fixed.

    Parameters
    ----------
    hand : Hand
    X_PO : array_like, shape (4, 4) or (..., 4, 4) (planar: also SE(2) (..., 3, 3))
        The object pose in the palm frame.
    contact_points_O, contact_normals_O : array_like, shape (..., k, 3) (planar: (..., k, 2))
        One contact per finger, in finger order: points and outward normals, object frame.
    q0 : array_like, shape (m,) or (..., m), optional
        Initial guess (default the middle of each joint range).
    tol : float
        Largest accepted residual (m).
    max_iter : int
        Iterations per round.
    restarts : int
        Random initial postures (a Latin hypercube over the joint ranges) tried at once, in
        a second round, for every (problem, finger) pair the first round left unsolved; a
        third round tries ``4 * restarts`` for what is still unsolved.
    seed : int or None
        Seed of the random restarts.

    Returns
    -------
    IKResult
    """
    c_O = _object_targets(hand, contact_points_O, contact_normals_O)
    X = _pose(X_PO, hand.planar)
    batch = np.broadcast_shapes(c_O.shape[:-2], X.shape[:-2])
    t = np.broadcast_to(_apply(X, c_O), (*batch, len(hand.fingers), 3)).reshape(
        -1, len(hand.fingers), 3
    )
    q = _initial_q(hand, q0, batch).reshape(-1, hand.dof)
    rng, goal = np.random.default_rng(seed), _GOAL * tol
    for group in _groups(hand):
        fingers, cols = group
        q[:, cols] = _solve_group(hand, group, t[:, fingers], q[:, cols], goal, max_iter)
        hopeless = np.any([_out_of_reach(hand.fingers[i], t[:, i]) for i in fingers], axis=0)
        for size in (restarts, _LAST_ROUND * restarts):
            unsolved = _group_residual(hand, group, q[:, cols], t[:, fingers]) >= goal
            failed = np.flatnonzero(unsolved & ~hopeless)
            if failed.size == 0 or size == 0:
                break
            rows = np.ix_(failed, np.arange(hand.dof)[cols])
            q[rows] = _restarted_group(
                hand, group, t[failed][:, fingers], q[rows], size, rng, goal, max_iter
            )
    X_full = np.broadcast_to(X, (*batch, 4, 4))
    return _result(hand, q.reshape(*batch, hand.dof), t.reshape(*batch, -1, 3), X_full, tol)


def _result(
    hand: Hand, q: np.ndarray, targets_P: np.ndarray, X_PO: np.ndarray, tol: float
) -> IKResult:
    """Check a solution afresh: residuals from forward kinematics, limits from ``q``."""
    lower, upper = joint_limits(hand)
    residuals = np.linalg.norm(forward_kinematics(hand, q)[..., :3, 3] - targets_P, axis=-1)
    within = np.all((q >= lower) & (q <= upper), axis=-1)
    success = within & np.all(residuals < tol, axis=-1) & np.all(np.isfinite(residuals), axis=-1)
    return IKResult(q, success, residuals, np.array(X_PO), tol)


# --------------------------------------------------------------------------------------------
# free palm: the object pose is a variable too
# --------------------------------------------------------------------------------------------


def _pads(hand: Hand) -> list[tuple[int, np.ndarray, float]]:
    """(finger, pad direction in the fingertip frame, cosine of the goal cone) of the
    fingertips with a usable side (spatial hands only)."""
    if hand.planar:
        return []
    return [
        (i, np.asarray(f.fingertip.pad_direction, float), np.cos(PAD_GOAL * f.fingertip.pad_cone))
        for i, f in enumerate(hand.fingers)
        if f.fingertip.pad_direction is not None
    ]


def _pad_rows(
    hand: Hand,
    pads: list[tuple[int, np.ndarray, float]],
    s: dict,
    tips: list[tuple[np.ndarray, np.ndarray]],
    slices: Sequence[slice | np.ndarray],
    m: int,
    twist: list[int],
    e: np.ndarray,
    J: np.ndarray,
) -> None:
    """Fill the pad rows (after the 3k position rows) of ``e`` and ``J`` in place: for finger
    i, ``PAD_WEIGHT (t_i - u_i)`` while the angle between the pad direction
    :math:`t_i = R_{PT_i} d_i` and the direction to the contact :math:`u_i = -R_{PO} n_i` is
    wider than the goal cone, else 0 (the row then asks nothing). ``tips`` has each
    finger's :func:`~planner.hands.jacobians.tip_palm_jacobian`."""
    R_PO, k = s["X"][:, :3, :3], len(hand.fingers)
    for j, (i, d, cos_goal) in enumerate(pads):
        rows = slice(3 * k + 3 * j, 3 * k + 3 * j + 3)
        X_PT, J_palm = tips[i]
        t = X_PT[:, :3, :3] @ d
        n = s["n"][:, i]
        u = -np.einsum("bij,bj->bi", R_PO, n)
        off = (np.einsum("bi,bi->b", t, u) < cos_goal)[:, None]
        e[:, rows] = PAD_WEIGHT * (t - u) * off
        J_w = J_palm[:, 3:, :]  # angular velocity of the fingertip, palm coordinates
        J[:, rows, slices[i]] = PAD_WEIGHT * (-skew(t) @ J_w) * off[..., None]
        dU = np.concatenate([np.zeros((len(n), 3, 3)), R_PO @ skew(n)], axis=-1)  # du / d xi
        J[:, rows, m:] = -PAD_WEIGHT * dU[..., twist] * off[..., None]


def _palm_free_functions(hand: Hand, with_pads: bool = False) -> tuple[Residual, Update, Limits]:
    bounds = _Bounds(hand, slice(0, hand.dof))
    slices, k, m = finger_columns(hand), len(hand.fingers), hand.dof
    twist = list(_PLANAR_TWIST) if hand.planar else list(range(6))
    pads = _pads(hand) if with_pads else []

    def residual(s: dict) -> tuple[np.ndarray, np.ndarray]:
        R, c = s["X"][:, :3, :3], s["c"]
        b = len(R)
        J = np.zeros((b, 3 * k + 3 * len(pads), m + len(twist)))
        e = np.zeros((b, 3 * k + 3 * len(pads)))
        tips = tip_palm_jacobians(hand, s["q"])
        for i, cols in enumerate(slices):
            X_PT, J_palm = tips[i]
            e[:, 3 * i : 3 * i + 3] = (
                np.einsum("bij,bj->bi", R, c[:, i]) + s["X"][:, :3, 3] - X_PT[:, :3, 3]
            )
            J[:, 3 * i : 3 * i + 3, cols] = -J_palm[:, :3, :]
            dT = np.concatenate([R, -R @ skew(c[:, i])], axis=-1)  # d target / d xi (3, 6)
            J[:, 3 * i : 3 * i + 3, m:] = dT[..., twist]
        if pads:
            _pad_rows(hand, pads, s, tips, slices, m, twist, e, J)
        return e, J

    def update(s: dict, dz: np.ndarray) -> dict:
        xi = np.zeros((len(dz), 6))
        xi[:, twist] = dz[:, m:]
        return {
            "q": bounds.project(s["q"] + dz[:, :m]),
            "X": _retract(s["X"], xi),
        }

    def limits(s: dict) -> tuple[np.ndarray, np.ndarray]:
        at_lower, at_upper = bounds.at_limits(s["q"])
        free = np.zeros((len(at_lower), len(twist)), bool)
        return np.hstack([at_lower, free]), np.hstack([at_upper, free])

    return residual, update, limits


def _retract(X: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """``X (exp(omega^), v)``: rotate by the body rotation vector, translate by ``R v``."""
    w = xi[:, 3:]
    angle = np.linalg.norm(w, axis=-1)
    axis = np.where(angle[:, None] > 0, w, [0.0, 0.0, 1.0])
    out = X.copy()
    out[:, :3, :3] = X[:, :3, :3] @ rotation_about(axis, angle)
    out[:, :3, 3] = X[:, :3, 3] + np.einsum("bij,bj->bi", X[:, :3, :3], xi[:, :3])
    return out


def _centred_pose(hand: Hand, q: np.ndarray, R: np.ndarray, c_O: np.ndarray) -> np.ndarray:
    """Object poses with rotation R whose contact targets' centroid is at the fingertips'."""
    tips = forward_kinematics(hand, q)[..., :3, 3].mean(axis=-2)
    X = np.zeros((len(q), 4, 4))
    X[:, :3, :3], X[:, 3, 3] = R, 1.0
    X[:, :3, 3] = tips - np.einsum("bij,bj->bi", R, c_O.mean(axis=-2))
    return X


def _random_rotations(rng: np.random.Generator, n: int, planar: bool) -> np.ndarray:
    if planar:
        return rotation_about(np.array([0.0, 0.0, 1.0]), rng.uniform(-np.pi, np.pi, n))
    w, x, y, z = rng.normal(size=(4, n))
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return np.moveaxis(np.array(rows), -1, 0)


def solve_ik_palm_free(
    hand: Hand,
    contact_points_O: Any,
    contact_normals_O: Any,
    *,
    X_PO0: Any = None,
    q0: Any = None,
    tol: float = 1e-6,
    max_iter: int = 100,
    restarts: int = 16,
    seed: int | None = 0,
) -> IKResult:
    """Joint angles and an object pose X_PO (the palm free) putting each fingertip surface on
    its contact.

    Parameters
    ----------
    contact_points_O, contact_normals_O : array_like, shape (..., k, 3) (planar: (..., k, 2))
    X_PO0 : array_like, shape (4, 4) or (..., 4, 4), optional
        Initial object pose; default: identity rotation, translated so that the contacts'
        centre-targets have the centroid of the fingertips at ``q0``.
    q0, tol, max_iter, restarts, seed :
        As :func:`solve_ik`; the restarts draw random joints and random object orientations
        (re-centred as for the default ``X_PO0``) for the problems the first round left
        unsolved.

    Returns
    -------
    IKResult
        With the solved ``X_PO`` (..., 4, 4).
    """
    c_O = _object_targets(hand, contact_points_O, contact_normals_O)
    n_O = np.asarray(contact_normals_O, dtype=float)
    n_O = n_O / np.linalg.norm(n_O, axis=-1, keepdims=True)
    batch = (
        c_O.shape[:-2]
        if X_PO0 is None
        else np.broadcast_shapes(c_O.shape[:-2], _pose(X_PO0, hand.planar).shape[:-2])
    )
    k = len(hand.fingers)
    c = np.broadcast_to(c_O, (*batch, k, 3)).reshape(-1, k, 3)
    normals = np.broadcast_to(n_O, (*batch, *n_O.shape[-2:])).reshape(-1, *n_O.shape[-2:])
    q = _initial_q(hand, q0, batch).reshape(-1, hand.dof)
    if X_PO0 is None:
        X = _centred_pose(hand, q, np.broadcast_to(np.eye(3), (len(q), 3, 3)), c)
    else:
        X = np.broadcast_to(_pose(X_PO0, hand.planar), (*batch, 4, 4)).reshape(-1, 4, 4).copy()
    residual, update, limits = _palm_free_functions(hand)
    goal, scale = _GOAL * tol, _reach(hand) ** 2

    def solved(state: dict) -> dict:
        """Least squares with the pad rows (turning the fingertips' usable sides towards
        their contacts), then without them from there (the positions exactly)."""
        if _pads(hand):
            padded = _palm_free_functions(hand, with_pads=True)[0]
            state = _levenberg_marquardt(state, padded, update, limits, goal, scale, max_iter)
        return _levenberg_marquardt(state, residual, update, limits, goal, scale, max_iter)

    state = solved({"q": q, "X": X, "c": c, "n": normals})
    failed = np.flatnonzero(_worst(residual(state)[0]) >= goal)
    if failed.size and restarts > 0:
        rng = np.random.default_rng(seed)
        n = failed.size * restarts
        q_r = _random_q(hand, rng, failed.size, restarts, slice(0, hand.dof))
        c_r = np.repeat(c[failed], restarts, axis=0)
        n_r = np.repeat(normals[failed], restarts, axis=0)
        X_r = _centred_pose(hand, q_r, _random_rotations(rng, n, hand.planar), c_r)
        tried = solved({"q": q_r, "X": X_r, "c": c_r, "n": n_r})
        e_r = residual(tried)[0]
        cost = np.einsum("br,br->b", e_r, e_r).reshape(failed.size, restarts)
        best = np.argmin(cost, axis=1)
        rows = np.arange(failed.size) * restarts + best
        e_now = residual({key: v[failed] for key, v in state.items()})[0]
        better = cost[np.arange(failed.size), best] < np.einsum("br,br->b", e_now, e_now)
        for key in ("q", "X"):
            state[key][failed[better]] = tried[key][rows[better]]
    X_sol = state["X"].reshape(*batch, 4, 4)
    targets = _apply(X_sol, c.reshape(*batch, k, 3))
    return _result(hand, state["q"].reshape(*batch, hand.dof), targets, X_sol, tol)
