r"""The object as stage 1 sees it (docs/architecture.md#the-data-flow-of-a-plan, step 3): a
pool of surface points drawn once per mesh, each with its antipode (the exit of its inward
normal ray) and the conforming coefficient c of the hand's fingertip there (Appendix A),
hence the effective friction :math:`\mu_e = g(\hat c)\mu_0` (a-9); kept in memory per mesh,
pool size, seed and mass, and the coefficients on disk by pool and fingertip
(:func:`conforming_cache_path`).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from planner.cache import LRU, atomic_write, cache_root, content_digest, disk_cache_off, mesh_key
from planner.errors import InputError
from planner.geometry.body import BodyFrame, body_frame, mesh_in_body_frame
from planner.geometry.conforming import (
    disc_quadrature,
    isotropic_conforming_coefficient,
    node_principal_curvatures,
)
from planner.geometry.fingertips import Fingertip as SurfaceFingertip
from planner.geometry.mesh import ObjectMesh
from planner.geometry.sampling import inward_ray_exits, sample_surface_contacts
from planner.geometry.surface import outward_face_normals

__all__ = ["ObjectModel", "conforming_cache_path", "prepare_object", "surface_fingertip"]

_POOL_CACHE: LRU[ObjectModel] = LRU(16)


@dataclass
class ObjectModel:
    """Everything stage 1 needs of one object, computed once per mesh (:func:`prepare_object`).

    Attributes
    ----------
    obj : ObjectMesh
        The mesh as loaded, in its file's frame M.
    body : BodyFrame
        The body frame O (centre of mass, principal axes; Figure 3) and ``X_MO``.
    mesh_O : trimesh.Trimesh
        The mesh in O: every point, normal and pose of the planner is in O.
    points, normals : ndarray, shape (N, 3)
        The pool: surface points and exact outward face normals, in O.
    faces : ndarray of int, shape (N,)
    partner : ndarray of int, shape (N,)
        The pool index of each point's antipode (the exit of its inward normal ray), -1 when
        the ray found none.
    torque_scale : float
        The largest distance from the centre of mass to the surface (m): torques are divided
        by it in the classic wrench-space metrics (docs/conventions.md#the-torque-scale).
    """

    obj: ObjectMesh
    body: BodyFrame
    mesh_O: trimesh.Trimesh
    points: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    partner: np.ndarray
    torque_scale: float
    tree: cKDTree = field(repr=False)
    _conforming: dict = field(default_factory=dict, repr=False)
    _nodes: dict = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def __len__(self) -> int:
        return len(self.points)

    def conforming(self, shape: str, radius: float, patch_radius: float) -> np.ndarray:
        """The conforming coefficient c (a-7) of a fingertip at every pool point (N,), m.

        Cached per fingertip shape, radius and patch radius a, in memory and on disk
        (:func:`conforming_cache_path`). A missing c is computed from the object's principal
        curvatures at the quadrature nodes (:meth:`node_curvatures`), which depend on a
        alone, so hands whose fingertips differ but share a patch radius share that work;
        the value is the one :func:`conforming_coefficient` gives (it makes the same two
        calls, :func:`node_principal_curvatures` and
        :func:`isotropic_conforming_coefficient`).
        """
        key = (shape, float(radius), float(patch_radius))
        with self._lock:
            if key not in self._conforming:
                path = conforming_cache_path(self.points, self.faces, key)
                c = _read_cached(path, (len(self),))
                if c is None:
                    tip = surface_fingertip(shape, radius)
                    k_o = self._node_curvatures(float(patch_radius))
                    c = isotropic_conforming_coefficient(k_o, tip.k1, patch_radius)
                    _write_cached(path, c)
                self._conforming[key] = c
            return self._conforming[key]

    def node_curvatures(self, patch_radius: float) -> np.ndarray:
        """Principal curvatures (N, K, 2) of the object at the K quadrature nodes of the
        patch of radius a = ``patch_radius`` around every pool point
        (:func:`node_principal_curvatures`), cached in memory and on disk."""
        with self._lock:
            return self._node_curvatures(float(patch_radius))

    def _node_curvatures(self, a: float) -> np.ndarray:
        if a not in self._nodes:
            path = conforming_cache_path(self.points, self.faces, ("nodes", a), prefix="k")
            shape = (len(self), len(disc_quadrature()[0]), 2)
            k_o = _read_cached(path, shape)
            if k_o is None:
                k_o = node_principal_curvatures(self.mesh_O, self.points, a, face_index=self.faces)
                _write_cached(path, k_o)
            self._nodes[a] = k_o
        return self._nodes[a]


CACHE_VERSION = 3
"""Bumped whenever the conforming coefficient's computation changes (invalidates the disk
cache)."""


def conforming_cache_path(
    points: np.ndarray, faces: np.ndarray, key: tuple, prefix: str = "c"
) -> Path | None:
    """Where the conforming coefficients of a pool are kept:
    ``<cache>/prepared/<prefix>-<hash>.npy``, the hash of the pool's points and faces (in the
    body frame, so of the mesh too), the fingertip (or, with prefix ``k``, the patch radius of
    the node curvatures) and the :data:`CACHE_VERSION`; None when caching is off
    (``GRASP_PLANNER_NO_DISK_CACHE`` set)."""
    if disk_cache_off():
        return None
    digest = content_digest(points, faces, repr((key, CACHE_VERSION)))
    return cache_root() / "prepared" / f"{prefix}-{digest[:32]}.npy"


def _read_cached(path: Path | None, shape: tuple) -> np.ndarray | None:
    if path is None or not path.is_file():
        return None
    try:
        c = np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        return None
    return c if c.shape == shape and np.all(np.isfinite(c)) else None


def _write_cached(path: Path | None, c: np.ndarray) -> None:
    """Write atomically (a temporary file renamed), ignoring a read-only cache."""
    if path is not None:
        atomic_write(path, lambda handle: np.save(handle, c, allow_pickle=False), ".npy")


def surface_fingertip(shape: str, radius: float) -> SurfaceFingertip:
    """The Appendix A fingertip of a hand fingertip: a sphere of its radius, or a flat pad
    (a point fingertip, radius 0, is treated as a pad: it cannot conform to anything)."""
    if shape == "sphere" and radius > 0:
        return SurfaceFingertip.sphere(radius)
    return SurfaceFingertip.pad()


def prepare_object(
    obj: ObjectMesh, *, pool_size: int = 1024, seed: int = 0, mass: float | None = None
) -> ObjectModel:
    """The :class:`ObjectModel` of a mesh (cached per mesh, pool size, seed and mass).

    Parameters
    ----------
    obj : ObjectMesh
    pool_size : int
        Surface samples; each brings its antipode, so the pool holds up to twice as many.
    seed : int
        Randomness of the pool.
    mass : float, optional
        kg; default the mass of a uniform solid of water density
        (:data:`planner.geometry.body.DEFAULT_DENSITY`).
    """
    if isinstance(pool_size, bool) or not isinstance(pool_size, int) or pool_size < 16:
        raise InputError(f"pool_size: expected an integer >= 16, got {pool_size!r}")
    key = (mesh_key(obj.mesh), pool_size, int(seed), mass)
    return _POOL_CACHE.get_or_make(key, lambda: _object_model(obj, pool_size, seed, mass))


def _object_model(obj: ObjectMesh, pool_size: int, seed: int, mass: float | None) -> ObjectModel:
    body = body_frame(obj, mass=mass)
    mesh_O = mesh_in_body_frame(obj, body)
    points, normals, faces = sample_surface_contacts(mesh_O, pool_size, seed=seed)
    hit, exit_points, exit_faces = inward_ray_exits(mesh_O, points, normals, faces)
    n = len(points)
    partner = np.full(n + len(exit_points), -1)
    partner[np.flatnonzero(hit)] = n + np.arange(len(exit_points))
    partner[n:] = np.flatnonzero(hit)
    all_points = np.vstack([points, exit_points])
    all_faces = np.concatenate([faces, exit_faces])
    all_normals = outward_face_normals(mesh_O)[all_faces]
    radius = float(np.linalg.norm(mesh_O.vertices, axis=1).max())
    return ObjectModel(
        obj=obj,
        body=body,
        mesh_O=mesh_O,
        points=all_points,
        normals=all_normals,
        faces=all_faces,
        partner=partner,
        torque_scale=radius,
        tree=cKDTree(all_points),
    )
