r"""A mesh's surface at a point: outward normals, the tangent basis, closest points, checks.

The conventions of :mod:`planner.geometry.curvature`
(docs/measures.md#conforming-coefficient-and-friction-law) start here, for every module that
takes points on an object's surface:

* ``normals`` are the exact outward normals of the faces (:func:`outward_face_normals`:
  trimesh's face normals, negated when a watertight mesh is wound inside out);
* the tangent basis at a point (:func:`tangent_basis`) is ``t1`` = the coordinate axis least
  aligned with the normal (lowest index on ties), projected onto the tangent plane and
  normalised -- the rule of the x axis of :func:`planner.contacts.contact_frames` -- and
  ``t2 = n x t1``, so (t1, t2, n) is right-handed with n outward; the shape operator dN of
  (a-4) is a 2x2 matrix in this basis;
* a query point is projected onto the surface by :func:`closest_surface_points`.

The checks of a mesh, of query points, of a positive scale and of face indices
(:func:`check_mesh`, :func:`check_points`, :func:`check_positive`, :func:`check_face_index`)
raise :class:`~planner.errors.InputError`; the curvature, the shape-operator field, the
friction law and the contact sampling share them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh

from planner.errors import InputError

__all__ = [
    "check_face_index",
    "check_mesh",
    "check_points",
    "check_positive",
    "closest_surface_points",
    "outward_face_normals",
    "tangent_basis",
    "unit",
]


# --------------------------------------------------------------------------------------------
# validation and small geometric helpers
# --------------------------------------------------------------------------------------------


def check_mesh(mesh: Any, name: str = "mesh") -> trimesh.Trimesh:
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"{name}: expected a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise InputError(f"{name}: the mesh has no faces")
    if not np.all(np.isfinite(mesh.vertices)):
        raise InputError(f"{name}: vertex coordinates must be finite")
    if not mesh.area > 0:
        raise InputError(f"{name}: the surface has zero area")
    return mesh


def check_points(points: Any, name: str = "points") -> np.ndarray:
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


def check_positive(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a positive number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise InputError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


def check_face_index(face_index: Any, count: int, faces: int) -> np.ndarray:
    face = np.asarray(face_index)
    if face.shape != (count,) or not np.issubdtype(face.dtype, np.integer):
        raise InputError(
            f"face_index: expected integers of shape ({count},), got {face.dtype} {face.shape}"
        )
    if np.any((face < 0) | (face >= faces)):
        raise InputError(f"face_index: must lie in [0, {faces})")
    return face.astype(np.int64)


def unit(v: np.ndarray) -> np.ndarray:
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


def tangent_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The deterministic tangent basis (t1, t2) of unit normals, each shape (..., 3).

    ``t1`` is the coordinate axis least aligned with the normal (lowest index on ties),
    projected onto the tangent plane and normalised (the rule of
    :func:`planner.contacts.contact_frames`); ``t2 = n x t1``.
    """
    n = np.asarray(normals, dtype=float)
    axis = np.argmin(np.abs(n), axis=-1)
    x = np.eye(3)[axis]
    x = unit(x - np.sum(x * n, axis=-1, keepdims=True) * n)
    return x, np.cross(n, x)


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
