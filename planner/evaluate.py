"""Evaluate one grasp given as JSON: the schema behind ``grasp-planner evaluate``.

Input (an object; unknown fields are errors)::

    planar          bool, default false (d = 3 wrenches (f_x, f_y, m_z), else d = 6)
    contacts        list of {point, normal, tangent?, mu?, mu_torsion?} in the object frame
                    (required); a contact's own mu or mu_torsion (a plan's curvature-narrowed
                    mu_e, mu_torsion_e) replaces the top-level one at that contact
    normals         "inward" | "outward" (required: which way the given normals point)
    contact_model   "frictionless" | "pcwf" | "soft", default "pcwf"
    mu              Coulomb coefficient in [0, 10], default 0.5
    mu_torsion      torsional coefficient in [0, 1] m, default 0 (soft fingers)
    cone_edges      edges m of each linearised cone, integer in [3, 256], default 8
    center_of_mass  the body frame origin in the object frame, default 0
    torque_scale    length dividing torques in the classic metrics, in [1e-6, 1e3] m;
                    default the largest distance from the centre of mass to a contact

Magnitudes the computation cannot represent are refused (:mod:`planner.limits`): point and
centre-of-mass coordinates beyond 1 km, contacts all within 1 um of the centre of mass (but
not exactly at it), masses beyond 1e4 kg, J_h entries beyond 1e6, posture translations beyond
1 km and joint values beyond 1e3.

    task            a task id of the library or an inline task entry, optional
    gamma           PM weight in [0, 1], default the task's gamma, else 0.5
    measure         which PM is ``pm``: "task" | "minmax" | "volume" | "epsilon" (epsilon_l1,
                    as a plan's ``measure`` "epsilon"); default "task" with a task, else
                    "minmax"
    mass            object mass (kg), needed when the task has a gravity term
    task_frame_rotation  orientation of the task frame's axes in the object frame (3x3,
                    planar 2x2), default identity; required for "principal_axes" tasks
    J_h             n x m hand Jacobian, optional; its rows in the order of the contact
                    coordinates (per contact: normal, tangent x, tangent y, torsion)
    posture         {hand, q, X_PO}, optional, not with J_h: the hand's posture, from which
                    J_h (2.2-10) is computed at the contacts (contact i on finger i)
        hand        a built-in hand's name or a hand file (as ``grasp-planner plan --hand``),
                    an inline hand description, or a :class:`~planner.hands.model.Hand`
        q           joint values: a list in the hand's joint order, or {joint name: value}
                    naming every joint exactly
        X_PO        the object's pose in the palm frame, 4x4 (planar hands: also SE(2) 3x3)

The hand's own contact model and friction are not used: ``contact_model`` and ``mu`` are.

Output: see :func:`evaluate_grasp`. All errors are InputErrors naming the field. The fields
are read and checked by :mod:`planner.evaluate_input`.

A plan's grasp (``grasp-planner plan --out``) is turned into this input by
:func:`plan_evaluation_input`, and then gives the plan's own measures: its ``normal_O`` point
outward (out of the object), each contact carries the plan's ``mu_e`` and ``mu_torsion_e``,
the torque scale is the plan's ``torque_scale`` (the largest distance from the centre of mass
to the object's surface, not the default largest distance to a contact), and the task
ellipsoids, given in the mesh's axes at the centre of mass (``frame: mesh_at_com``), are
turned into the body frame O by ``task_frame_rotation`` = R_OM, the transpose of the
rotation block of the plan's ``X_MO`` (tasks in the principal axes need none: O's axes are
the principal axes).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from planner.contacts import ContactModel, contact_model
from planner.errors import InputError
from planner.evaluate_input import (
    FIELDS,
    POSTURE_FIELDS,
    _array,
    _check_fields,
    _contact_friction,
    _given_jacobian,
    _parse_contacts,
    _parse_task,
    _posture_hand,
    _posture_pose,
    _posture_q,
    _task_ellipsoids,
)
from planner.grasp import (
    ForceClosure,
    force_closure,
    grasp_map,
    is_manipulable,
    primitive_contact_forces,
)
from planner.hands.description import HandError, load_hand
from planner.hands.ik_solver import joint_limits
from planner.hands.jacobians import hand_jacobian_from_object
from planner.hands.kinematics import forward_kinematics
from planner.hands.model import Hand
from planner.limits import (
    MAX_CONE_EDGES,
    MAX_LENGTH,
    MIN_LENGTH,
    check_array,
    check_grasp_size,
    check_number,
)
from planner.quality import (
    MEASURES,
    performance_measure,
    singular_value_measures,
    task_twist_measure,
    task_wrench_measure,
)
from planner.serialize import jsonable
from planner.tasks import Task, get_task
from planner.wrench_space import epsilon_linf, wrench_space_measures

__all__ = ["DIMENSION_ALIAS", "evaluate_grasp", "plan_evaluation_input"]

DIMENSION_ALIAS = "d"
"""The older name of ``dimension`` in :func:`evaluate_grasp`'s output, kept for its readers (the
service leaves it out: a property named ``d`` breaks clients made by openapi-python-client)."""


def _tip_residual(
    hand: Hand, q: np.ndarray, X_PO: np.ndarray, points: np.ndarray, frames: np.ndarray
) -> float:
    """max_i |fingertip point i - contact point i| in the object frame: the fingertip
    centre by forward kinematics (2.2-5), moved by its radius along the inward normal (the
    frames' normal axis). ``X_PO`` (4, 4) or planar (3, 3); ``points`` (k, 3) or (k, 2);
    ``frames`` (k, 3, 3) or (k, 2, 2)."""
    dim = points.shape[1]
    centres_P = forward_kinematics(hand, q)[:, :dim, 3]
    X_OP = np.linalg.inv(X_PO)
    centres_O = centres_P @ X_OP[:dim, :dim].T + X_OP[:dim, dim]
    inward = frames[:, :, 0] if dim == 2 else frames[:, :, 2]
    radii = np.array([f.fingertip.radius for f in hand.fingers])[:, None]
    return float(np.linalg.norm(centres_O + radii * inward - points, axis=1).max())


def _posture(
    spec: Any, planar: bool, model: ContactModel, points: np.ndarray, frames: np.ndarray
) -> dict[str, Any]:
    r"""J_h (2.2-10) of ``posture`` at the contacts, and how well the posture fits them.

    Parameters
    ----------
    spec : mapping
        ``{hand, q, X_PO}`` (module docstring).
    planar : bool
    model : ContactModel
        The grasp's contact model (J_h's rows must match G's columns).
    points : ndarray, shape (k, 3) (planar (k, 2))
        Contact points ``p_OC`` in the object frame.
    frames : ndarray, shape (k, 3, 3) (planar (k, 2, 2))
        The contact frames ``R_OC`` of G (2.2-4), as :func:`_parse_contacts` builds them.

    Returns
    -------
    dict
        ``J_h`` (n, m) (2.2-10), ``tip_residual`` (see :func:`_tip_residual`, the units of
        the input) and ``joint_limit_violation`` (the largest amount by which q leaves its
        limits; 0 inside them).
    """
    _check_fields(spec, POSTURE_FIELDS, "posture", POSTURE_FIELDS)
    hand = _posture_hand(spec["hand"], planar, len(points))
    q = _posture_q(spec["q"], hand)
    X_PO = _posture_pose(spec["X_PO"], planar)
    J_h = hand_jacobian_from_object(hand, q, X_PO, points, frames, model.value)
    if not np.all(np.isfinite(J_h)):
        raise InputError("posture: the hand Jacobian is not finite (q or X_PO too large)")
    lower, upper = joint_limits(hand)
    outside = np.concatenate([[0.0], lower - q, q - upper])
    return {
        "J_h": J_h,
        "tip_residual": _tip_residual(hand, q, X_PO, points, frames),
        "joint_limit_violation": float(np.nanmax(outside)),
    }


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def evaluate_grasp(data: Mapping) -> dict[str, Any]:
    """Every measure of one grasp described by the JSON schema of this module.

    Returns
    -------
    dict
        ``dimension`` (d, the dimension of the wrench space: 3 planar, 6 spatial; also as
        ``d``, its older name, :data:`DIMENSION_ALIAS`), ``n``, ``rank_G``, ``stable``,
        ``force_closure``, ``force_closure_margin`` (None when no normalised internal force
        exists), ``epsilon_l1``, ``epsilon_linf``, ``hull_volume``, ``sigma_min_G``,
        ``isotropy``, ``wrench_volume``, ``torque_scale``,
        ``G``; with a task ``task``, ``task_epsilon`` (the friction-cone task form, 1/alpha);
        with J_h also ``rank_J_h``, ``manipulable``, ``mu_t_minmax``, ``mu_w_minmax``,
        ``mu_t_volume``, ``mu_w_volume``, ``mu_t_task``, ``mu_w_task`` (Definitions 3-5 and
        3-6 exactly, with unit balls when no task is given), ``mu_w_task_cone``, ``gamma``,
        ``pm_minmax``, ``pm_task``, ``pm_volume``, ``measure`` and ``pm`` (the family
        ``measure`` names: by default the task form when a task is given, else the min-max
        form, as in Example 3-8); with a posture also the J_h (2.2-10) computed from
        it (``J_h``), ``tip_residual`` (the largest distance from a fingertip point, by
        forward kinematics, to its contact) and ``joint_limit_violation``.
    """
    _check_fields(data, FIELDS, "input", {"contacts", "normals"})
    planar, model, edges, measure = _settings(data)
    d = 3 if planar else 6
    points, frames = _parse_contacts(data, planar)
    mu = _contact_friction(data, "mu")
    mu_torsion = _contact_friction(data, "mu_torsion")
    posture = None  # before the measures: a bad posture is refused at once
    if "posture" in data:
        posture = _posture(data["posture"], planar, model, points, frames)
    com = _center_of_mass(data, points)
    radius = check_grasp_size(points, com)
    k = len(points)
    G = grasp_map(points, frames, model, com)
    n = G.shape[1]

    torque_scale = _torque_scale(data, radius)
    scale = np.ones(d)
    scale[2 if planar else 3 :] = 1.0 / torque_scale
    F = primitive_contact_forces(k, model, mu, mu_torsion, edges, planar=planar)
    W = G @ F
    per_contact = F.shape[1] // k  # the same count at every contact
    W_scaled = scale[:, None] * W
    closure = force_closure(G, F)

    task = _parse_task(data, d)
    J_h = _given_jacobian(data, n) if "J_h" in data else None
    if posture is not None:
        J_h = posture["J_h"]
    spectral = singular_value_measures(G, J_h)
    D_A, c, D_B = _ellipsoids(data, task, d)
    # one hull for epsilon_l1, the hull volume and the cone task form
    hull = wrench_space_measures(W, scale, D_A if task is not None else None, c)
    out = _grasp_measures(d, n, k, G, closure, spectral, hull, W_scaled, per_contact, torque_scale)
    alpha = np.inf
    if task is not None:
        alpha = hull["task_cone_scale"]
        out["task"] = task.id
        out["task_epsilon"] = 0.0 if alpha == 0 else 1.0 / alpha
    if posture is not None:
        out |= {**posture, "J_h": posture["J_h"].tolist()}
    if J_h is None:
        return out

    out |= _manipulation_measures(data, G, J_h, spectral, task, D_A, c, D_B)
    if task is not None:
        out["mu_w_task_cone"] = _task_cone_measure(J_h, F, alpha)
    out |= _performance_measures(out, measure)
    return out


def _settings(data: Mapping) -> tuple[bool, ContactModel, int, str]:
    """The input's ``planar``, contact model, ``cone_edges`` and ``measure``, checked (and
    that it gives J_h or a posture, not both)."""
    if "J_h" in data and "posture" in data:
        raise InputError("posture: give either posture or J_h, not both (J_h is computed from it)")
    planar = data.get("planar", False)
    if not isinstance(planar, bool):
        raise InputError(f"planar: expected true or false, got {planar!r}")
    model = contact_model(data.get("contact_model", "pcwf"))
    if planar and model is ContactModel.SOFT:
        raise InputError("contact_model: 'soft' has no planar form; use 'frictionless' or 'pcwf'")
    edges = data.get("cone_edges", 8)
    if isinstance(edges, bool) or not isinstance(edges, int) or not 3 <= edges <= MAX_CONE_EDGES:
        raise InputError(f"cone_edges: expected an integer in [3, {MAX_CONE_EDGES}], got {edges!r}")
    measure = data.get("measure", "task" if "task" in data else "minmax")
    if measure not in MEASURES:
        raise InputError(f"measure: unknown {measure!r}; allowed: {', '.join(MEASURES)}")
    return planar, model, edges, measure


def _center_of_mass(data: Mapping, points: np.ndarray) -> np.ndarray:
    """The input's ``center_of_mass`` (default the origin), checked, in the contacts'
    dimension."""
    com = _array(
        data.get("center_of_mass", np.zeros(points.shape[1])), "center_of_mass", (points.shape[1],)
    )
    check_array(com, "center_of_mass", MAX_LENGTH, "m")
    return com


def _torque_scale(data: Mapping, radius: float) -> float:
    """The input's ``torque_scale``, checked, else the grasp's ``radius`` (the largest
    distance from the centre of mass to a contact; 1 when it is 0)."""
    if "torque_scale" in data:
        return check_number(
            data["torque_scale"], "torque_scale", MAX_LENGTH, low=MIN_LENGTH, unit="m"
        )
    return radius if radius > 0 else 1.0


def _ellipsoids(
    data: Mapping, task: Task | None, d: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(D_A, c, D_B) of the task in body coordinates (:func:`_task_ellipsoids`); without a
    task unit balls about the origin."""
    D_A, c, D_B = np.eye(d), np.zeros(d), np.eye(d)
    if task is not None:
        D_A, c, D_B = _task_ellipsoids(data, task)
    return D_A, c, D_B


def _grasp_measures(
    d: int,
    n: int,
    k: int,
    G: np.ndarray,
    closure: ForceClosure,
    spectral: dict[str, np.ndarray],
    hull: dict[str, float],
    W_scaled: np.ndarray,
    per_contact: int,
    torque_scale: float,
) -> dict[str, Any]:
    """The measures of the grasp alone (:func:`evaluate_grasp`'s output up to ``G``), from
    its force closure, its singular values, its hull and its ``k`` contacts' scaled
    primitive wrenches (``per_contact`` columns each)."""
    return {
        "dimension": d,
        DIMENSION_ALIAS: d,
        "n": n,
        "rank_G": int(spectral["rank_G"]),
        "stable": bool(spectral["stable"]),
        "force_closure": closure.closure,
        "force_closure_margin": _finite_or_none(closure.margin),
        "epsilon_l1": hull["epsilon_l1"],
        "epsilon_linf": float(
            epsilon_linf([W_scaled[:, i * per_contact : (i + 1) * per_contact] for i in range(k)])
        ),
        "hull_volume": hull["hull_volume"],
        "sigma_min_G": float(spectral["sigma_min_G"]),
        "isotropy": float(spectral["isotropy"]),
        "wrench_volume": float(spectral["wrench_volume"]),
        "torque_scale": torque_scale,
        "G": G.tolist(),
    }


def _manipulation_measures(
    data: Mapping,
    G: np.ndarray,
    J_h: np.ndarray,
    spectral: dict[str, np.ndarray],
    task: Task | None,
    D_A: np.ndarray,
    c: np.ndarray,
    D_B: np.ndarray,
) -> dict[str, Any]:
    """The measures of the grasp with its hand Jacobian ``J_h`` (Definitions 3-5 and 3-6,
    the task form in the ellipsoids D_A, c, D_B) and ``gamma``: the input's, else the task's,
    else 0.5."""
    gamma = (
        check_number(data["gamma"], "gamma", 1.0)
        if "gamma" in data
        else (task.gamma if task is not None else 0.5)
    )
    return {
        "rank_J_h": int(spectral["rank_J_h"]),
        "manipulable": bool(is_manipulable(G, J_h)),
        **{
            key: float(spectral[key])
            for key in ("mu_t_minmax", "mu_w_minmax", "mu_t_volume", "mu_w_volume")
        },
        "mu_t_task": float(task_twist_measure(G, J_h, D_B)),
        "mu_w_task": float(task_wrench_measure(G, J_h, D_A, c)),
        "gamma": gamma,
    }


def _task_cone_measure(J_h: np.ndarray, F: np.ndarray, alpha: float) -> float:
    """``mu_w_task_cone``: 1 / (alpha times the largest joint-torque cost of a primitive
    contact force), 0 when that is 0 or not finite."""
    cost = np.linalg.norm(J_h.T @ F, axis=0).max()
    denominator = alpha * cost
    return 0.0 if not np.isfinite(denominator) or denominator == 0 else (1.0 / denominator)


def _performance_measures(out: Mapping[str, Any], measure: str) -> dict[str, Any]:
    """PM (3.1-6) of each family of the measures in ``out`` with its ``gamma``, and ``pm``,
    the one ``measure`` names (``epsilon``: ``epsilon_l1``)."""
    pm: dict[str, Any] = {}
    for family in ("task", "minmax", "volume"):
        pm[f"pm_{family}"] = float(
            performance_measure(out[f"mu_t_{family}"], out[f"mu_w_{family}"], out["gamma"])
        )
    pm["measure"] = measure
    pm["pm"] = out["epsilon_l1"] if measure == "epsilon" else pm[f"pm_{measure}"]
    return pm


def plan_evaluation_input(
    plan: Mapping,
    top: int = 0,
    *,
    hand: Hand | Mapping | str | None = None,
    task: Task | None = None,
) -> dict[str, Any]:
    """The input of :func:`evaluate_grasp` that gives a plan's grasp its plan's measures.

    Parameters
    ----------
    plan : mapping
        A plan document (``PlanResult.to_dict()``, ``grasp-planner plan --out``).
    top : int
        Which grasp of ``plan["top"]`` (0: the first).
    hand : Hand, mapping or str, optional
        The plan's hand when ``plan["hand"]`` (its name) is not a hand :func:`load_hand`
        knows (a hand file, an uploaded hand). Without a known hand the plan's own ``J_h``
        is used instead of the posture (and no ``tip_residual`` is given).
    task : Task, optional
        The plan's task when ``plan["task"]`` (its id) is not in the library (a custom task).

    Returns
    -------
    dict
        The module's schema: the contacts (``point_O``, ``normal_O`` outward, the x axis of
        ``frame_O`` as tangent, ``mu_e`` and ``mu_torsion_e`` per contact), the plan's
        contact model, cone edges, torque scale, gamma, measure, mass, task and task frame
        (see the module docstring), and the posture ``{hand, q, X_PO}`` (or the plan's
        ``J_h``); JSON types but for a ``hand`` given as a :class:`Hand`.
    """
    from planner.export_checks import planned_grasp

    grasp = planned_grasp(plan, top, "evaluate")
    planar = np.asarray(grasp["G"]).shape[0] == 3
    dim = 2 if planar else 3
    contacts = []
    for contact in grasp["contacts"]:
        entry = {
            "point": list(contact["point_O"][:dim]),
            "normal": list(contact["normal_O"][:dim]),
            "mu": contact["mu_e"],
            "mu_torsion": contact.get("mu_torsion_e", plan["mu_torsion0"]),
        }
        if not planar:
            entry["tangent"] = [row[0] for row in contact["frame_O"]]
        contacts.append(entry)
    out: dict[str, Any] = {
        "planar": planar,
        "contacts": contacts,
        "normals": "outward",
        "contact_model": plan["contact_model"],
        "cone_edges": plan.get("cone_edges", 8),
        "torque_scale": plan["torque_scale"],
        "gamma": plan["gamma"],
        "measure": plan["measure"],
    }
    if plan.get("mass") is not None:
        out["mass"] = plan["mass"]
    if task is not None or plan.get("task") is not None:
        resolved = task if task is not None else get_task(plan["task"])
        out["task"] = plan["task"] if task is None else jsonable(task.to_dict())
        rotation = np.eye(dim)
        if not planar and resolved.frame == "mesh_at_com" and plan.get("X_MO") is not None:
            rotation = np.asarray(plan["X_MO"], dtype=float)[:3, :3].T  # R_OM
        out["task_frame_rotation"] = rotation.tolist()
    if hand is None and not _known_hand(plan["hand"]):
        out["J_h"] = grasp["J_h"]
    else:
        posture_hand = plan["hand"] if hand is None else hand
        if plan.get("idle_fingers"):  # a plan with some fingers: the same subset hand
            posture_hand = _subset_of(posture_hand, plan, planar)
        out["posture"] = {"hand": posture_hand, "q": grasp["q"], "X_PO": grasp["X_PO"]}
    return out


def _subset_of(spec: Hand | Mapping | str, plan: Mapping, planar: bool) -> Hand:
    """The hand of a plan with some fingers (``fingers``, ``idle_joints``): the full hand
    ``spec`` restricted to them, the idle joints at the plan's values."""
    from planner.hands.subset import subset_hand

    full = _posture_hand(spec, planar, len(plan["fingers"]) + len(plan["idle_fingers"]))
    idle = plan.get("idle_joints")
    if not isinstance(plan["fingers"], list) or not isinstance(idle, Mapping):
        raise InputError("plan: fingers and idle_joints: expected a list and {joint: value}")
    return subset_hand(full, plan["fingers"], dict(idle))


def _known_hand(name: str) -> bool:
    """Whether :func:`load_hand` finds a hand under ``name`` (built in, or a file)."""
    try:
        load_hand(name)
    except (HandError, OSError):
        return False
    return True
