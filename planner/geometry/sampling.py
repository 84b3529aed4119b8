r"""Candidate contacts on a mesh surface: area-uniform, friction-weighted or antipodal samples.

Every sample is a point on a face, the exact outward normal of that face
(:func:`planner.geometry.surface.outward_face_normals`) and the face index. Randomness is an
argument (``seed``: an int or a :class:`numpy.random.Generator`); the same seed gives the same
samples.

Weights
-------
``"area"``
    Uniform by area: a face is drawn with probability proportional to its area, a point
    inside it uniformly (:func:`planner.geometry.clouds.surface_samples`).
``"mu_e"``
    Density proportional to :math:`\mu_e\,dA`, the effective friction (a-9) of the given
    fingertip and patch radius: area-uniform candidates are accepted with probability
    :math:`\mu_e / \mu_0 = g(\hat c) \le 1` (rejection sampling, exact). Samples move away
    from edges and corners, where Appendix A says grasps are poor.

Antipodal pairs
---------------
With ``antipodal=True`` the samples come in consecutive pairs ``(2i, 2i + 1)``: for an
area-uniform (or friction-weighted) point p with outward normal n, a ray is cast from just
inside p along -n; its first exit point q (normal m) is kept when ``m . n <= -cos(angle)``,
``angle`` = ``antipodal_angle`` (default 10 degrees), i.e. the two normals are opposite within
10 degrees and the segment p q is along both normals within 10 degrees. (Two point contacts
with friction coefficient mu >= tan(10 deg) = 0.18 at such a pair are in force closure.)
Under ``"mu_e"`` a pair is accepted with probability :math:`g_p\,g_q`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import trimesh

from planner.errors import InputError
from planner.geometry.clouds import surface_samples
from planner.geometry.conforming import conforming_coefficient, normalized_conforming_coefficient
from planner.geometry.fingertips import Fingertip
from planner.geometry.friction import friction_law
from planner.geometry.surface import check_mesh, outward_face_normals

__all__ = [
    "DEFAULT_ANTIPODAL_ANGLE",
    "SAMPLE_WEIGHTS",
    "inward_ray_exits",
    "sample_surface_contacts",
]

SAMPLE_WEIGHTS = ("area", "mu_e")
DEFAULT_ANTIPODAL_ANGLE = math.radians(10.0)
"""Largest angle between -n at one end of an antipodal pair and the normal at the other."""
RAY_OFFSET = 1e-7
"""Rays start this far (times the mesh scale) inside the surface."""
MAX_DRAWS_FACTOR = 1000
"""Give up after drawing this many times ``count`` candidates."""


def _generator(seed: Any) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed: expected an int >= 0 or a numpy Generator, got {seed!r}")
    if seed < 0:
        raise InputError(f"seed: must be >= 0, got {seed}")
    return np.random.default_rng(int(seed))


def _friction_factor(
    mesh: trimesh.Trimesh, points: np.ndarray, face: np.ndarray, tip: Fingertip, a: float
) -> np.ndarray:
    """g(c_hat) = mu_e / mu_0 at surface points (a-8)."""
    c = conforming_coefficient(mesh, points, tip, a, face_index=face)
    return friction_law(normalized_conforming_coefficient(c, a))


def inward_ray_exits(
    mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First exit of the inward ray at each point: (hit mask (n,), points (h,3), faces (h,)).

    Rays start ``RAY_OFFSET * scale`` inside the surface; hits on the starting face or
    closer than ``2 * RAY_OFFSET * scale`` to the start are ignored.
    """
    offset = RAY_OFFSET * mesh.scale
    origins = points - offset * normals
    hit_faces, rays, locations = mesh.ray.intersects_id(
        origins, -normals, multiple_hits=True, return_locations=True
    )
    t = np.sum((locations - origins[rays]) * -normals[rays], axis=1)
    valid = (hit_faces != faces[rays]) & (t > 2 * offset)
    hit_faces, rays, locations, t = hit_faces[valid], rays[valid], locations[valid], t[valid]
    order = np.lexsort((t, rays))  # by ray, then by distance
    rays, hit_faces, locations = rays[order], hit_faces[order], locations[order]
    first = np.ones(len(rays), dtype=bool)
    first[1:] = rays[1:] != rays[:-1]
    hit = np.zeros(len(points), dtype=bool)
    hit[rays[first]] = True
    exit_points = np.zeros_like(points)
    exit_faces = np.zeros(len(points), dtype=np.int64)
    exit_points[rays[first]] = locations[first]
    exit_faces[rays[first]] = hit_faces[first]
    return hit, exit_points[hit], exit_faces[hit]


def _sample_count(count: Any) -> int:
    """``count`` as an int, checked >= 0."""
    if isinstance(count, (bool, np.bool_)) or not isinstance(count, (int, np.integer)):
        raise InputError(f"count: expected an int >= 0, got {count!r}")
    count = int(count)
    if count < 0:
        raise InputError(f"count: must be >= 0, got {count}")
    return count


def _weight_inputs(
    weight: str,
    fingertip: Fingertip | str | None,
    patch_radius: float | None,
    mu0: float | None,
) -> tuple[Fingertip | None, float | None]:
    """The fingertip and the patch radius a (m) of ``weight="mu_e"``, (None, None) for
    ``"area"``; the weight checked known and its arguments given, a and mu_0 finite and > 0."""
    if weight not in SAMPLE_WEIGHTS:
        allowed = ", ".join(repr(w) for w in SAMPLE_WEIGHTS)
        raise InputError(f"weight: unknown {weight!r}; allowed: {allowed}")
    tip = a = None
    if weight == "mu_e":
        missing = [
            name
            for name, value in (
                ("fingertip", fingertip),
                ("patch_radius", patch_radius),
                ("mu0", mu0),
            )
            if value is None
        ]
        if missing:
            raise InputError(f"weight='mu_e' needs {', '.join(missing)}")
        assert fingertip is not None and patch_radius is not None and mu0 is not None  # checked
        tip = Fingertip.parse(fingertip)
        a = float(patch_radius)
        if not math.isfinite(a) or a <= 0:
            raise InputError(f"patch_radius: must be a finite number > 0, got {patch_radius!r}")
        mu0 = float(mu0)
        if not math.isfinite(mu0) or mu0 <= 0:
            raise InputError(
                f"mu0: must be a finite number > 0 for weight='mu_e' (mu_e / mu0 is the "
                f"acceptance probability), got {mu0!r}"
            )
    return tip, a


def _antipodal_angle(antipodal_angle: float, antipodal: bool, count: int) -> float:
    """The antipodal test's tolerance (radians) as a float, checked in (0, pi/2), and
    ``count`` checked even, when ``antipodal``."""
    antipodal_angle = float(antipodal_angle)
    if antipodal and not 0 < antipodal_angle < math.pi / 2:
        raise InputError(f"antipodal_angle: must lie in (0, pi/2) radians, got {antipodal_angle}")
    if antipodal and count % 2:
        raise InputError(f"count: must be even with antipodal=True (pairs), got {count}")
    return antipodal_angle


def _antipodal_pairs(
    mesh: trimesh.Trimesh,
    points: np.ndarray,
    face: np.ndarray,
    normals_all: np.ndarray,
    cos_tol: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The antipodal pairs of the candidates ``points`` on faces ``face``: each point and the
    first exit of its inward ray where the normals are opposite within ``cos_tol`` (points
    (p, 2, 3), faces (p, 2))."""
    normals = normals_all[face]
    hit, exit_points, exit_faces = inward_ray_exits(mesh, points, normals, face)
    opposite = np.sum(normals_all[exit_faces] * normals[hit], axis=1) <= -cos_tol
    first = np.stack([points[hit][opposite], exit_points[opposite]], axis=1)
    faces = np.stack([face[hit][opposite], exit_faces[opposite]], axis=1)
    return first, faces


def _friction_accepted(
    mesh: trimesh.Trimesh,
    first: np.ndarray,
    faces: np.ndarray,
    rng: np.random.Generator,
    tip: Fingertip,
    a: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The candidates (single points or pairs, rows of ``first`` and ``faces``) accepted with
    probability mu_e / mu_0 (the product of g over a pair's points)."""
    factor = _friction_factor(mesh, first.reshape(-1, 3), faces.reshape(-1), tip, a)
    accept = rng.random(len(first)) < factor.reshape(len(first), -1).prod(axis=1)
    return first[accept], faces[accept]


def _accepted_samples(
    mesh: trimesh.Trimesh,
    rng: np.random.Generator,
    normals_all: np.ndarray,
    wanted: int,
    weight: str,
    antipodal: bool,
    tip: Fingertip | None,
    a: float | None,
    antipodal_angle: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``wanted`` samples (or antipodal pairs, as consecutive rows) drawn in batches of
    area-uniform candidates, kept when they pass the antipodal test and the friction
    weighting: points (count, 3) and faces (count,)."""
    cos_tol = math.cos(antipodal_angle)
    kept_points: list[np.ndarray] = []
    kept_faces: list[np.ndarray] = []
    found = drawn = 0
    acceptance = 1.0
    while found < wanted:
        if drawn > MAX_DRAWS_FACTOR * max(wanted, 1):
            what = "antipodal pairs" if antipodal else "samples"
            raise InputError(
                f"sample_surface_contacts: found only {found} of {wanted} {what} after "
                f"{drawn} candidates (antipodal_angle={math.degrees(antipodal_angle):.3g} deg)"
            )
        batch = int(min(max(64, 1.2 * (wanted - found) / max(acceptance, 1e-3)), 50_000))
        points, face = surface_samples(mesh, batch, rng)
        drawn += batch
        if antipodal:
            first, faces = _antipodal_pairs(mesh, points, face, normals_all, cos_tol)
        else:
            first, faces = points[:, None, :], face[:, None]
        if weight == "mu_e" and len(first):
            assert tip is not None and a is not None  # set for weight="mu_e" (above)
            first, faces = _friction_accepted(mesh, first, faces, rng, tip, a)
        acceptance = max(len(first) / batch, 1.0 / batch)
        take = min(len(first), wanted - found)
        kept_points.append(first[:take])
        kept_faces.append(faces[:take])
        found += take
    points = np.concatenate(kept_points).reshape(-1, 3) if kept_points else np.zeros((0, 3))
    face = np.concatenate(kept_faces).reshape(-1) if kept_faces else np.zeros(0, np.int64)
    return points, face


def sample_surface_contacts(
    mesh: trimesh.Trimesh,
    count: int,
    *,
    seed: int | np.random.Generator,
    weight: str = "area",
    antipodal: bool = False,
    fingertip: Fingertip | str | None = None,
    patch_radius: float | None = None,
    mu0: float | None = None,
    antipodal_angle: float = DEFAULT_ANTIPODAL_ANGLE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample candidate contact points on the surface (module docstring).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    count : int
        Number of samples (even when ``antipodal``).
    seed : int or numpy.random.Generator
        The randomness; the same seed gives the same samples.
    weight : {"area", "mu_e"}
        Area-uniform, or density proportional to the effective friction mu_e (a-9).
    antipodal : bool
        Return ``count // 2`` antipodal pairs as consecutive rows.
    fingertip, patch_radius, mu0
        Needed by ``weight="mu_e"``: the fingertip (or its spec), the patch radius a (m) and
        the nominal coefficient mu_0 > 0.
    antipodal_angle : float
        Tolerance of the antipodal test (radians, in (0, pi/2)).

    Returns
    -------
    points : ndarray, shape (count, 3)
    normals : ndarray, shape (count, 3)
        Exact outward unit face normals.
    face_index : ndarray of int, shape (count,)

    Raises
    ------
    InputError
        Bad arguments, or no (or too few) antipodal pairs found.
    """
    mesh = check_mesh(mesh)
    count = _sample_count(count)
    rng = _generator(seed)
    tip, a = _weight_inputs(weight, fingertip, patch_radius, mu0)
    antipodal_angle = _antipodal_angle(antipodal_angle, antipodal, count)

    normals_all = outward_face_normals(mesh)
    wanted = count // 2 if antipodal else count
    if weight == "area" and not antipodal:
        points, face = surface_samples(mesh, count, rng)
        return points, normals_all[face], face

    points, face = _accepted_samples(
        mesh, rng, normals_all, wanted, weight, antipodal, tip, a, antipodal_angle
    )
    return points, normals_all[face], face.astype(np.int64)
