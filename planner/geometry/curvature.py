r"""Surface curvature of a triangle mesh at the scale of a contact patch (Appendix A).

At a point of an object's surface the planner needs the point itself, the outward normal and
the local shape: the shape operator :math:`dN` of (a-4), its principal curvatures and
directions. This module estimates them on a :class:`trimesh.Trimesh`, vectorised over many
query points.

Conventions (docs/measures.md#conforming-coefficient-and-friction-law)
--------------------------------------------------------------------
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
    (:func:`weingarten_map`) give dN at the centre. The surface is represented by a cloud of
    area-uniform samples, ``SAMPLES_PER_PATCH`` = 48 per flat disc of radius
    ``patch_radius``, stratified (each face gets its share of the samples, placed by a
    low-discrepancy sequence; built once per mesh and radius, cached) and lifted onto the
    Phong tessellation of the mesh with :math:`\alpha = 1/2` (``PHONG_ALPHA``): each flat
    point is blended with its projections onto the tangent planes of the face's corners,
    whose normals (:func:`corner_normals`) average the faces around the vertex that lie
    within 30 degrees (``CREASE_ANGLE``) of the face. With :math:`\alpha = 1/2` the lifted
    edge of a facet has the sag of the circular arc through its ends to leading order, so a
    coarse tessellation of a smooth surface is fitted as the smooth surface, even with a
    patch smaller than a facet, while faces across a sharper edge (a box) are not blended
    and stay exactly flat. Every sample stands for the same area, so the fit weights the
    patch uniformly by area whatever the tessellation: on a dense mesh it averages many
    small faces, on a coarse one (a box has 12 faces) it still sees the patch. Details: the
    fit axis is the mean normal of the samples in the ball (a re-oriented variant: on a
    smooth surface it is the normal to second order; across an edge it is the bisector,
    which keeps the fit well posed);
    samples whose face normal is more than 120 degrees from the query's normal are dropped
    (the far side of a thin part); if fewer than ``MIN_SAMPLES`` = 12 samples lie in the
    ball, the 12 nearest are used instead; the KD-tree returns at most 96 candidates, so a
    ball holding more surface than two flat discs is shrunk to its 96 nearest samples; a fit
    whose normal equations are rank deficient is solved in the least-norm sense and flagged
    in ``degenerate``. The fitted dN is carried from the fitted tangent plane to the face's
    tangent plane by the minimal rotation between the two normals. The estimate is the
    curvature *at the scale of the patch*: on a sphere it is
    :math:`(1 + \rho^2 / (4 R^2)) / R` for a ball of radius :math:`\rho` (the quartic term
    of the sphere leaks into the quadratic fit: 1 % at :math:`\rho = R / 5`), and across a
    sharp edge it is about :math:`2.8 / \rho`, which is what Appendix A needs.
``"libigl"``
    ``igl.principal_curvature`` (quadric fitting on a 5-ring of vertices, Panozzo et al.),
    at its own ring scale, per vertex; the per-vertex tensors
    :math:`k_1 d_1 d_1^T + k_2 d_2 d_2^T` are interpolated barycentrically at the closest
    point and projected onto the face's tangent plane. With outward winding (faces are
    reversed for a watertight mesh of negative volume) libigl's sign already matches ours:
    positive on a sphere, negative across the saddle of a torus. It sees only vertices, so it
    is meaningless on meshes with few large faces (a box has 8 vertices) and blind to the
    patch size.

Comparison (tests/test_curvature.py): error of k1 and k2 relative to the largest
:math:`|k|`, as max / rms in per cent over the test points, for the quadric at two patch
radii a and for libigl (its own scale):

=========================  ======  ===========  ===========  ===========
surface (test points)      faces   quadric, a   quadric,     libigl
                                                a / 2
=========================  ======  ===========  ===========  ===========
sphere R = 1, a = 0.2      1280    1.9 / 1.0    4.2 / 1.5    12.2 / 11.0
(60 random points)         5120    1.2 / 1.0    1.0 / 0.4    3.0 / 2.6
cylinder R = 1, a = 0.2    336     1.2 / 0.6    2.5 / 0.9    46.2 / 31.4
(revolve, 24 / 48 / 96     1248    0.8 / 0.5    0.3 / 0.1    49.3 / 15.0
sections, 30 points)       4800    0.9 / 0.5    0.2 / 0.1    2.1 / 1.5
ellipsoid (1, 0.7, 0.5),   1280    2.0 / 1.0    2.8 / 1.6    10.8 / 7.8
a = 0.1 (6 vertices)       5120    0.9 / 0.5    1.4 / 0.9    3.0 / 2.0
torus R = 1, r = 0.4,      4096    2.2 / 1.3    1.0 / 0.6    21.3 / 15.2
a = 0.12 (both equators)   16384   2.1 / 1.3    0.5 / 0.3    5.0 / 3.6
=========================  ======  ===========  ===========  ===========

At the larger radius the quadric's error is its truncation bias (1 % on the sphere, 2.25 %
around the torus tube), the same at both resolutions; at a / 2 the bias is four times
smaller and the discretisation error shows, shrinking with refinement. libigl needs finer
meshes (on the 48-section cylinder its 5-rings reach the caps).
Before the Phong lifting of the samples the quadric's errors on the coarse meshes were 4 to
10 times larger (e.g. 9.2 % on the 1280-face sphere at a = 0.2, 55 % at a = 0.1, where
the patch is smaller than a facet and the fit sees the flat facets and their creases).

Speed (benchmarks/bench_geometry.py, 10,000 points, a = 5 mm, 2-core Xeon; BENCHMARKS.md):
the quadric method takes 0.5 s (16k faces) to 0.95 s (100k faces) cold, building the
sample cloud, and 0.38 to 0.45 s warm (0.24 s of it without the closest-point projection)
-- its warm cost follows the number of points, not the mesh; the bare
``igl.principal_curvature`` call on the whole mesh takes 0.1 s and 0.66 to 1.0 s. The
quadric method is the default: it is the paper's construction, more accurate than libigl on
these surfaces and far more on coarse meshes, it works at the patch scale the friction law
needs (it sees the edges of a box), it is independent of the tessellation, and at 100k
faces it is about as fast as libigl cold and twice as fast warm.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from planner.cache import LRU, mesh_key
from planner.errors import InputError

__all__ = [
    "CURVATURE_METHODS",
    "ShapeOperatorField",
    "SurfaceCurvature",
    "closest_surface_points",
    "corner_normals",
    "outward_face_normals",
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
NEIGHBOUR_FACTOR = 2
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
CHUNK = 2048
"""Query points fitted per batch (small batches stay in cache)."""
PHONG_ALPHA = 0.5
"""Phong tessellation of the sample clouds: 1/2 gives a circular arc's sag to leading order."""
CREASE_ANGLE = math.radians(30.0)
"""Faces meeting at a vertex are blended into its corner normals only within this angle."""


# caches, keyed by planner.cache.mesh_key (trimesh's hash of the vertex and face data) and
# parameters
_CLOUD_CACHE_SIZE = 8
_CORNER_NORMALS: LRU[np.ndarray] = LRU(_CLOUD_CACHE_SIZE)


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
        Quadric: the fit was rank deficient (solved in the least-norm sense); libigl: a
        corner of the face is one of libigl's bad vertices.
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
        raise InputError(f"{name}: expected a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise InputError(f"{name}: the mesh has no faces")
    if not np.all(np.isfinite(mesh.vertices)):
        raise InputError(f"{name}: vertex coordinates must be finite")
    if not mesh.area > 0:
        raise InputError(f"{name}: the surface has zero area")
    return mesh


def _check_points(points: Any, name: str = "points") -> np.ndarray:
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of shape (N, 3) of numbers") from None
    if p.ndim == 1 and p.shape == (3,):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"{name}: expected shape (N, 3) or (3,), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{name}: coordinates must be finite (got NaN or inf)")
    return p


def _check_positive(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a positive number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise InputError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


def _check_face_index(face_index: Any, count: int, faces: int) -> np.ndarray:
    face = np.asarray(face_index)
    if face.shape != (count,) or not np.issubdtype(face.dtype, np.integer):
        raise InputError(
            f"face_index: expected integers of shape ({count},), got {face.dtype} {face.shape}"
        )
    if np.any((face < 0) | (face >= faces)):
        raise InputError(f"face_index: must lie in [0, {faces})")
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


_R2 = (0.7548776662466927, 0.5698402909980532)  # 1 / plastic number, its square


def _stratified_samples(
    mesh: trimesh.Trimesh, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """About ``count`` area-uniform points, stratified: low-discrepancy within each face.

    Faces get their share of ``count`` by systematic sampling of the area CDF (each face
    receives the floor or the ceiling of ``count * A_f / A``, with a random start); the
    j-th point of a face is the j-th point of an R2 Kronecker sequence with a random offset
    per face, folded onto the triangle (``u + v > 1 -> (1 - u, 1 - v)``). This halves or
    better the sampling noise of the fits compared with i.i.d. points on large faces.
    """
    areas = np.asarray(mesh.area_faces, dtype=float)
    cdf = np.cumsum(areas)
    positions = (np.arange(count) + rng.random()) * (cdf[-1] / count)
    face = np.minimum(np.searchsorted(cdf, positions, side="right"), len(areas) - 1)
    per_face = np.bincount(face, minlength=len(areas))  # face is sorted: runs of equal faces
    j = np.arange(count) - np.repeat(np.cumsum(per_face) - per_face, per_face)
    offsets = np.take(rng.random((len(areas), 2)), face, axis=0)
    u = np.mod(offsets[:, 0] + j * _R2[0], 1.0)
    v = np.mod(offsets[:, 1] + j * _R2[1], 1.0)
    fold = u + v > 1.0
    u, v = np.where(fold, 1.0 - u, u), np.where(fold, 1.0 - v, v)
    bary = np.stack([1.0 - u - v, u, v], axis=1)
    if PHONG_ALPHA > 0:
        return _phong_points(mesh, face, bary), face
    tri = np.asarray(mesh.triangles)[face]
    return np.einsum("nc,ncj->nj", bary, tri), face


def corner_normals(mesh: trimesh.Trimesh, crease_angle: float | None = None) -> np.ndarray:
    """Smooth normals at the corners of every face, shape (F, 3, 3), outward.

    The normal at corner j of face f is the angle-weighted mean of the outward normals of the
    faces around that vertex whose normal is within ``crease_angle`` (default
    ``CREASE_ANGLE``) of face f's: across a sharper edge (a box's) the faces are not blended,
    so each face keeps its own normal there.
    """
    crease = CREASE_ANGLE if crease_angle is None else crease_angle
    faces = np.asarray(mesh.faces)
    normals = outward_face_normals(mesh)
    angles = np.asarray(mesh.face_angles)
    vertex_faces = np.asarray(mesh.vertex_faces)  # (V, K), padded with -1
    out = np.empty((len(faces), 3, 3))
    cos_crease = math.cos(crease)
    for start in range(0, len(faces), 8192):
        f = slice(start, start + 8192)
        around = vertex_faces[faces[f]]  # (n, 3, K)
        valid = around >= 0
        g = np.where(valid, around, 0)
        n_g = normals[g]  # (n, 3, K, 3)
        same = np.einsum("nckj,nj->nck", n_g, normals[f]) > cos_crease
        at_vertex = faces[g] == faces[f][:, :, None, None]  # (n, 3, K, 3)
        weight = np.sum(np.where(at_vertex, angles[g], 0.0), axis=-1) * (valid & same)
        blended = np.einsum("nck,nckj->ncj", weight, n_g)
        norm = np.linalg.norm(blended, axis=-1, keepdims=True)
        out[f] = np.where(norm > 0, blended / np.where(norm > 0, norm, 1.0), normals[f][:, None])
    return out


def _phong_points(mesh: trimesh.Trimesh, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    r"""Points of the Phong tessellation (Boubekeur & Alexa 2008) at barycentric coordinates.

    :math:`p^* = \sum_i b_i \pi_i(p)`, :math:`\pi_i(p) = p - ((p - v_i) \cdot n_i) n_i`, the
    flat point p projected onto the tangent planes of the corners (normals from
    :func:`corner_normals`), blended as :math:`(1 - \alpha) p + \alpha p^*`,
    :math:`\alpha` = ``PHONG_ALPHA``. On a face whose corner normals equal its own normal
    (flat regions, faces bounded by sharp edges) this is the flat point.
    """
    cn = _CORNER_NORMALS.get_or_make(mesh_key(mesh), lambda: corner_normals(mesh))
    triangles = np.asarray(mesh.triangles)
    out = np.empty((len(face), 3))
    for start in range(0, len(face), PHONG_CHUNK):  # row by row: the chunks change no bit
        f = face[start : start + PHONG_CHUNK]
        tri, n = np.take(triangles, f, axis=0), np.take(cn, f, axis=0)  # (m, 3, 3) each
        out[start : start + PHONG_CHUNK] = _phong_blend(tri, n, bary[start : start + PHONG_CHUNK])
    return out


PHONG_CHUNK = 16384
"""Points lifted per batch by :func:`_phong_points` (its temporaries stay in cache)."""


def _phong_blend(tri: np.ndarray, n: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """The Phong points (m, 3) of :func:`_phong_points` from the corners ``tri`` (m, 3, 3),
    their normals ``n`` (m, 3, 3) and the barycentric coordinates (m, 3)."""
    p = np.einsum("nc,ncj->nj", bary, tri)
    offset = np.einsum("ncj,ncj->nc", p[:, None, :] - tri, n)  # (p - v_i) . n_i
    term = (bary * offset)[:, :, None] * n  # b_i ((p - v_i) . n_i) n_i, summed in order
    p_star = p - (term[:, 0] + term[:, 1] + term[:, 2])
    return (1.0 - PHONG_ALPHA) * p + PHONG_ALPHA * p_star


def closest_surface_points(
    mesh: trimesh.Trimesh, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on the surface and their faces (trimesh.proximity.closest_point).

    Returns
    -------
    projected : ndarray, shape (N, 3)
    face_index : ndarray of int, shape (N,)
    """
    if len(points) == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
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
    points_padded: np.ndarray  # (M + 1, 3): a zero row for "no neighbour"
    normals_padded: np.ndarray


_CLOUD_CACHE: LRU[_SurfaceCloud] = LRU(_CLOUD_CACHE_SIZE)


def _surface_cloud(
    mesh: trimesh.Trimesh,
    radius: float,
    per_disc: float | None = None,
    seed: int = CLOUD_SEED,
) -> _SurfaceCloud:
    """The sample cloud with ``per_disc`` samples per flat disc of ``radius`` (cached).

    ``per_disc`` defaults to ``SAMPLES_PER_PATCH``.
    """
    per_disc = SAMPLES_PER_PATCH if per_disc is None else per_disc
    key = (mesh_key(mesh), float(radius), float(per_disc), seed)
    return _CLOUD_CACHE.get_or_make(key, lambda: _new_surface_cloud(mesh, radius, per_disc, seed))


def _new_surface_cloud(
    mesh: trimesh.Trimesh, radius: float, per_disc: float, seed: int
) -> _SurfaceCloud:
    area = float(mesh.area)
    density = per_disc / (math.pi * radius**2)
    count = math.ceil(density * area)
    count = max(count, 4 * MIN_SAMPLES)
    if count > MAX_CLOUD_SAMPLES:
        count = MAX_CLOUD_SAMPLES
    points, face = _stratified_samples(mesh, count, np.random.default_rng(seed))
    normals = outward_face_normals(mesh)[face]
    pad = np.zeros((1, 3))
    return _SurfaceCloud(
        points,
        normals,
        face,
        _cloud_tree(points),
        count / area,
        np.concatenate([points, pad]),
        np.concatenate([normals, pad]),
    )


TREE_LEAF_SIZE = 32
"""Points per leaf of the clouds' KD-trees."""


def _cloud_tree(points: np.ndarray) -> cKDTree:
    """The KD-tree of a sample cloud: sliding-midpoint splits, leaves of ``TREE_LEAF_SIZE``,
    nodes not shrunk to their points. Any KD-tree returns the same neighbours; this one is
    about a third cheaper to build than scipy's default and as fast to query for the fits'
    balls of ~50 samples."""
    return cKDTree(points, leafsize=TREE_LEAF_SIZE, balanced_tree=False, compact_nodes=False)


def _neighbourhoods(
    cloud: _SurfaceCloud, centres: np.ndarray, normals: np.ndarray, radius: float, k: int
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
    cloud: _SurfaceCloud,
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
    cloud: _SurfaceCloud,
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
    cloud = _surface_cloud(mesh, patch_radius)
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


SITES_PER_DISC = 16
"""Sites of a :class:`ShapeOperatorField` per flat disc of its scale (spacing ~0.45 scale)."""
FIELD_NEIGHBOURS = 4
"""A field value is the inverse-distance-weighted mean of this many sites."""
VOXELS_PER_SCALE = 3
"""The field is looked up on a grid of cubes of side ``scale / VOXELS_PER_SCALE``."""
FIELD_SEED = CLOUD_SEED + 1
_VOXEL_OFFSET = 1 << 20


class ShapeOperatorField:
    """dN of a mesh at a fixed scale, looked up on a voxel grid, evaluated lazily.

    Used for the quadrature nodes of the conforming coefficient (a-7), where thousands of
    contacts times tens of nodes must be evaluated in a fraction of a second.

    * Sites: ``SITES_PER_DISC`` area-uniform samples per disc of radius ``scale``; the quadric
      dN (a-1)-(a-4) at scale ``scale`` of a site is computed the first time it is needed,
      as the 3x3 tensor ``T S T^T`` in the site's tangent plane.
    * Voxels: cubes of side ``h = scale / VOXELS_PER_SCALE``. The value of a voxel is the
      inverse-distance-weighted mean of the tensors and normals of the ``FIELD_NEIGHBOURS``
      sites nearest to its centre, with the principal curvatures of that mean tensor in its
      own tangent plane; computed the first time a query falls in the voxel, then kept.
    * A query point takes the value of its voxel: it is projected onto the surface by nearest
      sites, with a position error below ``h * sqrt(3) / 2`` plus half the site spacing. A
      point off the surface (a node over the void beyond an edge) gets the values of the
      nearest surface, i.e. of the edge.

    Only the sites and voxels that queries reach are ever computed, and a value depends on
    nothing else (each fit sees the whole sample cloud): a field queried at the pool's
    nodes alone gives the values a fully evaluated field (:meth:`evaluate_all`) gives there
    (tests/test_friction.py).

    Build with :func:`shape_operator_field` (cached per mesh and scale).
    """

    def __init__(self, mesh: trimesh.Trimesh, scale: float, *, reference: bool = False):
        self.mesh = mesh
        self.scale = float(scale)
        self.reference = bool(reference)  # the fits of quadric_shape_operator(reference=True)
        self.sites = _surface_cloud(mesh, self.scale, SITES_PER_DISC, FIELD_SEED)
        m = len(self.sites.points)
        self._site_tensors = np.zeros((m, 3, 3))
        self._site_done = np.zeros(m, dtype=bool)
        self._spacing = 1.0 / math.sqrt(self.sites.density)
        self.voxel = self.scale / VOXELS_PER_SCALE
        self._origin = np.asarray(mesh.bounds[0], dtype=float)
        self._keys = np.empty(0, dtype=np.int64)
        self._tensors = np.empty((0, 3, 3))
        self._normals = np.empty((0, 3))
        self._principal = np.empty((0, 2))
        self._lock = threading.RLock()  # the lazy evaluation mutates shared arrays

    def __len__(self) -> int:
        return len(self.sites.points)

    @property
    def evaluated_sites(self) -> int:
        """Number of sites whose dN has been computed so far."""
        return int(self._site_done.sum())

    @property
    def evaluated_voxels(self) -> int:
        """Number of voxels whose value has been computed so far."""
        return len(self._keys)

    def site_tensors(self, site_index: np.ndarray) -> np.ndarray:
        """dN tensors (..., 3, 3) of the given sites, computing the missing ones."""
        with self._lock:
            need = np.unique(site_index[~self._site_done[site_index]])
            if len(need):
                normals = self.sites.normals[need]
                points = self.sites.points[need]
                S, _ = quadric_shape_operator(
                    self.mesh, points, normals, self.scale, reference=self.reference
                )
                t1, t2 = tangent_basis(normals)
                T = np.stack([t1, t2], axis=-1)
                self._site_tensors[need] = T @ S @ np.swapaxes(T, -1, -2)
                self._site_done[need] = True
            return np.take(self._site_tensors, site_index, axis=0)

    def evaluate_all(self) -> None:
        """Compute dN at every site (the full field; queries never need it)."""
        self.site_tensors(np.arange(len(self)))

    def _voxel_keys(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cell = np.floor((points - self._origin) / self.voxel).astype(np.int64)
        cell = np.clip(cell + _VOXEL_OFFSET, 0, 2 * _VOXEL_OFFSET - 1)
        return (cell[:, 0] << 42) | (cell[:, 1] << 21) | cell[:, 2], cell

    def _add_voxels(self, keys: np.ndarray, cells: np.ndarray) -> None:
        centres = self._origin + (cells - _VOXEL_OFFSET + 0.5) * self.voxel
        k = min(FIELD_NEIGHBOURS, len(self))
        dist, idx = self.sites.tree.query(centres, k=k)
        dist, idx = np.asarray(dist), np.asarray(idx)  # (m, k): scipy's stub allows scalars
        if k == 1:
            dist, idx = dist[:, None], idx[:, None]
        w = 1.0 / (dist**2 + (1e-3 * self._spacing) ** 2)
        w /= w.sum(axis=1, keepdims=True)
        tensors = np.einsum("mk,mkij->mij", w, self.site_tensors(idx))
        normals = _unit(np.einsum("mk,mkj->mj", w, np.take(self.sites.normals, idx, axis=0)))
        t1, t2 = tangent_basis(normals)
        T = np.stack([t1, t2], axis=-2)
        lam = np.linalg.eigvalsh(T @ tensors @ np.swapaxes(T, -1, -2))
        keys = np.concatenate([self._keys, keys])
        order = np.argsort(keys, kind="stable")
        self._keys = keys[order]
        self._tensors = np.concatenate([self._tensors, tensors])[order]
        self._normals = np.concatenate([self._normals, normals])[order]
        self._principal = np.concatenate([self._principal, lam[:, ::-1]])[order]

    def _lookup(self, points: np.ndarray) -> tuple[np.ndarray, ...]:
        """Voxel values at points: (tensors, normals, principal), computing missing voxels."""
        keys, cells = self._voxel_keys(points)
        with self._lock:
            pos = np.searchsorted(self._keys, keys)
            found = pos < len(self._keys)
            found[found] = self._keys[pos[found]] == keys[found]
            if not np.all(found):
                new_keys, first = np.unique(keys[~found], return_index=True)
                self._add_voxels(new_keys, cells[~found][first])
                pos = np.searchsorted(self._keys, keys)
            return self._tensors, self._normals, self._principal, pos

    def at(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dN tensors (M, 3, 3) and unit normals (M, 3) of the surface near points (M, 3)."""
        tensors, normals, _, pos = self._lookup(np.asarray(points, dtype=float))
        return np.take(tensors, pos, axis=0), np.take(normals, pos, axis=0)

    def principal_at(self, points: np.ndarray) -> np.ndarray:
        """Principal curvatures (M, 2), ``k1 >= k2``, of the surface near points (M, 3)."""
        _, _, principal, pos = self._lookup(np.asarray(points, dtype=float))
        return np.take(principal, pos, axis=0)


_FIELD_CACHE: LRU[ShapeOperatorField] = LRU(_CLOUD_CACHE_SIZE)


def shape_operator_field(mesh: trimesh.Trimesh, scale: float) -> ShapeOperatorField:
    """The (cached) :class:`ShapeOperatorField` of ``mesh`` at ``scale`` (m)."""
    mesh = _check_mesh(mesh)
    scale = _check_positive(scale, "scale")
    return _FIELD_CACHE.get_or_make(
        (mesh_key(mesh), scale), lambda: ShapeOperatorField(mesh, scale)
    )


# --------------------------------------------------------------------------------------------
# the libigl method
# --------------------------------------------------------------------------------------------


def _libigl_vertex_tensors(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex dN tensors k1 d1 d1^T + k2 d2 d2^T from igl.principal_curvature, (V, 3, 3),
    and the mask (V,) of the vertices libigl reports as bad."""
    try:
        import igl  # optional dependency, imported lazily
    except ImportError:
        raise ImportError(
            "surface_curvature(method='libigl') needs the libigl package "
            "(pip install libigl, or the project's [test] extra)"
        ) from None
    V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    F = np.ascontiguousarray(_outward_faces(mesh), dtype=np.int64)
    pd1, pd2, pv1, pv2, *rest = igl.principal_curvature(V, F)
    bad = np.zeros(len(V), dtype=bool)
    if rest and len(rest[0]):
        bad[np.asarray(rest[0], dtype=np.int64)] = True
    tensors = pv1[:, None, None] * np.einsum("vi,vj->vij", pd1, pd1)
    tensors += pv2[:, None, None] * np.einsum("vi,vj->vij", pd2, pd2)
    return tensors, bad


def _libigl_shape_operators(
    mesh: trimesh.Trimesh, points: np.ndarray, face: np.ndarray, normals: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """libigl dN at surface points in the (t1, t2) basis of ``normals``, and bad-vertex flags."""
    tensors, bad = _libigl_vertex_tensors(mesh)
    corners = np.asarray(mesh.faces)[face]
    bary = trimesh.triangles.points_to_barycentric(np.asarray(mesh.triangles)[face], points)
    bary = np.clip(bary, 0.0, None)
    bary /= bary.sum(axis=1, keepdims=True)
    S3 = np.einsum("nc,ncij->nij", bary, tensors[corners])
    t1, t2 = tangent_basis(normals)
    T = np.stack([t1, t2], axis=-2)
    S2 = T @ S3 @ np.swapaxes(T, -1, -2)
    return 0.5 * (S2 + np.swapaxes(S2, -1, -2)), bad[corners].any(axis=1)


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
    InputError
        Bad mesh, points of the wrong shape or not finite, ``patch_radius <= 0``, unknown method.
    ImportError
        ``method="libigl"`` without libigl installed.
    """
    if method not in CURVATURE_METHODS:
        allowed = ", ".join(repr(m) for m in CURVATURE_METHODS)
        raise InputError(f"method: unknown curvature method {method!r}; allowed: {allowed}")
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
        S, degenerate = _libigl_shape_operators(mesh, projected, face, normals)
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
