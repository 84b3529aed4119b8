r"""Reading a mesh file for :func:`planner.geometry.mesh.load_mesh`: checks, parsing, scale.

Before parsing, :func:`check_content` refuses, with a :class:`~planner.errors.MeshError` that
names the source, what cannot be a mesh of the declared format: an empty file; data whose own
signature names another format (PLY data in a file named ``.stl``), or that is not the format
at all (random bytes); and a face count above ``max_faces``, read from the file's header where
the format has one (binary STL, PLY, OFF), counted in the text for OBJ and ASCII STL, summed
from the JSON chunk for GLB. Only the first ``SNIFF_BYTES`` of a file need be read for this.

:func:`parsed_arrays` parses the data with trimesh (a scene's meshes concatenated, with their
node transforms applied) into vertex and triangle arrays; :func:`check_raw_arrays` refuses no
faces, too many faces, faces that refer to missing vertices and NaN or infinite coordinates;
:func:`scaled` multiplies by the scale and refuses coordinates beyond ``MAX_COORDINATE`` (m).
"""

from __future__ import annotations

import io
import json
import re
import struct

import numpy as np
import trimesh

from planner.errors import MeshError
from planner.geometry.mesh_repair import count
from planner.limits import MAX_LENGTH

__all__ = [
    "MAX_COORDINATE",
    "SNIFF_BYTES",
    "check_content",
    "check_raw_arrays",
    "parsed_arrays",
    "scaled",
]

MAX_COORDINATE = MAX_LENGTH
"""Largest accepted coordinate magnitude after scaling, m (a larger one means wrong units;
:mod:`planner.limits`)."""

_FORMAT_NAMES = {"stl": "STL", "obj": "OBJ", "ply": "PLY", "off": "OFF", "glb": "GLB"}
SNIFF_BYTES = 65536


# --------------------------------------------------------------------------------------------
# checking the content before parsing
# --------------------------------------------------------------------------------------------


def check_content(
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
    head = data[:SNIFF_BYTES].lstrip()
    if not head.startswith(b"ply"):
        raise MeshError(f"{label}: not a valid PLY file: PLY data starts with the word 'ply'")
    end = head.find(b"end_header")
    if end < 0:
        raise MeshError(f"{label}: not a valid PLY file: no 'end_header' line in its header")
    match = re.search(rb"element\s+face\s+(\d+)", head[:end])
    return int(match.group(1)) if match else None


def _off_face_count(data: bytes, label: str) -> int | None:
    text = data[:SNIFF_BYTES].decode("latin-1")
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
    if b"\x00" in data[:SNIFF_BYTES]:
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


def parsed_arrays(data: bytes, file_type: str, label: str) -> tuple[np.ndarray, np.ndarray]:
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
                    f"defines {count(total, 'vertex', 'vertices')} (OBJ indices count from 1; "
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


def check_raw_arrays(
    vertices: np.ndarray, faces: np.ndarray, label: str, file_type: str, max_faces: int
) -> None:
    name = _FORMAT_NAMES[file_type]
    if len(faces) == 0:
        held = count(len(vertices), "vertex", "vertices")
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


def scaled(vertices: np.ndarray, scale: float, label: str) -> np.ndarray:
    with np.errstate(over="ignore"):
        scaled = vertices * scale
    largest = float(np.abs(scaled).max()) if scaled.size else 0.0
    if not largest <= MAX_COORDINATE:
        raise MeshError(
            f"{label}: coordinates reach {largest:.3g} m after scaling by {scale!r}; at most "
            f"{MAX_COORDINATE:g} m is accepted: are the units right?"
        )
    return scaled
