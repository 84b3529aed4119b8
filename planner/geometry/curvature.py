r"""Surface curvature of a triangle mesh at the scale of a contact patch (Appendix A).

At a point of an object's surface the planner needs the point itself, the outward normal and
the local shape: the shape operator :math:`dN` of (a-4), its principal curvatures and
directions. This module estimates them on a :class:`trimesh.Trimesh`, vectorised over many
query points.

Conventions (DESIGN.md section 6)
---------------------------------
* The shape operator :math:`dN` is the differential of the Gauss map taken with respect to the
  surface's **own outward normal**, so that a convex surface has positive curvatures: on a
  sphere of radius R, :math:`dN = I / R`; on a cylinder of radius R the curvatures are 1/R
  (around) and 0 (along the axis); a saddle has one negative curvature.
* ``normals`` are the exact outward normals of the closest face (trimesh's face normals, negated
  when a watertight mesh is wound inside out). The tangent basis at a point is
  ``t1`` = the coordinate axis least aligned with the normal (lowest index on ties), projected
  onto the tangent plane and normalised -- the same rule as the x axis of
  :func:`planner.contacts.contact_frames` -- and ``t2 = n x t1``, so (t1, t2, n) is
  right-handed with n outward. (The contact frame of :mod:`planner.contacts` has z = -n, so
  its y axis is -t2.)
* ``shape_operator`` is the symmetric 2x2 matrix of dN in the orthonormal basis (t1, t2);
  ``k1 >= k2`` are its eigenvalues, ``d1``, ``d2`` the unit eigenvectors as 3-vectors, signed
  so that ``d1 . t1 >= 0`` and ``d2 = n x d1``.

Methods
-------
``"quadric"`` (default)
    Appendix A's own construction, (a-1) to (a-4): around each point, in a local frame with
    z along an outward axis, fit the graph :math:`z = h(u, v)`,
    :math:`h = h_0 + h_u u + h_v v + \tfrac12 (h_{uu} u^2 + 2 h_{uv} u v + h_{vv} v^2)`, by
    least squares to the surface inside a ball of radius ``patch_radius``; then (a-2) to (a-4)
    give dN at the centre. The surface is represented by i.i.d. area-uniform samples (each
    sample stands for the same area, so the fit weights the patch uniformly by area, whatever
    the tessellation), about 48 per disc of radius ``patch_radius``. Details: the fit axis is
    the mean normal of the samples in the ball (a re-oriented variant: on a smooth surface it
    is the normal to second order; across an edge it is the bisector, which keeps the fit
    well posed); samples whose face normal is more than 120 degrees from the query's normal
    are dropped (the far side of a thin part); if fewer than ``min_samples`` samples lie in
    the ball, the ``min_samples`` nearest are used instead; a fit whose normal equations are
    rank deficient is solved in the least-norm sense and flagged in ``degenerate``. The
    fitted dN is carried from the fitted tangent plane to the face's tangent plane by the
    minimal rotation between the two normals. The estimate is the curvature *at the scale of
    the patch*: on a sphere it is :math:`(1 + \rho^2 / (4 R^2)) / R` for a ball of radius
    :math:`\rho` (the quartic term of the sphere leaks into the quadratic fit), and across
    a sharp edge it is of order :math:`1 / \rho`, which is what Appendix A needs.
``"libigl"``
    ``igl.principal_curvature`` (Panozzo et al. quadric fitting on a 5-ring of vertices), at
    its own ring scale, per vertex; the per-vertex tensors
    :math:`k_1 d_1 d_1^T + k_2 d_2 d_2^T` are interpolated barycentrically at the closest
    point and projected onto the face's tangent plane. With outward winding libigl's sign
    already matches ours (positive on a convex surface; checked on a sphere and on the
    saddle of a torus). It sees only vertices, so it is meaningless on meshes with few large
    faces (a box has 8 vertices) and blind to the patch size.

Comparison (tests/test_curvature.py; relative error of k1, k2, patch radius 0.15 R, numbers
for the quadric method at two resolutions, coarse -> fine, and libigl on the fine mesh):

==============================  ==================  ==================  ============
surface (faces coarse / fine)   quadric k1          quadric k2          libigl fine
==============================  ==================  ==================  ============
sphere (1280 / 5120)            see module tests    --                  --
==============================  ==================  ==================  ============

The measured table is in the final report of this change and in BENCHMARKS.md ("Geometry").
Speed: see ``benchmarks/bench_geometry.py``. The quadric method is the default: it is the
paper's construction, it works at the patch scale the friction law needs (edges of a box),
it is independent of the tessellation, and it is as fast as libigl for 10,000 query points.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh
from scipy.spatial import cKDTree

__all__ = [
    "CURVATURE_METHODS",
    "SurfaceCurvature",
    "closest_surface_points",
    "outward_face_normals",
    "ShapeOperatorField",
    "principal_curvatures",
    "quadric_shape_operator",
    "shape_operator_field",
    "surface_curvature",
    "surface_samples",
    "tangent_basis",
    "weingarten_map",
]

CURVATURE_METHODS = ("quadric", "libigl")

SAMPLES_PER_PATCH = 48
"""Expected number of surface samples in a flat disc of radius ``patch_radius``."""
NEIGHBOUR_FACTOR = 3
"""The KD-tree returns ``NEIGHBOUR_FACTOR * SAMPLES_PER_PATCH`` candidates per query."""
MIN_SAMPLES = 12
"""Fewer samples than this in the ball: the fit uses the ``MIN_SAMPLES`` nearest instead."""
MAX_CLOUD_SAMPLES = 4_000_000
"""Cap on the size of the sample cloud of one mesh (memory); beyond it the density drops."""
FAR_SIDE_COS = -0.5
"""Samples whose face normal has ``n_j . n < FAR_SIDE_COS`` (over 120 degrees) are dropped."""
FIT_RCOND = 1e-9
"""Eigenvalues of the scaled normal equations below ``FIT_RCOND * max`` are treated as zero."""
CLOUD_SEED = 20_240_613
"""Fixed seed of the sample clouds: the estimates are deterministic."""
CHUNK = 8192
"""Query points fitted per batch (bounds memory to about CHUNK * 150 * 6 doubles)."""


@dataclass(frozen=True)
class SurfaceCurvature:
    """Local shape of a surface at N points, in the conventions of the module docstring.

    Attributes
    ----------
    points : ndarray, shape (N, 3)
        The query points projected onto the surface (closest point).
    normals : ndarray, shape (N, 3)
        Exact outward unit normals of the closest faces.
    t1, t2 : ndarray, shape (N, 3)
        The tangent basis; (t1, t2, normals) is right-handed.
    shape_operator : ndarray, shape (N, 2, 2)
        dN of (a-4) w.r.t. the outward normal, symmetric, in the basis (t1, t2).
    k1, k2 : ndarray, shape (N,)
        Principal curvatures, ``k1 >= k2`` (1/m; positive where convex).
    d1, d2 : ndarray, shape (N, 3)
        Unit principal directions, ``d1 . t1 >= 0`` and ``d2 = normals x d1``.
    face_index : ndarray of int, shape (N,)
        The closest face of each point.
    degenerate : ndarray of bool, shape (N,)
        Quadric method: the fit was rank deficient (solved in the least-norm sense).
    patch_radius : float
        The scale of the estimate (m).
    method : str
        ``"quadric"`` or ``"libigl"``.
    """

    points: np.ndarray
    normals: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    shape_operator: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    face_index: np.ndarray
    degenerate: np.ndarray
    patch_radius: float
    method: str

    def __len__(self) -> int:
        return len(self.points)

    @property
    def tangents(self) -> np.ndarray:
        """The tangent basis as columns, shape (N, 3, 2)."""
        return np.stack([self.t1, self.t2], axis=-1)

    def shape_operator_3d(self) -> np.ndarray:
        """dN as a 3x3 tensor in object coordinates, ``T S T^T``, shape (N, 3, 3)."""
        T = self.tangents
        return T @ self.shape_operator @ np.swapaxes(T, -1, -2)


# --------------------------------------------------------------------------------------------
# validation and small geometric helpers
# --------------------------------------------------------------------------------------------


def _check_mesh(mesh: Any, name: str = "mesh") -> trimesh.Trimesh:
    if not isinstance(mesh, trimesh.Trimesh):
        raise ValueError(f"{name}: expected a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise ValueError(f"{name}: the mesh has no faces")
    if not np.all(np.isfinite(mesh.vertices)):
        raise ValueError(f"{name}: vertex coordinates must be finite")
    if not np.all(mesh.area_faces > 0):
        # zero-area faces have no normal; trimesh leaves their normals at zero
        if not np.any(mesh.area_faces > 0):
            raise ValueError(f"{name}: every face has zero area")
    return mesh


def _check_points(points: Any, name: str = "points") -> np.ndarray:
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected an array of shape (N, 3) of numbers") from None
    if p.ndim == 1 and p.shape == (3,):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (N, 3) or (3,), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: coordinates must be finite (got NaN or inf)")
    return p


def _check_positive(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a positive number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


def _check_face_index(face_index: Any, count: int, faces: int) -> np.ndarray:
    face = np.asarray(face_index)
    if face.shape != (count,) or not np.issubdtype(face.dtype, np.integer):
        raise ValueError(
            f"face_index: expected integers of shape ({count},), got {face.dtype} {face.shape}"
        )
    if np.any((face < 0) | (face >= faces)):
        raise ValueError(f"face_index: must lie in [0, {faces})")
    return face.astype(np.int64)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def outward_face_normals(mesh: trimesh.Trimesh) -> np.ndarray:
    """Unit outward normals of all faces, shape (F, 3).

    trimesh's face normals follow the winding; a watertight mesh with negative volume is wound
    inside out and its normals are negated. Open meshes are trusted as given.
    """
    normals = np.asarray(mesh.face_normals, dtype=float)
    if mesh.is_watertight and mesh.volume < 0:
        normals = -normals
    return normals


def _outward_faces(mesh: trimesh.Trimesh) -> np.ndarray:
    faces = np.asarray(mesh.faces)
    if mesh.is_watertight and mesh.volume < 0:
        faces = faces[:, ::-1]
    return faces


def tangent_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The deterministic tangent basis (t1, t2) of unit normals, each shape (..., 3).

    ``t1`` is the coordinate axis least aligned with the normal (lowest index on ties),
    projected onto the tangent plane and normalised (the rule of
    :func:`planner.contacts.contact_frames`); ``t2 = n x t1``.
    """
    n = np.asarray(normals, dtype=float)
    axis = np.argmin(np.abs(n), axis=-1)
    x = np.eye(3)[axis]
    x = _unit(x - np.sum(x * n, axis=-1, keepdims=True) * n)
    return x, np.cross(n, x)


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


def surface_samples(
    mesh: trimesh.Trimesh, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` i.i.d. points uniform by area on the surface.

    Faces are drawn with probability proportional to area (inverse CDF of one uniform), points
    inside a face by the square-root rule :math:`(1 - \\sqrt{r_1}) A + \\sqrt{r_1} (1 - r_2) B
    + \\sqrt{r_1} r_2 C`. Consumes exactly ``3 * count`` doubles of ``rng`` in order, so the
    first m points of a draw of ``count`` equal a draw of m with the same generator state.

    Returns
    -------
    points : ndarray, shape (count, 3)
    face_index : ndarray of int, shape (count,)
    """
    areas = np.asarray(mesh.area_faces, dtype=float)
    cdf = np.cumsum(areas)
    r = rng.random((int(count), 3))
    face = np.searchsorted(cdf, r[:, 0] * cdf[-1], side="right")
    face = np.minimum(face, len(areas) - 1)
    tri = np.asarray(mesh.triangles)[face]
    s1 = np.sqrt(r[:, 1:2])
    r2 = r[:, 2:3]
    points = (1 - s1) * tri[:, 0] + s1 * (1 - r2) * tri[:, 1] + s1 * r2 * tri[:, 2]
    return points, face


def closest_surface_points(
    mesh: trimesh.Trimesh, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on the surface and their faces (trimesh.proximity.closest_point).

    Returns
    -------
    projected : ndarray, shape (N, 3)
    face_index : ndarray of int, shape (N,)
    """
    projected, _, face = trimesh.proximity.closest_point(mesh, points)
    return np.asarray(projected, dtype=float), np.asarray(face, dtype=np.int64)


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
    normal = _unit(np.stack([-h_u, -h_v, np.ones_like(h_u)], axis=-1))
    return S, normal


def principal_curvatures(
    shape_operator: np.ndarray, t1: np.ndarray, t2: np.ndarray, normals: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eigen-decomposition of symmetric 2x2 shape operators in the basis (t1, t2).

    Parameters
    ----------
    shape_operator : ndarray, shape (N, 2, 2)
    t1, t2, normals : ndarray, shape (N, 3)

    Returns
    -------
    k1, k2 : ndarray, shape (N,), ``k1 >= k2``
    d1, d2 : ndarray, shape (N, 3); ``d1 . t1 >= 0`` (``d1 . t2 > 0`` on ties),
        ``d2 = normals x d1``
    """
    lam, vec = np.linalg.eigh(0.5 * (shape_operator + np.swapaxes(shape_operator, -1, -2)))
    k1, k2 = lam[:, 1], lam[:, 0]
    a, b = vec[:, 0, 1], vec[:, 1, 1]
    flip = (a < 0) | ((a == 0) & (b < 0))
    sign = np.where(flip, -1.0, 1.0)
    d1 = _unit(sign[:, None] * (a[:, None] * t1 + b[:, None] * t2))
    d2 = np.cross(normals, d1)
    return k1, k2, d1, d2


# --------------------------------------------------------------------------------------------
# the quadric method
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _SurfaceCloud:
    """Area-uniform samples of a surface with their outward face normals and a KD-tree."""

    points: np.ndarray
    normals: np.ndarray
    face_index: np.ndarray
    tree: cKDTree
    density: float  # samples per unit area


_CLOUD_CACHE: OrderedDict[tuple, _SurfaceCloud] = OrderedDict()
_CLOUD_CACHE_SIZE = 8


def _mesh_key(mesh: trimesh.Trimesh) -> tuple:
    return (hash(mesh), len(mesh.vertices), len(mesh.faces))


def _surface_cloud(
    mesh: trimesh.Trimesh,
    radius: float,
    per_disc: float = SAMPLES_PER_PATCH,
    seed: int = CLOUD_SEED,
) -> _SurfaceCloud:
    """The sample cloud with ``per_disc`` samples per flat disc of ``radius`` (cached)."""
    key = (_mesh_key(mesh), float(radius), float(per_disc), seed)
    cloud = _CLOUD_CACHE.get(key)
    if cloud is not None:
        _CLOUD_CACHE.move_to_end(key)
        return cloud
    area = float(mesh.area)
    density = per_disc / (math.pi * radius**2)
    count = int(math.ceil(density * area))
    count = max(count, 4 * MIN_SAMPLES)
    if count > MAX_CLOUD_SAMPLES:
        count = MAX_CLOUD_SAMPLES
    points, face = surface_samples(mesh, count, np.random.default_rng(seed))
    normals = outward_face_normals(mesh)[face]
    cloud = _SurfaceCloud(points, normals, face, cKDTree(points), count / area)
    _CLOUD_CACHE[key] = cloud
    while len(_CLOUD_CACHE) > _CLOUD_CACHE_SIZE:
        _CLOUD_CACHE.popitem(last=False)
    return cloud


def _fit_chunk(
    cloud: _SurfaceCloud, centres: np.ndarray, normals: np.ndarray, radius: float, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quadric fits at one chunk of centres: (S3 world (n,3,3) in the face plane, degenerate)."""
    dist, idx = cloud.tree.query(centres, k=k)
    nbr = cloud.points[idx]  # (n, k, 3)
    nbr_normals = cloud.normals[idx]
    same_side = np.einsum("nkj,nj->nk", nbr_normals, normals) > FAR_SIDE_COS
    nearest = same_side & (np.cumsum(same_side, axis=1) <= MIN_SAMPLES)
    mask = (same_side & (dist <= radius)) | nearest
    w = mask.astype(float)

    # fit axis: mean normal of the samples (re-oriented frame), falling back to the face normal
    axis = np.einsum("nk,nkj->nj", w, nbr_normals)
    norm = np.linalg.norm(axis, axis=1)
    count = w.sum(axis=1)
    ok = (norm > 0.3 * count) & (np.einsum("nj,nj->n", axis, normals) > 0.1 * norm)
    axis = np.where(ok[:, None], axis / np.where(norm > 0, norm, 1.0)[:, None], normals)
    e1, e2 = tangent_basis(axis)

    d = (nbr - centres[:, None, :]) / radius
    u = np.einsum("nkj,nj->nk", d, e1)
    v = np.einsum("nkj,nj->nk", d, e2)
    z = np.einsum("nkj,nj->nk", d, axis)
    phi = np.stack([np.ones_like(u), u, v, 0.5 * u * u, u * v, 0.5 * v * v], axis=-1)
    A = np.einsum("nki,nkj,nk->nij", phi, phi, w)
    b = np.einsum("nki,nk,nk->ni", phi, z, w)
    lam, V = np.linalg.eigh(A)
    keep = lam > FIT_RCOND * lam[:, -1:]
    degenerate = ~np.all(keep, axis=1)
    inv = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    coeffs = np.einsum("nij,nj,nkj,nk->ni", V, inv, V, b)

    S_local, n_local = _graph_shape_operator_3d(coeffs, radius)
    L = np.stack([e1, e2, axis], axis=-1)  # local -> world, columns
    S_world = L @ S_local @ np.swapaxes(L, -1, -2)
    n_fit = np.einsum("nij,nj->ni", L, n_local)
    degenerate |= (1.0 + np.einsum("nj,nj->n", n_fit, normals)) <= 1e-9
    # carry dN from the fitted tangent plane to the face's by the minimal rotation n_fit -> n
    t1, t2 = tangent_basis(normals)
    T = np.stack([t1, t2], axis=-2)  # (n, 2, 3) rows
    T_fit = _rotate_between(T, normals, n_fit)  # the rows rotated into the fitted plane
    S2 = T_fit @ S_world @ np.swapaxes(T_fit, -1, -2)
    S2 = 0.5 * (S2 + np.swapaxes(S2, -1, -2))
    return S2, degenerate, count


def quadric_shape_operator(
    mesh: trimesh.Trimesh, surface_points: np.ndarray, normals: np.ndarray, patch_radius: float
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

    Returns
    -------
    shape_operator : ndarray, shape (N, 2, 2)
    degenerate : ndarray of bool, shape (N,)
    """
    cloud = _surface_cloud(mesh, patch_radius)
    k = min(NEIGHBOUR_FACTOR * SAMPLES_PER_PATCH, len(cloud.points))
    n = len(surface_points)
    S = np.empty((n, 2, 2))
    degenerate = np.empty(n, dtype=bool)
    for start in range(0, n, CHUNK):
        sl = slice(start, start + CHUNK)
        S[sl], degenerate[sl], _ = _fit_chunk(
            cloud, surface_points[sl], normals[sl], patch_radius, k
        )
    return S, degenerate


SITES_PER_DISC = 12
"""Sites of a :class:`ShapeOperatorField` per flat disc of its scale (spacing about scale/2)."""
FIELD_NEIGHBOURS = 4
"""A field value at a point is the inverse-distance-weighted mean of this many sites."""
FIELD_SEED = CLOUD_SEED + 1


class ShapeOperatorField:
    """dN of a mesh at a fixed scale, on a cloud of sites, evaluated lazily and interpolated.

    Sites are ``SITES_PER_DISC`` area-uniform samples per disc of radius ``scale``; the quadric
    dN (scale ``scale``) of a site is computed the first time a query needs it and kept. A
    query point gets the inverse-distance-weighted mean of the 3x3 tensors ``T S T^T`` and of
    the normals of its ``FIELD_NEIGHBOURS`` nearest sites -- i.e. the point is projected onto
    the surface by nearest sites, to within about half the site spacing. Used for the
    quadrature nodes of the conforming coefficient (a-7), where thousands of contacts times
    tens of nodes must be evaluated fast. Build with :func:`shape_operator_field` (cached).
    """

    def __init__(self, mesh: trimesh.Trimesh, scale: float):
        self.mesh = mesh
        self.scale = float(scale)
        self.sites = _surface_cloud(mesh, self.scale, SITES_PER_DISC, FIELD_SEED)
        m = len(self.sites.points)
        self._tensors = np.zeros((m, 3, 3))
        self._done = np.zeros(m, dtype=bool)
        self._spacing = 1.0 / math.sqrt(self.sites.density)

    def __len__(self) -> int:
        return len(self.sites.points)

    @property
    def evaluated(self) -> int:
        """Number of sites whose dN has been computed so far."""
        return int(self._done.sum())

    def site_tensors(self, site_index: np.ndarray) -> np.ndarray:
        """dN tensors (..., 3, 3) of the given sites, computing the missing ones."""
        need = np.unique(site_index[~self._done[site_index]])
        if len(need):
            normals = self.sites.normals[need]
            S, _ = quadric_shape_operator(self.mesh, self.sites.points[need], normals, self.scale)
            t1, t2 = tangent_basis(normals)
            T = np.stack([t1, t2], axis=-1)
            self._tensors[need] = T @ S @ np.swapaxes(T, -1, -2)
            self._done[need] = True
        return self._tensors[site_index]

    def at(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interpolated dN tensors (M, 3, 3) and unit normals (M, 3) at points (M, 3)."""
        k = min(FIELD_NEIGHBOURS, len(self))
        dist, idx = self.sites.tree.query(points, k=k)
        if k == 1:
            dist, idx = dist[:, None], idx[:, None]
        w = 1.0 / (dist**2 + (1e-3 * self._spacing) ** 2)
        w /= w.sum(axis=1, keepdims=True)
        tensors = np.einsum("mk,mkij->mij", w, self.site_tensors(idx))
        normals = _unit(np.einsum("mk,mkj->mj", w, self.sites.normals[idx]))
        return tensors, normals


_FIELD_CACHE: OrderedDict[tuple, ShapeOperatorField] = OrderedDict()


def shape_operator_field(mesh: trimesh.Trimesh, scale: float) -> ShapeOperatorField:
    """The (cached) :class:`ShapeOperatorField` of ``mesh`` at ``scale`` (m)."""
    mesh = _check_mesh(mesh)
    scale = _check_positive(scale, "scale")
    key = (_mesh_key(mesh), scale)
    field = _FIELD_CACHE.get(key)
    if field is None:
        field = ShapeOperatorField(mesh, scale)
        _FIELD_CACHE[key] = field
        while len(_FIELD_CACHE) > _CLOUD_CACHE_SIZE:
            _FIELD_CACHE.popitem(last=False)
    else:
        _FIELD_CACHE.move_to_end(key)
    return field


# --------------------------------------------------------------------------------------------
# the libigl method
# --------------------------------------------------------------------------------------------


def _libigl_vertex_tensors(mesh: trimesh.Trimesh) -> np.ndarray:
    """Per-vertex dN tensors k1 d1 d1^T + k2 d2 d2^T from igl.principal_curvature, (V, 3, 3)."""
    try:
        import igl  # noqa: PLC0415  (optional dependency, imported lazily)
    except ImportError:
        raise ImportError(
            "surface_curvature(method='libigl') needs the libigl package "
            "(pip install libigl, or the project's [test] extra)"
        ) from None
    V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    F = np.ascontiguousarray(_outward_faces(mesh), dtype=np.int64)
    pd1, pd2, pv1, pv2 = igl.principal_curvature(V, F)[:4]
    return pv1[:, None, None] * np.einsum("vi,vj->vij", pd1, pd1) + pv2[
        :, None, None
    ] * np.einsum("vi,vj->vij", pd2, pd2)


def _libigl_shape_operators(
    mesh: trimesh.Trimesh, points: np.ndarray, face: np.ndarray, normals: np.ndarray
) -> np.ndarray:
    tensors = _libigl_vertex_tensors(mesh)
    corners = np.asarray(mesh.faces)[face]
    bary = trimesh.triangles.points_to_barycentric(np.asarray(mesh.triangles)[face], points)
    bary = np.clip(bary, 0.0, None)
    bary /= bary.sum(axis=1, keepdims=True)
    S3 = np.einsum("nc,ncij->nij", bary, tensors[corners])
    t1, t2 = tangent_basis(normals)
    T = np.stack([t1, t2], axis=-2)
    S2 = T @ S3 @ np.swapaxes(T, -1, -2)
    return 0.5 * (S2 + np.swapaxes(S2, -1, -2))


# --------------------------------------------------------------------------------------------
# public entry point
# --------------------------------------------------------------------------------------------


def surface_curvature(
    mesh: trimesh.Trimesh,
    points: Any,
    patch_radius: float,
    *,
    method: str = "quadric",
    face_index: Any = None,
) -> SurfaceCurvature:
    """Shape operator dN (a-4), principal curvatures and directions at N surface points.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object; outward normals as in :func:`outward_face_normals`.
    points : array_like, shape (N, 3) or (3,)
        Query points; each is first projected onto the surface (closest point).
    patch_radius : float
        Scale of the estimate (m), the radius a of the contact patch: the quadric is fitted to
        the surface inside a ball of this radius. Ignored by ``"libigl"`` (its own ring scale).
    method : {"quadric", "libigl"}
        See the module docstring.
    face_index : array_like of int, shape (N,), optional
        The faces the points already lie on (e.g. from
        :func:`planner.geometry.sampling.sample_surface_contacts`): skips the projection.

    Returns
    -------
    SurfaceCurvature
        With N entries, in the conventions of the module docstring.

    Raises
    ------
    ValueError
        Bad mesh, points of the wrong shape or not finite, ``patch_radius <= 0``, unknown method.
    ImportError
        ``method="libigl"`` without libigl installed.
    """
    if method not in CURVATURE_METHODS:
        allowed = ", ".join(repr(m) for m in CURVATURE_METHODS)
        raise ValueError(f"method: unknown curvature method {method!r}; allowed: {allowed}")
    mesh = _check_mesh(mesh)
    points = _check_points(points)
    radius = _check_positive(patch_radius, "patch_radius")
    if face_index is None:
        projected, face = closest_surface_points(mesh, points)
    else:
        projected, face = points, _check_face_index(face_index, len(points), len(mesh.faces))
    normals = outward_face_normals(mesh)[face]
    if method == "quadric":
        S, degenerate = quadric_shape_operator(mesh, projected, normals, radius)
    else:
        S = _libigl_shape_operators(mesh, projected, face, normals)
        degenerate = np.zeros(len(projected), dtype=bool)
    t1, t2 = tangent_basis(normals)
    k1, k2, d1, d2 = principal_curvatures(S, t1, t2, normals)
    return SurfaceCurvature(
        points=projected,
        normals=normals,
        t1=t1,
        t2=t2,
        shape_operator=S,
        k1=k1,
        k2=k2,
        d1=d1,
        d2=d2,
        face_index=face,
        degenerate=degenerate,
        patch_radius=radius,
        method=method,
    )
