r"""Rigid-body transforms of Section 2.1: SE(3), SE(2), the skew map and the
twist and wrench transforms (2.1-13), (2.1-18).

Conventions (docs/conventions.md#twists-wrenches-and-contact-forces): twists are body twists ``(v,
omega)``, wrenches ``(f, m)``; planar problems use ``(v_x, v_y, omega_z)`` and ``(f_x, f_y, m_z)``.
``R_AB``/``p_AB`` is the orientation/origin of frame B in frame A. Every function broadcasts over
leading axes: ``R`` may be ``(..., 3, 3)`` and ``p`` ``(..., 3)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from planner.errors import InputError

__all__ = [
    "cross",
    "planar_rotation",
    "planar_twist_transform",
    "planar_wrench_transform",
    "rotation_about",
    "se2",
    "se3",
    "se3_inverse",
    "skew",
    "twist_transform",
    "unskew",
    "wrench_transform",
]


def skew(w: np.ndarray) -> np.ndarray:
    r"""The skew-symmetric matrix :math:`S(\omega)` of (2.1-7), with ``S(w) f = w x f`` (2.1-8).

    Parameters
    ----------
    w : array_like, shape (..., 3)

    Returns
    -------
    S : ndarray, shape (..., 3, 3)
    """
    w = np.asarray(w, dtype=float)
    if w.shape[-1:] != (3,):
        raise InputError(f"skew: expected a vector of shape (..., 3), got {w.shape}")
    S = np.zeros((*w.shape[:-1], 3, 3))
    S[..., 0, 1], S[..., 0, 2] = -w[..., 2], w[..., 1]
    S[..., 1, 0], S[..., 1, 2] = w[..., 2], -w[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -w[..., 1], w[..., 0]
    return S


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    r""":math:`a \times b = S(a) b` (2.1-8) over the last axis, shape (..., 3) broadcast.

    The same products and differences as ``numpy.cross`` (so the same bits), without its
    axis handling, which costs most of the time on the small batches of the inverse
    kinematics' Jacobians.
    """
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1], axis=-1)


def unskew(S: np.ndarray) -> np.ndarray:
    r""":math:`S^{-1}` of (2.1-7): the vector of the skew part of ``S``, shape (..., 3)."""
    S = np.asarray(S, dtype=float)
    return 0.5 * np.stack(
        [S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0], S[..., 1, 0] - S[..., 0, 1]],
        axis=-1,
    )


def rotation_about(axis: ArrayLike, angle: np.ndarray | float) -> np.ndarray:
    """The rotation by ``angle`` (rad) about ``axis`` (Rodrigues' formula).

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Need not be unit; must be non-zero.
    angle : array_like, shape (...)

    Returns
    -------
    R : ndarray, shape (..., 3, 3), in SO(3).
    """
    axis = np.asarray(axis, dtype=float)
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise InputError("rotation_about: axis must be non-zero")
    K = skew(axis / norm)
    angle = np.asarray(angle, dtype=float)[..., None, None]
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def se3(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The homogeneous matrix g = [[R, p], [0, 1]] of (2.1-2), shape (..., 4, 4)."""
    R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
    g = np.zeros((*np.broadcast_shapes(R.shape[:-2], p.shape[:-1]), 4, 4))
    g[..., :3, :3], g[..., :3, 3], g[..., 3, 3] = R, p, 1.0
    return g


def se3_inverse(g: np.ndarray) -> np.ndarray:
    """The inverse (2.1-4) of a homogeneous matrix: [[R^T, -R^T p], [0, 1]]."""
    g = np.asarray(g, dtype=float)
    Rt = np.swapaxes(g[..., :3, :3], -1, -2)
    return se3(Rt, -np.einsum("...ij,...j->...i", Rt, g[..., :3, 3]))


def wrench_transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    r"""The wrench transform (2.1-18) from frame 3 to frame 2 coordinates.

    .. math:: \begin{bmatrix} f_2 \\ m_2 \end{bmatrix} =
              \begin{bmatrix} A_{23} & 0 \\ S(r_{23}) A_{23} & A_{23} \end{bmatrix}
              \begin{bmatrix} f_3 \\ m_3 \end{bmatrix}

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        ``A_23``, the orientation of frame 3 in frame 2.
    p : array_like, shape (..., 3)
        ``r_23``, the origin of frame 3 in frame 2.

    Returns
    -------
    T : ndarray, shape (..., 6, 6). Its transpose is the twist transform (2.1-13).
    """
    R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
    T = np.zeros((*np.broadcast_shapes(R.shape[:-2], p.shape[:-1]), 6, 6))
    T[..., :3, :3] = R
    T[..., 3:, 3:] = R
    T[..., 3:, :3] = skew(p) @ R
    return T


def twist_transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    r"""The twist transform (2.1-13) from frame 2 to frame 3 body twists.

    .. math:: \begin{bmatrix} v_{3} \\ \omega_{3} \end{bmatrix} =
              \begin{bmatrix} A_{23}^T & -A_{23}^T S(r_{23}) \\ 0 & A_{23}^T \end{bmatrix}
              \begin{bmatrix} v_{2} \\ \omega_{2} \end{bmatrix}

    The transpose of :func:`wrench_transform`, by the principle of virtual work (2.1-17).
    Shapes as in :func:`wrench_transform`.
    """
    return np.swapaxes(wrench_transform(R, p), -1, -2)


def planar_rotation(theta: np.ndarray | float) -> np.ndarray:
    """The rotation of the plane by ``theta`` (rad), shape (..., 2, 2)."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def se2(theta: np.ndarray | float, p: np.ndarray) -> np.ndarray:
    """The homogeneous matrix of SE(2), [[R(theta), p], [0, 1]], shape (..., 3, 3)."""
    R, p = planar_rotation(theta), np.asarray(p, dtype=float)
    g = np.zeros((*np.broadcast_shapes(R.shape[:-2], p.shape[:-1]), 3, 3))
    g[..., :2, :2], g[..., :2, 2], g[..., 2, 2] = R, p, 1.0
    return g


def planar_wrench_transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    r"""The planar form of (2.1-18): ``(f_x, f_y, m_z)`` in frame 3 to frame 2.

    .. math:: \begin{bmatrix} f_2 \\ m_2 \end{bmatrix} =
              \begin{bmatrix} R & 0 \\ (-p_y, p_x) R & 1 \end{bmatrix}
              \begin{bmatrix} f_3 \\ m_3 \end{bmatrix}

    Parameters
    ----------
    R : array_like, shape (..., 2, 2)
    p : array_like, shape (..., 2)

    Returns
    -------
    T : ndarray, shape (..., 3, 3)
    """
    R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
    T = np.zeros((*np.broadcast_shapes(R.shape[:-2], p.shape[:-1]), 3, 3))
    T[..., :2, :2] = R
    T[..., 2, 2] = 1.0
    lever = np.stack([-p[..., 1], p[..., 0]], axis=-1)
    T[..., 2, :2] = np.einsum("...i,...ij->...j", lever, R)
    return T


def planar_twist_transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The planar form of (2.1-13); the transpose of :func:`planar_wrench_transform`."""
    return np.swapaxes(planar_wrench_transform(R, p), -1, -2)
