r"""A squeeze the physics tests can build from a grasp alone.

- **Squeeze** (docs/conventions.md#twists-wrenches-and-contact-forces): contact forces ``x`` (what
  the fingers exert on the object, per contact normal first, positive pushing in) need joint torques
  :math:`\tau = J_h^T x` (2.2-16); a position servo of gain :math:`K_p` exerts them at the grasp
  posture ``q`` when its target is :math:`q + K_p^{-1} \tau` (:func:`squeeze_posture`).
- **Grip**: an internal force of the grasp (``G x = 0``, inside the friction cones), the one of
  :func:`planner.grasp.force_closure` deepest inside the linearised cones, scaled so that its
  largest normal component is a given force (:func:`grip_force`).

The planner's own squeeze (the least one that holds the load) and pre-grasp (exact, by
inverse kinematics) are :mod:`planner.taking`'s; these are the simpler ones the physics tests
build by hand.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from planner.contacts import force_dimension
from planner.errors import InputError
from planner.forces import squeeze_targets
from planner.grasp import force_closure, primitive_contact_forces
from planner.hands.model import Hand
from planner.physics.hand_mjcf import joint_gains

__all__ = ["grip_force", "normal_rows", "squeeze_posture"]


def normal_rows(n: int, k: int) -> np.ndarray:
    """Indices of the normal components among ``n`` contact force coordinates of ``k``
    contacts with the same model (normal first in each block), shape (k,)."""
    if k <= 0 or n % k:
        raise InputError(f"{n} contact force coordinates do not split into {k} contacts")
    return np.arange(k) * (n // k)


def _checked(hand: Hand, q: ArrayLike, J_h: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    q, J_h = np.asarray(q, dtype=float), np.asarray(J_h, dtype=float)
    if q.shape != (hand.dof,):
        raise InputError(f"q: expected shape ({hand.dof},) for hand {hand.name!r}, got {q.shape}")
    if J_h.ndim != 2 or J_h.shape[1] != hand.dof:
        raise InputError(f"J_h: expected shape (n, {hand.dof}), got {J_h.shape}")
    return q, J_h


def squeeze_posture(
    hand: Hand, q: ArrayLike, J_h: ArrayLike, x: ArrayLike, kp: ArrayLike | None = None
) -> np.ndarray:
    """Servo targets that exert contact forces ``x`` at posture ``q``.

    Parameters
    ----------
    hand : Hand
    q : array_like, shape (m,)
    J_h : array_like, shape (n, m)
        Hand Jacobian (2.2-10) of the grasp's contacts.
    x : array_like, shape (n,)
        Contact forces on the object (N, N m).
    kp : array_like, shape (m,), optional
        Servo gains; default :func:`planner.physics.hand_mjcf.joint_gains`.

    Returns
    -------
    q_squeeze : ndarray, shape (m,), ``q + J_h^T x / kp``.
    """
    q, J_h = _checked(hand, q, J_h)
    x = np.asarray(x, dtype=float)
    if x.shape != (J_h.shape[0],):
        raise InputError(f"x: expected shape ({J_h.shape[0]},), got {x.shape}")
    kp = joint_gains(hand) if kp is None else np.asarray(kp, dtype=float)
    return squeeze_targets(q, J_h.T @ x, kp)


def grip_force(
    G: ArrayLike,
    mu: float | np.ndarray,
    contact_model: str,
    mu_torsion: float | np.ndarray = 0.0,
    normal: float = 1.0,
    edges: int = 8,
) -> np.ndarray:
    """An internal force of the grasp with its largest normal component ``normal`` (N).

    Parameters
    ----------
    G : array_like, shape (6, n)
        Grasp map (2.2-4).
    mu, mu_torsion : float or array_like, shape (k,)
        Friction of the cones (e.g. the grasp's ``mu_e``).
    contact_model : {"frictionless", "pcwf", "soft"}
    normal : float
        N.
    edges : int
        Edges of the linearised cones.

    Returns
    -------
    x : ndarray, shape (n,)

    Raises
    ------
    InputError
        The grasp has no internal force pushing at every contact (not in force closure).
    """
    G = np.asarray(G, dtype=float)
    n_i = force_dimension(contact_model)
    k = G.shape[1] // n_i
    F = primitive_contact_forces(k, contact_model, mu, mu_torsion, edges)
    closure = force_closure(G, F)
    if closure.internal_force is None or closure.margin <= 0:
        raise InputError("grip_force: the grasp has no internal force inside its cones")
    x = closure.internal_force
    return x * (normal / x[normal_rows(len(x), k)].max())
