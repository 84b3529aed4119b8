"""A URDF file read for :func:`planner.hands.urdf.hand_from_urdf`: :func:`_load_robot` parses it
strictly (lxml: no entities, no DTD, no network), turns its ``<capsule>`` collisions (an
extension yourdfpy does not read) into cylinders it remembers, then reads it with yourdfpy;
:class:`_Tree` is its kinematic tree (links by name, each link's parent joint and children,
the chain from the palm to a tip) with each link's collision pieces; :class:`_MeshLoader`
reads the collision meshes with trimesh, inside the model's folders; and
:func:`check_mesh_files` checks that every mesh the file names is inside them and exists.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any, cast

import numpy as np

from planner.hands.importing import (
    HandImportError,
    capsule_ends,
    capsule_far_end,
    listing,
    model_root,
    resolve_model_file,
    unknown_name,
)
from planner.hands.model import Capsule, Shape

__all__ = ["check_mesh_files"]


def check_mesh_files(robot, path: Path, root: str | os.PathLike | None) -> None:
    """Every ``<mesh filename>`` of the URDF resolves inside the model's folders and exists."""
    base = model_root(path, root)
    for link in robot.links:
        for kind, elements in (("visual", link.visuals), ("collision", link.collisions)):
            for element in elements:
                mesh = element.geometry.mesh if element.geometry is not None else None
                if mesh is None:
                    continue
                if not mesh.filename:
                    raise HandImportError(f"link {link.name!r}: a {kind} mesh has no filename")
                target = resolve_model_file(mesh.filename, path, base)
                if not target.is_file():
                    raise HandImportError(
                        f"mesh file {mesh.filename!r} ({kind} of link {link.name!r}) not found: "
                        f"{target} does not exist"
                    )


def _load_robot(path: Path):
    """Parse the URDF strictly (lxml, no entities, no network), then with yourdfpy; capsules
    are read as cylinders of the same radius and length."""
    import yourdfpy
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, remove_blank_text=True)
    try:
        tree = etree.parse(str(path), parser=parser)
    except (etree.XMLSyntaxError, OSError) as exc:
        raise HandImportError(f"{path.name}: not well-formed XML: {exc}") from None
    if tree.docinfo.internalDTD is not None:
        raise HandImportError(f"{path.name}: a URDF with a DTD (entities) is not supported")
    xml = tree.getroot()
    tag = str(xml.tag)  # a parsed element's tag is a str (lxml's stub also allows bytes)
    if tag != "robot":
        raise HandImportError(f"{path.name}: not a URDF (root element <{tag}>, not <robot>)")
    capsules = set()
    for capsule in xml.iterfind("link/collision/geometry/capsule"):
        geometry = capsule.getparent()
        collision = None if geometry is None else geometry.getparent()
        link = None if collision is None else collision.getparent()
        assert collision is not None and link is not None  # the path found both
        capsules.add((link.get("name"), link.findall("collision").index(collision)))
        capsule.tag = "cylinder"
    try:
        model = yourdfpy.URDF.load(
            io.BytesIO(etree.tostring(xml)), build_scene_graph=False, load_meshes=False
        )
    except (KeyError, AttributeError, ValueError, TypeError, IndexError) as exc:
        raise HandImportError(f"{path.name}: malformed URDF: {type(exc).__name__}: {exc}") from None
    return model.robot, capsules


class _Tree:
    """The URDF's kinematic tree: links by name, each link's parent joint, children."""

    def __init__(self, robot, capsules=frozenset(), meshes=None):
        self.capsule_keys = capsules
        self.meshes = meshes
        self.links = {link.name: link for link in robot.links}
        self.joints = {joint.name: joint for joint in robot.joints}
        self.parent: dict[str, Any] = {}  # yourdfpy's Joint (yourdfpy has no types)
        self.children: dict[str, list[str]] = {}
        for joint in robot.joints:
            for end in (joint.parent, joint.child):
                if end not in self.links:
                    raise HandImportError(f"joint {joint.name!r} refers to unknown link {end!r}")
            if joint.child in self.parent:
                raise HandImportError(f"link {joint.child!r} is the child of two joints")
            self.parent[joint.child] = joint
            self.children.setdefault(joint.parent, []).append(joint.child)

    def is_capsule(self, link, index: int) -> bool:
        """Whether collision ``index`` of ``link`` was a ``<capsule>`` (read as a cylinder)."""
        return (link.name, index) in self.capsule_keys

    def pieces(self, name: str, joint: int, skip) -> tuple[tuple[Capsule, ...], tuple[Shape, ...]]:
        """(capsules, shapes) of a link's collision elements (``skip`` excluded): spheres and
        capsules as :class:`Capsule`, boxes, cylinders and meshes as :class:`Shape`."""
        link = self.links[name]
        capsules, shapes = [], []
        for index, collision in enumerate(link.collisions):
            geometry = collision.geometry
            if collision is skip or geometry is None:
                continue
            X = np.eye(4) if collision.origin is None else np.asarray(collision.origin, float)
            label = collision.name or ""
            if geometry.sphere is not None:
                centre = X[:3, 3].copy()
                capsules.append(
                    Capsule(joint, centre, centre.copy(), float(geometry.sphere.radius))
                )
            elif geometry.cylinder is not None and self.is_capsule(link, index):
                a, b = capsule_ends(X, 0.5 * float(geometry.cylinder.length))
                capsules.append(Capsule(joint, a, b, float(geometry.cylinder.radius)))
            elif geometry.cylinder is not None:
                size = [float(geometry.cylinder.radius), 0.5 * float(geometry.cylinder.length), 0]
                shapes.append(Shape(joint, "cylinder", X, np.array(size), name=label))
            elif geometry.box is not None:
                half = 0.5 * np.asarray(geometry.box.size, dtype=float)
                shapes.append(Shape(joint, "box", X, half, name=label))
            elif geometry.mesh is not None and self.meshes is not None:
                vertices, faces = self.meshes.load(geometry.mesh, link.name)
                shapes.append(Shape(joint, "mesh", X, np.ones(3), vertices, faces, name=label))
        return tuple(capsules), tuple(shapes)

    def tip_capsule(self, name: str):
        """The first collision capsule of a link: (radius, far end, unit axis towards it) in
        the link frame, or None. The far end is the one farther from the link's origin."""
        link = self.links[name]
        for index, collision in enumerate(link.collisions):
            geometry = collision.geometry
            if geometry is None or geometry.cylinder is None or not self.is_capsule(link, index):
                continue
            X = np.eye(4) if collision.origin is None else np.asarray(collision.origin, float)
            end, axis = capsule_far_end(X, 0.5 * float(geometry.cylinder.length))
            return float(geometry.cylinder.radius), end, axis
        return None

    def check_link(self, name: str, what: str) -> None:
        if name not in self.links:
            raise unknown_name(name, f"{what} link", list(self.links))

    def descendants(self, link: str) -> list[str]:
        found, stack = [], list(self.children.get(link, []))
        while stack:
            child = stack.pop(0)
            found.append(child)
            stack.extend(self.children.get(child, []))
        return found

    def chain(self, palm: str, tip: str) -> list:
        """The URDF joints from ``palm`` to ``tip``, in chain order."""
        joints: list[Any] = []
        link = tip
        while link != palm:
            joint = self.parent.get(link)
            if joint is None or len(joints) > len(self.links):
                raise HandImportError(
                    f"fingertip link {tip!r} is not reached by a chain from the palm {palm!r}; "
                    f"the palm's descendant links are: {listing(self.descendants(palm))}"
                )
            joints.append(joint)
            link = joint.parent
        return joints[::-1]


class _MeshLoader:
    """Collision meshes of a URDF, read with trimesh (resolved inside the model's folders,
    scaled by the element's ``scale``), cached by file."""

    def __init__(self, path: Path, root: Path):
        self.path, self.root = path, root
        self.cache: dict[Path, tuple[np.ndarray, np.ndarray]] = {}

    def load(self, mesh, link: str) -> tuple[np.ndarray, np.ndarray]:
        import trimesh

        target = resolve_model_file(mesh.filename, self.path, self.root)
        if target not in self.cache:
            try:
                # force="mesh": a Trimesh, which trimesh's annotation (any Geometry) misses
                loaded = cast(trimesh.Trimesh, trimesh.load(str(target), force="mesh"))
            except Exception as exc:  # trimesh raises many kinds on a bad file
                raise HandImportError(
                    f"collision mesh {mesh.filename!r} of link {link!r} cannot be read: {exc}"
                ) from None
            if len(loaded.vertices) < 4:
                raise HandImportError(
                    f"collision mesh {mesh.filename!r} of link {link!r} has fewer than 4 vertices"
                )
            self.cache[target] = (np.asarray(loaded.vertices, float), np.asarray(loaded.faces, int))
        vertices, faces = self.cache[target]
        scale = 1.0 if mesh.scale is None else np.broadcast_to(np.asarray(mesh.scale, float), (3,))
        return vertices * scale, faces.copy()
