"""Branch joints (links off a finger's chain: the second crank of a four-bar linkage), the
Robotiq 2F-85 built on them, and the surface samples of mesh links."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from planner.hands.collision import link_clearances, piece_names
from planner.hands.description import HandError, hand_from_dict
from planner.hands.description_writer import hand_to_dict
from planner.hands.kinematics import coupled_values, forward_kinematics, joint_frames
from planner.hands.model import CouplingError, Finger, Fingertip, Hand, Joint, Mimic, Shape
from planner.hands.shapes import covering_radius, shape_surface_points
from planner.physics.hand_mjcf import hand_mjcf
from planner.transforms import rotation_about, se3
from tests.test_hand_import import (
    FK_TOL,
    imported_frames,
    max_frame_error,
    mujoco_frames,
    random_q,
    vendor_hand,
    vendor_models,  # noqa: F401 (a fixture)
)

Z = np.array([0.0, 0.0, 1.0])


def _crank_finger(**changes) -> Finger:
    """A planar four-bar-like finger: a revolute crank at the palm, a follower turning back by
    the same angle (the pad keeps its orientation) and a branch crank 2 cm away whose joint
    follows the first with multiplier 1, carrying a box."""
    joints = (
        Joint("crank", "revolute", se3(np.eye(3), [0.0, 0.0, 0.0]), Z, -1.0, 1.0),
        Joint("follower", "revolute", se3(np.eye(3), [0.05, 0.0, 0.0]), Z, -1.0, 1.0,
              mimic=Mimic("crank", -1.0, 0.0)),
    )  # fmt: skip
    branches = (
        Joint("second", "revolute", se3(np.eye(3), [0.0, 0.02, 0.0]), Z, -1.0, 1.0,
              mimic=Mimic("crank", 1.0, 0.0), parent=-1),
        Joint("second_end", "fixed", se3(np.eye(3), [0.05, 0.0, 0.0]), Z, parent=2),
    )  # fmt: skip
    box = Shape(3, "box", se3(np.eye(3), [0.0, 0.0, 0.0]), np.array([0.005, 0.005, 0.005]))
    fields = dict(
        name="f",
        joints=joints,
        tip=se3(np.eye(3), [0.0, 0.01, 0.0]),
        fingertip=Fingertip("sphere", 0.005, 0.002),
        shapes=(box,),
        branches=branches,
    )
    return Finger(**{**fields, **changes})


def _crank_hand() -> Hand:
    return Hand("crank", (_crank_finger(),))


def test_a_branch_frame_is_its_parent_frame_moved_by_its_coupled_joint():
    """Closed form: the branch crank's frame is T(0, 0.02, 0) Rz(q), its end T(0, 0.02, 0)
    Rz(q) T(0.05, 0, 0); the fingertip does not depend on the branch."""
    hand = _crank_hand()
    assert hand.dof == 1 and hand.joint_names == ["crank"]
    for q in (-0.7, 0.0, 0.4):
        frames = joint_frames(hand, np.array([q]))[0]
        assert frames.shape == (4, 4, 4)  # chain 2 + branches 2
        second = se3(rotation_about(Z, q), [0.0, 0.02, 0.0])
        np.testing.assert_allclose(frames[2], second, atol=1e-15)
        np.testing.assert_allclose(frames[3], second @ se3(np.eye(3), [0.05, 0, 0]), atol=1e-15)
        # the follower turns back: the pad keeps the palm's orientation
        np.testing.assert_allclose(frames[1][:3, :3], np.eye(3), atol=1e-15)
    bare = Hand("bare", (_crank_finger(branches=(), shapes=()),))
    q = np.array([[0.3], [-0.2]])
    np.testing.assert_array_equal(forward_kinematics(hand, q), forward_kinematics(bare, q))
    names, values = coupled_values(hand, np.array([0.3]))
    assert names == ["follower", "second"] and np.allclose(values, [-0.3, 0.3])


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"joints": (Joint("crank", "revolute", np.eye(4), Z, -1, 1, parent=-1),)},
         "is on the chain to the tip and has a parent"),
        ({"branches": (Joint("b", "fixed", np.eye(4), Z, parent=2),)},
         "needs a parent joint listed before it"),
        ({"branches": (Joint("b", "fixed", np.eye(4), Z),)}, "needs a parent joint"),
        ({"branches": (Joint("b", "revolute", np.eye(4), Z, -1, 1, parent=0),)},
         "moves but follows no joint"),
    ],
)  # fmt: skip
def test_a_malformed_branch_is_refused(changes, message):
    with pytest.raises(CouplingError, match=message):
        _crank_finger(**{"shapes": (), **changes})


def test_the_description_keeps_branches_and_names_their_parents():
    hand = _crank_hand()
    data = hand_to_dict(hand)
    branches = data["fingers"][0]["branches"]
    assert [(b["name"], b["parent"]) for b in branches] == [
        ("second", "palm"),
        ("second_end", "second"),
    ]
    again = hand_from_dict(data)
    q = np.array([[0.25], [-0.6]])
    for a, b in zip(joint_frames(hand, q), joint_frames(again, q), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-14)
    assert again.fingers[0].shapes[0].joint == 3
    bad = hand_to_dict(hand)
    bad["fingers"][0]["branches"][1]["parent"] = "elsewhere"
    with pytest.raises(
        HandError, match=r"branches\[1\]\.parent: unknown 'elsewhere'; allowed: 'palm'"
    ):
        hand_from_dict(bad)
    bad = hand_to_dict(hand)
    bad["fingers"][0]["branches"][0]["name"] = "palm"
    bad["fingers"][0]["branches"][1]["parent"] = "palm"
    with pytest.raises(HandError, match="duplicate joint name 'palm'"):
        hand_from_dict(bad)
    bad = hand_to_dict(hand)
    del bad["fingers"][0]["branches"][0]["mimic"]
    with pytest.raises(HandError, match="moves but follows no joint"):
        hand_from_dict(bad)


def test_the_generated_mjcf_places_and_couples_the_branch(rng):
    """MuJoCo's own kinematics of the generated model, with the coupled joints at their
    couplings' values, put every body where joint_frames does."""
    import mujoco

    hand = _crank_hand()
    model = mujoco.MjModel.from_xml_string(hand_mjcf(hand))
    data = mujoco.MjData(model)
    for q in rng.uniform(-0.9, 0.9, size=(4, 1)):
        names, values = coupled_values(hand, q)
        for name, value in zip(["crank", *names], [*q, *values], strict=True):
            data.qpos[model.jnt_qposadr[model.joint(name).id]] = value
        mujoco.mj_kinematics(model, data)
        frames = joint_frames(hand, q)[0]
        for k, joint in enumerate(hand.fingers[0].all_joints):
            body = data.body(f"f/{joint.name}")
            ours = frames[k]
            np.testing.assert_allclose(body.xpos, ours[:3, 3], atol=1e-12)
            np.testing.assert_allclose(body.xmat.reshape(3, 3), ours[:3, :3], atol=1e-12)
    # the branch joint is held to its leader by an equality, not driven by a servo
    assert model.nu == 1 and model.neq == 2


def test_a_branch_link_inside_the_object_is_a_collision():
    """The branch's box (at the branch end, 7 cm out at q = 0) inside a sphere of radius 2 cm
    centred there: its clearance is negative and its piece is named after the branch joint."""
    hand = _crank_hand()
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.02)
    X_PO = se3(np.eye(3), [0.05, 0.02, 0.0])  # the object centred on the branch's box
    far = np.full((1, 1, 3), 10.0)
    gap = link_clearances(hand, np.zeros((1, 1)), sphere, X_PO[None], contacts_O=far)
    names = piece_names(hand)
    assert names == ["f.second_end.box[0]"]
    assert gap[0, 0] < -0.01
    # turned away by 0.9 rad the box clears the sphere
    gap = link_clearances(hand, np.full((1, 1), 0.9), sphere, X_PO[None], contacts_O=far)
    assert gap[0, 0] > 0.0


def test_mesh_samples_cover_the_hull_within_the_stated_radius(rng):
    """Random points on the convex hull of a sliver-rich mesh (a long thin cylinder's hull)
    lie within covering_radius(spacing, "mesh") of the samples, and the thinning keeps the
    count near the area's."""
    mesh = trimesh.creation.cylinder(radius=0.004, height=0.08, sections=64)
    shape = Shape(-1, "mesh", np.eye(4), np.ones(3), vertices=mesh.vertices, faces=mesh.faces)
    for spacing in (0.006, 0.003):
        samples = shape_surface_points(shape, spacing)
        probe, _ = trimesh.sample.sample_surface(mesh.convex_hull, 4000, seed=1)
        from scipy.spatial import cKDTree

        gap = cKDTree(samples).query(probe)[0]
        assert gap.max() <= covering_radius(spacing, "mesh")
        assert len(samples) <= 8 * mesh.convex_hull.area / spacing**2 + len(mesh.vertices)


# --------------------------------------------------------------------------------------------
# the Robotiq 2F-85 (slow: the vendor wheels)
# --------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_robotiq_2f85_frames_equal_mujoco_and_its_loops_close(vendor_models, rng):  # noqa: F811
    """Every body of both linkages (chains and branch cranks) where MuJoCo puts it in the
    vendor's file with the joints at our couplings' values (1e-9), and the file's
    ``<connect>`` loops closed by them within 10 micrometres over the stroke: the
    parallelogram is what the couplings say."""
    import mujoco

    key = "robotiq_2f85_mjcf"
    hand = vendor_hand(vendor_models, key)
    assert hand.dof == 1 and [len(f.branches) for f in hand.fingers] == [2, 2]
    for q in random_q(hand, rng, 5):
        assert max_frame_error(imported_frames(hand, q), mujoco_frames(
            vendor_models[key], hand, q, "base", rng)) < FK_TOL  # fmt: skip
    model = mujoco.MjModel.from_xml_path(str(vendor_models[key]))
    data = mujoco.MjData(model)
    worst = 0.0
    for q in np.linspace(0.0, 0.8, 9):
        names, values = coupled_values(hand, np.array([q]))
        data.qpos[:] = 0.0
        data.qpos[3] = 1.0  # the free joint's unit quaternion
        for name, value in zip([*hand.joint_names, *names], [q, *values], strict=True):
            data.qpos[model.jnt_qposadr[model.joint(name).id]] = value
        mujoco.mj_kinematics(model, data)
        for e in range(model.neq):
            if model.eq_type[e] == mujoco.mjtEq.mjEQ_CONNECT:
                a, b, anchor = model.eq_obj1id[e], model.eq_obj2id[e], model.eq_data[e]
                p1 = data.xpos[a] + data.xmat[a].reshape(3, 3) @ anchor[:3]
                p2 = data.xpos[b] + data.xmat[b].reshape(3, 3) @ anchor[3:6]
                worst = max(worst, float(np.linalg.norm(p1 - p2)))
    assert worst < 1e-5
    # the pads stay parallel and face each other across the stroke
    X = forward_kinematics(hand, np.linspace(0, 0.8, 5)[:, None])
    np.testing.assert_allclose(X[:, 0, :3, 2], [[1, 0, 0]] * 5, atol=1e-4)
    np.testing.assert_allclose(X[:, 1, :3, 2], [[-1, 0, 0]] * 5, atol=1e-4)
    opening = X[:, 1, 0, 3] - X[:, 0, 0, 3]
    assert 0.086 < opening[0] < 0.088 and opening[-1] < 0.003  # the 85 mm stroke


@pytest.mark.slow
def test_robotiq_2f85_plans_a_ycb_grasp_that_holds(vendor_models, monkeypatch):  # noqa: F811
    """By name, on the tomato soup can (66 mm across: inside the 85 mm stroke): found, every
    ranked grasp re-checked (contacts on the mesh, pads at the contacts, no link inside the
    object, the plan's measures equal evaluate's) and the first held under dexgraspbench."""
    from planner.geometry import ycb
    from planner.geometry.mesh import load_mesh
    from planner.hands.description import load_hand
    from planner.plan import PlanOptions, plan
    from tests.test_plan_ycb import recheck

    cache = vendor_models["robotiq_2f85_mjcf"].parents[6]
    monkeypatch.setenv("GRASP_PLANNER_CACHE", str(cache))
    ycb.fetch_ycb(cache)
    mesh = load_mesh("ycb:005_tomato_soup_can")
    hand = load_hand("robotiq-2f85")
    assert (hand.contact_model, hand.default_measure) == ("soft", "epsilon")
    result = plan(mesh, hand, "lift_and_place",
                  PlanOptions(seed=0, time_budget=120.0, verify="dexgraspbench"))  # fmt: skip
    assert result.found, result.reason
    assert not result.budget_exhausted, result.budget_cut
    assert result.verification["held"] == 1, result.verification
    assert recheck(result, mesh, hand) == []
