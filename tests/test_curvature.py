"""Surface curvature (Appendix A, (a-1) to (a-4)): analytic truths on meshes.

Tolerances are relative to the largest |principal curvature| of the surface at the point. The
quadric method estimates curvature at the scale of the patch; on a sphere of radius R the
ball radius rho biases it by rho^2 / (4 R^2) (1 % at rho = 0.2 R), which is inside every
tolerance below.
"""

import numpy as np
import pytest
import trimesh

from planner.geometry.curvature import surface_curvature
from planner.geometry.quadric import weingarten_map
from planner.geometry.shape_field import shape_operator_field
from planner.geometry.surface import outward_face_normals, tangent_basis
from tests.conftest import random_rotation

# --------------------------------------------------------------------------------------------
# analytic surfaces: (mesh, points, k1, k2, patch radius)
# --------------------------------------------------------------------------------------------


def sphere_case(subdivisions):
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    rng = np.random.default_rng(1)
    p = rng.normal(size=(60, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return mesh, p, np.ones(60), np.ones(60), 0.2


def cylinder_mesh(sections, radius=1.0, height=4.0):
    """A closed cylinder with rings along its height (trimesh.creation.revolve)."""
    z = np.linspace(-height / 2, height / 2, sections // 4 + 1)
    line = np.r_[[[0.0, -height / 2]], np.c_[np.full_like(z, radius), z], [[0.0, height / 2]]]
    return trimesh.creation.revolve(line, sections=sections)


def cylinder_case(sections):
    mesh = cylinder_mesh(sections)
    theta = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    p = np.c_[np.cos(theta), np.sin(theta), np.linspace(-1, 1, 30)]
    return mesh, p, np.ones(30), np.zeros(30), 0.2


ELLIPSOID = (1.0, 0.7, 0.5)


def ellipsoid_case(subdivisions):
    a, b, c = ELLIPSOID
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    mesh.apply_scale(ELLIPSOID)
    # vertex of the x axis: a/c^2 and a/b^2; of y: b/c^2, b/a^2; of z: c/b^2, c/a^2
    p = np.array([[a, 0, 0], [-a, 0, 0], [0, b, 0], [0, -b, 0], [0, 0, c], [0, 0, -c]])
    k1 = np.array([a / c**2, a / c**2, b / c**2, b / c**2, c / b**2, c / b**2])
    k2 = np.array([a / b**2, a / b**2, b / a**2, b / a**2, c / a**2, c / a**2])
    return mesh, p, k1, k2, 0.1


TORUS = (1.0, 0.4)


def torus_case(minor_sections):
    R, r = TORUS
    mesh = trimesh.creation.torus(
        major_radius=R,
        minor_radius=r,
        major_sections=2 * minor_sections,
        minor_sections=minor_sections,
    )
    theta = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.c_[np.cos(theta), np.sin(theta), 0 * theta]
    p = np.r_[(R + r) * ring, (R - r) * ring]
    k1 = np.full(32, 1 / r)
    k2 = np.r_[np.full(16, 1 / (R + r)), np.full(16, -1 / (R - r))]
    return mesh, p, k1, k2, 0.12


# case builder, coarse and fine resolutions, the patch radius of the convergence test (half
# the case's own, so that the discretisation error shows over the truncation bias), and the
# tolerance on the fine mesh at that radius
CASES = {
    "sphere": (sphere_case, 3, 4, 0.1, 0.02),  # 1280 / 5120 faces
    "cylinder": (cylinder_case, 24, 48, 0.1, 0.01),  # 336 / 1248 faces
    "ellipsoid": (ellipsoid_case, 3, 4, 0.05, 0.025),  # 1280 / 5120 faces
    "torus": (torus_case, 32, 64, 0.06, 0.015),  # 4096 / 16384 faces
}


# libigl fits 5-rings of vertices: it needs finer meshes than the quadric (49 % error on the
# 48-section cylinder, whose rings reach the caps)
LIBIGL_RESOLUTION = {"sphere": 4, "cylinder": 96, "ellipsoid": 4, "torus": 64}


def relative_errors(curv, k1, k2):
    scale = np.maximum(np.abs(k1), np.abs(k2))
    return np.abs(curv.k1 - k1) / scale, np.abs(curv.k2 - k2) / scale


@pytest.mark.parametrize("name", list(CASES))
def test_quadric_principal_curvatures_converge(name):
    build, coarse, fine, a, tol = CASES[name]
    rms = []
    for resolution in (coarse, fine):
        mesh, p, k1, k2, _ = build(resolution)
        curv = surface_curvature(mesh, p, a)
        e1, e2 = relative_errors(curv, k1, k2)
        rms.append(np.sqrt(np.mean(e1**2 + e2**2)))
    assert np.max(e1) < tol and np.max(e2) < tol, (name, np.max(e1), np.max(e2))
    assert rms[1] < 0.75 * rms[0], (name, rms)


@pytest.mark.parametrize("name", list(CASES))
def test_quadric_principal_curvatures_at_the_case_patch_radius(name):
    """At the larger patch of each case the error is the truncation bias of the quadric,
    (rho / R)^2 / 4 on a sphere: 1 % for the sphere and 2.25 % around the torus tube."""
    build, coarse, fine, *_ = CASES[name]
    for resolution in (coarse, fine):
        mesh, p, k1, k2, a = build(resolution)
        e1, e2 = relative_errors(surface_curvature(mesh, p, a), k1, k2)
        assert np.max(e1) < 0.03 and np.max(e2) < 0.03, (name, resolution)


def test_cylinder_directions():
    mesh, p, *_, a = cylinder_case(96)
    curv = surface_curvature(mesh, p, a)
    axis = np.array([0.0, 0.0, 1.0])
    assert np.all(np.abs(curv.d2 @ axis) > 0.99)  # the flat direction is the axis
    assert np.all(np.abs(curv.d1 @ axis) < 0.15)


def test_torus_signs_and_directions():
    mesh, p, _, _, a = torus_case(64)
    curv = surface_curvature(mesh, p, a)
    assert np.all(curv.k2[16:] < 0) and np.all(curv.k2[:16] > 0)  # saddle inside, convex out
    along_equator = np.c_[-p[:, 1], p[:, 0], 0 * p[:, 0]]
    along_equator /= np.linalg.norm(along_equator, axis=1, keepdims=True)
    assert np.all(np.abs(np.sum(curv.d2 * along_equator, axis=1)) > 0.98)
    assert np.all(np.abs(curv.d1[:, 2]) > 0.98)  # around the tube


@pytest.mark.parametrize("name", list(CASES))
def test_libigl_agrees_with_quadric(name):
    pytest.importorskip("igl")
    build = CASES[name][0]
    mesh, p, k1, k2, a = build(LIBIGL_RESOLUTION[name])
    quadric = surface_curvature(mesh, p, a)
    libigl = surface_curvature(mesh, p, a, method="libigl")
    scale = np.maximum(np.abs(k1), np.abs(k2))
    # libigl fits a 5-ring of vertices: a neighbourhood of 5 edge lengths, larger than a on
    # these meshes, so it carries its own truncation bias (up to 5 % on the torus tube)
    assert np.max(np.abs(quadric.k1 - libigl.k1) / scale) < 0.07
    assert np.max(np.abs(quadric.k2 - libigl.k2) / scale) < 0.07
    e1, e2 = relative_errors(libigl, k1, k2)
    assert np.max(e1) < 0.08 and np.max(e2) < 0.08


def test_libigl_sign_convention_on_inverted_winding():
    pytest.importorskip("igl")
    mesh = trimesh.creation.icosphere(subdivisions=4)
    inverted = trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], process=False)
    assert inverted.volume < 0
    p = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    for method in ("quadric", "libigl"):
        curv = surface_curvature(inverted, p, 0.2, method=method)
        assert np.all(curv.k2 > 0.9), method  # outward normals: a sphere is convex
        assert np.all(np.sum(curv.normals * p, axis=1) > 0.99), method


# --------------------------------------------------------------------------------------------
# the shape operator itself
# --------------------------------------------------------------------------------------------


def test_weingarten_map_is_the_differential_of_the_gauss_map():
    """(a-4) against finite differences of the normal (a-3) of an explicit graph (a-1)."""
    h_u, h_v, h_uu, h_uv, h_vv = 0.3, -0.2, 1.5, 0.4, -0.7

    def X(u, v):
        h = h_u * u + h_v * v + 0.5 * (h_uu * u * u + 2 * h_uv * u * v + h_vv * v * v)
        return np.array([u, v, h])

    def N(u, v):
        Xu = np.array([1.0, 0.0, h_u + h_uu * u + h_uv * v])
        Xv = np.array([0.0, 1.0, h_v + h_uv * u + h_vv * v])
        n = np.cross(Xu, Xv)
        return n / np.linalg.norm(n)

    eps = 1e-6
    Nu = (N(eps, 0) - N(-eps, 0)) / (2 * eps)
    Nv = (N(0, eps) - N(0, -eps)) / (2 * eps)
    Xu = (X(eps, 0) - X(-eps, 0)) / (2 * eps)
    Xv = (X(0, eps) - X(0, -eps)) / (2 * eps)
    A = weingarten_map(h_u, h_v, h_uu, h_uv, h_vv)
    np.testing.assert_allclose(A[0, 0] * Xu + A[1, 0] * Xv, Nu, atol=1e-8)
    np.testing.assert_allclose(A[0, 1] * Xu + A[1, 1] * Xv, Nv, atol=1e-8)
    # at a critical point it is minus the Hessian
    np.testing.assert_allclose(
        weingarten_map(0, 0, 2.0, 0.5, -1.0), -np.array([[2, 0.5], [0.5, -1]])
    )


def test_shape_operator_symmetric_and_eigen_decomposition():
    mesh, *_, a = ellipsoid_case(4)
    rng = np.random.default_rng(3)
    q = rng.normal(size=(40, 3))
    q /= np.linalg.norm(q / np.array(ELLIPSOID), axis=1, keepdims=True)
    curv = surface_curvature(mesh, q, a)
    S = curv.shape_operator
    np.testing.assert_allclose(S, np.swapaxes(S, 1, 2), atol=1e-12)
    assert np.all(curv.k1 >= curv.k2)
    T = curv.tangents
    for k, d in ((curv.k1, curv.d1), (curv.k2, curv.d2)):
        coords = np.einsum("nji,nj->ni", T, d)  # d in the (t1, t2) basis
        np.testing.assert_allclose(
            np.einsum("nij,nj->ni", S, coords), k[:, None] * coords, atol=1e-9
        )
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
        np.testing.assert_allclose(np.sum(d * curv.normals, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(curv.normals, curv.d1), curv.d2, atol=1e-12)
    S3 = curv.shape_operator_3d()
    rebuilt = curv.k1[:, None, None] * np.einsum("ni,nj->nij", curv.d1, curv.d1) + curv.k2[
        :, None, None
    ] * np.einsum("ni,nj->nij", curv.d2, curv.d2)
    np.testing.assert_allclose(S3, rebuilt, atol=1e-9)
    t1, t2 = tangent_basis(curv.normals)
    np.testing.assert_allclose(np.cross(t1, t2), curv.normals, atol=1e-12)


def test_rigid_motion_invariance():
    mesh, *_, a = ellipsoid_case(4)
    rng = np.random.default_rng(7)
    R = random_rotation(rng)
    t = np.array([0.3, -1.2, 2.0])
    moved = mesh.copy()
    moved.apply_transform(np.r_[np.c_[R, t], [[0, 0, 0, 1]]])
    q = rng.normal(size=(30, 3))
    q /= np.linalg.norm(q / np.array(ELLIPSOID), axis=1, keepdims=True)
    before = surface_curvature(mesh, q, a)
    after = surface_curvature(moved, q @ R.T + t, a)
    np.testing.assert_allclose(after.k1, before.k1, rtol=1e-6)
    np.testing.assert_allclose(after.k2, before.k2, rtol=1e-6)
    np.testing.assert_allclose(after.normals, before.normals @ R.T, atol=1e-9)
    np.testing.assert_allclose(
        after.shape_operator_3d(), R @ before.shape_operator_3d() @ R.T, atol=1e-6
    )


def test_points_are_projected_and_normals_are_outward_face_normals():
    mesh = trimesh.creation.icosphere(subdivisions=4)
    rng = np.random.default_rng(2)
    d = rng.normal(size=(20, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    curv = surface_curvature(mesh, 1.3 * d, 0.2)
    assert np.all(np.abs(np.linalg.norm(curv.points, axis=1) - 1) < 0.01)
    np.testing.assert_array_equal(curv.normals, outward_face_normals(mesh)[curv.face_index])
    assert np.all(np.sum(curv.normals * d, axis=1) > 0.99)


def test_box_flat_faces_and_edges():
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    a = 0.01
    faces = np.array([[0, 0, 0.05], [0.05, 0.01, -0.02], [0.02, -0.05, 0.0]])
    curv = surface_curvature(box, faces, a)
    assert np.all(np.abs(curv.k1) < 1e-9) and np.all(np.abs(curv.k2) < 1e-9)
    edges = np.array([[0.05, 0.0, 0.05], [0.0, -0.05, 0.05], [0.05, 0.05, 0.0]])
    curv = surface_curvature(box, edges, a)
    assert np.all(curv.k1 * a > 1.5)  # of order 1 / a: the edge seen at the patch scale
    assert np.all(np.abs(curv.k2) * a < 0.1)  # along the edge it is flat
    along = np.array([[0, 1.0, 0], [1.0, 0, 0], [0, 0, 1.0]])
    assert np.all(np.abs(np.sum(curv.d2 * along, axis=1)) > 0.95)


def test_field_matches_direct_fit_on_sphere():
    mesh = trimesh.creation.icosphere(subdivisions=4)
    field = shape_operator_field(mesh, 0.2)
    p = np.array([[0.0, 0.0, 1.0], [0.6, 0.8, 0.0]])
    k = field.principal_at(p)
    np.testing.assert_allclose(k, 1.0, rtol=0.05)
    _, normals = field.at(p)
    np.testing.assert_allclose(np.sum(normals * p, axis=1), 1.0, atol=0.01)
    assert field.evaluated_sites < len(field)  # lazy: only the sites near the queries


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_sphere():
    return trimesh.creation.icosphere(subdivisions=2)


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([[0.0, 0.0, np.nan]], "points: coordinates must be finite"),
        ([[0.0, 0.0]], r"points: expected shape \(N, 3\)"),
        (np.zeros((2, 3, 1)), r"points: expected shape \(N, 3\)"),
        ("abc", "points"),
    ],
)
def test_bad_points(small_sphere, points, match):
    with pytest.raises(ValueError, match=match):
        surface_curvature(small_sphere, points, 0.1)


@pytest.mark.parametrize("radius", [0.0, -1.0, np.nan, np.inf, "x"])
def test_bad_patch_radius(small_sphere, radius):
    with pytest.raises(ValueError, match="patch_radius"):
        surface_curvature(small_sphere, [0, 0, 1], radius)


def test_bad_method_and_mesh(small_sphere):
    with pytest.raises(ValueError, match="method: unknown curvature method 'jet'"):
        surface_curvature(small_sphere, [0, 0, 1], 0.1, method="jet")
    with pytest.raises(ValueError, match=r"mesh: expected a trimesh\.Trimesh"):
        surface_curvature(np.zeros((3, 3)), [0, 0, 1], 0.1)
    with pytest.raises(ValueError, match="face_index"):
        surface_curvature(small_sphere, [0, 0, 1], 0.1, face_index=[10**6])


def test_single_point_shape(small_sphere):
    curv = surface_curvature(small_sphere, [0, 0, 1], 0.3)
    assert curv.points.shape == (1, 3) and curv.shape_operator.shape == (1, 2, 2)
    assert len(curv) == 1


def test_cholesky_fits_equal_the_eigendecomposition_fits():
    """The trimmed Cholesky fits of quadric_shape_operator give the eigendecomposition
    (least-norm) fits of before to 1e-12 of the largest curvature, with the same degenerate
    flags, on a sphere, a box (edges, corners) and a thin plate."""
    from planner.geometry.quadric import quadric_shape_operator
    from planner.geometry.sampling import sample_surface_contacts
    from planner.geometry.surface import outward_face_normals

    meshes = [
        trimesh.creation.icosphere(3, radius=1.0),
        trimesh.creation.box((1.0, 0.6, 0.4)),
        trimesh.creation.box((1.0, 1.0, 0.02)),
    ]
    for mesh in meshes:
        points, _, faces = sample_surface_contacts(mesh, 400, seed=1)
        normals = outward_face_normals(mesh)[faces]
        fast, deg_fast = quadric_shape_operator(mesh, points, normals, 0.15)
        ref, deg_ref = quadric_shape_operator(mesh, points, normals, 0.15, reference=True)
        np.testing.assert_array_equal(deg_fast, deg_ref)
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_solve_fit_is_the_least_norm_solution():
    """_solve_fit equals _least_norm on well-conditioned systems, hands ill-conditioned and
    singular ones to it (flagging the singular ones degenerate)."""
    from planner.geometry.quadric import _least_norm, _solve_fit

    rng = np.random.default_rng(0)
    Q = np.linalg.qr(rng.normal(size=(60, 6, 6)))[0]
    lam = np.geomspace(1.0, 1e-3, 6)[None].repeat(60, 0)
    lam[20:40, -1] = 1e-7  # ill-conditioned: Cholesky's bound fails, eigh decides
    lam[40:, -1] = 0.0  # singular: degenerate, least-norm
    A = Q @ (lam[..., None] * np.swapaxes(Q, -1, -2))
    b = rng.normal(size=(60, 6))
    x, deg = _solve_fit(A, b)
    x_ref, deg_ref = _least_norm(A, b)
    np.testing.assert_array_equal(deg, deg_ref)
    assert not deg[:40].any() and deg[40:].all()
    np.testing.assert_allclose(x, x_ref, rtol=1e-12, atol=1e-12 * np.abs(x_ref).max())


@pytest.mark.parametrize("name", ["mug", "cylinder"])
def test_a_fit_does_not_depend_on_the_batch_it_is_computed_in(name):
    """Bit for bit: a site fitted alone, in a batch, or in the batch's reverse gives the same
    dN (a cold disk cache, which fits the pool in one batch, and a warm one, which fits a
    contact alone, once differed in the last bit of c, and so of mu_e)."""
    from planner.geometry.quadric import quadric_shape_operator
    from planner.geometry.samples import sample_mesh

    mesh = sample_mesh(name)
    points, faces = trimesh.sample.sample_surface(mesh, 300, seed=7)
    normals = mesh.face_normals[faces]
    together, _ = quadric_shape_operator(mesh, points, normals, 0.004)
    reverse, _ = quadric_shape_operator(mesh, points[::-1], normals[::-1], 0.004)
    np.testing.assert_array_equal(reverse[::-1], together)
    for i in (0, 17, 299):
        alone, _ = quadric_shape_operator(mesh, points[i : i + 1], normals[i : i + 1], 0.004)
        np.testing.assert_array_equal(alone[0], together[i])


def test_a_fit_does_not_depend_on_the_chunk_it_is_solved_in():
    """Bit for bit: the 6 x 6 systems are solved and turned into dN for a whole chunk at once
    (only the normal equations are summed per width block): fits spread over several chunks
    and width blocks equal the same sites fitted alone or in another order."""
    from planner.geometry import quadric
    from planner.geometry.samples import sample_mesh

    mesh = sample_mesh("mug")
    points, faces = trimesh.sample.sample_surface(mesh, quadric.CHUNK + 500, seed=11)
    normals = outward_face_normals(mesh)[faces]
    together, deg = quadric.quadric_shape_operator(mesh, points, normals, 0.004)
    order = np.random.default_rng(0).permutation(len(points))
    shuffled, deg_s = quadric.quadric_shape_operator(mesh, points[order], normals[order], 0.004)
    np.testing.assert_array_equal(shuffled, together[order])
    np.testing.assert_array_equal(deg_s, deg[order])
    for i in (0, quadric.CHUNK - 1, quadric.CHUNK + 499):
        alone, _ = quadric.quadric_shape_operator(
            mesh, points[i : i + 1], normals[i : i + 1], 0.004
        )
        np.testing.assert_array_equal(alone[0], together[i])


def _einsum_phong_points(mesh, face, bary):
    """The Phong blend as it was written before (three-operand einsum, fancy indexing)."""
    from planner.geometry.clouds import PHONG_ALPHA, corner_normals

    cn = corner_normals(mesh)
    tri = np.asarray(mesh.triangles)[face]
    p = np.einsum("nc,ncj->nj", bary, tri)
    n = cn[face]
    offset = np.einsum("ncj,ncj->nc", p[:, None, :] - tri, n)
    p_star = p - np.einsum("nc,nc,ncj->nj", bary, offset, n)
    return (1.0 - PHONG_ALPHA) * p + PHONG_ALPHA * p_star


@pytest.mark.parametrize("name", ["mug", "torus", "box"])
def test_phong_points_equal_the_einsum_blend(name):
    """The sample clouds' Phong points (:func:`_phong_points`) equal the einsum form of
    before bit for bit, on a smooth tessellation and on a box (where the blend is the flat
    point), so every cloud, fit and c is unchanged by the faster sum."""
    from planner.geometry.clouds import _phong_points
    from planner.geometry.samples import sample_mesh

    mesh = sample_mesh(name)
    rng = np.random.default_rng(4)
    face = rng.integers(0, len(mesh.faces), 40000)  # more than two PHONG_CHUNKs
    uv = rng.random((40000, 2))
    uv = np.where(uv.sum(axis=1, keepdims=True) > 1, 1 - uv, uv)
    bary = np.column_stack([1 - uv.sum(axis=1), uv])
    np.testing.assert_array_equal(
        _phong_points(mesh, face, bary), _einsum_phong_points(mesh, face, bary)
    )


def test_c_on_the_sample_mug_equals_the_values_of_before():
    """c (a-7) at eight contacts of the sample mug, a = 4 mm, for a sphere of 9 mm and a pad,
    equals to 1e-12 (relative) the values the code of commit bcba342 gave, before the fits
    were restructured for speed (they were equal to the bit when this test was written)."""
    from planner.geometry.conforming import conforming_coefficient
    from planner.geometry.mesh import load_mesh
    from planner.geometry.sampling import sample_surface_contacts

    sphere = [0.006840505735722696, 0.006910411438143232, 0.006825263260866608,
              0.005585043751533725, 0.006856305315157485, 0.00558502226908131,
              0.0068410720430038124, 0.0288180488729268]  # fmt: skip
    pad = [0.0012554521293408412, 0.0013518903489273453, 0.001240209654484754,
           0.0013953124526507698, 0.001271251708775632, 0.0013957863539419794,
           0.0012560184366219587, 0.02323299526654495]  # fmt: skip
    mesh = load_mesh("sample:mug").mesh
    points, _, faces = sample_surface_contacts(mesh, 8, seed=2)
    for tip, want in (("sphere:0.009", sphere), ("pad", pad)):
        c = conforming_coefficient(mesh, points, tip, 0.004, face_index=faces)
        np.testing.assert_allclose(c, want, rtol=1e-12, atol=0)


def test_the_cloud_tree_finds_the_neighbours_of_scipys_default_tree():
    """The clouds' KD-tree (leaves of 32, nodes not shrunk) returns the same neighbours, in
    the same order and at the same distances, as scipy's default tree, for the queries of
    the fits (k = 96 within the patch radius) and of the field's voxels (4 nearest)."""
    from scipy.spatial import cKDTree

    from planner.geometry.clouds import _cloud_tree, surface_cloud
    from planner.geometry.samples import sample_mesh

    mesh = sample_mesh("mug")
    cloud = surface_cloud(mesh, 0.002)
    queries = cloud.points[::97] + np.random.default_rng(2).normal(scale=5e-4, size=(1, 3))
    ours, scipys = _cloud_tree(cloud.points), cKDTree(cloud.points)
    for kwargs in ({"k": 96, "distance_upper_bound": 0.002}, {"k": 4}):
        got, want = ours.query(queries, **kwargs), scipys.query(queries, **kwargs)
        np.testing.assert_array_equal(got[0], want[0])  # distances
        np.testing.assert_array_equal(got[1], want[1])  # indices
