r"""Curvature-adjusted friction (Appendix A): fingertips, the surface conforming coefficient
c (a-7), the friction law g (a-8) and the effective coefficients (a-9).

Conventions (docs/measures.md#conforming-coefficient-and-friction-law)
--------------------------------------------------------------------
* Each surface's shape operator dN is taken with respect to its **own outward normal** and
  expressed in the common tangent plane at the contact, in the object's tangent basis
  (t1, t2) of :func:`planner.geometry.surface.tangent_basis` ((t1, t2, n) right-handed, n
  the object's outward normal). So a convex object has positive curvatures (a sphere of
  radius R: :math:`dN^o = I / R`); a hemispherical fingertip of radius r has
  :math:`dN^f = I / r`; a cup of radius R has :math:`dN^f = -I / R` and matches a sphere of
  radius R (:math:`dN^o + dN^f = 0`); a flat pad has :math:`dN^f = 0`.
* A fingertip is modelled by its second-order shape at the contact: principal curvatures
  ``k1 >= k2`` (1/m, positive where convex) and the angle of its first principal direction
  measured from the object's t1 towards t2 (radians, modulo pi). Its dN^f is constant over
  the patch.
* c (a-7) integrates :math:`\|dN^o + dN^f\|_2` (the largest absolute eigenvalue) over the
  patch Q, a disc of radius a (``patch_radius``, a hand parameter) in the common tangent
  plane; it has units of length. We normalise it as

  .. math:: \hat c = \frac{c}{\pi a},

  which is a times the mean curvature mismatch over the patch: the patch radius measured
  in units of the mismatch radius of curvature. A hemisphere of radius r on a plane gives
  :math:`c = \pi a^2 / r` and :math:`\hat c = a / r`; a sphere of radius r on a sphere of
  radius R, :math:`\hat c = a (1/R + 1/r)`. A 90 degree edge through the centre of the
  patch, integrated exactly (the normal turns by pi/2 across it, along a chord 2a), would
  give :math:`\hat c = 1`; the estimate below, which rounds an edge off at the node scale
  a/3, gives :math:`\hat c` = 2.9 to 3.9 (mean 3.3) at the edges of a box and 3.6 to 4.5
  at its corners for a flat pad (about a/r more for a sphere of radius r); these values
  scale with 1 / ``node_scale``.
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

Estimating c
------------
The object's dN must be resolved *inside* the patch, so that a patch straddling an edge sees
it and c grows as the patch moves onto the edge. The disc is integrated with an equal-weight
ring rule (:func:`disc_quadrature`: a centre node and rings of 6, 12, ... nodes, one per
cell of equal area; exact for polynomials of degree 3); default 2 rings, 19 nodes, spaced
about 0.4 a apart. At each node :math:`p + a (\xi t_1 + \eta t_2)`, dN^o is the quadric
estimate of :mod:`planner.geometry.curvature` at the scale ``node_scale * a``. The default
a/3 is three times finer than the patch, so that an edge affects only the nodes within
about a/3 of it (and c rises over the last 1.3 a as the patch centre approaches an edge),
wide enough that no edge crossing the disc slips between the nodes, and coarse enough for
a stable fit (the fits see the Phong-lifted surface, so facet creases under 30 degrees of
a tessellated smooth surface do not count as edges, even when facets are larger than a/3).
dN^o is looked up in a cached
:class:`~planner.geometry.shape_field.ShapeOperatorField` (a voxel grid of side a/9 over
quadric fits at surface sites spaced about a/7, evaluated lazily) and carried to the
contact's tangent plane by the minimal rotation between the normals; for a sphere, cup or
pad the norm needs only the principal curvatures of dN^o, which the rotation preserves.
A node over empty space (beyond an edge) takes the values of the nearest surface, the
edge, where dN^o is large: this is how the edge limit of Appendix A is regularised.
The first call on a mesh pays for the field (about 2.4 s for a 16k-face torus with
a = 5 mm); later calls cost about 4 microseconds per contact (benchmarks/bench_geometry.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from planner.errors import InputError
from planner.geometry.curvature import surface_curvature
from planner.geometry.quadric import _rotate_between
from planner.geometry.shape_field import shape_operator_field
from planner.geometry.surface import (
    check_face_index,
    check_mesh,
    check_points,
    check_positive,
    closest_surface_points,
    outward_face_normals,
    tangent_basis,
)

__all__ = [
    "DEFAULT_C0",
    "DEFAULT_EXPONENT",
    "DEFAULT_NODE_SCALE",
    "DEFAULT_RINGS",
    "ContactGeometry",
    "Fingertip",
    "conforming_coefficient",
    "contact_geometry",
    "disc_quadrature",
    "effective_friction",
    "fingertip_shape_operator",
    "friction_law",
    "g",
    "isotropic_conforming_coefficient",
    "node_principal_curvatures",
    "normalized_conforming_coefficient",
]

DEFAULT_C0 = 1.0
"""Default c0 of :func:`friction_law`: g(c0) = 1/2."""
DEFAULT_EXPONENT = 2.0
"""Default exponent p of :func:`friction_law`."""
DEFAULT_NODE_SCALE = 1.0 / 3.0
"""dN^o at the quadrature nodes is estimated at the scale ``DEFAULT_NODE_SCALE * a``."""
DEFAULT_RINGS = 2
"""Rings of the default disc quadrature (19 nodes)."""

FINGERTIP_KINDS = ("sphere", "cup", "pad", "general")
_SPEC_HELP = (
    "expected 'sphere:R' (hemispherical fingertip of radius R > 0, m), 'cup:R' (concave "
    "spherical cup of radius R > 0), 'pad' (flat), or 'general:K1,K2[,ANGLE]' (principal "
    "curvatures in 1/m, positive where convex, ANGLE of the first principal direction from "
    "the object's t1 in radians)"
)


# --------------------------------------------------------------------------------------------
# fingertips
# --------------------------------------------------------------------------------------------


def _finite(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name}: must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class Fingertip:
    """A fingertip's second-order shape at the contact.

    Build with :meth:`sphere`, :meth:`cup`, :meth:`pad`, :meth:`general` or :meth:`parse`.

    Attributes
    ----------
    kind : {"sphere", "cup", "pad", "general"}
    k1, k2 : float
        Principal curvatures w.r.t. the fingertip's own outward normal, ``k1 >= k2`` (1/m).
    angle : float
        Angle of the first principal direction from the object's t1 towards t2, in [0, pi).
    radius : float or None
        The radius of a sphere or cup (m), kept so that :attr:`spec` round-trips exactly.
    """

    kind: str
    k1: float
    k2: float
    angle: float = 0.0
    radius: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in FINGERTIP_KINDS:
            allowed = ", ".join(repr(k) for k in FINGERTIP_KINDS)
            raise InputError(f"fingertip kind: unknown {self.kind!r}; allowed: {allowed}")
        for name in ("k1", "k2", "angle"):
            _finite(getattr(self, name), f"fingertip {name}")
        if self.k1 < self.k2:
            raise InputError(f"fingertip: k1 must be >= k2, got k1={self.k1}, k2={self.k2}")
        if not 0.0 <= self.angle < math.pi:
            raise InputError(f"fingertip angle: must lie in [0, pi), got {self.angle}")

    @classmethod
    def sphere(cls, radius: float) -> Fingertip:
        """A hemispherical fingertip of radius r: dN^f = I / r."""
        r = check_positive(radius, "fingertip radius")
        return cls("sphere", 1.0 / r, 1.0 / r, 0.0, r)

    @classmethod
    def cup(cls, radius: float) -> Fingertip:
        """A concave spherical cup of radius R: dN^f = -I / R (matches a sphere of radius R)."""
        r = check_positive(radius, "fingertip radius")
        return cls("cup", -1.0 / r, -1.0 / r, 0.0, r)

    @classmethod
    def pad(cls) -> Fingertip:
        """A flat pad: dN^f = 0."""
        return cls("pad", 0.0, 0.0, 0.0, None)

    @classmethod
    def general(cls, k1: float, k2: float, angle: float = 0.0) -> Fingertip:
        """Any shape by its principal curvatures (1/m) and the angle of the first direction.

        The curvatures may be given in either order (they are sorted, the angle turned by
        pi/2 if needed); the angle (radians, from the object's t1 towards t2) is reduced
        modulo pi.
        """
        k1 = _finite(k1, "fingertip k1")
        k2 = _finite(k2, "fingertip k2")
        angle = _finite(angle, "fingertip angle")
        if k1 < k2:
            k1, k2, angle = k2, k1, angle + math.pi / 2
        angle = math.fmod(angle, math.pi)
        if angle < 0:
            angle += math.pi
        if angle >= math.pi:  # fmod rounding
            angle = 0.0
        return cls("general", k1, k2, angle, None)

    @classmethod
    def parse(cls, spec: str | Fingertip) -> Fingertip:
        """Parse a CLI spec: ``sphere:R``, ``cup:R``, ``pad`` or ``general:K1,K2[,ANGLE]``."""
        if isinstance(spec, Fingertip):
            return spec
        if not isinstance(spec, str):
            raise InputError(f"fingertip: {_SPEC_HELP}; got {spec!r}")
        text = spec.strip()
        kind, _, args = text.partition(":")
        kind = kind.strip().lower()
        if kind == "pad":
            if args.strip():
                raise InputError(f"fingertip: 'pad' takes no parameter; got {spec!r}")
            return cls.pad()
        if kind in ("sphere", "cup"):
            try:
                radius = float(args)
            except ValueError:
                raise InputError(f"fingertip: {_SPEC_HELP}; got {spec!r}") from None
            if not math.isfinite(radius) or radius <= 0:
                raise InputError(f"fingertip: the radius must be > 0 and finite; got {spec!r}")
            return cls.sphere(radius) if kind == "sphere" else cls.cup(radius)
        if kind == "general":
            parts = [p.strip() for p in args.split(",")]
            try:
                values = [float(p) for p in parts]
            except ValueError:
                raise InputError(f"fingertip: {_SPEC_HELP}; got {spec!r}") from None
            if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
                raise InputError(f"fingertip: {_SPEC_HELP}; got {spec!r}")
            return cls.general(*values)
        raise InputError(f"fingertip: {_SPEC_HELP}; got {spec!r}")

    @property
    def spec(self) -> str:
        """The spec string; ``Fingertip.parse(tip.spec) == tip``."""
        if self.kind == "pad":
            return "pad"
        if self.kind in ("sphere", "cup"):
            return f"{self.kind}:{self.radius!r}"
        return f"general:{self.k1!r},{self.k2!r},{self.angle!r}"

    def __str__(self) -> str:
        return self.spec


def fingertip_shape_operator(
    tip: Fingertip | str, count: int = 1, *, angle: Any = None
) -> np.ndarray:
    r"""dN^f of the fingertip in the object's tangent basis (t1, t2), shape (count, 2, 2).

    :math:`dN^f = R(\theta)\,\mathrm{diag}(k_1, k_2)\,R(\theta)^T` with
    :math:`d_1 = \cos\theta\, t_1 + \sin\theta\, t_2` (w.r.t. the fingertip's own outward
    normal, docs/measures.md#conforming-coefficient-and-friction-law).

    Parameters
    ----------
    tip : Fingertip or str
    count : int
        Number of contacts N.
    angle : array_like, shape (N,), optional
        Per-contact angle of the first principal direction (radians), overriding
        ``tip.angle``; irrelevant for spheres, cups and pads.
    """
    tip = Fingertip.parse(tip)
    count = int(count)
    if count < 0:
        raise InputError(f"count: must be >= 0, got {count}")
    theta = np.full(count, tip.angle) if angle is None else np.asarray(angle, dtype=float)
    if theta.shape != (count,):
        raise InputError(f"angle: expected shape ({count},), got {theta.shape}")
    if not np.all(np.isfinite(theta)):
        raise InputError("angle: must be finite")
    c, s = np.cos(theta), np.sin(theta)
    mean = 0.5 * (tip.k1 + tip.k2)
    half = 0.5 * (tip.k1 - tip.k2)
    out = np.empty((count, 2, 2))
    out[:, 0, 0] = mean + half * (c * c - s * s)
    out[:, 1, 1] = mean - half * (c * c - s * s)
    out[:, 0, 1] = out[:, 1, 0] = half * 2 * c * s
    return out


# --------------------------------------------------------------------------------------------
# the conforming coefficient (a-7)
# --------------------------------------------------------------------------------------------


def disc_quadrature(rings: int = DEFAULT_RINGS) -> tuple[np.ndarray, np.ndarray]:
    r"""Equal-weight ring rule on the unit disc.

    The disc is cut into :math:`K = 1 + 3 n (n + 1)` cells of equal area (n = ``rings``): a
    central disc, whose node is the centre, and annuli k = 1..n of 6k cells each, with nodes
    at angles :math:`2\pi (j + [k \text{ even}] / 2) / (6k)` and radius

    .. math:: r_k^2 = \frac{C_{k-1} + C_k}{2K} + \frac{1}{2K(K - 1)}, \quad C_k = 1 + 3k(k+1),

    the mean of :math:`r^2` over the annulus plus the share of the central cell's mean
    :math:`r^2` that its node at the centre misses. Every weight is :math:`\pi / K`. The rule
    integrates exactly 1, x, y, :math:`x^2`, xy, :math:`y^2` and every cubic.

    Parameters
    ----------
    rings : int
        n >= 0 (n = 0: the centre alone).

    Returns
    -------
    nodes : ndarray, shape (K, 2)
    weights : ndarray, shape (K,), summing to pi
    """
    if isinstance(rings, bool) or not isinstance(rings, (int, np.integer)) or rings < 0:
        raise InputError(f"rings: must be an integer >= 0, got {rings!r}")
    total = 1 + 3 * rings * (rings + 1)
    nodes = [np.zeros((1, 2))]
    for k in range(1, rings + 1):
        lo, hi = 1 + 3 * (k - 1) * k, 1 + 3 * k * (k + 1)
        r = math.sqrt((lo + hi) / (2 * total) + 1 / (2 * total * (total - 1)))
        j = np.arange(6 * k)
        theta = 2 * math.pi * (j + 0.5 * (k % 2 == 0)) / (6 * k)
        nodes.append(r * np.stack([np.cos(theta), np.sin(theta)], axis=1))
    return np.concatenate(nodes), np.full(total, math.pi / total)


def _symmetric_norm(M: np.ndarray) -> np.ndarray:
    """l2 induced norm of symmetric 2x2 matrices (..., 2, 2): the largest |eigenvalue|."""
    a, b, d = M[..., 0, 0], 0.5 * (M[..., 0, 1] + M[..., 1, 0]), M[..., 1, 1]
    return np.abs(0.5 * (a + d)) + np.sqrt((0.5 * (a - d)) ** 2 + b * b)


def _surface_contacts(
    mesh: trimesh.Trimesh, points: Any, face_index: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated contact points on the surface, their faces and outward normals."""
    points = check_points(points)
    if face_index is None:
        points, face = closest_surface_points(mesh, points)
    else:
        face = check_face_index(face_index, len(points), len(mesh.faces))
    return points, face, outward_face_normals(mesh)[face]


def conforming_coefficient(
    mesh: trimesh.Trimesh,
    points: Any,
    fingertip: Fingertip | str,
    patch_radius: float,
    *,
    face_index: Any = None,
    node_scale: float = DEFAULT_NODE_SCALE,
    rings: int = DEFAULT_RINGS,
    angle: Any = None,
) -> np.ndarray:
    r"""The surface conforming coefficient c(p, Q) of (a-7), shape (N,), in metres.

    .. math:: c(p, Q) = \iint_{Q} \| dN^o + dN^f \|_2 \, du\, dv

    over the disc Q of radius a = ``patch_radius`` in the tangent plane at p, by
    :func:`disc_quadrature`, with dN^o estimated at the nodes at the scale
    ``node_scale * a`` (module docstring). Normalise with
    :func:`normalized_conforming_coefficient`.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    points : array_like, shape (N, 3)
        Contact centres; projected onto the surface unless ``face_index`` is given.
    fingertip : Fingertip or str
        The fingertip, or its spec (:meth:`Fingertip.parse`).
    patch_radius : float
        a, the radius of the contact patch (m), > 0.
    face_index : array_like of int, shape (N,), optional
        The faces the points lie on (as returned by
        :func:`planner.geometry.sampling.sample_surface_contacts`); skips the projection.
    node_scale : float
        Scale of dN^o at the nodes, as a fraction of a; > 0.
    rings : int
        Rings of the quadrature (``1 + 3 rings (rings + 1)`` nodes).
    angle : array_like, shape (N,), optional
        Per-contact fingertip angle (see :func:`fingertip_shape_operator`).

    Returns
    -------
    c : ndarray, shape (N,)
    """
    mesh = check_mesh(mesh)
    tip = Fingertip.parse(fingertip)
    a = check_positive(patch_radius, "patch_radius")
    node_scale = check_positive(node_scale, "node_scale")
    points, _, normals = _surface_contacts(mesh, points, face_index)
    n = len(points)
    t1, t2 = tangent_basis(normals)
    if angle is not None:
        fingertip_shape_operator(tip, n, angle=angle)  # validates angle

    nodes, weights = disc_quadrature(rings)
    K = len(nodes)
    X = (
        points[:, None, :]
        + a * nodes[None, :, 0, None] * t1[:, None, :]
        + a * nodes[None, :, 1, None] * t2[:, None, :]
    ).reshape(-1, 3)
    dn_field = shape_operator_field(mesh, node_scale * a)
    if tip.k1 == tip.k2:
        k_o = dn_field.principal_at(X).reshape(n, K, 2)
        return isotropic_conforming_coefficient(k_o, tip.k1, a, rings)
    S3, node_normals = dn_field.at(X)
    # carry the node's dN to the contact's tangent plane: rotate (t1, t2) of the contact
    # into the node's tangent plane and take the matrix of dN in the rotated basis
    T = np.repeat(np.stack([t1, t2], axis=-2), K, axis=0)  # (nK, 2, 3) rows
    T_node = _rotate_between(T, np.repeat(normals, K, axis=0), node_normals)
    S_o = T_node @ S3 @ np.swapaxes(T_node, -1, -2)
    S_f = fingertip_shape_operator(tip, n, angle=angle)
    norms = _symmetric_norm(S_o.reshape(n, K, 2, 2) + S_f[:, None])
    return (a * a) * (norms @ weights)


def node_principal_curvatures(
    mesh: trimesh.Trimesh,
    points: Any,
    patch_radius: float,
    *,
    face_index: Any = None,
    node_scale: float = DEFAULT_NODE_SCALE,
    rings: int = DEFAULT_RINGS,
) -> np.ndarray:
    r"""Principal curvatures ``k1 >= k2`` of dN^o at the quadrature nodes of each patch,
    shape (N, K, 2), K = ``1 + 3 rings (rings + 1)``, 1/m.

    The part of (a-7) that depends on the object alone: with
    :func:`isotropic_conforming_coefficient` it gives c for any sphere, cup or pad of patch
    radius a = ``patch_radius``, exactly as :func:`conforming_coefficient` does (which calls
    both). Parameters as in :func:`conforming_coefficient`.
    """
    mesh = check_mesh(mesh)
    a = check_positive(patch_radius, "patch_radius")
    node_scale = check_positive(node_scale, "node_scale")
    points, _, normals = _surface_contacts(mesh, points, face_index)
    t1, t2 = tangent_basis(normals)
    nodes, _ = disc_quadrature(rings)
    X = (
        points[:, None, :]
        + a * nodes[None, :, 0, None] * t1[:, None, :]
        + a * nodes[None, :, 1, None] * t2[:, None, :]
    ).reshape(-1, 3)
    field = shape_operator_field(mesh, node_scale * a)
    return field.principal_at(X).reshape(len(points), len(nodes), 2)


def isotropic_conforming_coefficient(
    k_o: np.ndarray, curvature: float, patch_radius: float, rings: int = DEFAULT_RINGS
) -> np.ndarray:
    r"""c (a-7), shape (N,), of a fingertip with :math:`dN^f = k I` from the object's
    principal curvatures at the nodes, ``k_o`` (N, K, 2) (:func:`node_principal_curvatures`).

    :math:`\|dN^o + k I\|_2 = \max(|k_1^o + k|, |k_2^o + k|)`, which the transport of dN^o
    between tangent planes (a rotation) leaves unchanged, integrated by
    :func:`disc_quadrature`: :math:`c = a^2 \sum_j w_j \max_i |k_{i,j}^o + k|`.
    ``curvature`` k is 1/r for a sphere of radius r, -1/R for a cup, 0 for a pad.
    """
    _, weights = disc_quadrature(rings)
    a = float(patch_radius)
    norms = np.abs(k_o + curvature).max(axis=-1)
    return (a * a) * (norms @ weights)


def normalized_conforming_coefficient(c: Any, patch_radius: float) -> np.ndarray:
    r""":math:`\hat c = c / (\pi a)`, dimensionless (module docstring); a hemisphere of
    radius r on a plane has :math:`\hat c = a / r`."""
    a = check_positive(patch_radius, "patch_radius")
    c = np.asarray(c, dtype=float)
    if np.any(~np.isfinite(c)) or np.any(c < 0):
        raise InputError("c: must be finite and >= 0")
    return c / (math.pi * a)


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
