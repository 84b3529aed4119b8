r"""Friction, force closure and every quality measure of many grasps at once (stage 1's
scores, docs/architecture.md#the-data-flow-of-a-plan, step 4): the effective friction
:math:`\mu_e = g(\hat c)\mu_0` (a-9) at pool points, the primitive contact forces and
wrenches of the linearised cones, G (2.2-4) and J_h (2.2-10) of batches of postures, the
Ferrari-Canny closure test (Cor. 2-5) and the measures of Section 3 with PM (3.1-6), batched
over the leading axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.contacts import ContactModel, cone_edges, contact_frames
from planner.errors import InputError
from planner.geometry.conforming import normalized_conforming_coefficient
from planner.geometry.friction import friction_law
from planner.grasp import grasp_map
from planner.hands.jacobians import hand_jacobian_from_object
from planner.hands.model import Hand
from planner.object_model import ObjectModel
from planner.quality import (
    MEASURES,
    performance_measure,
    singular_value_measures,
    task_twist_measure,
    task_wrench_measure,
)
from planner.wrench_space import epsilon_l1

__all__ = [
    "TaskEllipsoids",
    "closure_epsilon",
    "effective_mu",
    "grasp_matrices",
    "grasp_measures",
    "primitive_forces",
    "primitive_wrenches",
    "torque_scaling",
]


def effective_mu(
    model: ObjectModel, hand: Hand, idx: np.ndarray, mu0: float, curvature: bool
) -> tuple[np.ndarray, np.ndarray]:
    """mu_e and g(c_hat) (both (..., k)) at pool indices ``idx`` (..., k) in finger order."""
    g = np.ones(idx.shape)
    if curvature:
        for f, finger in enumerate(hand.fingers):
            tip = finger.fingertip
            c = model.conforming(tip.shape, tip.radius, tip.patch_radius)
            g[..., f] = friction_law(normalized_conforming_coefficient(c, tip.patch_radius))[
                idx[..., f]
            ]
    return g * mu0, g


def primitive_forces(
    model: str | ContactModel,
    mu: np.ndarray,
    mu_torsion: np.ndarray,
    edges: int,
    planar: bool = False,
) -> np.ndarray:
    """Block-diagonal primitive contact forces F (B, n, P) with per-grasp, per-contact
    coefficients ``mu``, ``mu_torsion`` (B, k): the batched form of
    :func:`planner.grasp.primitive_contact_forces`.

    Uses that each cone's edges (:func:`planner.contacts.cone_edges`) are affine in mu and
    mu_torsion.
    """
    E0 = cone_edges(model, 0.0, 0.0, edges, planar=planar)
    E1 = cone_edges(model, 1.0, 0.0, edges, planar=planar) - E0
    Et = cone_edges(model, 0.0, 1.0, edges, planar=planar) - E0
    n_i, P_i = E0.shape
    B, k = mu.shape
    F = np.zeros((B, k * n_i, k * P_i))
    for i in range(k):
        block = E0 + mu[:, i, None, None] * E1 + mu_torsion[:, i, None, None] * Et
        F[:, i * n_i : (i + 1) * n_i, i * P_i : (i + 1) * P_i] = block
    return F


@dataclass(frozen=True)
class TaskEllipsoids:
    """A task's ellipsoids in the object frame O: ``D_A`` (d, d), centre ``c`` (d,) and
    ``D_B`` (d, d) (Section 3); unit balls when no task is given."""

    D_A: np.ndarray
    c: np.ndarray
    D_B: np.ndarray


def torque_scaling(d: int, torque_scale: float) -> np.ndarray:
    """Row scaling (d,) dividing the torque rows of a wrench by the torque scale."""
    scale = np.ones(d)
    scale[2 if d == 3 else 3 :] = 1.0 / torque_scale
    return scale


def grasp_measures(
    G: np.ndarray,
    J_h: np.ndarray,
    W: np.ndarray,
    task: TaskEllipsoids,
    measure: str,
    gamma: float,
    epsilon: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Every measure of a batch of grasps, and the PM that ranks them.

    Parameters
    ----------
    G : ndarray, shape (B, d, n)
    J_h : ndarray, shape (B, n, m)
    W : ndarray, shape (B, d, P)
        Primitive wrenches with torques divided by the torque scale.
    task : TaskEllipsoids
    measure : one of :data:`MEASURES`
    gamma : float in [0, 1]
    epsilon : ndarray, shape (B,), optional
        epsilon_L1 of W when already known (it depends on the contacts only).

    Returns
    -------
    dict of ndarray (B,)
        ``mu_t_task``, ``mu_w_task`` (Definitions 3-5, 3-6), ``mu_t_minmax``, ``mu_w_minmax``
        (3.1-4), (3.1-5), ``mu_t_volume``, ``mu_w_volume``, ``sigma_min_G``, ``isotropy``,
        ``epsilon_l1``, ``pm_task``, ``pm_minmax``, ``pm_volume`` and ``pm``, the one
        ``measure`` selects (``epsilon``: PM is epsilon_l1).
    """
    if measure not in MEASURES:
        raise InputError(f"measure: unknown {measure!r}; allowed: {', '.join(MEASURES)}")
    spectral = singular_value_measures(G, J_h)
    out = {
        key: np.asarray(spectral[key], dtype=float)
        for key in (
            "mu_t_minmax",
            "mu_w_minmax",
            "mu_t_volume",
            "mu_w_volume",
            "sigma_min_G",
            "isotropy",
        )
    }
    out["mu_t_task"] = task_twist_measure(G, J_h, task.D_B)
    out["mu_w_task"] = task_wrench_measure(G, J_h, task.D_A, task.c)
    out["epsilon_l1"] = epsilon_l1(W) if epsilon is None else np.asarray(epsilon, dtype=float)
    for family in ("task", "minmax", "volume"):
        out[f"pm_{family}"] = performance_measure(
            out[f"mu_t_{family}"], out[f"mu_w_{family}"], gamma
        )
    out["pm"] = out["epsilon_l1"] if measure == "epsilon" else out[f"pm_{measure}"]
    return out


def primitive_wrenches(
    points_O: np.ndarray,
    normals_O: np.ndarray,
    model: str,
    mu: np.ndarray,
    mu_torsion: np.ndarray,
    edges: int,
    torque_scale: float,
    planar: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """G (B, d, n) (2.2-4), the primitive wrenches W = G F (B, d, P) with torques divided by
    the torque scale, and the contact frames R_OC (B, k, 3, 3) (planar: (B, k, 2, 2), from
    the x-y components) of contact sets (B, k, 3) with outward normals and per-contact
    friction (B, k)."""
    if planar:
        points_O, normals_O = points_O[..., :2], normals_O[..., :2]
    R = contact_frames(normals_O, inward=False)
    G = grasp_map(points_O, R, model)
    F = primitive_forces(model, mu, mu_torsion, edges, planar=planar)
    W = torque_scaling(G.shape[-2], torque_scale)[:, None] * (G @ F)
    return G, W, R


def grasp_matrices(
    hand: Hand,
    q: np.ndarray,
    X_PO: np.ndarray,
    points_O: np.ndarray,
    normals_O: np.ndarray,
    model: str,
    mu: np.ndarray,
    mu_torsion: np.ndarray,
    edges: int,
    torque_scale: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """G, J_h (B, n, m) (2.2-10), W and R_OC (:func:`primitive_wrenches`) of grasps at
    postures (q, X_PO)."""
    G, W, R = primitive_wrenches(
        points_O, normals_O, model, mu, mu_torsion, edges, torque_scale, hand.planar
    )
    p = points_O[..., :2] if hand.planar else points_O
    J_h = hand_jacobian_from_object(hand, q, X_PO, p, R, model)
    return G, J_h, W, R


def closure_epsilon(*args: Any, **kwargs: Any) -> np.ndarray:
    """Ferrari-Canny epsilon_L1 (B,) of contact sets (the arguments of
    :func:`primitive_wrenches`): positive exactly for force closure (Cor. 2-5)."""
    return epsilon_l1(primitive_wrenches(*args, **kwargs)[1])
