"""Section 2.2: grasp map (2.2-4), hand Jacobian (2.2-10), relations (2.2-11)-(2.2-16),
stability and manipulability (Prop. 2.4), force closure (Cor. 2-5)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from planner.contacts import contact_frames
from planner.grasp import (
    contact_jacobian,
    contact_velocities,
    force_closure,
    grasp_map,
    hand_jacobian,
    internal_force_basis,
    is_manipulable,
    is_stable,
    joint_torques,
    joint_velocities,
    object_wrench,
    primitive_contact_forces,
)
from planner.reproduce.figure11 import example_3_8_grasp_map
from planner.transforms import skew
from planner.wrench_space import epsilon_l1
from tests.conftest import random_rotation


def sphere_contacts(rng, k, radius=1.0):
    p = rng.normal(size=(k, 3))
    p *= radius / np.linalg.norm(p, axis=1, keepdims=True)
    return p, contact_frames(-p)


def test_grasp_map_of_example_3_8_is_3_1_7():
    r = 1.0
    paper = np.array([[-1, 0, 1, 0], [0, -1, 0, 1], [0, -r, 0, -r]], dtype=float)
    assert np.array_equal(example_3_8_grasp_map(r), paper)
    assert np.allclose(example_3_8_grasp_map(2.0)[2], [0, -2, 0, -2])


def test_grasp_map_columns_are_force_and_moment_of_each_contact(rng):
    p, R = sphere_contacts(rng, 3)
    com = np.array([0.1, -0.2, 0.05])
    G = grasp_map(p, R, "soft", com)
    x = rng.normal(size=12)
    expected = np.zeros(6)
    for i in range(3):
        n, tx, ty, tau = x[4 * i : 4 * i + 4]
        f = R[i] @ np.array([tx, ty, n])  # normal along the frame's z axis
        expected += np.concatenate([f, np.cross(p[i] - com, f) + tau * R[i][:, 2]])
    assert np.allclose(object_wrench(G, x), expected)


def test_contact_velocities_are_the_body_point_velocities_2_2_8(rng):
    """G^T (v, w) = R^T (v + w x p): the velocity of the object's material point at each
    contact, in contact coordinates (normal, x, y) -- an independent kinematic computation."""
    p, R = sphere_contacts(rng, 4)
    G = grasp_map(p, R, "pcwf")
    twist = rng.normal(size=6)
    lam = contact_velocities(G, twist).reshape(4, 3)
    for i in range(4):
        velocity = R[i].T @ (twist[:3] + np.cross(twist[3:], p[i]))
        assert np.allclose(lam[i], velocity[[2, 0, 1]])


@settings(max_examples=50)
@given(
    arrays(float, 9, elements=st.floats(-5, 5)),
    arrays(float, 6, elements=st.floats(-5, 5)),
    st.integers(0, 2**32 - 1),
)
def test_duality_of_force_and_velocity_relations(x, twist, seed):
    """x . (G^T xi) = (G x) . xi: the power at the contacts equals the power on the body."""
    p, R = sphere_contacts(np.random.default_rng(seed), 3)
    G = grasp_map(p, R, "pcwf")
    assert np.isclose(x @ contact_velocities(G, twist), object_wrench(G, x) @ twist, atol=1e-9)


def test_grasp_map_under_a_rigid_motion_of_the_object_frame(rng):
    """Moving the object frame rotates G's rows by diag(R, R): singular values, closure
    and epsilon are invariant."""
    p, R_OC = sphere_contacts(rng, 3)
    com = rng.normal(size=3) * 0.1
    G = grasp_map(p, R_OC, "pcwf", com)
    Rm, t = random_rotation(rng), rng.normal(size=3)
    G2 = grasp_map(p @ Rm.T + t, Rm @ R_OC, "pcwf", Rm @ com + t)
    block = np.kron(np.eye(2), Rm)
    assert np.allclose(G2, block @ G)
    assert np.allclose(np.linalg.svd(G2, compute_uv=False), np.linalg.svd(G, compute_uv=False))
    F = primitive_contact_forces(3, "pcwf", 0.6)
    a, b = force_closure(G, F), force_closure(G2, F)
    assert a.closure == b.closure and np.isclose(a.margin, b.margin, atol=1e-7)
    assert np.isclose(epsilon_l1(G @ F), epsilon_l1(G2 @ F), atol=1e-9)


def test_grasp_map_batches_like_single_grasps(rng):
    p = rng.normal(size=(5, 3, 3))
    R = contact_frames(-p)
    G = grasp_map(p, R, "soft")
    assert G.shape == (5, 6, 12)
    for i in range(5):
        assert np.allclose(G[i], grasp_map(p[i], R[i], "soft"))


def test_internal_forces_are_the_null_space_of_G(rng):
    p, R = sphere_contacts(rng, 3)
    G = grasp_map(p, R, "pcwf")
    N = internal_force_basis(G)
    assert N.shape == (9, 3)
    assert np.allclose(G @ N, 0, atol=1e-12)
    assert np.allclose(N.T @ N, np.eye(3))


def test_hand_jacobian_is_block_diagonal_B_transpose_J(rng):
    J1, J2 = rng.normal(size=(6, 3)), rng.normal(size=(6, 4))
    J_h = hand_jacobian([J1, J2], "pcwf")
    assert J_h.shape == (6, 7)
    assert np.allclose(J_h[:3, :3], J1[[2, 0, 1]]) and np.allclose(J_h[3:, 3:], J2[[2, 0, 1]])
    assert np.allclose(J_h[:3, 3:], 0) and np.allclose(J_h[3:, :3], 0)
    assert np.allclose(hand_jacobian([J1], "soft")[3], J1[5])
    with pytest.raises(ValueError, match=r"J_contact\[1\]: expected shape \(\.\.\., 6, m_i\)"):
        hand_jacobian([J1, J2[:3]], "pcwf")
    with pytest.raises(ValueError, match="at least one"):
        hand_jacobian([], "pcwf")


def test_contact_jacobian_rotates_both_halves_2_2_7(rng):
    J_bar, R = rng.normal(size=(6, 3)), random_rotation(rng)
    J = contact_jacobian(J_bar, R)
    assert np.allclose(J, np.kron(np.eye(2), R) @ J_bar)
    Jp = contact_jacobian(J_bar[[0, 1, 5]], R[:2, :2] / np.linalg.norm(R[:2, 0]))
    assert Jp.shape == (3, 3) and np.allclose(Jp[2], J_bar[5])


def test_joint_torques_and_velocities_2_2_11_2_2_14(rng):
    p, R = sphere_contacts(rng, 3)
    G = grasp_map(p, R, "pcwf")
    J_h = rng.normal(size=(9, 9))
    twist = rng.normal(size=6)
    theta_dot = joint_velocities(J_h, G, twist)
    assert np.allclose(J_h @ theta_dot, G.T @ twist)
    x = rng.normal(size=9)
    assert np.isclose(joint_torques(J_h, x) @ theta_dot, object_wrench(G, x) @ twist)
    with pytest.raises(ValueError, match="outside the range of J_h"):
        joint_velocities(J_h[:, :2] @ rng.normal(size=(2, 9)), G, twist)


def test_stability_and_manipulability_batched(rng):
    p, R = sphere_contacts(rng, 2)
    G2 = grasp_map(p, R, "pcwf")  # two point contacts: the spin about their line is free
    p3, R3 = sphere_contacts(rng, 3)
    G3 = grasp_map(p3, R3, "pcwf")
    assert not is_stable(G2) and is_stable(G3)
    stack = np.stack([G3, G3])
    J = np.stack([rng.normal(size=(9, 9)), rng.normal(size=(9, 5)) @ rng.normal(size=(5, 9))])
    assert list(is_manipulable(stack, J)) == [True, False]
    assert list(is_stable(stack)) == [True, True]


def test_force_closure_agrees_with_epsilon_on_random_grasps(rng):
    """Two independent methods: the LP margin and the origin inside the qhull hull."""
    results = []
    for _ in range(60):
        k = rng.integers(2, 5)
        p = rng.normal(size=(k, 3))
        n = -p + rng.normal(size=(k, 3)) * 0.7
        G = grasp_map(p, contact_frames(n), "pcwf")
        F = primitive_contact_forces(k, "pcwf", 0.5)
        fc = force_closure(G, F)
        eps = float(epsilon_l1(G @ F))
        assert fc.closure == (eps > 0), (fc, eps)  # round-off on a facet through 0 is 0
        if fc.internal_force is not None:
            assert np.allclose(G @ fc.internal_force, 0, atol=1e-8)
        results.append(fc.closure)
    assert 5 < sum(results) < 55  # the sample exercises both answers


def test_force_closure_known_cases():
    ang = 2 * np.pi * np.arange(3) / 3
    p = np.stack([np.cos(ang), np.sin(ang), np.zeros(3)], -1)
    G = grasp_map(p, contact_frames(-p), "pcwf")
    fc = force_closure(G, primitive_contact_forces(3, "pcwf", 0.5))
    # by symmetry the uniform mix of all primitive forces is internal: margin exactly 1
    assert fc.closure and np.isclose(fc.margin, 1.0)
    antipodal = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    G2 = grasp_map(antipodal, contact_frames(-antipodal), "pcwf")
    assert not force_closure(G2, primitive_contact_forces(2, "pcwf", 0.5)).closure
    G2s = grasp_map(antipodal, contact_frames(-antipodal), "soft")
    assert force_closure(G2s, primitive_contact_forces(2, "soft", 0.5, 0.01)).closure
    assert not force_closure(G2s, primitive_contact_forces(2, "soft", 0.5, 0.0)).closure
    G3 = grasp_map(p, contact_frames(-p), "frictionless")
    assert not force_closure(G3, primitive_contact_forces(3, "frictionless")).closure
    planar = np.array([[1.0, 0], [-1.0, 0]])
    Gp = grasp_map(planar, contact_frames(-planar), "pcwf")
    assert force_closure(Gp, primitive_contact_forces(2, "pcwf", 0.3, planar=True)).closure
    assert not force_closure(Gp, primitive_contact_forces(2, "pcwf", 0.0, planar=True)).closure


def test_force_closure_infeasible_and_bad_shapes():
    one = np.array([[1.0, 0]])
    G = grasp_map(one, contact_frames(-one), "frictionless")
    fc = force_closure(G, primitive_contact_forces(1, "frictionless", planar=True))
    assert not fc.closure and fc.margin == -np.inf and fc.internal_force is None
    with pytest.raises(ValueError, match="do not chain"):
        force_closure(np.eye(3), np.eye(4))


def test_skew_moment_row_of_planar_map_matches_spatial():
    """The planar grasp map is the spatial one restricted to (f_x, f_y, m_z) rows and the
    in-plane columns."""
    p2 = np.array([[0.3, 1.0], [-1.0, 0.2]])
    n2 = -p2
    Gp = grasp_map(p2, contact_frames(n2), "pcwf")
    for i in range(2):
        n = n2[i] / np.linalg.norm(n2[i])
        t = np.array([-n[1], n[0]])
        f = np.concatenate([n, [0]]), np.concatenate([t, [0]])
        lever = skew(np.concatenate([p2[i], [0]]))
        for j in range(2):
            assert np.allclose(Gp[:, 2 * i + j], [*f[j][:2], (lever @ f[j])[2]])


def test_grasp_map_closed_form_on_a_sphere():
    """Six contacts at the octahedron vertices of a sphere of radius r:
    G G^T = sum_i [[I, -S(p_i)], [S(p_i), |p_i|^2 I - p_i p_i^T]] = diag(6 I, 4 r^2 I)."""
    r = 0.7
    p = r * np.vstack([np.eye(3), -np.eye(3)])
    G = grasp_map(p, contact_frames(-p), "pcwf")
    assert np.allclose(G @ G.T, np.diag([6.0] * 3 + [4 * r**2] * 3))
    s = np.linalg.svd(G, compute_uv=False)
    assert np.allclose(s, [np.sqrt(6)] * 3 + [2 * r] * 3)


def test_grasp_map_closed_form_on_a_box():
    """Contacts at the six face centres of a box with half extents (a, b, c): the moment block
    of G G^T is 2 diag(b^2 + c^2, a^2 + c^2, a^2 + b^2); with friction this is force closure,
    frictionless it is not (no contact force has a moment about the centre)."""
    a, b, c = 0.3, 0.2, 0.1
    p = np.vstack([np.diag([a, b, c]), -np.diag([a, b, c])])
    R = contact_frames(-p)
    G = grasp_map(p, R, "pcwf")
    expected = np.diag([6.0, 6, 6, 2 * (b * b + c * c), 2 * (a * a + c * c), 2 * (a * a + b * b)])
    assert np.allclose(G @ G.T, expected)
    assert force_closure(G, primitive_contact_forces(6, "pcwf", 0.3)).closure
    G0 = grasp_map(p, R, "frictionless")
    assert np.allclose(G0[3:], 0) and not is_stable(G0)
    assert not force_closure(G0, primitive_contact_forces(6, "frictionless")).closure


@pytest.mark.parametrize(
    ("p", "R", "message"),
    [
        (np.zeros((3,)), np.zeros((3, 3)), "p_OC: expected shape"),
        (np.zeros((0, 3)), np.zeros((0, 3, 3)), "k >= 1"),
        (np.zeros((2, 4)), np.zeros((2, 4, 4)), "p_OC: expected shape"),
        (np.zeros((2, 3)), np.zeros((3, 3, 3)), "R_OC: expected shape"),
        (np.zeros((2, 3)), np.zeros((2, 2, 2)), "R_OC: expected shape"),
        (np.full((1, 3), np.nan), np.eye(3)[None], "must be finite"),
    ],
)
def test_grasp_map_rejects_bad_shapes_and_values(p, R, message):
    with pytest.raises(ValueError, match=message):
        grasp_map(p, R, "pcwf")


def test_hand_jacobian_batches_like_single_postures(rng):
    J1, J2 = rng.normal(size=(5, 6, 3)), rng.normal(size=(5, 6, 2))
    J_h = hand_jacobian([J1, J2], "soft")
    assert J_h.shape == (5, 8, 5)
    for i in range(5):
        assert np.array_equal(J_h[i], hand_jacobian([J1[i], J2[i]], "soft"))
