r"""The object's body frame :math:`C_b` and its mass properties.

Section 2.1 and Figure 3 of Li, Hsu & Sastry fix the body frame :math:`C_b` "to the mass centre of
the object and oriented so that the moment of inertia matrix of the object is diagonal": its
origin is the centre of mass and its axes are the principal axes of inertia. Meshes arrive in
their own frame M (a scan's raw frame, a CAD origin); :func:`body_frame` computes the pose
``X_MO`` of the body frame O in M, with the mass properties of a solid of uniform density.

Conventions
-----------
- ``X_MO`` (4, 4): ``p_M = R_MO p_O + p_MO``. Its rotation's columns are the principal axes,
  ordered by ascending principal moment, and it is right-handed (det = +1).
- Signs (a principal axis is defined only up to sign): the first two axes point so that their
  largest-magnitude component in M is positive (the earlier component on a tie); the third is
  the cross product of the first two.
- Repeated moments (a sphere, a cylinder's transverse axes, a regular prism): moments within
  :data:`DEGENERATE_MOMENT_RTOL` of each other span a plane (or all of space) in which any axes
  are principal. In a plane, the first axis is the projection onto it of the mesh axis (x, then
  y, then z, taking the earliest of the longest projections) normalised, the second completes
  the frame. When all three are equal, ``R_MO`` is the identity. So a mesh already authored in
  its principal axes keeps them.
- Mass properties come from the closed surface itself (``inertia_source = "mesh"``); a mesh that
  is not closed (holes) has no enclosed volume, and its convex hull is used instead
  (``inertia_source = "convex_hull"``), which overestimates the volume of a concave object.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from planner.errors import InputError
from planner.geometry.mesh import MeshError, ObjectMesh
from planner.geometry.mesh_repair import edge_balance
from planner.tolerances import DEGENERATE_MOMENT_RTOL, FLATNESS_RTOL

__all__ = [
    "DEFAULT_DENSITY",
    "DEGENERATE_MOMENT_RTOL",
    "BodyFrame",
    "body_frame",
    "mesh_in_body_frame",
    "principal_frame",
]

DEFAULT_DENSITY = 1000.0
"""Density used when neither ``density`` nor ``mass`` is given, kg/m^3 (water; close to many
plastics, woods and foods)."""


@dataclass(frozen=True)
class BodyFrame:
    """The body frame :math:`C_b` (Figure 3) of an object of uniform density.

    Attributes
    ----------
    mass : float
        kg.
    density : float
        kg/m^3.
    volume : float
        m^3, of the solid the mass properties were computed from (see ``inertia_source``).
    center_of_mass : ndarray, shape (3,)
        In the mesh frame M, m.
    principal_moments : ndarray, shape (3,)
        Ascending, kg m^2, about the centre of mass.
    inertia : ndarray, shape (3, 3)
        The inertia matrix about the centre of mass, in the axes of M, kg m^2:
        ``inertia = R_MO diag(principal_moments) R_MO^T``.
    X_MO : ndarray, shape (4, 4)
        The pose of the body frame O in the mesh frame M (module docstring for the signs).
    inertia_source : str
        ``"mesh"`` (the closed surface) or ``"convex_hull"`` (the mesh is not closed).
    note : str
        Why that source was used.
    """

    mass: float
    density: float
    volume: float
    center_of_mass: np.ndarray
    principal_moments: np.ndarray
    inertia: np.ndarray
    X_MO: np.ndarray
    inertia_source: str
    note: str

    @property
    def R_MO(self) -> np.ndarray:
        """Rotation of the body frame in the mesh frame; columns are the principal axes, (3, 3)."""
        return self.X_MO[:3, :3]

    @property
    def X_OM(self) -> np.ndarray:
        """The pose of the mesh frame in the body frame, the inverse of ``X_MO``, (4, 4)."""
        X = np.eye(4)
        X[:3, :3] = self.R_MO.T
        X[:3, 3] = -self.R_MO.T @ self.X_MO[:3, 3]
        return X

    @property
    def principal_inertia(self) -> np.ndarray:
        """The inertia matrix in the body frame, ``diag(principal_moments)``, (3, 3)."""
        return np.diag(self.principal_moments)

    def body_from_mesh_points(self, p_M: np.ndarray) -> np.ndarray:
        """Points given in the mesh frame, expressed in the body frame.

        Parameters
        ----------
        p_M : array_like, shape (..., 3)

        Returns
        -------
        p_O : ndarray, shape (..., 3), ``R_MO^T (p_M - p_MO)``.
        """
        p_M = _vectors(p_M, "p_M")
        return (p_M - self.X_MO[:3, 3]) @ self.R_MO

    def mesh_from_body_points(self, p_O: np.ndarray) -> np.ndarray:
        """Points given in the body frame, expressed in the mesh frame, shape (..., 3):
        ``R_MO p_O + p_MO``."""
        p_O = _vectors(p_O, "p_O")
        return p_O @ self.R_MO.T + self.X_MO[:3, 3]

    def body_from_mesh_vectors(self, v_M: np.ndarray) -> np.ndarray:
        """Free vectors (normals, directions) from the mesh frame to the body frame,
        shape (..., 3): ``R_MO^T v_M`` (no translation)."""
        return _vectors(v_M, "v_M") @ self.R_MO

    def mesh_from_body_vectors(self, v_O: np.ndarray) -> np.ndarray:
        """Free vectors from the body frame to the mesh frame, shape (..., 3): ``R_MO v_O``."""
        return _vectors(v_O, "v_O") @ self.R_MO.T

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types: floats and nested lists."""
        return {
            "mass": self.mass,
            "density": self.density,
            "volume": self.volume,
            "center_of_mass": self.center_of_mass.tolist(),
            "principal_moments": self.principal_moments.tolist(),
            "inertia": self.inertia.tolist(),
            "X_MO": self.X_MO.tolist(),
            "inertia_source": self.inertia_source,
            "note": self.note,
        }


def _vectors(values: Any, name: str) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if values.shape[-1:] != (3,):
        raise InputError(f"{name}: expected shape (..., 3), got {values.shape}")
    return values


def body_frame(
    obj: ObjectMesh | trimesh.Trimesh,
    *,
    density: float | None = None,
    mass: float | None = None,
) -> BodyFrame:
    """The body frame :math:`C_b` of Figure 3 and the mass properties of a uniform solid.

    Parameters
    ----------
    obj : ObjectMesh or trimesh.Trimesh
        The object, in metres.
    density : float, optional
        kg/m^3, finite > 0. Default :data:`DEFAULT_DENSITY` unless ``mass`` is given.
    mass : float, optional
        kg, finite > 0; the density is then ``mass / volume``. Not together with ``density``.

    Returns
    -------
    BodyFrame

    Raises
    ------
    MeshError
        Both ``density`` and ``mass`` given, a non-positive or non-finite value, or a mesh with
        no volume (flat, or empty).
    """
    if density is not None and mass is not None:
        raise MeshError("give density or mass, not both: the other follows from the volume")
    mesh = obj.mesh if isinstance(obj, ObjectMesh) else obj
    if not isinstance(mesh, trimesh.Trimesh):
        raise MeshError(f"body_frame needs an ObjectMesh or a trimesh.Trimesh, got {type(obj)}")
    closed = obj.report.closed if isinstance(obj, ObjectMesh) else _is_closed(mesh)
    volume, center, inertia_per_density, source, note = _unit_density_properties(mesh, closed)
    if mass is not None:
        mass = _positive(mass, "mass", "kg")
        density = mass / volume
    else:
        density = DEFAULT_DENSITY if density is None else _positive(density, "density", "kg/m^3")
        mass = density * volume
    inertia = density * inertia_per_density
    moments, R_MO = principal_frame(inertia)
    X_MO = np.eye(4)
    X_MO[:3, :3] = R_MO
    X_MO[:3, 3] = center
    return BodyFrame(
        mass=float(mass),
        density=float(density),
        volume=float(volume),
        center_of_mass=center,
        principal_moments=moments,
        inertia=inertia,
        X_MO=X_MO,
        inertia_source=source,
        note=note,
    )


def _positive(value: Any, name: str, unit: str) -> float:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not ok or not math.isfinite(float(value)) or float(value) <= 0:
        raise MeshError(f"{name} must be a finite number > 0 ({unit}), got {value!r}")
    return float(value)


def _is_closed(mesh: trimesh.Trimesh) -> bool:
    return len(mesh.faces) > 0 and edge_balance(mesh.faces)["unbalanced"] == 0


def _unit_density_properties(
    mesh: trimesh.Trimesh, closed: bool
) -> tuple[float, np.ndarray, np.ndarray, str, str]:
    """Volume, centre of mass (3,) and inertia about it (3, 3) at density 1; source; note."""
    if closed:
        props = _triangle_properties(np.asarray(mesh.vertices), np.asarray(mesh.faces))
        if props is not None:
            return (*props, "mesh", "closed surface: mass properties of the solid it bounds")
        note = "closed surface with no positive volume: mass properties of its convex hull"
    else:
        holes = edge_balance(mesh.faces)["unbalanced"]
        note = f"not closed ({holes} edges on holes): mass properties of its convex hull"
    hull = _convex_hull(mesh)
    props = _triangle_properties(np.asarray(hull.vertices), np.asarray(hull.faces))
    if props is None:
        raise MeshError("the mesh has no volume: its convex hull is flat")
    return (*props, "convex_hull", note)


def _triangle_properties(
    vertices: np.ndarray, faces: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray] | None:
    """(volume, centre of mass, inertia about it) at density 1, or None for no volume."""
    if len(faces) == 0:
        return None
    origin = vertices.mean(axis=0)  # integrate near the object to avoid cancellation
    props = trimesh.triangles.mass_properties(vertices[faces] - origin, density=1.0)
    scale = np.ptp(vertices, axis=0).max()
    if not np.isfinite(props.volume) or props.volume <= (FLATNESS_RTOL * scale) ** 3:
        return None
    return float(props.volume), props.center_mass + origin, np.asarray(props.inertia)


def _convex_hull(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    points = np.asarray(mesh.vertices)
    spread = np.sqrt(np.maximum(np.linalg.eigvalsh(np.cov(points.T, bias=True)), 0.0))
    if len(points) < 4 or spread[0] <= FLATNESS_RTOL * spread[-1]:
        raise MeshError("the mesh has no volume: all its vertices lie in one plane")
    return trimesh.convex.convex_hull(points)


def principal_frame(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (ascending) and axes of a symmetric inertia matrix.

    Parameters
    ----------
    inertia : array_like, shape (3, 3)

    Returns
    -------
    moments : ndarray, shape (3,)
        Ascending.
    R : ndarray, shape (3, 3)
        Right-handed rotation whose columns are the principal axes, with the deterministic
        signs and the treatment of repeated moments of the module docstring, so that
        ``inertia = R diag(moments) R^T``.
    """
    inertia = np.asarray(inertia, dtype=float)
    inertia = (inertia + inertia.T) / 2
    moments, vectors = np.linalg.eigh(inertia)
    groups = _equal_moment_groups(moments)
    if len(groups) == 1:
        return moments, np.eye(3)
    if len(groups) == 3:
        e1, e2 = _signed(vectors[:, 0]), _signed(vectors[:, 1])
        return moments, np.column_stack([e1, e2, np.cross(e1, e2)])
    single = next(g[0] for g in groups if len(g) == 1)
    u = _signed(vectors[:, single])
    a = _in_plane_axis(u)
    if single == 0:  # the distinct axis first, then the plane
        return moments, np.column_stack([u, a, np.cross(u, a)])
    return moments, np.column_stack([a, np.cross(u, a), u])


def _equal_moment_groups(moments: np.ndarray) -> list[list[int]]:
    tol = DEGENERATE_MOMENT_RTOL * max(abs(moments[-1]), 1e-300)
    groups = [[0]]
    for k in (1, 2):
        if moments[k] - moments[groups[-1][-1]] <= tol:
            groups[-1].append(k)
        else:
            groups.append([k])
    return groups


def _signed(axis: np.ndarray) -> np.ndarray:
    """The axis with its largest-magnitude component positive (the earliest on a tie)."""
    magnitude = np.abs(axis)
    k = int(np.argmax(magnitude >= magnitude.max() * (1 - 1e-9)))
    return axis if axis[k] > 0 else -axis


def _in_plane_axis(normal: np.ndarray) -> np.ndarray:
    """The normalised projection onto the plane normal to ``normal`` of the first mesh axis
    (x, y, z) with the longest projection."""
    projections = np.eye(3) - np.outer(normal, normal)  # row k: projection of axis k
    lengths = np.linalg.norm(projections, axis=1)
    k = int(np.argmax(lengths >= lengths.max() * (1 - 1e-9)))
    return projections[k] / lengths[k]


def mesh_in_body_frame(obj: ObjectMesh | trimesh.Trimesh, body: BodyFrame) -> trimesh.Trimesh:
    """A copy of the mesh with its vertices expressed in the body frame (origin at the COM)."""
    mesh = obj.mesh if isinstance(obj, ObjectMesh) else obj
    vertices = body.body_from_mesh_points(np.asarray(mesh.vertices))
    return trimesh.Trimesh(vertices, np.asarray(mesh.faces), process=False)
