r"""Loading, validating and repairing the object's mesh.

:func:`load_mesh` reads a triangle mesh from a file, from bytes, from the project's sample
meshes (``"sample:<name>"``) or from the fetched YCB objects (``"ycb:<id>"``), checks it, repairs
what can be repaired, and returns an :class:`ObjectMesh`: the mesh in metres, in the file's own
frame, and a :class:`MeshReport` saying what was found and what was changed.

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
import io
import json
import math
import numbers
import os
import re
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy import sparse
from scipy.sparse import csgraph

from planner.errors import MeshError
from planner.limits import MAX_LENGTH
from planner.tolerances import FLATNESS_RTOL

__all__ = [
    "DEFAULT_MAX_FACES",
    "FILE_TYPES",
    "MeshError",
    "MeshReport",
    "ObjectMesh",
    "edge_balance",
    "load_mesh",
    "signed_volume",
]

DEFAULT_MAX_FACES = 2_000_000
"""Default largest number of triangles :func:`load_mesh` accepts (``max_faces``)."""
FILE_TYPES = ("stl", "obj", "ply", "off", "glb")
"""Mesh formats :func:`load_mesh` reads."""
MERGE_TOL = trimesh.tol.merge
"""Vertices closer than this (m, after scaling) are merged; faces thinner than this are
degenerate."""
MAX_COORDINATE = MAX_LENGTH
"""Largest accepted coordinate magnitude after scaling, m (a larger one means wrong units;
:mod:`planner.limits`)."""

_FORMAT_NAMES = {"stl": "STL", "obj": "OBJ", "ply": "PLY", "off": "OFF", "glb": "GLB"}
_SNIFF_BYTES = 65536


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
    _check_content(data, file_type, label, origin, max_faces)
    vertices, faces = _parsed_arrays(data, file_type, label)
    _check_raw_arrays(vertices, faces, label, file_type, max_faces)
    vertices = _scaled(vertices, scale, label)
    vertices, faces, repairs, topology = _repaired(
        vertices, faces, weld_silently=file_type == "stl"
    )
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
            head = handle.read(_SNIFF_BYTES)
            size = path.stat().st_size
            _check_content(head, file_type, label, origin, max_faces, size=size)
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
# checking the content before parsing
# --------------------------------------------------------------------------------------------


def _check_content(
    data: bytes,
    file_type: str,
    label: str,
    origin: str,
    max_faces: int,
    size: int | None = None,
) -> None:
    """Refuse empty data, data of another format and declared face counts over the limit.

    ``data`` may be only the head of a file of ``size`` bytes.
    """
    size = len(data) if size is None else size
    if size == 0:
        raise MeshError(f"{label}: empty file (0 bytes); expected {_FORMAT_NAMES[file_type]} data")
    found = _sniffed_format(data, size)
    if found is not None and found != file_type:
        raise MeshError(
            f"{label}: the data is {_FORMAT_NAMES[found]}, not {_FORMAT_NAMES[file_type]} "
            f"(file type {file_type!r} {origin}); rename the file or pass file_type={found!r}"
        )
    claimed = _declared_face_count(data, file_type, label, size, max_faces)
    if claimed is not None and claimed > max_faces:
        raise MeshError(
            f"{label}: {claimed:,} faces, more than max_faces={max_faces:,}; refused before "
            "parsing; simplify the mesh or raise max_faces"
        )


def _sniffed_format(data: bytes, size: int) -> str | None:
    """The format the data's own signature names, or None (OBJ, or unrecognised)."""
    head = data[:1024].lstrip()
    if data[:4] == b"glTF":
        return "glb"
    if head[:3] == b"ply" and head[3:4] in (b"\n", b"\r"):
        return "ply"
    if re.match(rb"[A-Z0-9]{0,5}OFF\b", head):
        return "off"
    if _binary_stl_count(data, size) is not None:
        return "stl"
    if head[:5].lower() == b"solid" and b"\x00" not in data[:1024]:
        return "stl"
    return None


def _binary_stl_count(data: bytes, size: int) -> int | None:
    """The face count of a binary STL whose size matches its header, else None."""
    if size < 84 or len(data) < 84:
        return None
    (count,) = struct.unpack_from("<I", data, 80)
    return count if size == 84 + 50 * count else None


def _declared_face_count(
    data: bytes, file_type: str, label: str, size: int, max_faces: int
) -> int | None:
    """The number of faces the file says it holds (None when it does not say)."""
    if file_type == "stl":
        return _stl_face_count(data, label, size, max_faces)
    if file_type == "ply":
        return _ply_face_count(data, label)
    if file_type == "off":
        return _off_face_count(data, label)
    if file_type == "obj":
        return _obj_face_count(data, label, size)
    return _glb_face_count(data, label)


def _stl_face_count(data: bytes, label: str, size: int, max_faces: int) -> int | None:
    count = _binary_stl_count(data, size)
    if count is not None:
        return count
    if data[:1024].lstrip()[:5].lower() == b"solid" and b"\x00" not in data[:1024]:
        return data.count(b"endfacet") if len(data) == size else None
    if size < 84:
        raise MeshError(
            f"{label}: not a valid STL file: {size} bytes is shorter than the 84-byte header of a "
            "binary STL, and it does not start with 'solid' as an ASCII STL does"
        )
    (claimed,) = struct.unpack_from("<I", data, 80)
    expected = 84 + 50 * claimed
    if claimed > max_faces:
        raise MeshError(
            f"{label}: its binary STL header claims {claimed:,} faces, more than "
            f"max_faces={max_faces:,}; refused before parsing (and the data, {size:,} bytes, is "
            f"not the {expected:,} bytes such a file needs: not a valid binary STL)"
        )
    raise MeshError(
        f"{label}: not a valid STL file: a binary STL with the {claimed:,} faces its header "
        f"claims has {expected:,} bytes, this has {size:,}; and it does not start with 'solid' "
        "as an ASCII STL does"
    )


def _ply_face_count(data: bytes, label: str) -> int | None:
    head = data[:_SNIFF_BYTES].lstrip()
    if not head.startswith(b"ply"):
        raise MeshError(f"{label}: not a valid PLY file: PLY data starts with the word 'ply'")
    end = head.find(b"end_header")
    if end < 0:
        raise MeshError(f"{label}: not a valid PLY file: no 'end_header' line in its header")
    match = re.search(rb"element\s+face\s+(\d+)", head[:end])
    return int(match.group(1)) if match else None


def _off_face_count(data: bytes, label: str) -> int | None:
    text = data[:_SNIFF_BYTES].decode("latin-1")
    lines = [line.split("#", 1)[0].strip() for line in text.splitlines()]
    tokens = " ".join(line for line in lines if line).split()
    if not tokens or not re.fullmatch(r"[A-Z0-9]{0,5}OFF", tokens[0]):
        raise MeshError(f"{label}: not a valid OFF file: OFF data starts with the keyword 'OFF'")
    try:
        return int(tokens[2])
    except (IndexError, ValueError):
        raise MeshError(
            f"{label}: not a valid OFF file: the header must give the vertex and face counts"
        ) from None


def _obj_face_count(data: bytes, label: str, size: int) -> int | None:
    if b"\x00" in data[:_SNIFF_BYTES]:
        raise MeshError(
            f"{label}: not a valid OBJ file: it holds binary data (NUL bytes); OBJ is a text format"
        )
    if len(data) < size:
        return None
    return data.count(b"\nf ") + data.count(b"\nf\t") + int(data[:2] in (b"f ", b"f\t"))


def _glb_face_count(data: bytes, label: str) -> int | None:
    if data[:4] != b"glTF" or len(data) < 20:
        raise MeshError(f"{label}: not a valid GLB file: GLB data starts with the magic 'glTF'")
    try:
        (length, kind) = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON":
            return None
        document = json.loads(data[20 : 20 + length])
        accessors = document.get("accessors", [])
        total = 0
        for mesh in document.get("meshes", []):
            for primitive in mesh.get("primitives", []):
                index = primitive.get("indices", primitive.get("attributes", {}).get("POSITION"))
                if index is not None and primitive.get("mode", 4) == 4:
                    total += int(accessors[index]["count"]) // 3
        return total
    except (ValueError, KeyError, IndexError, TypeError, struct.error):
        return None


# --------------------------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------------------------


def _parsed_arrays(data: bytes, file_type: str, label: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) float and triangles (m, 3) int of every mesh in the file, concatenated."""
    if file_type in ("obj", "off"):
        data = _utf8(data)
    try:
        with np.errstate(all="ignore"):
            scene = trimesh.load_scene(io.BytesIO(data), file_type=file_type, process=False)
            geometry = scene.dump()
            parts = [g for g in geometry if isinstance(g, trimesh.Trimesh)]
            if not parts:  # e.g. a point cloud: report its vertices, with no faces
                points = [np.asarray(g.vertices) for g in geometry if hasattr(g, "vertices")]
                vertices = np.concatenate(points) if points else np.zeros((0, 3))
                return vertices.reshape(-1, 3), np.zeros((0, 3), dtype=np.int64)
    except Exception as exc:  # trimesh raises many types for malformed input
        if file_type == "obj":
            _check_obj_indices(data, label)  # says which face line, if that is the cause
        raise MeshError(
            f"{label}: not a valid {_FORMAT_NAMES[file_type]} file: could not be read "
            f"({type(exc).__name__}: {exc})"
        ) from None
    return _concatenated(parts)


def _check_obj_indices(data: bytes, label: str) -> None:
    """A MeshError naming the first ``f`` line of an OBJ file that refers to a vertex the file
    does not define (indices count from 1 over all ``v`` lines; negative ones back from the
    last ``v`` line before the face)."""
    lines = [line.split() for line in data.decode("utf-8", "replace").splitlines()]
    total = sum(1 for words in lines if words[:1] == ["v"])
    before = 0
    for number, words in enumerate(lines, start=1):
        if words[:1] == ["v"]:
            before += 1
        if words[:1] != ["f"]:
            continue
        for word in words[1:]:
            try:
                index = int(word.split("/")[0])
            except ValueError:
                raise MeshError(
                    f"{label}: line {number}: face entry {word!r} is not a vertex index "
                    "(expected v, v/vt, v//vn or v/vt/vn with integers)"
                ) from None
            if not (1 <= index <= total or -before <= index <= -1):
                raise MeshError(
                    f"{label}: line {number}: a face refers to vertex {index}, but the file "
                    f"defines {_count(total, 'vertex', 'vertices')} (OBJ indices count from 1; "
                    "negative ones back from the last vertex before the face)"
                )


def _utf8(data: bytes) -> bytes:
    """Text data as valid UTF-8 (a Latin-1 file is re-encoded; trimesh decodes UTF-8)."""
    try:
        data.decode("utf-8")
        return data
    except UnicodeDecodeError:
        return data.decode("latin-1").encode("utf-8")


def _concatenated(parts: list[trimesh.Trimesh]) -> tuple[np.ndarray, np.ndarray]:
    vertices, faces, offset = [], [], 0
    for part in parts:
        v = np.asarray(part.vertices, dtype=float).reshape(-1, 3)
        f = np.asarray(part.faces, dtype=np.int64).reshape(-1, 3)
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(vertices), np.concatenate(faces)


def _check_raw_arrays(
    vertices: np.ndarray, faces: np.ndarray, label: str, file_type: str, max_faces: int
) -> None:
    name = _FORMAT_NAMES[file_type]
    if len(faces) == 0:
        held = _count(len(vertices), "vertex", "vertices")
        raise MeshError(
            f"{label}: no faces: the {name} data holds {held} "
            "and no triangles (a point cloud or an empty scene?); a mesh needs faces"
        )
    if len(faces) > max_faces:
        raise MeshError(
            f"{label}: {len(faces):,} faces, more than max_faces={max_faces:,}; simplify the "
            "mesh or raise max_faces"
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(
            f"{label}: faces refer to vertices that do not exist (indices {int(faces.min())} to "
            f"{int(faces.max())}, with {len(vertices)} vertices)"
        )
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise MeshError(
            f"{label}: {int(bad.sum())} of {len(vertices)} vertices have NaN or infinite "
            "coordinates; every coordinate must be finite"
        )


def _scaled(vertices: np.ndarray, scale: float, label: str) -> np.ndarray:
    with np.errstate(over="ignore"):
        scaled = vertices * scale
    largest = float(np.abs(scaled).max()) if scaled.size else 0.0
    if not largest <= MAX_COORDINATE:
        raise MeshError(
            f"{label}: coordinates reach {largest:.3g} m after scaling by {scale!r}; at most "
            f"{MAX_COORDINATE:g} m is accepted: are the units right?"
        )
    return scaled


# --------------------------------------------------------------------------------------------
# repairs
# --------------------------------------------------------------------------------------------


def _repaired(
    vertices: np.ndarray, faces: np.ndarray, *, weld_silently: bool
) -> tuple[np.ndarray, np.ndarray, list[str], dict[str, int]]:
    """Apply the repairs of the module docstring.

    Returns the vertices, the faces, what was done, and the topology of the result (the
    counts of :func:`edge_balance` and ``bodies``).
    """
    repairs: list[str] = []
    vertices, faces, merged = _welded(vertices, faces)
    if merged and not weld_silently:
        repairs.append(f"merged {_count(merged, 'duplicate vertex', 'duplicate vertices')}")
    faces, removed, split = _without_degenerate_faces(vertices, faces)
    if removed:
        text = f"removed {_count(removed, 'degenerate face')}"
        if split:
            text += f" (split {_count(split, 'neighbouring face')} to close the T-junctions)"
        repairs.append(text)
    faces, removed = _without_duplicate_faces(faces)
    if removed:
        repairs.append(f"removed {_count(removed, 'duplicate face')}")
    vertices, faces, removed = _without_unreferenced_vertices(vertices, faces)
    if removed:
        repairs.append(f"removed {_count(removed, 'unreferenced vertex', 'unreferenced vertices')}")
    if len(faces) == 0:
        return vertices, faces, repairs, {**edge_balance(faces), "bodies": 0}
    table = _EdgeTable.of(faces)
    faces, flipped = _consistently_wound(faces, table)
    if flipped:
        repairs.append(f"fixed winding of {_count(flipped, 'face')}")
        table = _EdgeTable.of(faces)
    pieces = _pieces(faces, len(vertices))
    faces, text = _outward(vertices, faces, table, pieces)
    if text:
        repairs.append(text)
    # flipping whole pieces changes no edge's count or |balance|: the table still describes faces
    return vertices, faces, repairs, {**table.stats(), "bodies": int(pieces.max()) + 1}


def _count(n: int, singular: str, plural: str | None = None) -> str:
    """``"1 face"``, ``"3 faces"``."""
    return f"{n} {singular if n == 1 else plural or singular + 's'}"


def _welded(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Merge vertices equal to within :data:`MERGE_TOL`; return the count merged."""
    digits = trimesh.util.decimal_to_digits(MERGE_TOL)
    unique, inverse = trimesh.grouping.unique_rows(vertices, digits=digits)
    if len(unique) == len(vertices):
        return vertices, faces, 0
    return vertices[unique], inverse[faces], len(vertices) - len(unique)


def _without_degenerate_faces(
    vertices: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, int, int]:
    """Drop faces with a repeated vertex or zero area, closing the T-junctions of slivers.

    Returns the faces, how many were removed and how many neighbours were split.
    """
    good = _triangle_heights(vertices[faces]) > MERGE_TOL
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
    repeated |= faces[:, 0] == faces[:, 2]
    good &= ~repeated
    if good.all():
        return faces, 0, 0
    slivers = faces[~good & ~repeated]
    kept = faces[good]
    kept, split = _split_t_junctions(vertices, kept, slivers)
    return kept, int((~good).sum()), split


def _triangle_heights(triangles: np.ndarray) -> np.ndarray:
    """Each triangle's smallest height (twice its area over its longest edge), shape (m,), m."""
    edges = triangles[:, [1, 2, 0]] - triangles
    double_area = np.linalg.norm(np.cross(edges[:, 0], edges[:, 1]), axis=1)
    longest = np.linalg.norm(edges, axis=2).max(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(longest > 0, double_area / longest, 0.0)


def _split_t_junctions(
    vertices: np.ndarray, faces: np.ndarray, slivers: np.ndarray
) -> tuple[np.ndarray, int]:
    """Split, at a sliver's middle vertex, the one face across the sliver's long edge.

    A zero-area sliver (m, s, e) with m between s and e balances the edges of a closed surface
    whose face across s-e has no vertex at m. When exactly one face traverses that edge as
    e -> s (opposite to the sliver), that face (e, s, x) becomes (e, m, x) and (m, s, x), and the
    surface stays closed without the sliver. Slivers in other configurations are just removed.
    """
    if len(slivers) == 0 or len(slivers) > 10_000:
        return faces, 0
    n = len(vertices)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    keys = directed[:, 0] * n + directed[:, 1]
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    used = np.zeros(len(faces), dtype=bool)
    extra = []
    for sliver in slivers.tolist():
        i = sliver.index(_middle_corner(vertices, sliver))
        middle, start, end = sliver[i], sliver[(i + 1) % 3], sliver[(i + 2) % 3]
        lo, hi = np.searchsorted(sorted_keys, [end * n + start, end * n + start + 1])
        if hi - lo != 1 or used[order[lo] // 3]:
            continue
        k = order[lo] // 3
        f = faces[k].tolist()
        x = f[(f.index(end) + 2) % 3]
        used[k] = True
        extra.extend([(end, middle, x), (middle, start, x)])
    if not extra:
        return faces, 0
    kept = np.concatenate([faces[~used], np.array(extra, dtype=faces.dtype).reshape(-1, 3)])
    return kept, int(used.sum())


def _middle_corner(vertices: np.ndarray, face: list[int]) -> int:
    """The vertex of a collinear triangle that lies between the other two."""
    p = vertices[face]
    lengths = np.linalg.norm(p[[1, 2, 0]] - p[[2, 0, 1]], axis=1)  # opposite each corner
    return face[int(np.argmax(lengths))]


def _without_duplicate_faces(faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Collapse faces on the same three vertices to their net orientation (zero or one face)."""
    order = np.argsort(faces, axis=1)
    _, group, counts = np.unique(
        _row_keys(np.take_along_axis(faces, order, axis=1)), return_inverse=True, return_counts=True
    )
    group = group.reshape(-1)
    if (counts == 1).all():
        return faces, 0
    sign = _permutation_sign(order)
    net = np.sign(np.bincount(group, weights=sign, minlength=len(counts)))
    candidates = np.nonzero(sign == net[group])[0]  # members with the net orientation
    _, first = np.unique(group[candidates], return_index=True)
    keep = np.zeros(len(faces), dtype=bool)
    keep[candidates[first]] = True
    return faces[keep], int((~keep).sum())


def _permutation_sign(order: np.ndarray) -> np.ndarray:
    """+1 for an even permutation of (0, 1, 2) in each row of ``order``, -1 for odd."""
    even = (order == [0, 1, 2]).all(1) | (order == [1, 2, 0]).all(1) | (order == [2, 0, 1]).all(1)
    return np.where(even, 1.0, -1.0)


def _without_unreferenced_vertices(
    vertices: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, np.ndarray, int]:
    used = np.zeros(len(vertices), dtype=bool)
    used[faces] = True
    if used.all():
        return vertices, faces, 0
    new_index = np.cumsum(used) - 1
    return vertices[used], new_index[faces], int((~used).sum())


def _consistently_wound(faces: np.ndarray, table: _EdgeTable) -> tuple[np.ndarray, int]:
    """Flip faces so that faces sharing a manifold edge traverse it in opposite directions.

    Propagates orientation over a spanning forest of the face adjacency (edges shared by
    exactly two faces); in each connected piece the smaller of the two orientation classes is
    flipped. Returns the faces and the number flipped.
    """
    if table.stats()["inconsistent"] == 0:
        return faces, 0
    pairs, parity = _adjacent_face_pairs(table)
    if len(pairs) == 0 or not parity.any():
        return faces, 0
    flip = _flip_assignment(len(faces), pairs, parity)
    if not flip.any():
        return faces, 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return faces, int(flip.sum())


def _adjacent_face_pairs(table: _EdgeTable) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (k, 2) of faces sharing an edge used by exactly two faces, and whether the pair is
    inconsistently wound (both traverse the edge the same way)."""
    shared: np.ndarray = np.nonzero(table.counts[table.inverse] == 2)[0]
    shared = shared[np.argsort(table.inverse[shared], kind="stable")].reshape(-1, 2)
    pairs = shared // 3
    parity = table.forward[shared[:, 0]] == table.forward[shared[:, 1]]
    return pairs, parity


def _flip_assignment(n_faces: int, pairs: np.ndarray, parity: np.ndarray) -> np.ndarray:
    """Which faces to flip so that as many adjacent pairs as possible agree (bool, (n,))."""
    n_pieces, labels = csgraph.connected_components(
        sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), (n_faces, n_faces)),
        directed=False,
    )
    roots = np.full(n_pieces, n_faces)
    np.minimum.at(roots, labels, np.arange(n_faces))
    hub = n_faces  # a virtual node joined to each piece's root, so one BFS spans the forest
    rows = np.concatenate([pairs[:, 0], pairs[:, 1], np.full(n_pieces, hub)])
    cols = np.concatenate([pairs[:, 1], pairs[:, 0], roots])
    weight = np.concatenate([parity, parity, np.zeros(n_pieces, dtype=bool)]) + 1.0
    graph = sparse.csr_matrix((weight, (rows, cols)), (n_faces + 1, n_faces + 1))
    _, predecessor = csgraph.breadth_first_order(graph, hub, directed=True)
    parent = predecessor[:n_faces].copy()
    parent[parent < 0] = hub
    flip = (np.asarray(graph[np.arange(n_faces), parent]).ravel() - 1.0) > 0.5
    flip = np.append(flip, False)
    parent = np.append(parent, hub)
    while (parent != hub).any():  # pointer jumping: accumulate parity up to the hub
        flip = flip ^ flip[parent]
        parent = parent[parent]
    flip = flip[:n_faces]
    flipped = np.bincount(labels, weights=flip, minlength=n_pieces)
    size = np.bincount(labels, minlength=n_pieces)
    return flip ^ (flipped > size / 2)[labels]


def _outward(
    vertices: np.ndarray, faces: np.ndarray, table: _EdgeTable, pieces: np.ndarray
) -> tuple[np.ndarray, str]:
    """Turn closed surfaces outward; return the faces and the repair done ("" if none).

    A closed piece inside no other piece's bounding box is flipped when its volume is negative;
    a piece inside another's box (perhaps a cavity, whose normals rightly point into it) is
    flipped when a piece containing it is. With more than 1000 pieces, everything closed is
    flipped when the total volume is negative.
    """
    volume = np.bincount(pieces, weights=_signed_volumes(vertices, faces))
    closed = _closed_pieces(table, pieces)
    if len(closed) > 1000:
        flip = closed & (volume[closed].sum() < 0)
    else:
        flip = _pieces_to_flip(vertices, faces, pieces, closed, volume)
    if not flip.any():
        return faces, ""
    chosen = flip[pieces]
    faces = faces.copy()
    faces[chosen] = faces[chosen][:, ::-1]
    if chosen.all():
        return faces, "flipped all normals outward (the mesh was inside out)"
    pieces_text = _count(int(flip.sum()), "inside-out piece")
    return faces, f"flipped {_count(int(chosen.sum()), 'face')} of {pieces_text} outward"


def _pieces_to_flip(
    vertices: np.ndarray,
    faces: np.ndarray,
    pieces: np.ndarray,
    closed: np.ndarray,
    volume: np.ndarray,
) -> np.ndarray:
    """Which closed pieces to flip (bool, one per piece); see :func:`_outward`."""
    n = len(closed)
    corners = vertices[faces]
    low = np.full((n, 3), np.inf)
    high = np.full((n, 3), -np.inf)
    np.minimum.at(low, pieces, corners.min(axis=1))
    np.maximum.at(high, pieces, corners.max(axis=1))
    inside = (low[:, None] >= low[None]).all(axis=2) & (high[:, None] <= high[None]).all(axis=2)
    inside = np.asarray(inside)  # (n, n): numpy's stub of .all(axis=) also allows a scalar
    np.fill_diagonal(inside, False)  # inside[i, j]: piece i lies in piece j's box
    outer = closed & ~(inside & closed[None]).any(axis=1)
    flip = outer & (volume < 0)
    nested = closed & ~outer
    flip[nested] = (inside[nested] & flip[None]).any(axis=1)
    return flip


def _signed_volumes(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Each face's contribution det(v0, v1, v2) / 6 to the enclosed volume, shape (m,)."""
    v = vertices[faces] - vertices.mean(axis=0)
    return np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])) / 6.0


def _pieces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """The connected piece (through shared vertices) of each face, labels 0..k-1, shape (m,).

    Every vertex must be referenced by a face.
    """
    rows, cols = faces.ravel(), faces[:, [1, 2, 0]].ravel()
    graph = sparse.coo_matrix(
        (np.ones(rows.size, dtype=np.float32), (rows, cols)), (n_vertices, n_vertices)
    )
    _, labels = csgraph.connected_components(graph, directed=False)
    return labels[faces[:, 0]]


def _closed_pieces(table: _EdgeTable, pieces: np.ndarray) -> np.ndarray:
    """Whether each piece's edges are balanced (bool, one per piece)."""
    unbalanced_face = np.zeros(len(pieces), dtype=bool)
    unbalanced_face[np.nonzero(table.balance[table.inverse] != 0)[0] // 3] = True
    return np.bincount(pieces, weights=unbalanced_face, minlength=pieces.max() + 1) == 0


@dataclass(frozen=True)
class _EdgeTable:
    """The undirected edges of a triangle mesh.

    ``inverse`` (3m,): the edge of each face side (side k of face f at 3 f + k, from corner k
    to corner k + 1); ``forward`` (3m,): whether that side runs from the lower vertex index to
    the higher; ``counts`` (E,): sides per edge; ``balance`` (E,): forward minus backward sides.
    """

    inverse: np.ndarray
    forward: np.ndarray
    counts: np.ndarray
    balance: np.ndarray

    @classmethod
    def of(cls, faces: np.ndarray) -> _EdgeTable:
        sides = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        forward = sides[:, 0] < sides[:, 1]
        _, inverse, counts = np.unique(
            _row_keys(np.sort(sides, axis=1)), return_inverse=True, return_counts=True
        )
        inverse = inverse.reshape(-1)
        balance = np.bincount(inverse, weights=np.where(forward, 1, -1), minlength=len(counts))
        return cls(inverse=inverse, forward=forward, counts=counts, balance=balance)

    def stats(self) -> dict[str, int]:
        """The counts :func:`edge_balance` returns."""
        return {
            "edges": len(self.counts),
            "unbalanced": int((self.balance != 0).sum()),
            "boundary": int((self.counts == 1).sum()),
            "nonmanifold": int((self.counts > 2).sum()),
            "inconsistent": int(((self.counts == 2) & (self.balance != 0)).sum()),
        }


def _row_keys(rows: np.ndarray) -> np.ndarray:
    """One sortable key per row of small non-negative ints, equal exactly for equal rows, (k,).

    An int64 ``sum(row[i] * n**i)`` when that cannot overflow, else a byte view of the row.
    """
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    n = int(rows.max()) + 1 if rows.size else 1
    width = rows.shape[1]
    if n**width < 2**63:
        keys = np.zeros(len(rows), dtype=np.int64)
        for k in range(width):
            keys = keys * n + rows[:, k]
        return keys
    return rows.view(np.dtype((np.void, 8 * width))).ravel()


def edge_balance(faces: np.ndarray) -> dict[str, int]:
    """Edge statistics of a triangle mesh.

    Parameters
    ----------
    faces : array_like of int, shape (m, 3)

    Returns
    -------
    dict
        ``edges`` (unique undirected edges), ``unbalanced`` (edges not traversed equally often
        in both directions: 0 for a closed surface), ``boundary`` (edges used by one face),
        ``nonmanifold`` (edges used by more than two faces), ``inconsistent`` (edges used by two
        faces in the same direction).
    """
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        return {"edges": 0, "unbalanced": 0, "boundary": 0, "nonmanifold": 0, "inconsistent": 0}
    return _EdgeTable.of(faces).stats()


def signed_volume(mesh: trimesh.Trimesh) -> float:
    """The volume enclosed by a closed mesh, m^3 (negative when inside out), shape ()."""
    return float(_signed_volumes(np.asarray(mesh.vertices), np.asarray(mesh.faces)).sum())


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
    volume = float(_signed_volumes(vertices, faces).sum()) if closed else None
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
            f"open surface: {_count(report.boundary_edges, 'edge')} on holes; volume is None and "
            "body_frame uses the convex hull's mass properties"
        )
    if not report.manifold:
        found.append(
            f"not manifold: {_count(report.nonmanifold_edges, 'edge is', 'edges are')} shared "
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
