"""What both drawings of a grasp draw (:mod:`planner.render`), in the object frame O: the inputs
validated (the mesh, the joint values, ``X_PO`` a rigid transform, the contacts' points,
outward normals and friction coefficients, counts and paths), then the grasp placed in O: the
hand's capsules, fingertips and collision and visual shapes posed by forward kinematics and
moved by ``inv(X_PO)``, and the linearised friction cones at the contacts; and
:data:`COLOURS`, the colour of each kind of node, the scene's and the picture's.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import ArrayLike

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

__all__ = ["COLOURS"]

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

_CONE_HEIGHT_FRACTION = 0.25  # of the mesh's size (_size: the same in every frame)
_CONTACT_FRACTION = 0.015  # contact marker radius, of the mesh's size
_MARKER_FRACTION = 0.01  # point-fingertip marker radius, of the hand's reach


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
    """Apex, base ring (and base centre, spatial) of one cone; see :mod:`planner.render`."""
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
