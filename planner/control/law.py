r"""The coordinated control law (4.1-9) and its redundant-finger form (b-1).

The law serves any hand: the model is a :class:`ControlModel` of callables. Poses are ordered (r,
phi) everywhere (docs/errata.md, erratum 7). docs/errata.md, errata 6 and 8 are applied: :math:`G^+
= G^T(GG^T)^{-1}` is a right inverse (4.0-7); the velocity-product term of (4.1-11) is :math:`J_h^T
G^+`; the feed-forward is :math:`\ddot r_d, \ddot\phi_d`; (b-7) has :math:`-K_p e_p`; "K_f" of
(4.1-19) is :math:`K_I`.

One generalisation: if :math:`G` depends on the object pose (contacts fixed on the object,
palm coordinates), differentiating (4.0-2) gives :math:`J_h\ddot\theta + \dot J_h\dot\theta =
G^T a + \dot G^T \xi`. The model's ``constraint_bias`` returns
:math:`c = \dot J_h\dot\theta - \dot G^T\xi`, which replaces :math:`\dot J_h\dot\theta` in
(4.1-9) and (b-1) (the paper's body-frame G is constant, where the two agree).

docs/errata.md, erratum 11: in (b-1) the null-space motion :math:`\ddot\theta_0` is left free. The
simple damping :math:`-M P K_0\dot\theta` is not enough: the rest of (b-1) also accelerates the null
space, and in the two 3-link-finger example the elbows flipped and joint speeds reached 15 rad/s
within 6 s. We add :math:`\tau_0 = M P w`, :math:`P = I - J_h^+ J_h`, with :math:`w = -K_0
P\dot\theta - \ddot\theta_{rest}`, where :math:`\ddot\theta_{rest}` is the joint acceleration the
model predicts under the rest of (b-1). Any :math:`\tau_0 = M P w` has :math:`J_h M^{-1}\tau_0 = J_h
P w = 0`: it drops out of (b-5), so it changes neither the object's acceleration nor the contact
forces, and (b-10), (b-11) still hold; it adds :math:`P w` to :math:`\ddot\theta`, so that
:math:`P\ddot\theta = -K_0 P\dot\theta`: the null-space velocity is damped at rate K_0 (up to the
term :math:`\dot P\dot\theta` of the moving null space).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.errors import InputError

__all__ = [
    "ControlModel",
    "Desired",
    "Gains",
    "Measured",
    "control_torque",
    "force_error",
    "internal_force",
    "right_inverse",
    "solve_constrained",
]

HADAMARD_MIN = 1e-9


def _singular(A: np.ndarray) -> bool:
    """True if the square A is numerically singular: |det A| / prod(row norms) (the Hadamard
    ratio, 1 for orthogonal rows) below HADAMARD_MIN. Cheaper than a condition number."""
    norms = np.prod(np.linalg.norm(A, axis=1))
    return not norms > 0 or abs(np.linalg.det(A)) / norms < HADAMARD_MIN


@dataclass(frozen=True)
class ControlModel:
    r"""The hand + object model as callables (shapes: m joints, n contact forces, d object dof).

    M(theta) (m, m), N(theta, theta_dot) (m,) of (4.1-2); J_h(theta) (n, m);
    constraint_bias(theta, theta_dot, pose, twist) (n,), :math:`\dot J_h\dot\theta - \dot G^T\xi`;
    G(pose) (d, n) of (4.0-6); object_mass (d, d) of (4.0-5) / (4.2-4);
    object_bias(pose, twist) (d,), the velocity products (and weight) of (4.0-5);
    U(pose) (d, d) and U_dot(pose, pose_dot) (d, d) of (4.1-5), (4.1-6) (None: identity, zero).
    """

    M: Callable[[np.ndarray], np.ndarray]
    N: Callable[[np.ndarray, np.ndarray], np.ndarray]
    J_h: Callable[[np.ndarray], np.ndarray]
    constraint_bias: Callable[..., np.ndarray]
    G: Callable[[np.ndarray], np.ndarray]
    object_mass: np.ndarray
    object_bias: Callable[[np.ndarray, np.ndarray], np.ndarray]
    U: Callable[[np.ndarray], np.ndarray] | None = None
    U_dot: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None


@dataclass(frozen=True)
class Gains:
    """K_p, K_v (d, d) of (4.1-9), K_I (n, n) acting on the null space of G, and the null-space
    damping K_0 (m, m) of the redundant law (docs/errata.md, erratum 11). Scalars mean multiples of
    the identity. All must be positive (definite)."""

    K_p: float | np.ndarray = 25.0
    K_v: float | np.ndarray = 10.0
    K_I: float | np.ndarray = 5.0
    K_0: float | np.ndarray = 5.0

    def __post_init__(self) -> None:
        for name in ("K_p", "K_v", "K_I", "K_0"):
            K = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(K)):
                raise InputError(f"gain {name} must be finite")
            sym = K if K.ndim == 0 else 0.5 * (K + K.T)
            if np.min(np.linalg.eigvalsh(sym) if K.ndim == 2 else K) <= 0:
                raise InputError(f"gain {name} must be positive (definite), got {K}")

    def matrix(self, name: str, size: int) -> np.ndarray:
        """The gain ``name`` as a (size, size) matrix."""
        K = np.asarray(getattr(self, name), dtype=float)
        if K.ndim == 0:
            return K * np.eye(size)
        if K.ndim == 1:
            K = np.diag(K)
        if K.shape != (size, size):
            raise InputError(f"gain {name}: expected shape ({size}, {size}), got {K.shape}")
        return K


@dataclass(frozen=True)
class Desired:
    """Desired pose (r, phi), its first and second derivatives, each (d,), and the desired
    internal force x_{o,d} (n,) in the null space of G (4.1-8)."""

    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    internal_force: np.ndarray


@dataclass(frozen=True)
class Measured:
    r"""Measured state: theta, theta_dot (m,), object pose (r, phi) and pose rate (d,) (the
    twist is :math:`U \dot p`), the integral of e_f (n,), and the contact forces x (n,).

    The torque of (4.1-9) / (b-1) needs only the integral of :math:`e_f`; the measured x
    enters through it: the caller integrates :math:`e_f = x_o - x_{o,d}` with
    :math:`x_o` = :func:`internal_force` (G, x) (4.1-8), see :func:`force_error`."""

    theta: np.ndarray
    theta_dot: np.ndarray
    pose: np.ndarray
    pose_dot: np.ndarray
    int_e_f: np.ndarray
    x: np.ndarray | None = None


def right_inverse(G: np.ndarray) -> np.ndarray:
    """G^+ = G^T (G G^T)^-1 of (4.0-7) (docs/errata.md, erratum 6: a right inverse, G G^+ = I). (n,
    d)."""
    GGt = G @ G.T
    if _singular(GGt):
        raise InputError("G is not onto (G G^T singular): the grasp is not stable (A1)")
    return np.linalg.solve(GGt, G).T


def internal_force(G: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x_o = (I - G^+ G) x, the contact forces projected onto the null space of G (4.0-7),
    (4.1-8). Shape (n,)."""
    return x - right_inverse(G) @ (G @ x)


def force_error(G: np.ndarray, x: np.ndarray, x_o_d: np.ndarray) -> np.ndarray:
    """e_f = x_o - x_{o,d} of (4.1-8), x_o the measured x projected onto the null space of G.
    Shape (n,)."""
    return internal_force(G, x) - x_o_d


def _check_square_invertible(J: np.ndarray) -> None:
    if J.shape[0] != J.shape[1]:
        raise InputError(f"(4.1-9) needs a square J_h, got {J.shape}: use redundant=True (b-1)")
    if _singular(J):
        raise InputError("J_h is singular: the fingers are at a kinematic singularity")


def _common(
    model: ControlModel, state: Measured, desired: Desired, gains: Gains
) -> tuple[np.ndarray, ...]:
    """Terms shared by (4.1-9) and (b-1)."""
    th, thd = np.asarray(state.theta, float), np.asarray(state.theta_dot, float)
    pose, pose_dot = np.asarray(state.pose, float), np.asarray(state.pose_dot, float)
    d = pose.size
    U = np.eye(d) if model.U is None else model.U(pose)
    U_dot = np.zeros((d, d)) if model.U_dot is None else model.U_dot(pose, pose_dot)
    twist = U @ pose_dot
    G = model.G(pose)
    Gp = right_inverse(G)
    e_p, e_p_dot = pose - desired.pose, pose_dot - desired.velocity
    K_p, K_v = gains.matrix("K_p", d), gains.matrix("K_v", d)
    K_I = gains.matrix("K_I", G.shape[1])
    accel = U @ (desired.acceleration - K_v @ e_p_dot - K_p @ e_p) + U_dot @ pose_dot
    force = desired.internal_force - K_I @ state.int_e_f
    c = model.constraint_bias(th, thd, pose, twist)
    return th, thd, G, Gp, accel, force, c, model.object_bias(pose, twist)


def control_torque(
    model: ControlModel,
    state: Measured,
    desired: Desired,
    gains: Gains,
    redundant: bool = False,
) -> np.ndarray:
    r"""Joint torques :math:`\tau` of (4.1-9) (square J_h) or (b-1) (redundant fingers).

    (4.1-9): :math:`\tau = N + J_h^T G^+ b - M J_h^{-1} c + M_h (U\{\ddot p_d - K_v\dot e_p
    - K_p e_p\} + \dot U \dot p) + J_h^T(x_{o,d} - K_I\int e_f)`, with
    :math:`M_h = M J_h^{-1} G^T + J_h^T G^+ M_o` (4.1-9b), b the object's velocity products.

    (b-1): :math:`\tau = N + J_h^T G^+ b - M J_h^+ c + M J_h^+ A\{M_h(\dots) + x_{o,d} -
    K_I\int e_f\} + \tau_0`, :math:`A = J_h M^{-1} J_h^T`, :math:`M_h = A^{-1} G^T + G^+ M_o`
    (b-1b), :math:`\tau_0` the null-space damping (docs/errata.md, erratum 11; module notes).
    (:math:`\ddot p_d` and the feed-forward here are second derivatives; (b-7) reads
    :math:`-K_p e_p`.)

    Parameters
    ----------
    model : ControlModel
    state : Measured
    desired : Desired
    gains : Gains
    redundant : bool
        Use (b-1) (J_h (n, m), m > n, onto) instead of (4.1-9) (J_h square, invertible).

    Returns
    -------
    tau : ndarray, shape (m,)
    """
    th, thd, G, Gp, accel, force, c, b = _common(model, state, desired, gains)
    M, N, J = model.M(th), model.N(th, thd), model.J_h(th)
    if not redundant:
        _check_square_invertible(J)
        Mh = M @ np.linalg.solve(J, G.T) + J.T @ Gp @ model.object_mass
        return N + J.T @ (Gp @ b) - M @ np.linalg.solve(J, c) + Mh @ accel + J.T @ force
    if J.shape[0] >= J.shape[1] or np.linalg.matrix_rank(J) < J.shape[0]:
        raise InputError(f"(b-1) needs an onto J_h with more joints than forces, got {J.shape}")
    Jp = J.T @ np.linalg.inv(J @ J.T)
    A = J @ np.linalg.solve(M, J.T)
    Mh = np.linalg.solve(A, G.T) + Gp @ model.object_mass
    MJA = M @ Jp @ A
    tau = N + J.T @ (Gp @ b) - M @ (Jp @ c) + MJA @ (Mh @ accel + force)
    thdd_rest = solve_constrained(M, tau - N, J, G, model.object_mass, -b, -c)[0]
    P = np.eye(J.shape[1]) - Jp @ J
    w = -gains.matrix("K_0", J.shape[1]) @ (P @ thd) - thdd_rest
    return tau + M @ (P @ w)


def solve_constrained(
    M: np.ndarray,
    rhs_f: np.ndarray,
    J: np.ndarray,
    G: np.ndarray,
    M_o: np.ndarray,
    rhs_o: np.ndarray,
    rhs_c: np.ndarray,
) -> tuple[np.ndarray, ...]:
    r"""Solve :math:`M\ddot\theta + J^T x = f`, :math:`M_o a - G x = g_o`,
    :math:`J\ddot\theta - G^T a = h` for :math:`(\ddot\theta, a, x)`: (4.1-3), (4.0-5) with
    (4.0-6), and (4.0-3). Shapes: M (m, m), J (n, m), G (d, n), M_o (d, d)."""
    m, n, d = M.shape[0], J.shape[0], G.shape[0]
    K = np.zeros((m + d + n, m + d + n))
    K[:m, :m], K[:m, m + d :] = M, J.T
    K[m : m + d, m : m + d], K[m : m + d, m + d :] = M_o, -G
    K[m + d :, :m], K[m + d :, m : m + d] = J, -G.T
    sol = np.linalg.solve(K, np.concatenate([rhs_f, rhs_o, rhs_c]))
    return sol[:m], sol[m : m + d], sol[m + d :]
