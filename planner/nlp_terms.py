r"""The terms of stage 2's NLP (:mod:`planner.optimize`) as CasADi expressions: the fingers'
symbolic kinematics (the frames of (2.2-5) as functions of the joint variables), the local
quadric patches of the surface a contact moves on (Appendix A's graph parametrisation (a-1)),
and the constraints: no penetration of the object (linearised at the active link samples),
no finger against another, force closure by an internal force in narrowed smooth cones
(Cor. 2-5), and G (2.2-4) and J_h (2.2-10) of the decision variables.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from scipy.spatial import cKDTree

from planner.geometry.distance import closest_surface_points
from planner.hands.collision import _excluded, _sample_points, _samples
from planner.hands.kinematics import forward_kinematics
from planner.hands.model import Finger, Joint
from planner.lifted import contact_frame_sx, grasp_map_sx, hand_jacobian_sx
from planner.problem import Grasp, Problem

__all__ = [
    "ACTIVE_DISTANCE",
    "CONE_APEX",
    "CONE_MARGIN",
    "SELF_ACTIVE",
    "finger_frames",
    "initial_internal_force",
    "internal_force",
    "matrices_sx",
    "no_penetration",
    "patch_point",
    "quadric_patch",
    "se3_exp",
    "self_clearance",
]

SELF_ACTIVE = 0.01
"""Parts of two fingers nearer than this (m) get a clearance constraint between them."""
ACTIVE_DISTANCE = 0.02
"""Link samples nearer than this (m) to the object get a no-penetration constraint."""
CONE_MARGIN = 0.8
"""The NLP keeps the internal force inside cones narrowed to this fraction of mu_e (times
cos(pi/m), the inscribed cone's inner circle): room for mu_e and the normals to change when
the refined contacts are put back on the mesh."""
CONE_APEX = 1e-3
r"""The NLP's cones are :math:`\mu p \ge \sqrt{|f_t|^2 + a^2}` with this a, in units of the
total normal force (1): inside the cone :math:`\mu p \ge |f_t|` by a hyperbola's margin, and
smooth at the apex, where :math:`\mu^2 p^2 - |f_t|^2 \ge 0` has no gradient (a finger's
force going to 0 made IPOPT's multipliers grow without bound)."""

# --------------------------------------------------------------------------------------------
# symbolic kinematics
# --------------------------------------------------------------------------------------------


def _joint_motion(joint: Joint, value: ca.SX) -> ca.SX:
    axis = np.asarray(joint.axis, dtype=float)
    M = ca.SX.eye(4)
    if joint.type == "prismatic":
        M[:3, 3] = ca.DM(axis) * value
        return M
    K = ca.DM(np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]))
    M[:3, :3] = ca.DM.eye(3) + ca.sin(value) * K + (1 - ca.cos(value)) * ca.mtimes(K, K)
    return M


def finger_frames(finger: Finger, q_i: ca.SX) -> tuple[list[ca.SX], ca.SX]:
    """Symbolic moving frames of every joint of ``finger.all_joints`` (the chain, then the
    branch joints on their parents) and the tip frame, in the palm (4 x 4 SX), from the
    finger's variables ``q_i`` (n_i SX, ``q[finger_columns(hand)[i]]``)."""

    def moved(X: ca.SX, joint: Joint, column: Any) -> ca.SX:
        X = ca.mtimes(X, ca.DM(joint.origin))
        if column is None:
            return X
        col, a, b = column  # a coupled joint moves by multiplier * q + offset (Mimic)
        value = q_i[col] if (a, b) == (1.0, 0.0) else a * q_i[col] + b
        return ca.mtimes(X, _joint_motion(joint, value))

    X, frames = ca.SX.eye(4), []
    for joint, column in zip(finger.joints, finger.joint_columns, strict=True):
        X = moved(X, joint, column)
        frames.append(X)
    tip = ca.mtimes(X, ca.DM(finger.tip))
    for joint, column in zip(finger.branches, finger.all_columns[len(frames) :], strict=True):
        assert joint.parent is not None  # a branch joint always names its parent
        parent = ca.SX.eye(4) if joint.parent < 0 else frames[joint.parent]
        frames.append(moved(parent, joint, column))
    return frames, tip


def se3_exp(xi: ca.SX) -> ca.SX:
    """exp of a twist (v, omega) (6 SX) as a 4 x 4 SX matrix (Rodrigues, smooth at 0)."""
    v, w = xi[:3], xi[3:]
    theta2 = ca.dot(w, w)
    small = theta2 < 1e-6
    t2 = ca.if_else(small, 1.0, theta2)  # a safe denominator; the Taylor branch is used below
    theta = ca.sqrt(t2)
    K = ca.skew(w)
    A = ca.if_else(small, 1 - theta2 / 6, ca.sin(theta) / theta)
    B = ca.if_else(small, 0.5 - theta2 / 24, (1 - ca.cos(theta)) / t2)
    C = ca.if_else(small, 1.0 / 6 - theta2 / 120, (theta - ca.sin(theta)) / (t2 * theta))
    R = ca.SX.eye(3) + A * K + B * ca.mtimes(K, K)
    V = ca.SX.eye(3) + B * K + C * ca.mtimes(K, K)
    X = ca.SX.eye(4)
    X[:3, :3] = R
    X[:3, 3] = ca.mtimes(V, v)
    return X


# --------------------------------------------------------------------------------------------
# the surface: local quadric patches
# --------------------------------------------------------------------------------------------


def quadric_patch(
    mesh_O: Any, point: np.ndarray, normal: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tangents t1, t2 and coefficients (l1, l2, a, b, c) of the graph fit at a contact."""
    t1 = np.eye(3)[np.argmin(np.abs(normal))]
    t1 = t1 - (t1 @ normal) * normal
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal, t1)
    V = np.asarray(mesh_O.vertices)
    d = V - point
    near = np.linalg.norm(d, axis=1) <= radius
    near &= d @ normal > -radius  # the same sheet of the surface
    if near.sum() < 6:
        near = np.argsort(np.linalg.norm(d, axis=1))[:12]
    d = d[near]
    u, v, h = d @ t1, d @ t2, d @ normal
    A = np.stack([u, v, u * u, u * v, v * v], axis=1)
    coeffs = np.linalg.lstsq(A, h, rcond=None)[0]
    return t1, t2, coeffs


def patch_point(
    p0: np.ndarray,
    n: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    coeffs: np.ndarray,
    u: ca.SX,
    v: ca.SX,
) -> tuple[ca.SX, ca.SX]:
    l1, l2, a, b, c = (float(x) for x in coeffs)
    h = l1 * u + l2 * v + a * u * u + b * u * v + c * v * v
    hu, hv = l1 + 2 * a * u + b * v, l2 + b * u + 2 * c * v
    p = ca.DM(p0) + u * ca.DM(t1) + v * ca.DM(t2) + h * ca.DM(n)
    N = ca.DM(n) - hu * ca.DM(t1) - hv * ca.DM(t2)
    return p, N / ca.norm_2(N)


# --------------------------------------------------------------------------------------------
# the constraints
# --------------------------------------------------------------------------------------------


def no_penetration(
    problem: Problem, grasp: Grasp, X_OP_sym: ca.SX, frames_sym: list[list[ca.SX]]
) -> list[ca.SX]:
    """Linearised clearance constraints (expressions >= 0) at the active link samples."""
    hand, mesh_O = problem.hand, problem.mesh_O
    samples = _samples(hand, None)
    if samples.starts.size == 0 or mesh_O is None:
        return []
    q = grasp.q[None]
    points_P = _sample_points(hand, q, samples)[0]
    X_OP = np.linalg.inv(grasp.X_PO)
    contacts_P = grasp.points_O @ grasp.X_PO[:3, :3].T + grasp.X_PO[:3, 3]
    excluded = _excluded(hand, points_P, contacts_P, samples)
    points_O = points_P @ X_OP[:3, :3].T + X_OP[:3, 3]
    closest, _, dist = closest_surface_points(mesh_O, points_O)
    radius = samples.radius
    active = np.flatnonzero(~excluded & (dist - radius < ACTIVE_DISTANCE) & (dist > 1e-9))
    normal = (points_O[active] - closest[active]) / dist[active, None]
    offset = np.einsum("ij,ij->i", normal, closest[active]) + radius[active]
    # n . (R_OP (R_X s + p_X) + p_OP) = (n s~^T) : M, with M = X_OP X (3 x 4), s~ = (s, 1):
    # one product per frame, linear in M's 12 entries (column-major, as ca.vec)
    local = np.hstack([samples.local[active], np.ones((len(active), 1))])
    coefficients = (local[:, :, None] * normal[:, None, :]).reshape(len(active), 12)
    frame_of = [samples.pieces[o] for o in samples.owner[active]]
    out: list[Any] = [None] * len(active)
    for frame in dict.fromkeys(frame_of):  # each frame once, in order of first use
        rows = [r for r, f in enumerate(frame_of) if f == frame]
        finger, joint = frame
        X = ca.SX.eye(4) if finger < 0 else frames_sym[finger][joint]
        M = ca.vec(ca.mtimes(X_OP_sym[:3, :], X))
        g = ca.mtimes(ca.DM(coefficients[rows]), M) - ca.DM(offset[rows])
        for position, r in enumerate(rows):
            out[r] = g[position]
    return out


def self_clearance(
    problem: Problem, grasp: Grasp, frames_sym: list[list[ca.SX]], tips_sym: list[ca.SX]
) -> tuple[list[ca.SX], np.ndarray]:
    r"""Linearised finger-against-finger clearances (expressions, each >= its bound).

    The hand's swept-sphere samples and fingertip spheres at the stage-1 posture; for every
    pair of parts (link pieces or tips) on two different fingers whose closest spheres are
    within :data:`SELF_ACTIVE` of touching, that closest pair a, b keeps
    :math:`n \cdot (x_a - x_b) \ge r_a + r_b` along its start direction n (the distance of
    two points is at least this, so the spheres do not overlap). Returns the expressions and
    their lower bounds (the start's own value where it is below; the re-check decides)."""
    hand = problem.hand
    samples = _samples(hand, None)
    k, n_pieces = len(hand.fingers), len(samples.pieces)  # tips are parts n_pieces + i
    tips = forward_kinematics(hand, grasp.q)[:, :3, 3]
    tip_radius = np.array([f.fingertip.radius for f in hand.fingers])
    if samples.starts.size:
        x = np.vstack([_sample_points(hand, grasp.q[None], samples)[0], tips])
        radius = np.r_[samples.radius, tip_radius]
        finger = np.r_[samples.finger, np.arange(k)]
        part = np.r_[samples.owner, n_pieces + np.arange(k)]
    else:
        x, radius, finger, part = tips, tip_radius, np.arange(k), n_pieces + np.arange(k)
    a, b = finger_pairs(x, finger, k, SELF_ACTIVE + 2 * float(radius.max()))
    gap = np.linalg.norm(x[a] - x[b], axis=1) - radius[a] - radius[b]
    a, b, gap = a[gap < SELF_ACTIVE], b[gap < SELF_ACTIVE], gap[gap < SELF_ACTIVE]
    # one constraint per pair of parts: its closest spheres
    order = np.lexsort((gap, np.maximum(part[a], part[b]), np.minimum(part[a], part[b])))
    key = np.stack([np.minimum(part[a], part[b]), np.maximum(part[a], part[b])], axis=1)[order]
    first = order[np.r_[True, np.any(key[1:] != key[:-1], axis=1)]] if len(order) else order
    out, lower = [], []
    for i, j in zip(a[first], b[first], strict=True):
        n = (x[i] - x[j]) / max(float(np.linalg.norm(x[i] - x[j])), 1e-12)
        x_i, x_j = (_sphere_sx(samples, s, frames_sym, tips_sym) for s in (i, j))
        out.append(ca.dot(ca.DM(n), x_i - x_j))
        lower.append(min(radius[i] + radius[j], float(n @ (x[i] - x[j]))))
    return out, np.array(lower)


def finger_pairs(
    x: np.ndarray, finger: np.ndarray, k: int, reach: float
) -> tuple[np.ndarray, np.ndarray]:
    """The pairs ``a < b`` (each (p,), sorted) of points ``x`` (n, 3) on two different fingers
    (``finger`` (n,), the palm's -1 left out) nearer than ``reach``: one KD-tree per finger,
    queried finger against finger (not every pair of the hand's points)."""
    members = [np.flatnonzero(finger == i) for i in range(k)]
    trees = [cKDTree(x[m]) for m in members]
    found = [np.zeros((0, 2), dtype=np.int64)]
    for i in range(k):
        for j in range(i + 1, k):
            near = trees[i].sparse_distance_matrix(trees[j], reach, output_type="ndarray")
            found.append(np.column_stack([members[i][near["i"]], members[j][near["j"]]]))
    pairs = np.sort(np.vstack(found), axis=1)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return pairs[:, 0], pairs[:, 1]


def _sphere_sx(
    samples: Any, index: int, frames_sym: list[list[ca.SX]], tips_sym: list[ca.SX]
) -> ca.SX:
    """The palm-frame centre (SX (3,)) of sphere ``index`` of :func:`self_clearance`: a
    sample of the hand's pieces, then the fingertips."""
    if index >= len(samples.local):
        return tips_sym[index - len(samples.local)]
    finger, joint = samples.pieces[samples.owner[index]]
    X = frames_sym[finger][joint]
    return ca.mtimes(X[:3, :3], ca.DM(samples.local[index])) + X[:3, 3]


def internal_force(
    problem: Problem, grasp: Grasp, points: list[Any], normals: list[Any], f: ca.SX
) -> tuple[list[ca.SX], list[ca.SX]]:
    r"""Force closure as constraints (Cor. 2-5): G has full rank (checked afterwards) and an
    internal force lies inside the friction cones. With contact forces :math:`f_i` (object
    frame) :math:`\sum f_i = 0`, :math:`\sum p_i \times f_i = 0`, normal components summing to
    1, and each :math:`f_i` inside the cone of half-angle
    :math:`\arctan(0.8\,\mu_e\cos(\pi/m))` (:data:`CONE_MARGIN`): inside the inscribed
    linearised cone of m edges, with a margin, in the smooth form of :data:`CONE_APEX`
    (which also keeps every normal force at least :math:`a/\mu` > 0)."""
    if f.numel() == 0:
        return [], []
    k = len(problem.hand.fingers)
    mu = CONE_MARGIN * grasp.mu_e * np.cos(np.pi / problem.options.cone_edges)
    forces = [f[3 * i : 3 * i + 3] for i in range(k)]
    total = sum(forces[1:], forces[0])
    moment = sum(
        (ca.cross(points[i], forces[i]) for i in range(1, k)), ca.cross(points[0], forces[0])
    )
    pressing = [-ca.dot(normals[i], forces[i]) for i in range(k)]
    eq = [total, moment, sum(pressing[1:], pressing[0]) - 1]
    cone = []
    for i in range(k):
        tangential = forces[i] + pressing[i] * normals[i]
        slip = ca.sqrt(ca.dot(tangential, tangential) + CONE_APEX**2)
        cone.append(float(mu[i]) * pressing[i] - slip)
    return eq, cone


def initial_internal_force(problem: Problem, grasp: Grasp) -> np.ndarray:
    """The stage-1 grasp's deepest internal force (the force-closure LP's), in the object
    frame, scaled to unit total normal force: (3k,)."""
    from planner.grasp import force_closure
    from planner.grasp_scores import primitive_forces

    k = len(problem.hand.fingers)
    mu = grasp.mu_e[None]
    F = primitive_forces(problem.contact_model, mu, 0 * mu, problem.options.cone_edges)[0]
    x = force_closure(grasp.G, F).internal_force
    if x is None:
        return np.zeros(3 * k)
    n_i = len(x) // k
    x = x.reshape(k, n_i)[:, :3]  # normal, tangent x, tangent y
    R = grasp.frames_O  # columns x, y, z = inward normal
    f = x[:, 0, None] * R[:, :, 2] + x[:, 1, None] * R[:, :, 0] + x[:, 2, None] * R[:, :, 1]
    return (f / max(x[:, 0].sum(), 1e-12)).ravel()


def matrices_sx(
    problem: Problem,
    grasp: Grasp,
    X_PO: ca.SX,
    joint_frames: list[list[ca.SX]],
    points: list[Any],
    normals: list[Any],
) -> tuple[ca.SX, ca.SX]:
    """G (2.2-4) and J_h (2.2-10) as CasADi expressions of the decision variables; each
    contact frame's x axis from the coordinate axis least aligned with the stage-1 normal."""
    model = problem.contact_model
    axes = np.eye(3)[np.argmin(np.abs(grasp.normals_O), axis=1)]
    frames_O = [contact_frame_sx(N, a) for N, a in zip(normals, axes, strict=True)]
    G = grasp_map_sx(points, frames_O, model)
    R_PO, p_PO = X_PO[:3, :3], X_PO[:3, 3]
    points_P = [ca.mtimes(R_PO, p) + p_PO for p in points]
    frames_P = [ca.mtimes(R_PO, R) for R in frames_O]
    return G, hand_jacobian_sx(problem.hand, joint_frames, points_P, frames_P, model)
