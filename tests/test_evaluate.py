"""The JSON evaluation entry point and the CLI: results, invariances and every error path."""

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner.cli import main
from planner.contacts import contact_frames, wrench_basis
from planner.evaluate import evaluate_grasp
from planner.grasp import primitive_contact_forces
from planner.hands.description import load_hand
from planner.hands.description_writer import hand_to_dict
from planner.hands.ik_solver import joint_limits
from planner.hands.kinematics import forward_kinematics
from planner.plan import PlanOptions, plan
from planner.reproduce.figure11 import example_3_8_hand_jacobian, finger_angles
from planner.tasks import get_task
from planner.wrench_space import epsilon_l1, hull_volume, task_wrench_cone_scale
from tests.conftest import random_rotation
from tests.test_quality import minkowski_epsilon

ROOT = Path(__file__).resolve().parents[1]
BOX_POSTURE = json.loads((ROOT / "docs/examples/posture_three_finger.json").read_text())
"""A real grasp: the best of a plan of the three-finger hand on sample:box
(api/models/evaluations.py)."""


def sphere_grasp(seed=3, k=3):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(k, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    tangents = np.cross(p, rng.normal(size=(k, 3)))
    return {
        "contacts": [
            {"point": pi.tolist(), "normal": pi.tolist(), "tangent": ti.tolist()}
            for pi, ti in zip(p, tangents, strict=True)
        ],
        "normals": "outward",
        "contact_model": "pcwf",
        "mu": 0.8,
        "J_h": rng.normal(size=(3 * k, 3 * k)).tolist(),
    }


EXAMPLE_3_8 = {
    "planar": True,
    "contacts": [{"point": [1, 0], "normal": [-1, 0]}, {"point": [-1, 0], "normal": [1, 0]}],
    "normals": "inward",
    "mu": 0.5,
    "J_h": example_3_8_hand_jacobian(np.radians(30.0)).tolist(),
    "gamma": 0.75,
}


def test_example_3_8_through_the_json_entry_point():
    out = evaluate_grasp(EXAMPLE_3_8)
    assert out["dimension"] == out["d"] == 3  # d: the older name, kept
    assert out["n"] == 4 and out["rank_G"] == 3 and out["stable"]
    assert np.allclose(out["G"], [[-1, 0, 1, 0], [0, -1, 0, 1], [0, -1, 0, -1]])
    assert np.isclose(out["mu_t_minmax"], 0.5)
    assert np.isclose(out["pm"], 0.75 * 0.5 + 0.25 * out["mu_w_minmax"])
    assert out["force_closure"] and out["manipulable"]
    assert np.isclose(out["sigma_min_G"], np.sqrt(2)) and np.isclose(out["isotropy"], 1)


def test_planar_unit_task_reduces_to_the_min_max_measures():
    out = evaluate_grasp({**EXAMPLE_3_8, "task": "planar_unit"})
    assert out["task"] == "planar_unit"
    assert np.isclose(out["mu_w_task"], out["mu_w_minmax"])
    assert out["mu_t_task"] >= out["mu_t_minmax"] - 1e-12  # (3.1-4) is a lower bound
    assert np.isclose(out["pm"], out["pm_task"]) and out["gamma"] == 0.75
    # the cone task form with unit balls is epsilon of the unscaled wrenches; here the
    # torque scale (the largest contact distance) is 1, so the two coincide
    assert out["torque_scale"] == 1.0
    assert np.isclose(out["task_epsilon"], out["epsilon_l1"])


SPHERE = json.loads((ROOT / "docs/examples/sphere_three_fingers.json").read_text())
"""The spatial grasp of ``benchmarks/bench_evaluate.py``: 3 contacts x 8 edges, lift_and_place."""


@pytest.mark.parametrize("mu", [0.5, 0.15])
def test_hull_measures_equal_their_separate_computations(mu):
    """One shared hull for epsilon_l1, the hull volume and the cone task form gives what
    epsilon_l1, hull_volume and task_wrench_cone_scale give on their own (the cone form to
    1e-12), and epsilon_linf is the enumerated Minkowski sum's; with mu = 0.15 the grasp is
    not in force closure (the cone form's hull with the origin is built on its own)."""
    data = {**SPHERE, "mu": mu}
    out = evaluate_grasp(data)
    G = np.array(out["G"])
    F = primitive_contact_forces(3, "pcwf", mu, 0.0, 8)
    W = G @ F
    W_scaled = np.r_[np.ones(3), np.full(3, 1 / out["torque_scale"])][:, None] * W
    assert out["force_closure"] == (mu == 0.5)
    assert out["epsilon_l1"] == float(epsilon_l1(W_scaled))
    assert out["hull_volume"] == float(hull_volume(W_scaled))
    task = get_task(SPHERE["task"])
    alpha = task_wrench_cone_scale(W, task.wrench_shape(), task.wrench_centre(SPHERE["mass"]))
    if np.isfinite(alpha):
        assert out["task_epsilon"] == pytest.approx(1 / alpha, rel=1e-12)
        cost = np.linalg.norm(np.array(SPHERE["J_h"]).T @ F, axis=0).max()
        assert out["mu_w_task_cone"] == pytest.approx(1 / (alpha * cost), rel=1e-12)
    else:
        assert out["task_epsilon"] == 0 and out["mu_w_task_cone"] == 0
    per_contact = [W_scaled[:, 8 * i : 8 * i + 8] for i in range(3)]
    assert out["epsilon_linf"] == pytest.approx(minkowski_epsilon(per_contact), rel=1e-12)


def test_outputs_are_invariant_under_a_rigid_motion_of_the_object():
    data = sphere_grasp()
    base = evaluate_grasp(data)
    rng = np.random.default_rng(9)
    R, t = random_rotation(rng), rng.normal(size=3)
    moved = copy.deepcopy(data)
    for contact in moved["contacts"]:
        contact["point"] = (R @ contact["point"] + t).tolist()
        contact["normal"] = (R @ contact["normal"]).tolist()
        contact["tangent"] = (R @ contact["tangent"]).tolist()
    moved["center_of_mass"] = t.tolist()
    out = evaluate_grasp(moved)
    for key, value in base.items():
        if key != "G" and isinstance(value, float):
            assert np.isclose(out[key], value, rtol=1e-7, atol=1e-9), key
        elif key != "G":
            assert out[key] == value, key


def test_inward_and_outward_normals_agree():
    data = sphere_grasp()
    flipped = copy.deepcopy(data)
    flipped["normals"] = "inward"
    for contact in flipped["contacts"]:
        contact["normal"] = (-np.array(contact["normal"])).tolist()
    a, b = evaluate_grasp(data), evaluate_grasp(flipped)
    assert a == b


def test_task_with_gravity_needs_a_mass_and_uses_it():
    data = {**sphere_grasp(k=4), "task": "lift_and_place"}
    with pytest.raises(ValueError, match="mass"):
        evaluate_grasp(data)
    light, heavy = evaluate_grasp({**data, "mass": 0.1}), evaluate_grasp({**data, "mass": 5.0})
    assert light["gamma"] == get_task("lift_and_place").gamma
    assert heavy["mu_w_task"] < light["mu_w_task"]  # holding more weight costs more torque


def test_inline_task_and_frame_rotation():
    task = get_task("scribing").to_dict()
    data = {**sphere_grasp(k=4), "task": task}
    out = evaluate_grasp(data)
    assert out["task"] == "scribing" and out["mu_t_task"] > 0
    # a rotation of the task frame about the object equals the opposite rotation of the grasp
    R = random_rotation(np.random.default_rng(4))
    rotated = evaluate_grasp({**data, "task_frame_rotation": R.tolist()})
    moved = copy.deepcopy(data)
    for contact in moved["contacts"]:
        for key in ("point", "normal", "tangent"):
            contact[key] = (R.T @ contact[key]).tolist()
    back = evaluate_grasp(moved)
    for key in ("mu_t_task", "mu_w_task", "task_epsilon", "mu_w_task_cone"):
        assert np.isclose(rotated[key], back[key]), key


def test_soft_fingers_and_frictionless_contacts():
    data = sphere_grasp(k=2)
    data["contact_model"], data["mu_torsion"] = "soft", 0.01
    data["J_h"] = np.eye(8).tolist()
    assert evaluate_grasp({**data, "mu": 0.8})["n"] == 8
    data = sphere_grasp(k=4)
    data["contact_model"] = "frictionless"
    data["J_h"] = np.eye(4).tolist()
    out = evaluate_grasp(data)
    assert out["n"] == 4 and not out["force_closure"] and out["epsilon_l1"] == 0


def _without(data, key):
    return {k: v for k, v in data.items() if k != key}


def _contact(data, **changes):
    data = copy.deepcopy(data)
    data["contacts"][0].update(changes)
    return data


BASE = sphere_grasp()
BAD_INPUTS = [
    ({**BASE, "colour": "red"}, "input: unknown field 'colour'"),
    (_without(BASE, "contacts"), "missing required field 'contacts'"),
    (_without(BASE, "normals"), "missing required field 'normals'"),
    ({**BASE, "contacts": []}, "contacts: expected a non-empty list"),
    ({**BASE, "normals": "sideways"}, "normals: must be 'inward' or 'outward'"),
    (_contact(BASE, point=[0, 0]), r"contacts\[0\].point: expected shape \[3\]"),
    (_contact(BASE, point=[0, "a", 0]), r"contacts\[0\].point: expected numbers"),
    (_contact(BASE, point=[0, float("nan"), 0]), r"contacts\[0\].point: values must be finite"),
    (_contact(BASE, normal=[0, 0, 0]), r"contacts\[0\].normal: zero vector"),
    (_contact(BASE, tangent=[0, 0, 0]), r"contacts\[0\].tangent: zero vector"),
    (_contact(BASE, normal=[0, 0, 1], tangent=[0, 1, 1]), "perpendicular"),
    (_contact(BASE, force=1), r"contacts\[0\]: unknown field 'force'"),
    ({**BASE, "contacts": [1, 2]}, r"contacts\[0\]: expected an object"),
    ({**BASE, "mu": -0.5}, r"mu: must lie in \[0, 10\], got -0.5"),
    ({**BASE, "mu": 11.0}, r"mu: must lie in \[0, 10\], got 11.0"),
    ({**BASE, "mu_torsion": 2.0}, r"mu_torsion: must lie in \[0, 1\] m, got 2.0"),
    ({**BASE, "mu": "lots"}, "mu: expected a finite number"),
    ({**BASE, "mu_torsion": float("inf")}, "mu_torsion: expected a finite number"),
    ({**BASE, "contact_model": "glue"}, "allowed: 'frictionless', 'pcwf', 'soft'"),
    ({**BASE, "cone_edges": 2}, r"cone_edges: expected an integer in \[3, 256\]"),
    ({**BASE, "cone_edges": True}, r"cone_edges: expected an integer in \[3, 256\]"),
    ({**BASE, "cone_edges": 10**9}, r"cone_edges: expected an integer in \[3, 256\]"),
    ({**BASE, "planar": "yes"}, "planar: expected true or false"),
    ({**EXAMPLE_3_8, "contact_model": "soft"}, "'soft' has no planar form"),
    (_contact(EXAMPLE_3_8, tangent=[0, 1]), "planar contacts take no tangent"),
    ({**BASE, "J_h": np.eye(8).tolist()}, r"J_h: expected shape \[9, any\]"),
    ({**BASE, "J_h": [[1.0]] * 9 + [[2.0]]}, r"J_h: expected shape \[9, any\]"),
    ({**BASE, "J_h": np.zeros((9, 0)).tolist()}, "J_h"),
    ({**BASE, "task": "juggling"}, "juggling"),
    ({**BASE, "task": "planar_unit"}, "task: 'planar_unit' has dimension 3"),
    ({**BASE, "task": {"id": "x"}}, "task"),
    ({**BASE, "task": "scribing", "gamma": 1.5}, r"gamma: must lie in \[0, 1\]"),
    ({**BASE, "gamma": -1}, r"gamma: must lie in \[0, 1\]"),
    ({**BASE, "J_h": np.eye(9).tolist(), "gamma": 2}, r"gamma: must lie in \[0, 1\], got 2"),
    ({**BASE, "torque_scale": 0}, r"torque_scale: must lie in \[1e-06, 1000\] m"),
    ({**BASE, "torque_scale": 1e155}, r"torque_scale: must lie in \[1e-06, 1000\] m"),
    ({**BASE, "center_of_mass": [0, 0, 1e4]}, "center_of_mass: entries must be at most 1000 m"),
    (
        {**BASE, "J_h": (1e7 * np.eye(9)).tolist()},
        r"J_h: entries must be at most 1e\+06 in magnitude; entry \[0\]\[0\] is 1e\+07",
    ),
    ({**BASE, "center_of_mass": [0, 0]}, r"center_of_mass: expected shape \[3\]"),
    ({**BASE, "task": "lift_and_place", "mass": -1}, r"mass: must lie in \(0, 10000\] kg"),
    ({**BASE, "task": "lift_and_place", "mass": 1e6}, r"mass: must lie in \(0, 10000\] kg"),
    (
        {**BASE, "task": "scribing", "task_frame_rotation": np.diag([1, 1, -1.0]).tolist()},
        "task_frame_rotation: must be a rotation matrix",
    ),
    (
        {**BASE, "task": "scribing", "task_frame_rotation": np.eye(2).tolist()},
        r"task_frame_rotation: expected shape \[3, 3\]",
    ),
    (
        {**BASE, "task": {**get_task("scribing").to_dict(), "frame": "principal_axes"}},
        "task_frame_rotation: task 'scribing' is given in the principal axes",
    ),
    ([1, 2, 3], "input: expected an object"),
]


@pytest.mark.parametrize(("data", "message"), BAD_INPUTS)
def test_bad_input_names_the_field(data, message):
    with pytest.raises(ValueError, match=message):
        evaluate_grasp(data)


# ---- a hand posture instead of J_h ---------------------------------------------------------


@pytest.fixture(scope="module")
def box_plan():
    """A quick plan (stage 1 only) with uniform friction: no curvature narrowing, so every
    contact's mu_e is the plan's mu0 and the evaluation's single ``mu`` is the plan's."""
    options = PlanOptions(candidates=64, refine=0, time_budget=2, seed=0, curvature=False)
    result = plan("sample:box", "three-finger", "lift_and_place", options)
    assert result.found
    return result.to_dict()


def plan_evaluation(result: dict, q_by_name: bool = True) -> dict:
    """The plan's best grasp as the evaluation schema takes it, with its posture."""
    grasp = result["grasp"]
    return {
        "contacts": [{"point": c["point_O"], "normal": c["normal_O"]} for c in grasp["contacts"]],
        "normals": "outward",
        "contact_model": result["contact_model"],
        "mu": result["mu0"],
        "torque_scale": result["torque_scale"],
        "task": result["task"],
        "mass": result["mass"],
        # a mesh_at_com task: its axes are the mesh's, R_OM = R_MO^T
        "task_frame_rotation": np.asarray(result["X_MO"])[:3, :3].T.tolist(),
        "posture": {
            "hand": result["hand"],
            "q": grasp["joints"] if q_by_name else grasp["q"],
            "X_PO": grasp["X_PO"],
        },
    }


@pytest.mark.parametrize("q_by_name", [True, False], ids=["q_by_name", "q_list"])
def test_posture_of_a_plan_gives_the_plans_J_h_and_PM(box_plan, q_by_name):
    grasp = box_plan["grasp"]
    assert {c["mu_e"] for c in grasp["contacts"]} == {box_plan["mu0"]}
    out = evaluate_grasp(plan_evaluation(box_plan, q_by_name))
    measures = grasp["measures"]
    assert np.allclose(out["J_h"], grasp["J_h"], rtol=0, atol=1e-9)
    assert np.allclose(out["G"], grasp["G"], rtol=0, atol=1e-12)
    assert out["pm"] == pytest.approx(grasp["pm"], rel=1e-6, abs=1e-9)
    for key in ("mu_t_task", "mu_w_task", "mu_t_minmax", "mu_w_minmax", "isotropy"):
        assert out[key] == pytest.approx(measures[key], rel=1e-6, abs=1e-12), key
    # same torque scale (given), same cones (mu0, 8 edges): the same epsilon and LP margin
    assert out["epsilon_l1"] == pytest.approx(measures["epsilon_l1"], rel=1e-6)
    assert out["force_closure"] and out["force_closure_margin"] == pytest.approx(
        measures["force_closure_margin"], rel=1e-6
    )
    # the posture touches the contacts: the plan's own IK residual, computed apart
    size = box_plan["torque_scale"]  # the object's largest distance from its centre of mass
    assert out["tip_residual"] < 1e-6 * size
    assert out["tip_residual"] == pytest.approx(measures["ik_residual"], abs=1e-12)
    assert out["joint_limit_violation"] == 0.0


def test_docs_posture_example_touches_its_contacts():
    out = evaluate_grasp(BOX_POSTURE)
    assert out["tip_residual"] < 1e-7 and out["joint_limit_violation"] == 0.0
    assert out["force_closure"] and out["manipulable"] and out["task"] == "lift_and_place"
    with_J_h = {k: v for k, v in BOX_POSTURE.items() if k != "posture"} | {"J_h": out["J_h"]}
    assert evaluate_grasp(with_J_h)["pm"] == out["pm"]


def fingertip_motion(hand, q, p_P, h=1e-6):
    """By central differences of forward kinematics (2.2-5) only: for each finger, the
    velocity (3, m) and angular velocity (3, m) in the palm of the fingertip-fixed point at
    p_P[i] (k, 3), per unit rate of each joint."""
    X = forward_kinematics(hand, q)
    r_T = np.einsum("kji,kj->ki", X[:, :3, :3], p_P - X[:, :3, 3])  # the point in T, fixed
    v = np.zeros((len(hand.fingers), 3, hand.dof))
    w = np.zeros_like(v)
    for j in range(hand.dof):
        step = np.eye(hand.dof)[j] * h
        Xp, Xm = forward_kinematics(hand, q + step), forward_kinematics(hand, q - step)
        points = [np.einsum("kij,kj->ki", Y[:, :3, :3], r_T) + Y[:, :3, 3] for Y in (Xp, Xm)]
        v[:, :, j] = (points[0] - points[1]) / (2 * h)
        S = (Xp[:, :3, :3] - Xm[:, :3, :3]) / (2 * h) @ np.swapaxes(X[:, :3, :3], 1, 2)
        w[:, :, j] = np.stack([S[:, 2, 1], S[:, 0, 2], S[:, 1, 0]], axis=-1)
    return v, w


@pytest.mark.parametrize(
    ("hand_name", "model"),
    [("three-finger", "pcwf"), ("three-finger", "soft"), ("four-finger", "frictionless")],
)
def test_posture_J_h_is_the_fingertip_velocity_in_the_contact_frames(hand_name, model):
    r"""Rows of contact i = B_i^T (R_PC^T v, R_PC^T omega) (2.2-10): the velocity of the
    fingertip-fixed point at the contact (pcwf: normal, tangent x, tangent y) and, for soft
    fingers, the spin about the normal. Any posture: the contacts need not be on the tips."""
    rng = np.random.default_rng(11)
    hand = load_hand(hand_name)
    k = len(hand.fingers)
    lower, upper = joint_limits(hand)
    q = rng.uniform(lower, upper)
    X_PO = np.eye(4)
    X_PO[:3, :3], X_PO[:3, 3] = random_rotation(rng), rng.normal(scale=0.05, size=3)
    points = rng.normal(scale=0.04, size=(k, 3))
    normals = rng.normal(size=(k, 3))
    tangents = np.cross(normals, rng.normal(size=(k, 3)))
    data = {
        "contacts": [
            {"point": p.tolist(), "normal": n.tolist(), "tangent": t.tolist()}
            for p, n, t in zip(points, normals, tangents, strict=True)
        ],
        "normals": "outward",
        "contact_model": model,
        "posture": {"hand": hand_name, "q": q.tolist(), "X_PO": X_PO.tolist()},
    }
    J_h = np.array(evaluate_grasp(data)["J_h"])
    R_PC = X_PO[:3, :3] @ contact_frames(normals, tangents, inward=False)
    v, w = fingertip_motion(hand, q, points @ X_PO[:3, :3].T + X_PO[:3, 3])
    B_T = wrench_basis(model).T
    n_i = B_T.shape[0]
    assert J_h.shape == (k * n_i, hand.dof)
    for i in range(k):
        twist_C = np.concatenate([R_PC[i].T @ v[i], R_PC[i].T @ w[i]])
        assert np.allclose(J_h[i * n_i : (i + 1) * n_i], B_T @ twist_C, rtol=0, atol=1e-8)


def test_planar_posture_of_example_3_8():
    """The planar hand at the Example 3-8 posture (theta11 = 30 deg): J_h is minus the
    paper's (3.1-8)-(3.1-10) (its contact frames, tests/test_kinematics.py), the PM the same;
    the point fingertips touch the contacts; a 4x4 pose in the plane gives the same."""
    theta11 = np.radians(30.0)
    q = np.stack(finger_angles(theta11), axis=-1).tolist()
    X_PO = [[1, 0, 0], [0, 1, 2 * np.sin(theta11)], [0, 0, 1]]
    data = _without(EXAMPLE_3_8, "J_h") | {
        "posture": {"hand": "planar-two-finger", "q": q, "X_PO": X_PO}
    }
    out = evaluate_grasp(data)
    assert np.allclose(out["J_h"], -example_3_8_hand_jacobian(theta11), atol=1e-14)
    assert out["pm"] == pytest.approx(evaluate_grasp(EXAMPLE_3_8)["pm"], rel=1e-12)
    assert out["tip_residual"] < 1e-12 and out["joint_limit_violation"] == 0.0
    X4 = np.eye(4)
    X4[1, 3] = 2 * np.sin(theta11)
    data["posture"]["X_PO"] = X4.tolist()
    assert np.allclose(evaluate_grasp(data)["J_h"], out["J_h"], atol=1e-15)


def test_posture_reports_limits_and_residuals_without_refusing():
    data = copy.deepcopy(BOX_POSTURE)
    hand = load_hand("three-finger")
    _, upper = joint_limits(hand)
    data["posture"]["q"]["thumb_2"] = upper[hand.joint_names.index("thumb_2")] + 0.25
    data["posture"]["q"]["finger1_1"] = -3.0  # its limit is -1.5708: 1.4292 beyond it
    out = evaluate_grasp(data)
    assert out["joint_limit_violation"] == pytest.approx(3.0 - 1.5708)
    moved = copy.deepcopy(BOX_POSTURE)
    moved["posture"]["X_PO"][0][3] += 0.01  # the object 1 cm off the fingertips
    assert evaluate_grasp(moved)["tip_residual"] == pytest.approx(0.01, rel=1e-5)


def test_inline_hand_and_hand_object_equal_the_built_in_hand():
    built_in = evaluate_grasp(BOX_POSTURE)["J_h"]
    hand = load_hand("three-finger")
    for spec in (hand_to_dict(hand), hand):
        data = copy.deepcopy(BOX_POSTURE)
        data["posture"]["hand"] = spec
        assert evaluate_grasp(data)["J_h"] == built_in


def _posture(**changes):
    data = copy.deepcopy(BOX_POSTURE)
    data["posture"].update(changes)
    return data


def _q(**changes):
    return _posture(q={**BOX_POSTURE["posture"]["q"], **changes})


def _X(i, j, value, base=None):
    X = copy.deepcopy(base or BOX_POSTURE["posture"]["X_PO"])
    X[i][j] = value
    return _posture(X_PO=X)


NINE = [0.1] * 9
BAD_POSTURES = [
    (BOX_POSTURE | {"J_h": np.eye(9).tolist()}, "posture: give either posture or J_h, not both"),
    (BOX_POSTURE | {"posture": [1]}, "posture: expected an object"),
    (_posture(colour="red"), "posture: unknown field 'colour'; allowed: X_PO, hand, q"),
    (_without(BOX_POSTURE, "posture") | {"posture": {"hand": "three-finger", "q": NINE}},
     "posture: missing required field 'X_PO'"),
    (_posture(hand="six-finger"), "posture.hand: six-finger: not a built-in hand"),
    (_posture(hand=3), "posture.hand: expected a hand's name"),
    (_posture(hand={"name": "x", "fingers": []}), "posture.hand: fingers: must not be empty"),
    (_posture(hand="planar-two-finger"),
     "posture.hand: the hand 'planar-two-finger' is planar, the grasp is spatial"),
    (BOX_POSTURE | {"contacts": BOX_POSTURE["contacts"][:2]},
     "posture: the hand 'three-finger' has 3 fingers, got 2 contacts"),
    (_posture(hand="four-finger", q=[0.1] * 12),
     "posture: the hand 'four-finger' has 4 fingers, got 3 contacts"),
    (_posture(q=[0.1] * 8), "posture.q: expected 9 values in the order finger1_1"),
    (_q(wrist=0.0), "posture.q: unknown joint 'wrist' for hand 'three-finger'"),
    (_posture(q={"finger1_1": 0.0}), "posture.q: missing joint 'finger1_2'"),
    (_q(thumb_1="a"), "posture.q: thumb_1: expected a number"),
    (_q(thumb_1=True), "posture.q: thumb_1: expected a number"),
    (_q(thumb_1=float("nan")), "posture.q: joint values must be finite"),
    (_posture(q="open"), "posture.q: expected a mapping joint name -> value or a list"),
    (_posture(X_PO=np.eye(3).tolist()), r"posture.X_PO: expected shape \[4, 4\], got \[3, 3\]"),
    (_posture(X_PO=[[1, 0, 0, 0], [0, 1, 0]]), "posture.X_PO: expected numbers"),
    (_X(0, 3, float("inf")), "posture.X_PO: values must be finite"),
    (_X(0, 0, 2.0), r"posture.X_PO: the block X_PO\[:3, :3\] must be a rotation matrix"),
    (_posture(X_PO=np.diag([1, 1, -1.0, 1]).tolist()), "must be a rotation matrix"),
    (_X(3, 0, 1.0), r"posture.X_PO: the last row must be \[0, 0, 0, 1\]"),
]  # fmt: skip
PLANAR_POSTURE = {"hand": "planar-two-finger", "q": [0.5, 2.0, 2.6, 2.0]}
BAD_POSTURES += [
    (EXAMPLE_3_8 | {"posture": PLANAR_POSTURE | {"X_PO": np.eye(3).tolist()}},
     "posture: give either posture or J_h, not both"),
    (_without(EXAMPLE_3_8, "J_h") | {"posture": PLANAR_POSTURE | {"X_PO": np.eye(2).tolist()}},
     r"posture.X_PO: expected shape \[4, 4\] or \[3, 3\] \(SE\(2\)\), got \[2, 2\]"),
    (_without(EXAMPLE_3_8, "J_h")
     | {"posture": PLANAR_POSTURE | {"X_PO": np.diag([1, -1, -1, 1.0]).tolist()}},
     "posture.X_PO: a planar hand's object pose must be a motion in the x-y plane"),
    (_without(EXAMPLE_3_8, "J_h")
     | {"posture": PLANAR_POSTURE | {"hand": "three-finger", "X_PO": np.eye(4).tolist()}},
     "posture.hand: the hand 'three-finger' is spatial, the grasp is planar"),
]  # fmt: skip


@pytest.mark.parametrize(("data", "message"), BAD_POSTURES)
def test_bad_posture_names_the_field(data, message):
    with pytest.raises(ValueError, match=message):
        evaluate_grasp(data)


# ---- the command line ------------------------------------------------------------------


def test_cli_evaluate_file_and_stdin(tmp_path, capsys, monkeypatch):
    path = tmp_path / "grasp.json"
    path.write_text(json.dumps(EXAMPLE_3_8))
    assert main(["evaluate", str(path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.isclose(out["mu_t_minmax"], 0.5) and "G" not in out
    monkeypatch.setattr("sys.stdin", __import__("io").StringIO(json.dumps(EXAMPLE_3_8)))
    assert main(["evaluate", "-", "--with-matrices"]) == 0
    assert "G" in json.loads(capsys.readouterr().out)


def test_cli_evaluate_posture_file(capsys):
    path = ROOT / "docs/examples/posture_three_finger.json"
    assert main(["evaluate", str(path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["pm"] == pytest.approx(evaluate_grasp(BOX_POSTURE)["pm"], rel=1e-12)
    assert "J_h" not in out and out["tip_residual"] < 1e-7
    assert main(["evaluate", str(path), "--with-matrices"]) == 0
    assert np.shape(json.loads(capsys.readouterr().out)["J_h"]) == (9, 9)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "cannot read"),
        ("{not json", "invalid JSON at line 1 column 2"),
        (json.dumps({**EXAMPLE_3_8, "mu": -1}), "mu: must lie in [0, 10]"),
    ],
)
def test_cli_errors_are_one_line_and_exit_2(tmp_path, capsys, content, message):
    path = tmp_path / "grasp.json"
    if content is not None:
        path.write_text(content)
    assert main(["evaluate", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("grasp-planner: error:")


def test_cli_reproduce_and_tasks(capsys, tmp_path):
    assert main(["reproduce", "figure-11", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["grid_argmax_deg"] == {"mu_t": 30.0, "pm_0.5": 18.0, "pm_0.75": 24.0}
    assert main(["reproduce", "figure-11", "--plot", str(tmp_path / "f.png")]) == 0
    text = capsys.readouterr().out
    assert "grid  30.0 deg" in text and (tmp_path / "f.png").exists()
    assert main(["reproduce", "figure-5"]) == 0
    assert json.loads(capsys.readouterr().out)["manipulable"] is False
    assert main(["tasks", "list"]) == 0
    assert "peg_in_hole" in capsys.readouterr().out
    assert main(["tasks", "show", "scribing"]) == 0
    assert json.loads(capsys.readouterr().out)["id"] == "scribing"
    assert main(["tasks", "show"]) == 2
    assert main(["tasks", "show", "nope"]) == 2


def test_console_script_runs_as_a_module():
    result = subprocess.run(
        [sys.executable, "-m", "planner.cli", "evaluate", "-"],
        input="[]",
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2 and "input: expected an object" in result.stderr
