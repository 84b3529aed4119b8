r"""Real hands from MuJoCo MJCF files (compiled with mujoco), into
:class:`planner.hands.model.Hand`.

:func:`hand_from_mjcf` compiles the file with ``mujoco.MjModel.from_xml_path`` and reads the
compiled body tree (so defaults, ``childclass``, degrees and ``fromto`` are MuJoCo's own): the
palm is a body, each fingertip a body or a site (a body name is looked up first).

**From MuJoCo's body tree to the URDF-convention chain.** MuJoCo places body ``b`` at
``X_pb = (body_pos, body_quat)`` in its parent and moves it by its joints in order, each joint
``j`` with position ``p_j`` and axis ``s_j`` in the body frame (``mj_kinematics``): a hinge
rotates the body about the line through ``p_j`` along ``s_j`` by ``q - q_ref``, a slide
translates it along ``s_j`` by ``q - q_ref`` (``q_ref`` = ``qpos0``, the joint's ``ref``). So

.. math:: X_{\mathrm{palm},b} = X_{\mathrm{palm},p}\, X_{pb} \prod_j
          T(p_j)\, M_j(q_j - q_{\mathrm{ref},j})\, T(-p_j)

and each joint becomes a model :class:`~planner.hands.model.Joint` with
``origin = (pending offset) @ T(p_j) @ M_j(-q_ref)`` (the joint frame keeps the body's axes, so
``axis = s_j``), where the pending offset is ``T(-p_{j-1})`` of the previous joint of the same
body, or that times ``X_pb`` (and the offsets of bodies without joints) for the first joint of a
body. Since ``M_j`` moves along one axis, ``M_j(-q_ref) M_j(q) = M_j(q - q_ref)``, so the model's
joint value is MuJoCo's ``qpos``, and joint ranges carry over unchanged. A body without joints
becomes a ``fixed`` joint (named ``<body>_fixed``) whose origin is the pending offset, so every
body on a chain is the moving frame of a joint, offset by ``T(-p_j)`` of that body's last joint:
``Hand.extra["link_frames"][body] = {"finger": i, "joint": k, "pose": T(-p_k)}``.

- hinge -> revolute, slide -> prismatic; free and ball joints on a chain are refused (the
  palm's own joints, e.g. a ``<freejoint/>``, are not on any chain and are ignored).
- Limits are ``jnt_range`` when the joint is limited; an unlimited hinge gets [-pi, pi]
  (:data:`planner.hands.importing.CONTINUOUS_LIMITS`); an unlimited slide is refused.
- The fingertip is a sphere: the first sphere geom of the tip body (colliding geoms first),
  whose centre becomes the fingertip frame's origin (the body's axes are kept), else
  ``tip_radius`` with the fingertip frame at the body's frame. For a site, the fingertip frame is
  the site's frame and the radius that of a sphere geom of the site's body centred on the site,
  else ``tip_radius``. (Capsule geoms are not read as fingertips.) A tip body with neither a
  sphere nor a capsule but a mesh geom gets the sphere fitted to the mesh's far cap
  (:func:`planner.hands.shapes.mesh_tip`), whose radius a given ``tip_radius`` replaces.
  ``tip_offset`` moves the fingertip frame's origin to a given point of the tip body's
  (site's) frame.
- Collision capsules come from the colliding geoms (``contype`` or ``conaffinity`` non-zero) of
  the bodies on the chains: capsules exactly, spheres as ``a = b``, cylinders as the capsule of
  the same radius between the face centres (it encloses the cylinder). Boxes, meshes and
  ellipsoids give none; the fingertip sphere is the fingertip, not a capsule. The palm body's
  go to ``Hand.palm_capsules``.
- Body masses and inertias (MuJoCo's, computed from geoms where the file says so) become
  :class:`~planner.hands.model.Inertial`.

Files named by the MJCF (``<include>``, ``<mesh>``, ``<texture>``, ``<hfield>``, ``<skin>``)
must lie inside the model root (:func:`planner.hands.importing.model_root`), checked before
MuJoCo reads them; a malformed file (XML syntax, an unknown element, a missing mesh) is a
:class:`~planner.hands.importing.HandImportError` carrying MuJoCo's message.

The compiled model (file references, body tree, fingertip surfaces) is read in
:mod:`planner.hands.mjcf_model`, the joint equalities and ``couplings`` become couplings in
:mod:`planner.hands.mjcf_couplings`, and the checks shared with the URDF importer are in
:mod:`planner.hands.importing`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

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
    listing,
    model_root,
    translation,
    unit_axis,
)
from planner.hands.mjcf_couplings import (
    _check_couplings,
    _forced,
    _loose_text,
    _with_couplings,
)
from planner.hands.mjcf_model import (
    _BodyTree,
    _check_file_references,
    _compile,
    _tip_surface,
)
from planner.hands.model import Finger, Fingertip, Hand, Joint
from planner.hands.shapes import visual_of
from planner.transforms import rotation_about, se3

__all__ = ["hand_from_mjcf"]


def hand_from_mjcf(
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
    tip_pad: Sequence[Sequence[Sequence[float]] | None] | None = None,
    branches: Sequence[Sequence[str]] | None = None,
    couplings: Mapping[str, Sequence] | None = None,
    fingertip_meshes: Sequence[str] = (),
) -> Hand:
    """Import a hand from a MuJoCo MJCF file: one finger per fingertip body or site.

    Parameters
    ----------
    path : path-like
        The MJCF file.
    palm : str
        The palm body: every finger's chain starts at its frame.
    tips : sequence of str
        One fingertip body or site per finger, in finger order; finger ``i`` is named
        ``tips[i]``.
    tip_radius : float or sequence of float, optional
        Fingertip sphere radius (m) for tips without a sphere geom; one for all tips, or one
        per tip.
    patch_radius : float, optional
        Contact patch radius a (m); default
        :data:`planner.hands.importing.DEFAULT_PATCH_RADIUS`.
    name : str, optional
        The hand's name; default the MJCF model's name.
    root : path-like, optional
        The folder every referenced file must lie in.
    tip_offset : (3,) or sequence of (3,) or None, optional
        The fingertip sphere's centre (m) in the tip body's (or site's) frame, for all tips or
        one per tip (None entries keep the default); default the sphere geom's centre, else
        the far end of the tip body's capsule geom, else the body's (site's) origin.
    pad_direction : (3,) or sequence of (3,) or None, optional
        The usable side of each fingertip: a direction in the fingertip frame (for all tips or
        one per tip); default the tip capsule's axis, none (the whole sphere) for a sphere.
    pad_cone : float, optional
        Half-angle (rad) of the usable side around ``pad_direction``; default pi / 2.
    tip_pad : sequence of ((3,), (3,)) or None, optional
        Per tip, a flat pad fingertip (:class:`~planner.hands.model.Fingertip` "pad", patch
        radius ``patch_radius``): the centre of the pad's face and its outward normal in the
        tip body's frame. The fingertip frame is put there, z along the normal, and the tip
        body's own geoms (the pad) are the fingertip, not collision pieces. None entries (or
        no ``tip_pad``) keep a sphere fingertip.
    branches : sequence of sequence of str, optional
        Per tip, bodies off its chain that move with it (the second crank of a four-bar
        linkage): each a child of the palm, of a body on the chain or of an earlier branch
        body, imported with its geoms as branch joints (:attr:`Finger.branches`). Each of
        their joints must be coupled (``couplings``).
    couplings : mapping, optional
        ``{joint: (leader, multiplier, offset)}``: couplings the file states in a form that
        does not import (a closed loop by ``<connect>``), for joints on the chains or
        branches; they replace the file's joint equality on the same joint.
    fingertip_meshes : sequence of str, optional
        Mesh assets whose colliding geoms are part of a fingertip's surface (a finger's face
        flush with its pad, under it): not collision pieces, as the pad geoms are not.

    Returns
    -------
    Hand
        Joint values are MuJoCo's ``qpos`` of the joints, finger by finger in chain order.

    Raises
    ------
    HandImportError
        The file is missing or malformed (MuJoCo's message), a body or site is unknown, a chain
        does not reach its tip, a joint on a chain is free, ball or an unlimited slide, a file
        reference leaves the model's folder, or a fingertip has no radius.
    """
    path = check_model_file(path, "MJCF")
    _check_file_references(path, model_root(path, root))
    model = _compile(path)
    tips = check_names(tips, palm)
    radii = check_tip_radii(tip_radius, len(tips))
    offsets = check_tip_offsets(tip_offset, len(tips))
    pads = check_pads(pad_direction, pad_cone, len(tips))
    patch = check_length(patch_radius, "patch_radius", optional=True) or DEFAULT_PATCH_RADIUS
    tree = _BodyTree(model, fingertip_meshes)
    palm_id = tree.body_id(palm, "palm body")
    flat = _check_tip_pads(tip_pad, len(tips))
    extra_bodies = _check_branches(branches, len(tips))
    forced = _check_couplings(couplings)
    fingers, frames = [], {palm: frame_entry(-1, -1, np.eye(4))}
    for index, tip in enumerate(tips):
        given = (radii[index], offsets[index], pads[index], flat[index])
        finger, finger_frames = _finger(
            tree, palm_id, tip, given, patch, index, (extra_bodies[index], forced)
        )
        fingers.append(_with_actuators(tree, finger))
        for body, entry in finger_frames.items():
            frames.setdefault(body, entry)
    unused = set(forced) - {j.name for f in fingers for j in f.all_joints}
    if unused:
        raise HandImportError(
            f"couplings: no joint named {', '.join(sorted(unused))} on the fingers or their "
            f"branches; their joints are: "
            f"{listing([j.name for f in fingers for j in f.all_joints])}"
        )
    fingers, loose = _with_couplings(tree, fingers)
    check_distinct_joints(fingers)
    palm_capsules, palm_shapes = tree.pieces(palm_id, -1, np.eye(4), skip=None)
    extra: dict[str, Any] = {
        "format": "mjcf",
        "palm": palm,
        "tips": list(tips),
        "link_frames": frames,
    }
    if loose:
        extra["mimic"] = loose
    excludes = _excludes(tree, frames, fingers)
    if excludes:
        extra["collision_exclude"] = excludes
    if tree.skipped:
        extra["skipped_geoms"] = list(tree.skipped)
    return Hand(
        name=name or tree.model_name or path.stem,
        fingers=tuple(fingers),
        palm_capsules=palm_capsules,
        palm_shapes=palm_shapes,
        visuals=_mjcf_visuals(tree, frames),
        source=str(path),
        description=f"Imported from MJCF {path.name}: palm body {palm}, fingertips "
        f"{', '.join(tips)}." + _loose_text(loose),
        extra=extra,
    )


def _excludes(tree: _BodyTree, frames: dict, fingers: list[Finger]) -> list[list[str]]:
    """The file's ``<exclude>`` body pairs, as pairs of the generated scene's bodies
    (:mod:`planner.physics.hand_mjcf`: ``palm`` and ``<finger>/<joint>``), for the hand's bodies
    on different fingers or a finger and the palm."""

    def generated(body: str) -> str | None:
        entry = frames.get(body)
        if entry is None:
            return None
        if entry["finger"] < 0:
            return "palm"
        finger = fingers[entry["finger"]]
        return f"{finger.name}/{finger.all_joints[entry['joint']].name}"

    pairs: list[list[str]] = []
    for signature in np.asarray(tree.model.exclude_signature, dtype=np.int64):
        a, b = tree.body_name(int(signature >> 16)), tree.body_name(int(signature & 0xFFFF))
        first, second = generated(a), generated(b)
        if first is not None and second is not None and first != second:
            if [first, second] not in pairs:
                pairs.append([first, second])
    return pairs


def _with_actuators(tree: _BodyTree, finger: Finger) -> Finger:
    """The finger with each joint's position-actuator gain ``kp`` (``gainprm[0]`` of a
    position actuator on the joint) and ``effort`` (its force range, or the joint's
    actuator force range) from the file."""
    import mujoco

    model, joints = tree.model, []
    gains, efforts = {}, {}
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        jid = int(model.actuator_trnid[a][0])
        name = tree.name(mujoco.mjtObj.mjOBJ_JOINT, jid)
        kp, bias = float(model.actuator_gainprm[a][0]), model.actuator_biasprm[a]
        if kp > 0 and abs(float(bias[1]) + kp) < 1e-12 * kp:  # a position servo
            gains[name] = kp
        if model.actuator_forcelimited[a]:
            efforts[name] = float(np.max(np.abs(model.actuator_forcerange[a])))
        if model.jnt_actfrclimited[jid]:
            efforts[name] = float(np.max(np.abs(model.jnt_actfrcrange[jid])))
    for joint in finger.joints:
        joints.append(replace(joint, kp=gains.get(joint.name, joint.kp),
                              effort=efforts.get(joint.name, joint.effort)))  # fmt: skip
    return replace(finger, joints=tuple(joints))


# ---------------------------------------------------------------------------------------------
# Chains
# ---------------------------------------------------------------------------------------------


def _finger(
    tree: _BodyTree, palm: int, tip: str, given: tuple, patch: float, index: int, more: tuple
) -> tuple[Finger, dict]:
    """One finger: the chain from ``palm`` to ``tip``, its fingertip, collision pieces,
    inertials and branches; ``given`` is (tip_radius, tip_offset, pad, flat pad) for this tip,
    ``more`` (branch bodies, forced couplings)."""
    radius, offset, pad, flat = given
    branch_bodies, forced = more
    tip_body, site = tree.tip(tip)
    joints: list[Joint] = []
    frames: dict[str, dict[str, Any]] = {}
    parts: tuple[list, list, list] = ([], [], [])  # capsules, shapes, inertials
    pending = np.eye(4)
    surface = _tip_surface(tree, tip_body, site)
    bodies = tree.path(palm, tip_body, tip)
    if not bodies:
        raise HandImportError(f"fingertip site {tip!r} is on the palm body itself")
    for body in bodies:
        pending = pending @ tree.body_pose(body)
        pending = _body_joints(tree, body, pending, joints)
        frames[tree.body_name(body)] = frame_entry(index, len(joints) - 1, pending)
        if not (flat is not None and body == tip_body):  # a pad's geoms are the fingertip
            _add_parts(tree, body, len(joints) - 1, pending, surface.sphere, parts)
    tip_pose = pending
    branches = _branch_joints(tree, palm, branch_bodies, (index, frames), len(joints), parts)
    if flat is None:
        centre = surface.centre if offset is None else np.asarray(offset, dtype=float)
        X_tip = surface.frame @ translation(centre)
        made = fingertip(None if surface.fitted and radius is not None else surface.radius,
                         radius, tip, patch)  # fmt: skip
        direction, cone = surface.pad
        if pad is not None:
            direction, cone = (direction if pad[0] is None else pad[0]), pad[1]
    else:
        X_tip = _pad_frame(*flat)
        made = Fingertip("pad", 0.0, patch)
        direction, cone = (0.0, 0.0, 1.0), (np.pi / 2 if pad is None else pad[1])
    finger = Finger(
        name=tip,
        joints=tuple(_forced(j, forced) for j in joints),
        tip=tip_pose @ X_tip,
        fingertip=fingertip_with_pad(made, direction, cone),
        capsules=tuple(parts[0]),
        inertials=tuple(parts[2]),
        shapes=tuple(parts[1]),
        branches=tuple(_forced(j, forced) for j in branches),
    )  # fmt: skip
    return finger, frames


def _add_parts(tree: _BodyTree, body: int, k: int, pose, skip, parts: tuple) -> None:
    """Append ``body``'s collision pieces and inertial, on joint ``k`` at ``pose``."""
    found = tree.pieces(body, k, pose, skip=skip)
    parts[0].extend(found[0])
    parts[1].extend(found[1])
    inertial = tree.inertial(body, k, pose)
    if inertial is not None:
        parts[2].append(inertial)


def _branch_joints(tree, palm: int, names, finger: tuple, first: int, parts: tuple) -> list:
    """The branch joints of the bodies ``names`` (each a child of the palm or of a body in
    ``frames``), numbered from ``first`` in ``Finger.all_joints``; ``finger`` is (its index,
    its ``frames``), to which their frames are added; their pieces go to ``parts``."""
    index, frames = finger
    joints: list[Joint] = []
    for name in names:
        body = tree.body_id(name, "branch body")
        parent = int(tree.model.body_parentid[body])
        parent_name = tree.body_name(parent)
        if parent != palm and parent_name not in frames:
            raise HandImportError(
                f"branch body {name!r}: its parent {parent_name!r} is neither the palm nor a "
                f"body of the finger (chain or earlier branch): {listing(list(frames))}"
            )
        entry = frames.get(parent_name) if parent != palm else None
        at = -1 if entry is None else entry["joint"]
        pending = (np.eye(4) if entry is None else np.asarray(entry["pose"])) @ tree.body_pose(body)
        added: list[Joint] = []
        pending = _body_joints(tree, body, pending, added)
        for joint in added:
            joints.append(replace(joint, parent=at))
            at = first + len(joints) - 1
        frames[name] = frame_entry(index, at, pending)
        _add_parts(tree, body, at, pending, None, parts)
    return joints


def _pad_frame(centre: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The fingertip frame of a flat pad: origin ``centre``, z along ``normal``."""
    z = normal / np.linalg.norm(normal)
    x = np.cross(np.eye(3)[np.argmin(np.abs(z))], z)
    x /= np.linalg.norm(x)
    return se3(np.column_stack([x, np.cross(z, x), z]), centre)


def _check_tip_pads(value, count: int) -> list[tuple[np.ndarray, np.ndarray] | None]:
    """``tip_pad`` as one (centre (3,), unit normal (3,)) or None per tip."""
    if value is None:
        return [None] * count
    if len(value) != count:
        raise HandImportError(f"tip_pad: expected one entry per tip ({count}), got {len(value)}")
    out: list[tuple[np.ndarray, np.ndarray] | None] = []
    for i, entry in enumerate(value):
        if entry is None:
            out.append(None)
            continue
        centre: np.ndarray | None
        normal: np.ndarray | None
        try:
            centre, normal = (np.asarray(v, dtype=float) for v in entry)
        except (TypeError, ValueError):
            centre = normal = None
        if centre is None or normal is None or centre.shape != (3,) or normal.shape != (3,) or not (
            np.all(np.isfinite(centre)) and np.all(np.isfinite(normal))
            and np.linalg.norm(normal) > 1e-12
        ):  # fmt: skip
            raise HandImportError(
                f"tip_pad[{i}]: expected (centre, normal), two finite 3-vectors, the normal "
                f"non-zero; got {entry!r}"
            )
        out.append((centre, normal / np.linalg.norm(normal)))
    return out


def _check_branches(value, count: int) -> list[tuple[str, ...]]:
    """``branches`` as one tuple of body names per tip."""
    if value is None:
        return [()] * count
    if len(value) != count or any(isinstance(v, str) for v in value):
        raise HandImportError(
            f"branches: expected one list of body names per tip ({count}), got {value!r}"
        )
    return [tuple(str(name) for name in names) for names in value]


def _body_joints(tree: _BodyTree, body: int, pending: np.ndarray, joints: list) -> np.ndarray:
    """Append the joints of ``body`` (a ``fixed`` joint if it has none) to ``joints``; return
    the body's frame in the last joint's moving frame."""
    model = tree.model
    start, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
    if count == 0:
        name = f"{tree.body_name(body)}_fixed"
        joints.append(Joint(name, "fixed", pending, np.array([1.0, 0.0, 0.0]), 0.0, 0.0))
        return np.eye(4)
    for jid in range(start, start + count):
        joint = _joint(tree, jid, body, pending)
        joints.append(joint)
        pending = translation(-model.jnt_pos[jid])
    return pending


def _joint(tree: _BodyTree, jid: int, body: int, pending: np.ndarray) -> Joint:
    """The model joint of MuJoCo joint ``jid`` (see the module docstring)."""
    model, types = tree.model, tree.mujoco.mjtJoint
    name = tree.name(tree.mujoco.mjtObj.mjOBJ_JOINT, jid) or f"{tree.body_name(body)}_joint{jid}"
    kind = int(model.jnt_type[jid])
    hinge = kind == int(types.mjJNT_HINGE)
    if not (hinge or kind == int(types.mjJNT_SLIDE)):
        label = "free" if kind == int(types.mjJNT_FREE) else "ball"
        raise HandImportError(
            f"joint {name!r} of body {tree.body_name(body)!r} is a {label} joint; a finger chain "
            "may hold only hinge and slide joints"
        )
    axis = unit_axis(name, model.jnt_axis[jid])
    ref = float(model.qpos0[model.jnt_qposadr[jid]])
    if hinge:
        reference = se3(rotation_about(axis, -ref), np.zeros(3))
    else:
        reference = translation(-ref * axis)
    origin = pending @ translation(model.jnt_pos[jid]) @ reference
    lower, upper = _limits(model, jid, name, hinge)
    return Joint(name, "revolute" if hinge else "prismatic", origin, axis,
                 lower, upper)  # fmt: skip


def _limits(model, jid: int, name: str, hinge: bool) -> tuple[float, float]:
    if model.jnt_limited[jid]:
        return check_limits(name, float(model.jnt_range[jid][0]), float(model.jnt_range[jid][1]))
    if hinge:
        return CONTINUOUS_LIMITS
    raise HandImportError(f"slide joint {name!r} is unlimited; give it a range")


_VISIBLE_GROUPS = (0, 1, 2)
"""Geom groups MuJoCo's viewer shows by default: the non-colliding geoms drawn as visuals."""


def _mjcf_visuals(tree: _BodyTree, frames: dict) -> tuple:
    """The visual geoms (``contype=0 conaffinity=0``, in groups 0 to 2) of the bodies on the
    chains (``frames``: body -> finger, joint, body pose in the joint's moving frame), as
    :class:`~planner.hands.model.Visual`; geoms without a solid are left out."""
    out = []
    for name, entry in frames.items():
        if name not in tree.bodies:
            continue
        X = np.asarray(entry["pose"], dtype=float)
        for geom in tree.geoms(tree.bodies.index(name)):
            if tree.colliding(geom) or int(tree.model.geom_group[geom]) not in _VISIBLE_GROUPS:
                continue
            piece = tree._piece(geom, entry["joint"], X)
            if piece is not None:
                out.append(visual_of(entry["finger"], piece))
    return tuple(out)
