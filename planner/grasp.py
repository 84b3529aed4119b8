r"""The grasp map G (2.2-4), the hand Jacobian J_h (2.2-10), the force and velocity
relations (2.2-11) to (2.2-16), stability and manipulability (Prop. 2.4) and force
closure (Cor. 2-5).

Shapes: ``k`` contacts, ``d`` = 6 (spatial) or 3 (planar), ``n = sum n_i`` contact force
coordinates, ``m`` joints. Functions that build or test matrices broadcast over leading
batch axes ``...`` (N candidate grasps).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import highspy
import numpy as np
from scipy.linalg import block_diag, null_space

from planner.contacts import ContactModel, cone_edges, wrench_basis
from planner.errors import InputError
from planner.tolerances import ABS_ZERO, CLOSURE_MARGIN_TOL, RANK_RTOL
from planner.transforms import planar_wrench_transform, wrench_transform

__all__ = [
    "ForceClosure",
    "contact_jacobian",
    "contact_velocities",
    "force_closure",
    "grasp_map",
    "hand_jacobian",
    "internal_force_basis",
    "is_manipulable",
    "is_stable",
    "joint_torques",
    "joint_velocities",
    "numerical_rank",
    "object_wrench",
    "primitive_contact_forces",
]


def grasp_map(
    p_OC: np.ndarray,
    R_OC: np.ndarray,
    model: str | ContactModel,
    center_of_mass: np.ndarray | None = None,
) -> np.ndarray:
    r"""The grasp map :math:`G = [T_{f1} B_1, \dots, T_{fk} B_k]` of (2.2-4).

    :math:`T_{fi}` is the wrench transform (2.1-18) from contact frame i to the body frame
    (origin at the centre of mass, axes those of the object frame) and :math:`B_i` the
    basis (2.2-3). ``G x`` is the body wrench (2.2-15) of contact forces ``x``.

    Parameters
    ----------
    p_OC : array_like, shape (..., k, 3) or planar (..., k, 2)
        Contact points in the object frame.
    R_OC : array_like, shape (..., k, 3, 3) or planar (..., k, 2, 2)
        Contact frame orientations (see :func:`planner.contacts.contact_frames`).
    model : {"frictionless", "pcwf", "soft"}
    center_of_mass : array_like, shape (3,) or (2,), optional
        Origin of the body frame in the object frame; default the object frame's origin.

    Returns
    -------
    G : ndarray, shape (..., d, k * n_i)
    """
    p_OC, R_OC = np.asarray(p_OC, dtype=float), np.asarray(R_OC, dtype=float)
    planar = p_OC.shape[-1] == 2
    dim = p_OC.shape[-1]
    if p_OC.ndim < 2 or dim not in (2, 3) or p_OC.shape[-2] == 0:
        raise InputError(
            f"p_OC: expected shape (..., k, 3) or (..., k, 2) with k >= 1, got {p_OC.shape}"
        )
    if R_OC.shape[-3:] != (*p_OC.shape[-2:], dim):
        raise InputError(
            f"R_OC: expected shape (..., {p_OC.shape[-2]}, {dim}, {dim}) to match "
            f"p_OC {p_OC.shape}, got {R_OC.shape}"
        )
    if not (np.all(np.isfinite(p_OC)) and np.all(np.isfinite(R_OC))):
        raise InputError("grasp_map: contact points and frames must be finite")
    if center_of_mass is not None:
        p_OC = p_OC - np.asarray(center_of_mass, dtype=float)
    T = (planar_wrench_transform if planar else wrench_transform)(R_OC, p_OC)
    TB = T @ wrench_basis(model, planar)  # (..., k, d, n_i)
    return np.concatenate(np.moveaxis(TB, -3, 0), axis=-1)


def contact_jacobian(J_bar: np.ndarray, R_CF: np.ndarray) -> np.ndarray:
    r"""The finger Jacobian in the contact frame, :math:`J_i = \mathrm{diag}(A^T, A^T)\bar J_i`
    (2.2-7).

    Parameters
    ----------
    J_bar : array_like, shape (..., 6, m_i) or planar (..., 3, m_i)
        :math:`\bar J_i` of (2.2-6): joint rates to the fingertip frame's twist ``(v, omega)``
        in fingertip coordinates.
    R_CF : array_like, shape (..., 3, 3) or planar (..., 2, 2)
        Orientation of the fingertip frame in the contact frame (:math:`A_{i_i}^T` in the
        paper's notation; the two frames share their origin).

    Returns
    -------
    J_i : ndarray, same shape as ``J_bar``.
    """
    J_bar, R_CF = np.asarray(J_bar, dtype=float), np.asarray(R_CF, dtype=float)
    if R_CF.shape[-1] == 2:
        return np.concatenate([R_CF @ J_bar[..., :2, :], J_bar[..., 2:, :]], axis=-2)
    return np.concatenate([R_CF @ J_bar[..., :3, :], R_CF @ J_bar[..., 3:, :]], axis=-2)


def hand_jacobian(
    J_contact: list[np.ndarray],
    model: str | ContactModel,
    planar: bool = False,
    columns: list | tuple | None = None,
    m: int | None = None,
) -> np.ndarray:
    r"""The hand Jacobian :math:`J_h = B^T J` of (2.2-10), with J block diagonal (2.2-12).

    Parameters
    ----------
    J_contact : list of k arrays, shapes (..., 6, n_i) or planar (..., 3, n_i)
        Finger Jacobians in their contact frames, :func:`contact_jacobian`; leading batch
        axes (N postures) broadcast.
    model : {"frictionless", "pcwf", "soft"}
    columns : list of k slices or int arrays (n_i,), optional
        The columns of J_h of each finger's Jacobian, with ``m`` the number of columns (both
        or neither); default: consecutive blocks (J block diagonal). Fingers whose joints are
        coupled to joints of other fingers share columns (J not block diagonal).

    Returns
    -------
    J_h : ndarray, shape (..., k * r, m), r the rows of the contact model (default m = sum
        n_i); rows in the order of the contact coordinates (per contact: normal, tangents,
        torsion).
    """
    if len(J_contact) == 0:
        raise InputError("hand_jacobian: at least one finger Jacobian is needed")
    if (columns is None) != (m is None) or (columns is not None and len(columns) != len(J_contact)):
        raise InputError("hand_jacobian: give columns (one per finger) and m together, or neither")
    B_T = wrench_basis(model, planar).T
    blocks = []
    for i, J in enumerate(J_contact):
        J = np.asarray(J, dtype=float)
        if J.ndim < 2 or J.shape[-2] != B_T.shape[1]:
            raise InputError(
                f"J_contact[{i}]: expected shape (..., {B_T.shape[1]}, m_i), got {J.shape}"
            )
        blocks.append(B_T @ J)
    if columns is None:
        stops = np.cumsum([b.shape[-1] for b in blocks])
        columns = [slice(stop - b.shape[-1], stop) for b, stop in zip(blocks, stops, strict=True)]
        m = stops[-1]
    assert m is not None  # given with columns, or their count (checked above)
    batch = np.broadcast_shapes(*(b.shape[:-2] for b in blocks))
    n_i = B_T.shape[0]
    J_h = np.zeros((*batch, n_i * len(blocks), int(m)))
    for i, (block, cols) in enumerate(zip(blocks, columns, strict=True)):
        J_h[..., i * n_i : (i + 1) * n_i, cols] = block
    return J_h


def contact_velocities(G: np.ndarray, twist: np.ndarray) -> np.ndarray:
    r""":math:`\lambda = G^T (v, \omega)` (2.2-16): contact velocities of a body twist.

    ``G`` (..., d, n), ``twist`` (..., d); returns (..., n).
    """
    return np.einsum("...ij,...i->...j", G, twist)


def object_wrench(G: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The body wrench ``G x`` (2.2-15) of contact forces ``x`` (..., n); returns (..., d)."""
    return np.einsum("...ij,...j->...i", G, x)


def joint_torques(J_h: np.ndarray, x: np.ndarray) -> np.ndarray:
    r""":math:`\tau = J_h^T x` (2.2-14): joint torques balancing contact forces ``x``."""
    return np.einsum("...ij,...i->...j", J_h, x)


def joint_velocities(J_h: np.ndarray, G: np.ndarray, twist: np.ndarray) -> np.ndarray:
    r"""The least-norm joint rates with :math:`J_h \dot\theta = G^T (v, \omega)` (2.2-11).

    Raises
    ------
    InputError
        If the twist cannot be imparted without breaking contact (``G^T twist`` is not
        in the range of ``J_h``).
    """
    lam = contact_velocities(G, twist)
    theta_dot = np.linalg.lstsq(J_h, lam, rcond=None)[0]
    residual = np.linalg.norm(J_h @ theta_dot - lam)
    if residual > 1e-8 * max(1.0, float(np.linalg.norm(lam))):
        raise InputError(
            "joint_velocities: this twist needs contact velocities outside the range of J_h "
            f"(residual {residual:.3g}); the grasp cannot impart it"
        )
    return theta_dot


def numerical_rank(singular_values: np.ndarray) -> np.ndarray:
    """Rank from singular values (..., r): those above ``RANK_RTOL * sigma_max``."""
    s = np.asarray(singular_values, dtype=float)
    if s.shape[-1] == 0:
        return np.zeros(s.shape[:-1], dtype=int)
    top = s.max(axis=-1, keepdims=True)
    return np.sum((s > RANK_RTOL * top) & (top > ABS_ZERO), axis=-1)


def _rank(A: np.ndarray) -> np.ndarray:
    return numerical_rank(np.linalg.svd(A, compute_uv=False))


def is_stable(G: np.ndarray) -> np.ndarray:
    """Prop. 2.4 (i): the grasp is stable iff G is onto, rank G = d. Batched over ``...``."""
    G = np.asarray(G, dtype=float)
    return _rank(G) == G.shape[-2]


def is_manipulable(G: np.ndarray, J_h: np.ndarray) -> np.ndarray:
    r"""Prop. 2.4 (ii): manipulable iff :math:`R(J_h) \supset R(G^T)`, i.e.
    ``rank [J_h, G^T] == rank J_h``. Batched over ``...``."""
    G, J_h = np.asarray(G, dtype=float), np.asarray(J_h, dtype=float)
    return _rank(np.concatenate([J_h, np.swapaxes(G, -1, -2)], axis=-1)) == _rank(J_h)


def internal_force_basis(G: np.ndarray) -> np.ndarray:
    r"""An orthonormal basis of the internal forces :math:`\eta(G)`, the null space of G
    (Section 2.2, remark 4). Shape (n, n - rank G)."""
    return null_space(np.asarray(G, dtype=float), rcond=RANK_RTOL)


def primitive_contact_forces(
    k: int,
    model: str | ContactModel,
    mu: float | np.ndarray = 0.0,
    mu_torsion: float | np.ndarray = 0.0,
    edges: int = 8,
    *,
    planar: bool = False,
    circumscribed: bool = False,
) -> np.ndarray:
    r"""All contacts' primitive forces as columns of one block-diagonal matrix.

    ``mu`` and ``mu_torsion`` may be per contact (shape (k,)). ``G @ F`` gives the
    primitive wrenches whose positive span is :math:`G K` with linearised cones.

    Returns
    -------
    F : ndarray, shape (n, k * P_i)
    """
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (k,))
    mu_torsion = np.broadcast_to(np.asarray(mu_torsion, dtype=float), (k,))
    return block_diag(
        *[
            cone_edges(
                model, mu[i], mu_torsion[i], edges, planar=planar, circumscribed=circumscribed
            )
            for i in range(k)
        ]
    )


@dataclass(frozen=True)
class ForceClosure:
    """The result of :func:`force_closure`.

    Attributes
    ----------
    closure : bool
        Whether :math:`G K = R^d` (Cor. 2-5 with J_h onto) for the linearised cones.
    margin : float
        ``P * t*`` where ``t*`` is the largest t with an internal force
        :math:`x = F\\lambda`, ``G x = 0``, ``sum(lambda) = 1`` and every ``lambda_j >= t``:
        1 when the uniform mix of all P primitive forces is internal, positive exactly
        for closure, negative when some primitive must pull; ``-inf`` when no normalised
        internal force exists at all.
    internal_force : ndarray, shape (n,) or None
        The maximising internal force ``F lambda`` (None when the LP is infeasible).
    rank : int
        Rank of the primitive wrench matrix ``G F``.
    """

    closure: bool
    margin: float
    internal_force: np.ndarray | None
    rank: int


def force_closure(G: np.ndarray, F: np.ndarray) -> ForceClosure:
    r"""Force closure with linearised cones (Cor. 2-5), as a linear program with a margin.

    :math:`G K = R^d` iff the primitive wrenches ``W = G F`` positively span R^d, i.e.
    ``rank W = d`` and some strictly positive combination of them vanishes. The LP

    .. math:: \max t \quad \text{s.t.}\quad W\lambda = 0,\ \mathbf 1^T\lambda = 1,\
              \lambda_j \ge t

    finds the internal force deepest inside the cones (:func:`_deepest_combination`).

    Parameters
    ----------
    G : array_like, shape (d, n)
    F : array_like, shape (n, P), from :func:`primitive_contact_forces`.
    """
    G, F = np.asarray(G, dtype=float), np.asarray(F, dtype=float)
    if G.ndim != 2 or F.ndim != 2 or G.shape[1] != F.shape[0]:
        raise InputError(f"force_closure: G {G.shape} and F {F.shape} do not chain")
    W = G @ F
    d, P = W.shape
    rank = int(_rank(W))
    lam = _deepest_combination(W)
    if lam is None:  # no normalised internal force
        return ForceClosure(False, -np.inf, None, rank)
    margin = float(P * lam.min())
    closure = bool(rank == d and margin > CLOSURE_MARGIN_TOL)
    return ForceClosure(closure, margin, F @ lam, rank)


_solvers = threading.local()


def _solver() -> highspy.Highs:
    """This thread's HiGHS instance, silent, serial, without presolve (the LPs are tiny)."""
    solver = getattr(_solvers, "highs", None)
    if solver is None:
        # the bare core class: ``highspy.Highs()`` logs a banner before options can be set
        solver = getattr(highspy, "_Highs", highspy.Highs)()
        for option, value in (("output_flag", False), ("presolve", "off"), ("threads", 1)):
            solver.setOptionValue(option, value)
        _solvers.highs = solver
    return solver


def _deepest_combination(W: np.ndarray) -> np.ndarray | None:
    r"""The :math:`\lambda` of the force-closure LP, or None when it is infeasible.

    Solved by HiGHS's simplex in the variables :math:`\lambda = t\mathbf 1 + s`,
    :math:`s \ge 0`: ``d + 1`` equality rows, ``P + 1`` columns,
    :math:`\max t` s.t. :math:`W s + t W \mathbf 1 = 0`, :math:`\mathbf 1^T s + P t = 1`.
    The LP is bounded (:math:`t \le 1/P`). The rows of W are scaled to unit maximum first
    (zero rows dropped), which changes only the conditioning; wrenches that are not finite
    have no internal force.

    W : ndarray, shape (d, P)
    """
    if not np.all(np.isfinite(W)):
        return None
    # each row scaled to unit max: the same feasible set, and entries HiGHS takes as finite
    scale = np.abs(W).max(axis=1)
    W = W[scale > 0] / scale[scale > 0, None]
    d, P = W.shape
    A = np.empty((P + 1, d + 1))  # column-wise: one row of A per LP column
    A[:P, :d], A[:P, d] = W.T, 1.0
    A[P, :d], A[P, d] = W.sum(axis=1), P
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = P + 1, d + 1
    lp.col_cost_ = np.r_[np.zeros(P), -1.0]
    lp.col_lower_ = np.r_[np.zeros(P), -highspy.kHighsInf]
    lp.col_upper_ = np.full(P + 1, highspy.kHighsInf)
    lp.row_lower_ = lp.row_upper_ = np.r_[np.zeros(d), 1.0]
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.arange(0, (d + 1) * (P + 2), d + 1)
    lp.a_matrix_.index_ = np.tile(np.arange(d + 1), P + 1)
    lp.a_matrix_.value_ = A.ravel()
    solver = _solver()
    solver.passModel(lp)
    solver.run()
    status = solver.getModelStatus()
    if status in (
        highspy.HighsModelStatus.kInfeasible,
        highspy.HighsModelStatus.kUnboundedOrInfeasible,
    ):
        return None
    if status != highspy.HighsModelStatus.kOptimal:
        raise RuntimeError(
            f"force_closure: the LP solver failed: {solver.modelStatusToString(status)}"
        )
    x = np.asarray(solver.getSolution().col_value)
    return x[-1] + x[:P]
