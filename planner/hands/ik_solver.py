r"""What the two inverse kinematics share: the problem, the joint bounds, the batched solver
and the check of a solution (:func:`planner.hands.ik.solve_ik`, the object pose fixed, and
:func:`planner.hands.ik_palm_free.solve_ik_palm_free`, the palm free).

Fingertip i is a sphere of radius :math:`r_i` centred at the fingertip frame's origin. To
touch contact point :math:`p_i` with outward object normal :math:`n_i` (both in the object
frame O), its centre must be at :math:`c_i = p_i + r_i n_i`; then the sphere's surface point
closest to the object is :math:`p_i` and the sphere's normal there is :math:`-n_i`. The
residual of finger i is :math:`|X_{PO} c_i - p_{PT_i}(\theta_i)|` (m), the distance between
where the centre must be and where it is; it is also the distance between the contact and
the fingertip surface point along :math:`-n_i`.

Method: damped least squares (Levenberg-Marquardt) with per-sample adaptive damping,
projected onto the joint limits after each step, batched over every problem and every
restart in one numpy pass per iteration (:func:`_levenberg_marquardt`). The joint variables
are bounded by :func:`joint_limits` (which keep coupled joints within theirs too); a full-turn
revolute joint is wrapped into its range instead of clipped (:class:`_Bounds`).

Whatever the solver did, the result is checked afresh from the returned joints (and pose):
``success`` is true only when every residual is below ``tol`` and every joint within its
limits, so an unreached posture is never reported as a success. Pads are treated like sphere
fingertips of radius 0 (the pad's centre on the contact); pad orientation is not constrained.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.hands.kinematics import finger_columns, forward_kinematics
from planner.hands.model import Finger, Hand, Joint

__all__ = [
    "IKResult",
    "fingertip_targets",
    "joint_limits",
]

_GOAL = 0.05
"""The solver iterates until residuals fall below ``_GOAL * tol`` (a margin under tol)."""
_LAMBDA0, _LAMBDA_MIN, _LAMBDA_MAX = 1e-3, 1e-14, 1e4
"""Initial, smallest and largest damping, relative to the squared reach of the hand."""
_STALL = 1e-6
"""A sample whose accepted step lowers its cost by less than this fraction has stalled (a
local minimum above the goal): it stops."""


@dataclass(frozen=True)
class IKResult:
    """The result of :func:`~planner.hands.ik.solve_ik` or
    :func:`~planner.hands.ik_palm_free.solve_ik_palm_free`.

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
# the result, checked afresh
# --------------------------------------------------------------------------------------------


def _result(
    hand: Hand, q: np.ndarray, targets_P: np.ndarray, X_PO: np.ndarray, tol: float
) -> IKResult:
    """Check a solution afresh: residuals from forward kinematics, limits from ``q``."""
    lower, upper = joint_limits(hand)
    residuals = np.linalg.norm(forward_kinematics(hand, q)[..., :3, 3] - targets_P, axis=-1)
    within = np.all((q >= lower) & (q <= upper), axis=-1)
    success = within & np.all(residuals < tol, axis=-1) & np.all(np.isfinite(residuals), axis=-1)
    return IKResult(q, success, residuals, np.array(X_PO), tol)
