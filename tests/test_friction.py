"""Curvature-adjusted friction (Appendix A): c (a-7), g (a-8), mu_e (a-9), fingertips."""

import json
import math

import numpy as np
import pytest
import trimesh

from planner.geometry.conforming import (
    conforming_coefficient,
    disc_quadrature,
    normalized_conforming_coefficient,
)
from planner.geometry.fingertips import Fingertip, fingertip_shape_operator
from planner.geometry.friction import (
    DEFAULT_C0,
    contact_geometry,
    effective_friction,
    friction_law,
    g,
)
from tests.conftest import random_rotation
from tests.test_curvature import cylinder_mesh

A = 0.01  # patch radius
HALF = 0.05  # half side of the test cube


@pytest.fixture(scope="module")
def cube():
    return trimesh.creation.box(extents=[2 * HALF] * 3)


@pytest.fixture(scope="module")
def sphere():
    return trimesh.creation.icosphere(subdivisions=5, radius=0.05)


def cube_edges_and_corners():
    edges = []
    for axis in range(3):
        others = [i for i in range(3) if i != axis]
        for s1 in (-1, 1):
            for s2 in (-1, 1):
                p = np.zeros(3)
                p[others[0]], p[others[1]] = s1 * HALF, s2 * HALF
                edges.append(p)
    corners = HALF * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return np.array(edges), corners


# --------------------------------------------------------------------------------------------
# g (a-8) and mu_e (a-9)
# --------------------------------------------------------------------------------------------


def test_friction_law_properties():
    c = np.linspace(0, 50, 501)
    values = friction_law(c)
    assert friction_law(0.0) == 1.0
    assert np.all(np.diff(values) < 0)  # strictly decreasing
    assert np.all((values > 0) & (values <= 1))
    assert friction_law(1e6) < 1e-10 and friction_law(np.inf) == 0.0
    assert friction_law(DEFAULT_C0) == pytest.approx(0.5)
    assert friction_law(2.0, c0=2.0, exponent=3.0) == pytest.approx(0.5)
    assert g is friction_law


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"c_hat": -0.1}, "c_hat"),
        ({"c_hat": np.nan}, "c_hat"),
        ({"c_hat": 1.0, "c0": 0.0}, "c0"),
        ({"c_hat": 1.0, "exponent": -1.0}, "exponent"),
    ],
)
def test_friction_law_rejects(kwargs, match):
    with pytest.raises(ValueError, match=match):
        friction_law(**kwargs)


def test_effective_friction_is_g_times_nominal():
    c_hat = np.array([0.0, 0.3, 1.0, 4.0])
    mu_e, mu_t_e = effective_friction(c_hat, 0.8, 0.004)
    np.testing.assert_allclose(mu_e, friction_law(c_hat) * 0.8)
    np.testing.assert_allclose(mu_t_e, friction_law(c_hat) * 0.004)
    mu_e, mu_t_e = effective_friction(c_hat, 0.5)
    np.testing.assert_array_equal(mu_t_e, 0.0)
    for bad in (-0.1, np.nan, "x"):
        with pytest.raises(ValueError, match="mu0"):
            effective_friction(c_hat, bad)
    with pytest.raises(ValueError, match="mu_torsion0"):
        effective_friction(c_hat, 0.5, -1.0)


# --------------------------------------------------------------------------------------------
# fingertips
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "tip",
    [
        Fingertip.sphere(0.01),
        Fingertip.sphere(1 / 3),
        Fingertip.cup(0.05),
        Fingertip.pad(),
        Fingertip.general(80.0, -20.0, 0.7),
        Fingertip.general(10.0, 50.0, 3.0),
    ],
)
def test_fingertip_spec_round_trip(tip):
    assert Fingertip.parse(tip.spec) == tip
    assert Fingertip.parse(str(tip)) == tip


def test_fingertip_constructors():
    tip = Fingertip.parse("sphere:0.02")
    assert tip == Fingertip.sphere(0.02) and tip.k1 == tip.k2 == 50.0
    assert Fingertip.parse("pad") == Fingertip.pad()
    assert Fingertip.parse(" Sphere:0.02 ") == tip
    assert Fingertip.parse("cup:0.05").k1 == -20.0
    swapped = Fingertip.general(10.0, 50.0, 0.25)  # sorted, direction turned by pi/2
    assert (swapped.k1, swapped.k2) == (50.0, 10.0)
    assert swapped.angle == pytest.approx(0.25 + math.pi / 2)
    assert Fingertip.general(1, 0, -0.5).angle == pytest.approx(math.pi - 0.5)
    assert Fingertip.parse("general:3,1").angle == 0.0


@pytest.mark.parametrize(
    "spec",
    [
        "sphere",
        "sphere:",
        "sphere:-1",
        "sphere:0",
        "sphere:abc",
        "sphere:inf",
        "pad:3",
        "cone:1",
        "",
        "general:1",
        "general:1,2,3,4",
        "general:a,b",
        None,
        3.0,
    ],
)
def test_fingertip_parse_rejects(spec):
    with pytest.raises(ValueError, match="fingertip"):
        Fingertip.parse(spec)


def test_fingertip_shape_operator():
    np.testing.assert_allclose(
        fingertip_shape_operator("sphere:0.01", 2), np.tile(100 * np.eye(2), (2, 1, 1))
    )
    np.testing.assert_array_equal(fingertip_shape_operator("pad"), np.zeros((1, 2, 2)))
    tip = Fingertip.general(30.0, -10.0, 0.4)
    S = fingertip_shape_operator(tip, 1)[0]
    d1 = np.array([math.cos(0.4), math.sin(0.4)])
    np.testing.assert_allclose(S @ d1, 30.0 * d1)
    np.testing.assert_allclose(np.linalg.eigvalsh(S), [-10.0, 30.0])
    S = fingertip_shape_operator(tip, 2, angle=[0.0, math.pi / 2])
    np.testing.assert_allclose(S[0], np.diag([30.0, -10.0]), atol=1e-12)
    np.testing.assert_allclose(S[1], np.diag([-10.0, 30.0]), atol=1e-12)
    with pytest.raises(ValueError, match="angle"):
        fingertip_shape_operator(tip, 2, angle=[0.0])


# --------------------------------------------------------------------------------------------
# the quadrature and c (a-7)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("rings", [1, 2, 3])
def test_disc_quadrature_exactness(rings):
    nodes, w = disc_quadrature(rings)
    x, y = nodes.T
    assert len(w) == 1 + 3 * rings * (rings + 1)
    assert w.sum() == pytest.approx(math.pi)
    assert np.all(x**2 + y**2 < 1)
    for f, exact in [
        (x, 0.0),
        (x * y, 0.0),
        (x**2, math.pi / 4),
        (y**2, math.pi / 4),
        (x**3, 0.0),
        (x**2 * y, 0.0),
        (x**2 + y**2, math.pi / 2),
    ]:
        assert f @ w == pytest.approx(exact, abs=1e-12)


def test_pad_on_a_flat_face_gives_zero(cube):
    p = np.array([[0, 0, HALF], [0.01, -0.02, HALF], [HALF, 0.0, 0.01], [0.0, -HALF, 0.0]])
    c = conforming_coefficient(cube, p, "pad", A)
    assert np.all(np.abs(c) < 1e-9 * A)


def test_hemisphere_on_a_plane(cube):
    """c = pi a^2 / r, c_hat = a / r, for a hemispherical fingertip of radius r on a face."""
    p = np.array([[0, 0, HALF], [0.01, -0.02, -HALF], [HALF, 0.0, 0.01]])
    for r in (0.02, 0.05):
        c = conforming_coefficient(cube, p, Fingertip.sphere(r), A)
        np.testing.assert_allclose(c, math.pi * A**2 / r, rtol=1e-9)
        np.testing.assert_allclose(normalized_conforming_coefficient(c, A), A / r, rtol=1e-9)


def test_matching_cup_on_a_sphere(sphere):
    rng = np.random.default_rng(4)
    p = rng.normal(size=(20, 3))
    p *= 0.05 / np.linalg.norm(p, axis=1, keepdims=True)
    c_hat = normalized_conforming_coefficient(conforming_coefficient(sphere, p, "cup:0.05", A), A)
    assert np.all(c_hat < 0.01)  # against a / R = 0.2 for a pad
    # sphere on sphere: ||I/R + I/r|| = 1/R + 1/r, so c_hat = a (1/R + 1/r)
    c_hat = normalized_conforming_coefficient(
        conforming_coefficient(sphere, p, "sphere:0.02", A), A
    )
    np.testing.assert_allclose(c_hat, A * (1 / 0.05 + 1 / 0.02), rtol=0.02)


def test_cylindrical_cup_matches_a_cylinder_only_when_aligned():
    """An anisotropic fingertip with curvatures (0, -1/R) matches the cylinder of radius R
    when its flat first direction lies along the axis: angle = the angle of the axis from
    the object's t1 towards t2."""
    R = 1.0
    mesh = cylinder_mesh(96, radius=R)
    p = np.array([[R, 0.0, 0.0], [0.0, R, 0.3], [-0.6 * R, -0.8 * R, -0.5]])
    a = 0.15
    geo = contact_geometry(mesh, p, "pad", a, 0.5)
    axis = np.array([0.0, 0.0, 1.0])
    angle = np.arctan2(geo.t2 @ axis, geo.t1 @ axis)
    tip = Fingertip.general(0.0, -1 / R, 0.0)
    c_matched = conforming_coefficient(mesh, p, tip, a, angle=angle)
    c_crossed = conforming_coefficient(mesh, p, tip, a, angle=angle + math.pi / 2)
    c_matched = normalized_conforming_coefficient(c_matched, a)
    c_crossed = normalized_conforming_coefficient(c_crossed, a)
    assert np.all(c_matched < 0.03)
    # turned by 90 degrees: ||diag(1/R, -1/R)|| = 1/R
    np.testing.assert_allclose(c_crossed, a / R, rtol=0.12)
    # the pad sees the cylinder alone: ||diag(1/R, 0)|| = 1/R
    np.testing.assert_allclose(geo.c_hat, a / R, rtol=0.12)


def test_isotropic_shortcut_agrees_with_the_general_transport(cube, sphere):
    nearly = Fingertip.general(50.0, 50.0 - 1e-9, 0.3)
    for mesh, p in (
        (cube, np.array([[HALF, 0, HALF], [0.045, 0.02, HALF], [HALF, HALF, HALF]])),
        (sphere, np.array([[0, 0, 0.05], [0.05, 0, 0]])),
    ):
        np.testing.assert_allclose(
            conforming_coefficient(mesh, p, nearly, A),
            conforming_coefficient(mesh, p, "sphere:0.02", A),
            rtol=1e-6,
        )


def test_c_grows_as_the_patch_moves_onto_an_edge(cube):
    x = np.linspace(0.0, HALF, 26)  # face centre -> the edge x = y... (x = HALF, z = HALF)
    p = np.c_[x, np.zeros_like(x), np.full_like(x, HALF)]
    for tip in ("pad", "sphere:0.02"):
        c = conforming_coefficient(cube, p, tip, A)
        assert np.all(np.diff(c) >= -1e-3 * c[-1]), (tip, c)
        far = x < HALF - A - A / 3  # the patch and its node fits do not reach the edge
        np.testing.assert_allclose(c[far], c[0], rtol=1e-9, atol=1e-12)
        assert c[-1] > c[0] + 2 * math.pi * A**2 / A  # c_hat grows by more than 2
        near = x > HALF - 0.5 * A
        assert np.all(c[near] > c[0] + 0.5 * math.pi * A)


def test_edges_and_corners_of_a_box_lose_their_friction(cube):
    edges, corners = cube_edges_and_corners()
    for tip in ("pad", Fingertip.sphere(2 * A)):
        for p in (edges, corners):
            c_hat = normalized_conforming_coefficient(conforming_coefficient(cube, p, tip, A), A)
            mu_e, mu_t_e = effective_friction(c_hat, 0.5, 0.01)
            assert np.all(mu_e < 0.2 * 0.5), (tip, c_hat)
            assert np.all(mu_t_e < 0.2 * 0.01)
    # a soft fingertip of radius 3a on a face keeps most of its friction (c_hat = 1/3)
    c_hat = normalized_conforming_coefficient(
        conforming_coefficient(cube, [[0, 0, HALF]], Fingertip.sphere(3 * A), A), A
    )
    assert effective_friction(c_hat, 0.5)[0][0] > 0.85 * 0.5


def test_c_rigid_motion(cube):
    rng = np.random.default_rng(11)
    R = random_rotation(rng)
    t = np.array([0.2, 0.1, -0.3])
    moved = cube.copy()
    moved.apply_transform(np.r_[np.c_[R, t], [[0, 0, 0, 1]]])
    edges, _ = cube_edges_and_corners()
    faces = np.array([[0, 0, HALF], [0.01, HALF, 0.0]])
    for p, rtol in ((faces, 1e-9), (edges, 0.25)):
        before = conforming_coefficient(cube, p, "sphere:0.02", A)
        after = conforming_coefficient(moved, p @ R.T + t, "sphere:0.02", A)
        # exact on faces; at edges the field's voxel grid is axis-aligned, so only close
        np.testing.assert_allclose(after, before, rtol=rtol)


# --------------------------------------------------------------------------------------------
# contact_geometry
# --------------------------------------------------------------------------------------------


def test_contact_geometry(cube):
    p = np.array([[0.0, 0.0, HALF + 0.001], [HALF, 0.0, HALF], [0.01, -HALF, 0.02]])
    geo = contact_geometry(cube, p, "sphere:0.02", A, 0.6, 0.005)
    assert len(geo) == 3
    np.testing.assert_allclose(geo.points[0], [0, 0, HALF], atol=1e-12)  # projected
    np.testing.assert_allclose(geo.c_hat, geo.c / (math.pi * A))
    np.testing.assert_allclose(geo.mu_e, friction_law(geo.c_hat) * 0.6)
    np.testing.assert_allclose(geo.mu_t_e, friction_law(geo.c_hat) * 0.005)
    assert geo.c_hat[0] == pytest.approx(0.5)
    assert geo.mu_e[1] < 0.2 * 0.6
    assert geo.k1[1] > geo.k1[0]
    data = json.loads(json.dumps(geo.to_dict()))
    assert data["fingertip"] == "sphere:0.02" and data["patch_radius"] == A
    assert np.array(data["d1"]).shape == (3, 3) and len(data["mu_e"]) == 3


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (([[0, 0, np.nan]], "pad", A, 0.5), "points"),
        (([[0, 0, HALF]], "pad", 0.0, 0.5), "patch_radius"),
        (([[0, 0, HALF]], "pad", A, -0.5), "mu0"),
        (([[0, 0, HALF]], "disc:3", A, 0.5), "fingertip"),
        ((np.zeros((2, 2)), "pad", A, 0.5), "points"),
    ],
)
def test_contact_geometry_rejects(cube, args, match):
    with pytest.raises(ValueError, match=match):
        contact_geometry(cube, *args)
    with pytest.raises(ValueError, match="mu_torsion0"):
        contact_geometry(cube, [[0, 0, HALF]], "pad", A, 0.5, -1.0)


def test_conforming_coefficient_rejects(cube):
    with pytest.raises(ValueError, match="node_scale"):
        conforming_coefficient(cube, [[0, 0, HALF]], "pad", A, node_scale=0)
    with pytest.raises(ValueError, match="face_index"):
        conforming_coefficient(cube, [[0, 0, HALF]], "pad", A, face_index=[99])
    with pytest.raises(ValueError, match="c: must be finite"):
        normalized_conforming_coefficient([-1.0], A)


def test_no_contacts(cube):
    geo = contact_geometry(cube, np.zeros((0, 3)), "sphere:0.02", A, 0.5)
    assert geo.c.shape == (0,) and geo.points.shape == (0, 3)
    assert geo.to_dict()["mu_e"] == []


# --------------------------------------------------------------------------------------------
# the pool-only (lazy) field is the full field, and every consumer gets the same c
# --------------------------------------------------------------------------------------------


def scan_like_mesh(seed: int = 0) -> trimesh.Trimesh:
    """A YCB-like mesh: a 9 cm capsule, densely tessellated (~10k faces), its vertices moved
    by 0.2 mm of noise as a scan's are, in metres."""
    mesh = trimesh.creation.capsule(height=0.06, radius=0.03, count=[64, 64])
    rng = np.random.default_rng(seed)
    mesh.vertices = mesh.vertices + rng.normal(scale=2e-4, size=mesh.vertices.shape)
    return mesh


def _nodes(points, normals, a):
    from planner.geometry.surface import tangent_basis

    t1, t2 = tangent_basis(normals)
    nodes, _ = disc_quadrature()
    X = points[:, None] + a * (nodes[None, :, :1] * t1[:, None] + nodes[None, :, 1:] * t2[:, None])
    return X.reshape(-1, 3)


@pytest.mark.parametrize("source", ["scan", "sample:mug"])
def test_pool_only_field_equals_full_field(source):
    """c (a-7) at the pool from a field evaluated only where the pool's nodes reach, with the
    Cholesky fits, equals c from the full field (every site, the eigendecomposition fits of
    before) to 1e-12; and the pool path of the planner gives exactly conforming_coefficient."""
    from planner.geometry.conforming import (
        isotropic_conforming_coefficient,
        node_principal_curvatures,
    )
    from planner.geometry.mesh import load_mesh
    from planner.geometry.sampling import sample_surface_contacts
    from planner.geometry.shape_field import ShapeOperatorField, shape_operator_field
    from planner.geometry.surface import outward_face_normals

    mesh = scan_like_mesh() if source == "scan" else load_mesh(source).mesh
    a = 0.008
    points, _, faces = sample_surface_contacts(mesh, 150, seed=3)
    normals = outward_face_normals(mesh)[faces]
    X = _nodes(points, normals, a)
    lazy = ShapeOperatorField(mesh, a / 3)
    k_lazy = lazy.principal_at(X).reshape(len(points), -1, 2)
    assert lazy.evaluated_sites < len(lazy)  # the pool reaches only part of the field
    full = ShapeOperatorField(mesh, a / 3, reference=True)
    full.evaluate_all()
    assert full.evaluated_sites == len(full)
    k_full = full.principal_at(X).reshape(len(points), -1, 2)
    for r in (0.009, 0.02):
        c_lazy = isotropic_conforming_coefficient(k_lazy, 1 / r, a)
        c_full = isotropic_conforming_coefficient(k_full, 1 / r, a)
        np.testing.assert_allclose(c_lazy, c_full, rtol=1e-12, atol=0)
    np.testing.assert_allclose(k_lazy, k_full, rtol=0, atol=1e-12 * np.abs(k_full).max())
    # the same fits evaluated everywhere first: the same bits (a fit is batch-independent)
    everywhere = ShapeOperatorField(mesh, a / 3)
    everywhere.evaluate_all()
    np.testing.assert_array_equal(everywhere.principal_at(X).reshape(k_lazy.shape), k_lazy)
    # the planner's pool path (node curvatures, then c per fingertip) and the direct call
    k_pool = node_principal_curvatures(mesh, points, a, face_index=faces)
    assert shape_operator_field(mesh, a / 3).evaluated_sites <= len(lazy)
    c_pool = isotropic_conforming_coefficient(k_pool, 1 / 0.009, a)
    c_direct = conforming_coefficient(mesh, points, "sphere:0.009", a, face_index=faces)
    np.testing.assert_array_equal(c_pool, c_direct)
    np.testing.assert_allclose(
        c_direct, isotropic_conforming_coefficient(k_full, 1 / 0.009, a), rtol=1e-12, atol=0
    )


def test_object_model_conforming_is_conforming_coefficient(tmp_path, monkeypatch):
    """ObjectModel.conforming (stage 1's mu_e, (a-9)) equals conforming_coefficient at the
    pool, for two fingertips sharing the node curvatures, fresh and read back from disk."""
    from planner.geometry.mesh import load_mesh
    from planner.object_model import ObjectModel, prepare_object

    monkeypatch.setenv("GRASP_PLANNER_CACHE", str(tmp_path))
    model = prepare_object(load_mesh("sample:torus"), pool_size=64, seed=5)
    for shape, radius in (("sphere", 0.009), ("sphere", 0.02), ("pad", 0.0)):
        tip = "pad" if shape == "pad" else f"sphere:{radius}"
        want = conforming_coefficient(
            model.mesh_O, model.points, tip, 0.004, face_index=model.faces
        )
        np.testing.assert_array_equal(model.conforming(shape, radius, 0.004), want)
        fresh = ObjectModel(
            **{
                f: getattr(model, f)
                for f in ObjectModel.__dataclass_fields__
                if not f.startswith("_")
            }
        )
        np.testing.assert_array_equal(fresh.conforming(shape, radius, 0.004), want)
    assert len(list((tmp_path / "prepared").glob("k-*.npy"))) == 1
    assert len(list((tmp_path / "prepared").glob("c-*.npy"))) == 3
