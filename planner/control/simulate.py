r"""Simulate hand + object under the contact constraint (4.0-2), (4.0-3) with the law (4.1-9).

Planar example of Section 4.2: the hand of Figure 12 (``planar-two-finger``); the fingertips
are points fixed to the object's material points :math:`c_i = (\pm r, 0)` (object frame): no
rolling, no slipping. Coordinates are the palm's: pose :math:`p = (x, y, \alpha)` (r, phi
order), twist :math:`\xi = \dot p` (so U = I), contact forces x (n = 4,) the fingers' forces
on the object in palm coordinates, :math:`G(\alpha) x` the wrench about the centre of mass.

Index-reduced ODE: at each instant the linear system

.. math::
    M\ddot\theta + J_h^T x = \tau - N, \quad M_o a - G x = -b, \quad
    J_h\ddot\theta - G^T a = -(\dot J_h\dot\theta - \dot G^T\xi) - 2\beta\dot\Phi - \beta^2\Phi

is solved for :math:`(\ddot\theta, a, x)`, where :math:`\Phi = p_{tip}(\theta) - (r_o +
R(\alpha) c_i)` is the position constraint (Baumgarte stabilisation), and
:math:`\dot G^T \xi = -\dot\alpha^2 R(\alpha) c_i` per contact (the centripetal term from the
object's rotation, the derivative of :math:`\dot\alpha\, (R c_i)^\perp`).

Internal forces: :math:`\eta(G)` is spanned by :math:`E(\alpha) = (-u, u)/\sqrt2`,
:math:`u = (\cos\alpha, \sin\alpha)` (squeezing). The desired internal force of F units is a
squeeze of F along each contact normal, :math:`x_{o,d} = F(-u, u) = \sqrt2 F E`. The
integrator state is :math:`z = \int \sigma`, :math:`\sigma = E^T x - \sqrt2 F` the coordinate
of :math:`e_f = x_o - x_{o,d} = \sigma E`; the law receives :math:`\int e_f := E z`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from planner.control.dynamics import (
    GRAVITY,
    HandDynamics,
    hand_dynamics,
    object_bias,
    object_mass_matrix,
)
from planner.control.law import (
    ControlModel,
    Desired,
    Gains,
    Measured,
    control_torque,
    solve_constrained,
)
from planner.errors import InputError
from planner.hands.description import load_hand
from planner.hands.model import Hand

__all__ = [
    "PlanarExample",
    "Simulation",
    "predicted_error",
    "redundant_planar_hand",
    "scaled_hand",
    "simulate",
    "solve_constrained",  # re-exported from planner.control.law
]


IVPMethod = Literal["RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA"]
"""The integrators of ``scipy.integrate.solve_ivp`` that :func:`simulate` can use."""


@dataclass(frozen=True)
class PlanarExample:
    r"""The Section 4.2 scenario. Object: mass, inertia about z (4.2-4), contacts at
    (+-r, 0); trajectory (4.2-1) :math:`x = c_1\sin t, y = c_2 + c_1\cos t, \alpha = c_3 \sin t`;
    friction coefficient mu; gravity g along -y; Baumgarte rate beta (1/s).

    Defaults: a bar of width 2 r, mass 0.5, I = m r^2 / 3; c2 = 1 puts the fingers near the
    Example 3-8 posture (theta11 = 30 deg at y = 1); c1 = 0.2, c3 = 0.2 keep every fingertip
    between 0.7 and 1.5 from its base (far from the folded and stretched singularities).
    """

    mass: float = 0.5
    inertia: float = 0.5 / 3.0
    r: float = 1.0
    c1: float = 0.2
    c2: float = 1.0
    c3: float = 0.2
    mu: float = 0.5
    gravity: float = GRAVITY
    beta: float = 20.0

    def desired(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(4.2-1): pose, velocity and acceleration of (x, y, alpha), each (3,)."""
        s, c = np.sin(t), np.cos(t)
        a, k = self.c1, self.c3
        return (
            np.array([a * s, self.c2 + a * c, k * s]),
            np.array([a * c, -a * s, k * c]),
            np.array([-a * s, -a * c, -k * s]),
        )

    def contact_points(self, pose: np.ndarray) -> np.ndarray:
        """World positions of the object's contact points R c_i (relative to r_o), (2, 2)."""
        u = np.array([np.cos(pose[2]), np.sin(pose[2])])
        return np.stack([self.r * u, -self.r * u])

    def G(self, pose: np.ndarray) -> np.ndarray:
        """Grasp map (4.0-6) in palm coordinates, shape (3, 4)."""
        cols = []
        for w in self.contact_points(pose):
            cols.append(np.array([[1.0, 0.0], [0.0, 1.0], [-w[1], w[0]]]))
        return np.hstack(cols)

    def internal_basis(self, pose: np.ndarray) -> np.ndarray:
        """Unit basis E (4,) of the null space of G: the squeeze (-u, u) / sqrt 2."""
        u = np.array([np.cos(pose[2]), np.sin(pose[2])])
        return np.concatenate([-u, u]) / np.sqrt(2.0)

    def cone_margins(self, pose: np.ndarray, x: np.ndarray) -> np.ndarray:
        """mu f_n - |f_t| per contact (2,), f_n along the inward normal (-u at +r, u at -r)."""
        u = np.array([np.cos(pose[2]), np.sin(pose[2])])
        t = np.array([-u[1], u[0]])
        f = x.reshape(2, 2)
        f_n = np.array([-f[0] @ u, f[1] @ u])
        return self.mu * f_n - np.abs(f @ t)


def scaled_hand(hand: Hand, factor: float) -> Hand:
    """``hand`` with every link's mass and inertia scaled by ``factor`` (model errors)."""
    fingers = tuple(
        dataclasses.replace(
            f,
            inertials=tuple(
                dataclasses.replace(i, mass=i.mass * factor, inertia=i.inertia * factor)
                for i in f.inertials
            ),
        )
        for f in hand.fingers
    )
    return dataclasses.replace(hand, fingers=fingers)


def _constraint_bias(ex: PlanarExample, dyn: _Cached):
    def bias(theta, theta_dot, pose, twist):
        Jd = dyn.terms(theta, theta_dot)[4]
        return Jd + twist[2] ** 2 * ex.contact_points(pose).ravel()

    return bias


def control_model(ex: PlanarExample, dyn: _Cached, mass_factor: float = 1.0) -> ControlModel:
    """The controller's :class:`ControlModel` of the example (object mass scaled by
    ``mass_factor``; pass a ``dyn`` from :func:`scaled_hand` to scale the fingers too)."""
    m, inertia = ex.mass * mass_factor, ex.inertia * mass_factor
    return ControlModel(
        M=lambda th: dyn.terms(th, None)[0],
        N=lambda th, thd: dyn.terms(th, thd)[1],
        J_h=lambda th: dyn.terms(th, None)[3],
        constraint_bias=_constraint_bias(ex, dyn),
        G=ex.G,
        object_mass=object_mass_matrix(m, inertia),
        object_bias=lambda pose, twist: object_bias(m, ex.gravity),
    )


def predicted_error(t: np.ndarray, e0: np.ndarray, e0_dot: np.ndarray, gains: Gains) -> np.ndarray:
    r"""The solution of (4.1-18) :math:`\ddot e + K_v\dot e + K_p e = 0` from (e0, e0_dot):
    :math:`[e; \dot e](t) = \exp(t [[0, I], [-K_p, -K_v]]) [e_0; \dot e_0]`. Shape (len(t), d)."""
    d = e0.size
    A = np.block(
        [[np.zeros((d, d)), np.eye(d)], [-gains.matrix("K_p", d), -gains.matrix("K_v", d)]]
    )
    y0 = np.concatenate([e0, e0_dot])
    return np.array([(expm(A * ti) @ y0)[:d] for ti in np.atleast_1d(t)])


@dataclass
class _Cached:
    """Memoises :meth:`HandDynamics.terms` on the last (theta, theta_dot)."""

    dyn: HandDynamics
    key: tuple = ()
    value: tuple = ()
    theta_key: bytes = b""

    def terms(self, theta: np.ndarray, theta_dot: np.ndarray | None) -> tuple[np.ndarray, ...]:
        if theta_dot is None:  # M, p, J depend on theta only
            if theta.tobytes() == self.theta_key:
                return self.value
            theta_dot = np.zeros_like(theta)
        key = (theta.tobytes(), theta_dot.tobytes())
        if key != self.key:
            self.key, self.value, self.theta_key = key, self.dyn.terms(theta, theta_dot), key[0]
        return self.value


@dataclass
class Simulation:
    """Time series of a run: t (T,), theta (T, m), pose (T, 3), desired (T, 3), e_p (T, 3),
    x (T, 4) contact forces, e_f (T,) internal-force error coordinate sigma, margins (T, 2)
    mu f_n - |f_t|, drift (T,) the constraint violation |Phi|, tau (T, m); theta_dot (T, m)."""

    example: PlanarExample
    gains: Gains
    internal_force: float
    t: np.ndarray
    theta: np.ndarray
    pose: np.ndarray
    desired: np.ndarray
    e_p: np.ndarray
    e_p_dot0: np.ndarray
    x: np.ndarray
    e_f: np.ndarray
    margins: np.ndarray
    drift: np.ndarray
    tau: np.ndarray
    theta_dot: np.ndarray | None = None
    nfev: int = 0
    info: dict = field(default_factory=dict)


def redundant_planar_hand(lengths=(0.8, 0.6, 0.6)) -> Hand:
    """Figure 12's hand with three-link fingers (Appendix B: m = 6 joints > n = 4 forces).

    Bases at (+-1, 0), all axes along +z, links of the given lengths, each a uniform rod of
    mass equal to its length (centre mid-link, izz = m l^2 / 12), point fingertips.
    """
    from planner.hands.description import hand_from_dict

    def finger(name, base):
        joints, x = [], base
        for j, length in enumerate(lengths):
            izz = length**3 / 12.0
            joints.append(
                {
                    "name": f"{name}_{j + 1}",
                    "type": "revolute",
                    "axis": [0, 0, 1],
                    "origin": {"xyz": [x, 0.0, 0.0]},
                    "limits": {"lower": -2 * np.pi, "upper": 2 * np.pi},
                    "link": {
                        "inertial": {
                            "mass": length,
                            "com": [length / 2, 0, 0],
                            "inertia": {"ixx": 0.0, "iyy": izz, "izz": izz},
                        }
                    },
                }
            )
            x = length
        tip = {"origin": {"xyz": [lengths[-1], 0, 0]}, "shape": "sphere", "radius": 0.0}
        return {"name": name, "joints": joints, "tip": {**tip, "patch_radius": 0.05}}

    data = {"name": "planar-three-link", "planar": True, "fingers": []}
    data["fingers"] = [finger("finger1", 1.0), finger("finger2", -1.0)]
    return hand_from_dict(data, "redundant_planar_hand")


def _start_posture(m: int, y0: float) -> np.ndarray:
    """Initial guess: Example 3-8's posture (m = 4) or an elbow-out guess for 3-link fingers."""
    if m == 4:
        t11 = np.arcsin(np.clip(y0 / 2.0, -1, 1))
        return np.array([t11, np.pi - 2 * t11, np.pi - t11, np.pi - 2 * t11])
    if m == 6:
        return np.array([1.2, 1.0, 1.0, np.pi - 1.2, -1.0, -1.0])
    raise InputError(f"no start posture for a hand with {m} joints")


def _initial_posture(dyn: HandDynamics, targets: np.ndarray, y0: float, m: int) -> np.ndarray:
    """Newton's method (least-norm steps) for the fingertip points = targets (4,)."""
    theta = _start_posture(m, y0)
    for _ in range(100):
        _, _, p, J, _ = dyn.terms(theta, np.zeros(m))
        step = np.linalg.lstsq(J, targets - p, rcond=None)[0]
        theta = theta + step
        if np.linalg.norm(step) < 1e-13:
            return theta
    if np.linalg.norm(targets - dyn.terms(theta, np.zeros(m))[2]) > 1e-10:
        raise RuntimeError("initial posture: the fingertips cannot reach the contact points")
    return theta


class _System:
    """The closed loop: plant (exact model) + controller (possibly mis-modelled)."""

    def __init__(self, ex, gains, F, plant: _Cached, ctrl: ControlModel, m: int):
        self.ex, self.gains, self.F, self.ctrl, self.m = ex, gains, F, ctrl, m
        self.plant = plant
        self.M_o = object_mass_matrix(ex.mass, ex.inertia)
        self.b = object_bias(ex.mass, ex.gravity)
        self.redundant = m > 4

    def evaluate(self, t, s):
        """(state derivative, tau, x, constraint violation) at (t, s)."""
        m = self.m
        th, thd, pose, twist, z = s[:m], s[m : 2 * m], s[2 * m : 2 * m + 3], s[-4:-1], s[-1:]
        ex = self.ex
        E = ex.internal_basis(pose)
        pd, vd, ad = ex.desired(t)
        desired = Desired(pd, vd, ad, np.sqrt(2.0) * self.F * E)
        state = Measured(th, thd, pose, twist, E * z[0])
        tau = control_torque(self.ctrl, state, desired, self.gains, self.redundant)
        M, N, p, J, Jd = self.plant.terms(th, thd)
        w = ex.contact_points(pose).ravel()
        G = ex.G(pose)
        phi = p - (np.tile(pose[:2], 2) + w)
        phi_dot = J @ thd - G.T @ twist
        c = Jd + twist[2] ** 2 * w
        rhs_c = -c - 2 * ex.beta * phi_dot - ex.beta**2 * phi
        thdd, a, x = solve_constrained(M, tau - N, J, G, self.M_o, -self.b, rhs_c)
        sigma = E @ x - np.sqrt(2.0) * self.F
        return np.concatenate([thd, thdd, twist, a, [sigma]]), tau, x, phi

    def __call__(self, t: float, s: np.ndarray) -> np.ndarray:
        return self.evaluate(t, s)[0]


def simulate(
    internal_force: float = 10.0,
    duration: float = 10.0,
    initial_error=(0.0, 0.0, 0.0),
    gains: Gains | None = None,
    example: PlanarExample | None = None,
    initial_force_integral: float = 0.0,
    mass_error: float = 0.0,
    samples: int = 401,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    method: IVPMethod = "RK45",
    plant: HandDynamics | None = None,
    hand: str | Hand = "planar-two-finger",
) -> Simulation:
    """Simulate the planar example of Section 4.2 under the law (4.1-9).

    Parameters
    ----------
    internal_force : float
        Desired squeeze F per contact (x_{o,d} = F (-u, u)); the paper's 0 or 10 units.
    duration : float
        Simulated time (s).
    initial_error : array_like, shape (3,)
        Initial pose error (x, y, alpha) of the object (e_p(0), with e_p-dot(0) = 0).
    gains : Gains, optional
    example : PlanarExample, optional
    initial_force_integral : float
        Initial value z(0) of the integral of e_f: then e_f(0) = -K_I z(0), decaying as (4.1-19).
    mass_error : float
        Relative error of the controller's masses and inertias (fingers and object), e.g. 0.1.
    samples : int
        Number of recorded times.
    rtol, atol, method
        Passed to :func:`scipy.integrate.solve_ivp`.
    plant : HandDynamics or NumpyHandModel, optional
        The finger model of plant and controller (default: the CasADi model of
        ``planar-two-finger``; anything with ``terms(theta, theta_dot)``).
    hand : str or Hand
        ``planar-two-finger`` (law (4.1-9)) or a redundant planar hand with two 3-link
        fingers, e.g. :func:`redundant_planar_hand` (law (b-1) with null-space damping).

    Returns
    -------
    Simulation
    """
    gains = gains or Gains()
    ex = example or PlanarExample()
    e0 = np.asarray(initial_error, dtype=float)
    if e0.shape != (3,) or not np.all(np.isfinite(e0)):
        raise InputError(f"initial_error: expected 3 finite numbers (x, y, alpha), got {e0}")
    if not (duration > 0 and np.isfinite(internal_force)):
        raise InputError("duration must be positive and internal_force finite")
    hand = load_hand(hand)
    dyn = _Cached(plant or hand_dynamics(hand, ex.gravity))
    ctrl_dyn = dyn
    if mass_error:
        ctrl_dyn = _Cached(hand_dynamics(scaled_hand(hand, 1.0 + mass_error), ex.gravity))
    ctrl = control_model(ex, ctrl_dyn, 1.0 + mass_error)
    system = _System(ex, gains, internal_force, dyn, ctrl, hand.dof)
    s0 = _initial_state(ex, dyn, e0, initial_force_integral, hand.dof)
    t_eval = np.linspace(0.0, duration, samples)
    sol = solve_ivp(system, (0.0, duration), s0, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"simulation failed: {sol.message}")
    return _record(system, sol, gains, internal_force)


def _initial_state(ex: PlanarExample, dyn, e0: np.ndarray, z0: float, m: int) -> np.ndarray:
    pd, vd, _ = ex.desired(0.0)
    pose = pd + e0
    targets = np.tile(pose[:2], 2) + ex.contact_points(pose).ravel()
    theta = _initial_posture(dyn, targets, pose[1], m)
    J = dyn.terms(theta, np.zeros(m))[3]
    theta_dot = np.linalg.lstsq(J, ex.G(pose).T @ vd, rcond=None)[0]  # least norm
    return np.concatenate([theta, theta_dot, pose, vd, [z0]])


def _record(system: _System, sol, gains: Gains, F: float) -> Simulation:
    ex = system.ex
    out = [system.evaluate(t, s) for t, s in zip(sol.t, sol.y.T, strict=True)]
    m = system.m
    pose = sol.y[2 * m : 2 * m + 3].T
    desired = np.array([ex.desired(t)[0] for t in sol.t])
    x = np.array([o[2] for o in out])
    sigma = np.array([o[0][-1] for o in out])
    margins = np.array([ex.cone_margins(p, xi) for p, xi in zip(pose, x, strict=True)])
    return Simulation(
        example=ex,
        gains=gains,
        internal_force=F,
        t=sol.t,
        theta=sol.y[:m].T,
        pose=pose,
        desired=desired,
        e_p=pose - desired,
        e_p_dot0=sol.y[-4:-1, 0] - ex.desired(0.0)[1],
        x=x,
        e_f=sigma,
        margins=margins,
        drift=np.array([np.linalg.norm(o[3]) for o in out]),
        tau=np.array([o[1] for o in out]),
        theta_dot=sol.y[m : 2 * m].T,
        nfev=sol.nfev,
    )
