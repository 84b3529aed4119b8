"""MuJoCo models of a hand holding an object, generated from its description and compiled.

**The scene** (:func:`build_scene`) adds the object to the hand's model
(:mod:`planner.physics.hand_mjcf`): a free body ``object`` at ``X_PO`` whose
geoms ``object/piece<i>`` are its convex pieces (mesh assets given by their vertices, in O), with
its mass and its inertia about its centre of mass given explicitly; the protocol's solver
options; gravity 0.

:class:`Scene` is the compiled model (of :func:`scene_mjcf`'s document, or of the hand alone)
with the indices the checks need: the hand's and the object's geoms, bodies and ``qpos``
addresses, the coupled joints held to their leaders and, for a hand restricted to some fingers,
the idle joints held at their posture (:meth:`Scene.set_posture`); and the hand's geom pairs
that MuJoCo lets collide (:meth:`Scene.self_pairs`), whose distances
:func:`planner.physics.penetrations.penetrations` measures.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from planner.errors import InputError
from planner.hands.kinematics import coupled_values, full_joint_values
from planner.hands.model import Hand
from planner.physics.hand_mjcf import (
    _full_inertia,
    _hand_root,
    _place,
    _quat,
    _settings,
    _text,
    _xml,
)
from planner.physics.protocols import Protocol

__all__ = [
    "Scene",
    "build_scene",
    "scene_mjcf",
]


# --------------------------------------------------------------------------------------------
# the hand with the object, as MJCF
# --------------------------------------------------------------------------------------------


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
