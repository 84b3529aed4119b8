r"""Section 3's measures as smooth programs: exact lifted forms for the CasADi stage.

The measures are not smooth functions of G and J_h as written: smallest and largest singular
values, and the maxima over the task ellipsoids of Definitions 3-5 and 3-6. Each is written
instead as a few polynomial equations in G, J_h and extra variables whose solution is the
measure, so that the refinement (:mod:`planner.optimize`) maximises PM jointly over the
geometry and those variables with exact first and second derivatives from CasADi.

The tool: a boundary of a matrix inequality.
    Every measure below is the largest (or smallest) scalar t for which an affine matrix
    function S(t) stays positive semidefinite; there S(t) is singular, and for these S it is
    singular only there (shown for each). "S >= 0 and singular", with a one-dimensional
    kernel, is :math:`\Pi^T S \Pi = L L^T` with L lower triangular and its last diagonal
    entry structurally zero (a Cholesky factor of rank size - 1; :math:`\Pi` a fixed
    permutation putting last the coordinate where the start's kernel vector is largest). Its
    lower triangle (divided by the start's norm, so that the equations are of order 1 in any
    units) is a set of equations with a full-rank Jacobian in (t, L): t becomes a smooth
    function of the geometry, equal to the measure, with no branch to jump to. Where the
    start's kernel is larger (a repeated extreme eigenvalue: the force block of G G^T of
    three point contacts, where the measure is not differentiable) the plain inequality
    :math:`S = L L^T` with a free diagonal is used instead, and the objective pushes t to the
    boundary. Alternatives tried on YCB grasps and dropped: an eigenvector equation
    :math:`S v = \lambda v` (the solver slides to an interior eigenvalue, overstating PM);
    the plain inequality everywhere (degenerate at the maximum: started at the measure on a
    random grasp, IPOPT stopped at 57% of it); :math:`L D L^T` with :math:`D \ge 0` (worse
    still); a diagonal bounded below by 0 (its barrier term holds S away from the maximum).
Task twist measure (Definition 3-5), :math:`A = G^T D_B`, :math:`P = J_h J_h^T \succ 0` (J_h
onto, n <= m):
    :math:`\mu_t = 1/\|J_h^+ A\|_2`; as :math:`J_h^{+T} J_h^+ = P^{-1}`, the generalised Schur
    complement gives :math:`\mu_t^2 = \max\{t_2 : P - t_2 A A^T \succeq 0\}`. The matrix is
    singular only at the maximum: a kernel vector v at a smaller :math:`t_2` would have
    :math:`A^T v = 0` and :math:`P v = 0`.
Task wrench measure (Definition 3-6), :math:`P_G = G G^T \succ 0`:
    :math:`\mu_w = 1/(\alpha\,\sigma_{\max}(J_h))`, :math:`\alpha^2 = \max_{|u| \le 1}
    (c + D_A u)^T P_G^{-1} (c + D_A u)`. By the S-lemma (exact for one constraint; u = 0 is
    strictly feasible) and the Schur complement, :math:`a_2 \ge \alpha^2` iff some
    :math:`\lambda \ge 0` has

    .. math:: \begin{bmatrix} a_2 - \lambda & 0 & c^T \\ 0 & \lambda I & D_A^T \\
              c & D_A & P_G \end{bmatrix} \succeq 0 ;

    on its boundary (singular) :math:`a_2 \ge \alpha^2`, with equality at the best
    :math:`\lambda`, the trust-region multiplier of the maximiser (Moré & Sorensen), which
    the solver finds as it minimises :math:`a_2`. For c = 0 it is simply
    :math:`1/\alpha^2 = \max\{r : P_G - r D_A D_A^T \succeq 0\}`, as for the twist.
    :math:`\sigma_{\max}(J_h)^2 = \min\{s_2 : s_2 I - J_h J_h^T \succeq 0\}`, block by
    block (below).
J_h by fingers:
    When the fingers share no joint J_h J_h^T is block diagonal (:func:`row_blocks`), and
    its extreme eigenvalues are the blocks' extremes: each block's on its own boundary, the
    maximum or minimum over blocks in epigraph form (:func:`_inverse_sigma_max_J`,
    :func:`_sigma_min_J`). Maximising PM makes the fingers' largest singular values equal,
    where a single boundary would have a kernel of several dimensions.
Min-max (3.1-4), (3.1-5):
    :math:`\lambda_{\min}(J_h J_h^T) = \max\{a : J_h J_h^T - a I \succeq 0\}`, and the same
    for :math:`\lambda_{\max}(G G^T)`, :math:`\lambda_{\min}(G G^T)`,
    :math:`\lambda_{\max}(J_h J_h^T)`; :math:`\mu_t = (\lambda_{\min}(J_h J_h^T) /
    \lambda_{\max}(G G^T))^{1/2}`, :math:`\mu_w = (\lambda_{\min}(G G^T) /
    \lambda_{\max}(J_h J_h^T))^{1/2}`.
Volume (3.1-4b), (3.1-5b) as corrected:
    :math:`\prod \delta_j = \sqrt{\det G G^T} = \prod_j (L_G)_{jj}` with the Cholesky factor
    :math:`G G^T = L_G L_G^T` (positive diagonal, full rank) as unknowns; the same for J_h.

PM is :math:`\gamma\mu_t + (1 - \gamma)\mu_w` of these. The forms hold wherever the kernels
stay one-dimensional (simple extreme eigenvalues); the refinement checks at its solution that
the lifted PM equals the numpy measure (:mod:`planner.quality`) of the solution's geometry,
and re-scores the grasp with numpy in any case. Where a form does not apply at the start
(planar hands, the ``epsilon`` measure, J_h not onto: more contact coordinates than joints, a
rank-deficient G or J_h, a repeated extreme eigenvalue) :func:`lifted_pm` returns None with
the reason and the refinement uses finite differences.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from planner.contacts import wrench_basis
from planner.errors import InputError

if TYPE_CHECKING:
    from planner.grasp_scores import TaskEllipsoids
    from planner.hands.model import Hand

__all__ = [
    "LIFTED_MEASURES", "LiftedMeasure", "grasp_map_sx", "hand_jacobian_sx", "lifted_pm",
    "row_blocks",
]  # fmt: skip

LIFTED_MEASURES = ("task", "minmax", "volume")
"""The PM families with an exact lifted form."""
DENOMINATOR_FLOOR = 1e-3
"""A denominator of PM (alpha, sigma_max(J_h), delta_1(G)) stays above this fraction of its
start: IPOPT evaluates within its bounds (relaxed by 1e-8), so PM stays finite; a refinement
moves the geometry far too little to shrink one a thousandfold."""
SIMPLE_GAP = 1e-10
"""A kernel counts as one-dimensional when the second smallest eigenvalue of its matrix is
this much (relative to the largest) above zero: above rounding, well conditioned or not."""


# --------------------------------------------------------------------------------------------
# G (2.2-4) and J_h (2.2-10) as CasADi expressions
# --------------------------------------------------------------------------------------------


def contact_frame_sx(normal_out: ca.SX, tangent: np.ndarray) -> ca.SX:
    """A contact frame (3 x 3 SX, columns x, y, z = inward normal) smooth in the outward
    normal: x is ``tangent`` (a fixed vector, not along the normal) projected on the tangent
    plane. The measures do not depend on the choice of x (module docstring of
    :mod:`planner.optimize`)."""
    z = -normal_out / ca.norm_2(normal_out)
    x = ca.DM(tangent) - ca.dot(ca.DM(tangent), z) * z
    x = x / ca.norm_2(x)
    return ca.horzcat(x, ca.cross(z, x), z)


def grasp_map_sx(points: Sequence[Any], frames: Sequence[Any], model: str) -> ca.SX:
    """G (6 x k n_i SX) of (2.2-4): columns :math:`(A_i b, p_i \\times A_i b_f)` for each
    column b of the basis (2.2-3), body frame at the object frame's origin.

    Parameters
    ----------
    points : list of k SX (3,), contact points in O
    frames : list of k SX (3, 3), contact frames in O (:func:`contact_frame_sx`)
    model : {"frictionless", "pcwf", "soft"}
    """
    B = wrench_basis(model)
    blocks = []
    for p, R in zip(points, frames, strict=True):
        T = ca.SX.zeros(6, 6)
        T[:3, :3] = R
        T[3:, 3:] = R
        T[3:, :3] = ca.mtimes(ca.skew(p), R)
        blocks.append(ca.mtimes(T, ca.DM(B)))
    return ca.horzcat(*blocks)


def hand_jacobian_sx(
    hand: Hand,
    joint_frames: Sequence[Sequence[ca.SX]],
    points_P: Sequence[ca.SX],
    frames_P: Sequence[ca.SX],
    model: str,
) -> ca.SX:
    r"""J_h (k n_i x m SX) of (2.2-10), coupled joints adding ``multiplier`` times their
    column to their leader's (on the same finger or another, as
    :func:`planner.hands.jacobians.hand_jacobian_at`): rows
    :math:`B_i^T (A_i^T v_i, A_i^T \omega_i)`, with
    :math:`v_i, \omega_i` the palm-frame velocity of the fingertip point at contact i and the
    distal link's angular velocity per unit joint rate (the geometric Jacobian: a revolute
    joint of palm axis a at o contributes :math:`(a \times (p_i - o), a)`, a prismatic one
    :math:`(a, 0)`).

    Parameters
    ----------
    hand : Hand
    joint_frames : list of k lists of SX (4, 4)
        Each joint's moving frame in the palm (``planner.nlp_terms.finger_frames``).
    points_P : list of k SX (3,), contact points in the palm frame
    frames_P : list of k SX (3, 3), contact frames in the palm frame
    model : {"frictionless", "pcwf", "soft"}
    """
    B_T = ca.DM(wrench_basis(model).T)
    n_i = B_T.shape[0]
    k, m = len(hand.fingers), hand.dof
    J_h = ca.SX.zeros(k * n_i, m)
    for i, (finger, cols) in enumerate(zip(hand.fingers, hand.finger_columns, strict=True)):
        index = np.arange(m)[cols]
        J = ca.SX.zeros(6, m)
        frames = joint_frames[i][: len(finger.joints)]  # the chain's (branches follow)
        chain = zip(finger.joints, frames, finger.joint_columns, strict=True)
        for joint, X, column in chain:
            if column is None:
                continue
            col, a, _ = column  # a coupled joint adds multiplier times its column (Mimic)
            w = ca.mtimes(X[:3, :3], ca.DM(np.asarray(joint.axis, dtype=float)))
            if joint.type == "prismatic":
                twist = ca.vertcat(w, ca.SX.zeros(3))
            else:
                twist = ca.vertcat(ca.cross(w, points_P[i] - X[:3, 3]), w)
            J[:, int(index[col])] += twist if a == 1.0 else a * twist
        R = frames_P[i]
        J_h[i * n_i : (i + 1) * n_i, :] = ca.mtimes(B_T, ca.mtimes(ca.diagcat(R.T, R.T), J))
    return J_h


# --------------------------------------------------------------------------------------------
# the lifted programs
# --------------------------------------------------------------------------------------------


@dataclass
class LiftedMeasure:
    """PM as ``value(w)`` subject to ``constraints(G, J_h, w) = 0``, started at ``w0``.

    Attributes
    ----------
    w : SX (p,)
        The lifted variables (eigenvalues, eigenvectors, multipliers, Cholesky factors).
    w0 : ndarray (p,)
        Their values at the start geometry (the constraints hold there to rounding).
    lower, upper : ndarray (p,)
        Bounds (only the volume's Cholesky diagonals are bounded, > 0).
    value : ca.Function
        w -> PM.
    constraints : ca.Function
        (G, J_h, w) -> the equations, stacked.
    """

    w: ca.SX
    w0: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    value: ca.Function
    constraints: ca.Function


class _Degenerate(Exception):
    """The start has no lifted form (a repeated or vanishing extreme eigenvalue)."""


class _Program:
    """Accumulates lifted variables with their start values, and equations in G, J."""

    def __init__(self, G0: np.ndarray, J0: np.ndarray, blocks: tuple[np.ndarray, ...]):
        self.G0, self.J0, self.blocks = G0, J0, blocks
        self.G, self.J = ca.SX.sym("G", *G0.shape), ca.SX.sym("J", *J0.shape)
        self.vars: list[ca.SX] = []
        self.start: list[np.ndarray] = []
        self.bounds: list[tuple[float, float]] = []
        self.eqs: list[ca.SX] = []

    def variable(self, name: str, start: Any, lower: float = -np.inf) -> ca.SX:
        start = np.atleast_1d(np.asarray(start, dtype=float))
        x = ca.SX.sym(name, len(start))
        self.vars.append(x)
        self.start.append(start)
        self.bounds += [(lower, np.inf)] * len(start)
        return x

    def equal(self, *residuals: ca.SX) -> None:
        self.eqs += list(residuals)

    def boundary_psd(self, name: str, S: ca.SX, S0: np.ndarray) -> None:
        r"""S >= 0 on its boundary (S symmetric SX; S0 its value at the start, positive
        semidefinite and singular up to rounding).

        With a one-dimensional kernel at the start: :math:`\Pi^T S \Pi = L L^T` with L lower
        triangular and its last diagonal entry structurally zero (a Cholesky factor of rank
        size - 1, unique and smooth while the kernel stays one-dimensional; :math:`\Pi` puts
        last the coordinate where the start's kernel vector is largest, so that the leading
        block stays positive definite): S stays singular. With a larger kernel (a repeated
        extreme eigenvalue, where the measure is not differentiable) the plain inequality
        :math:`S = L L^T`, L lower triangular with a free diagonal, which the objective
        pushes to the boundary."""
        S0 = 0.5 * (S0 + S0.T)
        norm = max(float(np.abs(S0).max()), 1e-300)  # equations of order 1 whatever the units
        S, S0 = S / norm, S0 / norm
        e, V = np.linalg.eigh(S0)
        scale = max(float(np.abs(e).max()), 1e-300)
        size = len(S0)
        order = np.argsort(np.abs(V[:, 0]), kind="stable")  # the kernel's largest entry last
        S0p, Sp = S0[np.ix_(order, order)], S[order.tolist(), order.tolist()]
        simple = size > 1 and e[1] > SIMPLE_GAP * scale
        L0 = np.zeros((size, size))
        if simple:
            L0[:-1, :-1] = np.linalg.cholesky(S0p[:-1, :-1])
            L0[-1, :-1] = np.linalg.solve(L0[:-1, :-1], S0p[:-1, -1])
        else:
            L0 = np.linalg.cholesky(S0p + (SIMPLE_GAP * scale - min(e[0], 0.0)) * np.eye(size))
        L = ca.SX.zeros(size, size)
        for r in range(size):
            width = r + 1 if (r < size - 1 or not simple) else size - 1
            row = self.variable(f"{name}_L{r}", L0[r, :width])
            for c in range(width):
                L[r, c] = row[c]
        residual = Sp - ca.mtimes(L, L.T)
        self.equal(*[residual[r, c] for r in range(size) for c in range(r + 1)])

    def cholesky_diagonal(self, name: str, S: ca.SX, S0: np.ndarray) -> list:
        """The diagonal of S's Cholesky factor (S = L L^T, L as unknowns, diagonal > 0)."""
        try:
            L0 = np.linalg.cholesky(0.5 * (S0 + S0.T))
        except np.linalg.LinAlgError:
            raise _Degenerate(f"{name}: not positive definite") from None
        size = len(S0)
        L = ca.SX.zeros(size, size)
        for r in range(size):
            row = self.variable(f"{name}_{r}", L0[r, : r + 1])
            self.bounds[-1] = (DENOMINATOR_FLOOR * L0[r, r], np.inf)  # the diagonal, > 0
            for c in range(r + 1):
                L[r, c] = row[c]
        residual = S - ca.mtimes(L, L.T)
        self.equal(*[residual[r, c] for r in range(size) for c in range(r + 1)])
        return [L[r, r] for r in range(size)]

    def build(self, value: ca.SX) -> LiftedMeasure:
        w = ca.vertcat(*self.vars)
        bounds = np.array(self.bounds, dtype=float).reshape(-1, 2)
        eqs = ca.vertcat(*[ca.vec(e) for e in self.eqs])
        return LiftedMeasure(
            w=w,
            w0=np.concatenate(self.start),
            lower=bounds[:, 0],
            upper=bounds[:, 1],
            value=ca.Function("pm", [w], [value]),
            constraints=ca.Function("lifted", [self.G, self.J, w], [eqs]),
        )


def _block_singular_values(p: _Program, name: str, largest: bool) -> list[tuple[ca.SX, float]]:
    r"""Each row block's extreme singular value :math:`s_b` of J_h (the largest, or the
    smallest) on the boundary of :math:`s_b^2 I - J_b J_b^T \succeq 0` (or
    :math:`J_b J_b^T - s_b^2 I \succeq 0`), smooth while it is simple in its block; with
    its start value."""
    out = []
    for i, rows in enumerate(p.blocks):
        J0, J = p.J0[rows], p.J[rows.tolist(), :]
        JJ0, JJ = J0 @ J0.T, ca.mtimes(J, J.T)
        e = np.linalg.eigvalsh(JJ0)
        e2 = float(e[-1] if largest else e[0])
        floor = DENOMINATOR_FLOOR * np.sqrt(e2) if largest else 0.0
        s_b = p.variable(f"{name}{i}", np.sqrt(e2), lower=floor)
        eye, eye0 = ca.SX.eye(len(rows)), np.eye(len(rows))
        if largest:
            p.boundary_psd(f"{name}{i}", s_b**2 * eye - JJ, e2 * eye0 - JJ0)
        else:
            p.boundary_psd(f"{name}{i}", JJ - s_b**2 * eye, JJ0 - e2 * eye0)
        out.append((s_b, np.sqrt(e2)))
    return out


def _inverse_sigma_max_J(p: _Program) -> ca.SX:
    r"""1 / sigma_max(J_h).

    J_h J_h^T is block diagonal over :attr:`_Program.blocks` (fingers that share no joint),
    so sigma_max(J_h) is the largest of the blocks' (:func:`_block_singular_values`). Their
    maximum is taken in epigraph form on its reciprocal: r with :math:`r s_b + e_b = 1`,
    slacks :math:`e_b \ge 0`, and PM linear in r. One boundary for the whole J_h J_h^T
    would be singular at every grasp where two fingers share the largest value, which is
    where maximising PM drives them (the refinement then stopped at its iteration limit);
    the epigraph has no such point. (On s itself, :math:`s = s_b + e_b`, PM flattens as s
    grows and a barrier on the slacks can push s away without end.)
    """
    values = _block_singular_values(p, "s", largest=True)
    if len(values) == 1:
        return 1 / values[0][0]
    s0 = max(v0 for _, v0 in values)
    r = p.variable("inverse_s", 1 / s0, lower=0.0)
    for i, (s_b, v0) in enumerate(values):
        gap = p.variable(f"s{i}_gap", 1 - v0 / s0, lower=0.0)
        p.equal(1 - r * s_b - gap)
    return r


def _sigma_min_J(p: _Program) -> ca.SX:
    r"""sigma_min(J_h) (rows <= columns): the smallest of the blocks'
    (:func:`_block_singular_values`), in epigraph form: :math:`a = a_b - e_b`, slacks
    :math:`e_b \ge 0` (as :func:`_inverse_sigma_max_J`)."""
    values = _block_singular_values(p, "sigma_n", largest=False)
    if len(values) == 1:
        return values[0][0]
    a0 = min(v0 for _, v0 in values)
    a = p.variable("sigma_n", a0, lower=0.0)
    for i, (a_b, v0) in enumerate(values):
        gap = p.variable(f"sigma_n{i}_gap", v0 - a0, lower=0.0)
        p.equal(a_b - a - gap)
    return a


def _task(p: _Program, task: TaskEllipsoids, gamma: float) -> ca.SX:
    G, J, G0, J0 = p.G, p.J, p.G0, p.J0
    D_B, D_A, c = (np.asarray(a, dtype=float) for a in (task.D_B, task.D_A, task.c))
    # twist: t2 = mu_t^2 with J J^T - t2 A A^T >= 0 and singular, A = G^T D_B
    P0, A0 = J0 @ J0.T, G0.T @ D_B
    try:
        nu = float(np.linalg.eigvalsh(A0.T @ np.linalg.solve(P0, A0))[-1])
    except np.linalg.LinAlgError:
        raise _Degenerate("J_h J_h^T is singular") from None
    if nu <= 0:
        raise _Degenerate("the twist measure vanishes")
    t = p.variable("t", 1.0 / np.sqrt(nu), lower=0.0)
    A = ca.mtimes(G.T, ca.DM(D_B))
    p.boundary_psd("t", ca.mtimes(J, J.T) - t**2 * ca.mtimes(A, A.T), P0 - A0 @ A0.T / nu)
    # wrench: a2 = alpha^2, the S-lemma matrix >= 0 and singular (c = 0: G G^T - D D^T / a2)
    GG, GG0 = ca.mtimes(G, G.T), G0 @ G0.T
    u0, lam0 = _trust_region_maximiser(GG0, D_A, c)
    a2_0 = float((c + D_A @ u0) @ np.linalg.solve(GG0, c + D_A @ u0))
    alpha0 = np.sqrt(a2_0)
    if not np.any(c):
        r = p.variable("r", 1.0 / alpha0, lower=0.0)  # 1 / alpha
        p.boundary_psd("r", GG - r**2 * ca.DM(D_A @ D_A.T), GG0 - D_A @ D_A.T / a2_0)
        inverse_alpha = r
    else:
        alpha = p.variable("alpha", alpha0, lower=DENOMINATOR_FLOOR * alpha0)
        lam = p.variable("lambda", lam0, lower=0.0)
        S0 = _s_lemma(a2_0, lam0, c, D_A, GG0)
        p.boundary_psd("alpha", _s_lemma(alpha**2, lam, c, D_A, GG), S0)
        inverse_alpha = 1 / alpha
    return gamma * t + (1 - gamma) * inverse_alpha * _inverse_sigma_max_J(p)


def _s_lemma(a2: Any, lam: Any, c: np.ndarray, D: np.ndarray, GG: Any) -> Any:
    """The S-lemma matrix [[a2 - lam, 0, c^T], [0, lam I, D^T], [c, D, G G^T]] (SX or
    ndarray, as GG is)."""
    d = len(c)
    numeric = isinstance(GG, np.ndarray)
    S = np.zeros((1 + 2 * d, 1 + 2 * d)) if numeric else ca.SX.zeros(1 + 2 * d, 1 + 2 * d)
    S[0, 0] = a2 - lam
    S[1 : 1 + d, 1 : 1 + d] = lam * (np.eye(d) if numeric else ca.SX.eye(d))
    S[1 + d :, 1 + d :] = GG
    if numeric:
        S[1 + d :, 0], S[0, 1 + d :] = c, c
        S[1 + d :, 1 : 1 + d], S[1 : 1 + d, 1 + d :] = D, D.T
    else:
        S[1 + d :, 0], S[0, 1 + d :] = ca.DM(c), ca.DM(c).T
        S[1 + d :, 1 : 1 + d], S[1 : 1 + d, 1 + d :] = ca.DM(D), ca.DM(D.T)
    return S


def _trust_region_maximiser(
    P: np.ndarray, D: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, float]:
    """u (d,) maximising (c + D u)^T P^-1 (c + D u) over |u| <= 1, and its multiplier
    lambda (the root of |(lambda I - H)^-1 g| = 1 above h_max, H = D^T P^-1 D,
    g = D^T P^-1 c; the eigenvector of h_max when g is 0)."""
    try:
        H = D.T @ np.linalg.solve(P, D)
        g = D.T @ np.linalg.solve(P, c)
    except np.linalg.LinAlgError:
        raise _Degenerate("G G^T is singular") from None
    h, V = np.linalg.eigh(0.5 * (H + H.T))
    gv = V.T @ g
    if not np.any(g):  # c = 0: the largest eigenvalue of H
        return V[:, -1], float(h[-1])
    if abs(gv[-1]) <= 1e-9 * np.linalg.norm(g):
        raise _Degenerate("the wrench measure's trust-region problem is (nearly) in the hard case")

    def excess(lam: float) -> float:
        return float(np.linalg.norm(gv / (lam - h))) - 1.0

    # |u(lambda)| falls from +inf at h_max: it is at least 1 at h_max + |gv_max| (its last
    # term alone is 1) and at most 1 at h_max + |g| (every denominator is at least |g|)
    lo, hi = h[-1] + abs(gv[-1]), h[-1] + np.linalg.norm(g)
    if excess(lo) <= 0.0:  # g along the last eigenvector (lo = hi), up to rounding
        lam = lo
    elif excess(hi) >= 0.0:
        lam = hi
    else:
        lam = brentq(excess, lo, hi, xtol=1e-15 * max(abs(hi), 1.0), rtol=4 * np.finfo(float).eps)
    return V @ (gv / (lam - h)), float(lam)


def _minmax(p: _Program, gamma: float) -> ca.SX:
    GG, GG0 = ca.mtimes(p.G, p.G.T), p.G0 @ p.G0.T
    eJ, eG = np.linalg.eigvalsh(p.J0 @ p.J0.T), np.linalg.eigvalsh(GG0)
    if min(eJ[0], eG[0]) <= 0:
        raise _Degenerate("G or J_h is rank deficient")
    d = len(eG)
    a = _sigma_min_J(p)
    b = p.variable("delta_1", np.sqrt(eG[-1]), lower=DENOMINATOR_FLOOR * np.sqrt(eG[-1]))
    e = p.variable("delta_d", np.sqrt(eG[0]), lower=0.0)
    p.boundary_psd("delta_1", b**2 * ca.SX.eye(d) - GG, eG[-1] * np.eye(d) - GG0)
    p.boundary_psd("delta_d", GG - e**2 * ca.SX.eye(d), GG0 - eG[0] * np.eye(d))
    return gamma * a / b + (1 - gamma) * e * _inverse_sigma_max_J(p)


def _volume(p: _Program, gamma: float) -> ca.SX:
    prod_J = _product(p.cholesky_diagonal("L_J", ca.mtimes(p.J, p.J.T), p.J0 @ p.J0.T))
    prod_G = _product(p.cholesky_diagonal("L_G", ca.mtimes(p.G, p.G.T), p.G0 @ p.G0.T))
    return gamma * prod_J / prod_G + (1 - gamma) * prod_G / prod_J


def _product(factors: list) -> ca.SX:
    out = ca.SX(1)
    for f in factors:
        out = out * f
    return out


def lifted_pm(
    measure: str,
    task: TaskEllipsoids,
    gamma: float,
    G0: np.ndarray,
    J0: np.ndarray,
    blocks: Sequence[Sequence[int] | np.ndarray] | None = None,
) -> tuple[LiftedMeasure | None, str | None]:
    """The lifted program of PM (3.1-6) for a measure family (module docstring), started at
    the numeric G0 (d, n) and J0 (n, m).

    ``blocks`` partitions J_h's rows into groups that share no joint column (the fingers that
    share no joint, :func:`row_blocks`), so that J_h J_h^T is block diagonal; None is one
    block.

    Returns
    -------
    lifted : LiftedMeasure or None
    why_not : str or None
        Why there is no lifted form here (an unsupported measure, J_h not onto, a degenerate
        start).
    """
    d, n = G0.shape
    m = J0.shape[1]
    if measure not in LIFTED_MEASURES:
        return None, f"the {measure!r} measure has no smooth form"
    if n > m or d != 6:
        return None, "J_h is not onto (more contact coordinates than joints) or planar"
    J0 = np.asarray(J0, dtype=float)
    p = _Program(np.asarray(G0, dtype=float), J0, _checked_blocks(J0, blocks))
    try:
        if measure == "task":
            value = _task(p, task, gamma)
        elif measure == "minmax":
            value = _minmax(p, gamma)
        else:
            value = _volume(p, gamma)
    except _Degenerate as why:
        return None, str(why)
    return p.build(value), None


def _checked_blocks(
    J0: np.ndarray, blocks: Sequence[Sequence[int] | np.ndarray] | None
) -> tuple[np.ndarray, ...]:
    """``blocks`` as index arrays, checked to partition the rows of J0 with J0 J0^T exactly
    zero between blocks (as it is when they share no column)."""
    n = len(J0)
    if blocks is None:
        return (np.arange(n),)
    rows = tuple(np.asarray(b, dtype=int) for b in blocks)
    if sorted(np.concatenate(rows).tolist()) != list(range(n)):
        raise InputError(f"lifted_pm: blocks must partition J_h's {n} rows")
    JJ0 = J0 @ J0.T
    for i, a in enumerate(rows):
        for b in rows[i + 1 :]:
            if np.any(JJ0[np.ix_(a, b)]):
                raise InputError("lifted_pm: J_h J_h^T is not block diagonal over the blocks")
    return rows


def row_blocks(
    columns: Sequence[slice | np.ndarray], rows_per_contact: int, m: int
) -> tuple[np.ndarray, ...]:
    """J_h's row blocks (:func:`lifted_pm`): contacts whose fingers share a joint column,
    directly or through others, in one block.

    Parameters
    ----------
    columns : k slices or int arrays, each finger's columns of q
        (:func:`planner.hands.kinematics.finger_columns`).
    rows_per_contact : int, n_i
    m : int, the number of columns

    Returns
    -------
    tuple of int arrays, the row indices of each block (contacts in order).
    """
    sets = [set(np.arange(m)[c].tolist()) for c in columns]
    groups: list[list[int]] = []
    for i, cols in enumerate(sets):
        joined = [g for g in groups if any(sets[j] & cols for j in g)]
        merged = sorted(sum(joined, [i]))
        groups = [g for g in groups if g not in joined] + [merged]
    groups.sort()
    return tuple(
        np.concatenate([np.arange(i * rows_per_contact, (i + 1) * rows_per_contact) for i in g])
        for g in groups
    )
