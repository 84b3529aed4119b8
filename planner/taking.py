r"""Taking a grasp: the grasp forces, the squeeze, the pre-grasp posture and the approach.

For a grasp found by the planner (contacts, posture ``q``, object pose ``X_PO``):

1. **Forces** (:func:`planner.forces.grasp_forces`). The loads are the object's weight
   :math:`mg` along :math:`\pm x, \pm y, \pm z` of the object frame O. One internal force
   :math:`x_0 \in \eta(G)` (Section 2.2) is chosen, the least squeeze that keeps
   :math:`x_0 - G^+ w` inside every contact's curvature-narrowed cone (mu_e of (a-9), with the
   safety factor :data:`SAFETY`) for every load w; :math:`G x = -w` balances it and
   :math:`\tau = J_h^T x` (2.2-14) gives the joint torques, checked against the hand's effort
   limits.
2. **Squeeze** (:func:`planner.forces.squeeze_targets`). A position-controlled hand produces
   the squeeze torque :math:`J_h^T x_0` with the targets :math:`q + K_p^{-1} J_h^T x_0`, for
   each joint's gain ``kp`` (the file's, else :data:`planner.physics.hand_mjcf.DEFAULT_KP`).
3. **Pre-grasp** posture: every fingertip backed off its contact along the outward normal by
   :data:`PREGRASP_CLEARANCES`, by inverse kinematics started at ``q`` (the palm fixed); near
   the joint limits, where no exact back-off exists, the nearest posture within the limits
   whose fingertips clear the object by :data:`MIN_PREGRASP_CLEARANCE` (measured).
4. **Approach**: the palm's straight retreat along its own :math:`-z` (the fingers' rest
   direction) by :data:`APPROACH_DISTANCE`, fingers at the pre-grasp posture.

The path pre-grasp -> grasp (joint-space line) and the approach line are checked against the
object with the planner's clearances (:func:`planner.search.posture_clearances`, contacts'
patches exempt) at :data:`PATH_STEPS` points each; ``collision_free`` says whether they clear.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.forces import GraspForces, grasp_forces, squeeze_targets, weight_loads
from planner.hands.collision import fingertip_clearances
from planner.hands.ik import solve_ik
from planner.hands.ik_solver import joint_limits
from planner.hands.model import Hand
from planner.physics.hand_mjcf import joint_gains
from planner.tolerances import SQUEEZE_LIMIT_TOL as LIMIT_TOL

__all__ = [
    "APPROACH_DISTANCE",
    "MIN_PREGRASP_CLEARANCE",
    "PATH_STEPS",
    "PREGRASP_CLEARANCES",
    "SAFETY",
    "taking",
    "takings",
    "verification",
]

SAFETY = 0.8
"""Forces stay inside cones narrowed to this share of mu_e."""
PREGRASP_CLEARANCES = (0.015, 0.01, 0.005)
"""How far (m) each fingertip backs off its contact in the pre-grasp posture: the first of
these that the fingers can reach."""
MIN_PREGRASP_CLEARANCE = 0.002
"""m, the least fingertip clearance a pre-grasp posture found within the joint limits (when
no exact back-off is) must open."""
APPROACH_DISTANCE = 0.05
"""How far (m) the palm retreats along its -z before the approach."""
PATH_STEPS = 8
"""Points checked along each straight path."""
GRAVITY = 9.81


def _efforts(hand: Hand) -> np.ndarray:
    return np.array([float(j.effort) for f in hand.fingers for j in f.moving_joints])


def _why_not_holdable(forces: GraspForces, within_effort: bool, within_limits: bool) -> str | None:
    """Why the hand cannot squeeze the grasp as planned, or None when it can."""
    if not forces.feasible:
        return f"no squeeze holds the weight inside the friction cones ({forces.reason})"
    if not within_effort:
        return "the joint torques exceed the hand's effort limits"
    if not within_limits:
        return (
            "the squeeze needs servo targets beyond the joint limits (a squeeze that large "
            "pushes the object out of the hand in simulation)"
        )
    return None


def _pregrasps(hand: Hand, grasps: list[Any], mesh_O: Any) -> list[tuple[np.ndarray, float]]:
    """The pre-grasp posture of each grasp and the clearance it opens.

    First the exact back-off: the first of :data:`PREGRASP_CLEARANCES` by which inverse
    kinematics moves every fingertip off its contact along the normal within the joint
    limits. A grasp near its joint limits may have none; then the nearest postures within
    the limits that inverse kinematics found (largest target first) are taken if every
    fingertip clears the object by :data:`MIN_PREGRASP_CLEARANCE` or more and no link
    touches it, with the clearance measured (signed distances). Else the grasp posture
    itself and 0. One inverse-kinematics problem per grasp and clearance, all solved in one
    batch (each problem on its own: the same postures as one by one).
    """
    from planner.search import posture_clearances

    c = np.asarray(PREGRASP_CLEARANCES)[None, :, None, None]
    points = (
        np.stack([g.points_O for g in grasps])[:, None]
        + c * np.stack([g.normals_O for g in grasps])[:, None]
    )  # (n, c, k, 3)
    normals = np.broadcast_to(np.stack([g.normals_O for g in grasps])[:, None], points.shape)
    X = np.stack([g.X_PO for g in grasps])[:, None]  # (n, 1, 4, 4)
    q0 = np.broadcast_to(np.stack([g.q for g in grasps])[:, None], (*points.shape[:2], hand.dof))
    result = solve_ik(hand, X, points, normals, q0=q0, restarts=0)
    q_near, exact = np.asarray(result.q), np.asarray(result.success)  # (n, c, m), (n, c)
    out = [
        (q_near[i, j].copy(), float(PREGRASP_CLEARANCES[j])) if exact[i].any() else None
        for i, j in enumerate(np.argmax(exact, axis=1))
    ]
    rest = [i for i, o in enumerate(out) if o is None]
    if rest and mesh_O is not None:
        q = q_near[rest].reshape(-1, hand.dof)  # every clearance of every grasp left
        X_all = np.repeat(X[rest, 0], len(PREGRASP_CLEARANCES), axis=0)
        far = np.full((len(q), *grasps[0].points_O.shape), 1e3)  # off the object: no exemption
        links, _ = posture_clearances(hand, q, X_all, mesh_O, contacts_O=far, decided_below=0.0)
        tips = fingertip_clearances(hand, q, mesh_O, X_all).min(axis=-1)
        fit = ((tips >= MIN_PREGRASP_CLEARANCE) & (links >= 0.0)).reshape(len(rest), -1)
        for row, i in enumerate(rest):
            if fit[row].any():
                j = int(np.argmax(fit[row]))
                out[i] = (q_near[i, j].copy(), float(tips.reshape(len(rest), -1)[row, j]))
    return [
        (np.asarray(g.q, dtype=float).copy(), 0.0) if o is None else o
        for g, o in zip(grasps, out, strict=True)
    ]


def _path_clearances(
    hand: Hand, q_path: np.ndarray, X_path: np.ndarray, mesh_O: Any, points_O: np.ndarray
) -> np.ndarray:
    """The least clearance (n,) along each of n paths of :data:`PATH_STEPS` postures: q_path
    (n, s, m), X_path (n, s, 4, 4), contacts exempt points_O (n, k, 3); the fingertips at
    the path's last posture (where they touch) are not counted."""
    from planner.search import posture_clearances

    n, steps = q_path.shape[:2]
    contacts = np.broadcast_to(points_O[:, None], (n, steps, *points_O.shape[1:]))
    link, tip = posture_clearances(
        hand,
        q_path.reshape(n * steps, -1),
        X_path.reshape(n * steps, 4, 4),
        mesh_O,
        contacts_O=contacts.reshape(n * steps, *points_O.shape[1:]),
    )
    link, tip = link.reshape(n, steps), tip.reshape(n, steps)
    return np.minimum(link.min(axis=1), tip[:, :-1].min(axis=1) if steps > 1 else np.inf)


def _holding(
    hand: Hand, grasp: Any, mass: float, contact_model: str, mu_torsion0: float, mu0: float
) -> dict[str, Any]:
    """The forces and the squeeze of one grasp (items 1 and 2 of the module docstring)."""
    mu_t = np.asarray(grasp.mu_e) / mu0 * mu_torsion0 if mu0 > 0 else np.zeros(len(grasp.mu_e))
    loads = weight_loads(mass, GRAVITY, planar=hand.planar)
    forces = grasp_forces(grasp.G, grasp.J_h, grasp.mu_e, mu_t, contact_model, loads, safety=SAFETY)
    if not forces.feasible and forces.needed_safety is not None:
        # half way between the least feasible safety and the full cone: a squeeze that holds
        # the loads with what margin the grasp has (at needed_safety itself it grows unbounded)
        relaxed = min(1.0, 0.5 * (forces.needed_safety + 1.0))
        forces = grasp_forces(
            grasp.G, grasp.J_h, grasp.mu_e, mu_t, contact_model, loads, safety=relaxed
        )
    kp = joint_gains(hand)
    q = np.asarray(grasp.q, dtype=float)
    q_squeeze = squeeze_targets(q, forces.squeeze_torques, kp) if forces.feasible else q.copy()
    effort = _efforts(hand)
    within_effort = bool(np.all(np.abs(forces.torques) <= effort + 1e-12))
    lower, upper = joint_limits(hand)
    within_limits = bool(
        np.all((q_squeeze >= lower - LIMIT_TOL) & (q_squeeze <= upper + LIMIT_TOL))
    )
    return {
        "forces": forces.to_dict(),
        "load": f"the object's weight ({mass:.4g} kg x {GRAVITY} m/s^2) along -x, +x, -y, +y, "
        "-z, +z of O",
        "within_effort": within_effort,
        "squeeze_within_limits": within_limits,
        "holdable": _why_not_holdable(forces, within_effort, within_limits) is None,
        "not_holdable_because": _why_not_holdable(forces, within_effort, within_limits),
        "kp": kp,
        "q_grasp": q,
        "q_squeeze": q_squeeze,
    }


def takings(
    hand: Hand,
    grasps: list[Any],
    mesh_O: Any,
    mass: float,
    contact_model: str,
    mu_torsion0: float,
    mu0: float,
) -> list[dict[str, Any]]:
    """Forces, squeeze targets, pre-grasp posture and approach of each grasp (module
    docstring), as JSON-ready mappings; the inverse kinematics and the path checks of all
    the grasps run in one batch each.

    Parameters
    ----------
    hand : Hand
    grasps : list of planner.plan.Grasp
    mesh_O : trimesh.Trimesh or None
        The object in O (None: no path checks).
    mass : float
        The object's mass (kg).
    contact_model : str
    mu_torsion0, mu0 : float
        Nominal coefficients; the torsional one is narrowed like mu_e (a-9).
    """
    out = [_holding(hand, g, mass, contact_model, mu_torsion0, mu0) for g in grasps]
    if hand.planar or mesh_O is None or not grasps:
        return out
    pre = _pregrasps(hand, grasps, mesh_O)
    q_pre = np.stack([q for q, _ in pre])  # (n, m)
    q = np.stack([t["q_grasp"] for t in out])
    X = np.stack([g.X_PO for g in grasps])  # (n, 4, 4)
    points = np.stack([g.points_O for g in grasps])
    s = np.linspace(0.0, 1.0, PATH_STEPS)[None, :, None]
    X_path = np.repeat(X[:, None], PATH_STEPS, axis=1)
    closing = _path_clearances(
        hand, (1 - s) * q_pre[:, None] + s * q[:, None], X_path, mesh_O, points
    )
    X_path[:, :, 2, 3] += (
        1 - s[..., 0]
    ) * APPROACH_DISTANCE  # the object seen from a retreated palm
    far = np.full_like(points, 1e3)  # no contact yet: nothing exempt
    q_still = np.repeat(q_pre[:, None], PATH_STEPS, axis=1)
    approach = _path_clearances(hand, q_still, X_path, mesh_O, far)
    up = np.array([0.0, 0.0, 1.0])
    for t, g, (qp, opened), c_close, c_app in zip(out, grasps, pre, closing, approach, strict=True):
        t |= {
            "q_pregrasp": qp,
            "pregrasp_clearance": opened,
            "approach": {
                "direction_P": up.tolist(),
                "direction_O": np.linalg.inv(g.X_PO)[:3, :3] @ up,
                "distance": APPROACH_DISTANCE,
            },
            "closing_clearance": float(c_close),
            "approach_clearance": float(c_app),
            "collision_free": bool(opened > 0 and c_close >= 0.0 and c_app >= 0.0),
        }
    return out


def taking(
    hand: Hand,
    grasp: Any,
    mesh_O: Any,
    mass: float,
    contact_model: str,
    mu_torsion0: float,
    mu0: float,
) -> dict[str, Any]:
    """Forces, squeeze targets, pre-grasp posture and approach of one grasp
    (:func:`takings` of ``[grasp]``)."""
    return takings(hand, [grasp], mesh_O, mass, contact_model, mu_torsion0, mu0)[0]


def verification(
    hand: Hand,
    taking_: dict[str, Any],
    X_PO: np.ndarray,
    mesh_O: Any,
    mass: float,
    mu0: float,
    mu_torsion0: float,
    protocol: str = "dexgraspbench",
    pieces: list[np.ndarray] | None = None,
) -> dict[str, Any]:
    """The MuJoCo verdict (:func:`planner.physics.verify.verify_grasp`) of a grasp taken as
    ``taking_`` (:func:`taking`) says, as a JSON-ready mapping.

    The squeeze is sized for the protocol's disturbance: the squeeze of :func:`taking`
    resists the object's weight m g; the least squeeze of the LP scales linearly with the load,
    so the targets become :math:`q + s K_p^{-1} J_h^T x_0` with
    :math:`s = F / (m g)`, F the protocol's force. The squeeze is sized for the load the
    protocol applies and no more: measured on YCB objects (BENCHMARKS.md), a squeeze sized for
    a larger load than the one applied pushes the object out of the hand more often than it
    helps, because the simulated contacts share a squeeze by their stiffness, not exactly as
    the internal force :math:`x_0` of the model.
    """
    from planner.physics.protocols import protocol as get_protocol
    from planner.physics.verify import verify_grasp

    settings = get_protocol(protocol)
    q = np.asarray(taking_["q_grasp"], dtype=float)
    scale = settings.force(mass if settings.mass is None else settings.mass) / (mass * GRAVITY)
    torques = np.asarray(taking_["forces"]["squeeze_torques"], dtype=float)
    q_squeeze = squeeze_targets(q, scale * torques, np.asarray(taking_["kp"], dtype=float))
    result = verify_grasp(
        hand, mesh_O, np.asarray(X_PO, dtype=float), np.asarray(taking_["q_pregrasp"], float),
        q, q_squeeze, protocol=settings, mass=mass, mu=mu0, mu_torsion=mu_torsion0,
        pieces=pieces,
    )  # fmt: skip
    return result.to_dict() | {"squeeze_scale": scale}
