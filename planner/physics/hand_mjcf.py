r"""The MuJoCo model (MJCF) of a hand, generated from its description.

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
:func:`planner.physics.penetrations.penetrations` checks exactly the pairs MuJoCo lets
collide.

The hand holding an object is :mod:`planner.physics.scene`'s: its
:func:`~planner.physics.scene.scene_mjcf` adds the object to this model's tree.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import replace
from typing import Any

import mujoco
import numpy as np

from planner.errors import InputError
from planner.hands.model import PAD_HALF, Capsule, Finger, Hand, Joint, Shape
from planner.physics.protocols import Protocol, protocol

__all__ = [
    "DEFAULT_KP",
    "STABILITY",
    "hand_mjcf",
    "joint_gains",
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
        name = f"{finger.name}/{joint.name}"
        body = _joint_body(_parent_body(palm, bodies, joint), name, joint, finger, k)
        bodies.append(body)
        names.append(name)
        if joint.type != "fixed":
            _moving_joint(body, actuators, equality, joint, gains, timestep)
        _link_geoms(body, asset, name, _on_joint(finger.capsules, k), _on_joint(finger.shapes, k))
    # the fingertip is on the chain's last body
    _fingertip(bodies[len(finger.joints) - 1] if finger.joints else palm, finger)
    return names


def _parent_body(palm: ET.Element, bodies: list[ET.Element], joint: Joint) -> ET.Element:
    """The body a joint's body is a child of: on the chain the previous joint's (the palm for
    the first), for a branch joint its parent's; ``bodies`` those of the finger so far."""
    if joint.parent is None:  # on the chain: the previous joint's body, the palm first
        return bodies[-1] if bodies else palm
    # a branch joint, on its parent's body
    return palm if joint.parent < 0 else bodies[joint.parent]


def _joint_body(parent: ET.Element, name: str, joint: Joint, finger: Finger, k: int) -> ET.Element:
    """The body of joint k of a finger, placed at the joint's origin, with the inertials
    attached to it."""
    body = ET.SubElement(parent, "body", name=name)
    _place(body, np.asarray(joint.origin, float))
    for inertial in finger.inertials:
        if inertial.joint == k:
            element = ET.SubElement(body, "inertial", pos=_text(inertial.com))
            element.set("mass", _text([inertial.mass]))
            element.set("fullinertia", _full_inertia(inertial.inertia))
    return body


def _moving_joint(
    body: ET.Element,
    actuators: ET.Element,
    equality: ET.Element,
    joint: Joint,
    gains: dict[str, float],
    timestep: float,
) -> None:
    """Add a revolute or prismatic joint to its body, with its servo, or for a coupled joint
    the equality ``q = multiplier * q_source + offset`` instead."""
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
        return
    servo = ET.SubElement(actuators, "position", name=joint.name, joint=joint.name)
    servo.set("kp", _text([kp]))
    servo.set("ctrlrange", _text([joint.lower, joint.upper]))
    if np.isfinite(joint.effort):
        servo.set("forcerange", _text([-joint.effort, joint.effort]))


def _fingertip(parent: ET.Element, finger: Finger) -> None:
    """Add the fingertip's site and geom (a sphere, or a thin plate for a pad) to the body of
    the chain's last joint (the palm for a finger without joints)."""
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


def _hand_root(
    hand: Hand,
    *,
    friction: tuple[float, float],
    settings: Protocol,
) -> tuple[ET.Element, ET.Element, ET.Element]:
    """The MJCF tree of the hand; returns the root, the asset and the worldbody elements. A
    hand restricted to some fingers (``hand.base``) is modelled as its full hand: the idle
    fingers keep their bodies, joints and servos, held at their values by
    :class:`~planner.physics.scene.Scene`."""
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
