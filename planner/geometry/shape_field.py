r"""The shape-operator field: dN (a-4) of a mesh at a fixed scale, on a lazy voxel grid.

The conforming coefficient c (a-7) integrates :math:`|dN^o + dN^f|` over a fingertip's
patch, so the thousands of contacts of a pool times the tens of quadrature nodes of each
need the object's dN. A :class:`ShapeOperatorField` gives it at a fixed scale: the quadric
dN (a-1) to (a-4) (:func:`planner.geometry.quadric.quadric_shape_operator`) at
``SITES_PER_DISC`` = 16 area-uniform sites per disc of the scale, computed the first time a
query needs a site; the inverse-distance-weighted mean of the ``FIELD_NEIGHBOURS`` = 4 sites
nearest to the centre of each voxel of side ``scale / VOXELS_PER_SCALE``, computed the first
time a query falls in the voxel, then kept. :func:`shape_operator_field` builds the field of
a mesh and scale once (cached); :mod:`planner.geometry.conforming` evaluates c with it.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import trimesh

from planner.cache import LRU, mesh_key
from planner.geometry.clouds import CLOUD_CACHE_SIZE, CLOUD_SEED, surface_cloud
from planner.geometry.quadric import quadric_shape_operator
from planner.geometry.surface import check_mesh, check_positive, tangent_basis, unit

__all__ = ["ShapeOperatorField", "shape_operator_field"]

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
        self.sites = surface_cloud(mesh, self.scale, SITES_PER_DISC, FIELD_SEED)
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
        normals = unit(np.einsum("mk,mkj->mj", w, np.take(self.sites.normals, idx, axis=0)))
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


_FIELD_CACHE: LRU[ShapeOperatorField] = LRU(CLOUD_CACHE_SIZE)


def shape_operator_field(mesh: trimesh.Trimesh, scale: float) -> ShapeOperatorField:
    """The (cached) :class:`ShapeOperatorField` of ``mesh`` at ``scale`` (m)."""
    mesh = check_mesh(mesh)
    scale = check_positive(scale, "scale")
    return _FIELD_CACHE.get_or_make(
        (mesh_key(mesh), scale), lambda: ShapeOperatorField(mesh, scale)
    )
