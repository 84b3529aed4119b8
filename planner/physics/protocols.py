r"""Verification protocols: the numbers a physics check of a grasp is run with, as data.

A protocol is named after its source, so that success rates are comparable with published ones
(docs/architecture.md#planner-subpackages). Two are defined (``/work/shared/physics-protocol.md``):

- ``dexgraspbench``: DexGraspBench (the MuJoCo benchmark of BODex), fixed-hand evaluation. The
  object's mass is 0.1 kg, friction 0.6 tangential and 0.02 torsional, the disturbance
  10 m newtons = 1 N, held if it moves less than 5 cm and turns less than 15 degrees.
- ``strict``: ours. The object's real mass, the plan's friction, a disturbance of the object's
  full weight m g (g = 9.81 m/s^2), held if it moves less than 2 cm and turns less than
  15 degrees.

Both: MuJoCo with timestep 0.004 s, the implicitfast integrator, elliptic cones, impratio 10,
2 noslip iterations, condim 4 contacts; six disturbance directions (-x, +x, -y, +y, -z, +z of
the object frame O); a hold of 2 s checked every 50 steps; a grasp whose hand penetrates the
object or itself by more than 1 cm at the grasp posture fails before simulating.

The durations of the two closing ramps (pre-grasp to grasp, grasp to squeeze) are not given
by the published description; ours are :data:`APPROACH_DURATION` and
:data:`SQUEEZE_DURATION`, long against the servo's time constant (about 0.02 s with the
default gains of :mod:`planner.physics.hand_mjcf`) so that each ramp ends near equilibrium.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from planner.errors import InputError

__all__ = [
    "APPROACH_DURATION",
    "GRAVITY",
    "PROTOCOLS",
    "SQUEEZE_DURATION",
    "Protocol",
    "preference",
    "protocol",
]

GRAVITY = 9.81
"""m/s^2, the acceleration of the strict protocol's weight."""
APPROACH_DURATION = 0.4
"""s, our ramp of the actuator targets from the pre-grasp to the grasp posture."""
SQUEEZE_DURATION = 0.4
"""s, our ramp of the actuator targets from the grasp to the squeeze posture."""


@dataclass(frozen=True)
class Protocol:
    """The numbers of one verification protocol (module docstring).

    Attributes
    ----------
    name, source : str
        Its name and where its numbers come from.
    mass : float or None
        Object mass (kg); None: the object's real mass.
    friction : (float, float) or None
        Tangential and torsional (m) coefficients on every geom; None: the plan's.
    force_per_kg : float or None
        The disturbance is ``force_per_kg * mass`` newtons (N/kg) ...
    force_newtons : float or None
        ... or this many newtons (exactly one of the two is given).
    timestep : float
        s.
    approach_duration, squeeze_duration : float
        s, the two linear ramps of the actuator targets.
    hold_duration : float
        s, the disturbance is held this long ...
    check_every : int
        ... and the object's pose checked after every this many steps.
    max_translation : float
        m, held while the object's centre of mass stays closer than this to its initial place.
    max_rotation : float
        deg, and while it turns less than this from its initial orientation.
    max_penetration : float
        m, a deeper penetration (into the object, or of the hand into itself) at the grasp
        posture fails the grasp outright.
    contact_distance : float
        m, a hand body this close to the object at the grasp posture counts as in contact
        (recorded, not judged).
    integrator, cone : str
        MuJoCo's ``option`` attributes.
    impratio : float
    noslip_iterations : int
    condim : int
        Contact dimensionality of every geom (4: two tangential and one torsional friction).
    """

    name: str
    source: str
    mass: float | None
    friction: tuple[float, float] | None
    force_per_kg: float | None = None
    force_newtons: float | None = None
    timestep: float = 0.004
    approach_duration: float = APPROACH_DURATION
    squeeze_duration: float = SQUEEZE_DURATION
    hold_duration: float = 2.0
    check_every: int = 50
    max_translation: float = 0.05
    max_rotation: float = 15.0
    max_penetration: float = 0.01
    contact_distance: float = 0.002
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    impratio: float = 10.0
    noslip_iterations: int = 2
    condim: int = 4

    def __post_init__(self) -> None:
        if (self.force_per_kg is None) == (self.force_newtons is None):
            raise InputError(
                f"protocol {self.name!r}: give exactly one of force_per_kg and force_newtons"
            )
        for field in ("timestep", "approach_duration", "squeeze_duration", "hold_duration"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"protocol {self.name!r}: {field} must be > 0, got {value!r}")
        if self.hold_steps % self.check_every:
            raise InputError(
                f"protocol {self.name!r}: the hold ({self.hold_steps} steps) must be a whole "
                f"number of checks of {self.check_every} steps"
            )

    def force(self, mass: float) -> float:
        """The disturbance (N) for an object of ``mass`` kg (the mass the scene uses)."""
        if self.force_newtons is not None:
            return float(self.force_newtons)
        assert self.force_per_kg is not None  # exactly one of the two (__post_init__)
        return float(self.force_per_kg * mass)

    @property
    def approach_steps(self) -> int:
        """Steps of the pre-grasp -> grasp ramp."""
        return max(1, round(self.approach_duration / self.timestep))

    @property
    def squeeze_steps(self) -> int:
        """Steps of the grasp -> squeeze ramp."""
        return max(1, round(self.squeeze_duration / self.timestep))

    @property
    def hold_steps(self) -> int:
        """Steps of the hold under the disturbance."""
        return max(1, round(self.hold_duration / self.timestep))

    def to_dict(self) -> dict:
        """Plain JSON types."""
        out = asdict(self)
        out["friction"] = None if self.friction is None else list(self.friction)
        return out


PROTOCOLS: dict[str, Protocol] = {
    "dexgraspbench": Protocol(
        name="dexgraspbench",
        source=(
            "DexGraspBench, the MuJoCo benchmark of BODex (Chen et al., 2025): config/task/"
            "eval.yaml and its fixed-hand evaluation; object 0.1 kg, friction 0.6/0.02, "
            "force 10 m, 5 cm and 15 deg"
        ),
        mass=0.1,
        friction=(0.6, 0.02),
        force_per_kg=10.0,
        max_translation=0.05,
    ),
    "strict": Protocol(
        name="strict",
        source=(
            "grasp-planner's own (physics-protocol.md): the object's real mass, the plan's "
            "friction, a force of its weight m g, 2 cm and 15 deg"
        ),
        mass=None,
        friction=None,
        force_per_kg=GRAVITY,
        max_translation=0.02,
    ),
}
"""The named protocols."""


def protocol(name: str | Protocol) -> Protocol:
    """The protocol named ``name`` (a :class:`Protocol` is returned as is).

    Raises
    ------
    InputError
        An unknown name; the message lists the allowed ones.
    """
    if isinstance(name, Protocol):
        return name
    try:
        return PROTOCOLS[name]
    except (KeyError, TypeError):
        allowed = ", ".join(repr(n) for n in PROTOCOLS)
        raise InputError(f"protocol: unknown {name!r}; allowed: {allowed}") from None


def preference(value: str) -> tuple[tuple[str, ...], ...]:
    """The protocols of a plan's ``verify`` option: tiers in order of preference, separated
    by commas, each one protocol or several joined by ``+`` (a grasp passes a tier when it
    holds under every protocol of it).

    ``"dexgraspbench"``: one tier. ``"strict,dexgraspbench"``: a grasp that holds under
    ``strict`` if one of the ranked grasps does, else one that holds under
    ``dexgraspbench``. ``"strict+dexgraspbench,dexgraspbench"``: one that holds under both
    if one does, else under ``dexgraspbench``. (Neither protocol implies the other: ``strict``
    loads the object with its own weight, ``dexgraspbench`` with 0.1 kg, heavier than a
    die.)

    Raises
    ------
    InputError
        An unknown name, a protocol named twice in a tier, a tier named twice
        (``verify: ...``, listing the allowed names).
    """
    tiers = tuple(tuple(name.strip() for name in tier.split("+")) for tier in str(value).split(","))
    allowed = ", ".join(PROTOCOLS)
    for tier in tiers:
        for name in tier:
            if name not in PROTOCOLS:
                raise InputError(
                    f"verify: unknown protocol {name!r}; allowed: {allowed}; several joined "
                    "by '+' (all must hold), tiers separated by ',' (in order of preference)"
                )
        if len(set(tier)) < len(tier):
            raise InputError(f"verify: a protocol is named twice in {'+'.join(tier)!r}")
    if len({frozenset(tier) for tier in tiers}) < len(tiers):
        raise InputError(f"verify: a tier is named twice in {value!r}")
    return tiers
