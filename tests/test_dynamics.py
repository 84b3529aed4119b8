"""Finger dynamics (4.1-1), (4.1-2) by Lagrange, and the planar object (4.0-5), (4.2-4)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from planner.control.dynamics import (
    NumpyHandModel,
    hand_dynamics,
    object_bias,
    object_mass_matrix,
    two_link_closed_form,
)

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def dyn():
    return hand_dynamics("planar-two-finger")


def test_mass_matrix_symmetric_positive_definite(dyn):
    for theta in RNG.uniform(-np.pi, np.pi, (20, 4)):
        M = dyn.mass_matrix(theta)
        assert np.allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 1e-3


def test_energy_conserved_without_torque_or_gravity():
    free = hand_dynamics("planar-two-finger", gravity=0.0)

    def rhs(t, s):
        M, N = free.terms(s[:4], s[4:])[:2]
        return np.concatenate([s[4:], np.linalg.solve(M, -N)])

    s0 = np.array([0.5, 2.0, 2.6, 2.0, 1.5, -2.0, 1.0, 3.0])
    sol = solve_ivp(rhs, (0.0, 3.0), s0, method="DOP853", rtol=1e-11, atol=1e-12)
    E = np.array([free.energy(s[:4], s[4:]) for s in sol.y.T])
    assert np.max(np.abs(E - E[0])) / abs(E[0]) < 1e-8


def test_gravity_enters_as_potential(dyn):
    theta = np.array([0.3, 1.0, 2.0, 0.5])
    N0 = hand_dynamics("planar-two-finger", gravity=0.0).bias(theta, np.zeros(4))
    assert np.allclose(N0, 0.0)
    assert not np.allclose(dyn.bias(theta, np.zeros(4)), 0.0)


def test_matches_finite_difference_euler_lagrange(dyn):
    fd = NumpyHandModel("planar-two-finger")
    for _ in range(3):
        theta, theta_dot = RNG.uniform(-np.pi, np.pi, 4), RNG.uniform(-2, 2, 4)
        M, N = dyn.terms(theta, theta_dot)[:2]
        assert np.allclose(fd.mass_matrix(theta), M, atol=1e-7)
        assert np.allclose(fd.bias(theta, theta_dot), N, atol=1e-4)


def test_two_link_closed_form_and_paper_absolute_angles(dyn):
    """Finger 1 against the closed form; (4.2-2) is the same M in absolute angles."""
    for _ in range(5):
        theta, theta_dot = RNG.uniform(-np.pi, np.pi, 4), RNG.uniform(-2, 2, 4)
        M, N = dyn.terms(theta, theta_dot)[:2]
        Mc, Nc = two_link_closed_form(theta[:2], theta_dot[:2])
        assert np.allclose(M[:2, :2], Mc, atol=1e-12)
        assert np.allclose(N[:2], Nc, atol=1e-12)
        # (4.2-2): m1 h1^2 + m1 d1^2 + m2 l1^2, m2 l1 h2 C(phi2 - phi1), m2 (h2^2 + d2^2)
        c = np.cos(theta[1])
        M_abs = np.array([[0.25 + 1 / 12 + 1.0, 0.5 * c], [0.5 * c, 0.25 + 1 / 12]])
        T = np.array([[1.0, 0.0], [1.0, 1.0]])  # (phi1, phi2) = T (theta1, theta2)
        assert np.allclose(T.T @ M_abs @ T, Mc, atol=1e-12)


def test_paper_4_2_3_misprint_differs():
    """In absolute angles N_abs = T^-T N_rel. Its rows are -m2 l1 h2 phi2-dot^2 S(phi2 - phi1)
    and +m2 l1 h2 phi1-dot^2 S(phi2 - phi1); (4.2-3) prints phi2-dot^2 in both rows."""
    theta, w = np.array([0.4, 1.1]), 2.0
    _, N_rel = two_link_closed_form(theta, np.array([0.0, w]), g=0.0)  # phi-dot = (0, w)
    T = np.array([[1.0, 0.0], [1.0, 1.0]])
    N_abs = np.linalg.solve(T.T, N_rel)
    k = 1.0 * 1.0 * 0.5  # m2 l1 h2
    assert np.isclose(N_abs[0], -k * w**2 * np.sin(theta[1]))
    assert np.isclose(N_abs[1], 0.0, atol=1e-12)
    assert abs(k * w**2 * np.sin(theta[1])) > 1.0  # the printed row 2 is far from it


def test_object_model_and_bad_inputs():
    assert np.allclose(object_mass_matrix(2.0, 0.5), np.diag([2.0, 2.0, 0.5]))
    assert np.allclose(object_bias(2.0, 10.0), [0.0, 20.0, 0.0])
    with pytest.raises(ValueError, match="positive"):
        object_mass_matrix(-1.0, 0.5)
    with pytest.raises(ValueError, match="gravity"):
        hand_dynamics("planar-two-finger", gravity=[0.0, 1.0])


def test_numpy_model_terms_match(dyn):
    theta, theta_dot = np.array([0.4, 2.0, 2.7, 2.0]), np.array([0.5, -1.0, 0.3, 0.8])
    numeric, symbolic = NumpyHandModel().terms(theta, theta_dot), dyn.terms(theta, theta_dot)
    for a, b in zip(numeric, symbolic, strict=True):
        assert np.allclose(a, b, atol=1e-4)
