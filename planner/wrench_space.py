r"""The classic wrench-space measures users compare with, read off the convex hulls of a
grasp's primitive wrenches: Ferrari-Canny epsilon of the L1 and the L-infinity grasp wrench
spaces, the hull volume, and the friction-cone form of the task measure of Definition 3-6.

Notation (docs/measures.md#ferrari-canny-epsilon): the columns of W (d x P) are the primitive
wrenches :math:`w_j = G f_j` of a grasp, the :math:`f_j` the edges of the linearised friction
cones, torques divided by the torque scale. These measures call qhull once per grasp, which
is inherent to them; :func:`epsilon_l1` first certifies, in one batched search, the grasps
whose hull misses the origin (their epsilon is 0).

- :math:`\epsilon_{L1}` (the sum of the normal forces at most 1): the radius of the largest
  origin-centred ball in :math:`\mathrm{conv}\{w_j\}`, 0 when the origin is not strictly
  inside, so that ``epsilon_l1 > 0`` is force closure; :func:`hull_volume` is the volume of
  the same hull.
- :math:`\epsilon_{L\infty}` (each normal force at most 1): the same radius for the Minkowski
  sum :math:`\bigoplus_i \mathrm{conv}(\{0\} \cup \{w_{ij}\}_j)`, found from its support
  function by expanding an inner polytope (:func:`epsilon_linf`).
- Definition 3-6 with the friction cones for K, not R^n
  (docs/measures.md#wrench-space-with-friction-cones): the smallest :math:`\alpha` with
  :math:`\alpha\,\mathrm{conv}(\{0\} \cup \{w_j\}) \supset A`, from the hull's facets
  (:func:`task_wrench_cone_scale`); with c = 0 and D_A = I, :math:`1/\alpha` is
  :math:`\epsilon_{L1}`.

:func:`wrench_space_measures` gives epsilon_l1, the hull volume and alpha of one grasp from
one hull. The Section 3 measures of G and J_h are :mod:`planner.quality`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import ConvexHull, QhullError

from planner.errors import InputError
from planner.tolerances import ABS_ZERO, HULL_PLANE_TOL, RANK_RTOL

__all__ = [
    "epsilon_l1",
    "epsilon_linf",
    "hull_volume",
    "task_wrench_cone_scale",
    "wrench_hull",
    "wrench_space_measures",
]


DIRECT_HULLS = 4
"""Up to this many grasps, epsilon_l1 calls qhull for each without the separation search."""


def wrench_hull(W: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    r"""Facets :math:`a_k \cdot w \le b_k` (unit :math:`a_k`) of the convex hull of the
    columns of W, or None when the hull is not full-dimensional.

    Parameters
    ----------
    W : array_like, shape (d, P)
    """
    hull = _hull(np.asarray(W, dtype=float).T)
    return None if hull is None else (hull.equations[:, :-1], -hull.equations[:, -1])


def _hull(points: np.ndarray, first: str | None = None) -> ConvexHull | None:
    """qhull of (P, d) points; None when they do not span d dimensions.

    Tried in turn, a QhullError falling through to the next: ``first``; unmerged facets
    verified by qhull ("Q0 Tv": in 6-D about 4x faster than the default exact pre-merges,
    and any hull that passes the check is right); the defaults; wide merges ("Q12") and,
    failing that, joggled input ("QJ") for nearly degenerate points that defeat the exact
    merging."""
    return _spanning_hull(points, first) if _spans(points) else None


def _spanning_hull(points: np.ndarray, first: str | None = None) -> ConvexHull | None:
    """:func:`_hull` of points known to span their space (no rank check)."""
    for options in ((first,) if first else ()) + ("Q0 Tv", None, "Qx Q12", "QJ"):
        try:
            return ConvexHull(points, qhull_options=options)
        except QhullError:
            continue
    return None


def _spans(points: np.ndarray) -> bool:
    """Whether (P, d) points span d dimensions (their differences have rank d)."""
    return (
        len(points) > points.shape[1]
        and np.linalg.matrix_rank(
            points[1:] - points[0], tol=RANK_RTOL * max(np.abs(points).max(), ABS_ZERO)
        )
        == points.shape[1]
    )


def _per_grasp(func: Callable[[np.ndarray], ArrayLike], W: np.ndarray) -> np.ndarray:
    W = np.asarray(W, dtype=float)
    if W.ndim == 2:
        return np.asarray(func(W))
    flat = W.reshape(-1, *W.shape[-2:])
    return np.array([func(w) for w in flat]).reshape(W.shape[:-2])


def _separated(W: np.ndarray, iterations: int = 64, rtol: float = 1e-9) -> np.ndarray:
    """Where the origin is certified strictly outside conv(columns of W), batched (N, d, P).

    Pairwise Frank-Wolfe steps towards the least-norm point x = W lam of the hull; a grasp
    is certified once some iterate has min_j x.w_j > rtol |x| max_j |w_j|, a checked
    separating hyperplane, so its epsilon is 0. Uncertified grasps prove nothing.
    """
    P = np.swapaxes(W, -1, -2)
    N, k, _ = P.shape
    scale = np.linalg.norm(P, axis=-1).max(axis=-1)
    lam = np.full((N, k), 1.0 / k)
    out = np.zeros(N, dtype=bool)
    active = np.arange(N)
    for _ in range(iterations):
        if active.size == 0:
            break
        Pa, la, rows = P[active], lam[active], np.arange(active.size)
        x = np.einsum("np,npd->nd", la, Pa)
        dots = np.einsum("npd,nd->np", Pa, x)
        s = dots.argmin(axis=-1)
        done = dots[rows, s] > rtol * np.linalg.norm(x, axis=-1) * scale[active]
        out[active[done]] = True
        a = np.where(la > 0, dots, -np.inf).argmax(axis=-1)
        step = Pa[rows, s] - Pa[rows, a]
        den = np.einsum("nd,nd->n", step, step)
        num = -np.einsum("nd,nd->n", x, step)
        g = np.clip(np.divide(num, den, out=np.zeros_like(den), where=den > 0), 0.0, la[rows, a])
        la[rows, s] += g
        la[rows, a] -= g
        lam[active] = la
        active = active[~done]
    return out


def _epsilon(W: np.ndarray) -> float:
    return _hull_epsilon(_hull(np.asarray(W, dtype=float).T))


def _hull_epsilon(hull: ConvexHull | None) -> float:
    """Ferrari-Canny epsilon of a hull (None: not full-dimensional, 0)."""
    if hull is None:
        return 0.0
    b = float(-hull.equations[:, -1].max())
    return b if b > HULL_PLANE_TOL else 0.0  # the origin on a facet is not force closure


def epsilon_l1(W: np.ndarray) -> np.ndarray:
    r"""Ferrari-Canny epsilon with the L1 grasp wrench space (sum of normal forces <= 1).

    The radius of the largest origin-centred ball inside :math:`\mathrm{conv}\{w_j\}` of the
    primitive wrenches (torques already divided by the torque scale); 0 when the origin is
    not inside, so ``epsilon_l1 > 0`` is force closure.

    Parameters
    ----------
    W : array_like, shape (..., d, P); one qhull call per grasp not certified outside by a
        batched separating-hyperplane search.
    """
    W = np.asarray(W, dtype=float)
    flat = W.reshape(-1, *W.shape[-2:])
    out = np.zeros(len(flat))
    # the batched separation search pays off on stacks; a few grasps go straight to qhull
    todo = np.arange(len(flat)) if len(flat) <= DIRECT_HULLS else np.flatnonzero(~_separated(flat))
    out[todo] = [_epsilon(w) for w in flat[todo]]
    return out.reshape(W.shape[:-2])


def hull_volume(W: np.ndarray) -> np.ndarray:
    """Volume of the L1 grasp wrench space conv{w_j}; 0 when not full-dimensional.

    W : array_like, shape (..., d, P).
    """

    def volume(w: np.ndarray) -> float:
        hull = _hull(w.T)
        return 0.0 if hull is None else float(hull.volume)

    return _per_grasp(volume, W)


def epsilon_linf(W_contacts: list[np.ndarray], rtol: float = 1e-10) -> float:
    r"""Ferrari-Canny epsilon with the L-infinity grasp wrench space (each normal force <= 1).

    The wrench space is the Minkowski sum :math:`P = \bigoplus_i
    \mathrm{conv}(\{0\} \cup \{w_{ij}\}_j)`: every finger pushes with a normal force between
    0 and 1. Its hull has up to :math:`\prod_i (P_i + 1)` vertices, too many to enumerate
    (4 contacts x 8 edges: 6561 points in 6-D), so epsilon is found from the support function
    :math:`h(u) = \sum_i \max(0, \max_j u \cdot w_{ij})` alone, by expanding an inner
    polytope (the "expanding polytope" idea of collision detection): take the facet
    :math:`a \cdot w \le b` of the inner hull nearest the origin; since the inner hull lies in
    P, :math:`b \le \epsilon \le h(a)`; stop when the bracket is below ``rtol`` times the
    wrench scale, else add the support point of :math:`a` (a vertex of P) and repeat.

    The expansion runs first on one hull in qhull's incremental mode, unverified and
    cheap (:func:`_expand_incremental`); its points then go to the verified expansion
    (:func:`_expand_verified`), which rebuilds a verified hull of them and returns at once
    when that hull confirms the bracket, and expands on, verified, when it does not (an
    incremental hull can drift). The answer always comes from a verified hull.

    Parameters
    ----------
    W_contacts : list of k arrays, shapes (d, P_i): each contact's primitive wrenches.
    rtol : float
        Relative width of the final bracket on epsilon.
    """
    if len(W_contacts) == 0:
        raise InputError("epsilon_linf: at least one contact is needed")
    W_contacts = [np.asarray(W, dtype=float) for W in W_contacts]
    d = W_contacts[0].shape[0]
    tol = rtol * max(sum(float(np.abs(W).max(initial=0.0)) for W in W_contacts), ABS_ZERO)
    support = _support_function(W_contacts)
    directions = np.vstack([np.eye(d), -np.eye(d), _spread_directions(d)])
    for count in (2 * d, len(directions)):
        points = np.unique(support(directions[:count])[1], axis=0)
        if _spans(points):
            break
    else:  # P is not full-dimensional: the origin is on its boundary
        return 0.0
    return _expand_verified(_expand_incremental(points, support, tol), support, tol)


Support = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""A support function of P (:func:`_support_function`): directions (q, d) -> h (q,), points."""


def _support_function(W_contacts: list[np.ndarray]) -> Support:
    """The support function of :func:`epsilon_linf`'s Minkowski sum P.

    Returns
    -------
    callable
        ``support(U)`` for directions U (m, d): h(u) (m,) and a maximiser (m, d) (a vertex
        of P) for each row: every finger pushes its best primitive wrench when that helps,
        nothing otherwise. All contacts at once: each contact's wrenches padded to the same
        count with copies of its last (a copy never changes a maximum).
    """
    width = max(W.shape[1] for W in W_contacts)
    stack = np.stack(
        [np.hstack([W] + [W[:, -1:]] * (width - W.shape[1])).T for W in W_contacts]
    )  # (k, width, d)
    contacts = np.arange(len(stack))[:, None]

    def support(U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values = stack @ U.T  # (k, width, m)
        best = values.argmax(axis=1)  # (k, m)
        top = np.take_along_axis(values, best[:, None, :], axis=1)[:, 0, :]
        helps = top > 0
        h = np.where(helps, top, 0.0).sum(axis=0)
        points = np.where(helps[:, :, None], stack[contacts, best], 0.0).sum(axis=0)
        return h, points

    return support


def _nearest_facets(hull: ConvexHull, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit normals, offsets and the indices of the ``count`` facets nearest the origin
    (nearest first) of a hull."""
    a, b = hull.equations[:, :-1], -hull.equations[:, -1]
    return a, b, np.argsort(b)[:count]


def _expand_incremental(points: np.ndarray, support: Support, tol: float) -> np.ndarray:
    """The expansion of :func:`epsilon_linf` on one unverified qhull in incremental mode.

    Stops when the nearest facet's bracket closes, when qhull keeps the facet whose
    support point was just added (the point lies within qhull's precision of it), when the
    nearest facet moves inwards (the hull drifted), after :data:`MAX_INCREMENTAL` steps, or
    on a qhull error. Nothing it finds is trusted: only its points (vertices of P) are
    returned, for the verified expansion.

    Parameters
    ----------
    points : ndarray, shape (p, d), full-dimensional points of P.
    support : callable, from :func:`_support_function`.
    tol : float
        Absolute width of the bracket.

    Returns
    -------
    points : ndarray, shape (q, d), q >= p; vertices of P.
    """
    try:
        hull = ConvexHull(points, incremental=True, qhull_options="Q0")
    except QhullError:
        return points
    previous, lowest = None, -np.inf
    try:
        for _ in range(MAX_INCREMENTAL):
            a, b, nearest = _nearest_facets(hull, INCREMENTAL_FACETS)
            h, new = support(a[nearest])
            facet = hull.equations[nearest[0]].copy()
            # the nearest offset of a growing hull never falls: if it does, the hull drifted
            drifted = b[nearest[0]] < lowest - tol
            same = previous is not None and np.array_equal(facet, previous)
            if h[0] - b[nearest[0]] <= tol or same or drifted:
                break
            previous, lowest = facet, b[nearest[0]]
            new = _distinct_rows(new[h - b[nearest] > tol])
            points = np.vstack([points, new])
            hull.add_points(new)
    except QhullError:
        pass
    finally:
        hull.close()
    return points


def _distinct_rows(points: np.ndarray) -> np.ndarray:
    """The distinct rows of a few points, in their order (``np.unique(axis=0)`` costs 0.2 ms
    on four rows)."""
    return np.array(list(dict.fromkeys(map(tuple, points.tolist()))), dtype=float).reshape(
        -1, points.shape[1]
    )


def _expand_verified(points: np.ndarray, support: Support, tol: float) -> float:
    """:func:`epsilon_linf` from its points, answered on a verified hull.

    The expansion goes on from a verified hull of ``points``; each expansion rebuilds the
    hull, unverified ("Q0", cheaper) until the bracket closes, and the answer of an
    unverified hull is confirmed on a verified rebuild of the same points (the expansion
    goes on if its nearest facet moved).

    Parameters
    ----------
    points : ndarray, shape (p, d), full-dimensional points of P.
    support : callable, from :func:`_support_function`.
    tol : float
        Absolute width of the bracket.
    """
    hull, previous, verified = _spanning_hull(points), None, True
    for _ in range(MAX_EXPANSIONS):
        assert hull is not None, "points of P span d dimensions, and so do more points"
        a, b, nearest = _nearest_facets(hull, EXPAND_FACETS)
        h, new = support(a[nearest])
        if h[0] <= tol and verified:  # P lies in a . w <= 0: the origin is not inside
            return 0.0
        facet = hull.equations[nearest[0]]
        # done when the bracket closes, or when qhull kept the facet whose support point was
        # just added outside it: the point lies within qhull's own precision of the facet,
        # which bounds the bracket instead of tol
        same = previous is not None and np.array_equal(facet, previous)
        if h[0] <= tol or h[0] - b[nearest[0]] <= tol or same:
            if verified:
                return max(0.0, float(b[nearest[0]]))
            hull, previous, verified = _spanning_hull(points), None, True
            continue
        previous = facet.copy()
        # rebuilt, not qhull's incremental mode (its hulls drifted on some YCB grasps: the
        # nearest facet moved inwards)
        points = np.vstack([points, new])
        hull, verified = _spanning_hull(points, first="Q0"), False
    raise RuntimeError(  # pragma: no cover - each step removes the nearest facet
        f"epsilon_linf: no convergence in {MAX_EXPANSIONS} expansions"
    )


EXPAND_FACETS = 4
"""Support points added per expansion of :func:`epsilon_linf`'s inner polytope."""
MAX_EXPANSIONS = 10_000
"""A bound on :func:`epsilon_linf`'s expansions (each adds a vertex of P; never reached)."""
INCREMENTAL_FACETS = 4
"""Support points added per step of :func:`_expand_incremental`."""
MAX_INCREMENTAL = 32
"""A bound on the unverified incremental expansions of :func:`epsilon_linf` (the sphere and
YCB grasps of the tests take 7 to 10); the verified expansion goes on from there."""


def _spread_directions(d: int, count: int = 64) -> np.ndarray:
    """Fixed, well-spread unit directions (a seeded sample), shape (count, d)."""
    u = np.random.default_rng(0).normal(size=(count, d))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def task_wrench_cone_scale(
    W: np.ndarray, D_A: np.ndarray, center: np.ndarray | None = None
) -> float:
    r"""The smallest :math:`\alpha` with
    :math:`\alpha\,\mathrm{conv}(\{0\} \cup \{w_j\}) \supset A`.

    Definition 3-6 with the friction cones K and the ball :math:`O_\gamma` replaced by contact
    forces whose normal components sum to at most :math:`\gamma`
    (docs/measures.md#wrench-space-with-friction-cones): the reachable wrenches are the hull of the
    primitive wrenches and the origin, with facets :math:`a_k \cdot w \le b_k`, and the ellipsoid
    :math:`A = c + D_A(\text{ball})` fits iff :math:`a_k \cdot c + |D_A^T a_k| \le \alpha b_k` for
    all k, so

    .. math:: \alpha = \max_k (a_k \cdot c + |D_A^T a_k|) / b_k .

    Facets through the origin (:math:`b_k = 0`) allow any :math:`\alpha` if the ellipsoid
    lies on their inner side and none otherwise. With c = 0, D_A = I, 1/alpha is the
    Ferrari-Canny epsilon (:func:`epsilon_l1`).

    Parameters
    ----------
    W : array_like, shape (d, P), primitive wrenches in the task's frame and units.
    D_A : array_like, shape (d, d)
    center : array_like, shape (d,), optional

    Returns
    -------
    alpha : float; ``inf`` when no scaling of the hull contains the ellipsoid.
    """
    W = np.asarray(W, dtype=float)
    return _cone_scale(_origin_hull_facets(W), D_A, center)


def _origin_hull_facets(W: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`wrench_hull` of the columns of W (d, P) and the origin."""
    return wrench_hull(np.hstack([np.zeros((W.shape[0], 1)), W]))


def _cone_scale(
    facets: tuple[np.ndarray, np.ndarray] | None, D_A: np.ndarray, center: np.ndarray | None
) -> float:
    """:func:`task_wrench_cone_scale` from the facets (a, b) of conv({0} U {w_j}) (None:
    not full-dimensional)."""
    if facets is None:
        return np.inf
    D_A = np.asarray(D_A, dtype=float)
    a, b = facets
    c = np.zeros(a.shape[1]) if center is None else np.asarray(center, dtype=float)
    need = a @ c + np.linalg.norm(a @ D_A, axis=-1)
    through_origin = b <= HULL_PLANE_TOL
    if np.any(through_origin & (need > HULL_PLANE_TOL)):
        return np.inf
    ratios = need[~through_origin] / b[~through_origin]
    return float(max(0.0, ratios.max())) if ratios.size else 0.0


def wrench_space_measures(
    W: np.ndarray,
    scale: np.ndarray,
    D_A: np.ndarray | None = None,
    center: np.ndarray | None = None,
) -> dict[str, float]:
    r""":func:`epsilon_l1` and :func:`hull_volume` of one grasp's scaled primitive wrenches
    and, with a task, :func:`task_wrench_cone_scale` of the unscaled ones, from one hull.

    The hull of the scaled wrenches :math:`S w_j` (S = diag(scale)) gives epsilon and the
    volume. When epsilon > 0 the origin lies inside it, so :math:`\mathrm{conv}(\{0\} \cup
    \{w_j\}) = S^{-1} \mathrm{conv}\{S w_j\}`, whose facets are those of the scaled hull
    mapped back: :math:`a \cdot S w \le b` is :math:`(S a) \cdot w \le b`, normalised by
    :math:`|S a|`. Otherwise the hull with the origin is built on its own.

    Parameters
    ----------
    W : array_like, shape (d, P)
        Primitive wrenches in the task's frame and units.
    scale : array_like, shape (d,)
        Positive factors of the classic metrics' units (1 for forces, one over the torque
        scale for torques).
    D_A : array_like, shape (d, d), optional
        The task's wrench ellipsoid; without it no cone scale is computed.
    center : array_like, shape (d,), optional

    Returns
    -------
    dict
        ``epsilon_l1``, ``hull_volume`` and, with ``D_A``, ``task_cone_scale`` (alpha):
        equal to those functions' values (the cone scale to rounding).
    """
    W, scale = np.asarray(W, dtype=float), np.asarray(scale, dtype=float)
    hull = _hull((scale[:, None] * W).T)
    epsilon = _hull_epsilon(hull)
    out = {"epsilon_l1": epsilon, "hull_volume": 0.0 if hull is None else float(hull.volume)}
    if D_A is not None:
        # epsilon > 0 only on a hull
        facets = (
            _unscaled_facets(hull, scale)
            if hull is not None and epsilon > 0
            else _origin_hull_facets(W)
        )
        out["task_cone_scale"] = _cone_scale(facets, D_A, center)
    return out


def _unscaled_facets(hull: ConvexHull, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The facets (unit a, b) of diag(scale)^-1 conv(hull's points)."""
    a = hull.equations[:, :-1] * scale
    norm = np.linalg.norm(a, axis=1)
    return a / norm[:, None], -hull.equations[:, -1] / norm
