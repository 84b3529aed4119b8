"""The lifted measures of planner.lifted: G and J_h in CasADi equal the numpy ones, their
derivatives equal finite differences of the numpy ones, the lifted forms equal the measures
(also when started away from them), the sensitivities of the lifted PM equal finite
differences of the numpy PM, second derivatives are consistent, and degenerate starts are
refused with a reason."""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np
import pytest

from planner.contacts import contact_frames
from planner.errors import InputError
from planner.grasp import grasp_map
from planner.grasp_scores import TaskEllipsoids, grasp_measures
from planner.hands.description import load_hand
from planner.hands.jacobians import hand_jacobian_from_object
from planner.hands.kinematics import finger_slices
from planner.lifted import grasp_map_sx, hand_jacobian_sx, lifted_pm, row_blocks
from planner.nlp_terms import finger_frames, matrices_sx


@pytest.fixture(scope="module")
def hand():
    return load_hand("three-finger")


def _grasp(rng, hand):
    """A random posture of the three-finger hand and contacts on its fingertips: points on
    the tip spheres, outward object normals pointing at the tip centres."""
    from planner.hands.kinematics import forward_kinematics

    lo = np.array([j.lower for f in hand.fingers for j in f.moving_joints])
    hi = np.array([j.upper for f in hand.fingers for j in f.moving_joints])
    q = lo + rng.uniform(0.2, 0.8, len(lo)) * (hi - lo)
    tips = forward_kinematics(hand, q)[:, :3, 3]
    normals = rng.normal(size=(len(tips), 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    radii = np.array([f.fingertip.radius for f in hand.fingers])
    points_P = tips - radii[:, None] * normals
    X_PO = np.eye(4)
    X_PO[:3, 3] = points_P.mean(axis=0)  # the object frame at the contacts' centroid
    points_O = points_P - X_PO[:3, 3]
    return q, X_PO, points_O, normals


def _symbolic(hand, q, X_PO, points_O, normals_O, model="pcwf"):
    """G and J_h as CasADi expressions of a symbolic q (the geometry fixed)."""
    q_sym = ca.SX.sym("q", hand.dof)
    frames = [
        finger_frames(f, q_sym[cols])[0]
        for f, cols in zip(hand.fingers, finger_slices(hand), strict=True)
    ]
    axes = np.eye(3)[np.argmin(np.abs(normals_O), axis=1)]
    from planner.lifted import contact_frame_sx

    R_O = [contact_frame_sx(ca.DM(n), a) for n, a in zip(normals_O, axes, strict=True)]
    points = [ca.DM(p) for p in points_O]
    G = grasp_map_sx(points, R_O, model)
    X = ca.DM(X_PO)
    points_P = [ca.mtimes(X[:3, :3], p) + X[:3, 3] for p in points]
    R_P = [ca.mtimes(X[:3, :3], R) for R in R_O]
    J = hand_jacobian_sx(hand, frames, points_P, R_P, model)
    return q_sym, G, J


def _numpy_J(hand, q, X_PO, points_O, normals_O, model="pcwf"):
    R = contact_frames(normals_O, inward=False)
    return hand_jacobian_from_object(hand, q, X_PO, points_O, R, model)


@pytest.mark.parametrize("model", ["frictionless", "pcwf", "soft"])
def test_casadi_grasp_map_and_hand_jacobian_equal_the_numpy_ones(hand, model):
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, X_PO, p, n = _grasp(rng, hand)
        q_sym, G, J = _symbolic(hand, q, X_PO, p, n, model)
        f = ca.Function("f", [q_sym], [G, J])
        G_ca, J_ca = (np.asarray(a) for a in f(q))
        G_np = grasp_map(p, contact_frames(n, inward=False), model)
        np.testing.assert_allclose(G_ca, G_np, atol=1e-12)
        np.testing.assert_allclose(J_ca, _numpy_J(hand, q, X_PO, p, n, model), atol=1e-12)


def test_the_derivative_of_casadi_j_h_equals_finite_differences_of_numpy_j_h(hand):
    rng = np.random.default_rng(2)
    q, X_PO, p, n = _grasp(rng, hand)
    q_sym, _, J = _symbolic(hand, q, X_PO, p, n)
    dJ = np.asarray(ca.Function("dJ", [q_sym], [ca.jacobian(ca.vec(J), q_sym)])(q))
    h = 1e-6
    for j in range(hand.dof):
        e = np.zeros(hand.dof)
        e[j] = h
        fd = (_numpy_J(hand, q + e, X_PO, p, n) - _numpy_J(hand, q - e, X_PO, p, n)) / (2 * h)
        np.testing.assert_allclose(dJ[:, j].reshape(J.shape[1], J.shape[0]).T, fd, atol=1e-8)


def _task(rng, centred: bool) -> TaskEllipsoids:
    D_A = rng.normal(size=(6, 6))
    D_B = rng.normal(size=(6, 6))
    c = np.zeros(6) if centred else rng.normal(size=6)
    return TaskEllipsoids(D_A=D_A, c=c, D_B=D_B)


def _numpy_pm(G, J, task, measure, gamma):
    out = grasp_measures(G[None], J[None], np.zeros((1, 6, 7)), task, measure, gamma, np.zeros(1))
    return float(out["pm"][0])


def _blocks(hand, blocked: bool):
    """J_h's row blocks by finger (the refinement's), or one block."""
    return row_blocks(finger_slices(hand), 3, hand.dof) if blocked else None


def _case(rng, hand, measure: str, centred: bool, blocked: bool = True):
    """G, J_h of a random grasp, a random task and the lifted program started there."""
    q, X_PO, p, n = _grasp(rng, hand)
    G = grasp_map(p, contact_frames(n, inward=False), "pcwf")
    J = _numpy_J(hand, q, X_PO, p, n)
    task = _task(rng, centred)
    lifted, why = lifted_pm(measure, task, 0.4, G, J, _blocks(hand, blocked))
    assert why is None
    return G, J, task, lifted


IPOPT = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-12,
         "ipopt.bound_relax_factor": 0.0}  # fmt: skip
"""IPOPT's options here; bounds not relaxed, as in the refinement: IPOPT's default relaxes
every bound by 1e-8, which lets an epigraph slack go that far negative (PM then overstated
by that much)."""
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")
CASES = [
    (m, centred, blocked)
    for m in ("task", "minmax", "volume")
    for centred in (False, True)
    for blocked in (False, True)
]


@pytest.mark.parametrize(("measure", "centred", "blocked"), CASES)
def test_the_lifted_forms_equal_the_measures_on_random_grasps(hand, measure, centred, blocked):
    rng = np.random.default_rng(3)
    for _ in range(10):
        G, J, task, lifted = _case(rng, hand, measure, centred, blocked)
        residual = np.asarray(lifted.constraints(G, J, lifted.w0)).ravel()
        assert np.abs(residual).max() <= 1e-9 * max(1.0, np.abs(G).max() ** 2)
        expected = _numpy_pm(G, J, task, measure, 0.4)
        assert float(lifted.value(lifted.w0)) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize(("measure", "centred", "blocked"), CASES)
def test_ipopt_finds_the_measure_from_a_start_away_from_it(hand, measure, centred, blocked):
    """The geometry fixed, the lifted variables perturbed by 5%: maximising the lifted PM
    subject to its equations gives back the numpy PM to 1e-9 (the forms are exact, and the
    solver cannot slide to another eigenvalue)."""
    rng = np.random.default_rng(4)
    for _ in range(3):
        G, J, task, lifted = _case(rng, hand, measure, centred, blocked)
        status, pm = _solved_from_away(lifted, G, J, rng)
        # converged, or stopped at rounding level short of the strict tolerance
        assert status in CONVERGED
        assert pm == pytest.approx(_numpy_pm(G, J, task, measure, 0.4), rel=1e-9)


def _solved_from_away(lifted, G, J, rng) -> tuple[str, float]:
    """IPOPT's status and the lifted PM maximised over the lifted variables alone (G and J
    fixed), from their start perturbed by up to 5%."""
    nlp = {"x": lifted.w, "f": -lifted.value(lifted.w),
           "g": lifted.constraints(ca.DM(G), ca.DM(J), lifted.w)}  # fmt: skip
    solver = ca.nlpsol("s", "ipopt", nlp, IPOPT)
    w = lifted.w0 * (1 + 0.05 * rng.uniform(-1, 1, len(lifted.w0)))
    w = np.clip(w, lifted.lower + 1e-12, lifted.upper)
    sol = solver(x0=w, lbx=lifted.lower, ubx=lifted.upper, lbg=0, ubg=0)
    return solver.stats()["return_status"], -float(sol["f"])


@pytest.mark.parametrize("blocked", [False, True])
@pytest.mark.parametrize("measure", ["task", "minmax", "volume"])
def test_the_lifted_pm_has_the_gradient_of_the_numpy_pm(hand, measure, blocked):
    """The joint angles as parameters of the lifted program: the optimal value's sensitivity
    (IPOPT's multipliers, lam_p) equals central differences of the numpy PM of G(q), J_h(q)."""
    rng = np.random.default_rng(5)
    q, X_PO, p, n = _grasp(rng, hand)
    task = _task(rng, centred=False)
    q_sym, G_sx, J_sx = _symbolic(hand, q, X_PO, p, n)
    G0 = grasp_map(p, contact_frames(n, inward=False), "pcwf")
    J0 = _numpy_J(hand, q, X_PO, p, n)
    lifted, _ = lifted_pm(measure, task, 0.4, G0, J0, _blocks(hand, blocked))
    nlp = {"x": lifted.w, "p": q_sym, "f": -lifted.value(lifted.w),
           "g": lifted.constraints(G_sx, J_sx, lifted.w)}  # fmt: skip
    solver = ca.nlpsol("s", "ipopt", nlp, IPOPT)
    sol = solver(x0=lifted.w0, p=q, lbx=lifted.lower, ubx=lifted.upper, lbg=0, ubg=0)
    gradient = np.asarray(sol["lam_p"]).ravel()  # -d(-PM)/dq: d PM / d q
    h = 1e-6
    fd = np.zeros(hand.dof)
    for j in range(hand.dof):
        e = np.zeros(hand.dof)
        e[j] = h
        values = [_numpy_pm(G0, _numpy_J(hand, q + s * e, X_PO, p, n), task, measure, 0.4)
                  for s in (1, -1)]  # fmt: skip
        fd[j] = (values[0] - values[1]) / (2 * h)
    np.testing.assert_allclose(gradient, fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())


@pytest.mark.parametrize("blocked", [False, True])
@pytest.mark.parametrize("measure", ["task", "minmax", "volume"])
def test_the_exact_hessian_is_the_derivative_of_the_exact_gradient(hand, measure, blocked):
    """CasADi's Hessian of the Lagrangian of the lifted program (what IPOPT uses) against
    central differences of its gradient, at a random point near the start."""
    rng = np.random.default_rng(6)
    q, X_PO, p, n = _grasp(rng, hand)
    G = grasp_map(p, contact_frames(n, inward=False), "pcwf")
    J = _numpy_J(hand, q, X_PO, p, n)
    lifted, _ = lifted_pm(measure, _task(rng, centred=False), 0.4, G, J, _blocks(hand, blocked))
    c = lifted.constraints(ca.DM(G), ca.DM(J), lifted.w)
    y = rng.normal(size=c.numel())
    lagrangian = lifted.value(lifted.w) + ca.dot(ca.DM(y), c)
    grad = ca.Function("g", [lifted.w], [ca.gradient(lagrangian, lifted.w)])
    hess = ca.Function("h", [lifted.w], [ca.hessian(lagrangian, lifted.w)[0]])
    w = lifted.w0 * (1 + 0.01 * rng.uniform(-1, 1, len(lifted.w0)))
    H = np.asarray(hess(w))
    step = 1e-6 * np.maximum(np.abs(w), 1e-3)
    for i in rng.choice(len(w), size=min(12, len(w)), replace=False):
        e = np.zeros(len(w))
        e[i] = step[i]
        fd = (np.asarray(grad(w + e)) - np.asarray(grad(w - e))).ravel() / (2 * step[i])
        np.testing.assert_allclose(H[:, i], fd, rtol=1e-4, atol=1e-6 * max(1.0, np.abs(H).max()))


def test_row_blocks_join_the_fingers_that_share_a_joint():
    """Fingers 0 and 2 share column 1 (a coupling), finger 1 is on its own: two blocks, the
    rows of contacts 0 and 2 in one, contact 1 in the other (2 rows per contact)."""
    blocks = row_blocks([np.array([0, 1]), slice(2, 4), np.array([4, 1])], 2, 5)
    assert [b.tolist() for b in blocks] == [[0, 1, 4, 5], [2, 3]]
    chain = row_blocks([np.array([0]), np.array([0, 1]), np.array([1])], 1, 2)
    assert [b.tolist() for b in chain] == [[0, 1, 2]]  # joined through the middle finger


def test_blocks_that_do_not_partition_or_are_coupled_are_refused(hand):
    rng = np.random.default_rng(9)
    q, X_PO, p, n = _grasp(rng, hand)
    G = grasp_map(p, contact_frames(n, inward=False), "pcwf")
    J = _numpy_J(hand, q, X_PO, p, n)
    task = _task(rng, centred=False)
    with pytest.raises(InputError, match="partition"):
        lifted_pm("task", task, 0.4, G, J, [np.arange(3), np.arange(3, 6)])
    with pytest.raises(InputError, match="block diagonal"):
        lifted_pm("task", task, 0.4, G, J, [np.arange(4), np.arange(4, 9)])


@pytest.mark.parametrize("measure", ["task", "minmax"])
def test_fingers_sharing_the_extreme_singular_value_keep_an_exact_lifted_form(hand, measure):
    """Two fingers' blocks with the same singular values (finger 1's block is finger 0's,
    rotated): sigma_max(J_h) and sigma_min(J_h) are double, where one boundary for all of
    J_h J_h^T has no smooth form. The blocked form is started there exactly and, started
    away from it, IPOPT returns the numpy PM."""
    rng = np.random.default_rng(10)
    q, X_PO, p, n = _grasp(rng, hand)
    G = grasp_map(p, contact_frames(n, inward=False), "pcwf")
    J = _numpy_J(hand, q, X_PO, p, n)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    J[3:6, 3:6] = Q @ J[0:3, 0:3]
    s = [np.linalg.svd(J[3 * i : 3 * i + 3, 3 * i : 3 * i + 3], compute_uv=False) for i in (0, 1)]
    np.testing.assert_allclose(s[0], s[1], rtol=1e-12)
    task = _task(rng, centred=False)
    lifted, why = lifted_pm(measure, task, 0.4, G, J, _blocks(hand, True))
    assert why is None
    expected = _numpy_pm(G, J, task, measure, 0.4)
    assert float(lifted.value(lifted.w0)) == pytest.approx(expected, rel=1e-9)
    status, pm = _solved_from_away(lifted, G, J, rng)
    assert status in CONVERGED
    assert pm == pytest.approx(expected, rel=1e-9)


def test_degenerate_starts_have_no_lifted_form_and_say_why(hand):
    rng = np.random.default_rng(7)
    q, X_PO, p, n = _grasp(rng, hand)
    G = grasp_map(p, contact_frames(n, inward=False), "pcwf")
    J = _numpy_J(hand, q, X_PO, p, n)
    task = _task(rng, centred=False)
    lifted, why = lifted_pm("epsilon", task, 0.4, G, J)
    assert lifted is None and "epsilon" in why
    lifted, why = lifted_pm("task", task, 0.4, G, J[:, :6])  # more contact coordinates
    assert lifted is None and "not onto" in why
    singular = J.copy()
    singular[:, 0] = 0.0
    singular[0] = 0.0  # a contact coordinate no joint moves
    lifted, why = lifted_pm("task", task, 0.4, G, singular)
    assert lifted is None and "singular" in why


def test_the_frames_of_the_refinement_are_those_of_the_numpy_code(hand):
    """planner.optimize builds G and J_h with each contact's x axis from the coordinate axis
    least aligned with its stage-1 normal, as planner.contacts.contact_frames does: at the
    start they are the numpy matrices themselves."""
    from types import SimpleNamespace

    rng = np.random.default_rng(8)
    q, X_PO, p, n = _grasp(rng, hand)
    frames = [
        finger_frames(f, ca.DM(q[cols]))[0]
        for f, cols in zip(hand.fingers, finger_slices(hand), strict=True)
    ]
    problem = SimpleNamespace(contact_model="pcwf", hand=hand)
    grasp = SimpleNamespace(normals_O=n)
    G, J = matrices_sx(problem, grasp, ca.DM(X_PO), frames,
                        [ca.DM(x) for x in p], [ca.DM(x) for x in n])  # fmt: skip
    np.testing.assert_allclose(np.asarray(ca.evalf(G)), grasp_map(
        p, contact_frames(n, inward=False), "pcwf"), atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.asarray(ca.evalf(J)), _numpy_J(hand, q, X_PO, p, n), atol=1e-12)


@pytest.mark.parametrize("c_scale", [1.0, 1e-6])
def test_the_trust_region_maximiser_is_the_maximum_over_the_ball(c_scale):
    """u* maximises (c + D u)^T P^-1 (c + D u) over |u| <= 1: against a dense sampling of the
    unit sphere (the maximum of a convex function lies on it), also where c is so small that
    h_max + 1e-12 |g| rounds to h_max (the old bracket then divided by zero); and the
    multiplier satisfies (lambda I - H) u = g with |u| = 1."""
    from planner.lifted import _trust_region_maximiser

    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 3))
    P = A @ A.T + 0.1 * np.eye(3)
    D, c = rng.normal(size=(3, 3)), c_scale * rng.normal(size=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no division by zero on the way
        u, lam = _trust_region_maximiser(P, D, c)
    H, g = D.T @ np.linalg.solve(P, D), D.T @ np.linalg.solve(P, c)
    np.testing.assert_allclose(np.linalg.norm(u), 1.0, atol=1e-9)
    np.testing.assert_allclose((lam * np.eye(3) - H) @ u, g, rtol=1e-8, atol=1e-8 * np.abs(g).max())
    v = rng.normal(size=(200_000, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)

    def value(U):
        W = c + U @ D.T
        return np.einsum("ij,ij->i", W, np.linalg.solve(P, W.T).T)

    assert value(u[None])[0] >= value(v).max() * (1 - 1e-12)
    assert value(u[None])[0] <= value(v).max() * (1 + 1e-3)


def test_the_trust_region_maximiser_with_g_along_the_top_eigenvector():
    """g parallel to H's top eigenvector: the multiplier is h_max + |g| (the bracket's two
    ends coincide) and u is g's direction."""
    from planner.lifted import _trust_region_maximiser

    P, D = np.eye(3), np.diag([1.0, 2.0, 3.0])
    c = np.array([0.0, 0.0, 0.5])  # g = D^T c = (0, 0, 1.5), along the eigenvector of h = 9
    u, lam = _trust_region_maximiser(P, D, c)
    np.testing.assert_allclose(u, [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(lam, 9.0 + 1.5, rtol=1e-12)
