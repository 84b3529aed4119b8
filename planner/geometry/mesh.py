r"""Loading, validating and repairing the object's mesh.

:func:`load_mesh` reads a triangle mesh from a file, from bytes, from the project's sample
meshes (``"sample:<name>"``) or from the fetched YCB objects (``"ycb:<id>"``), checks it, repairs
what can be repaired, and returns an :class:`ObjectMesh`: the mesh in metres, in the file's own
frame, and a :class:`MeshReport` saying what was found and what was changed.

The work is done in two modules: :mod:`planner.geometry.mesh_files` checks the data before
parsing, parses it and scales it; :mod:`planner.geometry.mesh_repair` applies the repairs
below and counts the edges (:func:`~planner.geometry.mesh_repair.edge_balance`). This module
holds the entry point, the source resolution, the usable-surface check and the report.

What is repaired, in this order (each repair that changes something is listed in
``MeshReport.repairs``; a clean mesh reports none):

1. duplicate vertices are merged (equal to within ``trimesh.tol.merge`` = 1e-8 m after
   scaling). STL stores every triangle's corners separately, so joining them is how an STL file
   is read, not a repair, and it is not listed for STL;
2. degenerate faces (a repeated vertex, or zero area) are removed. A zero-area sliver whose three
   distinct vertices lie on a line sits in a T-junction; removing it alone would open a crack,
   so the neighbouring face across its long edge is split at the middle vertex;
3. duplicate faces (the same three vertices) are removed: copies with opposite orientation cancel
   (a zero-thickness membrane), copies with the same orientation are kept once;
4. unreferenced vertices are removed;
5. the winding is made consistent (neighbouring faces traverse their shared edge in opposite
   directions), flipping the fewer faces of each connected piece;
6. closed surfaces are turned outward: a closed piece that lies inside no other piece's bounding
   box is flipped when its volume is negative, and a piece inside another's box (perhaps a
   cavity, whose normals rightly point into it) is flipped with the piece containing it. The
   outward side of an open surface cannot be told; it is left as found.

What is refused, with a :class:`MeshError` that names the source and says what is allowed:
an empty file; data that is not the declared format (random bytes, or PLY data in a file named
``.stl``); an unsupported format name; a face count above ``max_faces`` (checked from the file's
header before parsing where the format has one: binary STL, PLY, OFF; counted in the text for
OBJ and ASCII STL; from the JSON chunk for GLB); no faces; NaN or infinite coordinates; faces
that refer to missing vertices; no usable surface (every face degenerate); and a mesh that is not
a solid: **the minimum accepted is a surface whose vertices do not all lie in one plane**, so
that the object, or at least its convex hull, has a volume, a centre of mass and an inertia. A
single triangle, or any flat sheet, is refused. An open surface (a scan with holes) is accepted
with a warning, and :func:`planner.geometry.body.body_frame` then uses its convex hull.

Closed means every edge is traversed as often in one direction as in the other, so the surface
bounds a solid and the divergence theorem gives its volume and inertia. Watertight (trimesh's
term) is stricter: every edge in exactly two faces. A closed surface that is not manifold (two
solids touching along an edge, an edge shared by four faces) loads with a warning, and its
volume and inertia come from the mesh itself. (Twenty YCB files as shipped are non-manifold
only through collapsed faces and coincident opposite face pairs; repairs 2 and 3 make all 78
watertight.)
"""

from __future__ import annotations

import difflib
import math
import numbers
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from planner.errors import MeshError
from planner.geometry.mesh_files import (
    SNIFF_BYTES,
    check_content,
    check_raw_arrays,
    parsed_arrays,
    scaled,
)
from planner.geometry.mesh_repair import count, repaired, signed_volumes
from planner.tolerances import FLATNESS_RTOL

__all__ = [
    "DEFAULT_MAX_FACES",
    "FILE_TYPES",
    "MeshError",
    "MeshReport",
    "ObjectMesh",
    "load_mesh",
]

DEFAULT_MAX_FACES = 2_000_000
"""Default largest number of triangles :func:`load_mesh` accepts (``max_faces``)."""
FILE_TYPES = ("stl", "obj", "ply", "off", "glb")
"""Mesh formats :func:`load_mesh` reads."""


@dataclass(frozen=True)
class MeshReport:
    """What :func:`load_mesh` found in a mesh and what it changed.

    Attributes
    ----------
    source : str
        Where the mesh came from: a path, ``"<bytes>"``, ``"sample:<name>"`` or ``"ycb:<id>"``.
    file_type : str
        One of :data:`FILE_TYPES`.
    vertices, faces : int
        Counts after repair.
    repairs : tuple of str
        Each repair that changed the mesh, in order, e.g. ``"merged 12 duplicate vertices"``.
    warnings : tuple of str
        What was accepted but is worth knowing (open surface, non-manifold edges, ...).
    watertight : bool
        Every edge is shared by exactly two faces (trimesh's ``is_watertight``).
    winding_consistent : bool
        Every edge shared by two faces is traversed in opposite directions by them.
    closed : bool
        Every edge is traversed equally often in each direction: the surface bounds a solid, so
        ``volume`` and the mesh's inertia are defined. Watertight and consistent implies closed.
    manifold : bool
        No edge is shared by more than two faces.
    is_volume : bool
        Watertight, consistently wound and with positive volume (trimesh's ``is_volume``).
    boundary_edges : int
        Edges not balanced by an opposite traversal (0 when closed): the rims of holes.
    nonmanifold_edges : int
        Edges shared by more than two faces.
    bodies : int
        Connected pieces (through shared vertices).
    euler_number : int
        V - E + F; 2 for each closed genus-0 piece.
    area : float
        Surface area, m^2.
    volume : float or None
        Enclosed volume, m^3, when ``closed``; else None.
    bounds : tuple, shape (2, 3)
        Axis-aligned bounds (min corner, max corner), m, in the file's frame.
    scale : float
        The factor the file's coordinates were multiplied by.
    """

    source: str
    file_type: str
    vertices: int
    faces: int
    repairs: tuple[str, ...]
    warnings: tuple[str, ...]
    watertight: bool
    winding_consistent: bool
    closed: bool
    manifold: bool
    is_volume: bool
    boundary_edges: int
    nonmanifold_edges: int
    bodies: int
    euler_number: int
    area: float
    volume: float | None
    bounds: tuple[tuple[float, float, float], tuple[float, float, float]]
    scale: float

    @property
    def extents(self) -> np.ndarray:
        """Side lengths of the axis-aligned bounding box, shape (3,), m."""
        return np.subtract(self.bounds[1], self.bounds[0])

    def to_dict(self) -> dict[str, Any]:
        """The report as plain JSON types (lists for tuples)."""
        return {
            "source": self.source,
            "file_type": self.file_type,
            "vertices": self.vertices,
            "faces": self.faces,
            "repairs": list(self.repairs),
            "warnings": list(self.warnings),
            "watertight": self.watertight,
            "winding_consistent": self.winding_consistent,
            "closed": self.closed,
            "manifold": self.manifold,
            "is_volume": self.is_volume,
            "boundary_edges": self.boundary_edges,
            "nonmanifold_edges": self.nonmanifold_edges,
            "bodies": self.bodies,
            "euler_number": self.euler_number,
            "area": self.area,
            "volume": self.volume,
            "bounds": [list(self.bounds[0]), list(self.bounds[1])],
            "extents": [float(e) for e in self.extents],
            "scale": self.scale,
        }


@dataclass(frozen=True)
class ObjectMesh:
    """A loaded, checked and repaired object mesh.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        The mesh in metres, in the mesh file's frame (the "mesh frame" M). Treat it as read-only:
        :class:`MeshReport` describes it as loaded; copy it before changing it.
    report : MeshReport
    """

    mesh: trimesh.Trimesh
    report: MeshReport


# --------------------------------------------------------------------------------------------
# the public entry point
# --------------------------------------------------------------------------------------------


def load_mesh(
    source: str | os.PathLike | bytes,
    *,
    file_type: str | None = None,
    scale: float = 1.0,
    max_faces: int = DEFAULT_MAX_FACES,
) -> ObjectMesh:
    """Load, check and repair an object mesh.

    Parameters
    ----------
    source : str, path-like or bytes
        A path to an STL, OBJ, PLY, OFF or GLB file (the type from the suffix unless
        ``file_type`` is given); the file's content as ``bytes`` (then ``file_type`` is
        required); ``"sample:<name>"``, one of the project's sample meshes
        (:data:`planner.geometry.samples.SAMPLES`); or ``"ycb:<id>"``, a fetched YCB object
        (:func:`planner.geometry.ycb.fetch_ycb`). Scenes (GLB, multi-object OBJ) are
        concatenated into one mesh, with their node transforms applied.
    file_type : str, optional
        One of :data:`FILE_TYPES` (case and a leading dot are ignored). Checked, but not used,
        for ``"sample:"`` and ``"ycb:"`` references (those are STL).
    scale : float
        Multiplies every coordinate, so that the result is in metres (0.001 for a file in
        millimetres). Finite and > 0.
    max_faces : int
        Refuse meshes with more triangles than this, before heavy processing.

    Returns
    -------
    ObjectMesh

    Raises
    ------
    MeshError
        For every input that cannot be used; see the module docstring.
    """
    scale = _checked_scale(scale)
    max_faces = _checked_max_faces(max_faces)
    declared = None if file_type is None else _checked_file_type(file_type, "as given")
    if isinstance(source, str) and source.startswith("sample:"):
        return _load_sample(source, scale, max_faces)
    if isinstance(source, str) and source.startswith("ycb:"):
        return _load_ycb(source, scale, max_faces)
    if isinstance(source, bytes | bytearray | memoryview):
        if declared is None:
            raise MeshError(
                "bytes given without file_type: pass file_type=one of " + ", ".join(FILE_TYPES)
            )
        return mesh_from_bytes(bytes(source), declared, "<bytes>", scale, max_faces)
    if isinstance(source, str | os.PathLike):
        return _load_path(Path(source), declared, scale, max_faces)
    raise MeshError(
        f"source must be a path, bytes, 'sample:<name>' or 'ycb:<id>', got {type(source).__name__}"
    )


def mesh_from_bytes(
    data: bytes, file_type: str, label: str, scale: float = 1.0, max_faces: int = DEFAULT_MAX_FACES
) -> ObjectMesh:
    """Parse, check and repair the bytes of a mesh file (the work of :func:`load_mesh`).

    Parameters
    ----------
    data : bytes
    file_type : str
        One of :data:`FILE_TYPES`.
    label : str
        The source named in messages and in ``MeshReport.source``.
    scale, max_faces
        As for :func:`load_mesh` (already checked).
    """
    return _object_mesh(data, file_type, label, "as given", scale, max_faces)


def _object_mesh(
    data: bytes, file_type: str, label: str, origin: str, scale: float, max_faces: int
) -> ObjectMesh:
    check_content(data, file_type, label, origin, max_faces)
    vertices, faces = parsed_arrays(data, file_type, label)
    check_raw_arrays(vertices, faces, label, file_type, max_faces)
    vertices = scaled(vertices, scale, label)
    vertices, faces, repairs, topology = repaired(vertices, faces, weld_silently=file_type == "stl")
    _check_usable(vertices, faces, label, repairs)
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    report = _report(mesh, label, file_type, scale, tuple(repairs), topology)
    return ObjectMesh(mesh=mesh, report=report)


# --------------------------------------------------------------------------------------------
# resolving the source
# --------------------------------------------------------------------------------------------


def _checked_scale(scale: Any) -> float:
    ok = isinstance(scale, numbers.Real) and not isinstance(scale, bool)
    if not ok or not math.isfinite(float(scale)) or float(scale) <= 0:
        raise MeshError(
            "scale must be a finite number > 0 (e.g. 0.001 for a file in millimetres), "
            f"got {scale!r}"
        )
    return float(scale)


def _checked_max_faces(max_faces: Any) -> int:
    if isinstance(max_faces, bool) or not isinstance(max_faces, numbers.Integral):
        raise MeshError(f"max_faces must be a positive integer, got {max_faces!r}")
    if max_faces < 1:
        raise MeshError(f"max_faces must be a positive integer, got {max_faces!r}")
    return int(max_faces)


def _checked_file_type(file_type: Any, origin: str) -> str:
    if not isinstance(file_type, str):
        raise MeshError(f"file_type must be a string, one of {', '.join(FILE_TYPES)}")
    name = file_type.strip().lower().lstrip(".")
    if name not in FILE_TYPES:
        raise MeshError(
            f"unsupported file type {file_type!r} ({origin}); allowed: {', '.join(FILE_TYPES)}"
        )
    return name


def _load_path(path: Path, declared: str | None, scale: float, max_faces: int) -> ObjectMesh:
    label = str(path)
    if not path.exists():
        raise MeshError(f"{label}: no such file")
    if not path.is_file():
        raise MeshError(f"{label}: not a regular file")
    if declared is None:
        if not path.suffix:
            raise MeshError(
                f"{label}: cannot tell the file type: no suffix; "
                f"pass file_type=one of {', '.join(FILE_TYPES)}"
            )
        file_type = _checked_file_type(path.suffix, f"from the suffix of {label}")
        origin = f"from the suffix {path.suffix!r}"
    else:
        file_type, origin = declared, "as given"
    try:
        with path.open("rb") as handle:
            head = handle.read(SNIFF_BYTES)
            size = path.stat().st_size
            check_content(head, file_type, label, origin, max_faces, size=size)
            data = head + handle.read()
    except OSError as exc:
        raise MeshError(f"{label}: cannot read the file: {exc.strerror or exc}") from None
    return _object_mesh(data, file_type, label, origin, scale, max_faces)


def _load_sample(source: str, scale: float, max_faces: int) -> ObjectMesh:
    from planner.geometry.samples import SAMPLES, sample_stl_bytes

    name = source[len("sample:") :]
    if name not in SAMPLES:
        raise MeshError(
            f"unknown sample {name!r} in {source!r}; available: {', '.join(sorted(SAMPLES))}"
            + _did_you_mean(name, SAMPLES)
        )
    return mesh_from_bytes(sample_stl_bytes(name), "stl", source, scale, max_faces)


def _load_ycb(source: str, scale: float, max_faces: int) -> ObjectMesh:
    from planner.geometry.ycb import ycb_path

    ycb_id = source[len("ycb:") :]
    if not re.fullmatch(r"[A-Za-z0-9_\-]+", ycb_id):
        raise MeshError(
            f"malformed YCB reference {source!r}: expected 'ycb:<id>' with an id such as "
            "'025_mug' or '065-a_cups' (see `grasp-planner meshes list`)"
        )
    path = ycb_path(ycb_id)
    obj = _load_path(path, "stl", scale, max_faces)
    report = _replace_source(obj.report, source)
    return ObjectMesh(mesh=obj.mesh, report=report)


def _replace_source(report: MeshReport, source: str) -> MeshReport:
    fields = dict(report.__dict__)
    fields["source"] = source
    return MeshReport(**fields)


def _did_you_mean(name: str, choices: Any) -> str:
    close = difflib.get_close_matches(name, list(choices), n=3, cutoff=0.5)
    return f" (did you mean {', '.join(close)}?)" if close else ""


# --------------------------------------------------------------------------------------------
# the usable-surface check and the report
# --------------------------------------------------------------------------------------------


def _check_usable(vertices: np.ndarray, faces: np.ndarray, label: str, repairs: list[str]) -> None:
    if len(faces) == 0:
        done = "; ".join(repairs) or "nothing"
        raise MeshError(
            f"{label}: no usable surface: every face is degenerate (zero area) or duplicated "
            f"(repairs done: {done}); a mesh needs faces with area"
        )
    spread = np.sqrt(np.maximum(np.linalg.eigvalsh(np.cov(vertices.T, bias=True)), 0.0))
    if spread[0] <= FLATNESS_RTOL * spread[-1]:
        n = len(faces)
        raise MeshError(
            f"{label}: not a solid: {n} face{'s' if n != 1 else ''}, zero volume: all "
            f"{len(vertices)} vertices lie in one plane; a grasp needs a three-dimensional "
            "object (a closed surface, or an open one whose convex hull has a volume)"
        )


def _report(
    mesh: trimesh.Trimesh,
    label: str,
    file_type: str,
    scale: float,
    repairs: tuple[str, ...],
    stats: dict[str, int],
) -> MeshReport:
    faces = np.asarray(mesh.faces)
    vertices = np.asarray(mesh.vertices)
    closed = stats["unbalanced"] == 0
    manifold = stats["nonmanifold"] == 0
    watertight = stats["boundary"] == 0 and manifold
    consistent = stats["inconsistent"] == 0
    volume = float(signed_volumes(vertices, faces).sum()) if closed else None
    bodies = stats["bodies"]
    low, high = ((float(x), float(y), float(z)) for x, y, z in mesh.bounds)
    report = MeshReport(
        source=label,
        file_type=file_type,
        vertices=len(vertices),
        faces=len(faces),
        repairs=repairs,
        warnings=(),
        watertight=watertight,
        winding_consistent=consistent,
        closed=closed,
        manifold=manifold,
        is_volume=bool(watertight and consistent and volume is not None and volume > 0),
        boundary_edges=stats["unbalanced"],
        nonmanifold_edges=stats["nonmanifold"],
        bodies=bodies,
        euler_number=len(vertices) - stats["edges"] + len(faces),
        area=float(mesh.area),
        volume=volume,
        bounds=(low, high),
        scale=scale,
    )
    fields = dict(report.__dict__)
    fields["warnings"] = _warnings(report)
    return MeshReport(**fields)


def _warnings(report: MeshReport) -> tuple[str, ...]:
    found = []
    if not report.closed:
        found.append(
            f"open surface: {count(report.boundary_edges, 'edge')} on holes; volume is None and "
            "body_frame uses the convex hull's mass properties"
        )
    if not report.manifold:
        found.append(
            f"not manifold: {count(report.nonmanifold_edges, 'edge is', 'edges are')} shared "
            "by more than two faces"
            + (
                "; the surface is closed, so volume and inertia still come from it"
                if report.closed
                else ""
            )
        )
    if report.closed and report.volume is not None and report.volume <= 0:
        found.append("closed surface with no positive volume; body_frame uses the convex hull")
    if not report.winding_consistent:
        found.append("winding could not be made consistent everywhere (a non-orientable piece?)")
    size = float(np.max(report.extents))
    if size > 10.0:
        found.append(
            f"largest extent {size:.3g} m: is the file in millimetres? pass scale=0.001 "
            "(or 0.01 for centimetres)"
        )
    elif size < 1e-3:
        found.append(f"largest extent {size:.3g} m, smaller than 1 mm: are the units right?")
    if report.bodies > 1:
        found.append(f"{report.bodies} separate pieces; they are treated as one rigid object")
    return tuple(found)
