"""Grasps with some of the fingers (issue 13): a hand restricted to some fingers
(``planner.hands.subset``) and the ``fingers`` plan option.

Truths checked: the active fingers' forward kinematics and joint frames are the full hand's;
the idle fingers' capsules, shapes, fingertips and visuals sit where the full hand's forward
kinematics puts them (1e-12); a coupling whose leader is idle becomes a constant (the joint
frame unchanged), one whose follower is idle and leader active is refused; ``fingers="all"``
(and every finger named) gives the plan of before, to the bit; a subset plan verified in
MuJoCo holds the idle joints at their values (vendor and generated scenes are both built
by ``planner.physics.scene``, from the full hand); its exports name the idle joints at their
values and ``evaluate`` of its JSON gives its measures; unknown finger names and too few
fingers are refused naming the allowed values; a subset hand written as a description
(``hand_to_dict``, through JSON) and read back keeps its active fingers, its idle joints and
their values, its constant couplings, its full hand and its idle geometry; "auto" returns
the full hand's plan when it finds one; and (slow) the Allegro hand, which finds nothing
with four fingers on a few YCB objects, finds grasps with thumb, index and middle that start
without penetration.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from planner.errors import HandError, InputError
from planner.evaluate import evaluate_grasp, plan_evaluation_input
from planner.export import joint_state, moveit_grasp
from planner.hands.description import hand_from_dict, load_hand
from planner.hands.description_writer import hand_to_dict
from planner.hands.ik_solver import joint_limits
from planner.hands.kinematics import forward_kinematics, joint_frames
from planner.hands.model import Shape
from planner.hands.subset import (
    full_joint_values,
    idle_posture,
    min_fingers,
    parse_fingers,
    subset_hand,
    subsets,
    thumb_of,
)
from planner.physics.scene import build_scene
from planner.plan import PlanOptions, plan
from planner.serialize import jsonable
from tests.test_cross_coupling import CROSS
from tests.test_plan_evaluate import assert_plan_measures

ACTIVE = ("index", "middle", "thumb")


@pytest.fixture(scope="module")
def four():
    """The built-in four-finger hand with a box on the ring finger's second link (so that a
    shape, not only capsules, goes idle)."""
    hand = load_hand("four-finger")
    box = Shape(1, "box", np.eye(4), np.array([0.01, 0.008, 0.02]), name="ring_box")
    box.pose[:3, 3] = [0.0, 0.004, 0.02]
    fingers = tuple(replace(f, shapes=(box,)) if f.name == "ring" else f for f in hand.fingers)
    return replace(hand, fingers=fingers)


@pytest.fixture(scope="module")
def box_plan():
    options = PlanOptions(
        fingers=",".join(ACTIVE), verify="dexgraspbench", candidates=64, time_budget=600
    )
    return plan("sample:box", "four-finger", "lift_and_place", options)


def _points(X, p):
    return X[:3, :3] @ np.asarray(p, float) + X[:3, 3]


def test_the_active_fingers_move_as_in_the_full_hand(four, rng):
    sub = subset_hand(four, ACTIVE)
    assert [f.name for f in sub.fingers] == list(ACTIVE) and sub.base is four
    assert sub.dof == 12 and [n for n, _ in sub.idle_joints] == [f"ring_{i}" for i in range(4)]
    lo, hi = joint_limits(sub)
    q = lo + (hi - lo) * rng.random((5, sub.dof))
    full = full_joint_values(sub, q)
    keep = [0, 1, 3]  # index, middle, thumb among index, middle, ring, thumb
    np.testing.assert_array_equal(
        forward_kinematics(sub, q), forward_kinematics(four, full)[:, keep]
    )
    for a, b in zip(joint_frames(sub, q), [joint_frames(four, full)[i] for i in keep], strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_idle_finger_sits_where_the_full_hand_puts_it(four):
    sub = subset_hand(four, ACTIVE)
    q_full = full_joint_values(sub, np.zeros(sub.dof))
    ring = four.fingers[2]
    frames = joint_frames(four, q_full)[2]
    tip = forward_kinematics(four, q_full)[2]
    new_capsules = sub.palm_capsules[len(four.palm_capsules) :]
    assert len(new_capsules) == len(ring.capsules) + 1  # the links, then the fingertip sphere
    for capsule, original in zip(new_capsules, ring.capsules, strict=False):
        X = frames[original.joint]
        assert capsule.joint == -1 and capsule.radius == original.radius
        np.testing.assert_allclose(capsule.a, _points(X, original.a), rtol=0, atol=1e-12)
        np.testing.assert_allclose(capsule.b, _points(X, original.b), rtol=0, atol=1e-12)
    sphere = new_capsules[-1]
    np.testing.assert_allclose(sphere.a, tip[:3, 3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sphere.b, tip[:3, 3], rtol=0, atol=1e-12)
    assert sphere.radius == ring.fingertip.radius
    (box,) = sub.palm_shapes[len(four.palm_shapes) :]
    np.testing.assert_allclose(box.pose, frames[1] @ ring.shapes[0].pose, rtol=0, atol=1e-12)
    assert box.joint == -1 and box.kind == "box" and box.name == "ring/ring_box"
    np.testing.assert_array_equal(box.size, ring.shapes[0].size)
    # the straight idle posture: each joint at its value nearest 0
    np.testing.assert_array_equal([v for _, v in sub.idle_joints], [0.0, 0.0, 0.0, 0.0])
    straight = zip(four.joint_names, idle_posture(four, "straight"), strict=True)
    assert dict(sub.idle_joints) == {n: v for n, v in straight if n.startswith("ring")}


def test_a_coupling_whose_leader_is_idle_becomes_a_constant(rng):
    hand = hand_from_dict(CROSS)  # b2 = -0.6 a1 + 0.2 follows finger a
    sub = subset_hand(hand, ["b"], {"a1": 0.4, "a2": -0.3})
    assert sub.joint_names == ["b1"] and sub.idle_joints == (("a1", 0.4), ("a2", -0.3))
    b2 = sub.fingers[0].joints[1]
    assert b2.type == "fixed" and dict(sub.idle_coupled) == {"b2": pytest.approx(-0.6 * 0.4 + 0.2)}
    q = rng.uniform(-1, 1, (6, 1))
    full = full_joint_values(sub, q)
    np.testing.assert_allclose(
        forward_kinematics(sub, q), forward_kinematics(hand, full)[:, 1:], rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(
        joint_frames(sub, q)[0], joint_frames(hand, full)[1], rtol=0, atol=1e-12
    )
    scene = build_scene(sub)  # the full hand, a held still, b2 held to it by its equality
    scene.set_posture(np.array([0.3]))
    qpos = scene.data.qpos
    assert qpos[scene.qpos_idle].tolist() == [0.4, -0.3]
    with pytest.raises(InputError, match="'b' cannot be idle while 'a' is active: its joint 'b2'"):
        subset_hand(hand, ["a"])


def _through_json(hand):
    return hand_from_dict(json.loads(json.dumps(jsonable(hand_to_dict(hand)))))


def _assert_same_geometry(a, b):
    assert len(a.palm_capsules) == len(b.palm_capsules)
    for x, y in zip(a.palm_capsules, b.palm_capsules, strict=True):
        assert x.joint == y.joint and x.radius == pytest.approx(y.radius, abs=1e-12)
        np.testing.assert_allclose(x.a, y.a, rtol=0, atol=1e-12)
        np.testing.assert_allclose(x.b, y.b, rtol=0, atol=1e-12)
    assert [s.name for s in a.palm_shapes] == [s.name for s in b.palm_shapes]
    for x, y in zip(a.palm_shapes, b.palm_shapes, strict=True):
        np.testing.assert_allclose(x.pose, y.pose, rtol=0, atol=1e-12)
        np.testing.assert_allclose(x.size, y.size, rtol=0, atol=1e-12)


def test_a_subset_hand_survives_its_description(four, rng):
    lo, hi = joint_limits(four)
    ring = [c for c, n in enumerate(four.joint_names) if n.startswith("ring")]
    posture = {four.joint_names[c]: float(lo[c] + 0.3 * (hi[c] - lo[c])) for c in ring}
    assert any(v != 0.0 for v in posture.values())  # not the straight posture by accident
    sub = subset_hand(four, ACTIVE, posture)
    data = hand_to_dict(sub)
    assert data["subset"] == {"fingers": list(ACTIVE), "idle_joints": posture}
    again = _through_json(sub)
    assert [f.name for f in again.fingers] == list(ACTIVE) and again.joint_names == sub.joint_names
    assert again.idle_joints == sub.idle_joints and dict(again.idle_joints) == posture
    assert again.base is not None and again.base.joint_names == four.joint_names
    assert again.description == sub.description
    _assert_same_geometry(again, sub)
    sub_lo, sub_hi = joint_limits(sub)
    q = sub_lo + (sub_hi - sub_lo) * rng.random((4, sub.dof))
    np.testing.assert_allclose(full_joint_values(again, q), full_joint_values(sub, q), atol=1e-12)
    np.testing.assert_allclose(
        forward_kinematics(again, q), forward_kinematics(sub, q), rtol=0, atol=1e-12
    )
    scene = build_scene(again)  # MuJoCo holds the idle joints at the written values
    assert len(scene.idle_actuators) == 4
    scene.set_posture(q[0])
    np.testing.assert_allclose(
        scene.data.qpos[scene.qpos_idle], [posture[f"ring_{i}"] for i in range(4)]
    )
    assert hand_to_dict(again) == json.loads(json.dumps(jsonable(data)))  # written alike again
    assert "subset" not in hand_to_dict(four)


def test_a_subset_hands_constant_coupling_survives_its_description():
    hand = hand_from_dict(CROSS)  # b2 = -0.6 a1 + 0.2 follows finger a
    sub = subset_hand(hand, ["b"], {"a1": 0.4, "a2": -0.3})
    again = _through_json(sub)
    assert again.idle_joints == (("a1", 0.4), ("a2", -0.3))
    assert dict(again.idle_coupled) == pytest.approx(dict(sub.idle_coupled))
    assert again.fingers[0].joints[1].type == "fixed"
    _assert_same_geometry(again, sub)


def test_a_bad_subset_field_names_the_field(four):
    data = hand_to_dict(subset_hand(four, ACTIVE))
    bad = json.loads(json.dumps(jsonable(data)))
    bad["subset"]["fingers"] = ["index", "pinky", "thumb"]
    with pytest.raises(HandError, match=r"<dict>: subset: fingers: .*got index, pinky, thumb"):
        hand_from_dict(bad)
    bad = json.loads(json.dumps(jsonable(data)))
    del bad["subset"]["idle_joints"]["ring_2"]
    with pytest.raises(
        HandError, match=r"subset: idle: expected a value for each .*missing: ring_2"
    ):
        hand_from_dict(bad)
    bad["subset"]["idle_joints"] = [0.0]
    with pytest.raises(HandError, match=r"subset.idle_joints: must be a mapping, got a list"):
        hand_from_dict(bad)
    bad["subset"] = {"fingers": list(ACTIVE)}
    with pytest.raises(HandError, match=r"subset.idle_joints: missing"):
        hand_from_dict(bad)


def test_fingers_option_values_are_checked(four):
    assert parse_fingers(four, "all", "pcwf") == "all"
    assert parse_fingers(four, "thumb, index,middle", "pcwf") == ACTIVE  # the hand's order
    with pytest.raises(InputError, match=r"no finger 'pinky'; allowed: 'all', 'auto' or .*index"):
        parse_fingers(four, "index,pinky,thumb", "pcwf")
    with pytest.raises(InputError, match="needs at least 3; allowed"):
        parse_fingers(four, "index,thumb", "pcwf")
    assert parse_fingers(four, "index,thumb", "soft") == ("index", "thumb")
    assert min_fingers("pcwf") == 3 and min_fingers("soft") == 2 and min_fingers("pcwf", True) == 2
    with pytest.raises(InputError, match="fingers: hand 'four-finger' has no finger 'pinky'"):
        plan("sample:box", "four-finger", None, PlanOptions(fingers="pinky,index,thumb"))
    with pytest.raises(InputError, match="needs at least 3"):
        plan("sample:box", "four-finger", None, PlanOptions(fingers="index,thumb"))


def test_auto_tries_the_thumbs_subsets_first(four):
    assert thumb_of(four) == 3
    assert subsets(four, "pcwf") == [
        ("index", "middle", "thumb"),
        ("index", "ring", "thumb"),
        ("middle", "ring", "thumb"),
        ("index", "middle", "ring"),
    ]
    assert len(subsets(four, "soft")) == 4 + 6


@pytest.mark.slow  # about 10 s: the README's suite stays near five minutes
def test_all_is_the_plan_of_before_and_auto_keeps_a_full_hand_grasp():
    options = PlanOptions(candidates=64, refine=0, time_budget=600, pool_size=256)
    assert options.fingers == "all"  # the default
    before = plan("sample:box", "four-finger", "lift_and_place", options)
    auto = plan("sample:box", "four-finger", "lift_and_place", replace(options, fingers="auto"))
    named = replace(options, fingers="index,middle,ring,thumb")
    every = plan("sample:box", "four-finger", "lift_and_place", named)
    first = before.to_dict()
    first.pop("timings")
    assert not before.budget_exhausted and first["fingers"] == ["index", "middle", "ring", "thumb"]
    assert first["idle_joints"] == {} and first["fingers_tried"] == []
    for other in (auto, every):
        d = other.to_dict()
        d.pop("timings")
        assert d.pop("fingers_tried") in (
            [],
            [{"fingers": ["index", "middle", "ring", "thumb"], "found": True, "reason": None}],
        )
        expected = {k: v for k, v in first.items() if k != "fingers_tried"}
        assert json.dumps(d) == json.dumps(expected)


def test_a_subset_plan_holds_its_idle_joints_in_mujoco(box_plan):
    assert box_plan.found, box_plan.reason
    d = json.loads(json.dumps(jsonable(box_plan.to_dict())))
    assert d["fingers"] == list(ACTIVE) and d["idle_fingers"] == ["ring"]
    assert d["idle_joints"] == {f"ring_{i}": 0.0 for i in range(4)}
    assert [c["finger"] for c in d["grasp"]["contacts"]] == list(ACTIVE)
    verdict = d["grasp"]["taking"]["verification"]
    # the idle joints stay within about a degree of their values through closing and every
    # disturbance: their servos hold them while the object (which turns by up to 8 degrees
    # here) or a neighbouring finger leans on the idle finger
    assert verdict["success"] and verdict["idle_deviation"] < 0.02
    hand = box_plan.hand_model
    scene = build_scene(hand)
    assert scene.model.nu == 16 and len(scene.idle_actuators) == 4
    scene.set_posture(box_plan.grasp.q)
    np.testing.assert_array_equal(scene.data.qpos[scene.qpos_idle], [0.0] * 4)
    np.testing.assert_array_equal(scene.data.ctrl[scene.idle_actuators], [0.0] * 4)
    np.testing.assert_array_equal(scene.data.qpos[scene.qpos_hand], box_plan.grasp.q)


def test_a_subset_plans_exports_and_evaluation(box_plan):
    d = json.loads(json.dumps(jsonable(box_plan.to_dict())))
    state = joint_state(d)
    assert (
        state["name"][-4:] == [f"ring_{i}" for i in range(4)]
        and state["position"][-4:] == [0.0] * 4
    )
    assert state["name"][:12] == box_plan.joint_names
    grasp = moveit_grasp(d)
    for posture in ("pre_grasp_posture", "grasp_posture"):
        names = grasp[posture]["joint_names"]
        assert names[-4:] == [f"ring_{i}" for i in range(4)] and len(names) == 16
        assert grasp[posture]["points"][0]["positions"][-4:] == [0.0] * 4
    for top in range(len(d["top"])):
        out = evaluate_grasp(plan_evaluation_input(d, top))
        assert_plan_measures(out, d["top"][top])


@pytest.mark.slow
@pytest.mark.parametrize("ycb_id", ["002_master_chef_can"])
def test_allegro_with_three_fingers_finds_a_grasp_that_holds(ycb_id):
    """Thumb, index and middle of the Allegro hand (the ring finger idle) find a grasp that
    holds under DexGraspBench with the idle finger held, and starts less than 1 mm deep.
    (The full hand found none on the chef can, all four stage-1 rounds, until stage 1 kept
    the other fingers' points apart on dense pools, 2026-12-22: now it finds one, so this
    test no longer asks it not to.)"""
    from planner.geometry.ycb import fetch_ycb
    from planner.hands.catalogue import vendor_hand
    from planner.hands.vendor import fetch_vendor_models
    from planner.physics.penetrations import penetrations

    fetch_ycb()
    fetch_vendor_models()  # into the same cache as the YCB meshes (at once when fetched)
    hand = vendor_hand("allegro")
    options = PlanOptions(
        time_budget=600,
        refine=0,
        candidates=128,
        fingers="ff_tip,mf_tip,th_tip",
        verify="dexgraspbench",
    )
    sub = plan(f"ycb:{ycb_id}", hand, "lift_and_place", options)
    assert sub.found, sub.reason
    assert sub.to_dict()["idle_fingers"] == ["rf_tip"]
    g = sub.grasp
    assert g.measures["link_clearance"] >= 0 and g.measures["tip_clearance"] >= -5e-4
    verdict = g.taking["verification"]
    assert verdict["success"] and verdict["idle_deviation"] < 1e-2
    from planner.physics.decompose import convex_pieces

    scene = build_scene(sub.hand_model, convex_pieces(sub.object_model.mesh_O), g.X_PO)
    p = penetrations(scene, g.q, g.X_PO)
    assert p.self_depth <= 5e-4


def test_the_scene_draws_the_idle_finger(four):
    """The GLB's collision geometry of a subset hand includes the idle finger (as part of the
    palm node): its fingertip sphere is drawn where the full hand's forward kinematics puts
    the ring fingertip, and every ring link capsule's axis end is covered."""
    import trimesh

    from planner.render.scene import grasp_scene

    sub = subset_hand(four, ACTIVE)
    lo, hi = joint_limits(sub)
    q = 0.5 * (lo + hi)
    X_PO = np.eye(4)
    X_PO[2, 3] = 0.4  # the object out of the way
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    scene = grasp_scene(box, sub, q, X_PO, np.zeros((3, 3)), np.tile([0, 0, 1.0], (3, 1)), 0.5)
    transform, geometry = scene.graph["palm"]
    palm = trimesh.transform_points(scene.geometry[geometry].vertices, transform)
    full_q = full_joint_values(sub, q)
    X_OP = np.linalg.inv(X_PO)
    ring_tip = _points(X_OP, forward_kinematics(four, full_q)[2, :3, 3])
    radius = four.fingers[2].fingertip.radius
    distance = np.linalg.norm(palm - ring_tip, axis=1)
    assert np.any(np.abs(distance - radius) < 1e-4)  # the fingertip sphere's surface
    for capsule in four.fingers[2].capsules:
        end = _points(X_OP, _points(joint_frames(four, full_q)[2][capsule.joint], capsule.b))
        assert np.linalg.norm(palm - end, axis=1).min() <= capsule.radius + 1e-3
