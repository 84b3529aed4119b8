"""Section 2.2 contact models: B_i (2.2-3), frames, force domains K_i, linearised cones."""

import numpy as np
import pytest
from hypothesis import given

from planner.contacts import (
    cone_edges,
    contact_frames,
    contact_model,
    force_dimension,
    in_force_domain,
    wrench_basis,
)
from tests.conftest import vectors3


def test_soft_finger_basis_is_2_2_3_up_to_the_tangent_order():
    paper = np.array(
        [[0, 0, 1, 0], [0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]],
        dtype=float,
    )
    ours = wrench_basis("soft")
    # ours: normal, tangent x, tangent y, torsion; the paper lists y before x
    assert np.array_equal(ours[:, [0, 2, 1, 3]], paper)
    assert np.array_equal(wrench_basis("pcwf"), ours[:, :3])
    assert np.array_equal(wrench_basis("frictionless"), ours[:, :1])


@pytest.mark.parametrize(
    ("model", "spatial", "planar"), [("frictionless", 1, 1), ("pcwf", 3, 2), ("soft", 4, None)]
)
def test_force_dimensions(model, spatial, planar):
    assert force_dimension(model) == spatial
    if planar is None:
        with pytest.raises(ValueError, match="no planar form"):
            force_dimension(model, planar=True)
    else:
        assert force_dimension(model, planar=True) == planar


def test_unknown_model_lists_the_allowed_ones():
    with pytest.raises(ValueError, match="allowed: 'frictionless', 'pcwf', 'soft'"):
        contact_model("sticky")


@given(vectors3.filter(lambda n: np.linalg.norm(n) > 1e-3))
def test_frames_are_right_handed_with_z_the_inward_normal(n):
    R = contact_frames(n)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(R[:, 2], n / np.linalg.norm(n))
    assert np.allclose(contact_frames(n, inward=False)[:, 2], -n / np.linalg.norm(n))


def test_derived_tangent_is_deterministic_and_given_tangent_is_kept():
    R = contact_frames(np.array([0.0, 0.0, 1.0]))
    assert np.allclose(R[:, 0], [1, 0, 0])  # the least aligned axis, lowest index on ties
    R = contact_frames(np.array([1.0, 0, 0]), np.array([0, 0, 2.0]))
    assert np.allclose(R[:, 0], [0, 0, 1]) and np.allclose(R[:, 1], [0, -1, 0])  # y = z x x


def test_planar_frame_turns_the_normal_by_90_degrees():
    R = contact_frames(np.array([[-2.0, 0.0], [0.0, 1.0]]))
    assert np.allclose(R[0], [[-1, 0], [0, -1]])
    assert np.allclose(R[1], [[0, -1], [1, 0]])
    assert np.allclose(np.linalg.det(R), 1.0)


@pytest.mark.parametrize(
    ("normals", "tangents", "message"),
    [
        ([0.0, 0, 0], None, "normals: zero vector"),
        ([np.nan, 0, 1], None, "normals: values must be finite"),
        ([0.0, 0, 1], [0, 0.1, 1], "perpendicular"),
        ([0.0, 0, 1], [0, 0, 0], "tangents: zero vector"),
        ([0.0, 0, 1], [1, 0], "does not match"),
        ([1.0, 0, 0, 0], None, "length 2 or 3"),
        ([1.0, 0], [0, 1.0], "planar contact frames take no tangent"),
    ],
)
def test_frame_errors_name_the_field(normals, tangents, message):
    with pytest.raises(ValueError, match=message):
        contact_frames(np.array(normals), None if tangents is None else np.array(tangents))


@pytest.mark.parametrize("circumscribed", [False, True])
def test_linearised_cone_inscribed_or_circumscribed(circumscribed):
    mu, m = 0.4, 6
    F = cone_edges("pcwf", mu, edges=m, circumscribed=circumscribed)
    assert F.shape == (3, m) and np.allclose(F[0], 1.0)
    tangential = np.linalg.norm(F[1:], axis=0)
    assert np.allclose(tangential, mu / np.cos(np.pi / m) if circumscribed else mu)
    # the cone's boundary direction between two edges (the worst case) at angle pi/m
    boundary = np.array([1.0, mu * np.cos(np.pi / m), mu * np.sin(np.pi / m)])
    coeffs = np.linalg.lstsq(F[:, :2], boundary, rcond=None)[0]
    residual = np.linalg.norm(F[:, :2] @ coeffs - boundary)
    if circumscribed:
        assert residual < 1e-12 and np.all(coeffs >= 0)  # inside the polyhedral cone
    else:
        assert residual > 1e-3  # the exact cone sticks out of the inscribed one there


def test_soft_and_planar_and_frictionless_edges():
    F = cone_edges("soft", 0.5, 0.02, edges=4)
    assert F.shape == (4, 8)
    assert np.allclose(F[3], [0.02] * 4 + [-0.02] * 4)
    assert np.array_equal(cone_edges("pcwf", 0.3, planar=True), [[1, 1], [0.3, -0.3]])
    assert np.array_equal(cone_edges("frictionless", 0.9), [[1.0]])
    assert np.all(in_force_domain(F.T, "soft", 0.5, 0.02))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mu": -0.1}, "mu: must be a finite number >= 0"),
        ({"mu": np.nan}, "mu: must be a finite number >= 0"),
        ({"mu_torsion": -1}, "mu_torsion"),
        ({"edges": 2}, "edges must be an integer >= 3"),
        ({"edges": 4.5}, "edges must be an integer >= 3"),
    ],
)
def test_cone_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        cone_edges("pcwf", **{"mu": 0.5, **kwargs})


def test_force_domain_membership():
    x = np.array(
        [
            [1.0, 0.3, 0.4, 0.0],  # |x_t| = 0.5 = mu
            [1.0, 0.3, 0.41, 0.0],  # outside
            [-0.1, 0, 0, 0],  # pulling
            [1.0, 0, 0, 0.03],
        ]
    )  # torsion beyond mu_t
    assert list(in_force_domain(x, "soft", 0.5, 0.02)) == [True, False, False, False]
    assert list(in_force_domain(x[:, :3], "pcwf", 0.5)) == [True, False, False, True]
    assert list(in_force_domain(x[:, :1], "frictionless")) == [True, True, False, True]
