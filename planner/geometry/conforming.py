r"""The surface conforming coefficient c(p, Q) of Appendix A (a-7): how far the fingertip's
shape departs from the object's over the contact patch Q, integrated over Q, and its
normalisation :math:`\hat c`, the argument of the friction law g (a-8)
(:mod:`planner.geometry.friction`).

Conventions (docs/measures.md#conforming-coefficient-and-friction-law)
--------------------------------------------------------------------
* The shape operators, the object's dN^o and the fingertip's dN^f
  (:mod:`planner.geometry.fingertips`), are each taken with respect to the surface's own
  outward normal and expressed in the object's tangent basis (t1, t2) at the contact, so
  that a fingertip matching the surface has :math:`dN^o + dN^f = 0`.
* c (a-7) integrates :math:`\|dN^o + dN^f\|_2` (the largest absolute eigenvalue) over the
  patch Q, a disc of radius a (``patch_radius``, a hand parameter) in the common tangent
  plane; it has units of length. We normalise it as

  .. math:: \hat c = \frac{c}{\pi a},

  which is a times the mean curvature mismatch over the patch: the patch radius measured
  in units of the mismatch radius of curvature. A hemisphere of radius r on a plane gives
  :math:`c = \pi a^2 / r` and :math:`\hat c = a / r`; a sphere of radius r on a sphere of
  radius R, :math:`\hat c = a (1/R + 1/r)`. A 90 degree edge through the centre of the
  patch, integrated exactly (the normal turns by pi/2 across it, along a chord 2a), would
  give :math:`\hat c = 1`; the estimate below, which rounds an edge off at the node scale
  a/3, gives :math:`\hat c` = 2.9 to 3.9 (mean 3.3) at the edges of a box and 3.6 to 4.5
  at its corners for a flat pad (about a/r more for a sphere of radius r); these values
  scale with 1 / ``node_scale``.

Estimating c
------------
The object's dN must be resolved *inside* the patch, so that a patch straddling an edge sees
it and c grows as the patch moves onto the edge. The disc is integrated with an equal-weight
ring rule (:func:`disc_quadrature`: a centre node and rings of 6, 12, ... nodes, one per
cell of equal area; exact for polynomials of degree 3); default 2 rings, 19 nodes, spaced
about 0.4 a apart. At each node :math:`p + a (\xi t_1 + \eta t_2)`, dN^o is the quadric
estimate of :mod:`planner.geometry.curvature` at the scale ``node_scale * a``. The default
a/3 is three times finer than the patch, so that an edge affects only the nodes within
about a/3 of it (and c rises over the last 1.3 a as the patch centre approaches an edge),
wide enough that no edge crossing the disc slips between the nodes, and coarse enough for
a stable fit (the fits see the Phong-lifted surface, so facet creases under 30 degrees of
a tessellated smooth surface do not count as edges, even when facets are larger than a/3).
dN^o is looked up in a cached
:class:`~planner.geometry.shape_field.ShapeOperatorField` (a voxel grid of side a/9 over
quadric fits at surface sites spaced about a/7, evaluated lazily) and carried to the
contact's tangent plane by the minimal rotation between the normals; for a sphere, cup or
pad the norm needs only the principal curvatures of dN^o, which the rotation preserves.
A node over empty space (beyond an edge) takes the values of the nearest surface, the
edge, where dN^o is large: this is how the edge limit of Appendix A is regularised.
The first call on a mesh pays for the field (about 2.4 s for a 16k-face torus with
a = 5 mm); later calls cost about 4 microseconds per contact (benchmarks/bench_geometry.py).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import trimesh

from planner.errors import InputError
from planner.geometry.fingertips import Fingertip, fingertip_shape_operator
from planner.geometry.quadric import _rotate_between
from planner.geometry.shape_field import shape_operator_field
from planner.geometry.surface import (
    check_face_index,
    check_mesh,
    check_points,
    check_positive,
    closest_surface_points,
    outward_face_normals,
    tangent_basis,
)

__all__ = [
    "DEFAULT_NODE_SCALE",
    "DEFAULT_RINGS",
    "conforming_coefficient",
    "disc_quadrature",
    "isotropic_conforming_coefficient",
    "node_principal_curvatures",
    "normalized_conforming_coefficient",
]

DEFAULT_NODE_SCALE = 1.0 / 3.0
"""dN^o at the quadrature nodes is estimated at the scale ``DEFAULT_NODE_SCALE * a``."""
DEFAULT_RINGS = 2
"""Rings of the default disc quadrature (19 nodes)."""


def disc_quadrature(rings: int = DEFAULT_RINGS) -> tuple[np.ndarray, np.ndarray]:
    r"""Equal-weight ring rule on the unit disc.

    The disc is cut into :math:`K = 1 + 3 n (n + 1)` cells of equal area (n = ``rings``): a
    central disc, whose node is the centre, and annuli k = 1..n of 6k cells each, with nodes
    at angles :math:`2\pi (j + [k \text{ even}] / 2) / (6k)` and radius

    .. math:: r_k^2 = \frac{C_{k-1} + C_k}{2K} + \frac{1}{2K(K - 1)}, \quad C_k = 1 + 3k(k+1),

    the mean of :math:`r^2` over the annulus plus the share of the central cell's mean
    :math:`r^2` that its node at the centre misses. Every weight is :math:`\pi / K`. The rule
    integrates exactly 1, x, y, :math:`x^2`, xy, :math:`y^2` and every cubic.

    Parameters
    ----------
    rings : int
        n >= 0 (n = 0: the centre alone).

    Returns
    -------
    nodes : ndarray, shape (K, 2)
    weights : ndarray, shape (K,), summing to pi
    """
    if isinstance(rings, bool) or not isinstance(rings, (int, np.integer)) or rings < 0:
        raise InputError(f"rings: must be an integer >= 0, got {rings!r}")
    total = 1 + 3 * rings * (rings + 1)
    nodes = [np.zeros((1, 2))]
    for k in range(1, rings + 1):
        lo, hi = 1 + 3 * (k - 1) * k, 1 + 3 * k * (k + 1)
        r = math.sqrt((lo + hi) / (2 * total) + 1 / (2 * total * (total - 1)))
        j = np.arange(6 * k)
        theta = 2 * math.pi * (j + 0.5 * (k % 2 == 0)) / (6 * k)
        nodes.append(r * np.stack([np.cos(theta), np.sin(theta)], axis=1))
    return np.concatenate(nodes), np.full(total, math.pi / total)


def _symmetric_norm(M: np.ndarray) -> np.ndarray:
    """l2 induced norm of symmetric 2x2 matrices (..., 2, 2): the largest |eigenvalue|."""
    a, b, d = M[..., 0, 0], 0.5 * (M[..., 0, 1] + M[..., 1, 0]), M[..., 1, 1]
    return np.abs(0.5 * (a + d)) + np.sqrt((0.5 * (a - d)) ** 2 + b * b)


def _surface_contacts(
    mesh: trimesh.Trimesh, points: Any, face_index: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated contact points on the surface, their faces and outward normals."""
    points = check_points(points)
    if face_index is None:
        points, face = closest_surface_points(mesh, points)
    else:
        face = check_face_index(face_index, len(points), len(mesh.faces))
    return points, face, outward_face_normals(mesh)[face]


def conforming_coefficient(
    mesh: trimesh.Trimesh,
    points: Any,
    fingertip: Fingertip | str,
    patch_radius: float,
    *,
    face_index: Any = None,
    node_scale: float = DEFAULT_NODE_SCALE,
    rings: int = DEFAULT_RINGS,
    angle: Any = None,
) -> np.ndarray:
    r"""The surface conforming coefficient c(p, Q) of (a-7), shape (N,), in metres.

    .. math:: c(p, Q) = \iint_{Q} \| dN^o + dN^f \|_2 \, du\, dv

    over the disc Q of radius a = ``patch_radius`` in the tangent plane at p, by
    :func:`disc_quadrature`, with dN^o estimated at the nodes at the scale
    ``node_scale * a`` (module docstring). Normalise with
    :func:`normalized_conforming_coefficient`.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    points : array_like, shape (N, 3)
        Contact centres; projected onto the surface unless ``face_index`` is given.
    fingertip : Fingertip or str
        The fingertip, or its spec (:meth:`Fingertip.parse`).
    patch_radius : float
        a, the radius of the contact patch (m), > 0.
    face_index : array_like of int, shape (N,), optional
        The faces the points lie on (as returned by
        :func:`planner.geometry.sampling.sample_surface_contacts`); skips the projection.
    node_scale : float
        Scale of dN^o at the nodes, as a fraction of a; > 0.
    rings : int
        Rings of the quadrature (``1 + 3 rings (rings + 1)`` nodes).
    angle : array_like, shape (N,), optional
        Per-contact fingertip angle (see :func:`fingertip_shape_operator`).

    Returns
    -------
    c : ndarray, shape (N,)
    """
    mesh = check_mesh(mesh)
    tip = Fingertip.parse(fingertip)
    a = check_positive(patch_radius, "patch_radius")
    node_scale = check_positive(node_scale, "node_scale")
    points, _, normals = _surface_contacts(mesh, points, face_index)
    n = len(points)
    t1, t2 = tangent_basis(normals)
    if angle is not None:
        fingertip_shape_operator(tip, n, angle=angle)  # validates angle

    nodes, weights = disc_quadrature(rings)
    K = len(nodes)
    X = (
        points[:, None, :]
        + a * nodes[None, :, 0, None] * t1[:, None, :]
        + a * nodes[None, :, 1, None] * t2[:, None, :]
    ).reshape(-1, 3)
    dn_field = shape_operator_field(mesh, node_scale * a)
    if tip.k1 == tip.k2:
        k_o = dn_field.principal_at(X).reshape(n, K, 2)
        return isotropic_conforming_coefficient(k_o, tip.k1, a, rings)
    S3, node_normals = dn_field.at(X)
    # carry the node's dN to the contact's tangent plane: rotate (t1, t2) of the contact
    # into the node's tangent plane and take the matrix of dN in the rotated basis
    T = np.repeat(np.stack([t1, t2], axis=-2), K, axis=0)  # (nK, 2, 3) rows
    T_node = _rotate_between(T, np.repeat(normals, K, axis=0), node_normals)
    S_o = T_node @ S3 @ np.swapaxes(T_node, -1, -2)
    S_f = fingertip_shape_operator(tip, n, angle=angle)
    norms = _symmetric_norm(S_o.reshape(n, K, 2, 2) + S_f[:, None])
    return (a * a) * (norms @ weights)


def node_principal_curvatures(
    mesh: trimesh.Trimesh,
    points: Any,
    patch_radius: float,
    *,
    face_index: Any = None,
    node_scale: float = DEFAULT_NODE_SCALE,
    rings: int = DEFAULT_RINGS,
) -> np.ndarray:
    r"""Principal curvatures ``k1 >= k2`` of dN^o at the quadrature nodes of each patch,
    shape (N, K, 2), K = ``1 + 3 rings (rings + 1)``, 1/m.

    The part of (a-7) that depends on the object alone: with
    :func:`isotropic_conforming_coefficient` it gives c for any sphere, cup or pad of patch
    radius a = ``patch_radius``, exactly as :func:`conforming_coefficient` does (which calls
    both). Parameters as in :func:`conforming_coefficient`.
    """
    mesh = check_mesh(mesh)
    a = check_positive(patch_radius, "patch_radius")
    node_scale = check_positive(node_scale, "node_scale")
    points, _, normals = _surface_contacts(mesh, points, face_index)
    t1, t2 = tangent_basis(normals)
    nodes, _ = disc_quadrature(rings)
    X = (
        points[:, None, :]
        + a * nodes[None, :, 0, None] * t1[:, None, :]
        + a * nodes[None, :, 1, None] * t2[:, None, :]
    ).reshape(-1, 3)
    field = shape_operator_field(mesh, node_scale * a)
    return field.principal_at(X).reshape(len(points), len(nodes), 2)


def isotropic_conforming_coefficient(
    k_o: np.ndarray, curvature: float, patch_radius: float, rings: int = DEFAULT_RINGS
) -> np.ndarray:
    r"""c (a-7), shape (N,), of a fingertip with :math:`dN^f = k I` from the object's
    principal curvatures at the nodes, ``k_o`` (N, K, 2) (:func:`node_principal_curvatures`).

    :math:`\|dN^o + k I\|_2 = \max(|k_1^o + k|, |k_2^o + k|)`, which the transport of dN^o
    between tangent planes (a rotation) leaves unchanged, integrated by
    :func:`disc_quadrature`: :math:`c = a^2 \sum_j w_j \max_i |k_{i,j}^o + k|`.
    ``curvature`` k is 1/r for a sphere of radius r, -1/R for a cup, 0 for a pad.
    """
    _, weights = disc_quadrature(rings)
    a = float(patch_radius)
    norms = np.abs(k_o + curvature).max(axis=-1)
    return (a * a) * (norms @ weights)


def normalized_conforming_coefficient(c: Any, patch_radius: float) -> np.ndarray:
    r""":math:`\hat c = c / (\pi a)`, dimensionless (module docstring); a hemisphere of
    radius r on a plane has :math:`\hat c = a / r`."""
    a = check_positive(patch_radius, "patch_radius")
    c = np.asarray(c, dtype=float)
    if np.any(~np.isfinite(c)) or np.any(c < 0):
        raise InputError("c: must be finite and >= 0")
    return c / (math.pi * a)
