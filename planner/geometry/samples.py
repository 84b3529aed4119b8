r"""The project's sample meshes, built from closed forms.

Each builder returns a watertight, consistently wound, outward-facing ``trimesh.Trimesh`` in
metres, with a few thousand faces at most, authored in the frame the task library expects
(``frame: mesh_at_com``): **the origin at the centre of mass** (uniform density) and the axes
below. The files ``meshes/<name>.stl`` are these meshes written by ``meshes/make_samples.py``;
``load_mesh("sample:<name>")`` reads them (or, when the ``meshes`` package is not installed,
builds the same bytes here).

========== ===================================================================================
name       shape, size and axes
========== ===================================================================================
box        0.08 x 0.06 x 0.04 m cuboid, edges along x, y, z
cylinder   radius 0.03 m, height 0.1 m, axis z (64 sides)
sphere     radius 0.04 m (icosphere, 1280 faces)
ellipsoid  semi-axes 0.05, 0.035, 0.025 m along x, y, z
torus      major radius 0.04 m, tube radius 0.01 m, axis z
pencil     hexagonal pencil, 0.15 m long, 7 mm across flats, a conical sharpened tip of 20 mm;
           x along the axis from the lead to the back end (the lead at -x, about 0.081 m from
           the centre of mass), a flat facing +z (scribing.yaml)
peg        cylindrical peg, radius 10 mm, 0.1 m long, 1 mm x 45 deg chamfer at the tip; y along
           the axis pointing out of the hole (the tip at -y), z up (peg_in_hole.yaml)
mug        mug, outer radius 0.04 m, 0.095 m tall, 4 mm wall, 6 mm base, with a handle of
           10.4 mm x 8 mm rounded section on +x; z along the axis out of the opening
           (pour.yaml). One closed manifold surface of genus 1: the handle is stitched into
           holes in the wall, not overlapped with it
========== ===================================================================================
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources

import numpy as np
import trimesh

__all__ = [
    "SAMPLES",
    "Sample",
    "box",
    "cylinder",
    "ellipsoid",
    "mug",
    "peg",
    "pencil",
    "sample_mesh",
    "sample_stl_bytes",
    "sphere",
    "torus",
]


# --------------------------------------------------------------------------------------------
# a closed surface from rings of points
# --------------------------------------------------------------------------------------------


def _ring_surface(
    rings: np.ndarray,
    start_pole: np.ndarray | None = None,
    end_pole: np.ndarray | None = None,
    skip_cells: set[tuple[int, int]] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of the surface through closed rings of points.

    Parameters
    ----------
    rings : ndarray, shape (n, m, 3)
        Ring ``i`` point ``j``; each ring runs counterclockwise about the direction in which
        the rings advance when the outside is on the left of ring ``i -> i + 1`` (the
        orientation of a surface of revolution whose profile goes out from the axis, along the
        outside and back).
    start_pole, end_pole : ndarray, shape (3,), optional
        Close the first (last) ring with a fan to this point.
    skip_cells : set of (i, j), optional
        Quads between ring i and i + 1, points j and j + 1, left out (holes).

    Returns
    -------
    vertices : ndarray, shape (n m [+ 2], 3)
    faces : ndarray of int, shape (k, 3), wound so that the normals point outwards.
    """
    n, m, _ = rings.shape
    index = np.arange(n * m).reshape(n, m)
    vertices = [rings.reshape(-1, 3)]
    faces = []
    skip = skip_cells or set()
    for i in range(n - 1):
        for j in range(m):
            if (i, j) in skip:
                continue
            a, b = index[i, j], index[i, (j + 1) % m]
            c, d = index[i + 1, j], index[i + 1, (j + 1) % m]
            faces.extend([(a, b, c), (b, d, c)])
    count = n * m
    if start_pole is not None:
        vertices.append(np.reshape(start_pole, (1, 3)))
        faces.extend((count, index[0, (j + 1) % m], index[0, j]) for j in range(m))
        count += 1
    if end_pole is not None:
        vertices.append(np.reshape(end_pole, (1, 3)))
        faces.extend((count, index[-1, j], index[-1, (j + 1) % m]) for j in range(m))
    return np.concatenate(vertices), np.array(faces, dtype=np.int64)


def _revolved(profile: np.ndarray, sections: int, axis: str = "z") -> trimesh.Trimesh:
    """The closed surface of revolution of a profile (r, s) that starts and ends on the axis.

    The profile runs from the axis, out along the outside of the solid and back to the axis
    (counterclockwise in the (r, s) half-plane), so the normals point outwards. ``axis`` is the
    axis of revolution, "z" or "y" (then the angle runs from z towards x).
    """
    inner = profile[1:-1]
    angle = 2 * np.pi * np.arange(sections) / sections
    radial = _radial_directions(angle, axis)
    along = _unit(axis)
    rings = inner[:, None, 0, None] * radial[None] + inner[:, None, 1, None] * along
    vertices, faces = _ring_surface(rings, profile[0, 1] * along, profile[-1, 1] * along)
    return trimesh.Trimesh(vertices, faces, process=False)


def _radial_directions(angle: np.ndarray, axis: str) -> np.ndarray:
    """Unit vectors, shape (k, 3), counterclockwise about ``axis`` at ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    zero = np.zeros_like(angle)
    if axis == "z":
        return np.stack([c, s, zero], axis=1)
    if axis == "y":
        return np.stack([s, zero, c], axis=1)
    return np.stack([zero, c, s], axis=1)  # about x: from y towards z


def _unit(axis: str) -> np.ndarray:
    return np.eye(3)["xyz".index(axis)]


def _at_com(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh translated so that its centre of mass (uniform density) is the origin."""
    centre = trimesh.triangles.mass_properties(mesh.triangles, skip_inertia=True).center_mass
    return trimesh.Trimesh(mesh.vertices - centre, mesh.faces, process=False)


# --------------------------------------------------------------------------------------------
# the primitives
# --------------------------------------------------------------------------------------------


def box(extents: tuple[float, float, float] = (0.08, 0.06, 0.04)) -> trimesh.Trimesh:
    """A cuboid centred at the origin with edges along x, y, z (m), 12 faces."""
    return _clean(trimesh.creation.box(extents=extents))


def cylinder(radius: float = 0.03, height: float = 0.1, sections: int = 64) -> trimesh.Trimesh:
    """A circular cylinder of axis z centred at the origin (m)."""
    return _clean(trimesh.creation.cylinder(radius=radius, height=height, sections=sections))


def sphere(radius: float = 0.04, subdivisions: int = 3) -> trimesh.Trimesh:
    """An icosphere of the given radius centred at the origin (20 * 4**subdivisions faces)."""
    return _clean(trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius))


def ellipsoid(semi_axes: tuple[float, float, float] = (0.05, 0.035, 0.025)) -> trimesh.Trimesh:
    """An ellipsoid with the given semi-axes along x, y, z (m): a scaled icosphere."""
    unit = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    return _clean(trimesh.Trimesh(unit.vertices * np.asarray(semi_axes), unit.faces))


def torus(major: float = 0.04, minor: float = 0.01) -> trimesh.Trimesh:
    """A torus of axis z centred at the origin: tube of radius ``minor`` around a circle of
    radius ``major`` in the xy plane (m)."""
    mesh = trimesh.creation.torus(
        major_radius=major, minor_radius=minor, major_sections=48, minor_sections=24
    )
    return _clean(mesh)


def _clean(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A plain copy (merged vertices, no visuals) with its centre of mass at the origin."""
    return _at_com(trimesh.Trimesh(mesh.vertices, mesh.faces, process=True))


# --------------------------------------------------------------------------------------------
# the task objects
# --------------------------------------------------------------------------------------------


def pencil(
    length: float = 0.15,
    across_flats: float = 0.007,
    tip_length: float = 0.020,
    per_side: int = 6,
) -> trimesh.Trimesh:
    """A hexagonal pencil with a sharpened conical tip (scribing.yaml's axes).

    The surface is, in cylindrical coordinates about the pencil axis,
    ``r(x, phi) = min(r_hex(phi), R x / tip_length)`` with ``R`` the hexagon's circumradius
    and ``x`` measured from the point: the cone cuts the hexagonal prism in the scalloped curve
    of a real sharpened pencil. Axes: x along the pencil from the lead (at -x) to the back
    end, a flat of the hexagon facing +z; origin at the centre of mass.

    Parameters
    ----------
    length, across_flats, tip_length : float
        Overall length, the distance between opposite flats and the length of the cone (m).
    per_side : int
        Points per side of the hexagon around the axis.
    """
    apothem = across_flats / 2
    circumradius = apothem / math.cos(math.pi / 6)
    phi = 2 * np.pi * np.arange(6 * per_side) / (6 * per_side)  # corner at phi = 0 (+y)
    sector = np.mod(phi, np.pi / 3) - np.pi / 6
    r_hex = apothem / np.cos(sector)
    kinks = np.unique(np.round(tip_length * r_hex / circumradius, 12))
    tip = np.linspace(0, tip_length, 13)[1:]
    prism = np.linspace(tip_length, length, round((length - tip_length) / 0.005) + 1)
    x = np.unique(np.round(np.concatenate([tip, kinks, prism]), 12))
    radius = np.minimum(r_hex[None, :], circumradius * x[:, None] / tip_length)
    radial = _radial_directions(phi, "x")
    rings = radius[:, :, None] * radial[None] + x[:, None, None] * np.array([1.0, 0.0, 0.0])
    vertices, faces = _ring_surface(rings, np.zeros(3), np.array([length, 0.0, 0.0]))
    return _at_com(trimesh.Trimesh(vertices, faces, process=False))


def peg(radius: float = 0.010, length: float = 0.100, chamfer: float = 0.001) -> trimesh.Trimesh:
    """A cylindrical peg with a chamfered tip (peg_in_hole.yaml's axes).

    Axes: y along the peg axis, pointing out of the hole, the chamfered tip at -y; z up; x
    across. Origin at the centre of mass.
    """
    half = length / 2
    profile = np.array(
        [
            [0.0, -half],
            [radius - chamfer, -half],
            [radius, -half + chamfer],
            [radius, half],
            [0.0, half],
        ]
    )
    return _at_com(_revolved(profile, sections=64, axis="y"))


def mug(
    radius: float = 0.040,
    height: float = 0.095,
    wall: float = 0.004,
    base: float = 0.006,
    sections: int = 48,
) -> trimesh.Trimesh:
    """A mug: a revolved cup with a handle on +x, one closed manifold surface (pour.yaml).

    The cup is a surface of revolution about z (outer radius ``radius``, rounded rim, inner
    fillet at the floor). The handle is a tube along a D-shaped path in the xz plane whose end
    rings are the boundaries of two rectangular holes cut in the outer wall's grid (two sectors
    wide, 8 mm tall), so the result is closed, manifold and of genus 1 (Euler number 0) without
    a boolean union. The tube's section is rounded (a superellipse) away from the wall. Axes: z
    along the axis out of the opening; the handle on +x; origin at the centre of mass.
    """
    dz, half_rows = 0.002, 2  # the handle's holes: 4 rows of 2 mm, two sectors wide
    z_top, z_bottom = 0.070, 0.025
    offsets = dz * np.arange(-half_rows, half_rows + 1)
    handle_levels = [z + o for z in (z_bottom, z_top) for o in offsets]
    profile = _mug_profile(radius, height, wall, base, handle_levels)
    angle = 2 * np.pi * np.arange(sections) / sections  # sector 0 spans [0, 2 pi / sections]
    radial = _radial_directions(angle, "z")
    inner = profile[1:-1]
    rings = inner[:, None, 0, None] * radial[None] + inner[:, None, 1, None] * _unit("z")
    level_row = {round(z, 9): i for i, (r, z) in enumerate(inner) if abs(r - radius) < 1e-12}
    holes = [
        [level_row[round(z_c + dz * k, 9)] for k in range(-half_rows, half_rows + 1)]
        for z_c in (z_top, z_bottom)
    ]
    skip = {(i, j) for rows in holes for i in rows[:-1] for j in (sections - 1, 0)}
    vertices, faces = _ring_surface(
        rings, np.array([0.0, 0.0, profile[0, 1]]), np.array([0.0, 0.0, profile[-1, 1]]), skip
    )
    index = np.arange(len(inner) * sections).reshape(len(inner), sections)
    loops = [_hole_loop(index, rows, sections) for rows in holes]
    tube = _handle_rings(vertices, loops, radius, z_top, z_bottom)
    vertices, faces = _stitched_tube(vertices, faces, loops, tube)
    return _at_com(trimesh.Trimesh(vertices, faces, process=False))


def _mug_profile(
    radius: float, height: float, wall: float, base: float, handle_levels: list[float]
) -> np.ndarray:
    """The mug's (r, z) profile, from the outer base centre around the outside and the rim,
    down the inside to the inner floor's centre (counterclockwise)."""
    fillet = 0.003
    bottom = [[0.0, 0.0]] + [[r, 0.0] for r in np.linspace(0, radius - fillet, 4)[1:]]
    corner = [
        [radius - fillet + fillet * math.sin(t), fillet - fillet * math.cos(t)]
        for t in np.linspace(0, math.pi / 2, 4)[1:]
    ]
    wall_levels = np.unique(
        np.round(np.concatenate([np.arange(0.01, height - wall / 2, 0.01), handle_levels]), 9)
    )
    wall_levels = wall_levels[(wall_levels > fillet) & (wall_levels < height - wall / 2)]
    outside = [[radius, z] for z in wall_levels]
    rim_centre = radius - wall / 2
    rim = [
        [rim_centre + (wall / 2) * math.cos(t), height - wall / 2 + (wall / 2) * math.sin(t)]
        for t in np.linspace(0, math.pi, 5)
    ]
    inner_r = radius - wall
    inside = [[inner_r, z] for z in np.arange(height - wall, base + fillet, -0.02)]
    inner_corner = [
        [inner_r - fillet + fillet * math.cos(t), base + fillet - fillet * math.sin(t)]
        for t in np.linspace(0, math.pi / 2, 4)
    ]
    floor = [[r, base] for r in np.linspace(inner_r - fillet, 0, 4)[1:]]
    return np.array(bottom + corner + outside + rim + inside + inner_corner + floor)


def _hole_loop(index: np.ndarray, rows: list[int], sections: int) -> np.ndarray:
    """Vertex indices around the hole of rows ``rows[0]..rows[-1]`` and sectors -1, 0.

    The loop runs counterclockwise seen from outside the mug (from +x), i.e. the way the
    wall's remaining faces do not traverse it, which is the way the tube must.
    """
    left, middle, right = sections - 1, 0, 1  # angles -1, 0, +1 sector
    bottom, top = rows[0], rows[-1]
    path = [index[bottom, left], index[bottom, middle], index[bottom, right]]
    path += [index[i, right] for i in rows[1:]]
    path += [index[top, middle], index[top, left]]
    path += [index[i, left] for i in reversed(rows[1:-1])]
    return np.array(path)


def _handle_rings(
    vertices: np.ndarray, loops: list[np.ndarray], radius: float, z_top: float, z_bottom: float
) -> np.ndarray:
    """The tube's intermediate rings, shape (k, n, 3), from the top hole to the bottom hole.

    The path leaves the wall along +x at ``z_top``, turns down a half circle and returns along
    -x at ``z_bottom``. A section point's coordinates (u along y, v along the path normal
    ``t x y``) are those of its top-hole loop vertex, blended into a superellipse away from
    the wall.
    """
    top = vertices[loops[0]]
    u, v = top[:, 1], top[:, 2] - z_top
    rounded_u, rounded_v = _superellipse(u, v)
    straight, turn = 0.008, (z_top - z_bottom) / 2
    centre = np.array([radius + straight, 0.0, (z_top + z_bottom) / 2])
    stations = []
    for s in (0.002, 0.005, straight):
        stations.append((np.array([radius + s, 0.0, z_top]), np.array([1.0, 0.0, 0.0])))
    for a in np.linspace(np.pi / 2, -np.pi / 2, 19)[1:-1]:
        point = centre + turn * np.array([math.cos(a), 0.0, math.sin(a)])
        stations.append((point, np.array([math.sin(a), 0.0, -math.cos(a)])))
    for s in (straight, 0.005, 0.002):
        stations.append((np.array([radius + s, 0.0, z_bottom]), np.array([-1.0, 0.0, 0.0])))
    rings = []
    for k, (point, tangent) in enumerate(stations):
        blend = min(k, len(stations) - 1 - k, 2) / 2
        su = (1 - blend) * u + blend * rounded_u
        sv = (1 - blend) * v + blend * rounded_v
        normal = np.cross(tangent, [0.0, 1.0, 0.0])
        rings.append(point + su[:, None] * np.array([0.0, 1.0, 0.0]) + sv[:, None] * normal)
    return np.array(rings)


def _superellipse(u: np.ndarray, v: np.ndarray, power: float = 4.0) -> tuple:
    """Points of the superellipse |u/a|^p + |v/b|^p = 1 at the angles of (u, v)."""
    a, b = np.abs(u).max(), np.abs(v).max()
    angle = np.arctan2(v / b, u / a)
    c, s = np.cos(angle), np.sin(angle)
    return a * np.sign(c) * np.abs(c) ** (2 / power), b * np.sign(s) * np.abs(s) ** (2 / power)


def _stitched_tube(
    vertices: np.ndarray, faces: np.ndarray, loops: list[np.ndarray], tube: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Join the tube rings to the two hole loops: top loop, rings, bottom loop."""
    n = len(loops[0])
    start = len(vertices)
    ring_index = start + np.arange(tube.shape[0] * n).reshape(tube.shape[0], n)
    bottom = _matching_loop(vertices, loops[1], tube[-1])
    chain = [loops[0], *ring_index, bottom]
    new_faces = []
    for p, q in itertools.pairwise(chain):
        for j in range(n):
            a, b = p[j], p[(j + 1) % n]
            c, d = q[j], q[(j + 1) % n]
            new_faces.extend([(a, b, c), (b, d, c)])
    vertices = np.concatenate([vertices, tube.reshape(-1, 3)])
    return vertices, np.concatenate([faces, np.array(new_faces, dtype=np.int64)])


def _matching_loop(vertices: np.ndarray, loop: np.ndarray, last_ring: np.ndarray) -> np.ndarray:
    """The bottom hole's loop vertices in the order of the tube's last ring (nearest point)."""
    points = vertices[loop]
    order = [int(np.argmin(np.linalg.norm(points - p, axis=1))) for p in last_ring]
    if len(set(order)) != len(loop):
        raise RuntimeError("mug: the handle's end ring does not match the bottom hole")
    return loop[order]


# --------------------------------------------------------------------------------------------
# the registry
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Sample:
    """A sample mesh: its builder and a one-line description. Calling it builds the mesh."""

    build: Callable[[], trimesh.Trimesh]
    description: str

    def __call__(self) -> trimesh.Trimesh:
        return self.build()


SAMPLES: dict[str, Sample] = {
    "box": Sample(box, "cuboid 0.08 x 0.06 x 0.04 m, edges along x, y, z"),
    "cylinder": Sample(cylinder, "cylinder r 0.03 m, h 0.1 m, axis z"),
    "sphere": Sample(sphere, "sphere r 0.04 m (icosphere, 1280 faces)"),
    "ellipsoid": Sample(ellipsoid, "ellipsoid, semi-axes 0.05, 0.035, 0.025 m on x, y, z"),
    "torus": Sample(torus, "torus, major r 0.04 m, tube r 0.01 m, axis z"),
    "pencil": Sample(
        pencil, "hexagonal pencil 0.15 m, 7 mm across flats, x from the lead (-x) to the back"
    ),
    "peg": Sample(peg, "peg r 10 mm, 0.1 m, chamfered tip at -y, y out of the hole"),
    "mug": Sample(mug, "mug r 0.04 m, 0.095 m tall, handle on +x, z out of the opening"),
}
"""Every sample: name -> (builder, description). ``SAMPLES[name]()`` builds the mesh."""


def sample_mesh(name: str) -> trimesh.Trimesh:
    """Build the sample ``name`` (a key of :data:`SAMPLES`)."""
    return SAMPLES[name]()


def sample_stl_bytes(name: str) -> bytes:
    """The binary STL of sample ``name``: the shipped ``meshes/<name>.stl`` when the ``meshes``
    package is importable, else the same bytes built here."""
    try:
        shipped = resources.files("meshes").joinpath(f"{name}.stl")
        if shipped.is_file():
            return shipped.read_bytes()
    except (ModuleNotFoundError, TypeError, OSError):
        pass
    return stl_bytes(sample_mesh(name))


def stl_bytes(mesh: trimesh.Trimesh) -> bytes:
    """A mesh as binary STL (zero header, float32 coordinates): deterministic bytes."""
    return trimesh.exchange.stl.export_stl(mesh)
