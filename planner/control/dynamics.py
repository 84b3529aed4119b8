r"""Finger dynamics (4.1-1), (4.1-2) by Lagrange, and the planar object (4.0-5), (4.2-4).

The hand's kinetic and potential energy are built symbolically in CasADi from the chain's
forward kinematics and each link's inertial data (:class:`planner.hands.model.Inertial`):

.. math:: T = \sum_j \tfrac12 m_j |\dot p_j|^2 + \tfrac12 \omega_j^T R_j I_j R_j^T \omega_j,
          \quad V = -\sum_j m_j\, g \cdot p_j,

then :math:`M(\theta) = \partial^2 T / \partial\dot\theta^2` and
:math:`N(\theta,\dot\theta) = \frac{\partial^2 T}{\partial\dot\theta\,\partial\theta}\dot\theta
- \partial T/\partial\theta + \partial V/\partial\theta`, so that (4.1-3) reads
:math:`M\ddot\theta + N = \tau - J_h^T x`.

docs/errata.md, erratum 9: (4.2-2) is the two-link mass matrix in *absolute* link angles
:math:`(\phi_1, \phi_2) = (\theta_1, \theta_1 + \theta_2)`; the hand's joint variables are
*relative*, where :math:`M_{rel} = T^T M_{abs} T`, :math:`T = [[1, 0], [1, 1]]` (see
:func:`two_link_closed_form`). (4.2-3) prints :math:`\dot\theta_2^2` in both rows: in absolute
angles the rows are :math:`-m_2 l_1 h_2 \dot\phi_2^2 \sin(\phi_2-\phi_1)` and
:math:`+m_2 l_1 h_2 \dot\phi_1^2 \sin(\phi_2-\phi_1)`; its gravity terms use sines (angles from
the vertical), ours use cosines (angles from the palm's x axis, gravity along -y).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner.errors import InputError
from planner.hands.description import load_hand
from planner.hands.kinematics import finger_columns, forward_kinematics, joint_frames
from planner.hands.model import Finger, Hand, Inertial

__all__ = [
    "HandDynamics",
    "NumpyHandModel",
    "hand_dynamics",
    "object_bias",
    "object_mass_matrix",
    "two_link_closed_form",
]

GRAVITY = 9.81


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _gravity_vector(gravity: float | np.ndarray) -> np.ndarray:
    """A scalar g means g along -y (the planar hand's vertical); else a (3,) vector."""
    g = np.asarray(gravity, dtype=float)
    if g.ndim == 0:
        return np.array([0.0, -float(g), 0.0])
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise InputError(f"gravity: expected a number or a finite (3,) vector, got {g.shape}")
    return g


def _finger_energy(finger: Finger, q: Any, qd: Any, g: np.ndarray) -> tuple[Any, Any, Any]:
    """Kinetic and potential energy (CasADi SX) of one finger and its tip point (3,), from its
    variables ``q``, ``qd`` (n_i SX, ``finger_columns``: a leader on another finger moves
    this finger's coupled joints, so its rate enters this finger's energy too)."""
    T: Any = 0  # CasADi SX once a link adds to it
    V: Any = 0
    links = {-1: (ca.SX.eye(3), ca.SX.zeros(3))}
    for index, (joint, column) in enumerate(
        zip(finger.all_joints, finger.all_columns, strict=True)
    ):
        # the chain's joints follow each other; a branch joint starts from its parent's frame
        R, p = links[index - 1 if joint.parent is None else joint.parent]
        p = p + ca.mtimes(R, ca.DM(joint.origin[:3, 3]))
        R = ca.mtimes(R, ca.DM(joint.origin[:3, :3]))
        axis = np.asarray(joint.axis, dtype=float)
        if column is not None:  # a coupled joint moves by multiplier * q + offset (Mimic)
            col, a, b = column
            value = q[col] if (a, b) == (1.0, 0.0) else a * q[col] + b
            if joint.type == "revolute":
                K = ca.DM(_skew(axis))
                R = ca.mtimes(R, ca.DM.eye(3) + ca.sin(value) * K + (1 - ca.cos(value)) * (K @ K))
            else:
                p = p + ca.mtimes(R, ca.DM(axis)) * value
        links[index] = (R, p)
    for inertial in finger.inertials:
        R, p = links[inertial.joint]
        p_c = p + ca.mtimes(R, ca.DM(inertial.com))
        v_c = ca.jtimes(p_c, q, qd)
        W = ca.mtimes(ca.reshape(ca.jtimes(ca.vec(R), q, qd), 3, 3), R.T)
        w = ca.vertcat(W[2, 1], W[0, 2], W[1, 0])
        I_w = ca.mtimes(ca.mtimes(R, ca.DM(inertial.inertia)), R.T)
        T = T + 0.5 * inertial.mass * ca.dot(v_c, v_c) + 0.5 * ca.dot(w, ca.mtimes(I_w, w))
        V = V - inertial.mass * ca.dot(ca.DM(g), p_c)
    R, p = links[len(finger.joints) - 1]
    return T, V, p + ca.mtimes(R, ca.DM(finger.tip[:3, 3]))


@dataclass(frozen=True)
class HandDynamics:
    r"""Compiled CasADi model of a hand's fingers.

    ``terms(theta, theta_dot)`` returns, in one call, ``M`` (m, m) and ``N`` (m,) of (4.1-2),
    the fingertip points ``p`` (d k,), their Jacobian ``J`` (d k, m) (the hand Jacobian of
    point contacts in palm coordinates) and :math:`\dot J \dot\theta` (d k,), d = 2 for planar
    hands else 3. ``energy(theta, theta_dot)`` is (T, V).
    """

    hand: Hand
    dim: int
    terms_fn: ca.Function
    energy_fn: ca.Function

    def terms(self, theta: np.ndarray, theta_dot: np.ndarray) -> tuple[np.ndarray, ...]:
        """(M, N, p, J, J-dot theta-dot) at (theta, theta-dot), numpy arrays."""
        out = self.terms_fn(theta, theta_dot)
        M, N, p, J, Jd = (np.asarray(o) for o in out)
        return M, N.ravel(), p.ravel(), J, Jd.ravel()

    def mass_matrix(self, theta: np.ndarray) -> np.ndarray:
        """M(theta) of (4.1-2), shape (m, m)."""
        return self.terms(theta, np.zeros(self.hand.dof))[0]

    def bias(self, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        """N(theta, theta-dot) of (4.1-2): Coriolis, centrifugal and gravity, shape (m,)."""
        return self.terms(theta, theta_dot)[1]

    def energy(self, theta: np.ndarray, theta_dot: np.ndarray) -> float:
        """Total mechanical energy T + V of the fingers."""
        T, V = self.energy_fn(theta, theta_dot)
        return float(T) + float(V)


def hand_dynamics(
    hand: str | Hand = "planar-two-finger", gravity: float | np.ndarray = GRAVITY
) -> HandDynamics:
    """Derive (4.1-1), (4.1-2) for ``hand`` by Lagrange in CasADi and compile them.

    Parameters
    ----------
    hand : str or Hand
        A hand reference for :func:`planner.hands.description.load_hand`.
    gravity : float or array_like, shape (3,)
        g along -y of the palm (a number, default 9.81; 0 for none) or the gravity vector.

    Returns
    -------
    HandDynamics
    """
    hand = load_hand(hand)
    g = _gravity_vector(gravity)
    if any(not f.inertials for f in hand.fingers):
        raise InputError(f"hand {hand.name!r}: every finger needs link inertial data")
    q, qd = ca.SX.sym("theta", hand.dof), ca.SX.sym("theta_dot", hand.dof)
    dim = 2 if hand.planar else 3
    T, V, tips = 0, 0, []
    for finger, cols in zip(hand.fingers, finger_columns(hand), strict=True):
        T_i, V_i, p_i = _finger_energy(finger, q[cols], qd[cols], g)
        T, V = T + T_i, V + V_i
        tips.append(p_i[:dim])
    p = ca.vertcat(*tips)
    M = ca.hessian(T, qd)[0]
    N = ca.jtimes(ca.gradient(T, qd), q, qd) - ca.gradient(T, q) + ca.gradient(V, q)
    J = ca.jacobian(p, q)
    Jd = ca.jtimes(ca.mtimes(J, qd), q, qd)
    terms = ca.Function("hand_terms", [q, qd], [M, N, p, J, Jd])
    energy = ca.Function("hand_energy", [q, qd], [T, V])
    return HandDynamics(hand, dim, terms, energy)


class NumpyHandModel:
    r"""An independent numpy model: the Lagrangian from
    :func:`planner.hands.kinematics.joint_frames` and M, N by finite differences of it (no
    CasADi). For tests and as a benchmark baseline.

    :math:`M_{ij}` by polarisation of the quadratic form T (velocities by central differences of
    the link poses), :math:`N = \dot M \dot\theta - \tfrac12 \partial_\theta(\dot\theta^T M
    \dot\theta) + \partial_\theta V`, all derivatives central differences.
    """

    def __init__(
        self,
        hand: str | Hand = "planar-two-finger",
        gravity: float | np.ndarray = GRAVITY,
        h: float = 1e-5,
    ) -> None:
        self.hand, self.g, self.h = load_hand(hand), _gravity_vector(gravity), h
        self.m = self.hand.dof

    def _links(self, q: np.ndarray) -> list[tuple[np.ndarray, Inertial]]:
        frames = joint_frames(self.hand, q)
        return [
            (F[inertial.joint], inertial)
            for F, finger in zip(frames, self.hand.fingers, strict=True)
            for inertial in finger.inertials
        ]

    def kinetic(self, q: np.ndarray, qd: np.ndarray) -> float:
        """T(q, q-dot) from central differences of the link poses along q-dot."""
        h = 1e-6
        T = 0.0
        for (Xp, inertial), (Xm, _) in zip(
            self._links(q + h * qd), self._links(q - h * qd), strict=True
        ):
            X = 0.5 * (Xp + Xm)
            com = inertial.com
            v = (Xp[:3, :3] @ com + Xp[:3, 3] - Xm[:3, :3] @ com - Xm[:3, 3]) / (2 * h)
            W = (Xp[:3, :3] - Xm[:3, :3]) / (2 * h) @ X[:3, :3].T
            w = np.array([W[2, 1], W[0, 2], W[1, 0]])
            I_w = X[:3, :3] @ inertial.inertia @ X[:3, :3].T
            T += 0.5 * inertial.mass * v @ v + 0.5 * w @ I_w @ w
        return T

    def potential(self, q: np.ndarray) -> float:
        """V(q) = -sum m_j g . p_j."""
        return -sum(i.mass * self.g @ (X[:3, :3] @ i.com + X[:3, 3]) for X, i in self._links(q))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) by polarisation of T, shape (m, m)."""
        E = np.eye(self.m)
        d = np.array([self.kinetic(q, e) for e in E])
        M = np.diag(2.0 * d)
        for i in range(self.m):
            for j in range(i + 1, self.m):
                M[i, j] = M[j, i] = self.kinetic(q, E[i] + E[j]) - d[i] - d[j]
        return M

    def tip_points(self, q: np.ndarray) -> np.ndarray:
        """Fingertip points (d k,) by :func:`planner.hands.kinematics.forward_kinematics`."""
        dim = 2 if self.hand.planar else 3
        return forward_kinematics(self.hand, q)[:, :dim, 3].ravel()

    def tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        """d p / d q (d k, m) by central differences."""
        h = 1e-6
        cols = [self.tip_points(q + h * e) - self.tip_points(q - h * e) for e in np.eye(self.m)]
        return np.stack(cols, axis=1) / (2 * h)

    def terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, ...]:
        """(M, N, p, J, J-dot q-dot) as :meth:`HandDynamics.terms`, by finite differences."""
        h = self.h
        Jd = (self.tip_jacobian(q + h * qd) - self.tip_jacobian(q - h * qd)) / (2 * h) @ qd
        M, N = self.mass_matrix(q), self.bias(q, qd)
        return M, N, self.tip_points(q), self.tip_jacobian(q), Jd

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """N(q, q-dot) of (4.1-2) by central differences, shape (m,)."""
        h = self.h
        Mdot = (self.mass_matrix(q + h * qd) - self.mass_matrix(q - h * qd)) / (2 * h)
        dT, dV = np.zeros(self.m), np.zeros(self.m)
        for i, e in enumerate(np.eye(self.m)):
            Qp, Qm = (qd @ self.mass_matrix(q + s * h * e) @ qd for s in (1, -1))
            dT[i] = 0.25 * (Qp - Qm) / h
            dV[i] = (self.potential(q + h * e) - self.potential(q - h * e)) / (2 * h)
        return Mdot @ qd - dT + dV


def two_link_closed_form(
    theta: np.ndarray,
    theta_dot: np.ndarray,
    m: tuple[float, float] = (1.0, 1.0),
    l1: float = 1.0,
    h: tuple[float, float] = (0.5, 0.5),
    d: tuple[float, float] = (12**-0.5, 12**-0.5),
    g: float = GRAVITY,
) -> tuple[np.ndarray, np.ndarray]:
    r"""M and N of a planar two-link finger in *relative* joint angles, gravity along -y.

    With :math:`I_j = m_j d_j^2` and :math:`c_2 = \cos\theta_2`:
    :math:`M_{11} = m_1(h_1^2 + d_1^2) + m_2(l_1^2 + h_2^2 + d_2^2 + 2 l_1 h_2 c_2)`,
    :math:`M_{12} = m_2(h_2^2 + d_2^2 + l_1 h_2 c_2)`, :math:`M_{22} = m_2(h_2^2 + d_2^2)`;
    :math:`N_1 = -m_2 l_1 h_2 s_2(2\dot\theta_1\dot\theta_2 + \dot\theta_2^2) + g((m_1 h_1 +
    m_2 l_1)\cos\theta_1 + m_2 h_2\cos(\theta_1+\theta_2))`,
    :math:`N_2 = m_2 l_1 h_2 s_2 \dot\theta_1^2 + g m_2 h_2 \cos(\theta_1+\theta_2)`.
    (4.2-2) is :math:`T^{-T} M T^{-1}` of this M (absolute angles), see the module notes.

    Returns
    -------
    M : ndarray, shape (2, 2)
    N : ndarray, shape (2,)
    """
    (m1, m2), (h1, h2), (d1, d2) = m, h, d
    t1, t2 = theta
    w1, w2 = theta_dot
    c2, s2 = np.cos(t2), np.sin(t2)
    k = m2 * l1 * h2
    M22 = m2 * (h2**2 + d2**2)
    M12 = M22 + k * c2
    M11 = m1 * (h1**2 + d1**2) + m2 * l1**2 + M22 + 2 * k * c2
    N1 = -k * s2 * (2 * w1 * w2 + w2**2)
    N1 += g * ((m1 * h1 + m2 * l1) * np.cos(t1) + m2 * h2 * np.cos(t1 + t2))
    N2 = k * s2 * w1**2 + g * m2 * h2 * np.cos(t1 + t2)
    return np.array([[M11, M12], [M12, M22]]), np.array([N1, N2])


def object_mass_matrix(mass: float, inertia: float) -> np.ndarray:
    """The planar object's mass matrix diag(m, m, I) of (4.2-4), shape (3, 3)."""
    if not (mass > 0 and inertia > 0):
        raise InputError(f"object mass and inertia must be positive, got {mass}, {inertia}")
    return np.diag([mass, mass, inertia])


def object_bias(mass: float, gravity: float = GRAVITY) -> np.ndarray:
    r"""The planar object's velocity and gravity terms of (4.0-5), shape (3,).

    With the twist in palm coordinates (velocity of the centre of mass and
    :math:`\dot\alpha`), the products :math:`\omega \times m v`, :math:`\omega \times I\omega`
    of the body-frame form vanish and only the weight remains: :math:`M_o a + b = G x`,
    :math:`b = (0, m g, 0)`.
    """
    return np.array([0.0, mass * gravity, 0.0])
