r"""Curvature-adjusted friction (Appendix A): the friction law g (a-8), the effective
coefficients (a-9), and the appendix at N contacts at once (:func:`contact_geometry`: the
surface's curvature, the conforming coefficient c (a-7), :math:`\hat c` and the effective
coefficients).

The fingertips are :mod:`planner.geometry.fingertips`; c (a-7) and its normalisation
:math:`\hat c` are :mod:`planner.geometry.conforming`.

Conventions (docs/measures.md#conforming-coefficient-and-friction-law)
--------------------------------------------------------------------
* g (a-8): :math:`g(\hat c) = 1 / (1 + (\hat c / c_0)^p)`, default :math:`c_0 = 1`, p = 2.
  It is 1 at 0, decreasing, and tends to 0. :math:`c_0 = 1` means that a patch whose
  mismatch radius equals the patch radius loses half its friction: then the gap between
  the two surfaces at the rim of the patch is about a/2, comparable with the patch itself,
  so the contact cannot spread over Q. A soft fingertip of radius r = 3a on a flat face
  (:math:`\hat c = 1/3`) keeps 90 % of its friction, r = 2a keeps 80 %; a flat pad on
  the edge of a box keeps at most 11 %, at a corner at most 7 % (a sphere of radius 2a:
  8 % and 5 %). p = 2 makes g flat at 0 (small mismatches cost little) and decay like
  :math:`\hat c^{-2}` (like the area over which a rigid mismatch can still touch).
* (a-9): :math:`\mu_e = g(\hat c)\,\mu_0` for the Coulomb coefficient and
  :math:`\mu_{t,e} = g(\hat c)\,\mu_{t,0}` for the torsional one (the paper writes f(c); it
  is the g of (a-8)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from planner.errors import InputError
from planner.geometry.conforming import (
    DEFAULT_NODE_SCALE,
    DEFAULT_RINGS,
    _surface_contacts,
    conforming_coefficient,
    normalized_conforming_coefficient,
)
from planner.geometry.curvature import surface_curvature
from planner.geometry.fingertips import Fingertip
from planner.geometry.surface import check_mesh, check_positive

__all__ = [
    "DEFAULT_C0",
    "DEFAULT_EXPONENT",
    "ContactGeometry",
    "contact_geometry",
    "effective_friction",
    "friction_law",
    "g",
]

DEFAULT_C0 = 1.0
"""Default c0 of :func:`friction_law`: g(c0) = 1/2."""
DEFAULT_EXPONENT = 2.0
"""Default exponent p of :func:`friction_law`."""


# --------------------------------------------------------------------------------------------
# (a-8), (a-9)
# --------------------------------------------------------------------------------------------


def friction_law(
    c_hat: Any, c0: float = DEFAULT_C0, exponent: float = DEFAULT_EXPONENT
) -> np.ndarray:
    r"""g of (a-8): :math:`g(\hat c) = 1 / (1 + (\hat c / c_0)^p)`.

    Monotonically decreasing on :math:`[0, \infty)` with g(0) = 1 and g -> 0, as (a-8)
    requires; :math:`g(c_0) = 1/2`. Defaults :math:`c_0 = 1`, p = 2 (module docstring).

    Parameters
    ----------
    c_hat : array_like
        Normalised conforming coefficients, >= 0 (``inf`` gives 0).
    c0 : float
        > 0.
    exponent : float
        p > 0.
    """
    c0 = check_positive(c0, "c0")
    exponent = check_positive(exponent, "exponent")
    c_hat = np.asarray(c_hat, dtype=float)
    if np.any(np.isnan(c_hat)) or np.any(c_hat < 0):
        raise InputError("c_hat: must be >= 0 (not NaN)")
    return 1.0 / (1.0 + (c_hat / c0) ** exponent)


g = friction_law
"""Alias: the g of (a-8)."""


def effective_friction(
    c_hat: Any,
    mu0: float,
    mu_torsion0: float = 0.0,
    *,
    c0: float = DEFAULT_C0,
    exponent: float = DEFAULT_EXPONENT,
) -> tuple[np.ndarray, np.ndarray]:
    r"""The effective coefficients of (a-9): :math:`\mu_e = g(\hat c)\,\mu_0`,
    :math:`\mu_{t,e} = g(\hat c)\,\mu_{t,0}`.

    Parameters
    ----------
    c_hat : array_like, shape (N,)
        Normalised conforming coefficients (:func:`normalized_conforming_coefficient`).
    mu0 : float
        Nominal Coulomb coefficient, measured when the surfaces agree; >= 0.
    mu_torsion0 : float
        Nominal torsional coefficient (m, the soft-finger model's mu_t); >= 0.
    c0, exponent : float
        Parameters of :func:`friction_law`.

    Returns
    -------
    mu_e, mu_t_e : ndarray, shape (N,)
    """
    mu0 = _nonnegative(mu0, "mu0")
    mu_torsion0 = _nonnegative(mu_torsion0, "mu_torsion0")
    factor = friction_law(c_hat, c0, exponent)
    return factor * mu0, factor * mu_torsion0


def _nonnegative(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number >= 0, got {value!r}") from None
    if not math.isfinite(v) or v < 0:
        raise InputError(f"{name}: must be a finite number >= 0, got {value!r}")
    return v


# --------------------------------------------------------------------------------------------
# everything at once
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ContactGeometry:
    """Surface geometry and effective friction at N contacts (:func:`contact_geometry`).

    Attributes
    ----------
    points, normals : ndarray, shape (N, 3)
        Projected contact points and exact outward face normals.
    t1, t2 : ndarray, shape (N, 3)
        The object's tangent basis.
    k1, k2 : ndarray, shape (N,)
        Object principal curvatures at the scale of the patch, k1 >= k2.
    d1, d2 : ndarray, shape (N, 3)
        Principal directions.
    face_index : ndarray of int, shape (N,)
    c : ndarray, shape (N,)
        Conforming coefficient (a-7), m.
    c_hat : ndarray, shape (N,)
        ``c / (pi a)``.
    mu_e, mu_t_e : ndarray, shape (N,)
        Effective Coulomb and torsional coefficients (a-9).
    fingertip : str
        The fingertip spec.
    patch_radius, mu0, mu_torsion0, c0, exponent : float
        The parameters used.
    method : str
        The curvature method of k1, k2, d1, d2.
    """

    points: np.ndarray
    normals: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    face_index: np.ndarray
    c: np.ndarray
    c_hat: np.ndarray
    mu_e: np.ndarray
    mu_t_e: np.ndarray
    fingertip: str
    patch_radius: float
    mu0: float
    mu_torsion0: float
    c0: float
    exponent: float
    method: str

    def __len__(self) -> int:
        return len(self.points)

    def to_dict(self) -> dict[str, Any]:
        """Plain lists and numbers, for JSON."""
        out: dict[str, Any] = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            out[name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out


def contact_geometry(
    mesh: trimesh.Trimesh,
    points: Any,
    fingertip: Fingertip | str,
    patch_radius: float,
    mu0: float,
    mu_torsion0: float = 0.0,
    *,
    face_index: Any = None,
    method: str = "quadric",
    c0: float = DEFAULT_C0,
    exponent: float = DEFAULT_EXPONENT,
    node_scale: float = DEFAULT_NODE_SCALE,
    rings: int = DEFAULT_RINGS,
) -> ContactGeometry:
    """Point, normal, curvature, c (a-7), c_hat and mu_e, mu_t,e (a-9) at N contacts.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    points : array_like, shape (N, 3)
        Contact centres, projected onto the surface.
    fingertip : Fingertip or str
        e.g. ``"sphere:0.01"`` or ``"pad"``.
    patch_radius : float
        a (m), > 0: scale of k1, k2 and the radius of Q.
    mu0, mu_torsion0 : float
        Nominal coefficients, >= 0.
    face_index : array_like of int, shape (N,), optional
        Faces the points lie on; skips the projection.
    method : {"quadric", "libigl"}
        Curvature method for k1, k2, d1, d2 (c always uses the quadric field).
    c0, exponent, node_scale, rings
        See :func:`friction_law` and :func:`conforming_coefficient`.
    """
    mesh = check_mesh(mesh)
    tip = Fingertip.parse(fingertip)
    a = check_positive(patch_radius, "patch_radius")
    mu0 = _nonnegative(mu0, "mu0")
    mu_torsion0 = _nonnegative(mu_torsion0, "mu_torsion0")
    points, face, _ = _surface_contacts(mesh, points, face_index)
    curvature = surface_curvature(mesh, points, a, method=method, face_index=face)
    c = conforming_coefficient(
        mesh,
        points,
        tip,
        a,
        face_index=face,
        node_scale=node_scale,
        rings=rings,
    )
    c_hat = normalized_conforming_coefficient(c, a)
    mu_e, mu_t_e = effective_friction(c_hat, mu0, mu_torsion0, c0=c0, exponent=exponent)
    return ContactGeometry(
        points=curvature.points,
        normals=curvature.normals,
        t1=curvature.t1,
        t2=curvature.t2,
        k1=curvature.k1,
        k2=curvature.k2,
        d1=curvature.d1,
        d2=curvature.d2,
        face_index=curvature.face_index,
        c=c,
        c_hat=c_hat,
        mu_e=mu_e,
        mu_t_e=mu_t_e,
        fingertip=tip.spec,
        patch_radius=a,
        mu0=mu0,
        mu_torsion0=mu_torsion0,
        c0=float(c0),
        exponent=float(exponent),
        method=method,
    )
