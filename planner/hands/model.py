r"""The data model of a hand: serial-chain fingers from a palm frame.

Conventions (they are URDF's, so that imported hands map one to one):

- Every frame is a pose ``X_AB`` (4x4 homogeneous, B in A). A finger is a chain
  ``palm -> joint_1 -> ... -> joint_m -> tip``.
- ``Joint.origin`` is the pose of the joint frame in the previous frame (the palm for the
  first joint, else the previous joint's moving frame) at zero joint value. The joint then
  moves its frame by a rotation about (revolute) or a translation along (prismatic)
  ``Joint.axis``, a unit vector in the joint frame. ``fixed`` joints do not move (imported
  chains keep them; they carry no joint variable).
- A finger may carry *branch* joints (:attr:`Finger.branches`): links off the chain to the
  tip, such as the second crank of a four-bar linkage, each placed by ``Joint.origin`` in
  the moving frame of its ``Joint.parent`` (an index into :attr:`Finger.all_joints`, -1 the
  palm). A branch joint is fixed or coupled (:class:`Mimic`), so it adds no joint variable
  and never moves the fingertip: it only carries geometry (collision shapes, visuals).
- ``Finger.tip`` is the pose of the fingertip frame in the last joint's moving frame. The
  fingertip frame's origin is the centre of the fingertip sphere (or the centre of the pad's
  face); its z axis is the pad's outward normal for pads.
- Joint values are in rad (revolute) or m (prismatic), ordered finger by finger, joints in
  chain order, fixed joints skipped: this is the order of theta in (2.2-12).
- A joint with a :class:`Mimic` (URDF ``<mimic>``, an MJCF joint equality) is coupled: it
  moves by ``multiplier * q_source + offset`` of an actuated joint of the same or of another
  finger and carries no joint variable of its own, so theta holds the actuated joints only and
  the coupled joint adds ``multiplier`` times its column to the source's column of
  :math:`\bar J_i`. A finger's variables (:attr:`Finger.variables`) are its own actuated
  joints followed by the joints of other fingers it follows (its *leaders*); a coupling
  across fingers makes J of (2.2-12) not block diagonal (finger i's block has a column in
  another finger's columns of q).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from planner.errors import InputError, PlannerError

__all__ = [
    "PAD_HALF",
    "SHAPE_KINDS",
    "Capsule",
    "CouplingError",
    "Finger",
    "Fingertip",
    "Hand",
    "Inertial",
    "Joint",
    "Mimic",
    "Shape",
    "Visual",
]

SHAPE_KINDS = ("box", "cylinder", "ellipsoid", "mesh")
"""Kinds of :class:`Shape` (spheres and capsules are :class:`Capsule`)."""


class CouplingError(PlannerError):
    """A :class:`Mimic` whose leader is not an actuated joint of the hand; ``finger`` and
    ``joint`` are the indices of the coupled joint (``finger`` None when only the finger was
    known)."""

    def __init__(self, message: str, finger: int | None, joint: int):
        super().__init__(message)
        self.finger, self.joint = finger, joint


@dataclass(frozen=True)
class Mimic:
    """A coupling: the joint's value is ``multiplier * q[joint] + offset``, ``joint`` the name
    of an actuated joint of the same or of another finger of the hand (URDF ``<mimic>``, MJCF
    ``<equality><joint>``)."""

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Joint:
    """One joint of a finger chain. ``type`` is "revolute", "prismatic" or "fixed";
    ``origin`` (4, 4); ``axis`` (3,) unit; ``lower`` <= ``upper`` limits (rad or m);
    ``effort`` the largest actuator torque (N m) or force (N), ``inf`` when unknown; ``kp``
    the gain of its position actuator (N m/rad or N/m), None when the file gives none;
    ``mimic`` the coupling of a joint driven by another (no joint variable of its own);
    ``parent`` only for a branch joint (:attr:`Finger.branches`): the index into
    :attr:`Finger.all_joints` of the joint whose moving frame ``origin`` is given in (-1:
    the palm); None for a joint of the chain (its parent is the joint before it)."""

    name: str
    type: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float = -np.pi
    upper: float = np.pi
    effort: float = np.inf
    kp: float | None = None
    mimic: Mimic | None = None
    parent: int | None = None


@dataclass(frozen=True)
class Capsule:
    """Collision geometry of a link: a capsule between points ``a`` and ``b`` (3,) in the
    moving frame of joint ``joint`` (an index into the finger's :attr:`Finger.all_joints`;
    -1 for the palm),
    of radius ``radius`` (m)."""

    joint: int
    a: np.ndarray
    b: np.ndarray
    radius: float


@dataclass(frozen=True, eq=False)
class Shape:
    r"""Collision geometry of a link other than a capsule or sphere, in MuJoCo's conventions.

    ``pose`` (4, 4) is the shape frame S in the moving frame of joint ``joint`` (an index
    into the finger's :attr:`Finger.all_joints`; -1 for the palm). ``size`` (3,) by ``kind``:

    - ``box``: half-extents along the axes of S;
    - ``cylinder``: (radius, half-length, 0), axis along S's z, centred at S's origin;
    - ``ellipsoid``: semi-axes along the axes of S;
    - ``mesh``: (1, 1, 1); ``vertices`` (V, 3) in S (already scaled) and ``faces`` (F, 3).
      Collision queries use the convex hull of the vertices, as MuJoCo does.

    ``name`` is the geom's or collision element's name in the source file, if any.
    """

    joint: int
    kind: str
    pose: np.ndarray
    size: np.ndarray
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if self.kind not in SHAPE_KINDS:
            raise InputError(
                f"Shape.kind: unknown {self.kind!r}; allowed: {', '.join(SHAPE_KINDS)}"
            )
        if self.kind == "mesh" and (self.vertices is None or len(self.vertices) < 4):
            raise InputError("Shape: a mesh shape needs at least 4 vertices")


@dataclass(frozen=True, eq=False)
class Visual:
    """Visual geometry of a link, for pictures only: never collided, never planned with.

    ``shape`` is in the moving frame of joint ``shape.joint`` of finger ``finger`` (-1, with
    ``shape.joint`` -1, for the palm), as collision shapes are. A ``mesh`` shape is drawn as
    it is (not its convex hull); spheres are ellipsoids, capsules meshes. Imported from a
    URDF's ``<visual>`` elements or an MJCF's non-colliding geoms (``contype=0
    conaffinity=0``).
    """

    finger: int
    shape: Shape


@dataclass(frozen=True)
class Inertial:
    """Inertial data of the link moved by joint ``joint``: mass (kg), centre of mass (3,) in
    that joint's moving frame, inertia (3, 3) about the centre of mass (kg m^2)."""

    joint: int
    mass: float
    com: np.ndarray
    inertia: np.ndarray


PAD_HALF = 5e-4
"""m, half the thickness of the plate that stands for a flat pad fingertip wherever a pad
needs a solid (the MuJoCo scenes, an idle finger's pad in a subset hand's palm): its outer
face is the pad, its half-width the pad's ``patch_radius``."""


@dataclass(frozen=True)
class Fingertip:
    """The fingertip surface: ``shape`` "sphere" (radius ``radius``, m) or "pad" (flat,
    ``radius`` 0); ``patch_radius`` is the contact patch radius a of Appendix A (m).

    ``pad_direction`` is the unit outward direction (x, y, z), in the fingertip frame, of the
    side of the fingertip meant to touch (the pad); a contact is usable when the direction
    from the fingertip centre to the contact point lies within ``pad_cone`` (rad) of it.
    None (the default) allows the whole sphere."""

    shape: str
    radius: float
    patch_radius: float
    pad_direction: tuple[float, float, float] | None = None
    pad_cone: float = float(np.pi)


@dataclass(frozen=True)
class Finger:
    """A serial chain from the palm to a fingertip, and the branch links hanging off it."""

    name: str
    joints: tuple[Joint, ...]
    tip: np.ndarray
    fingertip: Fingertip
    capsules: tuple[Capsule, ...] = ()
    inertials: tuple[Inertial, ...] = ()
    shapes: tuple[Shape, ...] = ()
    branches: tuple[Joint, ...] = ()
    """Joints off the chain (module docstring), fixed or coupled, each with its ``parent``;
    they follow :attr:`joints` in :attr:`all_joints`, the list shapes are attached to."""

    def __post_init__(self) -> None:
        self._check_branches()
        self.all_columns  # noqa: B018 (checks every coupling once, at construction)

    def _check_branches(self) -> None:
        for index, joint in enumerate(self.joints):
            if joint.parent is not None:
                raise CouplingError(
                    f"finger {self.name!r}: joint {joint.name!r} is on the chain to the tip "
                    "and has a parent; only branch joints name their parent",
                    None,
                    index,
                )
        for index, joint in enumerate(self.branches, start=len(self.joints)):
            if joint.parent is None or not -1 <= joint.parent < index:
                raise CouplingError(
                    f"finger {self.name!r}: branch joint {joint.name!r} needs a parent joint "
                    f"listed before it (an index in -1..{index - 1}, -1 the palm); got "
                    f"{joint.parent!r}",
                    None,
                    index,
                )
            if joint.type != "fixed" and joint.mimic is None:
                raise CouplingError(
                    f"finger {self.name!r}: branch joint {joint.name!r} moves but follows no "
                    "joint; a branch joint is fixed or coupled (mimic), as it cannot move the "
                    "fingertip",
                    None,
                    index,
                )

    @property
    def all_joints(self) -> tuple[Joint, ...]:
        """The chain's joints, then the branch joints: what shapes, capsules and
        :func:`planner.hands.kinematics.joint_frames` index."""
        return self.joints + self.branches

    @property
    def moving_joints(self) -> tuple[Joint, ...]:
        """The joints that carry a joint variable (not "fixed", not coupled)."""
        return tuple(j for j in self.joints if j.type != "fixed" and j.mimic is None)

    @property
    def driven_joints(self) -> tuple[Joint, ...]:
        """Every joint that moves: the actuated ones and the coupled ones, in chain order,
        then the coupled branch joints."""
        return tuple(j for j in self.all_joints if j.type != "fixed")

    @cached_property
    def leaders(self) -> tuple[str, ...]:
        """Names of the joints of other fingers that coupled joints of this finger follow, in
        chain order of their first follower (:class:`Hand` checks that they exist)."""
        own = {j.name for j in self.all_joints}
        out: list[str] = []
        for joint in self.driven_joints:
            if joint.mimic is not None and joint.mimic.joint not in own:
                if joint.mimic.joint not in out:
                    out.append(joint.mimic.joint)
        return tuple(out)

    @property
    def variables(self) -> tuple[str, ...]:
        """The finger's variables theta_i (n_i,): its actuated joints, then its leaders."""
        return tuple(j.name for j in self.moving_joints) + self.leaders

    @property
    def joint_columns(self) -> tuple[tuple[int, float, float] | None, ...]:
        """Per joint of :attr:`joints` (the chain): None (fixed), or ``(column,
        multiplier, offset)``, its value being ``multiplier * theta_i[column] + offset``
        (1, 0 for an actuated joint), ``column`` an index into :attr:`variables`."""
        return self.all_columns[: len(self.joints)]

    @cached_property
    def all_columns(self) -> tuple[tuple[int, float, float] | None, ...]:
        """:attr:`joint_columns` for every joint of :attr:`all_joints`.

        Raises
        ------
        CouplingError
            A coupling to a joint of this finger that is fixed or itself coupled.
        """
        columns = {name: c for c, name in enumerate(self.variables)}
        out: list[tuple[int, float, float] | None] = []
        for index, joint in enumerate(self.all_joints):
            if joint.type == "fixed":
                out.append(None)
            elif joint.mimic is None:
                out.append((columns[joint.name], 1.0, 0.0))
            elif joint.mimic.joint in columns:
                m = joint.mimic
                out.append((columns[m.joint], float(m.multiplier), float(m.offset)))
            else:
                raise CouplingError(
                    f"finger {self.name!r}: joint {joint.name!r} mimics {joint.mimic.joint!r}, "
                    f"which is not an actuated joint (actuated here: "
                    f"{', '.join(j.name for j in self.moving_joints) or 'none'}); couplings to "
                    "fixed or coupled joints are not supported",
                    None,
                    index,
                )
        return tuple(out)

    @property
    def is_coupled(self) -> bool:
        """Whether any joint of the finger is coupled to another."""
        return any(j.mimic is not None for j in self.all_joints)


@dataclass(frozen=True)
class Hand:
    """A hand: fingers from a palm frame, a default contact model and friction.

    ``planar`` hands move in the x-y plane of the palm (revolute axes along z), for the
    paper's planar examples. ``source`` names the file a hand was imported from, if any.
    """

    name: str
    fingers: tuple[Finger, ...]
    contact_model: str = "pcwf"
    mu: float = 0.5
    mu_torsion: float = 0.0
    planar: bool = False
    palm_capsules: tuple[Capsule, ...] = ()
    palm_shapes: tuple[Shape, ...] = ()
    visuals: tuple[Visual, ...] = ()
    """What the hand looks like (:class:`Visual`), drawn by :mod:`planner.render`; planning
    and collision checks ignore it, and hand descriptions leave it out (see
    :func:`planner.hands.description_writer.hand_to_dict`)."""
    source: str | None = None
    description: str = ""
    extra: dict = field(default_factory=dict)
    default_measure: str | None = None
    """The PM family a plan uses when its options name none (None: "task"); "epsilon" for
    parallel-jaw grippers, whose joints can neither impart nor resist object motion, so the
    paper's manipulability measures mu_t and mu_w are 0 for them."""
    base: Hand | None = field(default=None, repr=False, compare=False)
    """For a hand restricted to some of its fingers (:func:`planner.hands.subset.subset_hand`):
    the full hand. Its idle fingers are fixed geometry of this hand's palm, held at
    :attr:`idle_joints`; MuJoCo scenes are built from the full hand with those joints held."""
    idle_joints: tuple[tuple[str, float], ...] = ()
    """``(joint, value)`` of every actuated joint of :attr:`base` that is not a joint variable
    of this hand (the idle fingers' joints), in the full hand's joint order."""
    idle_coupled: tuple[tuple[str, float], ...] = ()
    """``(joint, value)`` of the coupled joints of :attr:`base` that became constants: those of
    idle fingers, and those of active fingers whose leader is idle (fixed joints here)."""

    def __post_init__(self) -> None:
        self.finger_columns  # noqa: B018 (checks every leader once, at construction)

    @cached_property
    def finger_columns(self) -> tuple[slice | np.ndarray, ...]:
        """Per finger, the columns of q (..., m) holding its variables
        (:attr:`Finger.variables`): its own slice of q, or, for a finger with leaders on
        other fingers, an int array (n_i,) of its own columns then its leaders'.

        Raises
        ------
        CouplingError
            A leader that is not an actuated joint of another finger.
        """
        starts = np.cumsum([0] + [len(f.moving_joints) for f in self.fingers])
        index = {name: c for c, name in enumerate(self.joint_names)}
        out: list[slice | np.ndarray] = []
        for i, (finger, start, stop) in enumerate(
            zip(self.fingers, starts[:-1], starts[1:], strict=True)
        ):
            self._check_leaders(i, index)
            own = slice(int(start), int(stop))
            if finger.leaders:
                leaders = [index[n] for n in finger.leaders]
                out.append(np.r_[np.arange(start, stop), leaders].astype(int))
            else:
                out.append(own)
        return tuple(out)

    def _check_leaders(self, i: int, actuated: dict) -> None:
        """Raise :class:`CouplingError` for finger i's first joint mimicking a joint that is
        not in ``actuated`` (the hand's actuated joint names)."""
        for j, joint in enumerate(self.fingers[i].all_joints):
            if joint.mimic is not None and joint.mimic.joint not in actuated:
                raise CouplingError(
                    f"finger {self.fingers[i].name!r}: joint {joint.name!r} mimics "
                    f"{joint.mimic.joint!r}, which is not an actuated joint of the hand "
                    f"(actuated: {', '.join(actuated) or 'none'}); couplings to fixed or "
                    "coupled joints are not supported",
                    i,
                    j,
                )

    @property
    def has_link_geometry(self) -> bool:
        """Whether any link or the palm carries collision geometry (capsules or shapes)."""
        return bool(
            self.palm_capsules
            or self.palm_shapes
            or any(f.capsules or f.shapes for f in self.fingers)
        )

    @property
    def is_coupled(self) -> bool:
        """Whether any joint of the hand is coupled to another (:class:`Mimic`)."""
        return any(f.is_coupled for f in self.fingers)

    @property
    def dof(self) -> int:
        """m, the number of joint variables of the hand."""
        return sum(len(f.moving_joints) for f in self.fingers)

    @property
    def joint_names(self) -> list[str]:
        """Joint variable names in the order of theta (2.2-12)."""
        return [j.name for f in self.fingers for j in f.moving_joints]
