r"""MuJoCo models of a hand (and of a hand holding an object), generated from its description.

**The hand** (:func:`hand_mjcf`). The palm is a mocap body at the world origin, so the world
frame *is* the palm frame P and the palm does not move (the protocol's mocap-held base). Each
joint of a finger is one body, ``<finger>/<joint>``, a child of the previous joint's body (the
palm for the first; a branch joint's body is a child of its ``parent``'s), placed at
``Joint.origin``; a revolute joint is a hinge and a prismatic one
a slide at the body's origin along ``Joint.axis`` with range = its limits, a fixed joint a body
without a joint. MuJoCo's body frame is then exactly the joint's moving frame of
:func:`planner.hands.kinematics.joint_frames` and the joint value is ``qpos``.

Geoms, named so that each maps back to its source:

- ``<finger>/<joint>/capsule<i>``: ``finger.capsules[i]`` (a capsule by ``fromto``; a sphere when
  ``a == b``); ``palm/capsule<i>``: ``hand.palm_capsules[i]``;
- ``<finger>/<joint>/<kind><i>``: ``finger.shapes[i]`` (box, cylinder or ellipsoid with the
  shape's pose and half sizes; a mesh as an inline ``<mesh>`` asset of the same name);
  ``palm/<kind><i>``: ``hand.palm_shapes[i]``;
- ``<finger>/tip``: the fingertip sphere at ``Finger.tip`` in the last joint's body (pad
  fingertips have no geom of their own), and a site named ``<finger>`` at the fingertip frame.

Geometry attached to joint -1 of a finger lives in the palm body, named
``<finger>/palm/<kind><i>``.

**Servos.** One position actuator per moving joint, named after the joint: gain ``Joint.kp`` or
:data:`DEFAULT_KP` (by joint type), ``ctrlrange`` the joint's limits, ``forcerange``
``±Joint.effort`` when finite. With MuJoCo's implicitfast integrator the joint damping is
integrated implicitly but the servo's stiffness is not, so each joint gets an armature (rotor
inertia) ``kp (dt / STABILITY)^2`` and a damping ``2 kp dt / STABILITY``: the servo on its
armature alone has natural frequency ``omega = STABILITY / dt`` (``omega dt = 0.5``, well inside
the explicit stiffness limit of 2) and is critically damped; the link's own inertia only lowers
omega. With the defaults at dt = 0.004 s that is 1.28e-4 kg m^2 and 0.032 N m s/rad for a
revolute joint (time constant 8 ms).

**Contacts.** Every geom gets the same friction ``(tangential, torsional, 0)`` and condim 4, so
MuJoCo's combination of two geoms' parameters (the element-wise maximum, at equal priority) is
the value given. The hand collides with itself except within one finger (``<exclude>`` of every
pair of bodies of a finger), a body with its parent (MuJoCo's parent filter: the palm with
each finger's first body), and the body pairs listed in ``Hand.extra["collision_exclude"]``
(optional: pairs of generated body names, e.g. a vendor file's own ``<exclude>`` elements);
:func:`penetrations` checks exactly the pairs MuJoCo lets collide.

**The scene** (:func:`build_scene`) adds the object: a free body ``object`` at ``X_PO`` whose
geoms ``object/piece<i>`` are its convex pieces (mesh assets given by their vertices, in O), with
its mass and its inertia about its centre of mass given explicitly; the protocol's solver
options; gravity 0.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import mujoco
import numpy as np

from planner.errors import InputError
from planner.hands.kinematics import coupled_values, full_joint_values
from planner.hands.model import PAD_HALF, Capsule, Finger, Hand, Shape
from planner.physics.protocols import Protocol, protocol

__all__ = [
    "DEFAULT_KP",
    "STABILITY",
    "Penetrations",
    "Scene",
    "build_scene",
    "hand_mjcf",
    "joint_gains",
    "penetrations",
    "scene_mjcf",
]

DEFAULT_KP = {"revolute": 2.0, "prismatic": 300.0}
"""Servo gain of a joint whose ``Joint.kp`` is None: N m/rad (revolute), N/m (prismatic)."""
STABILITY = 0.5
"""``omega dt`` of a servo on its armature (module docstring): sets armature and damping."""
BOUND_MASS = 1e-6
"""kg, MuJoCo's ``boundmass``: bodies without geoms or inertial data (fixed-joint frames)."""
BOUND_INERTIA = 1e-12
"""kg m^2, MuJoCo's ``boundinertia``. ``balanceinertia`` is on as well: imported links whose
principal moments break the triangle inequality (some vendor files do) are made valid by
MuJoCo instead of refused."""
COUPLING_SOLIMP = (0.99, 0.999, 0.001)
"""``solimp`` of the equality that holds a coupled joint to its leader (its ``solref`` time
constant is two timesteps, the stiffest MuJoCo keeps stable). MuJoCo's defaults (0.9, 0.95 and
0.02 s) let the joint lag its leader by about f / (armature / 0.02^2): for the parallel-jaw
gripper's driven jaw, centimetres under a few newtons of squeeze, so that thin objects slipped
(the YCB knife: 0 of 12 ranked grasps held; 1 of 1 with these values)."""
DISTMAX = 1.0
"""m, the largest distance :func:`penetrations` resolves (farther pairs report this)."""


# --------------------------------------------------------------------------------------------
# numbers to MJCF text
# --------------------------------------------------------------------------------------------


def _text(values: Any) -> str:
    """Numbers as MJCF text, each with its shortest exact representation."""
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _quat(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of a rotation matrix (3, 3)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def _full_inertia(inertia: np.ndarray) -> str:
    """MJCF ``fullinertia`` (ixx iyy izz ixy ixz iyz) of an inertia matrix (3, 3)."""
    J = np.asarray(inertia, dtype=float)
    return _text([J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]])


def _place(element: ET.Element, X: np.ndarray) -> None:
    """Set ``pos`` and ``quat`` of an MJCF element from a pose (4, 4)."""
    element.set("pos", _text(X[:3, 3]))
    element.set("quat", _text(_quat(X[:3, :3])))


# --------------------------------------------------------------------------------------------
# servo parameters
# --------------------------------------------------------------------------------------------


def joint_gains(hand: Hand) -> np.ndarray:
    """The servo gains kp (m,) of the moving joints, in ``hand.joint_names`` order:
    ``Joint.kp`` or :data:`DEFAULT_KP` of its type (N m/rad or N/m)."""
    return np.array(
        [
            DEFAULT_KP[j.type] if j.kp is None else float(j.kp)
            for f in hand.fingers
            for j in f.moving_joints
        ]
    )


def _servo(kp: float, timestep: float) -> tuple[float, float]:
    """Armature and damping of a servo of gain ``kp`` at ``timestep`` (module docstring)."""
    h = timestep / STABILITY
    return kp * h * h, 2.0 * kp * h


# --------------------------------------------------------------------------------------------
# the hand's elements
# --------------------------------------------------------------------------------------------


def _capsule_geom(parent: ET.Element, name: str, capsule: Capsule) -> ET.Element:
    a, b = np.asarray(capsule.a, float), np.asarray(capsule.b, float)
    geom = ET.SubElement(parent, "geom", name=name)
    if np.array_equal(a, b):
        geom.set("type", "sphere")
        geom.set("pos", _text(a))
    else:
        geom.set("type", "capsule")
        geom.set("fromto", _text(np.concatenate([a, b])))
    geom.set("size", _text([capsule.radius]))
    return geom


def _shape_geom(parent: ET.Element, asset: ET.Element, name: str, shape: Shape) -> ET.Element:
    geom = ET.SubElement(parent, "geom", name=name, type=shape.kind)
    _place(geom, np.asarray(shape.pose, float))
    size = np.asarray(shape.size, float)
    if shape.kind == "cylinder":
        geom.set("size", _text(size[:2]))
    elif shape.kind == "mesh":
        mesh = ET.SubElement(asset, "mesh", name=name)
        mesh.set("vertex", _text(shape.vertices))
        if shape.faces is not None and len(shape.faces):
            mesh.set("face", " ".join(str(int(i)) for i in np.ravel(shape.faces)))
        geom.set("mesh", name)
    else:
        geom.set("size", _text(size))
    return geom


def _link_geoms(
    parent: ET.Element,
    asset: ET.Element,
    prefix: str,
    capsules: Iterable[tuple[int, Capsule]],
    shapes: Iterable[tuple[int, Shape]],
) -> None:
    """Geoms of the capsules and shapes ``(index, item)`` attached to one body."""
    for i, capsule in capsules:
        _capsule_geom(parent, f"{prefix}/capsule{i}", capsule)
    for i, shape in shapes:
        _shape_geom(parent, asset, f"{prefix}/{shape.kind}{i}", shape)


def _on_joint(items: Sequence, k: int) -> list:
    return [(i, item) for i, item in enumerate(items) if item.joint == k]


def _check_attachments(finger: Finger) -> None:
    n = len(finger.all_joints)
    attached: tuple[tuple[str, Sequence[Capsule | Shape]], ...] = (
        ("capsule", finger.capsules),
        ("shape", finger.shapes),
    )
    for kind, items in attached:
        for i, item in enumerate(items):
            if not -1 <= item.joint < n:
                raise InputError(
                    f"finger {finger.name!r}: {kind} {i} is attached to joint {item.joint}, "
                    f"but the finger has joints 0..{n - 1} (or -1 for the palm)"
                )


def _finger_bodies(
    palm: ET.Element,
    asset: ET.Element,
    actuators: ET.Element,
    equality: ET.Element,
    finger: Finger,
    gains: dict[str, float],
    timestep: float,
) -> list[str]:
    """Add one finger's bodies, joints, geoms, site and servos (a coupled joint: an equality
    ``q = multiplier * q_source + offset`` instead of a servo); return its body names."""
    _check_attachments(finger)
    _link_geoms(
        palm,
        asset,
        f"{finger.name}/palm",
        _on_joint(finger.capsules, -1),
        _on_joint(finger.shapes, -1),
    )
    bodies: list[ET.Element] = []
    names: list[str] = []
    for k, joint in enumerate(finger.all_joints):
        if joint.parent is None:  # on the chain: the previous joint's body, the palm first
            parent = bodies[-1] if bodies else palm
        else:  # a branch joint, on its parent's body
            parent = palm if joint.parent < 0 else bodies[joint.parent]
        name = f"{finger.name}/{joint.name}"
        body = ET.SubElement(parent, "body", name=name)
        bodies.append(body)
        _place(body, np.asarray(joint.origin, float))
        names.append(name)
        for inertial in finger.inertials:
            if inertial.joint == k:
                element = ET.SubElement(body, "inertial", pos=_text(inertial.com))
                element.set("mass", _text([inertial.mass]))
                element.set("fullinertia", _full_inertia(inertial.inertia))
        if joint.type != "fixed":
            kp = gains[joint.name if joint.mimic is None else joint.mimic.joint]
            armature, damping = _servo(kp, timestep)
            kind = "hinge" if joint.type == "revolute" else "slide"
            ET.SubElement(
                body,
                "joint",
                name=joint.name,
                type=kind,
                axis=_text(joint.axis),
                range=_text([joint.lower, joint.upper]),
                armature=_text([armature]),
                damping=_text([damping]),
            )
            if joint.mimic is not None:
                m = joint.mimic
                ET.SubElement(
                    equality,
                    "joint",
                    joint1=joint.name,
                    joint2=m.joint,
                    polycoef=_text([m.offset, m.multiplier, 0.0, 0.0, 0.0]),
                    solref=_text([2 * timestep, 1.0]),
                    solimp=_text(COUPLING_SOLIMP),
                )
                _link_geoms(
                    body, asset, name, _on_joint(finger.capsules, k), _on_joint(finger.shapes, k)
                )
                continue
            servo = ET.SubElement(actuators, "position", name=joint.name, joint=joint.name)
            servo.set("kp", _text([kp]))
            servo.set("ctrlrange", _text([joint.lower, joint.upper]))
            if np.isfinite(joint.effort):
                servo.set("forcerange", _text([-joint.effort, joint.effort]))
        _link_geoms(body, asset, name, _on_joint(finger.capsules, k), _on_joint(finger.shapes, k))
    # the fingertip is on the chain's last body
    parent = bodies[len(finger.joints) - 1] if finger.joints else palm
    tip = np.asarray(finger.tip, float)
    site = ET.SubElement(parent, "site", name=finger.name, size="0.002")
    _place(site, tip)
    if finger.fingertip.shape == "sphere" and finger.fingertip.radius > 0:
        geom = ET.SubElement(parent, "geom", name=f"{finger.name}/tip", type="sphere")
        geom.set("pos", _text(tip[:3, 3]))
        geom.set("size", _text([finger.fingertip.radius]))
    elif finger.fingertip.shape == "pad" and finger.fingertip.patch_radius > 0:
        # a thin square plate whose outer face is the pad (fingertip frame z = its normal)
        a = finger.fingertip.patch_radius
        geom = ET.SubElement(parent, "geom", name=f"{finger.name}/tip", type="box")
        inset = np.eye(4)
        inset[2, 3] = -PAD_HALF
        _place(geom, tip @ inset)
        geom.set("size", _text([a, a, PAD_HALF]))
    return names


def _hand_root(
    hand: Hand,
    *,
    friction: tuple[float, float],
    settings: Protocol,
) -> tuple[ET.Element, ET.Element, ET.Element]:
    """The MJCF tree of the hand; returns the root, the asset and the worldbody elements. A
    hand restricted to some fingers (``hand.base``) is modelled as its full hand: the idle
    fingers keep their bodies, joints and servos, held at their values by :class:`Scene`."""
    hand = hand if hand.base is None else hand.base
    if hand.planar:
        raise InputError(
            f"hand {hand.name!r} is planar: MuJoCo models are generated for spatial hands only"
        )
    root = ET.Element("mujoco", model=hand.name)
    ET.SubElement(
        root,
        "compiler",
        angle="radian",
        autolimits="true",
        boundmass=_text([BOUND_MASS]),
        boundinertia=_text([BOUND_INERTIA]),
        balanceinertia="true",
    )
    ET.SubElement(
        root,
        "option",
        timestep=_text([settings.timestep]),
        integrator=settings.integrator,
        cone=settings.cone,
        impratio=_text([settings.impratio]),
        noslip_iterations=str(settings.noslip_iterations),
        gravity="0 0 0",
    )
    default = ET.SubElement(root, "default")
    ET.SubElement(
        default,
        "geom",
        condim=str(settings.condim),
        friction=_text([friction[0], friction[1], 0.0]),
    )
    asset = ET.SubElement(root, "asset")
    world = ET.SubElement(root, "worldbody")
    palm = ET.SubElement(world, "body", name="palm", mocap="true", pos="0 0 0", quat="1 0 0 0")
    _link_geoms(palm, asset, "palm", enumerate(hand.palm_capsules), enumerate(hand.palm_shapes))
    contact = ET.SubElement(root, "contact")
    actuators = ET.SubElement(root, "actuator")
    equality = ET.SubElement(root, "equality")
    gains = dict(zip(hand.joint_names, joint_gains(hand), strict=True))
    names = ["palm"]
    for finger in hand.fingers:
        bodies = _finger_bodies(palm, asset, actuators, equality, finger, gains, settings.timestep)
        names += bodies
        for i, a in enumerate(bodies):
            for b in bodies[i + 1 :]:
                ET.SubElement(contact, "exclude", body1=a, body2=b)
    for a, b in _extra_excludes(hand, names):
        ET.SubElement(contact, "exclude", body1=a, body2=b)
    return root, asset, world


def _extra_excludes(hand: Hand, bodies: list[str]) -> list[tuple[str, str]]:
    """The body pairs of ``hand.extra["collision_exclude"]``, checked against ``bodies``."""
    pairs = []
    for pair in hand.extra.get("collision_exclude", ()):
        if len(pair) != 2 or any(name not in bodies for name in pair):
            raise InputError(
                f"hand {hand.name!r}: extra.collision_exclude: {pair!r} is not a pair of the "
                f"generated bodies ({', '.join(bodies)})"
            )
        if pair[0] != pair[1] and pair[0].split("/")[0] != pair[1].split("/")[0]:
            pairs.append((str(pair[0]), str(pair[1])))
    return pairs


def _settings(timestep: float | None, settings: Protocol | str | None) -> Protocol:
    base = protocol("dexgraspbench" if settings is None else settings)
    if timestep is not None and timestep != base.timestep:
        base = replace(base, timestep=float(timestep))
    return base


def _xml(root: ET.Element) -> str:
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def hand_mjcf(
    hand: Hand,
    *,
    friction: tuple[float, float] | None = None,
    timestep: float | None = None,
    settings: Protocol | str | None = None,
) -> str:
    """The MJCF document of a hand (module docstring), loadable on its own.

    Parameters
    ----------
    hand : Hand
        A spatial hand.
    friction : (float, float), optional
        Tangential and torsional (m) friction of every geom; default the hand's
        ``(mu, mu_torsion)``.
    timestep : float, optional
        s; default the settings' (0.004). The servos' armature and damping follow from it.
    settings : Protocol or str, optional
        Solver options (integrator, cone, impratio, noslip, condim); default
        ``"dexgraspbench"``'s.

    Returns
    -------
    str
        ``mujoco.MjModel.from_xml_string(hand_mjcf(hand))`` loads it.

    Raises
    ------
    InputError
        A planar hand, or geometry attached to a joint the finger does not have.
    """
    friction = (hand.mu, hand.mu_torsion) if friction is None else friction
    root, _, _ = _hand_root(hand, friction=friction, settings=_settings(timestep, settings))
    return _xml(root)


def scene_mjcf(
    hand: Hand,
    pieces: Sequence[np.ndarray] | None,
    X_PO: np.ndarray,
    *,
    mass: float,
    inertia: np.ndarray,
    center_of_mass: np.ndarray | None = None,
    friction: tuple[float, float],
    settings: Protocol | str | None = None,
) -> str:
    """The MJCF document of the hand with the object (module docstring).

    Parameters
    ----------
    hand : Hand
    pieces : list of ndarray, shapes (V_i, 3), or None
        Vertices of the object's convex pieces in its frame O (:func:`convex_pieces`); None
        or empty: the hand alone.
    X_PO : ndarray, shape (4, 4)
        The object's initial pose in the palm (= world) frame.
    mass : float
        kg.
    inertia : ndarray, shape (3, 3)
        About the centre of mass, in O's axes (kg m^2).
    center_of_mass : ndarray, shape (3,), optional
        In O; default its origin.
    friction : (float, float)
        Tangential and torsional (m), on every geom.
    settings : Protocol or str, optional
        Timestep and solver options; default ``"dexgraspbench"``'s.
    """
    settings = _settings(None, settings)
    root, asset, world = _hand_root(hand, friction=friction, settings=settings)
    if pieces is not None and len(pieces):
        body = ET.SubElement(world, "body", name="object")
        _place(body, np.asarray(X_PO, float))
        ET.SubElement(body, "freejoint", name="object")
        com = np.zeros(3) if center_of_mass is None else np.asarray(center_of_mass, float)
        inertial = ET.SubElement(body, "inertial", pos=_text(com), mass=_text([mass]))
        inertial.set("fullinertia", _full_inertia(inertia))
        for i, vertices in enumerate(pieces):
            vertices = np.asarray(vertices, dtype=float)
            if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 4:
                raise InputError(
                    f"pieces[{i}]: expected the vertices (V >= 4, 3) of a convex piece, "
                    f"got shape {vertices.shape}"
                )
            name = f"object/piece{i}"
            ET.SubElement(asset, "mesh", name=name, vertex=_text(vertices))
            ET.SubElement(body, "geom", name=name, type="mesh", mesh=name, rgba="0.8 0.5 0.3 1")
    return _xml(root)


# --------------------------------------------------------------------------------------------
# the compiled scene
# --------------------------------------------------------------------------------------------


def _names(model: mujoco.MjModel, kind: mujoco.mjtObj, ids: Iterable[int]) -> tuple[str, ...]:
    return tuple(mujoco.mj_id2name(model, kind, int(i)) for i in ids)


@dataclass
class Scene:
    """A compiled MuJoCo model of a hand (and object) with the indices the checks need.

    Attributes
    ----------
    hand : Hand
    model : mujoco.MjModel
    data : mujoco.MjData
    xml : str
        The MJCF it was compiled from.
    hand_geoms : ndarray of int, shape (G,)
        Geom ids of the hand (palm, links, fingertips).
    object_geoms : ndarray of int, shape (P,)
        Geom ids of the object's pieces (empty without an object).
    object_body : int or None
        Body id of the object.
    qpos_hand : ndarray of int, shape (m,)
        ``qpos`` addresses of the hand's joints, in ``hand.joint_names`` order.
    actuators : ndarray of int, shape (m,)
        Actuator ids, same order.
    qpos_object : int or None
        ``qpos`` address of the object's free joint (position, then quaternion w, x, y, z).
    qpos_coupled : ndarray of int, shape (c,)
        ``qpos`` addresses of the coupled joints, in the order of
        :func:`planner.hands.kinematics.coupled_values` (held to their sources by equalities).
    """

    hand: Hand
    model: mujoco.MjModel
    data: mujoco.MjData
    xml: str
    hand_geoms: np.ndarray
    object_geoms: np.ndarray
    object_body: int | None
    qpos_hand: np.ndarray
    actuators: np.ndarray
    qpos_object: int | None
    qpos_coupled: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    qpos_idle: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    """``qpos`` addresses of the idle joints of a hand restricted to some fingers
    (``hand.idle_joints``, then ``hand.idle_coupled``), held at ``idle_values``."""
    idle_actuators: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    """The servos of the idle actuated joints (``hand.idle_joints``), whose targets
    :meth:`set_posture` sets to their values."""
    idle_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _pairs: dict = field(default_factory=dict, repr=False)

    @property
    def hand_geom_names(self) -> tuple[str, ...]:
        """Names of ``hand_geoms``."""
        if "geom names" not in self._pairs:
            self._pairs["geom names"] = _names(
                self.model, mujoco.mjtObj.mjOBJ_GEOM, self.hand_geoms
            )
        return self._pairs["geom names"]

    def hand_bodies(self) -> tuple[np.ndarray, list[int], tuple[str, ...]]:
        """The body of each hand geom (G,), the hand's bodies carrying geoms (in geom order)
        and their names."""
        if "bodies" not in self._pairs:
            body_ids = self.model.geom_bodyid[self.hand_geoms]
            bodies = list(dict.fromkeys(int(b) for b in body_ids))
            names = _names(self.model, mujoco.mjtObj.mjOBJ_BODY, bodies)
            self._pairs["bodies"] = (body_ids, bodies, names)
        return self._pairs["bodies"]

    def self_pair_names(self) -> tuple[tuple[str, str], ...]:
        """Geom names of :meth:`self_pairs`."""
        if "self names" not in self._pairs:
            name = lambda g: mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, int(g))  # noqa: E731
            self._pairs["self names"] = tuple((name(a), name(b)) for a, b in self.self_pairs())
        return self._pairs["self names"]

    def set_posture(self, q: np.ndarray, X_PO: np.ndarray | None = None) -> None:
        """Put the hand at joint values ``q`` (m,) and the object at ``X_PO`` (4, 4), zero
        velocities, and compute the poses of every body, geom and site (``mj_kinematics``)."""
        d = self.data
        d.qpos[self.qpos_hand] = q
        if len(self.qpos_coupled):
            model_hand = self.hand if self.hand.base is None else self.hand.base
            d.qpos[self.qpos_coupled] = coupled_values(model_hand, full_joint_values(self.hand, q))[
                1
            ]
        if len(self.qpos_idle):  # a subset hand's idle fingers, held at their posture
            d.qpos[self.qpos_idle] = self.idle_values[: len(self.qpos_idle)]
            d.ctrl[self.idle_actuators] = self.idle_values[: len(self.idle_actuators)]
        if X_PO is not None and self.qpos_object is not None:
            a = self.qpos_object
            d.qpos[a : a + 3] = X_PO[:3, 3]
            d.qpos[a + 3 : a + 7] = _quat(X_PO[:3, :3])
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(self.model, d)

    def object_pose(self) -> np.ndarray:
        """The object's current pose in the palm frame, ``X_PO`` (4, 4)."""
        X = np.eye(4)
        X[:3, :3] = self.data.xmat[self.object_body].reshape(3, 3)
        X[:3, 3] = self.data.xpos[self.object_body]
        return X

    def hand_object_pairs(self) -> np.ndarray:
        """Geom id pairs (N, 2): every hand geom with every object piece."""
        if "object" not in self._pairs:
            h, o = np.meshgrid(self.hand_geoms, self.object_geoms, indexing="ij")
            self._pairs["object"] = np.stack([h.ravel(), o.ravel()], axis=1).astype(int)
        return self._pairs["object"]

    def self_pairs(self) -> np.ndarray:
        """Geom id pairs (S, 2) of the hand that MuJoCo lets collide: not in one body or
        welded bodies, not a body with its parent (MuJoCo's parent filter), not an excluded
        body pair (every pair within one finger, and ``Hand.extra["collision_exclude"]``)."""
        if "self" not in self._pairs:
            self._pairs["self"] = _self_pairs(self.model, self.hand_geoms)
        return self._pairs["self"]


def _excluded(model: mujoco.MjModel) -> set[tuple[int, int]]:
    """Body id pairs (both orders) of the model's ``<exclude>`` elements."""
    out = set()
    for signature in model.exclude_signature:
        a, b = int(signature) >> 16, int(signature) & 0xFFFF
        out |= {(a, b), (b, a)}
    return out


def _self_pairs(model: mujoco.MjModel, geoms: np.ndarray) -> np.ndarray:
    weld, parent = model.body_weldid, model.body_parentid
    excluded = _excluded(model)
    pairs = []
    for i, g1 in enumerate(geoms):
        for g2 in geoms[i + 1 :]:
            b1, b2 = int(model.geom_bodyid[g1]), int(model.geom_bodyid[g2])
            w1, w2 = weld[b1], weld[b2]
            if w1 == w2 or w1 == weld[parent[w2]] or w2 == weld[parent[w1]]:
                continue
            if (b1, b2) in excluded:
                continue
            pairs.append((int(g1), int(g2)))
    return np.array(pairs, dtype=int).reshape(-1, 2)


def build_scene(
    hand: Hand,
    pieces: Sequence[np.ndarray] | None = None,
    X_PO: np.ndarray | None = None,
    *,
    mass: float = 0.1,
    inertia: np.ndarray | None = None,
    center_of_mass: np.ndarray | None = None,
    friction: tuple[float, float] | None = None,
    settings: Protocol | str | None = None,
) -> Scene:
    """Compile :func:`scene_mjcf` (the hand alone when ``pieces`` is None) into a :class:`Scene`.

    ``inertia`` defaults to that of a solid ball of 2 cm radius of the given mass (enough for
    geometric checks; verification passes the object's own); ``friction`` to the hand's.
    Build once and reuse for many postures (:meth:`Scene.set_posture`, :func:`penetrations`).
    """
    X_PO = np.eye(4) if X_PO is None else np.asarray(X_PO, dtype=float)
    if X_PO.shape != (4, 4):
        raise InputError(f"X_PO: expected shape (4, 4), got {X_PO.shape}")
    inertia = np.eye(3) * 0.4 * mass * 0.02**2 if inertia is None else inertia
    friction = (hand.mu, hand.mu_torsion) if friction is None else friction
    xml = scene_mjcf(
        hand,
        pieces,
        X_PO,
        mass=mass,
        inertia=inertia,
        center_of_mass=center_of_mass,
        friction=friction,
        settings=settings,
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    body_of = model.geom_bodyid
    object_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    object_body = None if object_body < 0 else int(object_body)
    geoms = np.arange(model.ngeom)
    joint = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
    actuator = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)  # noqa: E731
    scene = Scene(
        hand=hand,
        model=model,
        data=data,
        xml=xml,
        hand_geoms=geoms[body_of != (-1 if object_body is None else object_body)],
        object_geoms=geoms[body_of == (-1 if object_body is None else object_body)],
        object_body=object_body,
        qpos_hand=np.array([model.jnt_qposadr[joint(n)] for n in hand.joint_names], dtype=int),
        actuators=np.array([actuator(n) for n in hand.joint_names], dtype=int),
        qpos_object=None if object_body is None else int(model.jnt_qposadr[joint("object")]),
        qpos_coupled=np.array(
            [model.jnt_qposadr[joint(n)] for n in _coupled_names(hand)], dtype=int
        ),
    )
    if hand.base is not None:  # the idle joints: actuated ones, then the constant coupled ones
        idle = list(hand.idle_joints) + [
            pair for pair in hand.idle_coupled if pair[0] not in _coupled_names(hand)
        ]
        scene.qpos_idle = np.array([model.jnt_qposadr[joint(n)] for n, _ in idle], dtype=int)
        scene.idle_actuators = np.array([actuator(n) for n, _ in hand.idle_joints], dtype=int)
        scene.idle_values = np.array([v for _, v in idle], dtype=float)
    scene.set_posture(np.zeros(hand.dof), X_PO)
    return scene


def _coupled_names(hand: Hand) -> list[str]:
    """The coupled joints the scene holds to their leaders: the hand's, or for a subset
    hand those of its full hand (idle leaders included)."""
    model_hand = hand if hand.base is None else hand.base
    return coupled_values(model_hand, np.zeros(model_hand.dof))[0]


# --------------------------------------------------------------------------------------------
# penetrations
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Penetrations:
    """Signed distances between the hand and the object, and within the hand, at one posture.

    Distances are MuJoCo's ``mj_geomDistance`` (positive apart, negative the penetration depth),
    resolved up to ``DISTMAX``. The object is a union of convex pieces; a geom's distance is
    the smallest over the pieces, so its depth is the deepest into any one piece (a lower bound
    of the depth into the union when a geom straddles pieces).

    Attributes
    ----------
    geoms : tuple of str
        Hand geom names, in the order of ``geom_distance``.
    geom_distance : ndarray, shape (G,)
        Each hand geom's signed distance to the object (m; ``DISTMAX`` without an object).
    bodies : tuple of str
        Hand bodies (links) carrying geoms.
    body_distance : ndarray, shape (B,)
        Each body's smallest signed distance to the object: its clearance, or minus its depth.
    self_pairs : tuple of (str, str)
        The hand geom pairs checked for self-collision.
    self_distance : ndarray, shape (S,)
        Their signed distances (m).
    """

    geoms: tuple[str, ...]
    geom_distance: np.ndarray
    bodies: tuple[str, ...]
    body_distance: np.ndarray
    self_pairs: tuple[tuple[str, str], ...]
    self_distance: np.ndarray

    @property
    def body_depth(self) -> np.ndarray:
        """Per body, the deepest penetration into the object (m, >= 0), shape (B,)."""
        return np.maximum(0.0, -self.body_distance)

    @property
    def depth(self) -> float:
        """The deepest penetration of any hand body into the object (m, >= 0)."""
        return float(self.body_depth.max(initial=0.0))

    @property
    def clearance(self) -> float:
        """The smallest signed distance of the hand to the object (m)."""
        return float(self.body_distance.min(initial=DISTMAX))

    @property
    def self_depth(self) -> float:
        """The deepest penetration between two hand geoms that may collide (m, >= 0)."""
        return float(np.maximum(0.0, -self.self_distance).max(initial=0.0))

    def self_penetrating(self) -> dict[str, float]:
        """``"geom1|geom2" -> depth`` (m) of the penetrating self pairs."""
        return {
            f"{a}|{b}": float(-d)
            for (a, b), d in zip(self.self_pairs, self.self_distance, strict=True)
            if d < 0
        }

    def bodies_within(self, distance: float) -> tuple[str, ...]:
        """The hand bodies closer to the object than ``distance`` (m), touching or inside."""
        return tuple(
            b for b, d in zip(self.bodies, self.body_distance, strict=True) if d < distance
        )

    def finger_distance(self, hand: Hand) -> dict[str, float]:
        """Per finger, the smallest signed distance of its bodies to the object (m)."""
        out = {}
        for finger in hand.fingers:
            own = [d for b, d in zip(self.bodies, self.body_distance, strict=True)
                   if b.startswith(f"{finger.name}/")]  # fmt: skip
            out[finger.name] = float(min(own, default=DISTMAX))
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types: per body its depth and distance, the penetrating self pairs."""
        return {
            "depth": self.depth,
            "clearance": self.clearance,
            "bodies": {
                name: {"depth": float(max(0.0, -d)), "distance": float(d)}
                for name, d in zip(self.bodies, self.body_distance, strict=True)
            },
            "self_depth": self.self_depth,
            "self_penetrating": self.self_penetrating(),
        }


def _distances(scene: Scene, pairs: np.ndarray, distmax: float) -> np.ndarray:
    m, d = scene.model, scene.data
    return np.array([mujoco.mj_geomDistance(m, d, int(a), int(b), distmax, None) for a, b in pairs])


def penetrations(
    scene: Scene,
    q: np.ndarray,
    X_PO: np.ndarray | None = None,
    *,
    distmax: float = DISTMAX,
) -> Penetrations:
    """Exact signed distances of the hand to the object and to itself at a posture.

    Each pair is one ``mujoco.mj_geomDistance`` call on the scene's own geoms: the same
    narrow phase (exact for primitives, GJK/EPA for meshes) the simulation's contacts use,
    but for every pair and at any distance up to ``distmax`` (a contact list from
    ``mj_collision`` would need a margin of that size and honour the contact filters).

    Parameters
    ----------
    scene : Scene
        Built once (:func:`build_scene`) and reused for many postures.
    q : array_like, shape (m,)
    X_PO : array_like, shape (4, 4), optional
        The object's pose; default where the scene has it.
    distmax : float
        m; pairs farther apart report ``distmax``.

    Returns
    -------
    Penetrations
    """
    hand = scene.hand
    q = np.asarray(q, dtype=float)
    if q.shape != (hand.dof,) or not np.all(np.isfinite(q)):
        raise InputError(
            f"q: expected {hand.dof} finite joint values for hand {hand.name!r}, got {q.shape}"
        )
    scene.set_posture(q, None if X_PO is None else np.asarray(X_PO, dtype=float))
    G = len(scene.hand_geoms)
    pairs = scene.hand_object_pairs()
    if len(pairs):
        d = _distances(scene, pairs, distmax).reshape(G, len(scene.object_geoms))
        geom_distance = d.min(axis=1)
    else:
        geom_distance = np.full(G, float(distmax))
    body_ids, bodies, body_names = scene.hand_bodies()
    body_distance = np.array([geom_distance[body_ids == b].min() for b in bodies])
    spairs = scene.self_pairs()
    return Penetrations(
        geoms=scene.hand_geom_names,
        geom_distance=geom_distance,
        bodies=body_names,
        body_distance=body_distance,
        self_pairs=scene.self_pair_names(),
        self_distance=_distances(scene, spairs, distmax),
    )
