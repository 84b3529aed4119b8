r"""The quadric fits of Appendix A, (a-1) to (a-4): dN at the scale of a contact patch.

Around each point, in a local frame with z along an outward axis, the graph
:math:`z = h(u, v)` of (a-1),
:math:`h = h_0 + h_u u + h_v v + \tfrac12 (h_{uu} u^2 + 2 h_{uv} u v + h_{vv} v^2)`, is
fitted by least squares to the surface's sample cloud (:mod:`planner.geometry.clouds`) inside
a ball of radius ``patch_radius``; then (a-2) to (a-4) (:func:`weingarten_map`) give the shape
operator dN at the centre. The fitted dN is carried from the fitted tangent plane to the
face's tangent plane by the minimal rotation between the two normals, and expressed in the
face's basis (t1, t2) (:func:`planner.geometry.surface.tangent_basis`).

Details: the fit axis is the mean normal of the samples in the ball (on a smooth surface the
normal to second order; across an edge the bisector, which keeps the fit well posed);
samples whose face normal is more than 120 degrees (``FAR_SIDE_COS``) from the query's
normal are dropped (the far side of a thin part); if fewer than ``MIN_SAMPLES`` = 12 samples
lie in the ball, the 12 nearest are used instead; the KD-tree returns at most
``NEIGHBOUR_FACTOR * SAMPLES_PER_PATCH`` = 96 candidates. The normal equations are summed in
blocks of similar neighbourhood size and solved by Cholesky where that is the least-norm
solution, by eigendecomposition (least norm, flagged ``degenerate`` when rank deficient)
elsewhere; every step is row by row, so a point's dN does not depend on the points fitted
with it.

:func:`quadric_shape_operator` is the method ``"quadric"`` of
:func:`planner.geometry.curvature.surface_curvature`, whose module docstring gives its
accuracy and speed against libigl.
"""

from __future__ import annotations

import numpy as np
import trimesh

from planner.geometry.clouds import MIN_SAMPLES, SAMPLES_PER_PATCH, SurfaceCloud, surface_cloud
from planner.geometry.surface import tangent_basis, unit

__all__ = ["quadric_shape_operator", "weingarten_map"]

NEIGHBOUR_FACTOR = 2
"""The KD-tree returns ``NEIGHBOUR_FACTOR * SAMPLES_PER_PATCH`` candidates per query."""

FAR_SIDE_COS = -0.5
"""Samples whose face normal has ``n_j . n < FAR_SIDE_COS`` (over 120 degrees) are dropped."""
FIT_RCOND = 1e-9
"""Eigenvalues of the scaled normal equations below ``FIT_RCOND * max`` are treated as zero."""

CHUNK = 2048
"""Query points fitted per batch (small batches stay in cache)."""


# --------------------------------------------------------------------------------------------
# (a-1) to (a-4): the shape operator of a graph
# --------------------------------------------------------------------------------------------


def weingarten_map(
    h_u: np.ndarray, h_v: np.ndarray, h_uu: np.ndarray, h_uv: np.ndarray, h_vv: np.ndarray
) -> np.ndarray:
    r"""The matrix of dN (a-4) of the graph :math:`X(u, v) = (u, v, h(u, v))` (a-1).

    With :math:`X_u = (1, 0, h_u)`, :math:`X_v = (0, 1, h_v)` (a-2), the normal
    :math:`N = X_u \times X_v / |X_u \times X_v|` (a-3) (the side of +z), the first
    fundamental form :math:`E = 1 + h_u^2, F = h_u h_v, G = 1 + h_v^2` and the second
    :math:`e = h_{uu} / w, f = h_{uv} / w, g = h_{vv} / w`, :math:`w = \sqrt{1 + h_u^2 + h_v^2}`,

    .. math::
        dN = \begin{bmatrix} a_{11} & a_{12} \\ a_{21} & a_{22} \end{bmatrix}, \quad
        a_{11} = \frac{fF - eG}{EG - F^2}, \; a_{12} = \frac{gF - fG}{EG - F^2}, \;
        a_{21} = \frac{eF - fE}{EG - F^2}, \; a_{22} = \frac{fF - gE}{EG - F^2},

    i.e. :math:`-I^{-1} II`, the matrix of dN in the (non-orthonormal) basis
    :math:`(X_u, X_v)`: :math:`dN(X_u) = a_{11} X_u + a_{21} X_v`. With z along the outward
    normal, a surface curving away below its tangent plane (convex) has
    :math:`h_{uu} < 0` and a positive dN, the sign convention of this module.

    Parameters
    ----------
    h_u, h_v, h_uu, h_uv, h_vv : array_like, shape (...)
        Derivatives of h at the point.

    Returns
    -------
    dN : ndarray, shape (..., 2, 2)
    """
    h_u, h_v, h_uu, h_uv, h_vv = np.broadcast_arrays(*map(np.asarray, (h_u, h_v, h_uu, h_uv, h_vv)))
    E = 1 + h_u**2
    F = h_u * h_v
    G = 1 + h_v**2
    w = np.sqrt(1 + h_u**2 + h_v**2)
    e, f, g = h_uu / w, h_uv / w, h_vv / w
    det = E * G - F**2
    a11 = (f * F - e * G) / det
    a12 = (g * F - f * G) / det
    a21 = (e * F - f * E) / det
    a22 = (f * F - g * E) / det
    return np.stack([np.stack([a11, a12], -1), np.stack([a21, a22], -1)], -2)


def _graph_shape_operator_3d(coeffs: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """dN of the fitted graph at (0, 0) as a 3x3 tensor in the local frame, and the normal.

    ``coeffs`` (..., 6) are the fit in coordinates scaled by ``scale``:
    h/scale = c0 + c1 u + c2 v + (c3 u^2 + 2 c4 u v + c5 v^2) / 2. The tensor is
    :math:`B A B^+` with :math:`B = [X_u, X_v]`, A from (a-4): the same linear map, acting on
    the fitted tangent plane and zero on its normal; it is symmetric.
    """
    h_u, h_v = coeffs[..., 1], coeffs[..., 2]
    h_uu, h_uv, h_vv = coeffs[..., 3] / scale, coeffs[..., 4] / scale, coeffs[..., 5] / scale
    A = weingarten_map(h_u, h_v, h_uu, h_uv, h_vv)
    B = np.zeros((*h_u.shape, 3, 2))
    B[..., 0, 0] = 1.0
    B[..., 1, 1] = 1.0
    B[..., 2, 0] = h_u
    B[..., 2, 1] = h_v
    BtB = np.swapaxes(B, -1, -2) @ B
    B_pinv = np.linalg.solve(BtB, np.swapaxes(B, -1, -2))
    S = B @ A @ B_pinv
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    normal = unit(np.stack([-h_u, -h_v, np.ones_like(h_u)], axis=-1))
    return S, normal


# --------------------------------------------------------------------------------------------
# the quadric method
# --------------------------------------------------------------------------------------------


def _rotate_between(v: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Apply the minimal rotation taking unit ``a`` to unit ``b`` to vectors ``v``.

    ``v`` has shape (..., 3) or (..., m, 3) with ``a``, ``b`` broadcast as (..., 3). The
    rotation is :math:`R = I + [c]_\\times + [c]_\\times^2 / (1 + a \\cdot b)`, ``c = a x b``;
    for ``a . b`` near -1 the vectors are returned unchanged.
    """
    c = np.cross(a, b)
    s = 1.0 + np.sum(a * b, axis=-1)
    s = np.where(s > 1e-9, s, np.inf)
    if v.ndim == a.ndim + 1:
        c = c[..., None, :]
        s = s[..., None]
    cv = np.cross(c, v)
    return v + cv + np.cross(c, cv) / s[..., None]


def _neighbourhoods(
    cloud: SurfaceCloud, centres: np.ndarray, normals: np.ndarray, radius: float, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices (n, k) into the padded cloud, weights (n, k) and normals (n, k, 3) of the
    samples of each fit.

    The samples within ``radius`` on the same side (``n_j . n > FAR_SIDE_COS``); rows with
    fewer than ``MIN_SAMPLES`` of them take the ``MIN_SAMPLES`` nearest same-side samples.
    Missing entries point at the padding row ``len(cloud.points)`` with weight 0. The
    normals are those of the padded cloud at the indices (gathered once, for the side test
    and for the fit axis).
    """
    m = len(cloud.points)
    _, idx = cloud.tree.query(centres, k=k, distance_upper_bound=radius)
    idx = np.asarray(idx)  # (n, k): scipy's stub also allows a scalar
    nbr_normals = np.take(cloud.normals_padded, idx, axis=0)  # 4x faster than [idx]
    same = (idx < m) & (_rowdot(nbr_normals, normals) > FAR_SIDE_COS)
    short = np.flatnonzero(same.sum(axis=1) < MIN_SAMPLES)
    if len(short):
        dist_s, idx_s = cloud.tree.query(centres[short], k=min(k, m))
        dist_s, idx_s = np.asarray(dist_s), np.asarray(idx_s)  # arrays, as above
        if idx_s.ndim == 1:
            dist_s, idx_s = dist_s[:, None], idx_s[:, None]
        same_s = _rowdot(cloud.normals_padded[idx_s], normals[short]) > FAR_SIDE_COS
        keep = same_s & ((dist_s <= radius) | (np.cumsum(same_s, axis=1) <= MIN_SAMPLES))
        idx[short] = m
        same[short] = False
        idx[short, : idx_s.shape[1]] = np.where(keep, idx_s, m)
        same[short, : idx_s.shape[1]] = keep
        nbr_normals[short] = cloud.normals_padded[idx[short]]
    return idx, same.astype(float), nbr_normals


def _rowdot(vectors: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``vectors[n, k] . rows[n]`` for vectors (n, k, 3), rows (n, 3): shape (n, k)."""
    return np.matmul(vectors, rows[:, :, None])[..., 0]


def _fit_chunk(
    cloud: SurfaceCloud,
    centres: np.ndarray,
    normals: np.ndarray,
    radius: float,
    k: int,
    reference: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Quadric fits at one chunk of centres: dN (n, 2, 2) in the face basis, degenerate (n,).

    The normal equations of (a-1) are summed in blocks of similar neighbourhood size, each
    block trimmed to the columns that hold a sample (:func:`_blocks_by_width`): the dropped
    columns have weight 0 and add exact zeros to every sum. The 6 x 6 systems, which no
    longer depend on the width, are then solved and turned into dN (a-2)-(a-4) for the
    whole chunk at once (every step is row by row, so a row's bits do not depend on the
    rows beside it). ``reference`` sums the whole chunk untrimmed and solves by
    eigendecomposition only (:func:`_least_norm`), as before :func:`_solve_fit`; the two
    agree to rounding (tests/test_curvature.py).
    """
    idx, w, nbr_normals = _neighbourhoods(cloud, centres, normals, radius, k)
    if reference:
        A, b, L = _normal_equations(cloud, idx, w, nbr_normals, centres, normals, radius)
        coeffs, degenerate = _least_norm(A, b)
        return _fitted_shape_operator(coeffs, L, normals, radius, degenerate)
    n = len(centres)
    A, b, L = np.empty((n, 6, 6)), np.empty((n, 6)), np.empty((n, 3, 3))
    for rows, width in _blocks_by_width(w):
        A[rows], b[rows], L[rows] = _normal_equations(
            cloud, idx[rows, :width], w[rows, :width], nbr_normals[rows, :width],
            centres[rows], normals[rows], radius,
        )  # fmt: skip
    coeffs, degenerate = _solve_fit(A, b)
    return _fitted_shape_operator(coeffs, L, normals, radius, degenerate)


FIT_BLOCK = 1024
"""Rows per block of :func:`_blocks_by_width`."""


WIDTH_STEP = 8
"""Fit widths are whole multiples of this many columns (:func:`_blocks_by_width`)."""


def _blocks_by_width(w: np.ndarray) -> list[tuple[np.ndarray, int]]:
    """Rows in blocks of at most ``FIT_BLOCK``, each with the number of leading columns that
    hold all of its rows' weighted samples.

    A row's width is its own last weighted column rounded up to a multiple of
    :data:`WIDTH_STEP` (at most the full width), never its block's: a fit then sums the same
    columns in the same order whichever other rows are fitted with it, so a value does not
    depend on the batch it is computed in (a cold and a warm cache give the same bits)."""
    last = w.shape[1] - np.argmax(w[:, ::-1] > 0, axis=1)
    last[~np.any(w > 0, axis=1)] = 1
    width = np.minimum(-(-last // WIDTH_STEP) * WIDTH_STEP, w.shape[1])
    blocks = []
    for value in np.unique(width):
        same = np.flatnonzero(width == value)
        for start in range(0, len(same), FIT_BLOCK):
            blocks.append((same[start : start + FIT_BLOCK], int(value)))
    return blocks


def _normal_equations(
    cloud: SurfaceCloud,
    idx: np.ndarray,
    w: np.ndarray,
    nbr_normals: np.ndarray,
    centres: np.ndarray,
    normals: np.ndarray,
    radius: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The least-squares system of the graph (a-1) at centres (n, 3), from the samples
    ``idx`` with weights ``w`` (n, k) and their normals (n, k, 3).

    In a local frame with z along the fit axis (the mean normal of the samples, the face
    normal ``normals`` where that is ill defined) and lengths in units of ``radius``,
    :math:`z = c_0 + c_1 u + c_2 v + (c_3 u^2 + 2 c_4 u v + c_5 v^2) / 2`.

    Returns
    -------
    A : ndarray, shape (n, 6, 6)
        The normal equations' matrix.
    b : ndarray, shape (n, 6)
        Their right-hand side.
    L : ndarray, shape (n, 3, 3)
        The local frames (columns e1, e2, axis), local -> world.
    """
    # fit axis: mean normal of the samples (re-oriented frame), falling back to the face normal
    axis = np.matmul(w[:, None, :], nbr_normals)[:, 0]
    norm = np.linalg.norm(axis, axis=1)
    count = w.sum(axis=1)
    ok = (norm > 0.3 * count) & (np.sum(axis * normals, axis=1) > 0.1 * norm)
    axis = np.where(ok[:, None], axis / np.where(norm > 0, norm, 1.0)[:, None], normals)
    e1, e2 = tangent_basis(axis)
    L = np.stack([e1, e2, axis], axis=-1)  # local -> world, columns

    local = np.matmul(np.take(cloud.points_padded, idx, axis=0) - centres[:, None, :], L)
    local /= radius
    u, v, z = local[..., 0], local[..., 1], local[..., 2]
    phi = np.stack([np.ones_like(u), u, v, 0.5 * u * u, u * v, 0.5 * v * v], axis=-1)
    phi_w = np.swapaxes(phi * w[..., None], -1, -2)  # (n, 6, k)
    A = np.matmul(phi_w, phi)
    b = np.matmul(phi_w, z[..., None])[..., 0]
    return A, b, L


def _fitted_shape_operator(
    coeffs: np.ndarray, L: np.ndarray, normals: np.ndarray, radius: float, degenerate: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """dN (n, 2, 2) of fitted graphs (a-2)-(a-4) in the face basis of ``normals`` (n, 3), and
    the degenerate flags (n,), from the coefficients (n, 6) in the local frames ``L``.

    The fitted dN is carried from the fitted tangent plane to the face's by the minimal
    rotation between the two normals; a fit whose normal is opposite the face's is
    degenerate."""
    S_local, n_local = _graph_shape_operator_3d(coeffs, radius)
    S_world = L @ S_local @ np.swapaxes(L, -1, -2)
    n_fit = np.matmul(L, n_local[..., None])[..., 0]
    degenerate = degenerate | ((1.0 + np.sum(n_fit * normals, axis=1)) <= 1e-9)
    t1, t2 = tangent_basis(normals)
    T = np.stack([t1, t2], axis=-2)  # (n, 2, 3) rows
    T_fit = _rotate_between(T, normals, n_fit)  # the rows rotated into the fitted plane
    S2 = T_fit @ S_world @ np.swapaxes(T_fit, -1, -2)
    return 0.5 * (S2 + np.swapaxes(S2, -1, -2)), degenerate


def _least_norm(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-norm solutions (n, m) of the normal equations A (n, m, m) x = b (n, m), with the
    eigenvalues below ``FIT_RCOND`` times the largest treated as zero, and the rows where
    one was (degenerate, (n,))."""
    lam, V = np.linalg.eigh(A)
    keep = lam > FIT_RCOND * lam[:, -1:]
    degenerate = ~np.all(keep, axis=1)
    inv = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    coeffs = np.matmul(
        V, (inv * np.matmul(np.swapaxes(V, -1, -2), b[..., None])[..., 0])[..., None]
    )
    return coeffs[..., 0], degenerate


CHOLESKY_CONDITION = 1e5
"""Normal equations whose condition bound exceeds this are solved by :func:`_least_norm`."""


def _solve_fit(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r""":func:`_least_norm` by Cholesky where that is the same solution, (n, m) and (n,).

    A row is solved by Cholesky (:func:`_cholesky`) when its factor exists and the bound
    :math:`\operatorname{tr}(A)\,\operatorname{tr}(A^{-1}) \ge \lambda_{max}/\lambda_{min}`
    is below :data:`CHOLESKY_CONDITION`. Then no eigenvalue is under ``FIT_RCOND`` (1e-9)
    times the largest, so :func:`_least_norm` keeps them all and solves the same regular
    system: both are backward stable and differ by about the condition times the rounding
    unit, 1e-11 at most, relative. The other rows go to :func:`_least_norm`.
    """
    x, L_inv = _cholesky(A, b)
    bound = np.trace(A, axis1=-2, axis2=-1) * np.sum(L_inv * L_inv, axis=(-2, -1))
    good = np.isfinite(bound) & (bound < CHOLESKY_CONDITION)
    degenerate = np.zeros(len(A), dtype=bool)
    bad = np.flatnonzero(~good)
    if len(bad):
        x[bad], degenerate[bad] = _least_norm(A[bad], b[bad])
    return x, degenerate


def _cholesky(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x = A^-1 b (n, m) and L^-1 (n, m, m), A = L L^T, for small symmetric A (n, m, m),
    vectorised over n; NaN where A is not positive definite."""
    m = b.shape[1]
    L = np.zeros_like(A)
    with np.errstate(invalid="ignore", divide="ignore"):
        for j in range(m):
            d = A[:, j, j] - np.sum(L[:, j, :j] ** 2, axis=1)
            L[:, j, j] = np.sqrt(np.where(d > 0, d, np.nan))
            below = A[:, j + 1 :, j] - np.matmul(L[:, j + 1 :, :j], L[:, j, :j, None])[..., 0]
            L[:, j + 1 :, j] = below / L[:, j, j, None]
        L_inv = np.zeros_like(A)
        eye = np.eye(m)
        for i in range(m):  # forward substitution, L L^-1 = I, row by row
            rest = np.matmul(L[:, i, None, :i], L_inv[:, :i, :])[:, 0]
            L_inv[:, i, :] = (eye[i] - rest) / L[:, i, i, None]
        y = np.matmul(L_inv, b[..., None])
        x = np.matmul(np.swapaxes(L_inv, -1, -2), y)[..., 0]
    return x, L_inv


def quadric_shape_operator(
    mesh: trimesh.Trimesh,
    surface_points: np.ndarray,
    normals: np.ndarray,
    patch_radius: float,
    *,
    reference: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Quadric-fit dN (a-1)-(a-4) at points already on the surface, in the (t1, t2) basis.

    The core of :func:`surface_curvature` (``method="quadric"``), without projection or
    validation.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    surface_points : ndarray, shape (N, 3)
        Points on the surface.
    normals : ndarray, shape (N, 3)
        Their outward unit face normals; the result is in :func:`tangent_basis` of these.
    patch_radius : float
        Radius of the ball the quadric is fitted in (m).
    reference : bool
        Solve every fit's normal equations by eigendecomposition, untrimmed (the
        construction before :func:`_solve_fit`, kept to test that it is the same and to
        benchmark against).

    Returns
    -------
    shape_operator : ndarray, shape (N, 2, 2)
    degenerate : ndarray of bool, shape (N,)
    """
    cloud = surface_cloud(mesh, patch_radius)
    k = min(int(NEIGHBOUR_FACTOR * SAMPLES_PER_PATCH), len(cloud.points))
    n = len(surface_points)
    S = np.empty((n, 2, 2))
    degenerate = np.empty(n, dtype=bool)
    for start in range(0, n, CHUNK):
        sl = slice(start, start + CHUNK)
        S[sl], degenerate[sl] = _fit_chunk(
            cloud, surface_points[sl], normals[sl], patch_radius, k, reference
        )
    return S, degenerate
