"""Candidate contacts on a surface: area-uniform, mu_e-weighted and antipodal sampling."""

import math

import numpy as np
import pytest
import trimesh

from planner.geometry.sampling import sample_surface_contacts
from planner.geometry.surface import outward_face_normals

EXTENTS = np.array([0.3, 0.2, 0.1])


@pytest.fixture(scope="module")
def box():
    return trimesh.creation.box(extents=EXTENTS)


def distance_to_nearest_edge(points, half):
    """For points on the faces of an axis-aligned box: distance to the nearest edge."""
    gaps = np.sort(half - np.abs(points), axis=1)  # gaps[:, 0] ~ 0 on the face
    return gaps[:, 1]


def test_area_weighting_is_unbiased(box):
    n = 20000
    points, normals, _ = sample_surface_contacts(box, n, seed=3)
    axis = np.argmax(np.abs(normals), axis=1)
    e = EXTENTS
    areas = np.array([e[1] * e[2], e[0] * e[2], e[0] * e[1]])  # faces normal to x, y, z
    expected = areas / areas.sum()
    observed = np.bincount(axis, minlength=3) / n
    sigma = np.sqrt(expected * (1 - expected) / n)
    assert np.all(np.abs(observed - expected) < 4 * sigma), (observed, expected)
    # uniform within a face: the mean of the points on +z is its centre
    top = points[normals[:, 2] > 0.5]
    np.testing.assert_allclose(top[:, :2].mean(axis=0), 0.0, atol=4 * 0.3 / np.sqrt(len(top)))


def test_normals_are_exact_outward_face_normals(box):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    for mesh in (box, sphere):
        points, normals, face = sample_surface_contacts(mesh, 500, seed=1)
        np.testing.assert_array_equal(normals, outward_face_normals(mesh)[face])
        assert np.all(np.sum((points - mesh.centroid) * normals, axis=1) > 0)  # convex: out
        # each point lies on its face
        v0 = mesh.triangles[face, 0]
        np.testing.assert_allclose(np.sum((points - v0) * normals, axis=1), 0.0, atol=1e-12)
        bary = trimesh.triangles.points_to_barycentric(mesh.triangles[face], points)
        assert np.all(bary > -1e-9)
    inverted = trimesh.Trimesh(sphere.vertices, sphere.faces[:, ::-1], process=False)
    points, normals, _ = sample_surface_contacts(inverted, 100, seed=1)
    assert np.all(np.sum(points * normals, axis=1) > 0)


@pytest.mark.parametrize("kwargs", [{}, {"antipodal": True}])
def test_seeded_determinism(box, kwargs):
    a = sample_surface_contacts(box, 200, seed=42, **kwargs)
    b = sample_surface_contacts(box, 200, seed=42, **kwargs)
    c = sample_surface_contacts(box, 200, seed=43, **kwargs)
    d = sample_surface_contacts(box, 200, seed=np.random.default_rng(42), **kwargs)
    for x, y, z in zip(a, b, d, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)
    assert not np.array_equal(a[0], c[0])


def test_mu_e_weighting_moves_samples_away_from_edges(box):
    a = 0.02
    half = EXTENTS / 2
    area, _, _ = sample_surface_contacts(box, 3000, seed=5)
    kwargs = {"fingertip": "sphere:0.04", "patch_radius": a, "mu0": 0.5}
    weighted, normals, face = sample_surface_contacts(box, 3000, seed=5, weight="mu_e", **kwargs)
    near_area = np.mean(distance_to_nearest_edge(area, half) < a)
    near_weighted = np.mean(distance_to_nearest_edge(weighted, half) < a)
    assert near_weighted < 0.6 * near_area, (near_area, near_weighted)
    assert weighted.shape == (3000, 3)
    np.testing.assert_array_equal(normals, outward_face_normals(box)[face])
    repeat = sample_surface_contacts(box, 3000, seed=5, weight="mu_e", **kwargs)
    np.testing.assert_array_equal(repeat[0], weighted)


def test_antipodal_pairs(box):
    for mesh in (box, trimesh.creation.icosphere(subdivisions=3)):
        points, normals, face = sample_surface_contacts(mesh, 100, seed=9, antipodal=True)
        assert points.shape == (100, 3)
        n_a, n_b = normals[0::2], normals[1::2]
        cos_tol = math.cos(math.radians(10))
        assert np.all(np.sum(n_a * n_b, axis=1) <= -cos_tol)
        chord = points[1::2] - points[0::2]
        chord /= np.linalg.norm(chord, axis=1, keepdims=True)
        assert np.all(np.sum(chord * -n_a, axis=1) >= cos_tol)
        np.testing.assert_array_equal(normals, outward_face_normals(mesh)[face])
    # a box: the partner lies on the opposite face, straight through
    points, normals, _ = sample_surface_contacts(box, 40, seed=2, antipodal=True)
    np.testing.assert_allclose(normals[0::2], -normals[1::2], atol=1e-12)
    np.testing.assert_allclose(
        np.abs(np.sum((points[1::2] - points[0::2]) * normals[0::2], axis=1)),
        EXTENTS[np.argmax(np.abs(normals[0::2]), axis=1)],
        rtol=1e-9,
    )


def test_no_antipodal_pairs_on_a_tetrahedron():
    tetra = trimesh.Trimesh(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    )
    assert tetra.is_watertight and tetra.volume > 0
    with pytest.raises(ValueError, match="found only 0 of 1 antipodal pairs"):
        sample_surface_contacts(tetra, 2, seed=0, antipodal=True)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"count": -1}, "count"),
        ({"count": 2.5}, "count"),
        ({"count": 3, "antipodal": True}, "count: must be even"),
        ({"seed": -1}, "seed"),
        ({"seed": "x"}, "seed"),
        ({"weight": "curvature"}, "weight: unknown 'curvature'"),
        ({"weight": "mu_e"}, "needs fingertip, patch_radius, mu0"),
        ({"weight": "mu_e", "fingertip": "pad", "patch_radius": 0.01, "mu0": 0.0}, "mu0"),
        ({"weight": "mu_e", "fingertip": "pad", "patch_radius": -1, "mu0": 0.5}, "patch_radius"),
        ({"weight": "mu_e", "fingertip": "cone", "patch_radius": 0.01, "mu0": 0.5}, "fingertip"),
        ({"antipodal": True, "antipodal_angle": 2.0}, "antipodal_angle"),
    ],
)
def test_bad_arguments(box, kwargs, match):
    args = {"count": 10, "seed": 0, **kwargs}
    count = args.pop("count")
    with pytest.raises(ValueError, match=match):
        sample_surface_contacts(box, count, **args)


def test_antipodal_sets_on_a_thin_plate_keep_the_fingertips_apart(tmp_path, monkeypatch):
    """A dense pool on a thin plate (20 x 4 x 1.2 cm): the 64 pool points nearest an antipode
    lie within about a centimetre of it, on both faces; the sampler then looks further out
    (up to the hand's spread) so that the two non-opposing fingertips keep the distance the
    hand allows between them (1.8 cm for the three-finger hand). Nearly every antipode asked
    for gives a set (180 of 288 did when only the nearest 64 were looked at), and over 90% of
    all sets are ones the hand can take (69% then)."""
    from planner.geometry.mesh import load_mesh
    from planner.hands.description import load_hand
    from planner.object_model import prepare_object
    from planner.search import (
        UNIFORM_FRACTION,
        hand_geometry,
        reachable_distances,
        sample_contact_sets,
    )

    monkeypatch.setenv("GRASP_PLANNER_CACHE", str(tmp_path))
    path = tmp_path / "plate.stl"
    trimesh.creation.box(extents=(0.2, 0.04, 0.012)).export(path)
    model = prepare_object(load_mesh(str(path)), pool_size=1024, seed=0)
    geometry = hand_geometry(load_hand("three-finger"))
    sets = sample_contact_sets(model, geometry, 384, np.ones(len(model)), np.random.default_rng(0))
    anti = sets[np.any(sets[:, 0] != sets[:, 1], axis=1)]  # two assignments: antipodal sets
    others = list(geometry.others)
    gap = np.linalg.norm(
        model.points[anti[:, 0, others[0]]] - model.points[anti[:, 0, others[1]]], axis=1
    )
    asked = 384 - round(UNIFORM_FRACTION * 384)  # the others are uniform sets
    assert len(anti) >= 0.95 * asked
    assert np.all(gap >= geometry.lower[others[0], others[1]])
    idx = sets[:, 0]
    assert reachable_distances(geometry, model.points[idx], model.normals[idx]).mean() > 0.9
