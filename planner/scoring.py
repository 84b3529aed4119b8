"""Scoring and checking one grasp from scratch, as stage 1's re-check and stage 2's re-score
do it: the friction at arbitrary contacts (Appendix A), the measures of a batch
(:func:`score_grasps`), one grasp built, measured and checked (:func:`make_grasp`) and the
verdict (:func:`is_valid`) with the tolerances it applies.

Imported by :mod:`planner.plan` (which re-exports these names) and :mod:`planner.optimize`;
it imports neither.
"""

from __future__ import annotations

import numpy as np

from planner.cache import LRU
from planner.geometry.conforming import conforming_coefficient, normalized_conforming_coefficient
from planner.geometry.friction import friction_law
from planner.grasp import force_closure
from planner.grasp_scores import grasp_matrices, grasp_measures, primitive_forces
from planner.hands.kinematics import forward_kinematics
from planner.hands.model import Hand
from planner.object_model import surface_fingertip
from planner.problem import Grasp, Problem
from planner.search import off_pad, posture_clearances
from planner.tolerances import IK_TOL, SELF_TOLERANCE, TIP_TOLERANCE

__all__ = [
    "friction_at",
    "is_valid",
    "make_grasp",
    "score_grasps",
    "self_penetration",
]


def friction_at(
    problem: Problem, points_O: np.ndarray, faces: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """mu_e, c, c_hat (k,) at arbitrary contact points (not pool points)."""
    k = len(points_O)
    c = np.zeros(k)
    c_hat = np.zeros(k)
    g = np.ones(k)
    if problem.options.curvature and problem.model is not None:
        for i, finger in enumerate(problem.hand.fingers):
            tip = finger.fingertip
            c[i] = conforming_coefficient(
                problem.model.mesh_O,
                points_O[i : i + 1],
                surface_fingertip(tip.shape, tip.radius),
                tip.patch_radius,
                face_index=None if faces is None else faces[i : i + 1],
            )[0]
            c_hat[i] = normalized_conforming_coefficient(c[i], tip.patch_radius)
            g[i] = friction_law(c_hat[i])
    return g * problem.mu0, g * problem.mu_torsion0, c, c_hat


def score_grasps(
    problem: Problem,
    points_O: np.ndarray,
    normals_O: np.ndarray,
    faces: np.ndarray | None,
    q: np.ndarray,
    X_PO: np.ndarray,
    mu: np.ndarray,
    mu_t: np.ndarray,
    epsilon: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The measures of a batch of grasps (B, ...), with G, J_h and the contact frames."""
    G, J_h, W, R = grasp_matrices(
        problem.hand,
        q,
        X_PO,
        points_O,
        normals_O,
        problem.contact_model,
        mu,
        mu_t,
        problem.options.cone_edges,
        problem.torque_scale,
    )
    out = grasp_measures(G, J_h, W, problem.ellipsoids, problem.measure, problem.gamma, epsilon)
    return out | {"G": G, "J_h": J_h, "frames": R}


def make_grasp(
    problem: Problem,
    points_O: np.ndarray,
    normals_O: np.ndarray,
    faces: np.ndarray | None,
    q: np.ndarray,
    X_PO: np.ndarray,
    stage: str,
) -> Grasp:
    """Check and score one grasp from scratch (contacts (k, 3), q (m,), X_PO (4, 4))."""
    mu, mu_t, c, c_hat = friction_at(problem, points_O, faces)
    s = score_grasps(
        problem, points_O[None], normals_O[None], faces, q[None], X_PO[None], mu[None], mu_t[None]
    )
    F = primitive_forces(
        problem.contact_model, mu[None], mu_t[None], problem.options.cone_edges, problem.planar
    )[0]
    closure = force_closure(s["G"][0], F)
    measures = {key: float(v[0]) for key, v in s.items() if key not in ("G", "J_h", "frames")}
    measures["force_closure"] = bool(closure.closure)
    measures["force_closure_margin"] = float(closure.margin)
    tips = forward_kinematics(problem.hand, q)[..., :3, 3]
    centres = points_O + np.array([f.fingertip.radius for f in problem.hand.fingers])[:, None] * (
        normals_O
    )
    X_OP = np.linalg.inv(X_PO)
    dim = 2 if problem.planar else 3
    tips_O = (tips @ X_OP[:3, :3].T + X_OP[:3, 3])[:, :dim]
    measures["ik_residual"] = float(np.linalg.norm(tips_O - centres[:, :dim], axis=-1).max())
    if problem.model is not None:
        link, tip = posture_clearances(
            problem.hand, q[None], X_PO[None], problem.mesh_O, contacts_O=points_O[None], fine=True
        )
        measures["link_clearance"] = float(link[0])
        measures["tip_clearance"] = float(tip[0])
        measures["off_pad"] = bool(
            off_pad(problem.hand, q[None], X_PO[None], points_O[None], normals_O[None])[0]
        )
    if not problem.planar and problem.hand.has_link_geometry:
        measures["self_penetration"] = self_penetration(problem.hand, q)
    body = None if problem.model is None else problem.model.body
    return Grasp(
        fingers=[f.name for f in problem.hand.fingers],
        points_O=points_O,
        normals_O=normals_O,
        frames_O=s["frames"][0],
        points_M=None if body is None else body.mesh_from_body_points(points_O),
        normals_M=None if body is None else body.mesh_from_body_vectors(normals_O),
        faces=faces,
        mu_e=mu,
        mu_torsion_e=mu_t,
        c=c,
        c_hat=c_hat,
        q=q,
        X_PO=X_PO,
        G=s["G"][0],
        J_h=s["J_h"][0],
        measures=measures,
        pm=float(s["pm"][0]),
        stage=stage,
    )


def is_valid(problem: Problem, grasp: Grasp) -> tuple[bool, str]:
    """Whether a grasp passes every check (closure with mu_e, IK, collisions), and if not why."""
    m = grasp.measures
    if not m["force_closure"]:
        return False, "not in force closure with mu_e"
    if not grasp.pm > 0:
        return False, f"the {problem.options.measure} measure is 0"
    if m["ik_residual"] > 10 * IK_TOL:
        return False, f"fingertips {m['ik_residual']:.2e} m from the contacts"
    if problem.model is not None:
        if m["link_clearance"] < problem.options.clearance:
            return False, f"a link or the palm is {-m['link_clearance']:.2e} m inside the object"
        if m["tip_clearance"] < -TIP_TOLERANCE:
            return False, f"a fingertip is {-m['tip_clearance']:.2e} m inside the object"
        if m["off_pad"]:
            return False, "a contact lies off its fingertip's usable side (pad_direction)"
    if m.get("self_penetration", 0.0) > SELF_TOLERANCE:
        return False, f"two parts of the hand overlap by {m['self_penetration']:.2e} m"
    return True, "ok"


_SCENES: LRU[tuple] = LRU(8)
"""Hand-only MuJoCo scenes by ``id(hand)``, each with its hand (an id can be reused)."""


def self_penetration(hand: Hand, q: np.ndarray) -> float:
    """The deepest overlap (m) of two hand parts that may collide (fingers with each other and
    with the palm), from MuJoCo's exact distances
    (:func:`planner.physics.penetrations.penetrations`) in a hand-only scene built once per
    hand."""
    from planner.physics.penetrations import penetrations
    from planner.physics.scene import build_scene

    key = id(hand)
    entry = _SCENES.get(key)
    if entry is None or entry[0] is not hand:
        entry = _SCENES.put(key, (hand, build_scene(hand)))
    return penetrations(entry[1], q).self_depth
