r"""Area-uniform sample clouds of a surface, lifted onto its Phong tessellation (Appendix A).

The quadric fits of (a-1) to (a-4) (:mod:`planner.geometry.quadric`) and the sites of the
shape-operator field (:mod:`planner.geometry.shape_field`) see the surface through a cloud of
samples that each stand for the same area, so that a fit weights its patch uniformly by area
whatever the tessellation: on a dense mesh it averages many small faces, on a coarse one (a
box has 12 faces) it still sees the patch.

* :func:`surface_samples`: i.i.d. points uniform by area (drawn for the candidate contacts of
  :mod:`planner.geometry.sampling`).
* :func:`surface_cloud`: ``SAMPLES_PER_PATCH`` = 48 samples per flat disc of radius
  ``patch_radius``, stratified (each face gets its share of the samples, placed by a
  low-discrepancy sequence) from a fixed seed (``CLOUD_SEED``), with their outward face
  normals and a KD-tree; built once per mesh, radius, density and seed, cached.
* The Phong lifting (Boubekeur & Alexa 2008) of the clouds' samples: each flat point is
  blended with its projections onto the tangent planes of the face's corners,
  :math:`(1 - \alpha) p + \alpha p^*` with :math:`\alpha = 1/2` (``PHONG_ALPHA``), whose
  normals (:func:`corner_normals`) average the faces around the vertex that lie within 30
  degrees (``CREASE_ANGLE``) of the face. With :math:`\alpha = 1/2` the lifted edge of a
  facet has the sag of the circular arc through its ends to leading order, so a coarse
  tessellation of a smooth surface is fitted as the smooth surface, even with a patch smaller
  than a facet, while faces across a sharper edge (a box) are not blended and stay exactly
  flat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from planner.cache import LRU, mesh_key
from planner.geometry.surface import outward_face_normals

__all__ = [
    "CLOUD_CACHE_SIZE",
    "SurfaceCloud",
    "corner_normals",
    "surface_cloud",
    "surface_samples",
]

SAMPLES_PER_PATCH = 48
"""Expected number of surface samples in a flat disc of radius ``patch_radius``."""

MIN_SAMPLES = 12
"""Fewer samples than this in the ball: the fit uses the ``MIN_SAMPLES`` nearest instead."""
MAX_CLOUD_SAMPLES = 4_000_000
"""Cap on the size of the sample cloud of one mesh (memory); beyond it the density drops."""

CLOUD_SEED = 20_240_613
"""Fixed seed of the sample clouds: the estimates are deterministic."""

PHONG_ALPHA = 0.5
"""Phong tessellation of the sample clouds: 1/2 gives a circular arc's sag to leading order."""
CREASE_ANGLE = math.radians(30.0)
"""Faces meeting at a vertex are blended into its corner normals only within this angle."""


# caches, keyed by planner.cache.mesh_key (trimesh's hash of the vertex and face data) and
# parameters
CLOUD_CACHE_SIZE = 8
_CORNER_NORMALS: LRU[np.ndarray] = LRU(CLOUD_CACHE_SIZE)


# --------------------------------------------------------------------------------------------
# area-uniform samples and the Phong lifting
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# the sample clouds
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SurfaceCloud:
    """Area-uniform samples of a surface with their outward face normals and a KD-tree."""

    points: np.ndarray
    normals: np.ndarray
    face_index: np.ndarray
    tree: cKDTree
    density: float  # samples per unit area
    points_padded: np.ndarray  # (M + 1, 3): a zero row for "no neighbour"
    normals_padded: np.ndarray


_CLOUD_CACHE: LRU[SurfaceCloud] = LRU(CLOUD_CACHE_SIZE)


def surface_cloud(
    mesh: trimesh.Trimesh,
    radius: float,
    per_disc: float | None = None,
    seed: int = CLOUD_SEED,
) -> SurfaceCloud:
    """The sample cloud with ``per_disc`` samples per flat disc of ``radius`` (cached).

    ``per_disc`` defaults to ``SAMPLES_PER_PATCH``.
    """
    per_disc = SAMPLES_PER_PATCH if per_disc is None else per_disc
    key = (mesh_key(mesh), float(radius), float(per_disc), seed)
    return _CLOUD_CACHE.get_or_make(key, lambda: _new_surface_cloud(mesh, radius, per_disc, seed))


def _new_surface_cloud(
    mesh: trimesh.Trimesh, radius: float, per_disc: float, seed: int
) -> SurfaceCloud:
    area = float(mesh.area)
    density = per_disc / (math.pi * radius**2)
    count = math.ceil(density * area)
    count = max(count, 4 * MIN_SAMPLES)
    if count > MAX_CLOUD_SAMPLES:
        count = MAX_CLOUD_SAMPLES
    points, face = _stratified_samples(mesh, count, np.random.default_rng(seed))
    normals = outward_face_normals(mesh)[face]
    pad = np.zeros((1, 3))
    return SurfaceCloud(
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
