"""Section 3 quality measures and the classic ones: closed forms, exact task measures
against brute force, batched against single-grasp paths, invariances."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial import ConvexHull

from planner.contacts import cone_edges, contact_frames
from planner.grasp import grasp_map, primitive_contact_forces
from planner.quality import (
    max_norm_over_ball,
    performance_measure,
    singular_value_measures,
    task_twist_measure,
    task_wrench_measure,
)
from planner.wrench_space import (
    epsilon_l1,
    epsilon_linf,
    hull_volume,
    task_wrench_cone_scale,
    wrench_hull,
    wrench_space_measures,
)
from tests.conftest import random_rotation


def unit_sphere(rng, count, dim):
    u = rng.normal(size=(count, dim))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def random_grasp(rng, k=3, model="pcwf"):
    p = rng.normal(size=(k, 3))
    return grasp_map(p, contact_frames(-p + 0.5 * rng.normal(size=(k, 3))), model)


# ---- singular-value measures (3.1-4), (3.1-5), (3.1-4b), (3.1-5b) ----------------------


def test_single_manipulator_remark_after_prop_3_7(rng):
    """G = I: the min-max measures are sigma_min(J_h) and 1 / sigma_max(J_h)."""
    J = rng.normal(size=(6, 6))
    s = np.linalg.svd(J, compute_uv=False)
    m = singular_value_measures(np.eye(6), J)
    assert np.isclose(m["mu_t_minmax"], s[-1]) and np.isclose(m["mu_w_minmax"], 1 / s[0])


def test_minmax_and_volume_closed_forms(rng):
    G = np.diag([3.0, 2.0, 1.0]) @ np.hstack([np.eye(3), np.zeros((3, 1))])
    J = np.diag([4.0, 0.5, 2.0, 1.0])
    m = singular_value_measures(G, J)
    assert np.isclose(m["mu_t_minmax"], 0.5 / 3) and np.isclose(m["mu_w_minmax"], 1 / 4)
    assert np.isclose(m["mu_t_volume"], 4.0 / 6) and np.isclose(m["mu_w_volume"], 6 / 4.0)
    assert np.isclose(m["sigma_min_G"], 1) and np.isclose(m["isotropy"], 1 / 3)
    assert np.isclose(m["wrench_volume"], np.sqrt(6))
    assert m["stable"] and m["rank_G"] == 3 and m["rank_J_h"] == 4


def test_volume_measures_are_reciprocal_for_square_J_h(rng):
    """docs/errata.md, erratum 2: with J_h square (both onto) the corrected volume measures are
    reciprocal."""
    G = np.stack([random_grasp(rng) for _ in range(20)])
    J = rng.normal(size=(20, 9, 9))
    m = singular_value_measures(G, J)
    assert np.allclose(m["mu_t_volume"] * m["mu_w_volume"], 1.0)


def test_degenerate_grasps_score_zero(rng):
    G = random_grasp(rng, k=2)  # rank 5: not stable
    J = rng.normal(size=(6, 6))
    m = singular_value_measures(G, J)
    assert not m["stable"] and m["mu_w_minmax"] == 0 and m["mu_t_volume"] == 0
    assert m["mu_w_volume"] == 0 and m["sigma_min_G"] == 0 and m["wrench_volume"] == 0
    G3 = random_grasp(rng)
    thin = rng.normal(size=(9, 6))  # J_h not onto R^9
    m = singular_value_measures(G3, thin)
    assert m["mu_t_minmax"] == 0 and m["mu_t_volume"] == 0 and m["mu_w_minmax"] > 0
    with pytest.raises(ValueError, match="J_h: expected 9 rows"):
        singular_value_measures(G3, thin.T)


def test_batched_equals_single_grasp_path(rng):
    G = np.stack([random_grasp(rng) for _ in range(30)])
    J = rng.normal(size=(30, 9, 9))
    batch = singular_value_measures(G, J)
    D_B, D_A = np.diag(rng.uniform(0.5, 2, 6)), np.diag(rng.uniform(0.5, 2, 6))
    c = rng.normal(size=6)
    mt, mw = task_twist_measure(G, J, D_B), task_wrench_measure(G, J, D_A, c)
    for i in range(30):
        single = singular_value_measures(G[i], J[i])
        for key, value in single.items():
            assert np.isclose(batch[key][i], value), key
        assert np.isclose(mt[i], task_twist_measure(G[i], J[i], D_B))
        assert np.isclose(mw[i], task_wrench_measure(G[i], J[i], D_A, c))


def test_measures_invariant_under_rigid_motion_of_the_object(rng):
    p = rng.normal(size=(3, 3))
    R_OC = contact_frames(-p)
    Rm, t = random_rotation(rng), rng.normal(size=3)
    G = grasp_map(p, R_OC, "pcwf")
    G2 = grasp_map(p @ Rm.T + t, Rm @ R_OC, "pcwf", t)
    J = rng.normal(size=(9, 9))
    a, b = singular_value_measures(G, J), singular_value_measures(G2, J)
    for key in a:
        assert np.isclose(a[key], b[key]), key
    block = np.kron(np.eye(2), Rm)  # the task ellipsoids move with the object
    D, c = np.diag(rng.uniform(0.5, 2, 6)), rng.normal(size=6)
    assert np.isclose(task_twist_measure(G, J, D), task_twist_measure(G2, J, block @ D))
    assert np.isclose(
        task_wrench_measure(G, J, D, c), task_wrench_measure(G2, J, block @ D, block @ c)
    )


# ---- exact task measures, Definitions 3-5 and 3-6 ---------------------------------------


def test_twist_task_measure_reduces_to_3_1_4_when_directions_align():
    G = np.hstack([np.diag([2.0, 1.0, 1.0]), np.zeros((3, 1))])
    J = np.diag([1.0, 3.0, 3.0, 3.0])  # sigma_min(J_h) along G's sigma_max direction
    assert np.isclose(task_twist_measure(G, J, np.eye(3)), 1 / 2)
    assert np.isclose(singular_value_measures(G, J)["mu_t_minmax"], 1 / 2)


def test_twist_task_measure_bounds_prop_3_7_from_above(rng):
    """docs/errata.md, erratum 4: sigma_min(J_h)/sigma_max(G) is a lower bound of the exact
    value."""
    G = np.stack([random_grasp(rng) for _ in range(40)])
    J = rng.normal(size=(40, 9, 9))
    exact = task_twist_measure(G, J, np.eye(6))
    bound = singular_value_measures(G, J)["mu_t_minmax"]
    assert np.all(bound <= exact * (1 + 1e-12)) and np.any(bound < 0.9 * exact)


def test_twist_task_measure_against_brute_force_containment(rng):
    """Sample the task ellipsoid's boundary: every point of G^T(B_mu) needs joint rates of
    norm <= 1 (containment), and some need almost exactly 1 (mu is the supremum)."""
    G, J = random_grasp(rng), rng.normal(size=(9, 9))
    D = np.diag(rng.uniform(0.2, 3, 6))
    mu = task_twist_measure(G, J, D)
    u = unit_sphere(rng, 200_000, 6)
    rates = np.linalg.solve(J, (G.T @ D @ (mu * u).T))
    norms = np.linalg.norm(rates, axis=0)
    assert norms.max() <= 1 + 1e-9 and norms.max() > 0.99


def test_twist_task_measure_is_zero_outside_the_range_of_J_h(rng):
    G = random_grasp(rng)
    thin = rng.normal(size=(9, 5))  # R(J_h) cannot hold the 6-dim R(G^T)
    assert task_twist_measure(G, thin, np.eye(6)) == 0
    J = np.hstack([G.T, rng.normal(size=(9, 1))])  # R(J_h) contains R(G^T)
    assert task_twist_measure(G, J, np.eye(6)) > 0


def test_wrench_task_measure_reduces_to_3_1_5(rng):
    G = np.stack([random_grasp(rng) for _ in range(20)])
    J = rng.normal(size=(20, 9, 9))
    exact = task_wrench_measure(G, J, np.eye(6))
    assert np.allclose(exact, singular_value_measures(G, J)["mu_w_minmax"])


def test_wrench_task_measure_off_centre_against_sampling(rng):
    """alpha = max |M^+ (c + D_A u)|: sampling the ellipsoid never exceeds it and comes close."""
    G, J = random_grasp(rng), rng.normal(size=(9, 9))
    D, c = np.diag(rng.uniform(0.2, 2, 6)), rng.normal(size=6) * 2
    mu_w = task_wrench_measure(G, J, D, c)
    alpha = 1 / (mu_w * np.linalg.svd(J, compute_uv=False)[0])
    u = unit_sphere(rng, 200_000, 6)
    sampled = np.linalg.norm(np.linalg.pinv(G) @ (c[:, None] + D @ u.T), axis=0).max()
    assert sampled <= alpha * (1 + 1e-9) and sampled > 0.995 * alpha


def test_wrench_task_measure_restricted_to_range_of_J_h(rng):
    """With R(J_h) a proper subspace, the least force lies in R(J_h), not in R^n."""
    G = random_grasp(rng)
    basis = np.linalg.qr(rng.normal(size=(9, 7)))[0]
    J = basis @ rng.normal(size=(7, 7))
    mu_w = task_wrench_measure(G, J, np.eye(6))
    M = G @ basis
    expected = np.linalg.svd(M, compute_uv=False)[-1] / np.linalg.svd(J, compute_uv=False)[0]
    assert np.isclose(mu_w, expected)
    assert task_wrench_measure(G, basis[:, :5], np.eye(6)) == 0  # G U_r not onto


def test_max_norm_over_ball_hard_case_closed_form():
    """B = diag(2, 1), a = (0, 0.1): f(u) = 4.01 - 3 u2^2 + 0.2 u2 on the circle, maximal at
    u2 = 1/30 -- the gradient has no component along the top eigenvector (the hard case)."""
    value = max_norm_over_ball(np.array([0.0, 0.1]), np.diag([2.0, 1.0]))
    assert np.isclose(value, math.sqrt(4.01 - 3 / 900 + 0.2 / 30), rtol=1e-12)
    assert np.isclose(max_norm_over_ball(np.zeros(3), np.diag([1.0, 5.0, 2.0])), 5.0)
    assert np.isclose(max_norm_over_ball(np.array([3.0, 0]), np.zeros((2, 2))), 3.0)


def test_max_norm_over_ball_near_the_hard_case():
    """a = (eps, 0.3), B = diag(2, 1): as eps -> 0 the maximum tends to the hard case's
    sqrt(4.12) (u2 = 0.1), and the root lambda - h_max ~ eps/2 must keep its precision (the
    secular equation solved for lambda itself loses it: relative error ~1e-6 at eps 1e-12)."""
    for eps in (1e-12, 1e-9, 0.0):
        value = max_norm_over_ball(np.array([eps, 0.3]), np.diag([2.0, 1.0]))
        assert np.isclose(value, math.sqrt(4.12), rtol=1e-9)
    # batched: the same answer for every grasp, in one call
    a = np.tile([1e-12, 0.3], (5, 1))
    assert np.allclose(max_norm_over_ball(a, np.tile(np.diag([2.0, 1.0]), (5, 1, 1))), 2.0297783)


def test_max_norm_over_ball_against_multistart_optimiser(rng):
    for _ in range(10):
        a, B = rng.normal(size=5), rng.normal(size=(5, 3))
        exact = max_norm_over_ball(a, B)
        best = 0.0
        for start in unit_sphere(rng, 8, 3):
            res = minimize(
                lambda u, a=a, B=B: -np.sum((a + B @ u) ** 2),
                start,
                method="SLSQP",
                constraints=[{"type": "eq", "fun": lambda u: 1 - u @ u}],
            )
            u = res.x / max(1.0, np.linalg.norm(res.x))
            best = max(best, np.linalg.norm(a + B @ u))
        assert np.isclose(exact, best, rtol=1e-6)


# ---- hull measures: Ferrari-Canny, hull volume, the friction-cone task form --------------


def test_epsilon_and_volume_closed_forms_on_polytopes():
    for d in (3, 6):
        cross = np.hstack([np.eye(d), -np.eye(d)])
        assert np.isclose(epsilon_l1(cross), 1 / np.sqrt(d))
        assert np.isclose(hull_volume(cross), 2**d / math.factorial(d))
        cube = np.array(np.meshgrid(*[[-1.0, 1.0]] * d)).reshape(d, -1)
        assert np.isclose(epsilon_l1(cube), 1.0) and np.isclose(hull_volume(cube), 2.0**d)
    shifted = np.hstack([np.eye(3), -np.eye(3)]) + np.array([[2.0], [0], [0]])
    assert epsilon_l1(shifted) == 0  # origin outside
    assert wrench_hull(np.eye(3)[:, :2]) is None and hull_volume(np.eye(3)[:, :2]) == 0


def minkowski_epsilon(W_contacts):
    """Reference L-infinity epsilon: enumerate the whole Minkowski sum and take its hull."""
    d = W_contacts[0].shape[0]
    points = np.zeros((1, d))
    for W in W_contacts:
        options = np.vstack([np.zeros((1, d)), W.T])
        points = (points[:, None, :] + options[None, :, :]).reshape(-1, d)
    hull = ConvexHull(points, qhull_options="Qx Q12")
    return max(0.0, float((-hull.equations[:, -1]).min()))


def test_epsilon_linf_on_a_ycb_grasp_where_incremental_qhull_drifted():
    """The primitive wrenches (3 contacts x 8 edges, 6-D, torques scaled) of a planned grasp
    of YCB 070-b_colored_wood_blocks (task hand_over) on which qhull's incremental mode let
    the nearest facet move inwards and the expansion stopped at 0.0086: the answer must be
    the enumerated Minkowski sum's, within the L1 bounds."""
    W = list(np.load(Path(__file__).parent / "data" / "epsilon_linf_ycb_grasp.npy"))
    einf, e1 = epsilon_linf(W), float(epsilon_l1(np.hstack(W)))
    assert einf == pytest.approx(minkowski_epsilon(W), rel=1e-12)
    assert e1 <= einf <= 3 * e1


def linf_wrenches(G, k, model="pcwf", edges=3, mu=1.0, mu_torsion=0.0, planar=False):
    """Each contact's primitive wrenches (d, P_i) of grasp map G."""
    F = primitive_contact_forces(k, model, mu, mu_torsion, edges, planar=planar)
    per = F.shape[1] // k
    return [(G @ F)[:, i * per : (i + 1) * per] for i in range(k)]


def test_epsilon_linf_against_the_enumerated_minkowski_sum(rng):
    """The support-function method against the brute-force hull (equal to 1e-12, relative),
    and the bounds eps_1 <= eps_inf <= k eps_1 (every L1 wrench is an L-infinity wrench;
    L-infinity wrenches have normal forces summing to at most k)."""
    closures = 0
    for trial in range(12):
        k = 3 if trial % 2 else 4
        G = random_grasp(rng, k=k)
        W = [G[:, 3 * i : 3 * i + 3] @ cone_edges("pcwf", 1.0, edges=3) for i in range(k)]
        e1, einf = float(epsilon_l1(np.hstack(W))), epsilon_linf(W)
        assert einf == pytest.approx(minkowski_epsilon(W), rel=1e-12, abs=1e-14)
        assert e1 - 1e-12 <= einf <= k * e1 + 1e-12
        closures += e1 > 0
    assert closures >= 3


def test_epsilon_linf_of_planar_and_soft_grasps_against_the_enumerated_sum(rng):
    """Planar grasps (d = 3, two edges a cone) and soft fingers (with torsional friction)
    against the enumerated Minkowski sum, to 1e-12 (relative)."""
    closures = 0
    for _ in range(6):
        p = rng.normal(size=(3, 2))
        G = grasp_map(p, contact_frames(-p + 0.3 * rng.normal(size=(3, 2))), "pcwf")
        W = linf_wrenches(G, 3, mu=0.6, planar=True)
        einf = epsilon_linf(W)
        assert einf == pytest.approx(minkowski_epsilon(W), rel=1e-12, abs=1e-14)
        closures += einf > 0
    for _ in range(3):
        p = rng.normal(size=(2, 3))
        G = grasp_map(p, contact_frames(-p + 0.3 * rng.normal(size=(2, 3))), "soft")
        W = linf_wrenches(G, 2, "soft", edges=4, mu=0.8, mu_torsion=0.05)
        einf = epsilon_linf(W)
        assert einf == pytest.approx(minkowski_epsilon(W), rel=1e-12, abs=1e-14)
        closures += einf > 0
    assert closures >= 3


def test_epsilon_linf_verifies_what_the_incremental_expansion_found(rng, monkeypatch):
    """The incremental expansion is only a source of points: when it gives nothing (a qhull
    error at once) or only some of its points (a drifted hull that stopped early), the
    verified expansion still reaches the enumerated Minkowski sum's epsilon."""
    import planner.wrench_space as wrench_space

    W = list(np.load(Path(__file__).parent / "data" / "epsilon_linf_ycb_grasp.npy"))
    expected = minkowski_epsilon(W)
    full = wrench_space._expand_incremental

    def failing(points, support, tol):
        return points

    def partial(points, support, tol):
        found = full(points, support, tol)
        return found[: len(points) + (len(found) - len(points)) // 2]

    for fake in (failing, partial):
        monkeypatch.setattr(wrench_space, "_expand_incremental", fake)
        assert epsilon_linf(W) == pytest.approx(expected, rel=1e-12)
    monkeypatch.undo()

    def no_incremental(points, incremental=False, qhull_options=None):
        if incremental:
            raise wrench_space.QhullError("refused")
        return ConvexHull(points, qhull_options=qhull_options)

    monkeypatch.setattr(wrench_space, "ConvexHull", no_incremental)
    assert epsilon_linf(W) == pytest.approx(expected, rel=1e-12)


def test_epsilon_linf_stops_an_incremental_hull_that_drifts(monkeypatch):
    """An incremental hull whose facets move inwards once points are added (what qhull's
    incremental mode did on this grasp) is left at once; the verified expansion answers."""
    import planner.wrench_space as wrench_space

    W = list(np.load(Path(__file__).parent / "data" / "epsilon_linf_ycb_grasp.npy"))
    expected = minkowski_epsilon(W)
    steps = []

    class Drifting:
        def __init__(self, points, incremental=False, qhull_options=None):
            self.hull = ConvexHull(points, incremental=incremental, qhull_options=qhull_options)
            self.added = 0

        @property
        def equations(self):
            inwards = np.r_[np.zeros(self.hull.equations.shape[1] - 1), 10.0 * self.added]
            return self.hull.equations + inwards  # every facet 10 nearer at each addition

        def add_points(self, points):
            steps.append(len(points))
            self.added += 1
            self.hull.add_points(points)

        def close(self):
            self.hull.close()

    monkeypatch.setattr(wrench_space, "ConvexHull", Drifting)
    monkeypatch.setattr(
        wrench_space, "_spanning_hull", lambda points, first=None: ConvexHull(points)
    )
    assert epsilon_linf(W) == pytest.approx(expected, rel=1e-12)
    assert len(steps) == 1  # the first inward move ended the incremental expansion
    with pytest.raises(ValueError, match="at least one contact"):
        epsilon_linf([])
    assert epsilon_linf([np.eye(6)[:, :3]]) == 0.0  # not full-dimensional


def test_epsilon_and_hull_invariant_under_rigid_motion(rng):
    p = rng.normal(size=(4, 3))
    n = -p + 0.3 * rng.normal(size=(4, 3))
    Rm, t = random_rotation(rng), rng.normal(size=3)
    F = primitive_contact_forces(4, "pcwf", 0.5)
    R_OC = contact_frames(n)  # the cone edges turn with the frames' tangents
    W = grasp_map(p, R_OC, "pcwf") @ F
    W2 = grasp_map(p @ Rm.T + t, Rm @ R_OC, "pcwf", t) @ F
    assert np.isclose(epsilon_l1(W), epsilon_l1(W2)) and epsilon_l1(W) > 0
    assert np.isclose(hull_volume(W), hull_volume(W2))


def test_epsilon_batched_matches_single(rng):
    F = primitive_contact_forces(3, "pcwf", 0.5)
    W = np.stack([random_grasp(rng) @ F for _ in range(6)])
    assert np.allclose(epsilon_l1(W), [epsilon_l1(w) for w in W])
    assert epsilon_l1(W.reshape(2, 3, 6, 24)).shape == (2, 3)


def test_cone_task_form_with_unit_ball_is_epsilon(rng):
    F = primitive_contact_forces(3, "pcwf", 0.7)
    for _ in range(10):
        W = random_grasp(rng) @ F
        eps = float(epsilon_l1(W))
        alpha = task_wrench_cone_scale(W, np.eye(6))
        assert (eps == 0 and alpha == np.inf) or np.isclose(1 / alpha, eps)


def test_cone_task_form_off_centre_against_sampling(rng):
    """Points of the ellipsoid lie in alpha * conv(0, W) and some lie on its boundary."""
    F = primitive_contact_forces(4, "pcwf", 0.8)
    while True:
        W = random_grasp(rng, k=4) @ F
        if epsilon_l1(W) > 0:
            break
    D, c = np.diag(rng.uniform(0.1, 1, 6)), 0.3 * rng.normal(size=6)
    alpha = task_wrench_cone_scale(W, D, c)
    a, b = wrench_hull(np.hstack([np.zeros((6, 1)), W]))
    points = c[:, None] + D @ unit_sphere(rng, 100_000, 6).T
    worst = ((a @ points) / b[:, None]).max()
    assert worst <= alpha * (1 + 1e-9) and worst > 0.99 * alpha


def test_wrench_space_measures_share_one_hull_and_equal_the_separate_functions(rng):
    """epsilon_l1 and the volume of the scaled wrenches are those of epsilon_l1 and
    hull_volume to the bit; the cone task form of the unscaled wrenches, read from the same
    hull mapped back when the origin is inside, equals task_wrench_cone_scale to 1e-12;
    grasps without closure (their own hull with the origin) included."""
    F = primitive_contact_forces(3, "pcwf", 0.6)
    kinds = set()
    for _ in range(16):
        W = random_grasp(rng) @ F
        scale = np.r_[np.ones(3), np.full(3, 1 / rng.uniform(0.02, 3.0))]
        D, c = np.diag(rng.uniform(0.1, 1, 6)), 0.2 * rng.normal(size=6)
        out = wrench_space_measures(W, scale, D, c)
        W_scaled = scale[:, None] * W
        assert out["epsilon_l1"] == float(epsilon_l1(W_scaled))
        assert out["hull_volume"] == float(hull_volume(W_scaled))
        alpha = task_wrench_cone_scale(W, D, c)
        if np.isfinite(alpha):
            assert out["task_cone_scale"] == pytest.approx(alpha, rel=1e-12)
        else:
            assert out["task_cone_scale"] == np.inf
        kinds.add((out["epsilon_l1"] > 0, bool(np.isfinite(alpha))))
    assert {(True, True), (False, False)} <= kinds
    assert "task_cone_scale" not in wrench_space_measures(W, scale)
    flat = np.eye(6)[:, :4]  # not full-dimensional
    assert wrench_space_measures(flat, np.ones(6), np.eye(6)) == {
        "epsilon_l1": 0.0,
        "hull_volume": 0.0,
        "task_cone_scale": np.inf,
    }


def test_cone_task_form_lifting_without_force_closure():
    """Two frictionless fingers from below hold a planar object's weight: no closure, yet
    a task that only asks for upward force (gravity offset) is served."""
    points = np.array([[0.5, -0.5], [-0.5, -0.5]])
    G = grasp_map(points, contact_frames(np.array([[0.0, 1.0], [0.0, 1.0]])), "frictionless")
    W = G @ primitive_contact_forces(2, "frictionless", planar=True)
    assert epsilon_l1(W) == 0
    assert task_wrench_cone_scale(W, np.eye(3)) == np.inf
    # a thin ellipsoid around an upward force of 2 N: f_y in [1.9, 2.1], little moment
    D, c = np.diag([1e-3, 0.1, 1e-3]), np.array([0.0, 2.0, 0.0])
    # conv(0, W) is a triangle in the (f_y, m_z) plane only: still not full-dimensional
    assert task_wrench_cone_scale(W, D, c) == np.inf
    points3 = np.array([[0.5, -0.5], [-0.5, -0.5], [0.0, -0.5]])
    G3 = grasp_map(points3, contact_frames(np.tile([0.0, 1.0], (3, 1))), "pcwf")
    W3 = G3 @ primitive_contact_forces(3, "pcwf", 0.5, planar=True)
    alpha = task_wrench_cone_scale(W3, D, c)
    assert epsilon_l1(W3) == 0 and np.isfinite(alpha)
    assert wrench_space_measures(W3, np.ones(3), D, c)["task_cone_scale"] == alpha
    assert np.isclose(alpha, 2.1, rtol=0.01)  # the normal forces must sum to about 2.1 N


# ---- PM (3.1-6) ----------------------------------------------------------------------


def test_performance_measure():
    assert np.isclose(performance_measure(0.4, 1.0, 0.75), 0.55)
    mu_t, mu_w = np.array([1.0, 2.0]), np.array([10.0, 5.0])
    assert np.allclose(performance_measure(mu_t, mu_w, 0.5, normalise=True), [0.75, 0.75])
    for gamma in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match=r"gamma: must lie in \[0, 1\]"):
            performance_measure(1.0, 1.0, gamma)
