r"""Collision shapes of a hand's links: volumes, surface samples and meshes.

A link's collision geometry is a union of :class:`~planner.hands.model.Capsule` (spheres are
capsules with ``a = b``) and :class:`~planner.hands.model.Shape` (box, cylinder, ellipsoid,
convex mesh, in MuJoCo's conventions). For the planner's batched clearance queries every
piece becomes **swept-sphere samples**: points in its joint's moving frame with a radius, so
that the piece is covered by the balls (capsules: axis points with the capsule radius, exact
as the spacing goes to 0) or by its surface points (radius 0, other shapes).

For a surface sampled with covering radius :math:`\rho` (every surface point lies within
:math:`\rho` of a sample), the signed distance of the object is 1-Lipschitz, so the smallest
clearance over the samples exceeds the shape's true clearance by at most :math:`\rho`
(:func:`covering_radius`). The planner's final check does not rely on this bound: it uses
MuJoCo's exact distances (:mod:`planner.physics.penetrations`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import trimesh

from planner.errors import InputError
from planner.hands.model import Capsule, Shape, Visual

DEFAULT_SHAPE_SPACING = 0.003
"""Default surface sample spacing (m) of non-capsule shapes (covering radius 2.1 mm)."""
SCREEN_SHAPE_SPACING = 0.006
"""Surface sample spacing (m) of non-capsule shapes in the planner's screening."""

__all__ = [
    "DEFAULT_SHAPE_SPACING",
    "SCREEN_SHAPE_SPACING",
    "capsule_volume",
    "covering_radius",
    "mesh_tip",
    "shape_mesh",
    "shape_surface_points",
    "shape_volume",
    "swept_samples",
    "visual_mesh",
    "visual_of",
]


def mesh_tip(vertices: np.ndarray) -> tuple[np.ndarray, float, np.ndarray | None]:
    """The fingertip sphere of a tip mesh, in its link's frame (whose origin lies on the
    finger's side): the least-squares sphere through the distal cap of the mesh's convex
    hull, the hull vertices within one radius (of a first fit through all of them) of the
    farthest one along the direction from the link origin to the hull's centroid.

    Returns
    -------
    centre : (3,), radius : float, pad : (3,) unit direction from the origin to the centroid
        (the usable side), None when the centroid is at the origin (then the sphere is
        fitted through every hull vertex).
    """
    points = np.asarray(trimesh.convex.convex_hull(np.asarray(vertices, dtype=float)).vertices)
    centroid = points.mean(axis=0)
    norm = float(np.linalg.norm(centroid))
    pad = centroid / norm if norm > 1e-9 else None
    centre, radius = _sphere_fit(points)
    if pad is not None:
        along = points @ pad
        cap = points[along >= along.max() - radius]
        if len(cap) >= 4:
            centre, radius = _sphere_fit(cap)
    return centre, radius, pad


def _sphere_fit(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares sphere (centre, radius): |p|^2 = 2 c.p + (r^2 - |c|^2), linear."""
    A = np.column_stack([2.0 * points, np.ones(len(points))])
    b = (points**2).sum(axis=1)
    sol = np.linalg.lstsq(A, b, rcond=None)[0]
    centre = sol[:3]
    return centre, math.sqrt(max(sol[3] + centre @ centre, 0.0))


def capsule_volume(capsule: Capsule) -> float:
    """Volume (m^3) of a capsule: a cylinder of the segment's length and two half balls."""
    length = float(np.linalg.norm(np.asarray(capsule.b) - np.asarray(capsule.a)))
    r = float(capsule.radius)
    return math.pi * r * r * length + 4.0 / 3.0 * math.pi * r**3


def shape_volume(shape: Shape) -> float:
    """Volume (m^3) of a shape (a mesh: of its convex hull, the solid MuJoCo collides)."""
    a, b, c = (float(v) for v in shape.size)
    if shape.kind == "box":
        return 8.0 * a * b * c
    if shape.kind == "cylinder":
        return math.pi * a * a * 2.0 * b
    if shape.kind == "ellipsoid":
        return 4.0 / 3.0 * math.pi * a * b * c
    return float(_hull(shape).volume)


def _hull(shape: Shape) -> trimesh.Trimesh:
    return trimesh.convex.convex_hull(np.asarray(shape.vertices, dtype=float))


def shape_mesh(shape: Shape) -> trimesh.Trimesh:
    """A triangle mesh of the shape in its joint's moving frame (for pictures and scenes)."""
    a, b, c = (float(v) for v in shape.size)
    if shape.kind == "box":
        mesh = trimesh.creation.box(extents=(2 * a, 2 * b, 2 * c))
    elif shape.kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=a, height=2 * b, sections=24)
    elif shape.kind == "ellipsoid":
        mesh = trimesh.creation.icosphere(subdivisions=2)
        mesh.apply_scale((a, b, c))
    else:
        mesh = _hull(shape)
    mesh.apply_transform(np.asarray(shape.pose, dtype=float))
    return mesh


def visual_mesh(shape: Shape) -> trimesh.Trimesh:
    """A triangle mesh of a visual shape in its joint's moving frame: a mesh as it is (not
    its convex hull, which is what collides), other kinds as :func:`shape_mesh`."""
    if shape.kind != "mesh" or shape.faces is None or len(shape.faces) == 0:
        return shape_mesh(shape)
    mesh = trimesh.Trimesh(
        np.asarray(shape.vertices, dtype=float), np.asarray(shape.faces, dtype=int), process=False
    )
    return mesh.apply_transform(np.asarray(shape.pose, dtype=float))


def visual_of(finger: int, piece: Capsule | Shape, X: np.ndarray | None = None) -> Visual:
    """The :class:`~planner.hands.model.Visual` of an imported visual element: a shape as it
    is, a sphere as an ellipsoid, a capsule as a mesh; ``X`` (4, 4), if given, is the
    element's frame's pose in its joint's moving frame, applied to the shape's pose."""
    X = np.eye(4) if X is None else np.asarray(X, dtype=float)
    if isinstance(piece, Shape):
        return Visual(finger, replace(piece, pose=X @ np.asarray(piece.pose, dtype=float)))
    a, b, r = np.asarray(piece.a, float), np.asarray(piece.b, float), float(piece.radius)
    length = float(np.linalg.norm(b - a))
    if length <= 1e-12:
        shape = Shape(piece.joint, "ellipsoid", X @ _translation(a), np.full(3, r))
        return Visual(finger, shape)
    pose = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], (b - a) / length)
    pose[:3, 3] = 0.5 * (a + b)
    mesh = trimesh.creation.capsule(height=length, radius=r, count=[16, 8])
    shape = Shape(piece.joint, "mesh", X @ pose, np.ones(3), np.asarray(mesh.vertices),
                  np.asarray(mesh.faces))  # fmt: skip
    return Visual(finger, shape)


def _translation(p: np.ndarray) -> np.ndarray:
    X = np.eye(4)
    X[:3, 3] = p
    return X


def _grid(extent: float, spacing: float) -> np.ndarray:
    """Points from -extent to extent, at most ``spacing`` apart, both ends included."""
    count = max(2, math.ceil(2.0 * extent / spacing) + 1) if extent > 0 else 1
    return np.linspace(-extent, extent, count)


def _box_points(half: np.ndarray, spacing: float) -> np.ndarray:
    faces = []
    for axis in range(3):
        u, v = [i for i in range(3) if i != axis]
        U, V = np.meshgrid(_grid(half[u], spacing), _grid(half[v], spacing), indexing="ij")
        for sign in (-1.0, 1.0):
            P = np.zeros((U.size, 3))
            P[:, u], P[:, v], P[:, axis] = U.ravel(), V.ravel(), sign * half[axis]
            faces.append(P)
    return np.unique(np.round(np.concatenate(faces), 12), axis=0)


def _cylinder_points(radius: float, half: float, spacing: float) -> np.ndarray:
    around = max(8, math.ceil(2.0 * math.pi * radius / spacing))
    angles = 2.0 * math.pi * np.arange(around) / around
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
    side = [np.column_stack([ring, np.full(around, z)]) for z in _grid(half, spacing)]
    caps = []
    for rho in np.linspace(0.0, radius, max(2, math.ceil(radius / spacing) + 1))[:-1]:
        n = max(1, math.ceil(2.0 * math.pi * rho / spacing))
        t = 2.0 * math.pi * np.arange(n) / n
        disc = np.stack([rho * np.cos(t), rho * np.sin(t)], axis=1)
        caps += [np.column_stack([disc, np.full(n, z)]) for z in (-half, half)]
    return np.concatenate(side + caps)


def _ellipsoid_points(axes: np.ndarray, spacing: float) -> np.ndarray:
    """Fibonacci points of the unit sphere stretched to the semi-axes."""
    area = 4.0 * math.pi * float(np.max(axes)) ** 2
    n = max(32, math.ceil(2.0 * area / spacing**2))
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1) * axes


def _mesh_points(shape: Shape, spacing: float) -> np.ndarray:
    """Vertices of the convex hull and points on its faces, at most ``spacing`` apart along
    two edges of each face (module docstring).

    Each face is gridded from the vertex where its longest and shortest edges meet, with
    ``ceil(|edge| / spacing)`` steps along each of the two, so a sliver face (hulls of CAD
    meshes have many) gets points along its length only, not a square grid of its longest
    edge; its third edge is sampled at the same spacing. Every cell is a parallelogram with
    sides at most ``spacing``, so every face point is within ``spacing`` of a sample. The
    points are then thinned to one per cube of side ``spacing / 2`` (the first in a fixed
    order): the hulls of CAD meshes have thousands of tiny faces on their curved parts,
    whose corners would be most of the samples; a point dropped is within
    ``sqrt(3) spacing / 2`` of one kept (:func:`covering_radius`)."""
    hull = _hull(shape)
    tri = np.asarray(hull.triangles, dtype=float)  # (F, 3, 3)
    pieces = [np.asarray(hull.vertices, dtype=float)]
    edges = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=-1)  # edge k: vertex k to k + 1
    longest, shortest = edges.argmax(axis=1), edges.argmin(axis=1)
    rows = np.arange(len(tri))
    # the shared vertex of edges k and l (k != l) is k when l == k - 1, else l (mod 3)
    apex = np.where((shortest - longest) % 3 == 2, longest, shortest)
    apex = np.where(longest == shortest, 0, apex)  # an equilateral face: any vertex
    A = tri[rows, apex]
    U = tri[rows, (apex + 1) % 3] - A
    V = tri[rows, (apex + 2) % 3] - A
    n_u = np.maximum(np.ceil(np.linalg.norm(U, axis=1) / spacing), 1).astype(int)
    n_v = np.maximum(np.ceil(np.linalg.norm(V, axis=1) / spacing), 1).astype(int)
    for nu, nv in set(zip(n_u.tolist(), n_v.tolist(), strict=True)):
        faces = np.flatnonzero((n_u == nu) & (n_v == nv))
        i, j = np.meshgrid(np.arange(nu + 1), np.arange(nv + 1), indexing="ij")
        keep = i * nv + j * nu <= nu * nv  # i / nu + j / nv <= 1, in integers
        u, v = i[keep] / nu, j[keep] / nv
        pieces.append((A[faces, None] + u[:, None] * U[faces, None] + v[:, None] * V[faces, None])
                      .reshape(-1, 3))  # fmt: skip
        # the third edge, from U to V, at the same spacing
        steps = max(nu, nv)
        t = np.arange(steps + 1) / steps
        edge = A[faces, None] + (1 - t)[:, None] * U[faces, None] + t[:, None] * V[faces, None]
        pieces.append(edge.reshape(-1, 3))
    points = np.unique(np.round(np.concatenate(pieces), 12), axis=0)
    cells = np.floor(points / (0.5 * spacing)).astype(np.int64)
    _, first = np.unique(cells, axis=0, return_index=True)
    return points[np.sort(first)]


def shape_surface_points(shape: Shape, spacing: float) -> np.ndarray:
    """Points (P, 3) on the shape's surface, in its joint's moving frame, at most about
    ``spacing`` (m) apart (see :func:`covering_radius`)."""
    if not spacing > 0:
        raise InputError(f"spacing: expected a length > 0 (m), got {spacing!r}")
    size = np.asarray(shape.size, dtype=float)
    if shape.kind == "box":
        local = _box_points(size, spacing)
    elif shape.kind == "cylinder":
        local = _cylinder_points(size[0], size[1], spacing)
    elif shape.kind == "ellipsoid":
        local = _ellipsoid_points(size, spacing)
    else:
        return (
            _mesh_points(shape, spacing) @ np.asarray(shape.pose)[:3, :3].T
            + np.asarray(shape.pose)[:3, 3]
        )
    X = np.asarray(shape.pose, dtype=float)
    return local @ X[:3, :3].T + X[:3, 3]


def covering_radius(spacing: float, kind: str = "box") -> float:
    """An upper bound of the distance from any surface point to the nearest sample of
    :func:`shape_surface_points` with that spacing: for boxes and cylinders, a point of a grid
    cell of side ``spacing`` is within ``spacing / sqrt(2)`` of a corner; for meshes, whose
    cells are parallelograms with sides at most ``spacing``, thinned to one point per cube
    of side ``spacing / 2`` (:func:`_mesh_points`), within ``(1 + sqrt(3) / 2) spacing``."""
    if kind == "mesh":
        return float((1.0 + math.sqrt(3.0) / 2.0) * spacing)
    return spacing / math.sqrt(2.0)


def swept_samples(
    capsules: tuple[Capsule, ...],
    shapes: tuple[Shape, ...],
    spacing: float | None = None,
    shape_spacing: float | None = None,
) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
    """Swept-sphere samples of a set of pieces, one entry per piece:
    ``(kind, joint, local points (S, 3), radii (S,))`` with kind 0 for a capsule (axis points,
    at most ``spacing`` apart, default half its radius) and 1 for a shape (surface points, at
    most ``shape_spacing`` apart, default :data:`DEFAULT_SHAPE_SPACING`, radius 0)."""
    out = []
    for c in capsules:
        step = 0.5 * c.radius if spacing is None else spacing
        a, b = np.asarray(c.a, dtype=float), np.asarray(c.b, dtype=float)
        length = float(np.linalg.norm(b - a))
        n = max(2, math.ceil(length / step) + 1) if length > 0 else 1
        t = np.linspace(0.0, 1.0, n)[:, None]
        out.append((0, c.joint, (1.0 - t) * a + t * b, np.full(n, float(c.radius))))
    for s in shapes:
        step = DEFAULT_SHAPE_SPACING if shape_spacing is None else shape_spacing
        points = shape_surface_points(s, step)
        out.append((1, s.joint, points, np.zeros(len(points))))
    return out
