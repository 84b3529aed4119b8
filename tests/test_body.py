"""The body frame C_b (Figure 3) and mass properties (planner.geometry.body)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import trimesh

from planner.geometry.body import (
    DEFAULT_DENSITY,
    BodyFrame,
    body_frame,
    mesh_in_body_frame,
    principal_frame,
)
from planner.geometry.mesh import MeshError, load_mesh
from planner.geometry.samples import stl_bytes
from tests.conftest import random_rotation

A, B, C = 0.3, 0.2, 0.1  # box sides along x, y, z (m)
RHO = 700.0


def box_mesh(a=A, b=B, c=C) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(a, b, c))


def moved(mesh: trimesh.Trimesh, R: np.ndarray, p: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(mesh.vertices @ R.T + p, mesh.faces, process=False)


def box_moments(mass, a=A, b=B, c=C):
    return mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def assert_signed_permutation_of(R_est, R_true):
    """R_est = R_true diag(s), s = +-1, both right-handed."""
    s = np.einsum("ij,ij->j", R_est, R_true)
    assert np.allclose(np.abs(s), 1, atol=1e-9)
    assert np.allclose(R_est, R_true * np.sign(s), atol=1e-9)
    assert np.linalg.det(R_est) == pytest.approx(1.0)


def assert_sign_convention(R):
    """The documented convention: columns 0, 1 have their largest component positive."""
    for k in (0, 1):
        column = R[:, k]
        assert column[np.argmax(np.abs(column))] > 0


# --------------------------------------------------------------------------------------------
# closed forms
# --------------------------------------------------------------------------------------------


def test_box_mass_moments_and_frame_in_closed_form():
    body = body_frame(box_mesh(), density=RHO)
    mass = RHO * A * B * C
    assert body.mass == pytest.approx(mass, rel=1e-12)
    assert body.volume == pytest.approx(A * B * C, rel=1e-12)
    assert body.density == RHO
    assert np.allclose(body.principal_moments, np.sort(box_moments(mass)), rtol=1e-12)
    assert np.all(np.diff(body.principal_moments) > 0)  # ascending
    assert np.allclose(body.X_MO, np.eye(4), atol=1e-12)  # already principal, signs positive
    assert body.inertia_source == "mesh"


def test_box_sides_in_another_order_give_the_matching_permutation():
    body = body_frame(box_mesh(C, A, B), density=RHO)  # longest side along y
    # ascending moments: about y (the long side) first, then z, then x
    assert np.allclose(body.R_MO, [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_rotated_translated_box_recovers_the_pose(seed):
    rng = np.random.default_rng(seed)
    R, p = random_rotation(rng), rng.uniform(-1, 1, 3)
    body = body_frame(moved(box_mesh(), R, p), density=RHO)
    assert np.allclose(body.center_of_mass, p, atol=1e-12)
    assert_signed_permutation_of(body.R_MO, R)  # the box's x, y, z are the ascending axes
    assert_sign_convention(body.R_MO)
    assert np.allclose(body.principal_moments, np.sort(box_moments(RHO * A * B * C)), rtol=1e-9)
    # the box seen from its body frame is the axis-aligned box again
    seen = body.body_from_mesh_points(moved(box_mesh(), R, p).vertices)
    assert np.allclose(np.sort(np.abs(seen), axis=0), np.sort(np.abs(box_mesh().vertices), axis=0))


def test_inertia_is_diagonal_in_the_body_frame():
    rng = np.random.default_rng(7)
    mesh = moved(trimesh.creation.box(extents=(0.05, 0.11, 0.07)), random_rotation(rng), [1, 2, 3])
    body = body_frame(mesh)
    in_body = body.R_MO.T @ body.inertia @ body.R_MO
    assert np.allclose(in_body, body.principal_inertia, atol=1e-15)
    assert body.inertia == pytest.approx(body.inertia.T)


def test_sphere_mass_and_moments():
    r = 0.05
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=r)
    body = body_frame(sphere, density=RHO)
    assert body.mass == pytest.approx(RHO * sphere.volume, rel=1e-12)
    assert body.mass == pytest.approx(RHO * 4 / 3 * math.pi * r**3, rel=5e-3)  # tessellation
    assert np.allclose(body.principal_moments, 2 / 5 * body.mass * r**2, rtol=1e-2)
    # an icosphere's moments are equal: the axes are the mesh's own (documented)
    assert np.ptp(body.principal_moments) < 1e-9 * body.principal_moments.max()
    assert np.allclose(body.R_MO, np.eye(3))
    rng = np.random.default_rng(3)
    rotated = body_frame(moved(sphere, random_rotation(rng), [0.1, 0.2, 0.3]), density=RHO)
    assert np.allclose(rotated.R_MO, np.eye(3))
    assert np.allclose(rotated.center_of_mass, [0.1, 0.2, 0.3], atol=1e-12)


def test_cylinder_moments_and_repeated_axes():
    r, h = 0.03, 0.1
    cylinder = trimesh.creation.cylinder(radius=r, height=h, sections=256)
    body = body_frame(cylinder)
    m = body.mass
    assert body.density == DEFAULT_DENSITY
    assert m == pytest.approx(DEFAULT_DENSITY * math.pi * r * r * h, rel=1e-3)
    axial, transverse = m * r * r / 2, m * (3 * r * r + h * h) / 12
    assert np.allclose(body.principal_moments, [axial, transverse, transverse], rtol=1e-3)
    # distinct axial axis z first; in the repeated plane x is taken first, then z x x = y
    assert np.allclose(body.R_MO, [[0, 1, 0], [0, 0, 1], [1, 0, 0]], atol=1e-9)


def test_flat_disc_has_its_repeated_axes_first():
    disc = trimesh.creation.cylinder(radius=0.05, height=0.01, sections=128)
    body = body_frame(disc)
    assert body.principal_moments[2] > body.principal_moments[1]
    assert np.allclose(body.R_MO, np.eye(3), atol=1e-9)


@pytest.mark.parametrize(
    ("inertia", "expected"),
    [
        (np.diag([1.0, 1.0, 1.0]), np.eye(3)),
        # columns z, y (largest component positive), then z x y = -x for det +1
        (np.diag([3.0, 2.0, 1.0]), [[0, 0, -1], [0, 1, 0], [1, 0, 0]]),
        (np.diag([2.0, 2.0, 1.0]), [[0, 1, 0], [0, 0, 1], [1, 0, 0]]),
        (np.diag([1.0, 2.0, 2.0]), np.eye(3)),
    ],
)
def test_principal_frame_conventions(inertia, expected):
    moments, R = principal_frame(inertia)
    assert np.all(np.diff(moments) >= 0)
    assert R == pytest.approx(np.array(expected, dtype=float), abs=1e-12)
    assert np.allclose(R @ np.diag(moments) @ R.T, inertia)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_repeated_axes_in_a_tilted_plane_are_deterministic():
    rng = np.random.default_rng(11)
    R = random_rotation(rng)
    inertia = R @ np.diag([1.0, 2.0, 2.0]) @ R.T
    moments, R_est = principal_frame(inertia)
    again = principal_frame(inertia + 1e-15 * np.eye(3))[1]
    assert np.allclose(R_est, again, atol=1e-9)
    assert np.allclose(R_est @ np.diag(moments) @ R_est.T, inertia)
    # the second axis is the normalised projection of the mesh x axis onto the repeated plane
    u = R_est[:, 0]
    x_in_plane = np.array([1.0, 0, 0]) - u[0] * u
    assert np.allclose(R_est[:, 1], x_in_plane / np.linalg.norm(x_in_plane))


# --------------------------------------------------------------------------------------------
# mass or density, errors, the convex hull
# --------------------------------------------------------------------------------------------


def test_mass_instead_of_density():
    by_mass = body_frame(box_mesh(), mass=2.0)
    assert by_mass.mass == 2.0
    assert by_mass.density == pytest.approx(2.0 / (A * B * C))
    by_density = body_frame(box_mesh(), density=by_mass.density)
    assert np.allclose(by_mass.principal_moments, by_density.principal_moments, rtol=1e-12)
    assert np.allclose(by_mass.principal_moments, np.sort(box_moments(2.0)), rtol=1e-12)


def test_default_density_is_documented_water():
    assert DEFAULT_DENSITY == 1000.0
    assert body_frame(box_mesh()).mass == pytest.approx(1000.0 * A * B * C)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"density": 1000.0, "mass": 1.0}, "give density or mass, not both"),
        ({"density": 0.0}, "density must be a finite number > 0 (kg/m^3), got 0.0"),
        ({"density": -5.0}, "density must be a finite number > 0"),
        ({"density": math.nan}, "density must be a finite number > 0"),
        ({"mass": math.inf}, "mass must be a finite number > 0 (kg), got inf"),
        ({"mass": True}, "mass must be a finite number > 0"),
    ],
)
def test_bad_mass_arguments_are_refused(kwargs, message):
    with pytest.raises(MeshError, match=re.escape(message)):
        body_frame(box_mesh(), **kwargs)


def test_flat_meshes_and_wrong_types_are_refused():
    square = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    with pytest.raises(MeshError, match="all its vertices lie in one plane"):
        body_frame(square)
    with pytest.raises(MeshError, match=re.escape("needs an ObjectMesh or a trimesh.Trimesh")):
        body_frame("sample:box")


def test_open_box_uses_the_convex_hull_and_says_so():
    open_box = trimesh.Trimesh(box_mesh().vertices, box_mesh().faces[2:], process=False)
    obj = load_mesh(stl_bytes(open_box), file_type="stl")
    assert not obj.report.closed
    for source in (obj, open_box):
        body = body_frame(source, density=RHO)
        assert body.inertia_source == "convex_hull"
        assert body.note == "not closed (4 edges on holes): mass properties of its convex hull"
        assert body.mass == pytest.approx(RHO * A * B * C, rel=1e-6)  # the hull is the full box
        assert np.allclose(body.principal_moments, np.sort(box_moments(body.mass)), rtol=1e-6)
        assert np.allclose(body.center_of_mass, 0, atol=1e-7)


def test_the_hull_overestimates_a_concave_open_object():
    mug = load_mesh("sample:mug").mesh
    keep = mug.triangles_center[:, 2] < mug.bounds[1, 2] - 0.003  # cut the rim off: open
    cut = trimesh.Trimesh(mug.vertices, mug.faces[keep], process=False)
    body = body_frame(cut)
    assert body.inertia_source == "convex_hull"
    assert body.volume > 3 * body_frame(mug).volume


# --------------------------------------------------------------------------------------------
# moving points and vectors between the frames
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["mug", "pencil", "box"])
def test_mesh_body_mesh_is_the_identity(name):
    body = body_frame(load_mesh(f"sample:{name}"))
    rng = np.random.default_rng(5)
    points = rng.normal(size=(20, 3))
    assert np.allclose(body.mesh_from_body_points(body.body_from_mesh_points(points)), points)
    assert np.allclose(body.body_from_mesh_points(body.mesh_from_body_points(points)), points)
    vectors = rng.normal(size=(4, 5, 3))
    there = body.body_from_mesh_vectors(vectors)
    assert np.allclose(body.mesh_from_body_vectors(there), vectors)
    assert np.allclose(np.linalg.norm(there, axis=-1), np.linalg.norm(vectors, axis=-1))
    assert np.allclose(body.X_MO @ body.X_OM, np.eye(4))
    assert np.allclose(body.body_from_mesh_points(body.center_of_mass), 0)


def test_points_and_normals_move_like_the_homogeneous_matrix():
    rng = np.random.default_rng(9)
    mesh = moved(box_mesh(), random_rotation(rng), [0.5, -0.2, 0.1])
    body = body_frame(mesh)
    p = rng.normal(size=(6, 3))
    homogeneous = (body.X_OM @ np.c_[p, np.ones(6)].T).T[:, :3]
    assert np.allclose(body.body_from_mesh_points(p), homogeneous)
    n = mesh.face_normals
    in_body = body.body_from_mesh_vectors(n)
    # in the body frame the box's face normals are the coordinate axes
    assert np.allclose(np.sort(np.abs(in_body), axis=1), [0, 0, 1], atol=1e-9)
    with pytest.raises(ValueError, match=re.escape("expected shape (..., 3)")):
        body.body_from_mesh_points(np.zeros((3, 2)))


def test_body_frame_is_invariant_under_a_rigid_motion_of_an_asymmetric_object():
    mug = load_mesh("sample:mug").mesh
    rng = np.random.default_rng(2)
    R, p = random_rotation(rng), np.array([0.3, 0.1, -0.2])
    first, second = body_frame(mug), body_frame(moved(mug, R, p))
    assert np.allclose(first.principal_moments, second.principal_moments, rtol=1e-9)
    assert np.allclose(second.center_of_mass, R @ first.center_of_mass + p, atol=1e-12)
    assert_signed_permutation_of(second.R_MO, R @ first.R_MO)
    # the mesh seen from either body frame is the same up to the axis signs
    a = mesh_in_body_frame(mug, first).vertices
    b = mesh_in_body_frame(moved(mug, R, p), second).vertices
    signs = np.sign(np.einsum("ij,ij->j", second.R_MO, R @ first.R_MO))
    assert np.allclose(a * signs, b, atol=1e-12)


def test_to_dict_is_plain_json():
    import json

    body = body_frame(load_mesh("sample:box"))
    data = json.loads(json.dumps(body.to_dict()))
    assert data["inertia_source"] == "mesh"
    assert np.allclose(data["X_MO"], body.X_MO)
    assert np.allclose(data["principal_moments"], body.principal_moments)
    assert isinstance(body, BodyFrame)
