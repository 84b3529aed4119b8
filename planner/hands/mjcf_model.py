"""The compiled MuJoCo model of an MJCF file, for :func:`planner.hands.mjcf.hand_from_mjcf`:
:func:`_check_file_references` refuses the file references (of the file and its includes) that
leave the model root, before MuJoCo reads them; :func:`_compile` compiles the file
(``mujoco.MjModel.from_xml_path``, MuJoCo's errors as
:class:`~planner.hands.importing.HandImportError`); :class:`_BodyTree` reads the compiled body
tree (names, poses, joints, the geoms as collision pieces, inertials); and
:func:`_tip_surface` finds a tip body's or site's fingertip (its sphere geom, else the far end
of its capsule geom, else the sphere fitted to its mesh), as :mod:`planner.hands.mjcf` says.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from planner.hands.importing import (
    HandImportError,
    capsule_ends,
    capsule_far_end,
    listing,
    resolve_model_file,
    unknown_name,
)
from planner.hands.model import Capsule, Inertial, Shape
from planner.hands.shapes import mesh_tip
from planner.transforms import se3

__all__: list[str] = []

_MAX_INCLUDE_DEPTH = 8
_FILE_ELEMENTS = ("include", "mesh", "texture", "hfield", "skin", "model")
_MESH_DIR_ELEMENTS = ("mesh", "hfield", "skin")


# ---------------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------------


def _compile(path: Path):
    """``mujoco.MjModel.from_xml_path``; MuJoCo's errors become :class:`HandImportError`."""
    import mujoco

    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except (ValueError, RuntimeError) as exc:
        message = " ".join(str(exc).split())
        raise HandImportError(f"{path.name}: MuJoCo cannot load this MJCF: {message}") from None


def _check_file_references(path: Path, root: Path, main: Path | None = None, depth: int = 0):
    """Refuse file references of ``path`` (and of its includes, recursively) that leave
    ``root``; they are relative to the main model file's folder, as in MuJoCo. XML that does
    not parse is left to MuJoCo, whose message is then reported."""
    from lxml import etree

    main = main or path
    parser = etree.XMLParser(resolve_entities=False, no_network=True)
    try:
        xml = etree.parse(str(path), parser=parser).getroot()
    except (etree.XMLSyntaxError, OSError):
        return
    if depth > _MAX_INCLUDE_DEPTH:
        raise HandImportError(f"{path.name}: includes nested deeper than {_MAX_INCLUDE_DEPTH}")
    mesh_dir, texture_dir = _asset_dirs(xml)
    for element in xml.iter(*_FILE_ELEMENTS):
        reference = element.get("file")
        if not reference:
            continue
        folder = mesh_dir if element.tag in _MESH_DIR_ELEMENTS else texture_dir
        if element.tag in ("include", "model"):
            folder = ""
        target = resolve_model_file(os.path.join(folder, reference), main, root)
        if element.tag == "include" and target.is_file():
            _check_file_references(target, root, main, depth + 1)


def _asset_dirs(xml) -> tuple[str, str]:
    """(meshdir, texturedir) of the last ``<compiler>``, ``assetdir`` filling either."""
    mesh_dir = texture_dir = asset_dir = ""
    for compiler in xml.iter("compiler"):
        asset_dir = compiler.get("assetdir", asset_dir)
        mesh_dir = compiler.get("meshdir", mesh_dir)
        texture_dir = compiler.get("texturedir", texture_dir)
    return mesh_dir or asset_dir, texture_dir or asset_dir


# ---------------------------------------------------------------------------------------------
# The compiled model
# ---------------------------------------------------------------------------------------------


class _BodyTree:
    """Names, poses, joints and geoms of a compiled ``MjModel``."""

    def __init__(self, model, fingertip_meshes: Sequence[str] = ()):
        import mujoco

        self.mujoco = mujoco
        self.model = model
        meshes = [self.name(mujoco.mjtObj.mjOBJ_MESH, i) for i in range(model.nmesh)]
        unknown = sorted(set(fingertip_meshes) - set(meshes))
        if unknown:
            raise HandImportError(
                f"fingertip_meshes: no mesh named {', '.join(unknown)}; meshes: {listing(meshes)}"
            )
        self.tip_mesh_ids = {meshes.index(name) for name in fingertip_meshes}
        self.bodies = [self.name(mujoco.mjtObj.mjOBJ_BODY, i) for i in range(model.nbody)]
        self.sites = [self.name(mujoco.mjtObj.mjOBJ_SITE, i) for i in range(model.nsite)]
        self.model_name = bytes(model.names).split(b"\0", 1)[0].decode(errors="replace")
        self.skipped: list[str] = []

    def on_fingertip(self, geom: int) -> bool:
        """Whether the geom is a mesh of ``fingertip_meshes`` (part of a fingertip)."""
        mesh_type = int(self.mujoco.mjtGeom.mjGEOM_MESH)
        return int(self.model.geom_type[geom]) == mesh_type and (
            int(self.model.geom_dataid[geom]) in self.tip_mesh_ids
        )

    def name(self, kind, index: int) -> str:
        return self.mujoco.mj_id2name(self.model, kind, index) or ""

    def body_name(self, body: int) -> str:
        return self.bodies[body] or f"body{body}"

    def body_id(self, name: str, what: str) -> int:
        if name not in self.bodies:
            raise unknown_name(name, what, [b for b in self.bodies if b])
        return self.bodies.index(name)

    def tip(self, name: str) -> tuple[int, int | None]:
        """(body id, site id or None) of a fingertip named ``name`` (bodies first)."""
        if name in self.bodies:
            return self.bodies.index(name), None
        if name in self.sites:
            site = self.sites.index(name)
            return int(self.model.site_bodyid[site]), site
        known = [b for b in self.bodies if b] + [s for s in self.sites if s]
        raise unknown_name(name, "fingertip body or site", known)

    def descendants(self, body: int) -> list[str]:
        parents = self.model.body_parentid
        inside = {body}
        for child in range(body + 1, self.model.nbody):  # parents precede children
            if int(parents[child]) in inside:
                inside.add(child)
        return [self.body_name(b) for b in sorted(inside - {body})]

    def path(self, palm: int, body: int, tip: str) -> list[int]:
        """The bodies below ``palm`` down to ``body``, in chain order."""
        bodies = []
        while body != palm:
            if body == 0:
                raise HandImportError(
                    f"fingertip {tip!r} is not reached by a chain from the palm body "
                    f"{self.bodies[palm]!r}; the palm's descendant bodies are: "
                    f"{listing(self.descendants(palm))}"
                )
            bodies.append(body)
            body = int(self.model.body_parentid[body])
        return bodies[::-1]

    def pose(self, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        R = np.empty(9)
        self.mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=float))
        return se3(R.reshape(3, 3), np.asarray(pos, dtype=float))

    def body_pose(self, body: int) -> np.ndarray:
        return self.pose(self.model.body_pos[body], self.model.body_quat[body])

    def geoms(self, body: int) -> range:
        start = int(self.model.body_geomadr[body])
        return range(start, start + int(self.model.body_geomnum[body])) if start >= 0 else range(0)

    def colliding(self, geom: int) -> bool:
        return bool(self.model.geom_contype[geom] or self.model.geom_conaffinity[geom])

    def sphere(self, body: int, centre: np.ndarray | None = None) -> int | None:
        """The fingertip sphere geom of ``body`` (colliding first; centred at ``centre`` if
        given), or None."""
        spheres = [
            g
            for g in self.geoms(body)
            if int(self.model.geom_type[g]) == int(self.mujoco.mjtGeom.mjGEOM_SPHERE)
            and (centre is None or np.allclose(self.model.geom_pos[g], centre, atol=1e-9))
        ]
        spheres.sort(key=lambda g: not self.colliding(g))
        return spheres[0] if spheres else None

    def capsule(self, body: int) -> int | None:
        """The first colliding capsule geom of ``body``, or None."""
        for g in self.geoms(body):
            if self.colliding(g) and int(self.model.geom_type[g]) == int(
                self.mujoco.mjtGeom.mjGEOM_CAPSULE
            ):
                return g
        return None

    def pieces(self, body: int, joint: int, X: np.ndarray, skip: int | None) -> tuple:
        """(capsules, shapes) of the colliding geoms of ``body``, in the frame in which the
        body's frame is ``X``; geoms of kinds with no solid (planes, height fields) are
        listed in ``self.skipped``."""
        capsules, shapes = [], []
        for geom in self.geoms(body):
            if geom == skip or not self.colliding(geom) or self.on_fingertip(geom):
                continue
            piece = self._piece(geom, joint, X)
            if piece is None:
                self.skipped.append(self.name(self.mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom{geom}")
            elif isinstance(piece, Capsule):
                capsules.append(piece)
            else:
                shapes.append(piece)
        return tuple(capsules), tuple(shapes)

    def _piece(self, geom: int, joint: int, X: np.ndarray) -> Capsule | Shape | None:
        """The model piece of one geom: spheres and capsules as :class:`Capsule`, boxes,
        cylinders, ellipsoids and meshes as :class:`Shape` (MuJoCo's own sizes and, for a
        mesh, its compiled vertices in the geom frame)."""
        kinds = self.mujoco.mjtGeom
        kind, size = int(self.model.geom_type[geom]), self.model.geom_size[geom]
        G = X @ self.pose(self.model.geom_pos[geom], self.model.geom_quat[geom])
        name = self.name(self.mujoco.mjtObj.mjOBJ_GEOM, geom)
        if kind == int(kinds.mjGEOM_SPHERE):
            return Capsule(joint, G[:3, 3].copy(), G[:3, 3].copy(), float(size[0]))
        if kind == int(kinds.mjGEOM_CAPSULE):
            a, b = capsule_ends(G, float(size[1]))
            return Capsule(joint, a, b, float(size[0]))
        simple = {
            int(kinds.mjGEOM_BOX): ("box", size),
            int(kinds.mjGEOM_CYLINDER): ("cylinder", [size[0], size[1], 0.0]),
            int(kinds.mjGEOM_ELLIPSOID): ("ellipsoid", size),
        }
        if kind in simple:
            shape_kind, dims = simple[kind]
            return Shape(joint, shape_kind, G, np.array(dims, dtype=float), name=name)
        if kind == int(kinds.mjGEOM_MESH):
            mesh = int(self.model.geom_dataid[geom])
            start, count = int(self.model.mesh_vertadr[mesh]), int(self.model.mesh_vertnum[mesh])
            fstart, fcount = int(self.model.mesh_faceadr[mesh]), int(self.model.mesh_facenum[mesh])
            vertices = np.array(self.model.mesh_vert[start : start + count], dtype=float)
            faces = np.array(self.model.mesh_face[fstart : fstart + fcount], dtype=int)
            return Shape(joint, "mesh", G, np.ones(3), vertices, faces, name=name)
        return None

    def inertial(self, body: int, joint: int, X: np.ndarray) -> Inertial | None:
        mass = float(self.model.body_mass[body])
        if not mass > 0:
            return None
        X_joint_inertial = X @ self.pose(self.model.body_ipos[body], self.model.body_iquat[body])
        R = X_joint_inertial[:3, :3]
        inertia = R @ np.diag(self.model.body_inertia[body]) @ R.T
        return Inertial(joint, mass, X_joint_inertial[:3, 3].copy(), inertia)


# ---------------------------------------------------------------------------------------------
# The fingertip surface
# ---------------------------------------------------------------------------------------------


class _TipSurface:
    """The fingertip surface found in the file, in the tip body's frame: ``frame`` (4, 4)
    (the site's frame, else the identity), ``centre`` (3,) of the fingertip sphere in that
    frame, its ``radius`` (None: not in the file), the sphere geom to leave out of the
    collision pieces (``sphere``, None for a capsule tip, which stays a collision piece), and
    ``pad`` = (direction in the fingertip frame or None, cone half-angle); ``fitted`` when the
    sphere is a fit to a tip mesh (:func:`planner.hands.shapes.mesh_tip`), which a given
    ``tip_radius`` replaces (as in :func:`planner.hands.urdf.hand_from_urdf`)."""

    def __init__(self, frame, centre, radius, sphere, pad, fitted=False):
        self.frame, self.centre, self.radius, self.sphere, self.pad = (
            frame, centre, radius, sphere, pad,
        )  # fmt: skip
        self.fitted = fitted


def _tip_surface(tree: _BodyTree, body: int, site: int | None) -> _TipSurface:
    """The fingertip of a tip body or site (:mod:`planner.hands.mjcf`): its sphere geom, else
    (bodies only) the far end of its capsule geom, with the capsule's axis as the pad
    direction and a hemisphere (90 degrees) as the usable side."""
    model = tree.model
    if site is not None:
        frame = tree.pose(model.site_pos[site], model.site_quat[site])
        sphere = tree.sphere(body, centre=model.site_pos[site])
        radius = None if sphere is None else float(model.geom_size[sphere][0])
        return _TipSurface(frame, np.zeros(3), radius, sphere, (None, np.pi))
    sphere = tree.sphere(body)
    if sphere is not None:
        centre = np.array(model.geom_pos[sphere], dtype=float)
        return _TipSurface(np.eye(4), centre, float(model.geom_size[sphere][0]), sphere,
                           (None, np.pi))  # fmt: skip
    capsule = tree.capsule(body)
    if capsule is None:
        mesh = next((sh for sh in tree.pieces(body, 0, np.eye(4), None)[1] if sh.kind == "mesh"),
                    None)  # fmt: skip
        if mesh is None:
            return _TipSurface(np.eye(4), np.zeros(3), None, None, (None, np.pi))
        centre, radius, pad = mesh_tip(mesh.vertices @ mesh.pose[:3, :3].T + mesh.pose[:3, 3])
        return _TipSurface(np.eye(4), centre, radius, None, (pad, np.pi / 2), fitted=True)
    G = tree.pose(model.geom_pos[capsule], model.geom_quat[capsule])
    end, direction = capsule_far_end(G, float(model.geom_size[capsule][1]))
    return _TipSurface(np.eye(4), end, float(model.geom_size[capsule][0]), None,
                       (direction, np.pi / 2))  # fmt: skip
