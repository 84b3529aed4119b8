r"""Real hands from URDF files (parsed with yourdfpy), into :class:`planner.hands.model.Hand`.

:func:`hand_from_urdf` takes the palm link and one fingertip link per finger, and turns the
joints on the path from the palm to each fingertip into a :class:`~planner.hands.model.Finger`.
The data model's conventions are URDF's, so the mapping is one to one:

- ``Joint.origin`` is the URDF ``<origin xyz rpy>`` of the joint (yourdfpy's matrix), ``axis``
  the URDF ``<axis>`` normalised (a zero axis is refused). ``fixed`` joints stay in the chain;
  ``continuous`` joints become ``revolute`` with limits [-pi, pi]
  (:data:`~planner.hands.importing.CONTINUOUS_LIMITS`);
  ``floating`` and ``planar`` joints are refused. A revolute or prismatic joint needs a
  ``<limit>`` (the URDF specification requires one); a missing ``lower`` or ``upper`` is 0, as
  the specification says; ``lower > upper`` is refused.
- **Mimic joints** whose leader is on a finger chain, the same or another finger's, become
  coupled joints (:class:`~planner.hands.model.Mimic`, ``q_joint = m q_leader + o``; a leader
  that mimics another joint is followed to the actuated one): they carry no joint variable,
  and forward kinematics, J_h, IK, the refinement and MuJoCo all move them with their leader.
  A mimic joint whose leader is off the chains (or in a cycle of mimics) stays an independent
  joint variable, is listed in ``Hand.extra["mimic"]`` as ``{joint: {"joint": leader,
  "multiplier": m, "offset": o}}`` and named in ``Hand.description`` as not enforced.
- The fingertip is a sphere. Its radius is the tip link's first ``<collision>`` sphere if it has
  one, else ``tip_radius`` (neither is an error). The fingertip frame is the tip link's frame,
  moved to the sphere's centre when the sphere has an ``<origin>`` (the link's orientation is
  kept), so ``Finger.tip`` is a translation. ``tip_offset`` sets that centre explicitly (a tip
  link whose frame is not at the fingertip, e.g. a distal link whose frame is at its joint).
- Collision capsules come from the ``<collision>`` cylinders, capsules and spheres of the links
  (joint index = the joint whose child the link is; the palm link's go to
  ``Hand.palm_capsules`` with joint -1). A sphere is a capsule with ``a = b``; a capsule
  (``<capsule radius length>``, an extension yourdfpy does not read, converted here) is exact; a
  cylinder of length L becomes the capsule of the same radius between its face centres, which
  encloses it and overhangs each flat face by the radius. Boxes and meshes are not converted
  (they give no capsule); the fingertip sphere is the fingertip, not a capsule.
- Inertial data of the links on the chains become :class:`~planner.hands.model.Inertial`.
- ``Hand.extra["link_frames"]`` maps every link on a chain to ``{"finger": i, "joint": k,
  "pose": X}``: its frame is the moving frame of joint ``k`` of finger ``i`` (``X`` is the 4x4
  identity, as lists, for URDF links; the palm has finger and joint -1).

**Files referenced by the URDF** (``<mesh filename>``, visual and collision) must exist and
must lie inside the model's folders (no path traversal; the check is lexical, ``..`` is
resolved on the path's text). A relative or absolute path must lie inside the *model root*:
``root`` if given, else the nearest folder at or above the URDF's that holds a ROS
``package.xml``, else the URDF's own folder. ``package://NAME/rest`` is ``rest`` inside the
package folder NAME, found by :func:`~planner.hands.importing.resolve_model_file`, and must
stay inside it. Meshes are only checked, not loaded.

The file is read (strict XML, yourdfpy, the kinematic tree, collision meshes) in
:mod:`planner.hands.urdf_tree`; the checks shared with the MJCF importer are in
:mod:`planner.hands.importing`.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from planner.hands.importing import (
    CONTINUOUS_LIMITS,
    DEFAULT_PATCH_RADIUS,
    HandImportError,
    check_distinct_joints,
    check_length,
    check_limits,
    check_model_file,
    check_names,
    check_pads,
    check_tip_offsets,
    check_tip_radii,
    fingertip,
    fingertip_with_pad,
    frame_entry,
    model_root,
    translation,
    unit_axis,
)
from planner.hands.model import Capsule, Finger, Hand, Inertial, Joint, Mimic, Shape
from planner.hands.shapes import mesh_tip, visual_of
from planner.hands.urdf_tree import _load_robot, _MeshLoader, _Tree, check_mesh_files

__all__ = ["hand_from_urdf"]


# ---------------------------------------------------------------------------------------------
# Public entry point
# ---------------------------------------------------------------------------------------------


def hand_from_urdf(
    path: str | os.PathLike,
    *,
    palm: str,
    tips: Sequence[str],
    tip_radius: float | Sequence[float] | None = None,
    patch_radius: float | None = None,
    name: str | None = None,
    root: str | os.PathLike | None = None,
    tip_offset: Sequence[float] | Sequence[Sequence[float] | None] | None = None,
    pad_direction: Sequence[float] | Sequence[Sequence[float] | None] | None = None,
    pad_cone: float | None = None,
) -> Hand:
    """Import a hand from a URDF file: one finger per fingertip link.

    Parameters
    ----------
    path : path-like
        The URDF file.
    palm : str
        The palm link: every finger's chain starts at its frame.
    tips : sequence of str
        One fingertip link per finger, in finger order; finger ``i`` is named ``tips[i]``.
    tip_radius : float or sequence of float, optional
        Fingertip sphere radius (m) for tip links without a collision sphere; one for all tips,
        or one per tip.
    patch_radius : float, optional
        Contact patch radius a (m); default
        :data:`~planner.hands.importing.DEFAULT_PATCH_RADIUS`.
    name : str, optional
        The hand's name; default the URDF robot's name.
    root : path-like, optional
        The folder every referenced file must lie in (see
        :func:`~planner.hands.importing.resolve_model_file`).
    tip_offset : (3,) or sequence of (3,) or None, optional
        The fingertip sphere's centre (m) in the tip link's frame, for all tips or one per tip
        (None entries keep the default); default the collision sphere's centre, else the far
        end of the tip link's collision capsule, else the link's origin.
    pad_direction : (3,) or sequence of (3,) or None, optional
        The usable side of each fingertip, a direction in the fingertip frame (for all tips or
        one per tip); default the tip capsule's axis, none (the whole sphere) for a sphere.
    pad_cone : float, optional
        Half-angle (rad) of the usable side around ``pad_direction``; default pi / 2.

    Returns
    -------
    Hand
        Joint values in the order of the fingers and their chains (theta of (2.2-12)).

    Raises
    ------
    HandImportError
        The file is missing or malformed, a link is unknown, a chain does not reach its tip, a
        joint is unsupported or has a zero axis or bad limits, a referenced mesh is missing or
        outside the model's folders, or a fingertip has no radius.
    """
    path = check_model_file(path, "URDF")
    robot, capsules = _load_robot(path)
    check_mesh_files(robot, path, root)
    tips = check_names(tips, palm)
    radii = check_tip_radii(tip_radius, len(tips))
    offsets = check_tip_offsets(tip_offset, len(tips))
    pads = check_pads(pad_direction, pad_cone, len(tips))
    patch = check_length(patch_radius, "patch_radius", optional=True) or DEFAULT_PATCH_RADIUS
    tree = _Tree(robot, capsules, _MeshLoader(path, model_root(path, root)))
    tree.check_link(palm, "palm")
    fingers, frames = [], {palm: frame_entry(-1, -1, np.eye(4))}
    for index, tip in enumerate(tips):
        tree.check_link(tip, "fingertip")
        chain = tree.chain(palm, tip)
        given = (radii[index], offsets[index], pads[index])
        fingers.append(_finger(tree, chain, tip, given, patch))
        for k, joint in enumerate(chain):
            frames.setdefault(joint.child, frame_entry(index, k, np.eye(4)))
    check_distinct_joints(fingers)
    fingers = _coupled(fingers, tree)
    mimic = _mimic_table(tree, fingers)
    return Hand(
        name=name or robot.name,
        fingers=tuple(fingers),
        palm_capsules=tree.pieces(palm, -1, skip=None)[0],
        palm_shapes=tree.pieces(palm, -1, skip=None)[1],
        visuals=_urdf_visuals(tree, frames),
        source=str(path),
        description=_description(path, palm, tips, mimic),
        extra={"format": "urdf", "palm": palm, "tips": list(tips), "link_frames": frames,
               "mimic": mimic},
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# The fingers
# ---------------------------------------------------------------------------------------------


def _joint(joint) -> Joint:
    """A yourdfpy joint as a model :class:`Joint` (see the module docstring for the rules)."""
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
    if joint.type == "fixed":
        return Joint(joint.name, "fixed", origin, np.array([1.0, 0.0, 0.0]), 0.0, 0.0)
    if joint.type not in ("revolute", "continuous", "prismatic"):
        raise HandImportError(
            f"joint {joint.name!r} is {joint.type!r}; a finger chain may hold only revolute, "
            "continuous, prismatic and fixed joints"
        )
    axis = unit_axis(joint.name, joint.axis)
    if joint.type == "continuous":
        lower, upper = CONTINUOUS_LIMITS
    elif joint.limit is None:
        raise HandImportError(
            f"{joint.type} joint {joint.name!r} has no <limit lower= upper=>, which URDF requires"
        )
    else:
        lower = 0.0 if joint.limit.lower is None else float(joint.limit.lower)
        upper = 0.0 if joint.limit.upper is None else float(joint.limit.upper)
    lower, upper = check_limits(joint.name, lower, upper)
    kind = "prismatic" if joint.type == "prismatic" else "revolute"
    effort = np.inf
    if joint.limit is not None and joint.limit.effort is not None and joint.limit.effort > 0:
        effort = float(joint.limit.effort)
    return Joint(joint.name, kind, origin, axis, lower, upper, effort=effort)


def _finger(tree: _Tree, chain: list, tip: str, given: tuple, patch: float) -> Finger:
    """The finger of one chain: joints, fingertip, collision pieces and inertials; ``given``
    is (tip_radius, tip_offset, pad) for this tip."""
    radius, offset, pad = given
    link = tree.links[tip]
    sphere = _tip_sphere(link)
    file_radius: float | None
    capsule = None if sphere is not None else tree.tip_capsule(tip)
    if sphere is not None:
        file_radius, centre, direction, cone = sphere[0], sphere[1], None, math.pi
    elif capsule is not None:
        file_radius, centre, direction, cone = capsule[0], capsule[1], capsule[2], math.pi / 2
    elif (mesh := _tip_mesh(tree, tip)) is not None:
        assert mesh.vertices is not None  # a mesh shape has its vertices
        centre, file_radius, direction = mesh_tip(mesh.vertices)
        file_radius, cone = (file_radius if radius is None else None), math.pi / 2
        centre = mesh.pose[:3, :3] @ centre + mesh.pose[:3, 3]
        direction = None if direction is None else mesh.pose[:3, :3] @ direction
    else:
        file_radius, centre, direction, cone = None, np.zeros(3), None, math.pi
    if pad is not None:
        direction, cone = (direction if pad[0] is None else pad[0]), pad[1]
    centre = centre if offset is None else offset
    skip = None if sphere is None else sphere[2]
    pieces = [tree.pieces(joint.child, k, skip=skip) for k, joint in enumerate(chain)]
    inertials = [
        inertial
        for k, joint in enumerate(chain)
        if (inertial := _inertial(tree.links[joint.child], k)) is not None
    ]
    made = fingertip(file_radius, radius, tip, patch)
    return Finger(
        name=tip,
        joints=tuple(_joint(joint) for joint in chain),
        tip=translation(centre),
        fingertip=fingertip_with_pad(made, direction, cone),
        capsules=tuple(c for found in pieces for c in found[0]),
        inertials=tuple(inertials),
        shapes=tuple(sh for found in pieces for sh in found[1]),
    )


def _tip_mesh(tree: _Tree, tip: str) -> Shape | None:
    """The tip link's first collision mesh, or None."""
    return next((sh for sh in tree.pieces(tip, 0, skip=None)[1] if sh.kind == "mesh"), None)


def _tip_sphere(link) -> tuple[float, np.ndarray, object] | None:
    """The first collision sphere of ``link``: (radius, centre in the link frame, element)."""
    for collision in link.collisions:
        geometry = collision.geometry
        if geometry is not None and geometry.sphere is not None:
            origin = np.eye(4) if collision.origin is None else collision.origin
            radius = check_length(geometry.sphere.radius, f"sphere of link {link.name!r}",
                                  optional=False)  # fmt: skip
            return radius, np.asarray(origin, dtype=float)[:3, 3].copy(), collision
    return None


def _inertial(link, joint: int) -> Inertial | None:
    inertial = link.inertial
    if inertial is None or inertial.mass is None or not inertial.mass > 0:
        return None
    X = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, dtype=float)
    inertia = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia)
    R = X[:3, :3]
    return Inertial(joint, float(inertial.mass), X[:3, 3].copy(), R @ inertia @ R.T)


def _urdf_mimic(tree: _Tree, name: str) -> Mimic | None:
    mimic = tree.joints[name].mimic
    if mimic is None:
        return None
    multiplier = 1.0 if mimic.multiplier is None else float(mimic.multiplier)
    return Mimic(mimic.joint, multiplier, 0.0 if mimic.offset is None else float(mimic.offset))


def _coupled(fingers: Sequence[Finger], tree: _Tree) -> list[Finger]:
    """The fingers with the mimic joints whose leader is on a chain (this finger's or
    another's) coupled to it (followed through leaders that mimic others, to the actuated
    joint)."""
    on_chain = {j.name for f in fingers for j in f.driven_joints}
    return [replace(f, joints=_coupled_joints(f.joints, on_chain, tree)) for f in fingers]


def _coupled_joints(
    joints: tuple[Joint, ...], on_chain: set[str], tree: _Tree
) -> tuple[Joint, ...]:
    """One chain's joints, each mimic joint whose leader is in ``on_chain`` coupled to it."""
    out = []
    for joint in joints:
        mimic = _urdf_mimic(tree, joint.name) if joint.type != "fixed" else None
        seen = {joint.name}
        while mimic is not None and mimic.joint in on_chain and mimic.joint not in seen:
            seen.add(mimic.joint)
            leader = _urdf_mimic(tree, mimic.joint)
            if leader is None:
                break
            mimic = Mimic(
                leader.joint,
                mimic.multiplier * leader.multiplier,
                mimic.multiplier * leader.offset + mimic.offset,
            )
        if mimic is not None and mimic.joint in on_chain and _urdf_mimic(tree, mimic.joint) is None:
            joint = replace(joint, mimic=mimic)
        out.append(joint)
    return tuple(out)


def _mimic_table(tree: _Tree, fingers: Sequence[Finger]) -> dict:
    """``{joint: {"joint": leader, "multiplier": m, "offset": o}}`` for the mimic joints on the
    chains that stay independent variables (leader off the chains, or a cycle of mimics)."""
    table = {}
    for finger in fingers:
        for joint in finger.moving_joints:
            mimic = tree.joints[joint.name].mimic
            if mimic is not None:
                table[joint.name] = {
                    "joint": mimic.joint,
                    "multiplier": 1.0 if mimic.multiplier is None else float(mimic.multiplier),
                    "offset": 0.0 if mimic.offset is None else float(mimic.offset),
                }
    return table


def _description(path: Path, palm: str, tips: Sequence[str], mimic: dict) -> str:
    text = f"Imported from URDF {path.name}: palm link {palm}, fingertip links {', '.join(tips)}."
    if mimic:
        pairs = ", ".join(
            f"{j} = {m['multiplier']:g} {m['joint']} + {m['offset']:g}" for j, m in mimic.items()
        )
        text += (
            " Mimic joints whose leader is not on a finger chain, imported as independent joint "
            f"variables (their coupling is not enforced): {pairs}."
        )
    return text


def _urdf_visuals(tree: _Tree, frames: dict) -> tuple:
    """The ``<visual>`` elements of the links on the chains (``frames``: link -> finger,
    joint), as :class:`~planner.hands.model.Visual`; a visual mesh that cannot be read is
    left out with a warning (pictures only: the hand still imports)."""
    out = []
    for name, entry in frames.items():
        finger, joint = entry["finger"], entry["joint"]
        for visual in tree.links[name].visuals:
            geometry = visual.geometry
            X = np.eye(4) if visual.origin is None else np.asarray(visual.origin, dtype=float)
            piece = _visual_piece(tree, geometry, joint, name, visual.name or "")
            if piece is not None:
                out.append(visual_of(finger, piece, X))
    return tuple(out)


def _visual_piece(tree: _Tree, geometry, joint: int, link: str, label: str):
    """One visual geometry as a Capsule (sphere) or Shape in its element's frame, or None."""
    if geometry is None:
        return None
    if geometry.sphere is not None:
        return Capsule(joint, np.zeros(3), np.zeros(3), float(geometry.sphere.radius))
    if geometry.box is not None:
        half = 0.5 * np.asarray(geometry.box.size, dtype=float)
        return Shape(joint, "box", np.eye(4), half, name=label)
    if geometry.cylinder is not None:
        size = [float(geometry.cylinder.radius), 0.5 * float(geometry.cylinder.length), 0.0]
        return Shape(joint, "cylinder", np.eye(4), np.array(size), name=label)
    if geometry.mesh is None or tree.meshes is None:
        return None
    try:
        vertices, faces = tree.meshes.load(geometry.mesh, link)
    except HandImportError as exc:
        reason = str(exc).replace("collision mesh", "the mesh", 1)  # the loader's wording
        warnings.warn(f"visual of link {link!r} left out: {reason}", stacklevel=4)
        return None
    return Shape(joint, "mesh", np.eye(4), np.ones(3), vertices, faces, name=label)
