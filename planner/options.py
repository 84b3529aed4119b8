"""The plan options: one table of names, defaults, types, bounds and help text.

:class:`PlanOptions` is the one source of the options of :func:`planner.plan.plan`. Every
field that a JSON document can hold carries its help text and its bounds in the dataclass
field's metadata (:func:`option`); :func:`option_specs` reads them back as
:class:`OptionSpec` rows, and every entry point derives its options from those rows: the
``grasp-planner plan`` flags (:mod:`planner.cli`), the option fields a batch manifest allows
(:mod:`planner.batch`) and the service's ``PlanOptionsModel`` and ``JobOptionsModel``
(``api/models/options.py``). The two fields that are Python objects (``contacts``,
``motion``) are marked :data:`PYTHON_ONLY` and appear in no table.

The bounds are those :func:`planner.plan.check_inputs` enforces (tests check the two agree);
a service may bound an option more tightly (``api/models/options.py``, ``SERVICE_MAXIMA``).

This module imports only light modules, so that the command line builds its parser without
loading the planner.
"""

from __future__ import annotations

import typing
from dataclasses import MISSING, dataclass, field, fields
from functools import cache
from typing import Any

from planner.contacts import ContactModel
from planner.limits import MAX_CLEARANCE, MAX_CONE_EDGES, MAX_FRICTION, MAX_MASS, MAX_TORSION
from planner.physics.protocols import PROTOCOLS

__all__ = [
    "MEASURES",
    "MIN_POOL_SIZE",
    "PYTHON_ONLY",
    "FixedContacts",
    "ObjectMotion",
    "OptionSpec",
    "PlanOptions",
    "option",
    "option_names",
    "option_specs",
]

MEASURES = ("task", "minmax", "volume", "epsilon")
"""Measure families PM can be built from: the task-oriented Definitions 3-5 and 3-6 (default),
the min-max (3.1-4), (3.1-5), the volume measures of Section 3.1, and the classic
Ferrari-Canny epsilon (then PM is epsilon_L1 itself)."""
MIN_POOL_SIZE = 16
"""Surface samples of an object's candidate pool at least
(:func:`planner.object_model.prepare_object`)."""


def option(
    default: Any,
    help: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    exclusive_minimum: bool = False,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """A :class:`PlanOptions` field that a JSON document can hold, with its table row.

    Parameters
    ----------
    default : bool, int, float, str or None
    help : str
        One line for a user: what the option does and, when the default is None, what
        stands in for it.
    minimum, maximum : float, optional
        The bounds, inclusive (the minimum exclusive with ``exclusive_minimum``).
    exclusive_minimum : bool
    choices : tuple of str, optional
        The allowed values of a string option.

    Returns
    -------
    dataclasses.Field
    """
    row = {
        "help": help,
        "minimum": minimum,
        "maximum": maximum,
        "exclusive_minimum": exclusive_minimum,
        "choices": choices,
    }
    return field(default=default, metadata={"option": row})


PYTHON_ONLY = {"python_only": True}
"""The metadata of a :class:`PlanOptions` field that only Python callers set (no JSON form, no
table row)."""


@dataclass(frozen=True)
class FixedContacts:
    """Contacts given by the caller, one per finger in finger order, in the object frame O
    (with a mesh: the body frame of :mod:`planner.geometry.body`; without one: the frame of
    the given points, its origin at the centre of mass).

    ``points`` and outward unit ``normals`` (k, 3), or planar (k, 2).
    """

    points: Any
    normals: Any


@dataclass(frozen=True)
class ObjectMotion:
    r"""The object poses allowed: :math:`X_{PO}(s) = \exp(\sum_j s_j \hat\xi_j)\,X_{PO}^0`.

    ``directions`` (j, 6) are twists :math:`(v, \omega)` in the palm frame, ``lower`` and
    ``upper`` (j,) the bounds of s, ``X_PO0`` (4, 4) the pose at s = 0. Example 3-8: the
    object moves only vertically with alpha = 0, ``directions = [[0, 1, 0, 0, 0, 0]]``.
    """

    directions: Any
    lower: Any
    upper: Any
    X_PO0: Any = None


@dataclass(frozen=True)
class PlanOptions:
    """What the planner searches and how long.

    Every field but ``contacts`` and ``motion`` has its help text and bounds in its
    metadata (:func:`option_specs` lists them); the notes here add what a user's line
    cannot hold.

    Attributes
    ----------
    measure : {"task", "minmax", "volume", "epsilon"}, optional
        The measures PM is made of (:data:`MEASURES`); "task" uses the task's ellipsoids in
        Definitions 3-5 and 3-6 (unit balls without a task). Default the hand's
        ``default_measure`` (epsilon for a parallel-jaw gripper), else "task".
    gamma : float, optional
        PM weight in [0, 1]; default the task's gamma, else 0.5.
    contact_model : {"frictionless", "pcwf", "soft"}, optional
        Default the hand's.
    mu, mu_torsion : float, optional
        Nominal friction mu_0 and torsional coefficient (m); default the hand's.
    curvature : bool
        Narrow the cones by the local curvature (Appendix A, mu_e = g(c_hat) mu_0).
    candidates : int
        Contact sets (or, with a constrained motion, object poses) sampled in stage 1; with a
        mesh, up to :data:`planner.stage1.STAGE1_ROUNDS` times as many while none survives.
    refine : int
        Stage-1 grasps refined by the CasADi NLP (0: stage 1 only).
    time_budget : float
        Wall-clock seconds for the whole plan after the object is prepared (> 0).
    seed : int
    top_k : int
        Grasps listed in the result, best first: those the hand can squeeze as planned
        (``taking["holdable"]``, :mod:`planner.taking`) before the others, within each
        part those it can close on without touching the object on the way
        (``taking["collision_free"]``) first, each by PM.
    cone_edges : int
        Edges of each linearised friction cone (inscribed).
    clearance : float
        Smallest allowed distance (m) between a link or the palm and the object.
    pool_size : int
        Surface samples of the object's candidate pool (each with its antipode).
    mass : float, optional
        Object mass (kg) for tasks with a gravity term; default a uniform solid of water
        density.
    fingertip_only : bool
        Plan a hand whose links have no collision geometry (a fingertip-only study); refused
        otherwise, and the result says so (``PlanResult.fingertip_only``).
    verify : str, optional
        Verify the ranked grasps in MuJoCo under this protocol ("dexgraspbench" or
        "strict"), in order, and return the best one that holds (:mod:`planner.physics`);
        none holding is no grasp found. Tiers separated by commas are tried in that order of
        preference, and ``+`` joins protocols that must all hold
        (:func:`planner.physics.protocols.preference`): "strict+dexgraspbench,dexgraspbench"
        returns the best grasp that holds under both and, when none of the ranked grasps
        does, the best that holds under ``dexgraspbench``.
    fingers : str
        "all" (the default): every finger touches. A comma-separated list of finger names:
        only those touch, the others are idle, held straight (each joint at its value
        nearest 0) as part of the palm (:func:`planner.hands.subset.subset_hand`). "auto":
        the full hand, then, while no grasp is found (with ``verify``: none held), the subsets of
        :func:`planner.hands.subset.subsets` in order (largest first, down to the fewest
        fingers the contact model needs for force closure, the thumb's first), each planned
        like a plan of its own with the same seed and time budget (so up to one budget per
        hand tried); the result says which fingers touch and what was tried.
    contacts : FixedContacts, optional
        Fixed contact locations (no contact search).
    motion : ObjectMotion, optional
        A constrained object motion (needs ``contacts``).
    """

    measure: str | None = option(
        None,
        "the measures PM is made of; default the hand's default_measure (epsilon for "
        "parallel-jaw grippers), else task",
        choices=MEASURES,
    )
    gamma: float | None = option(
        None, "PM weight in [0, 1]; default the task's, else 0.5", minimum=0.0, maximum=1.0
    )
    contact_model: str | None = option(
        None, "the contact model; default the hand's", choices=tuple(m.value for m in ContactModel)
    )
    mu: float | None = option(
        None, "nominal friction mu_0; default the hand's", minimum=0.0, maximum=MAX_FRICTION
    )
    mu_torsion: float | None = option(
        None, "torsional coefficient, m; default the hand's", minimum=0.0, maximum=MAX_TORSION
    )
    curvature: bool = option(True, "narrow the cones by the curvature (Appendix A)")
    candidates: int = option(384, "contact sets sampled in stage 1", minimum=1)
    refine: int = option(1, "grasps refined by the CasADi NLP (IPOPT); 0: none", minimum=0)
    time_budget: float = option(
        5.0,
        "wall-clock seconds after the object is prepared",
        minimum=0.0,
        exclusive_minimum=True,
    )
    seed: int = option(0, "the random seed (same inputs and seed: same result)", minimum=0)
    top_k: int = option(5, "grasps listed in the result, best first", minimum=1)
    cone_edges: int = option(
        8, "edges of each linearised friction cone", minimum=3, maximum=MAX_CONE_EDGES
    )
    clearance: float = option(
        0.0, "least link-object distance, m", minimum=0.0, maximum=MAX_CLEARANCE
    )
    pool_size: int = option(
        1024, "surface points sampled per object (the candidate pool)", minimum=MIN_POOL_SIZE
    )
    mass: float | None = option(
        None,
        "object mass, kg; default a uniform solid of water density",
        minimum=0.0,
        maximum=MAX_MASS,
        exclusive_minimum=True,
    )
    fingertip_only: bool = option(
        False, "plan a hand without link collision geometry (a fingertip study)"
    )
    verify: str | None = option(
        None,
        "verify the ranked grasps in MuJoCo under this protocol and return the best one that "
        f"holds ({', '.join(PROTOCOLS)}; '+' joins protocols that must all hold, ',' separates "
        "tiers in order of preference)",
    )
    fingers: str = option(
        "all",
        "the fingers that touch: all, auto (all, then subsets of them while none is found; "
        "thumb first) or finger names separated by commas (the others idle)",
    )
    contacts: FixedContacts | None = field(default=None, metadata=PYTHON_ONLY)
    motion: ObjectMotion | None = field(default=None, metadata=PYTHON_ONLY)


@dataclass(frozen=True)
class OptionSpec:
    """One row of the option table: a :class:`PlanOptions` field a JSON document can hold.

    Attributes
    ----------
    name : str
        The field's name (the API's and the manifests'; the flag is ``--name-with-dashes``).
    type : type
        bool, int, float or str.
    nullable : bool
        Whether None is allowed (the default then stands for the hand's, the task's, ...).
    default : bool, int, float, str or None
    help : str
    minimum, maximum : float or None
        Inclusive bounds (the minimum exclusive with ``exclusive_minimum``).
    exclusive_minimum : bool
    choices : tuple of str or None
    """

    name: str
    type: type
    nullable: bool
    default: Any
    help: str
    minimum: float | None
    maximum: float | None
    exclusive_minimum: bool
    choices: tuple[str, ...] | None


def _split_hint(hint: Any) -> tuple[type, bool]:
    """``(T, nullable)`` of an annotation ``T`` or ``T | None``."""
    members = typing.get_args(hint) or (hint,)
    concrete = [m for m in members if m is not type(None)]
    if len(concrete) != 1 or concrete[0] not in (bool, int, float, str):
        raise TypeError(f"an option's type must be bool, int, float or str (or None), got {hint}")
    return concrete[0], len(concrete) < len(members)


@cache
def option_specs(options: type = PlanOptions) -> tuple[OptionSpec, ...]:
    """The option table: a row per field of ``options`` that a JSON document can hold, in
    field order.

    Parameters
    ----------
    options : dataclass type
        :class:`PlanOptions` (another only in tests).

    Raises
    ------
    TypeError
        A field that is neither an :func:`option` nor marked :data:`PYTHON_ONLY`, or an option
        of another type than bool, int, float or str.
    """
    hints = typing.get_type_hints(options)
    rows = []
    for f in fields(options):
        if f.metadata.get("python_only"):
            continue
        if "option" not in f.metadata or f.default is MISSING:
            raise TypeError(
                f"{options.__name__}.{f.name}: declare it with option(default, help, ...) or "
                "field(..., metadata=PYTHON_ONLY), so that every entry point knows it"
            )
        kind, nullable = _split_hint(hints[f.name])
        rows.append(OptionSpec(f.name, kind, nullable, f.default, **f.metadata["option"]))
    return tuple(rows)


def option_names() -> tuple[str, ...]:
    """The names of :func:`option_specs`, in field order."""
    return tuple(spec.name for spec in option_specs())
