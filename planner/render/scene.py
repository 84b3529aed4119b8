"""The grasp as a 3-D scene (glTF): :func:`grasp_scene` builds the trimesh scene in the object
frame O, its nodes named and grouped as :mod:`planner.render` describes and coloured with glTF
PBR materials (the geometry baked in O); :func:`taking_overlays` gives the keyword arguments
of :func:`grasp_scene` that draw how a grasp is taken (the pre-grasp posture, the approach,
the squeeze forces); :func:`write_scene` writes a scene as binary glTF (GLB).
"""

from __future__ import annotations

import os
from dataclasses import replace
from typing import TypedDict, cast

import numpy as np
import trimesh
from numpy.typing import ArrayLike
from trimesh.visual.material import PBRMaterial

from planner.hands.model import Hand
from planner.render.geometry import (
    COLOURS,
    _finite,
    _Grasp,
    _grasp,
    _joint_values,
    _posed,
    _rigid,
    _suffix,
)
from planner.transforms import se3_inverse

__all__ = ["grasp_scene", "taking_overlays", "write_scene"]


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
    """The grasp as a trimesh scene in the object frame O (:mod:`planner.render`).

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
    """The optional ``pregrasp.*``, ``approach`` and ``force[i]`` nodes (:mod:`planner.render`)."""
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
