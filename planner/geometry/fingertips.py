r"""Fingertips of Appendix A: a fingertip's second-order shape at the contact, its spec
(``sphere:R``, ``cup:R``, ``pad`` or ``general:K1,K2[,ANGLE]``) and its shape operator
dN^f, the fingertip's term of the conforming coefficient c (a-7)
(:mod:`planner.geometry.conforming`).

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.geometry.surface import check_positive

__all__ = ["Fingertip", "fingertip_shape_operator"]

FINGERTIP_KINDS = ("sphere", "cup", "pad", "general")
_SPEC_HELP = (
    "expected 'sphere:R' (hemispherical fingertip of radius R > 0, m), 'cup:R' (concave "
    "spherical cup of radius R > 0), 'pad' (flat), or 'general:K1,K2[,ANGLE]' (principal "
    "curvatures in 1/m, positive where convex, ANGLE of the first principal direction from "
    "the object's t1 in radians)"
)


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
