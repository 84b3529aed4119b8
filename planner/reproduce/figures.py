r"""Figures 5 and 6 of Section 2.2: a stable grasp that is not manipulable and a
manipulable grasp that is not stable, as concrete hands the code classifies.

Both put the object frame at the palm frame, so the fingertip Jacobians
:math:`\bar J_i` are given in palm axes at the tip and (2.2-7) rotates them into the
contact frames with :math:`A = R_{OC}^T`.
"""

from __future__ import annotations

import numpy as np

from planner.contacts import contact_frames
from planner.grasp import (
    contact_jacobian,
    grasp_map,
    hand_jacobian,
    is_manipulable,
    is_stable,
    joint_torques,
)

__all__ = ["figure_5", "figure_6", "revolute_tip_jacobian"]


def revolute_tip_jacobian(
    axes: np.ndarray | None, anchors: np.ndarray, tip: np.ndarray
) -> np.ndarray:
    r"""The Jacobian of a serial chain of revolute joints at its tip, in base axes.

    Column j is :math:`(w_j \times (p - q_j),\ w_j)` for joint axis :math:`w_j` through
    :math:`q_j`; planar chains (2-vectors) give columns :math:`(\hat z \times (p - q_j), 1)`.

    Parameters
    ----------
    axes : array_like, shape (m, 3); ignored (may be None) for planar chains.
    anchors : array_like, shape (m, 3) or (m, 2), points on the joint axes.
    tip : array_like, shape (3,) or (2,)

    Returns
    -------
    J_bar : ndarray, shape (6, m) or planar (3, m)
    """
    anchors, tip = np.asarray(anchors, dtype=float), np.asarray(tip, dtype=float)
    lever = tip - anchors
    if tip.shape == (2,):
        return np.vstack([-lever[:, 1], lever[:, 0], np.ones(len(anchors))])
    axes = np.asarray(axes, dtype=float)
    return np.vstack([np.cross(axes, lever).T, axes.T])


def figure_5() -> dict:
    """Figure 5: two one-jointed planar fingers, point contacts with friction at (+-1, 0).

    Each finger pivots at (+-1, -1) and can only push its tip horizontally, so J_h is
    4 x 2: G is onto (stable) but R(J_h) misses R(G^T) (not manipulable), and the
    contact forces ``x_witness`` resist the body force f_y with zero joint torque.
    """
    points = np.array([[1.0, 0.0], [-1.0, 0.0]])
    frames = contact_frames(-points)
    G = grasp_map(points, frames, "pcwf")
    pivots = np.array([[1.0, -1.0], [-1.0, -1.0]])
    J = [
        contact_jacobian(revolute_tip_jacobian(None, pivots[i : i + 1], points[i]), frames[i].T)
        for i in range(2)
    ]
    J_h = hand_jacobian(J, "pcwf", planar=True)
    x_witness = np.linalg.lstsq(G, np.array([0.0, 1.0, 0.0]), rcond=None)[0]
    return {
        "G": G,
        "J_h": J_h,
        "stable": bool(is_stable(G)),
        "manipulable": bool(is_manipulable(G, J_h)),
        "x_witness": x_witness,
        "witness_torque": joint_torques(J_h, x_witness),
    }


def figure_6(a: float = 0.5) -> dict:
    """Figure 6: two three-jointed spatial fingers, point contacts with friction at (+-a, 0, 0).

    J_h is 6 x 6 of rank 6 (manipulable), but contact forces on the line n-n (the x axis)
    exert no moment about it: rank G = 5 (not stable), and the spin ``twist_witness``
    about n-n needs zero contact velocities, hence zero joint rates.
    """
    points = np.array([[a, 0.0, 0.0], [-a, 0.0, 0.0]])
    frames = contact_frames(-points)
    G = grasp_map(points, frames, "pcwf")
    J = []
    for i, side in enumerate((1.0, -1.0)):
        base = np.array([side * (a + 1.0), 0.0, -1.0])
        anchors = np.array([base, base, [side * (a + 0.5), 0.0, 0.0]])
        axes = np.array([[0.0, 0.0, 1.0], [0.0, side, 0.0], [0.0, side, 0.0]])
        J.append(contact_jacobian(revolute_tip_jacobian(axes, anchors, points[i]), frames[i].T))
    J_h = hand_jacobian(J, "pcwf")
    twist_witness = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    return {
        "G": G,
        "J_h": J_h,
        "stable": bool(is_stable(G)),
        "manipulable": bool(is_manipulable(G, J_h)),
        "twist_witness": twist_witness,
        "witness_contact_velocity": G.T @ twist_witness,
    }
