"""Mesh loading, validation and repair (planner.geometry.mesh) and the sample meshes."""

from __future__ import annotations

import json
import math
import re
import struct
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner.geometry.body import body_frame
from planner.geometry.mesh import DEFAULT_MAX_FACES, FILE_TYPES, MeshError, load_mesh
from planner.geometry.mesh_repair import edge_balance
from planner.geometry.samples import SAMPLES, sample_mesh, stl_bytes
from planner.geometry.summary import mesh_summary

MESHES = Path(__file__).resolve().parents[1] / "meshes"
BOX = trimesh.creation.box(extents=(0.1, 0.2, 0.3))  # volume 0.006 m^3, 8 vertices, 12 faces
BOX_V = np.asarray(BOX.vertices)
BOX_F = np.asarray(BOX.faces)


def obj_bytes(vertices, faces) -> bytes:
    """A minimal OBJ file (1-based indices, full precision)."""
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(vertices, dtype=float).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces).tolist()]
    return ("\n".join(lines) + "\n").encode()


def off_bytes(vertices, faces) -> bytes:
    """A minimal OFF file."""
    vertices = np.asarray(vertices, dtype=float).tolist()
    faces = np.asarray(faces).tolist()
    lines = ["OFF", f"{len(vertices)} {len(faces)} 0"]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in vertices]
    lines += [f"3 {a} {b} {c}" for a, b, c in faces]
    return ("\n".join(lines) + "\n").encode()


def binary_stl_header(count: int) -> bytes:
    return b"\0" * 80 + struct.pack("<I", count)


def outward_everywhere(mesh: trimesh.Trimesh) -> bool:
    """For a convex mesh: every face normal points away from the centroid."""
    centre = mesh.vertices.mean(axis=0)
    return bool(
        (np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles_center - centre) > 0).all()
    )


# --------------------------------------------------------------------------------------------
# refusals
# --------------------------------------------------------------------------------------------

RANDOM = np.random.default_rng(20261213).bytes(2000)
TRIANGLE = obj_bytes([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
SQUARE = obj_bytes([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
COLLINEAR = obj_bytes([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]])
NAN_OBJ = b"v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n"
INF_OFF = b"OFF\n4 4 0\ninf 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 2 3\n3 0 3 1\n3 1 3 2\n"
BOX_STL = stl_bytes(BOX)

BAD_BYTES = [
    pytest.param(b"", "stl", "empty file (0 bytes)", id="empty-stl"),
    pytest.param(b"", "obj", "empty file (0 bytes)", id="empty-obj"),
    pytest.param(b"", "glb", "empty file (0 bytes)", id="empty-glb"),
    pytest.param(RANDOM, "stl", "not a valid binary STL", id="random-stl"),
    pytest.param(RANDOM, "obj", "not a valid OBJ file", id="random-obj"),
    pytest.param(RANDOM, "ply", "not a valid PLY file", id="random-ply"),
    pytest.param(RANDOM, "off", "not a valid OFF file", id="random-off"),
    pytest.param(RANDOM, "glb", "not a valid GLB file", id="random-glb"),
    pytest.param(NAN_OBJ, "obj", "1 of 4 vertices have NaN or infinite coordinates", id="nan"),
    pytest.param(INF_OFF, "off", "1 of 4 vertices have NaN or infinite coordinates", id="inf"),
    pytest.param(TRIANGLE, "obj", "not a solid: 1 face, zero volume", id="one-triangle"),
    pytest.param(SQUARE, "obj", "not a solid: 2 faces, zero volume", id="flat-square"),
    pytest.param(COLLINEAR, "obj", "no usable surface: every face is degenerate", id="degenerate"),
    pytest.param(
        binary_stl_header(10_000_000),
        "stl",
        "claims 10,000,000 faces, more than max_faces=2,000,000",
        id="stl-header-10M",
    ),
    pytest.param(BOX_STL[:500], "stl", "not a valid STL file", id="truncated-stl"),
    pytest.param(BOX.export(file_type="ply"), "stl", "the data is PLY, not STL", id="ply-as-stl"),
    pytest.param(BOX.export(file_type="glb"), "obj", "the data is GLB, not OBJ", id="glb-as-obj"),
    pytest.param(BOX_STL, "off", "the data is STL, not OFF", id="stl-as-off"),
    pytest.param(
        trimesh.PointCloud(BOX_V).export(file_type="ply"),
        "ply",
        "no faces: the PLY data holds 8 vertices and no triangles",
        id="point-cloud",
    ),
    pytest.param(b"OFF\n3\n", "off", "must give the vertex and face counts", id="off-header"),
    pytest.param(
        b"v 0 0 0\nv 1 0 0\nf 1 2 3\n",
        "obj",
        "line 3: a face refers to vertex 3, but the file defines 2 vertices",
        id="obj-missing-vertex",
    ),
    pytest.param(
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n",
        "obj",
        "line 4: a face refers to vertex -4, but the file defines 3 vertices",
        id="obj-negative-index-too-far",
    ),
    pytest.param(
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n",
        "obj",
        "line 4: face entry 'x' is not a vertex index",
        id="obj-face-not-an-index",
    ),
]


@pytest.mark.parametrize(("data", "file_type", "message"), BAD_BYTES)
def test_bad_bytes_are_refused_with_a_clear_message(data, file_type, message):
    with pytest.raises(MeshError, match=re.escape(message)) as info:
        load_mesh(data, file_type=file_type)
    assert isinstance(info.value, ValueError)
    assert info.value.__cause__ is None  # no raw trimesh/numpy exception chained on


def test_the_single_triangle_message_explains_the_rule():
    with pytest.raises(MeshError) as info:
        load_mesh(TRIANGLE, file_type="obj")
    text = str(info.value)
    assert "all 3 vertices lie in one plane" in text
    assert "three-dimensional object" in text


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"file_type": "dae"}, "unsupported file type 'dae' (as given); allowed: stl, obj, ply"),
        ({"file_type": 3}, "file_type must be a string"),
        ({"file_type": "stl", "scale": 0}, "scale must be a finite number > 0"),
        ({"file_type": "stl", "scale": -0.001}, "scale must be a finite number > 0"),
        ({"file_type": "stl", "scale": math.nan}, "scale must be a finite number > 0"),
        ({"file_type": "stl", "scale": math.inf}, "scale must be a finite number > 0"),
        ({"file_type": "stl", "scale": "1"}, "scale must be a finite number > 0"),
        ({"file_type": "stl", "scale": 1e300}, "coordinates reach 1.5e+299 m"),
        ({"file_type": "stl", "scale": 1e5}, "at most 1000 m is accepted: are the units right?"),
        ({"file_type": "stl", "max_faces": 0}, "max_faces must be a positive integer"),
        ({"file_type": "stl", "max_faces": 1.5}, "max_faces must be a positive integer"),
        ({}, "bytes given without file_type: pass file_type=one of stl, obj, ply, off, glb"),
    ],
)
def test_bad_arguments_are_refused(kwargs, message):
    with pytest.raises(MeshError, match=re.escape(message)):
        load_mesh(BOX_STL, **kwargs)


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("sample:nope", "unknown sample 'nope'"),
        ("sample:bxo", "(did you mean box?)"),
        ("ycb:", "malformed YCB reference 'ycb:'"),
        ("ycb:../../etc/passwd", "malformed YCB reference"),
        ("ycb:025 mug", "malformed YCB reference"),
        (12, "source must be a path, bytes, 'sample:<name>' or 'ycb:<id>', got int"),
    ],
)
def test_bad_references_are_refused(source, message):
    with pytest.raises(MeshError, match=re.escape(message)):
        load_mesh(source)


def test_unknown_sample_lists_the_available_ones():
    with pytest.raises(MeshError) as info:
        load_mesh("sample:nope")
    assert f"available: {', '.join(sorted(SAMPLES))}" in str(info.value)


def test_bad_paths_are_refused(tmp_path):
    (tmp_path / "empty.stl").write_bytes(b"")
    (tmp_path / "box.stl").write_bytes(BOX.export(file_type="ply"))
    (tmp_path / "box.dae").write_bytes(BOX_STL)
    (tmp_path / "box").write_bytes(BOX_STL)
    cases = {
        "empty.stl": "empty file (0 bytes)",
        "box.stl": "the data is PLY, not STL (file type 'stl' from the suffix '.stl')",
        "box.dae": "unsupported file type '.dae'",
        "box": "cannot tell the file type: no suffix",
        "missing.stl": "no such file",
        ".": "not a regular file",
    }
    for name, message in cases.items():
        with pytest.raises(MeshError, match=re.escape(message)) as info:
            load_mesh(tmp_path / name)
        assert str(tmp_path / name) in str(info.value)
    with pytest.raises(MeshError, match="allowed: stl, obj, ply, off, glb"):
        load_mesh(tmp_path / "box.dae")
    # the suffix can be overridden
    assert load_mesh(tmp_path / "box.stl", file_type="ply").report.faces == 12


def test_a_binary_stl_claiming_ten_million_faces_is_refused_from_its_header(tmp_path):
    path = tmp_path / "huge.stl"
    with path.open("wb") as handle:  # a sparse file of the exact size 10 M faces need
        handle.write(binary_stl_header(10_000_000))
        handle.truncate(84 + 50 * 10_000_000)
    start = time.perf_counter()
    with pytest.raises(MeshError, match=re.escape("10,000,000 faces, more than max_faces=")):
        load_mesh(path)
    assert time.perf_counter() - start < 1.0  # the 500 MB were never read


@pytest.mark.parametrize("file_type", FILE_TYPES)
def test_a_real_mesh_over_max_faces_is_refused(file_type):
    sphere = sample_mesh("sphere")  # 1280 faces
    data = stl_bytes(sphere) if file_type == "stl" else sphere.export(file_type=file_type)
    data = data.encode() if isinstance(data, str) else data
    with pytest.raises(MeshError, match=re.escape("1,280 faces, more than max_faces=1,000")):
        load_mesh(data, file_type=file_type, max_faces=1000)
    assert load_mesh(data, file_type=file_type, max_faces=1280).report.faces == 1280


def test_default_face_limit():
    assert DEFAULT_MAX_FACES == 2_000_000


# --------------------------------------------------------------------------------------------
# repairs
# --------------------------------------------------------------------------------------------


def _sliver_box() -> tuple[np.ndarray, np.ndarray]:
    """The box with one edge split on one side only, its T-junction filled by a zero-area
    sliver: closed, but with a degenerate face whose removal alone would open a crack."""
    owner = {}
    for k, (a, b, c) in enumerate(BOX_F.tolist()):
        for edge in ((a, b), (b, c), (c, a)):
            owner[edge] = k
    a, c = BOX_F[0, 0], BOX_F[0, 1]
    back = owner[(c, a)]
    f = BOX_F[back].tolist()
    y = f[(f.index(c) + 2) % 3]
    m = len(BOX_V)
    vertices = np.vstack([BOX_V, (BOX_V[a] + BOX_V[c]) / 2])
    faces = [tuple(f) for k, f in enumerate(BOX_F.tolist()) if k != back]
    faces += [(c, m, y), (m, a, y), (c, a, m)]
    return vertices, np.array(faces)


FLIPPED = BOX_F.copy()
FLIPPED[[0, 3, 7]] = FLIPPED[[0, 3, 7], ::-1]
SOUP_V = BOX_V[BOX_F].reshape(-1, 3)
SOUP_F = np.arange(36).reshape(-1, 3)

REPAIRS = [
    pytest.param(obj_bytes(BOX_V, BOX_F), "obj", (), id="clean-obj"),
    pytest.param(BOX_STL, "stl", (), id="clean-stl-welded-silently"),
    pytest.param(obj_bytes(SOUP_V, SOUP_F), "obj", ("merged 28 duplicate vertices",), id="soup"),
    pytest.param(
        obj_bytes(BOX_V, np.vstack([BOX_F, [[0, 0, 1], [2, 5, 5]]])),
        "obj",
        ("removed 2 degenerate faces",),
        id="degenerate",
    ),
    pytest.param(
        obj_bytes(BOX_V, np.vstack([BOX_F, BOX_F[:3]])),
        "obj",
        ("removed 3 duplicate faces",),
        id="duplicates",
    ),
    pytest.param(
        obj_bytes(BOX_V, np.vstack([BOX_F, [[0, 1, 6], [0, 6, 1]]])),
        "obj",
        ("removed 2 duplicate faces",),
        id="membrane",
    ),
    pytest.param(
        off_bytes(np.vstack([BOX_V, [[5.0, 5.0, 5.0]]]), BOX_F),
        "off",
        ("removed 1 unreferenced vertex",),
        id="unreferenced",
    ),
    pytest.param(obj_bytes(BOX_V, FLIPPED), "obj", ("fixed winding of 3 faces",), id="winding"),
    pytest.param(
        obj_bytes(BOX_V, BOX_F[:, ::-1]),
        "obj",
        ("flipped all normals outward (the mesh was inside out)",),
        id="inside-out",
    ),
    pytest.param(
        obj_bytes(*_sliver_box()),
        "obj",
        ("removed 1 degenerate face (split 1 neighbouring face to close the T-junctions)",),
        id="t-junction",
    ),
    pytest.param(
        obj_bytes(SOUP_V, SOUP_F[:, ::-1]),
        "obj",
        ("merged 28 duplicate vertices", "flipped all normals outward (the mesh was inside out)"),
        id="soup-inside-out",
    ),
]


@pytest.mark.parametrize(("data", "file_type", "repairs"), REPAIRS)
def test_repairs_are_done_and_reported_exactly(data, file_type, repairs):
    obj = load_mesh(data, file_type=file_type)
    report = obj.report
    assert report.repairs == repairs
    assert report.warnings == ()
    assert report.watertight and report.closed and report.manifold and report.is_volume
    assert report.winding_consistent
    tol = 1e-6 if file_type == "stl" else 1e-12  # STL stores float32
    assert report.volume == pytest.approx(0.006, rel=tol)
    assert report.area == pytest.approx(2 * (0.1 * 0.2 + 0.2 * 0.3 + 0.1 * 0.3), rel=tol)
    assert report.euler_number == 2 and report.bodies == 1
    assert outward_everywhere(obj.mesh)
    assert edge_balance(obj.mesh.faces)["unbalanced"] == 0


def test_the_repaired_box_is_the_box():
    obj = load_mesh(obj_bytes(SOUP_V, SOUP_F[:, ::-1]), file_type="obj")
    assert obj.report.vertices == 8 and obj.report.faces == 12
    assert np.allclose(np.sort(obj.mesh.vertices, axis=0), np.sort(BOX_V, axis=0))
    assert np.allclose(obj.report.bounds, BOX.bounds)


def test_an_inside_out_piece_is_flipped_and_a_cavity_is_kept():
    big = trimesh.creation.box(extents=(1, 1, 1))
    far = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    far.apply_translation([3, 0, 0])
    cavity = trimesh.creation.box(extents=(0.5, 0.5, 0.5))
    vertices = np.vstack([big.vertices, far.vertices, cavity.vertices])
    faces = np.vstack([big.faces, far.faces[:, ::-1] + 8, cavity.faces[:, ::-1] + 16])
    report = load_mesh(obj_bytes(vertices, faces), file_type="obj").report
    assert report.repairs == ("flipped 12 faces of 1 inside-out piece outward",)
    # the far box turned outward; the cavity still subtracts from the big box
    assert report.volume == pytest.approx(1 + 0.008 - 0.125)
    assert report.bodies == 3
    assert "3 separate pieces" in " ".join(report.warnings)


def test_a_closed_non_manifold_mesh_loads_with_a_warning():
    first = trimesh.creation.box(extents=(1, 1, 1))
    second = trimesh.creation.box(extents=(1, 1, 1))
    second.apply_translation([1, 1, 0])  # touches the first along one edge
    both = trimesh.util.concatenate([first, second])
    obj = load_mesh(obj_bytes(both.vertices, both.faces), file_type="obj")
    report = obj.report
    assert report.repairs == ("merged 2 duplicate vertices",)
    assert report.closed and not report.watertight and not report.manifold
    assert report.nonmanifold_edges == 1
    assert any(
        "not manifold: 1 edge is shared by more than two faces" in w for w in report.warnings
    )
    assert report.volume == pytest.approx(2.0)
    body = body_frame(obj)
    assert body.inertia_source == "mesh"
    assert body.volume == pytest.approx(2.0)
    assert np.allclose(body.center_of_mass, [0.5, 0.5, 0.0])


def test_an_open_surface_loads_with_a_warning_and_no_volume():
    report = load_mesh(obj_bytes(BOX_V, BOX_F[2:]), file_type="obj").report
    assert report.repairs == ()
    assert not report.closed and not report.watertight and report.volume is None
    assert report.boundary_edges == 4
    assert report.warnings[0].startswith("open surface: 4 edges on holes")


def test_sizes_far_from_a_graspable_object_are_flagged():
    big = load_mesh(obj_bytes(BOX_V * 1000, BOX_F), file_type="obj").report
    assert any("is the file in millimetres? pass scale=0.001" in w for w in big.warnings)
    small = load_mesh(obj_bytes(BOX_V * 1e-3, BOX_F), file_type="obj").report
    assert any("smaller than 1 mm" in w for w in small.warnings)


def test_scale_multiplies_coordinates():
    obj = load_mesh(obj_bytes(BOX_V * 1000, BOX_F), file_type="obj", scale=0.001)
    assert obj.report.scale == 0.001
    assert obj.report.volume == pytest.approx(0.006, rel=1e-9)
    assert np.allclose(obj.report.extents, [0.1, 0.2, 0.3])


# --------------------------------------------------------------------------------------------
# formats
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("file_type", FILE_TYPES)
def test_every_format_round_trips_from_path_and_from_bytes(tmp_path, file_type):
    source = sample_mesh("torus")
    data = source.export(file_type=file_type)
    data = data.encode() if isinstance(data, str) else data
    path = tmp_path / f"torus.{file_type}"
    path.write_bytes(data)
    from_path = load_mesh(path)
    from_bytes = load_mesh(data, file_type=file_type)
    assert from_path.report.file_type == file_type and from_path.report.source == str(path)
    assert from_bytes.report.source == "<bytes>"
    assert np.array_equal(from_path.mesh.vertices, from_bytes.mesh.vertices)
    assert np.array_equal(from_path.mesh.faces, from_bytes.mesh.faces)
    loaded = from_path.mesh
    assert len(loaded.faces) == len(source.faces) and len(loaded.vertices) == len(source.vertices)
    tol = 1e-6  # STL and GLB store float32
    assert np.allclose(np.sort(loaded.vertices, axis=0), np.sort(source.vertices, axis=0), atol=tol)
    assert from_path.report.volume == pytest.approx(source.volume, rel=1e-5)
    assert from_path.report.area == pytest.approx(source.area, rel=1e-5)
    assert from_path.report.watertight and from_path.report.euler_number == 0


@pytest.mark.parametrize("file_type", ["glb", "obj"])
def test_scenes_are_concatenated_with_their_transforms(file_type):
    first = trimesh.creation.box(extents=(1, 1, 1))
    second = trimesh.creation.box(extents=(1, 2, 3))
    scene = trimesh.Scene()
    scene.add_geometry(first, node_name="a", geom_name="a")
    scene.add_geometry(second, node_name="b", geom_name="b", transform=_translation([5, 0, 0]))
    data = scene.export(file_type=file_type)
    data = data.encode() if isinstance(data, str) else data
    report = load_mesh(data, file_type=file_type).report
    assert report.faces == 24 and report.bodies == 2
    assert report.volume == pytest.approx(1 + 6)
    assert np.allclose(report.bounds, [[-0.5, -1.0, -1.5], [5.5, 1.0, 1.5]])


def _translation(p):
    X = np.eye(4)
    X[:3, 3] = p
    return X


def test_ascii_stl_and_ascii_ply_load():
    ascii_stl = trimesh.exchange.stl.export_stl_ascii(BOX).encode()
    assert ascii_stl.startswith(b"solid")
    ply = trimesh.exchange.ply.export_ply(BOX, encoding="ascii")
    for data, file_type in ((ascii_stl, "stl"), (ply, "ply")):
        report = load_mesh(data, file_type=file_type).report
        assert report.volume == pytest.approx(0.006, rel=1e-6) and report.repairs == ()


def test_report_to_dict_is_json_and_matches_the_fields():
    report = load_mesh("sample:box").report
    data = json.loads(json.dumps(report.to_dict()))
    assert data["source"] == "sample:box" and data["file_type"] == "stl"
    assert data["faces"] == 12 and data["repairs"] == [] and data["watertight"] is True
    assert data["bounds"] == [list(report.bounds[0]), list(report.bounds[1])]
    assert data["extents"] == pytest.approx([0.08, 0.06, 0.04])
    assert data["volume"] == pytest.approx(0.08 * 0.06 * 0.04, rel=1e-6)


def test_mesh_summary_is_json_with_report_and_body_frame():
    obj = load_mesh("sample:pencil")
    body = body_frame(obj)
    summary = json.loads(json.dumps(mesh_summary(obj, body)))
    assert summary["source"] == "sample:pencil"
    assert summary["report"]["faces"] == obj.report.faces
    assert summary["body_frame"]["mass"] == pytest.approx(body.mass)
    assert np.allclose(summary["body_frame"]["X_MO"], body.X_MO)
    assert summary["body_frame"]["inertia_source"] == "mesh"


# --------------------------------------------------------------------------------------------
# the sample meshes
# --------------------------------------------------------------------------------------------

EXTENTS = {
    "box": (0.08, 0.06, 0.04),
    "cylinder": (0.06, 0.06, 0.1),
    "sphere": (0.08, 0.08, 0.08),
    "ellipsoid": (0.1, 0.07, 0.05),
    "torus": (0.1, 0.1, 0.02),
    "pencil": (0.15, 0.007 / math.cos(math.pi / 6), 0.007),  # across corners in y, flats in z
    "peg": (0.02, 0.1, 0.02),
    "mug": (0.0745 + 0.04, 0.08, 0.095),  # the handle sticks out 34.5 mm on +x
}


def test_every_sample_is_documented_here():
    assert set(EXTENTS) == set(SAMPLES)
    assert all(s.description for s in SAMPLES.values())


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_every_sample_loads_clean_watertight_at_its_centre_of_mass(name):
    obj = load_mesh(f"sample:{name}")
    report = obj.report
    assert report.source == f"sample:{name}"
    assert report.repairs == () and report.warnings == ()
    assert report.watertight and report.closed and report.manifold and report.is_volume
    assert report.bodies == 1
    assert report.euler_number == (0 if name in ("torus", "mug") else 2)  # genus 1: a handle
    assert report.faces <= 5000
    assert np.allclose(report.extents, EXTENTS[name], atol=2e-4)
    body = body_frame(obj)
    assert np.isfinite(body.X_MO).all() and np.isfinite(body.principal_moments).all()
    assert (body.principal_moments > 0).all()
    assert np.allclose(body.center_of_mass, 0, atol=1e-7)  # authored with the origin at the COM
    assert body.inertia_source == "mesh"


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_shipped_sample_files_are_the_generated_ones(name):
    assert (MESHES / f"{name}.stl").read_bytes() == stl_bytes(sample_mesh(name))


def test_pencil_axes_match_the_scribing_task():
    mesh = load_mesh("sample:pencil").mesh
    v = mesh.vertices
    lead = v[np.argmin(v[:, 0])]
    assert np.allclose(lead[1:], 0, atol=1e-9)  # the point is on the axis, at -x
    assert lead[0] == pytest.approx(-0.081, abs=1e-3)
    back = v[v[:, 0] > v[:, 0].max() - 1e-9]
    assert np.ptp(back[:, 2]) == pytest.approx(0.007, abs=1e-7)  # flats face +-z
    assert np.ptp(back[:, 1]) == pytest.approx(0.007 / math.cos(math.pi / 6), abs=1e-7)
    body = body_frame(load_mesh("sample:pencil"))
    assert np.allclose(body.R_MO, np.eye(3), atol=1e-9)  # x smallest moment, y z repeated
    assert body.mass == pytest.approx(0.00585, rel=1e-2)  # about 6 g, as the task says


def test_peg_axes_match_the_peg_in_hole_task():
    v = load_mesh("sample:peg").mesh.vertices
    tip = v[v[:, 1] < v[:, 1].min() + 1e-9]
    back = v[v[:, 1] > v[:, 1].max() - 1e-9]
    radius = lambda p: np.hypot(p[:, 0], p[:, 2]).max()  # noqa: E731
    assert radius(tip) == pytest.approx(0.009, abs=1e-6)  # the chamfer is at -y
    assert radius(back) == pytest.approx(0.010, abs=1e-6)
    body = body_frame(load_mesh("sample:peg"))
    assert np.allclose(np.abs(body.R_MO[:, 0]), [0, 1, 0], atol=1e-9)  # the axis is y


def test_mug_is_upright_with_its_handle_on_plus_x():
    obj = load_mesh("sample:mug")
    v = obj.mesh.vertices
    assert v[:, 0].max() > 0.07 and v[:, 0].min() > -0.045  # the handle is on +x
    assert np.allclose([v[:, 1].min(), v[:, 1].max()], [-0.04, 0.04], atol=1e-6)  # symmetric in y
    body = body_frame(obj)
    off_plane = np.abs(body.inertia[[0, 1], [1, 2]]).max()  # symmetric in the xz plane
    assert off_plane < 1e-6 * body.principal_moments.max()
    # hollow: much less than the solid cylinder; z out of the opening: the base is thick, so the
    # centre of mass is below the middle of the height
    solid = math.pi * 0.04**2 * 0.095
    assert obj.report.volume < 0.4 * solid
    assert -v[:, 2].min() < v[:, 2].max()
    rays = trimesh.ray.ray_triangle.RayMeshIntersector(obj.mesh)
    down = rays.intersects_location([[0, 0, 1.0]], [[0, 0, -1.0]])[0]
    # straight down the axis: the inner floor first (at 6 mm), then the base
    heights = np.sort(down[:, 2] - v[:, 2].min())[::-1]
    assert heights == pytest.approx([0.006, 0.0], abs=1e-6)


def test_sample_files_resolve_through_the_meshes_package():
    from importlib import resources

    shipped = resources.files("meshes").joinpath("box.stl")
    assert shipped.is_file()
    assert load_mesh("sample:box").report.faces == 12
