r"""Drawings of a grasp: a 3-D scene (glTF) and a static picture (PNG).

What is drawn, and where
------------------------
Everything is expressed in the **object frame O**, the frame of the mesh and of the contacts.
The hand is placed by ``X_PO`` (4x4), the object's pose in the palm frame P, so palm-frame
geometry ``x_P`` is drawn at ``x_O = inv(X_PO) x_P``. Planar hands (``hand.planar``) are drawn
in 3-D as they are (their chains lie in the palm's x-y plane, z = 0); their ``X_PO`` is still
a 4x4 (embed an SE(2) pose yourself).

- ``object``: the mesh, light grey and semi-transparent.
- ``palm``: the palm capsules and collision shapes (blue-grey), all in one mesh; a hand
  without palm geometry gets a small marker sphere at the palm origin instead.
- ``<finger>.<joint>[j]``: the link capsules, blue-grey, named as
  :func:`planner.hands.collision.capsule_names` (the joint whose moving frame carries them);
  ``<finger>.<joint>``: the link's other collision shapes (boxes, cylinders, ellipsoids,
  convex meshes), in one mesh.
- ``<finger>.tip``: the fingertip spheres (orange), centred on the fingertip frames of
  :func:`planner.hands.kinematics.forward_kinematics`; fingertips of radius 0 (points, pads)
  get a marker of 1% of the hand's reach.
- ``hand/visual/palm[k]``, ``hand/visual/<finger>.<joint>[k]``: the hand's visual meshes
  (``Hand.visuals``, imported from a URDF's ``<visual>`` elements or an MJCF's non-colliding
  geoms), light grey, the k-th of that link, placed by the same forward kinematics as the
  collision geometry; drawn as the file has them (a mesh is not replaced by its hull).

The hand's collision nodes (palm, links, fingertips) are children of the empty node
``hand/collision``, the visual ones of ``hand/visual``, both children of ``hand``: a viewer
shows or hides either group at once.

- ``contact[i]``: the contact points, small red spheres.
- ``cone[i]``: the linearised friction cone at contact i, green and semi-transparent. Its
  apex is at the contact and it opens outwards, on the finger's side: the base centre is at
  ``p_i + h n_i`` (``n_i`` the outward normal, ``h`` the cone height) and the base radius is
  ``h mu_i``, so the half-angle is ``atan(mu_i)``. The lines from the apex through the base
  vertices are the lines of action of the primitive forces
  :func:`planner.contacts.cone_edges` (inscribed, contact frames of
  :func:`planner.contacts.contact_frames`), which push along ``-n_i`` into the object. The
  mesh's vertex 0 is the apex, then the ring of ``cone_edges`` base vertices, then (spatial
  cones) the base centre. Planar hands get the planar cone, a flat triangle in the x-y plane
  with its two exact edges.

How the grasp is taken (:mod:`planner.taking`, drawn when the grasp carries it, see
:func:`taking_overlays`):

- ``pregrasp.<node>``: the hand at its pre-grasp posture (fingers opened off the contacts),
  translucent blue, node names as above with the prefix.
- ``approach``: an arrow (purple) along the palm's approach, from the retreated palm origin
  to the palm origin at the grasp.
- ``force[i]``: the squeeze force of contact i on the object (red arrow from the contact,
  pointing into the object), the largest as long as the cones are high.

Scene geometry is baked in O (every node transform is the identity), coloured with glTF PBR
materials (transparent ones with ``alphaMode`` BLEND), so that :func:`write_scene` gives a GLB
any glTF viewer shows as intended. :func:`render_png` draws the same grasp with matplotlib
(no pyplot, the Agg canvas: headless and without touching the global backend), its collision
geometry and, where the hand has them, its visual meshes as light translucent surfaces
(decimated; artists ``gid`` ``hand/visual/<name>``); :func:`render_grid_png` draws several
grasps side by side, one panel each, with the same code as :func:`render_png`'s first view.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypedDict, cast

import numpy as np
import trimesh
from numpy.typing import ArrayLike
from trimesh.visual.material import PBRMaterial

from planner.contacts import cone_edges as _primitive_forces
from planner.contacts import contact_frames
from planner.errors import InputError
from planner.geometry.mesh import ObjectMesh
from planner.hands.collision import capsule_names
from planner.hands.kinematics import forward_kinematics, joint_frames
from planner.hands.model import Capsule, Hand
from planner.hands.shapes import shape_mesh, visual_mesh
from planner.tolerances import PLANAR_TOL, RIGID_TOL
from planner.transforms import se3_inverse

__all__ = [
    "COLOURS",
    "MAX_GRID_PANELS",
    "grasp_scene",
    "render_grid_png",
    "render_png",
    "taking_overlays",
    "write_scene",
]

COLOURS: dict[str, tuple[int, int, int, int]] = {
    "object": (200, 200, 200, 110),
    "link": (96, 125, 139, 255),
    "visual": (176, 190, 197, 255),
    "fingertip": (255, 152, 0, 255),
    "contact": (220, 30, 30, 255),
    "cone": (40, 180, 70, 110),
    "pregrasp": (66, 133, 244, 70),
    "approach": (123, 31, 162, 255),
    "force": (229, 57, 53, 255),
}
"""RGBA (0-255) of each kind of node."""

_MAX_PNG_FACES = 3000
_MAX_PNG_VISUAL_FACES = 6000  # every visual mesh of the hand together, in a PNG
_MIN_PNG_VISUAL_FACES = 60  # one visual mesh at least (a box has 12)
_VISUAL_ALPHA = 0.3  # the visual meshes' opacity in a PNG
_CONE_HEIGHT_FRACTION = 0.25  # of the mesh's size (_size: the same in every frame)
_CONTACT_FRACTION = 0.015  # contact marker radius, of the mesh's size
_MARKER_FRACTION = 0.01  # point-fingertip marker radius, of the hand's reach
MAX_GRID_PANELS = 12
"""Panels of :func:`render_grid_png` at most."""


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------


def _mesh(mesh_O: Any) -> trimesh.Trimesh:
    if isinstance(mesh_O, ObjectMesh):
        mesh_O = mesh_O.mesh
    if not isinstance(mesh_O, trimesh.Trimesh):
        raise TypeError(
            f"mesh_O: expected a trimesh.Trimesh or ObjectMesh, got {type(mesh_O).__name__}"
        )
    if len(mesh_O.faces) == 0 or not np.all(np.isfinite(mesh_O.vertices)):
        raise InputError("mesh_O: the mesh must have faces and finite vertices")
    return mesh_O


def _finite(value: ArrayLike, name: str, shape: tuple) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers, got {value!r}") from None
    wanted = tuple(a.shape[i] if s is None and i < a.ndim else s for i, s in enumerate(shape))
    if a.shape != wanted:
        text = "(" + ", ".join("k" if s is None else str(s) for s in shape)
        text += ",)" if len(shape) == 1 else ")"
        raise InputError(f"{name}: expected shape {text}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: values must be finite (no nan or inf)")
    return a


def _rigid(X_PO: ArrayLike) -> np.ndarray:
    X = _finite(X_PO, "X_PO", (4, 4))
    R = X[:3, :3]
    if np.abs(X[3] - [0.0, 0.0, 0.0, 1.0]).max() > RIGID_TOL:
        raise InputError(f"X_PO: the last row must be [0, 0, 0, 1], got {X[3].tolist()}")
    if np.abs(R.T @ R - np.eye(3)).max() > RIGID_TOL or abs(np.linalg.det(R) - 1) > RIGID_TOL:
        raise InputError(
            "X_PO: the upper-left 3x3 block must be a rotation (R^T R = I, det R = +1); "
            "X_PO is the object's pose in the palm frame, a rigid transform"
        )
    return X


def _joint_values(hand: Hand, q: ArrayLike) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (hand.dof,):
        raise InputError(
            f"q: expected shape ({hand.dof},) for hand {hand.name!r} "
            f"(joints {', '.join(hand.joint_names)}), got {q.shape}"
        )
    return _finite(q, "q", (hand.dof,))


def _contacts(
    points: ArrayLike, normals: ArrayLike, mu: ArrayLike, planar: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = _finite(points, "contact_points_O", (None, 3))
    n = _finite(normals, "contact_normals_O", (None, 3))
    if n.shape != p.shape:
        raise InputError(
            f"contact_normals_O: expected one normal per contact point, shape {p.shape}, "
            f"got {n.shape}"
        )
    length = np.linalg.norm(n, axis=1)
    if np.any(length < 1e-12):
        raise InputError("contact_normals_O: zero vector; each normal must have non-zero length")
    n = n / length[:, None]
    if planar and np.any(np.abs(n[:, 2]) > PLANAR_TOL):
        raise InputError("contact_normals_O: a planar hand's normals must lie in the x-y plane")
    mu = np.asarray(mu, dtype=float)
    if mu.ndim == 0:
        mu = np.full(len(p), float(mu))
    mu = _finite(mu, "mu", (len(p),))
    if np.any(mu < 0):
        raise InputError(f"mu: friction coefficients must be >= 0, got {mu.tolist()}")
    return p, n, mu


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.number):
        raise InputError(f"{name}: expected a positive number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{name}: expected a positive finite number, got {value!r}")
    return float(value)


def _count(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise InputError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def _suffix(path: str | os.PathLike, suffix: str) -> Path:
    path = Path(path)
    if path.suffix.lower() != suffix:
        raise InputError(f"path: {str(path)!r} must end in {suffix} (the only format written)")
    return path


# --------------------------------------------------------------------------------------------
# the grasp's geometry in O, shared by the scene and the picture
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Grasp:
    """Everything to draw, in O. ``segments`` (c, 2, 3) capsule axes with ``radii`` (c,),
    ``names`` (c,) node names ("palm" for palm capsules); ``tips`` (k, 3) and ``tip_radii``
    (k,) (zero radii already replaced by the marker); ``cones`` list of (v, 3) vertex arrays
    (apex, ring, base centre for spatial cones)."""

    mesh: trimesh.Trimesh
    segments: np.ndarray
    radii: np.ndarray
    names: tuple[str, ...]
    tips: np.ndarray
    tip_names: tuple[str, ...]
    tip_radii: np.ndarray
    points: np.ndarray
    contact_radius: float
    cones: tuple[np.ndarray, ...]
    planar: bool
    shapes: tuple[tuple[str, trimesh.Trimesh], ...] = ()
    """(node name, mesh in O) of every box, cylinder, ellipsoid and mesh collision shape."""
    visuals: tuple[tuple[str, trimesh.Trimesh], ...] = ()
    """(node name, mesh in O) of every visual shape (``Hand.visuals``)."""
    cone_height: float = 0.0
    marker: float = 0.0


def _to_O(X_OP: np.ndarray, x_P: np.ndarray) -> np.ndarray:
    return x_P @ X_OP[:3, :3].T + X_OP[:3, 3]


def _capsule_segments(hand: Hand, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Capsule axes in P (c, 2, 3), radii (c,) and node names, palm capsules first."""
    frames = joint_frames(hand, q)
    owned: list[tuple[np.ndarray, Capsule]] = [(np.eye(4), c) for c in hand.palm_capsules]
    owned += [(frames[i][c.joint], c) for i, f in enumerate(hand.fingers) for c in f.capsules]
    names = ["palm" if n.startswith("palm[") else n for n in capsule_names(hand)]
    ends = [[X[:3, :3] @ c.a + X[:3, 3], X[:3, :3] @ c.b + X[:3, 3]] for X, c in owned]
    segments = np.array(ends, dtype=float).reshape(-1, 2, 3)
    return segments, np.array([c.radius for _, c in owned], dtype=float), names


def _shape_meshes(hand: Hand, q: np.ndarray, X_OP: np.ndarray) -> tuple:
    """(node name, mesh in O) of every non-capsule collision shape: the palm's under "palm",
    a link's under ``<finger>.<joint>`` of the joint whose moving frame carries it."""
    frames = joint_frames(hand, q)
    out = []
    for shape in hand.palm_shapes:
        out.append(("palm", shape_mesh(shape).apply_transform(X_OP)))
    for i, finger in enumerate(hand.fingers):
        for shape in finger.shapes:
            name = f"{finger.name}.{finger.all_joints[shape.joint].name}"
            out.append((name, shape_mesh(shape).apply_transform(X_OP @ frames[i][shape.joint])))
    return tuple(out)


def _visual_meshes(hand: Hand, q: np.ndarray, X_OP: np.ndarray) -> tuple:
    """(node name, mesh in O) of every visual shape (``Hand.visuals``): ``palm[k]`` or
    ``<finger>.<joint>[k]``, the k-th visual of that link."""
    frames = joint_frames(hand, q) if hand.visuals else []
    out: list[tuple[str, trimesh.Trimesh]] = []
    count: dict[str, int] = {}
    for visual in hand.visuals:
        if visual.finger < 0:
            link, X = "palm", np.eye(4)
        else:
            finger = hand.fingers[visual.finger]
            link = f"{finger.name}.{finger.all_joints[visual.shape.joint].name}"
            X = frames[visual.finger][visual.shape.joint]
        k = count[link] = count.get(link, -1) + 1
        out.append((f"{link}[{k}]", visual_mesh(visual.shape).apply_transform(X_OP @ X)))
    return tuple(out)


def _cone_vertices(p: np.ndarray, n: np.ndarray, mu: float, h: float, edges: int, planar: bool):
    """Apex, base ring (and base centre, spatial) of one cone; see the module docstring."""
    if planar:
        R = contact_frames(n[:2], inward=False)
        d = (R @ _primitive_forces("pcwf", mu, planar=True)).T  # (2, 2) force directions
        ring = p - h * np.column_stack([d, np.zeros(2)])
        return np.vstack([p, ring])
    R = contact_frames(n, inward=False)[:, [2, 0, 1]]  # force coordinates: normal, x, y
    ring = p - h * (R @ _primitive_forces("pcwf", mu, edges=edges)).T
    return np.vstack([p, ring, p + h * n])


def _grasp(mesh_O, hand, q, X_PO, points, normals, mu, cone_height, cone_edges) -> _Grasp:
    """Validate every input, then place everything in O."""
    mesh = _mesh(mesh_O)
    if not isinstance(hand, Hand):
        raise TypeError(f"hand: expected a planner.hands.model.Hand, got {type(hand).__name__}")
    q = _joint_values(hand, q)
    X_OP = se3_inverse(_rigid(X_PO))
    p, n, mu = _contacts(points, normals, mu, hand.planar)
    edges = _count(cone_edges, "cone_edges", 3)
    diagonal = _size(mesh.vertices)
    h = _CONE_HEIGHT_FRACTION * diagonal if cone_height is None else cone_height
    h = _positive(h, "cone_height")

    segments_P, _, _ = _capsule_segments(hand, q)
    tips_P = forward_kinematics(hand, q)[:, :3, 3]
    reach = np.linalg.norm(np.vstack([segments_P.reshape(-1, 3), tips_P]), axis=1).max()
    marker = _MARKER_FRACTION * (reach if reach > 0 else diagonal)
    cones = tuple(_cone_vertices(p[i], n[i], mu[i], h, edges, hand.planar) for i in range(len(p)))
    return _Grasp(
        mesh=mesh,
        points=p,
        contact_radius=_CONTACT_FRACTION * diagonal,
        cones=cones,
        planar=hand.planar,
        cone_height=h,
        marker=marker,
        **_posed(hand, q, X_OP, marker),
    )


def _size(vertices: np.ndarray) -> float:
    """Twice the largest distance of a vertex from the vertices' mean: a size that, unlike a
    bounding box's diagonal, is the same in every frame (a picture in M is the one in O
    moved)."""
    return 2.0 * float(np.linalg.norm(vertices - vertices.mean(axis=0), axis=1).max())


def _posed(hand: Hand, q: np.ndarray, X_OP: np.ndarray, marker: float) -> dict[str, Any]:
    """The hand's capsules, fingertips and shapes at posture q, in O (fields of _Grasp);
    zero radii drawn as markers of radius ``marker``, and a marker at the palm origin when
    the palm has no geometry."""
    segments_P, radii, names = _capsule_segments(hand, q)
    radii = np.where(radii > 0, radii, marker)
    if not hand.palm_capsules and not hand.palm_shapes:  # a marker at the palm origin
        segments_P = np.vstack([np.zeros((1, 2, 3)), segments_P])
        radii, names = np.concatenate([[marker], radii]), ["palm", *names]
    tip_radii = np.array([f.fingertip.radius for f in hand.fingers], dtype=float)
    return {
        "segments": _to_O(X_OP, segments_P),
        "radii": radii,
        "names": tuple(names),
        "tips": _to_O(X_OP, forward_kinematics(hand, q)[:, :3, 3]),
        "tip_names": tuple(f"{f.name}.tip" for f in hand.fingers),
        "tip_radii": np.where(tip_radii > 0, tip_radii, marker),
        "shapes": _shape_meshes(hand, q, X_OP),
        "visuals": _visual_meshes(hand, q, X_OP),
    }


# --------------------------------------------------------------------------------------------
# the scene
# --------------------------------------------------------------------------------------------


def _coloured(mesh: trimesh.Trimesh, kind: str) -> trimesh.Trimesh:
    rgba = COLOURS[kind]
    mesh.visual = trimesh.visual.TextureVisuals(
        material=PBRMaterial(
            name=kind,
            baseColorFactor=list(rgba),
            metallicFactor=0.0,
            roughnessFactor=0.8,
            alphaMode="BLEND" if rgba[3] < 255 else "OPAQUE",
            doubleSided=kind in ("object", "cone"),
        )
    )
    return mesh


def _capsule_mesh(a: np.ndarray, b: np.ndarray, radius: float) -> trimesh.Trimesh:
    """A capsule around segment a -> b (trimesh's capsule runs along z, centred at 0)."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    if length <= 1e-12 * max(1.0, radius):
        sphere = trimesh.creation.icosphere(subdivisions=2, radius=radius)
        return sphere.apply_translation(a)
    X = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axis / length)
    X[:3, 3] = 0.5 * (a + b)
    return trimesh.creation.capsule(height=length, radius=radius, count=[24, 12], transform=X)


def _sphere(centre: np.ndarray, radius: float) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=2, radius=radius).apply_translation(centre)


def _cone_faces(m: int, planar: bool) -> np.ndarray:
    """Faces of a cone mesh with vertices apex, ring of m (and base centre)."""
    if planar:
        return np.array([[0, 1, 2], [0, 2, 1]])
    j = np.arange(m)
    side = np.column_stack([np.zeros(m, int), 1 + j, 1 + (j + 1) % m])
    base = np.column_stack([np.full(m, m + 1), 1 + (j + 1) % m, 1 + j])
    return np.vstack([side, base])


def _cone_mesh(vertices: np.ndarray, planar: bool) -> trimesh.Trimesh:
    m = len(vertices) - (1 if planar else 2)
    return trimesh.Trimesh(vertices, _cone_faces(m, planar), process=False)


def _link_meshes(g: _Grasp) -> dict[str, trimesh.Trimesh]:
    """One mesh per link node (palm capsules concatenated into "palm")."""
    parts: dict[str, list[trimesh.Trimesh]] = {}
    for name, (a, b), r in zip(g.names, g.segments, g.radii, strict=True):
        parts.setdefault(name, []).append(_capsule_mesh(a, b, r))
    for name, mesh in g.shapes:
        parts.setdefault(name, []).append(mesh.copy())
    # trimesh types concatenate() as giving any Geometry; of Trimesh meshes it gives a Trimesh
    return {
        k: v[0] if len(v) == 1 else cast(trimesh.Trimesh, trimesh.util.concatenate(v))
        for k, v in parts.items()
    }


def grasp_scene(
    mesh_O: trimesh.Trimesh,
    hand: Hand,
    q: ArrayLike,
    X_PO: ArrayLike,
    contact_points_O: ArrayLike,
    contact_normals_O: ArrayLike,
    mu: ArrayLike,
    *,
    cone_height: float | None = None,
    cone_edges: int = 8,
    q_pregrasp: ArrayLike | None = None,
    approach_O: ArrayLike | None = None,
    forces_O: ArrayLike | None = None,
) -> trimesh.Scene:
    """The grasp as a trimesh scene in the object frame O (module docstring).

    Parameters
    ----------
    mesh_O : trimesh.Trimesh or ObjectMesh
        The object, in its frame O.
    hand : Hand
    q : array_like, shape (m,)
        Joint values in ``hand.joint_names`` order (rad or m).
    X_PO : array_like, shape (4, 4)
        The object's pose in the palm frame (a rigid transform; planar hands: SE(2) embedded).
    contact_points_O : array_like, shape (k, 3)
    contact_normals_O : array_like, shape (k, 3)
        **Outward** surface normals at the contacts (normalised here; planar hands: z = 0).
    mu : float or array_like, shape (k,)
        Coulomb friction coefficient of each contact, >= 0.
    cone_height : float, optional
        Height h of the drawn cones (m); default a quarter of the mesh's size (twice its
        largest vertex distance from the vertex mean). The base radius is ``h mu``.
    cone_edges : int
        Edges of each spatial cone (>= 3); planar cones have their two exact edges.
    q_pregrasp : array_like, shape (m,), optional
        The pre-grasp posture, drawn translucent (``pregrasp.<node>``).
    approach_O : array_like, shape (3,), optional
        The palm's approach in O: direction times distance; drawn ending at the palm origin.
    forces_O : array_like, shape (k, 3), optional
        Force of each contact on the object in O (N), drawn from the contact points.

    Returns
    -------
    scene : trimesh.Scene
        Nodes ``object``, ``palm``, ``<finger>.<joint>[j]``, ``<finger>.tip``, ``contact[i]``
        and ``cone[i]`` (node and geometry share the name), and with the optional inputs
        ``pregrasp.*``, ``approach`` and ``force[i]``, geometry baked in O. The hand's
        collision nodes (palm, links, fingertips) are children of the empty node
        ``hand/collision``, its visual meshes (``hand/visual/palm[k]``,
        ``hand/visual/<finger>.<joint>[k]``) of ``hand/visual``, both children of ``hand``.

    Raises
    ------
    InputError
        Naming the argument: wrong shapes, non-finite values, ``q`` of the wrong length,
        ``X_PO`` not rigid, negative ``mu``, zero normals, non-positive ``cone_height``.
    TypeError
        ``mesh_O`` or ``hand`` of the wrong type.
    """
    g = _grasp(
        mesh_O, hand, q, X_PO, contact_points_O, contact_normals_O, mu, cone_height, cone_edges
    )
    collision = {k: _coloured(v, "link") for k, v in _link_meshes(g).items()}
    for name, centre, r in zip(g.tip_names, g.tips, g.tip_radii, strict=True):
        collision[name] = _coloured(_sphere(centre, r), "fingertip")
    nodes = {"object": _coloured(g.mesh.copy(), "object")}
    for i, (p, cone) in enumerate(zip(g.points, g.cones, strict=True)):
        nodes[f"contact[{i}]"] = _coloured(_sphere(p, g.contact_radius), "contact")
        nodes[f"cone[{i}]"] = _coloured(_cone_mesh(cone, g.planar), "cone")
    nodes.update(_overlays(g, hand, X_PO, q_pregrasp, approach_O, forces_O))
    scene = trimesh.Scene()
    _add_nodes(scene, collision, "hand/collision")
    visuals = {f"hand/visual/{k}": _coloured(v.copy(), "visual") for k, v in g.visuals}
    _add_nodes(scene, visuals, "hand/visual")
    _add_nodes(scene, nodes, None)
    scene.metadata["frame"] = "O"
    return scene


def _add_nodes(scene: trimesh.Scene, nodes: dict, group: str | None) -> None:
    """Add each mesh of ``nodes`` as a node (node and geometry named by the key) under the
    empty node ``group`` (itself under ``hand``; None: under the root), so that a viewer
    shows or hides the group at once."""
    if not nodes:
        return
    parent = None
    if group is not None:
        if "hand" not in scene.graph.nodes:
            scene.graph.update(frame_to="hand", frame_from=scene.graph.base_frame)
        scene.graph.update(frame_to=group, frame_from="hand")
        parent = group
    for name, mesh in nodes.items():
        scene.add_geometry(mesh, node_name=name, geom_name=name, parent_node_name=parent)


def _arrow(start: np.ndarray, vector: np.ndarray, radius: float) -> trimesh.Trimesh:
    """A shaft and a head from ``start`` to ``start + vector`` (nothing for a zero vector)."""
    length = float(np.linalg.norm(vector))
    if length <= 1e-12:
        return _sphere(start, radius)
    head = min(4.0 * radius, 0.5 * length)
    X = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], vector / length)
    X[:3, 3] = start
    shaft = trimesh.creation.cylinder(radius=radius, height=length - head, sections=12)
    shaft.apply_translation([0.0, 0.0, 0.5 * (length - head)])
    tip = trimesh.creation.cone(radius=2.0 * radius, height=head, sections=12)
    tip.apply_translation([0.0, 0.0, length - head])
    return trimesh.util.concatenate([shaft, tip]).apply_transform(X)


def _overlays(g: _Grasp, hand: Hand, X_PO, q_pregrasp, approach_O, forces_O) -> dict:
    """The optional ``pregrasp.*``, ``approach`` and ``force[i]`` nodes (module docstring)."""
    nodes: dict[str, trimesh.Trimesh] = {}
    radius = 0.5 * g.contact_radius
    X_OP = se3_inverse(_rigid(X_PO))
    if q_pregrasp is not None:
        pre = replace(g, **_posed(hand, _joint_values(hand, q_pregrasp), X_OP, g.marker))
        for name, mesh in _link_meshes(pre).items():
            if name != "palm":  # the palm does not move
                nodes[f"pregrasp.{name}"] = _coloured(mesh, "pregrasp")
        for name, centre, r in zip(pre.tip_names, pre.tips, pre.tip_radii, strict=True):
            nodes[f"pregrasp.{name}"] = _coloured(_sphere(centre, r), "pregrasp")
    if approach_O is not None:
        v = _finite(approach_O, "approach_O", (3,))
        nodes["approach"] = _coloured(_arrow(X_OP[:3, 3] - v, v, radius), "approach")
    if forces_O is not None:
        f = _finite(forces_O, "forces_O", (len(g.points), 3))
        largest = float(np.linalg.norm(f, axis=1).max())
        scale = g.cone_height / largest if largest > 0 else 0.0
        for i, (p, fi) in enumerate(zip(g.points, f, strict=True)):
            nodes[f"force[{i}]"] = _coloured(_arrow(p, scale * fi, radius), "force")
    return nodes


class TakingOverlays(TypedDict, total=False):
    """The keyword arguments of :func:`grasp_scene` that :func:`taking_overlays` gives."""

    q_pregrasp: np.ndarray
    approach_O: np.ndarray
    forces_O: np.ndarray


def taking_overlays(
    taking: dict | None, G: ArrayLike, k: int, R: ArrayLike | None = None
) -> TakingOverlays:
    """The keyword arguments of :func:`grasp_scene` that draw how a grasp is taken.

    Parameters
    ----------
    taking : dict or None
        A grasp's ``taking`` (:func:`planner.taking.taking`, or its JSON form).
    G : array_like, shape (6, k n_i)
        The grasp map (2.2-4): the force of contact i on the object in O is
        ``G[:3, i n_i:(i + 1) n_i] @ x0_i`` for its squeeze ``x0_i``.
    k : int
        The number of contacts.
    R : array_like, shape (3, 3), optional
        The rotation from O to the frame the scene is drawn in (``R_MO`` for the mesh file's
        frame M); the approach and the forces are vectors in O, turned by it. Default: O.

    Returns
    -------
    dict
        ``q_pregrasp``, ``approach_O`` and ``forces_O`` (in the drawing frame); empty when
        there is no taking or it has no pre-grasp (planar grasps, plans without a mesh).
    """
    if not taking or "q_pregrasp" not in taking:
        return {}
    G = np.asarray(G, dtype=float)
    n_i = G.shape[1] // k
    x0 = np.asarray(taking["forces"]["squeeze"], dtype=float).reshape(k, n_i)
    blocks = G[:3].reshape(3, k, n_i)
    approach = taking["approach"]
    R = np.eye(3) if R is None else _finite(R, "R", (3, 3))
    direction = np.asarray(approach["direction_O"], dtype=float)
    return {
        "q_pregrasp": np.asarray(taking["q_pregrasp"], dtype=float),
        "approach_O": approach["distance"] * direction @ R.T,
        "forces_O": np.einsum("aic,ic->ia", blocks, x0) @ R.T,
    }


def write_scene(path: str | os.PathLike, scene: trimesh.Scene) -> None:
    """Write ``scene`` as binary glTF (GLB).

    Parameters
    ----------
    path : str or os.PathLike
        Must end in ``.glb``.
    scene : trimesh.Scene
        E.g. from :func:`grasp_scene`.

    Raises
    ------
    InputError
        ``path`` without the ``.glb`` suffix.
    TypeError
        ``scene`` not a ``trimesh.Scene``.
    """
    path = _suffix(path, ".glb")
    if not isinstance(scene, trimesh.Scene):
        raise TypeError(f"scene: expected a trimesh.Scene, got {type(scene).__name__}")
    path.write_bytes(scene.export(file_type="glb"))


# --------------------------------------------------------------------------------------------
# the picture
# --------------------------------------------------------------------------------------------


def _cluster(vertices: np.ndarray, faces: np.ndarray, max_faces: int):
    """Vertex clustering on a grid, coarsened until at most ``max_faces`` faces remain."""
    cell = np.ptp(vertices, axis=0).max() / math.sqrt(max_faces)
    while True:
        keys = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
        _, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        f = inverse[faces]
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
        f = f[np.unique(np.sort(f, axis=1), axis=0, return_index=True)[1]]
        if len(f) <= max_faces:
            count = np.bincount(inverse)
            v = np.stack([np.bincount(inverse, vertices[:, i]) for i in range(3)], 1)
            return v / count[:, None], f
        cell *= 1.25


def _decimated(mesh: trimesh.Trimesh, max_faces: int = _MAX_PNG_FACES):
    """Vertices and faces of ``mesh`` with at most ``max_faces`` faces."""
    if len(mesh.faces) <= max_faces:
        return np.asarray(mesh.vertices), np.asarray(mesh.faces)
    try:  # needs the optional fast_simplification package
        small = mesh.simplify_quadric_decimation(face_count=max_faces)
        if 0 < len(small.faces) <= max_faces:
            return np.asarray(small.vertices), np.asarray(small.faces)
    except Exception:  # any failure (e.g. the package missing) falls back to clustering
        pass
    return _cluster(np.asarray(mesh.vertices), np.asarray(mesh.faces), max_faces)


def _shaded(triangles: np.ndarray) -> np.ndarray:
    """Grey RGBA per triangle, lit from a fixed direction (both sides lit)."""
    normal = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    light = np.array([0.4, -0.3, 0.87]) / np.linalg.norm([0.4, -0.3, 0.87])
    grey = COLOURS["object"][0] / 255 * (0.55 + 0.45 * np.abs(normal @ light))
    alpha = np.full_like(grey, 0.35)
    return np.column_stack([grey, grey, grey, alpha])


def _limits(g: _Grasp, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower corner and ranges (3,) of everything drawn, padded by 5%."""
    pts = [vertices, g.segments.reshape(-1, 3), g.tips, g.points, *g.cones]
    pts += [np.asarray(mesh.vertices) for _, mesh in g.visuals]
    pad = max(g.radii.max(initial=0.0), g.tip_radii.max(initial=0.0))
    lo = np.min([p.min(axis=0) for p in pts if len(p)], axis=0) - pad
    hi = np.max([p.max(axis=0) for p in pts if len(p)], axis=0) + pad
    span = hi - lo
    span = np.maximum(span, 1e-3 * span.max())
    return lo - 0.05 * span, 1.1 * span


def _rgb(kind: str, alpha: float | None = None) -> tuple[float, float, float, float]:
    r, g, b, a = (c / 255 for c in COLOURS[kind])
    return (r, g, b, a if alpha is None else alpha)


def _draw(ax, g: _Grasp, triangles: np.ndarray, colours: np.ndarray, per_m: float) -> None:
    """Mesh, capsules, fingertips, contacts and cones on one 3-D axes; ``per_m`` points per
    metre, for line widths and marker sizes."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.add_collection3d(Poly3DCollection(triangles, facecolors=colours, linewidths=0))
    budget = max(_MIN_PNG_VISUAL_FACES, _MAX_PNG_VISUAL_FACES // max(len(g.visuals), 1))
    for name, mesh in g.visuals:  # light and translucent: the collision geometry shows through
        v, f = _decimated(mesh, budget)
        ax.add_collection3d(Poly3DCollection(
            v[f], facecolors=_rgb("visual", _VISUAL_ALPHA), linewidths=0,
            gid=f"hand/visual/{name}",
        ))  # fmt: skip
    for _, mesh in g.shapes:
        ax.add_collection3d(Poly3DCollection(
            np.asarray(mesh.triangles), facecolors=_rgb("link", 0.55), linewidths=0
        ))  # fmt: skip
    for (a, b), r in zip(g.segments, g.radii, strict=True):
        lw = float(np.clip(2 * r * per_m, 0.8, 25))
        ax.plot(*np.column_stack([a, b]), color=_rgb("link"), lw=lw, solid_capstyle="round")
    sizes = np.clip(2 * g.tip_radii * per_m, 3, 60) ** 2
    ax.scatter(*g.tips.T, s=sizes, color=_rgb("fingertip"), depthshade=False)
    if len(g.points):
        ax.scatter(*g.points.T, s=16, color=_rgb("contact"), depthshade=False)
    for cone in g.cones:
        ring = cone[1 : 3 if g.planar else -1]
        for v in ring:
            ax.plot(*np.column_stack([cone[0], v]), color=_rgb("cone", 0.9), lw=0.8)
        closed = ring if g.planar else np.vstack([ring, ring[:1]])
        ax.plot(*closed.T, color=_rgb("cone", 0.9), lw=0.8)


def render_png(
    path: str | os.PathLike,
    mesh_O: trimesh.Trimesh,
    hand: Hand,
    q: ArrayLike,
    X_PO: ArrayLike,
    contact_points_O: ArrayLike,
    contact_normals_O: ArrayLike,
    mu: ArrayLike,
    *,
    title: str | None = None,
    cone_height: float | None = None,
    cone_edges: int = 8,
    views: int = 2,
    dpi: int = 120,
    legend: bool = True,
):
    """Draw the grasp of :func:`grasp_scene` into a PNG: ``views`` 3-D axes side by side.

    The mesh is decimated to at most 3000 faces (quadric decimation when available, else
    vertex clustering) and shaded grey; capsules are line segments as wide as their
    diameter, other collision shapes translucent surfaces, fingertips markers as large as
    their spheres, contacts red dots and cones green wire frames (apex to base vertices, and
    the base polygon); the hand's visual meshes (``Hand.visuals``), where it has them, light
    grey translucent surfaces (at most 6000 faces together, each decimated alike; the
    artist's ``gid`` is the GLB's node name, ``hand/visual/<name>``).
    Axes have equal scale, in m. The views turn about z by 360/``views`` degrees from
    azimuth -60; a planar hand's first view looks down the z axis. Each fingertip is
    labelled with its finger's name, each axis has at most four ticks, and a legend below
    says what the colours are. The frame is the one the inputs are in (a plan draws in the
    mesh file's frame M, upright as given).

    Parameters
    ----------
    path : str or os.PathLike
        Must end in ``.png``.
    mesh_O, hand, q, X_PO, contact_points_O, contact_normals_O, mu, cone_height, cone_edges
        As :func:`grasp_scene`.
    title : str, optional
        Drawn above the views.
    views : int
        Number of views, 1 to 6.
    dpi : int
        Resolution, >= 10 (each view is 4.5 x 4.5 inches).
    legend : bool
        Draw the legend (object, links, fingertips, contacts, friction cones).

    Returns
    -------
    matplotlib.figure.Figure
        The figure written (one 3-D axes per view).

    Raises
    ------
    InputError
        As :func:`grasp_scene`; ``path`` without ``.png``; ``views`` or ``dpi`` out of range.
    """
    path = _suffix(path, ".png")
    views = _count(views, "views", 1)
    if views > 6:
        raise InputError(f"views: expected an integer from 1 to 6, got {views}")
    dpi = _count(dpi, "dpi", 10)
    g = _grasp(
        mesh_O, hand, q, X_PO, contact_points_O, contact_normals_O, mu, cone_height, cone_edges
    )
    fig = _figure(1, views, title, legend, dpi)
    for i in range(views):
        _panel(fig.add_subplot(1, views, i + 1, projection="3d"), g, i, views)
    return _finish(fig, path, g, title, legend)


def render_grid_png(
    path: str | os.PathLike,
    grasps: list[tuple],
    *,
    titles: list[str] | None = None,
    title: str | None = None,
    columns: int = 3,
    cone_height: float | None = None,
    cone_edges: int = 8,
    dpi: int = 100,
    legend: bool = True,
):
    """Draw several grasps side by side into one PNG: one 3-D panel per grasp, as the first
    view of :func:`render_png` draws it, in rows of ``columns``, under one title and one
    legend.

    Parameters
    ----------
    path : str or os.PathLike
        Must end in ``.png``.
    grasps : list of tuple
        Per panel, the positional arguments of :func:`render_png` after ``path``:
        ``(mesh_O, hand, q, X_PO, contact_points_O, contact_normals_O, mu)``; 1 to
        :data:`MAX_GRID_PANELS` of them.
    titles : list of str, optional
        One title per panel (e.g. the grasp's rank and PM).
    title : str, optional
        Drawn above the panels.
    columns : int
        Panels per row at most, >= 1.
    cone_height, cone_edges
        As :func:`grasp_scene`, for every panel.
    dpi : int
        Resolution, >= 10 (each panel is 4.5 x 4.5 inches).
    legend : bool
        Draw the legend once, below the panels.

    Returns
    -------
    matplotlib.figure.Figure
        The figure written: ``len(grasps)`` 3-D axes, in the order given.

    Raises
    ------
    InputError
        As :func:`grasp_scene` (naming the panel); ``path`` without ``.png``; no grasps or
        more than :data:`MAX_GRID_PANELS`; ``titles`` not one per grasp; ``columns`` or
        ``dpi`` out of range.
    """
    path = _suffix(path, ".png")
    count = len(grasps) if isinstance(grasps, list | tuple) else 0
    if not 1 <= count <= MAX_GRID_PANELS:
        raise InputError(
            f"grasps: expected a list of 1 to {MAX_GRID_PANELS} grasps, got "
            f"{count if isinstance(grasps, list | tuple) else type(grasps).__name__}"
        )
    if titles is not None and len(titles) != count:
        raise InputError(f"titles: expected one per grasp ({count}), got {len(titles)}")
    columns, dpi = min(_count(columns, "columns", 1), count), _count(dpi, "dpi", 10)
    drawn = []
    for k, args in enumerate(grasps):
        try:
            drawn.append(_grasp(*(*args, cone_height, cone_edges)))  # args: any length, to mypy
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"grasps[{k}]: {exc}") from None
    rows = math.ceil(count / columns)
    fig = _figure(rows, columns, title, legend, dpi)
    for k, g in enumerate(drawn):
        ax = fig.add_subplot(rows, columns, k + 1, projection="3d")
        _panel(ax, g, 0, 1)
        if titles is not None:
            ax.set_title(titles[k], fontsize=9)
    return _finish(fig, path, drawn[0], title, legend)


def _figure(rows: int, columns: int, title: str | None, legend: bool, dpi: int):
    """An empty figure of ``rows`` x ``columns`` panels of 4.5 inches, with room for the
    title and the legend, on the Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    extra = (0.4 if title else 0.0) + (0.5 if legend else 0.0)
    fig = Figure(figsize=(4.5 * columns, 4.5 * rows + extra), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _panel(ax, g: _Grasp, view: int, views: int) -> None:
    """Draw ``g`` on one 3-D axes as view ``view`` of ``views`` (:func:`render_png`)."""
    from matplotlib.ticker import MaxNLocator

    vertices, faces = _decimated(g.mesh)
    triangles = vertices[faces]
    lo, span = _limits(g, vertices)
    _draw(ax, g, triangles, _shaded(triangles), 0.45 * 4.5 * 72 / span.max())
    for name, tip in zip(g.tip_names, g.tips, strict=True):
        ax.text(*tip, f" {name.removesuffix('.tip')}", fontsize=7, zorder=10)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax.tick_params(labelsize=7)
    ax.set(xlim=(lo[0], lo[0] + span[0]), ylim=(lo[1], lo[1] + span[1]))
    ax.set(zlim=(lo[2], lo[2] + span[2]), xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ax.set_box_aspect(tuple(span))  # (it scales an array argument in place)
    top = g.planar and view == 0
    ax.view_init(elev=90 if top else 25, azim=-90 if top else -60 + 360 * view / views)
    if top:  # z points at the viewer
        ax.set(zticks=[], zlabel="")


def _finish(fig, path: Path, g: _Grasp, title: str | None, legend: bool):
    """Add the title and the legend, write the PNG; the figure."""
    if title:
        fig.suptitle(title)
    if legend:
        handles = _legend_handles(g)
        fig.legend(
            handles=handles,
            loc="lower center",
            ncol=len(handles),
            fontsize=8,
            frameon=False,
        )
    fig.savefig(path, dpi=fig.dpi)
    return fig


def _legend_handles(g: _Grasp) -> list:
    """Proxy artists for the legend of :func:`render_png`."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    def dot(kind: str, label: str, size: float) -> Line2D:
        return Line2D([], [], ls="", marker="o", ms=size, color=_rgb(kind), label=label)

    handles = [
        Patch(color=_rgb("object", 0.5), label="object"),
        Line2D([], [], color=_rgb("link"), lw=3, label="links and palm"),
        dot("fingertip", "fingertips (named)", 8),
        dot("contact", "contacts", 5),
        Line2D([], [], color=_rgb("cone", 0.9), lw=1, label="friction cones (mu_e)"),
    ]
    if g.visuals:
        handles.insert(2, Patch(color=_rgb("visual", 0.6), label="visual meshes"))
    return handles
