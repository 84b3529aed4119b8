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

Where the parts live: the outward normals, the tangent basis and the closest points in
:mod:`planner.geometry.surface`; the sample clouds and their Phong lifting in
:mod:`planner.geometry.clouds`; the quadric fits (a-1) to (a-4) in
:mod:`planner.geometry.quadric`; the lazy field of dN at a fixed scale that the conforming
coefficient (a-7) is computed from in :mod:`planner.geometry.shape_field`. This module holds
the result (:class:`SurfaceCurvature`), its principal curvatures and directions, the libigl
method and the entry point :func:`surface_curvature`.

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

from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from planner.errors import InputError
from planner.geometry.quadric import quadric_shape_operator
from planner.geometry.surface import (
    check_face_index,
    check_mesh,
    check_points,
    check_positive,
    closest_surface_points,
    outward_face_normals,
    tangent_basis,
    unit,
)

__all__ = [
    "CURVATURE_METHODS",
    "SurfaceCurvature",
    "principal_curvatures",
    "surface_curvature",
]

CURVATURE_METHODS = ("quadric", "libigl")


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
    d1 = unit(sign[:, None] * (a[:, None] * t1 + b[:, None] * t2))
    d2 = np.cross(normals, d1)
    return k1, k2, d1, d2


# --------------------------------------------------------------------------------------------
# the libigl method
# --------------------------------------------------------------------------------------------


def _outward_faces(mesh: trimesh.Trimesh) -> np.ndarray:
    faces = np.asarray(mesh.faces)
    if mesh.is_watertight and mesh.volume < 0:
        faces = faces[:, ::-1]
    return faces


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
    mesh = check_mesh(mesh)
    points = check_points(points)
    radius = check_positive(patch_radius, "patch_radius")
    if face_index is None:
        projected, face = closest_surface_points(mesh, points)
    else:
        projected, face = points, check_face_index(face_index, len(points), len(mesh.faces))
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
