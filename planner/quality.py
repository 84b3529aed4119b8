r"""Grasp quality measures of the paper's Section 3: the min-max and volume measures, the
task-oriented measures of Definitions 3-5 and 3-6 and the performance measure PM, with the
classic measures that are functions of the singular values of G (isotropy, wrench volume).

Notation (docs/measures.md): G is d x n with singular values :math:`\delta_j`, J_h is
n x m with singular values :math:`\sigma_i`. Every function of G and J_h broadcasts over
leading batch axes (N candidate grasps) and makes one LAPACK call per stack. The classic
measures users compare with, read off hulls of the primitive wrenches (Ferrari-Canny
epsilon, the hull volume and the friction-cone form of Definition 3-6), are
:mod:`planner.wrench_space`; :func:`~planner.wrench_space.epsilon_l1` is re-exported here,
where the README's example imports it.

Min-max (3.1-4), (3.1-5), with :math:`\sigma_{\min}` read as the smallest of the n (for
J_h) or d (for G) singular values of the map onto its codomain, zero when the map is not
onto::

    mu_t = sigma_n(J_h) / delta_1(G)        mu_w = delta_d(G) / sigma_1(J_h)

Volume (3.1-4b), (3.1-5b) as corrected (docs/errata.md, erratum 2)::

    mu_t_volume = prod sigma_i / prod delta_j      mu_w_volume = prod delta_j / prod sigma_i

defined for stable grasps with J_h onto (rank G = d, rank J_h = n) and 0 otherwise.

Task-oriented, exactly, with K = R^n (docs/measures.md#task-oriented-measures): the twist-space
measure of Definition 3-5 (3.1-1), :func:`task_twist_measure`, and the wrench-space measure of
Definition 3-6 (3.1-2), (3.1-3), :func:`task_wrench_measure`; and PM (3.1-6),
:math:`\gamma\mu_t + (1-\gamma)\mu_w`, :func:`performance_measure`.
"""

from __future__ import annotations

import numpy as np

from planner.errors import InputError
from planner.grasp import numerical_rank
from planner.options import MEASURES
from planner.tolerances import ABS_ZERO, RANK_RTOL
from planner.wrench_space import epsilon_l1

__all__ = [
    "MEASURES",
    "epsilon_l1",
    "max_norm_over_ball",
    "performance_measure",
    "singular_value_measures",
    "task_twist_measure",
    "task_wrench_measure",
]


EPS = np.finfo(float).eps


def _kth_or_zero(s: np.ndarray, k: int) -> np.ndarray:
    """The k-th largest singular value (1-based) of a stack, 0 where there are fewer."""
    return s[..., k - 1] if s.shape[-1] >= k else np.zeros(s.shape[:-1])


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    return np.divide(
        num, den, out=np.zeros(np.broadcast_shapes(num.shape, den.shape)), where=den > ABS_ZERO
    )


def singular_value_measures(G: np.ndarray, J_h: np.ndarray | None = None) -> dict[str, np.ndarray]:
    r"""Every measure that is a function of the singular values of G and J_h.

    One ``numpy.linalg.svd`` call on the stack of G and one on the stack of J_h.

    Parameters
    ----------
    G : array_like, shape (..., d, n)
    J_h : array_like, shape (..., n, m), optional

    Returns
    -------
    dict of arrays of shape (...):
        ``rank_G``; ``stable`` (Prop. 2.4 (i)); ``sigma_min_G`` :math:`\delta_d`;
        ``isotropy`` :math:`\delta_d/\delta_1`; ``wrench_volume``
        :math:`\sqrt{\prod_j \delta_j}`; and with J_h: ``rank_J_h``, ``mu_t_minmax``,
        ``mu_w_minmax`` (3.1-4), (3.1-5), ``mu_t_volume``, ``mu_w_volume``
        (3.1-4b), (3.1-5b) as corrected.
    """
    G = np.asarray(G, dtype=float)
    d, n = G.shape[-2:]
    sG = np.linalg.svd(G, compute_uv=False)
    rank_G = numerical_rank(sG)
    stable = rank_G == d
    delta_max, delta_min = sG[..., 0], _kth_or_zero(sG, d) * stable
    out = {
        "rank_G": rank_G,
        "stable": stable,
        "sigma_min_G": delta_min,
        "isotropy": _ratio(delta_min, delta_max),
        "wrench_volume": np.sqrt(np.prod(sG, axis=-1)) * stable,
    }
    if J_h is None:
        return out
    J_h = np.asarray(J_h, dtype=float)
    if J_h.shape[-2] != n:
        raise InputError(f"J_h: expected {n} rows (the columns of G), got shape {J_h.shape}")
    sJ = np.linalg.svd(J_h, compute_uv=False)
    rank_J = numerical_rank(sJ)
    onto = rank_J == n
    sigma_max, sigma_min = sJ[..., 0], _kth_or_zero(sJ, n) * onto
    both = stable & onto
    prod_J, prod_G = np.prod(sJ, axis=-1), np.prod(sG, axis=-1)
    out |= {
        "rank_J_h": rank_J,
        "mu_t_minmax": _ratio(sigma_min, delta_max),
        "mu_w_minmax": _ratio(delta_min, sigma_max),
        # the ranks decide, not the products' size: nine singular values of 0.05 multiply to
        # 2e-12, below any absolute zero, and their ratio is still well defined
        "mu_t_volume": np.where(both, prod_J / np.where(both, prod_G, 1.0), 0.0),
        "mu_w_volume": np.where(both, prod_G / np.where(both, prod_J, 1.0), 0.0),
    }
    return out


def _range_basis(J_h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The SVD of J_h with U's columns beyond rank J_h zeroed (an orthonormal basis of
    R(J_h), padded), the singular values, their reciprocals (zero beyond the rank) and V^T."""
    U, s, Vt = np.linalg.svd(J_h, full_matrices=True)
    keep = s > RANK_RTOL * s[..., :1]
    keep &= s[..., :1] > ABS_ZERO
    n = J_h.shape[-2]
    mask = np.zeros((*s.shape[:-1], n), dtype=bool)
    mask[..., : s.shape[-1]] = keep
    s_inv = np.divide(1.0, s, out=np.zeros_like(s), where=keep)
    return U * mask[..., None, :], s, s_inv, Vt


def task_twist_measure(G: np.ndarray, J_h: np.ndarray, D_B: np.ndarray) -> np.ndarray:
    r"""The twist-space task measure of Definition 3-5 (3.1-1), exactly.

    With the task ellipsoid :math:`B_\beta = \{D_B u : |u| \le \beta\}`,
    :math:`\mu_t = \sup\{\beta : J_h(O_1^m) \supset G^T(B_\beta)\}
    = 1 / \|J_h^+ G^T D_B\|_2` when :math:`R(G^T D_B) \subset R(J_h)`, and 0 otherwise.
    For :math:`D_B = I` and J_h onto it is bounded below by (3.1-4) (docs/errata.md, erratum 4).

    Parameters
    ----------
    G : array_like, shape (..., d, n)
    J_h : array_like, shape (..., n, m)
    D_B : array_like, shape (..., d, d), invertible shape matrix of the task.

    Returns
    -------
    mu_t : ndarray, shape (...)
    """
    G, J_h, D_B = (np.asarray(a, dtype=float) for a in (G, J_h, D_B))
    U_r, s, s_inv, Vt = _range_basis(J_h)
    GtD = np.swapaxes(G, -1, -2) @ D_B  # (..., n, d)
    coords = np.swapaxes(U_r, -1, -2) @ GtD  # components in R(J_h)
    residual = np.linalg.norm(GtD - U_r @ coords, axis=(-2, -1))
    inside = residual <= 1e-9 * np.maximum(np.linalg.norm(GtD, axis=(-2, -1)), ABS_ZERO)
    r = s.shape[-1]
    M = np.swapaxes(Vt[..., :r, :], -1, -2) @ (
        s_inv[..., :, None] * coords[..., :r, :]
    )  # J_h^+ G^T D_B
    norm = np.linalg.svd(M, compute_uv=False)[..., 0]
    return np.where(inside, _ratio(np.ones_like(norm), norm), 0.0)


def max_norm_over_ball(a: np.ndarray, B: np.ndarray, iterations: int = 80) -> np.ndarray:
    r""":math:`\max_{|u| \le 1} |a + B u|`, exactly: a trust-region subproblem.

    The maximum of the convex :math:`f(u) = |a + Bu|^2` lies on the sphere. With
    :math:`H = B^T B = V \mathrm{diag}(h) V^T` and :math:`g = V^T B^T a` the maximiser is
    :math:`u = V w`, :math:`w_i = g_i / (\Delta_i + \delta)`, :math:`\Delta_i = h_{\max} -
    h_i`, with :math:`\delta \ge 0` the root of :math:`|w(\delta)| = 1` (the shift
    :math:`\delta = \lambda - h_{\max}` is the unknown, so that a root near
    :math:`h_{\max}` keeps its relative precision). The root lies in
    :math:`[|g_{\max}|, |g|]` (:math:`g_{\max}`: the part of g on the eigenvalue
    :math:`h_{\max}`), and :math:`1/|w(\delta)| - 1` is increasing and concave there (Moré &
    Sorensen's secular function), so Newton's method started at the left end climbs to the
    root monotonically, quadratically at the end (bisection guards against rounding). In the
    "hard case" (:math:`g_{\max} = 0` and no root above 0) :math:`\delta = 0` and the
    eigenvector of :math:`h_{\max}` completes u to the sphere.

    Parameters
    ----------
    a : array_like, shape (..., p)
    B : array_like, shape (..., p, q)
    iterations : int
        Most Newton steps.

    Returns
    -------
    value : ndarray, shape (...)
    """
    a, B = np.asarray(a, dtype=float), np.asarray(B, dtype=float)
    h, V = np.linalg.eigh(np.swapaxes(B, -1, -2) @ B)
    g = np.einsum("...ji,...j->...i", V, np.einsum("...ji,...j->...i", B, a))
    g2 = g**2
    spread = np.maximum(h[..., -1:] - h, 0.0)  # Delta_i, 0 on the top eigenvalue
    top = spread == 0
    lo = np.sqrt(np.sum(np.where(top, g2, 0.0), axis=-1))  # |w| >= 1 here
    hi = np.sqrt(np.sum(g2, axis=-1))  # |w| <= 1 here
    delta = lo.copy()
    for _ in range(iterations):
        gap = spread + delta[..., None]
        inv = np.divide(1.0, gap, out=np.zeros_like(gap), where=gap > 0)
        phi = np.sum(g2 * inv**2, axis=-1)  # |w(delta)|^2
        norm = np.sqrt(phi)
        f = np.divide(1.0, norm, out=np.full_like(norm, np.inf), where=norm > 0) - 1.0
        slope = np.sum(g2 * inv**3, axis=-1) / np.maximum(phi * norm, ABS_ZERO)  # f'(delta)
        with np.errstate(invalid="ignore", divide="ignore"):
            step = np.where(f < 0, -f / slope, 0.0)
        lo = np.where(f < 0, delta, lo)
        hi = np.where(f > 0, np.minimum(hi, delta), hi)
        new = delta + step
        new = np.where((new >= lo) & (new <= hi), new, 0.5 * (lo + hi))
        done = (f >= 0) | (np.abs(new - delta) <= 2 * EPS * delta)
        delta = np.where(f > 0, delta, new)
        if np.all(done):
            break
    gap = spread + delta[..., None]
    w = np.divide(g, gap, out=np.zeros_like(g), where=gap > 0)
    w_norm2 = np.sum(w**2, axis=-1)
    w[..., -1] += np.sqrt(np.maximum(0.0, 1.0 - w_norm2)) * np.where(w[..., -1] < 0, -1.0, 1.0)
    w /= np.maximum(1.0, np.linalg.norm(w, axis=-1, keepdims=True))
    u = np.einsum("...ij,...j->...i", V, w)
    return np.linalg.norm(a + np.einsum("...ij,...j->...i", B, u), axis=-1)


def task_wrench_measure(
    G: np.ndarray, J_h: np.ndarray, D_A: np.ndarray, center: np.ndarray | None = None
) -> np.ndarray:
    r"""The wrench-space task measure of Definition 3-6 (3.1-2), (3.1-3), with K = R^n.

    The task ellipsoid is :math:`A = c + \{D_A u : |u| \le 1\}`. With :math:`U_r` an
    orthonormal basis of :math:`R(J_h)` and :math:`M = G U_r`, the least contact force in
    :math:`R(J_h)` producing a wrench w has norm :math:`|M^+ w|`, so

    .. math:: \alpha = \max_{|u| \le 1} |M^+ (c + D_A u)|, \qquad
              \mathrm{Cost} = \alpha\, \sigma_{\max}(J_h), \qquad \mu_w = 1/\mathrm{Cost},

    the maximum solved exactly by :func:`max_norm_over_ball`; :math:`\mu_w = 0` when M is
    not onto. For c = 0, D_A = I and J_h onto, this is (3.1-5).

    Parameters
    ----------
    G : array_like, shape (..., d, n)
    J_h : array_like, shape (..., n, m)
    D_A : array_like, shape (..., d, d)
    center : array_like, shape (..., d), optional; default 0.

    Returns
    -------
    mu_w : ndarray, shape (...)
    """
    G, J_h, D_A = (np.asarray(x, dtype=float) for x in (G, J_h, D_A))
    d = G.shape[-2]
    c = np.zeros(d) if center is None else np.asarray(center, dtype=float)
    U_r, s, _, _ = _range_basis(J_h)
    M = G @ U_r  # (..., d, n)
    UM, sM, VMt = np.linalg.svd(M, full_matrices=False)
    onto = numerical_rank(sM) == d
    sM_inv = np.divide(1.0, sM, out=np.zeros_like(sM), where=sM > RANK_RTOL * sM[..., :1])
    M_pinv = np.swapaxes(VMt, -1, -2) @ (sM_inv[..., :, None] * np.swapaxes(UM, -1, -2))
    alpha = max_norm_over_ball(np.einsum("...ij,...j->...i", M_pinv, c), M_pinv @ D_A)
    return np.where(onto, _ratio(np.ones_like(alpha), alpha * s[..., 0]), 0.0)


def performance_measure(
    mu_t: np.ndarray, mu_w: np.ndarray, gamma: float, normalise: bool = False
) -> np.ndarray:
    r"""The performance measure PM of (3.1-6), :math:`\gamma\mu_t + (1-\gamma)\mu_w`.

    Parameters
    ----------
    mu_t, mu_w : array_like, shape (...)
    gamma : float in [0, 1]; > 0.5 motion oriented, < 0.5 stability oriented.
    normalise : bool
        Raw by default (the paper's Example 3-8 uses raw values). With ``True`` each
        measure is first divided by its maximum over the batch, so that a set of
        candidates is ranked on comparable scales whatever the units of the two spaces.
    """
    gamma = float(gamma)
    if not 0.0 <= gamma <= 1.0 or not np.isfinite(gamma):
        raise InputError(f"gamma: must lie in [0, 1], got {gamma}")
    mu_t, mu_w = np.asarray(mu_t, dtype=float), np.asarray(mu_w, dtype=float)
    if normalise:
        mu_t = _ratio(mu_t, np.max(mu_t, initial=0.0) * np.ones_like(mu_t))
        mu_w = _ratio(mu_w, np.max(mu_w, initial=0.0) * np.ones_like(mu_w))
    return gamma * mu_t + (1.0 - gamma) * mu_w
