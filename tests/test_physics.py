"""Physics verification in MuJoCo: generated hand models, penetrations, convex pieces,
protocols and the hold test of a planned grasp."""

import json
from dataclasses import replace

import mujoco
import numpy as np
import pytest
import trimesh

from planner.geometry.body import body_frame, mesh_in_body_frame
from planner.geometry.mesh import load_mesh
from planner.hands.description import load_hand
from planner.hands.ik_solver import joint_limits
from planner.hands.kinematics import forward_kinematics, joint_frames
from planner.hands.model import Capsule, Finger, Fingertip, Hand, Joint, Shape
from planner.physics import decompose
from planner.physics import verify as verify_module
from planner.physics.decompose import convex_pieces, is_convex
from planner.physics.hand_mjcf import STABILITY, hand_mjcf, joint_gains
from planner.physics.penetrations import penetrations
from planner.physics.postures import grip_force, squeeze_posture
from planner.physics.protocols import GRAVITY, PROTOCOLS, protocol
from planner.physics.scene import build_scene
from planner.physics.verify import verify_grasp
from planner.plan import PlanOptions, plan
from planner.tasks import get_task
from planner.transforms import rotation_about, se3

SPATIAL_HANDS = ("three-finger", "four-finger")


def _body_pose(model, data, name):
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    return se3(data.xmat[b].reshape(3, 3), data.xpos[b])


def _geom_pose(model, data, name):
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    return se3(data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g])


# --------------------------------------------------------------------------------------------
# the generated model has our kinematics and geometry
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SPATIAL_HANDS)
def test_generated_mjcf_has_our_forward_kinematics(name, rng):
    hand = load_hand(name)
    model = mujoco.MjModel.from_xml_string(hand_mjcf(hand))
    data = mujoco.MjData(model)
    lower, upper = joint_limits(hand)
    qpos = [model.jnt_qposadr[model.joint(n).id] for n in hand.joint_names]
    for _ in range(20):
        q = lower + rng.random(hand.dof) * (upper - lower)
        data.qpos[qpos] = q
        mujoco.mj_kinematics(model, data)
        X_PT = forward_kinematics(hand, q)
        frames = joint_frames(hand, q)
        for i, finger in enumerate(hand.fingers):
            site = model.site(finger.name).id
            assert np.allclose(data.site_xpos[site], X_PT[i, :3, 3], rtol=0, atol=1e-9)
            R = data.site_xmat[site].reshape(3, 3)
            assert np.allclose(R, X_PT[i, :3, :3], rtol=0, atol=1e-9)
            for k, joint in enumerate(finger.joints):
                X = _body_pose(model, data, f"{finger.name}/{joint.name}")
                assert np.allclose(X, frames[i][k], rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", SPATIAL_HANDS)
def test_generated_mjcf_servos_follow_the_description(name):
    hand = load_hand(name)
    model = mujoco.MjModel.from_xml_string(hand_mjcf(hand))
    lower, upper = joint_limits(hand)
    kp = joint_gains(hand)
    assert model.nu == hand.dof
    for j, joint_name in enumerate(hand.joint_names):
        act, joint = model.actuator(joint_name), model.joint(joint_name)
        assert act.trntype == mujoco.mjtTrn.mjTRN_JOINT and act.trnid[0] == joint.id
        assert np.allclose(act.ctrlrange, [lower[j], upper[j]])
        assert np.allclose(joint.range, [lower[j], upper[j]])
        assert act.gainprm[0] == pytest.approx(kp[j]) and act.biasprm[1] == pytest.approx(-kp[j])
        # servo on its armature alone: omega dt = STABILITY, critically damped
        dof = joint.dofadr[0]
        omega = np.sqrt(kp[j] / model.dof_armature[dof])
        assert omega * model.opt.timestep == pytest.approx(STABILITY)
        assert model.dof_damping[dof] == pytest.approx(2 * np.sqrt(kp[j] * model.dof_armature[dof]))
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert np.all(model.geom_condim == 4)
    assert np.allclose(model.geom_friction[:, :2], [hand.mu, hand.mu_torsion])
    names = {model.geom(i).name for i in range(model.ngeom)}
    assert {f"{f.name}/tip" for f in hand.fingers} <= names
    assert {f"palm/capsule{i}" for i in range(len(hand.palm_capsules))} <= names


def _shape_hand() -> Hand:
    """A hand with one finger (revolute, fixed, prismatic joints) carrying every shape kind."""
    tilt = se3(rotation_about([1.0, 2.0, 3.0], 0.7), [0.01, -0.02, 0.03])
    tetra = np.array([[0, 0, 0], [0.02, 0, 0], [0, 0.03, 0], [0, 0, 0.01]], dtype=float)
    joints = (
        Joint("j0", "revolute", se3(rotation_about([0, 1, 0], 0.3), [0.02, 0, 0.01]), [0, 0, 1.0]),
        Joint("j1", "fixed", se3(np.eye(3), [0, 0, 0.04]), [1.0, 0, 0]),
        Joint("j2", "prismatic", se3(rotation_about([1, 0, 0], -0.4), [0, 0.01, 0.02]), [0, 0, 1.0],
              lower=-0.01, upper=0.02),
    )  # fmt: skip
    shapes = (
        Shape(0, "box", tilt, np.array([0.01, 0.02, 0.005])),
        Shape(1, "cylinder", tilt, np.array([0.008, 0.015, 0.0])),
        Shape(2, "ellipsoid", tilt, np.array([0.01, 0.006, 0.004])),
        Shape(2, "mesh", tilt, np.ones(3), vertices=tetra, faces=np.array([[0, 2, 1], [0, 1, 3],
              [0, 3, 2], [1, 2, 3]])),
    )  # fmt: skip
    finger = Finger(
        name="f",
        joints=joints,
        tip=se3(np.eye(3), [0, 0, 0.03]),
        fingertip=Fingertip("sphere", 0.008, 0.004),
        capsules=(Capsule(0, np.zeros(3), np.array([0, 0, 0.04]), 0.009),),
        shapes=shapes,
    )
    return Hand(
        name="shapes", fingers=(finger,), palm_shapes=(Shape(-1, "box", tilt, np.full(3, 0.01)),)
    )


def test_generated_geoms_have_the_shapes_sizes_and_poses(rng):
    hand = _shape_hand()
    scene = build_scene(hand)
    model, data = scene.model, scene.data
    lower, upper = joint_limits(hand)
    for _ in range(5):
        q = lower + rng.random(hand.dof) * (upper - lower)
        scene.set_posture(q)
        frames = joint_frames(hand, q)[0]
        for i, shape in enumerate(hand.fingers[0].shapes):
            joint = hand.fingers[0].joints[shape.joint].name
            name = f"f/{joint}/{shape.kind}{i}"
            X = _geom_pose(model, data, name)
            g = model.geom(name)
            if shape.kind == "mesh":  # MuJoCo recentres the mesh: compare the vertices
                v = model.mesh_vert[model.mesh_vertadr[g.dataid[0]] :][: len(shape.vertices)]
                world = v @ X[:3, :3].T + X[:3, 3]
                ours = shape.vertices @ (frames[shape.joint] @ shape.pose)[:3, :3].T
                ours += (frames[shape.joint] @ shape.pose)[:3, 3]
                assert np.allclose(np.sort(world, axis=0), np.sort(ours, axis=0), atol=1e-7)
                continue
            assert np.allclose(X, frames[shape.joint] @ shape.pose, atol=1e-9)
            size = shape.size[:2] if shape.kind == "cylinder" else shape.size
            assert np.allclose(g.size[: len(size)], size)
        capsule = model.geom("f/j0/capsule0")
        assert capsule.size[0] == pytest.approx(0.009) and capsule.size[1] == pytest.approx(0.02)
        middle = frames[0][:3, :3] @ [0, 0, 0.02] + frames[0][:3, 3]
        assert np.allclose(data.geom_xpos[capsule.id], middle, atol=1e-12)
        palm = _geom_pose(model, data, "palm/box0")
        assert np.allclose(palm, hand.palm_shapes[0].pose, atol=1e-12)


# --------------------------------------------------------------------------------------------
# penetrations
# --------------------------------------------------------------------------------------------


def _vertex_on_x_sphere(radius: float) -> trimesh.Trimesh:
    """An icosphere turned so that one of its vertices lies on +x at distance ``radius``."""
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    v = sphere.vertices[0] / np.linalg.norm(sphere.vertices[0])
    axis = np.cross(v, [1.0, 0.0, 0.0])
    R = rotation_about(axis, np.arccos(v[0]))
    return trimesh.Trimesh(sphere.vertices @ R.T, sphere.faces, process=False)


def test_penetration_of_a_box_in_a_sphere_is_exact():
    """A palm box of half-extent h centred at the origin, axis-aligned; a sphere mesh of radius
    R centred at (-c, 0, 0) with a vertex at (-c + R, 0, 0). For c >= h the least translation
    separating them is along x: the penetration depth is the overlap of the support functions,
    R - (c - h), exactly (near that vertex the mesh's support function is R cos(angle), only
    smaller than the true sphere's, and the box's face x = -h is the closest).
    Apart: the vertex is the closest point to that face, the distance c - h - R."""
    R, h = 0.04, 0.01
    hand = Hand(
        name="palm-box", fingers=(), palm_shapes=(Shape(-1, "box", np.eye(4), np.full(3, h)),)
    )
    sphere = _vertex_on_x_sphere(R)
    pieces = convex_pieces(sphere)
    assert len(pieces) == 1
    scene = build_scene(hand, pieces)
    for c in (0.015, 0.03, 0.045):
        p = penetrations(scene, np.zeros(0), se3(np.eye(3), [-c, 0, 0]))
        assert p.bodies == ("palm",)
        assert p.depth == pytest.approx(R - (c - h), abs=1e-5)
    clear = penetrations(scene, np.zeros(0), se3(np.eye(3), [-(R + h + 0.01), 0, 0]))
    assert clear.depth == 0 and clear.clearance == pytest.approx(0.01, abs=1e-6)


def test_fingers_crossed_penetrate_and_a_rest_posture_does_not():
    """Finger 1 rolled by 90 degrees flexes in the plane x = 0.03 towards finger 2, whose
    straight proximal link lies in the same plane: with flexions 0.9 and 0.3 its distal axis
    crosses finger 2's proximal axis (at z = 0.055), so the capsules overlap by the sum of
    their radii, 0.008 + 0.009."""
    hand = load_hand("three-finger")
    scene = build_scene(hand)
    rest = penetrations(scene, np.zeros(hand.dof))
    assert rest.self_penetrating() == {} and rest.self_depth == 0.0
    assert np.all(rest.self_distance > 0)
    q = np.zeros(hand.dof)
    q[:3] = [np.pi / 2, 0.9, 0.3]
    crossed = penetrations(scene, q).self_penetrating()
    depth = crossed["finger1/finger1_3/capsule2|finger2/finger2_2/capsule1"]
    assert depth == pytest.approx(0.017, abs=1e-9)
    assert all(name.count("finger1/") == 1 and "finger2/" in name for name in crossed)
    # a file's own exclusions (as vendor MJCF files have) remove the pair from both checks
    pair = ["finger1/finger1_3", "finger2/finger2_2"]
    excluding = build_scene(replace(hand, extra={"collision_exclude": [pair]}))
    left = penetrations(excluding, q).self_penetrating()
    assert set(left) == set(crossed) - {"finger1/finger1_3/capsule2|finger2/finger2_2/capsule1"}
    with pytest.raises(ValueError, match="collision_exclude"):
        build_scene(replace(hand, extra={"collision_exclude": [["palm", "finger9/x"]]}))


def test_self_pairs_skip_a_finger_and_a_link_with_its_parent():
    hand = load_hand("three-finger")
    scene = build_scene(hand)
    pairs = penetrations(scene, np.zeros(hand.dof)).self_pairs
    fingers = {a.split("/")[0] for pair in pairs for a in pair}
    assert fingers == {"palm", "finger1", "finger2", "thumb"}
    first_links = {
        "finger1/finger1_1/capsule0",
        "finger2/finger2_1/capsule0",
        "thumb/thumb_1/capsule0",
    }
    for a, b in pairs:
        assert a.split("/")[0] != b.split("/")[0]  # never within one finger
        palm_and_first = {a, b} & first_links and (a.startswith("palm/") or b.startswith("palm/"))
        assert not palm_and_first  # the palm is the first link's parent
    assert ("palm/capsule0", "finger1/finger1_2/capsule1") in pairs  # a grandchild is checked


# --------------------------------------------------------------------------------------------
# convex pieces
# --------------------------------------------------------------------------------------------


def _fail_coacd(*args, **kwargs):
    raise AssertionError("CoACD must not run")


def test_a_convex_mesh_is_its_own_piece(monkeypatch):
    import coacd

    monkeypatch.setattr(coacd, "run_coacd", _fail_coacd)
    box = load_mesh("sample:box").mesh
    pieces = convex_pieces(box)
    assert len(pieces) == 1 and len(pieces[0]) == 8
    assert is_convex(load_mesh("sample:sphere").mesh)


def _l_prism() -> trimesh.Trimesh:
    """An L-shaped prism (6 x 6 cm outline, arms 2 cm wide, 2 cm thick): 40 cm^3, hull 56."""
    outline = np.array([[0, 0], [6, 0], [6, 2], [2, 2], [2, 6], [0, 6]], dtype=float) * 0.01
    fan = [(3, 4, 5), (3, 5, 0), (3, 0, 1), (3, 1, 2)]  # from the reflex vertex
    vertices = np.vstack([np.c_[outline, np.zeros(6)], np.c_[outline, np.full(6, 0.02)]])
    faces = [(a, c, b) for a, b, c in fan] + [(a + 6, b + 6, c + 6) for a, b, c in fan]
    for i in range(6):
        j = (i + 1) % 6
        faces += [(i, j, j + 6), (i, j + 6, i + 6)]
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=False)
    assert mesh.is_volume and mesh.volume == pytest.approx(4e-5)
    return mesh


def test_a_non_convex_mesh_is_decomposed_once_and_cached(tmp_path, monkeypatch):
    mesh = _l_prism()
    assert not is_convex(mesh)
    pieces = convex_pieces(mesh, cache_dir=tmp_path)
    assert len(pieces) >= 2
    volume = sum(trimesh.convex.convex_hull(p).volume for p in pieces)
    assert volume == pytest.approx(mesh.volume, rel=0.05)  # far below the hull's 56 cm^3
    assert len(list(tmp_path.glob("*.npz"))) == 1
    monkeypatch.setattr(decompose, "_coacd_pieces", _fail_coacd)
    again = convex_pieces(mesh, cache_dir=tmp_path)
    assert all(np.array_equal(a, b) for a, b in zip(pieces, again, strict=True))


def test_convex_pieces_rejects_bad_parameters():
    box = load_mesh("sample:box").mesh
    with pytest.raises(ValueError, match="threshold"):
        convex_pieces(box, threshold=0)
    with pytest.raises(ValueError, match="max_pieces"):
        convex_pieces(box, max_pieces=0)


# --------------------------------------------------------------------------------------------
# protocols
# --------------------------------------------------------------------------------------------


def test_the_published_protocols_are_exact():
    bench, strict = PROTOCOLS["dexgraspbench"], PROTOCOLS["strict"]
    assert bench.mass == 0.1 and bench.friction == (0.6, 0.02)
    assert bench.force(bench.mass) == pytest.approx(1.0)
    assert bench.max_translation == 0.05 and bench.max_rotation == 15.0
    assert strict.mass is None and strict.friction is None
    assert strict.force(0.25) == pytest.approx(0.25 * GRAVITY) and GRAVITY == 9.81
    assert strict.max_translation == 0.02 and strict.max_rotation == 15.0
    for p in (bench, strict):
        assert p.timestep == 0.004 and p.hold_steps == 500 and p.check_every == 50
        assert p.max_penetration == 0.01 and p.impratio == 10 and p.noslip_iterations == 2
        assert (p.integrator, p.cone, p.condim) == ("implicitfast", "elliptic", 4)
        json.dumps(p.to_dict())
    assert protocol("strict") is strict and protocol(bench) is bench


def test_unknown_protocols_and_bad_protocols_are_refused():
    with pytest.raises(ValueError, match="'dexgraspbench', 'strict'"):
        protocol("bodex")
    with pytest.raises(ValueError, match="exactly one"):
        replace(PROTOCOLS["strict"], force_newtons=1.0)
    with pytest.raises(ValueError, match="whole number of checks"):
        replace(PROTOCOLS["strict"], hold_duration=2.01)


# --------------------------------------------------------------------------------------------
# verification of a planned grasp
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def box_grasp():
    """A grasp of the sample box planned by the planner, its squeeze and pre-grasp."""
    hand = load_hand("three-finger")
    obj = load_mesh("sample:box")
    options = PlanOptions(seed=0, refine=0, time_budget=30)
    result = plan(obj, hand, get_task("lift_and_place"), options)
    assert result.found
    # the best ranked grasp whose fingertips can back off 1 cm exactly within the joint
    # limits (the tests below open the hand by that much; a grasp at a joint limit cannot)
    g, q_pregrasp = next(
        (g, q) for g in result.top if (q := _opened_by_ik(hand, g, 0.01)) is not None
    )
    x = grip_force(g.G, g.mu_e, result.contact_model, 0.0, normal=3.0)
    return {
        "hand": hand,
        "mesh_O": mesh_in_body_frame(obj, body_frame(obj)),
        "grasp": g,
        "result": result,
        "x": x,
        "q_squeeze": squeeze_posture(hand, g.q, g.J_h, x),
        "q_pregrasp": q_pregrasp,
    }


def _opened_by_ik(hand, g, clearance):
    """Every fingertip backed off its contact by ``clearance`` along the normal, exactly (IK
    with the object pose fixed, started at the grasp); None where the limits forbid it."""
    from planner.hands.ik import solve_ik

    result = solve_ik(hand, g.X_PO, g.points_O + clearance * g.normals_O, g.normals_O, q0=g.q)
    return np.asarray(result.q) if np.all(result.success) else None


def test_the_grip_is_an_internal_force_pushing_at_every_contact(box_grasp):
    g, x = box_grasp["grasp"], box_grasp["x"]
    assert np.allclose(g.G @ x, 0, atol=1e-9)
    normals = x[[0, 3, 6]]
    assert normals.max() == pytest.approx(3.0) and np.all(normals > 0)
    tangential = np.linalg.norm(x.reshape(3, 3)[:, 1:], axis=1)
    assert np.all(tangential <= g.mu_e * normals + 1e-9)
    hand, q = box_grasp["hand"], g.q
    kp = joint_gains(hand)
    assert np.allclose(kp * (box_grasp["q_squeeze"] - q), g.J_h.T @ x)


def test_a_planned_grasp_holds_under_dexgraspbench(box_grasp):
    b = box_grasp
    v = verify_grasp(
        b["hand"], b["mesh_O"], b["grasp"].X_PO, b["q_pregrasp"], b["grasp"].q, b["q_squeeze"]
    )
    assert v.success, v.reason
    assert [d.direction for d in v.directions] == ["-x", "+x", "-y", "+y", "-z", "+z"]
    assert all(d.held and d.failed_at is None for d in v.directions)
    assert all(d.translation < 0.005 and d.rotation < 5 for d in v.directions)
    assert all(d.contacts_squeeze == 3 for d in v.directions)  # the three fingertips
    assert v.mass == 0.1 and v.friction == (0.6, 0.02) and v.force == pytest.approx(1.0)
    assert v.penetration.depth < 1e-3 and v.penetration.self_depth == 0
    distal = {"finger1/finger1_3", "finger2/finger2_3", "thumb/thumb_3"}
    assert distal <= set(v.bodies_in_contact)  # the fingertips' bodies, within 2 mm
    assert all(abs(d) < 1e-3 for d in v.finger_distances.values())
    assert v.steps == 100 + 100 + 6 * 500
    out = v.to_dict()
    json.dumps(out)
    assert out["held"] == dict.fromkeys(["-x", "+x", "-y", "+y", "-z", "+z"], True)
    again = verify_grasp(
        b["hand"], b["mesh_O"], b["grasp"].X_PO, b["q_pregrasp"], b["grasp"].q, b["q_squeeze"]
    ).to_dict()
    out.pop("wall_seconds"), again.pop("wall_seconds")
    assert again == out  # deterministic


def test_under_strict_the_grip_must_match_the_weight(box_grasp):
    """Strict: the box's real mass (0.192 kg), the plan's friction (0.5, no torsion), a force of
    its weight (1.88 N). A grip of 0.4 N per finger (friction for at most 0.6 N in all) lets
    it slide or turn out of the thresholds (2 cm, 15 degrees) in some direction; a 6 N grip
    holds it in all six."""
    b, result = box_grasp, box_grasp["result"]
    hand, g = b["hand"], b["grasp"]
    friction = {"mass": result.mass, "mu": result.mu0, "mu_torsion": result.mu_torsion0}
    args = (hand, b["mesh_O"], g.X_PO, b["q_pregrasp"], g.q)
    x = grip_force(g.G, g.mu_e, result.contact_model, 0.0, normal=0.4)
    weak = verify_grasp(*args, squeeze_posture(hand, g.q, g.J_h, x), protocol="strict", **friction)
    assert weak.force == pytest.approx(result.mass * 9.81) and weak.friction == (0.5, 0.0)
    assert 3 * 0.4 * 0.5 < weak.force  # the friction the grip allows is less than the load
    assert not weak.success
    assert all(d.rotation >= 15 or d.translation >= 0.02 for d in weak.directions if not d.held)
    x = grip_force(g.G, g.mu_e, result.contact_model, 0.0, normal=6.0)
    firm = verify_grasp(*args, squeeze_posture(hand, g.q, g.J_h, x), protocol="strict", **friction)
    assert firm.success, firm.reason
    assert all(d.translation < 0.02 and d.rotation < 15 for d in firm.directions)


def test_restoring_the_squeezed_state_equals_simulating_from_the_start(box_grasp):
    """The shared ramps are simulated once; one direction run from a fresh reset agrees."""
    b, settings = box_grasp, PROTOCOLS["dexgraspbench"]
    hand, g = b["hand"], b["grasp"]
    v = verify_grasp(hand, b["mesh_O"], g.X_PO, b["q_pregrasp"], g.q, b["q_squeeze"])
    body = body_frame(b["mesh_O"], mass=0.1)
    scene = build_scene(
        hand,
        convex_pieces(b["mesh_O"]),
        g.X_PO,
        mass=0.1,
        inertia=body.inertia,
        center_of_mass=body.center_of_mass,
        friction=settings.friction,
        settings=settings,
    )
    verify_module._reset(scene, b["q_pregrasp"], g.X_PO)
    p0 = scene.data.xipos[scene.object_body].copy()
    verify_module._ramp(scene, b["q_pregrasp"], g.q, settings.approach_steps)
    verify_module._ramp(scene, g.q, b["q_squeeze"], settings.squeeze_steps)
    last = v.directions[-1]
    held, translation, rotation, _, _ = verify_module._hold(
        scene, settings, last.force_P, p0, g.X_PO[:3, :3]
    )
    assert held == last.held and translation == last.translation and rotation == last.rotation


def test_the_same_grasp_drops_without_contact_or_without_squeeze(box_grasp):
    b = box_grasp
    hand, g, q_open = b["hand"], b["grasp"], b["q_pregrasp"]
    scene = build_scene(hand, convex_pieces(b["mesh_O"]), g.X_PO)
    tips = penetrations(scene, q_open)
    tip_geoms = [i for i, name in enumerate(tips.geoms) if name.endswith("/tip")]
    assert len(tip_geoms) == 3
    np.testing.assert_allclose(tips.geom_distance[tip_geoms], 0.01, atol=1e-3)  # 1 cm off
    off = verify_grasp(hand, b["mesh_O"], g.X_PO, q_open, q_open, q_open)
    # it drops; a push towards the hand can still be stopped by the hand's shape alone
    assert not off.success and sum(d.held for d in off.directions) <= 2
    assert all(d.contacts_squeeze == 0 for d in off.directions)
    loose = verify_grasp(hand, b["mesh_O"], g.X_PO, q_open, g.q, g.q)
    assert not loose.success
    assert sum(d.held for d in loose.directions) <= 2
    for d in loose.directions:
        if not d.held:
            assert d.failed_at is not None and (d.translation >= 0.05 or d.rotation >= 15)


def test_a_deep_initial_penetration_fails_before_simulating(box_grasp):
    b = box_grasp
    g = b["grasp"]
    X_deep = g.X_PO.copy()
    X_deep[:3, 3] += g.X_PO[:3, :3] @ [0, 0, 0.015]  # 1.5 cm towards the two fingers' face
    v = verify_grasp(b["hand"], b["mesh_O"], X_deep, g.q, g.q, g.q)
    assert not v.success and v.steps == 0 and v.directions == ()
    assert "penetrates the object" in v.reason and v.penetration.depth > 0.01


def test_verify_refuses_bad_inputs(box_grasp):
    b = box_grasp
    hand, mesh_O, g = b["hand"], b["mesh_O"], b["grasp"]
    with pytest.raises(ValueError, match=r"q_grasp: expected shape \(9,\)"):
        verify_grasp(hand, mesh_O, g.X_PO, g.q, g.q[:8], g.q)
    with pytest.raises(ValueError, match="q_pregrasp: joint 'finger1_2'"):
        verify_grasp(hand, mesh_O, g.X_PO, np.r_[0.0, 5.0, np.zeros(7)], g.q, g.q)
    with pytest.raises(ValueError, match="planar"):
        planar = load_hand("planar-two-finger")
        q = np.zeros(planar.dof)
        verify_grasp(planar, mesh_O, np.eye(4), q, q, q)
    with pytest.raises(ValueError, match="unknown 'bodex'"):
        verify_grasp(hand, mesh_O, g.X_PO, g.q, g.q, g.q, protocol="bodex")
    with pytest.raises(ValueError, match="X_PO"):
        verify_grasp(hand, mesh_O, 2 * g.X_PO, g.q, g.q, g.q)
    with pytest.raises(ValueError, match="mesh_O"):
        verify_grasp(hand, "sample:box", g.X_PO, g.q, g.q, g.q)
    with pytest.raises(ValueError, match="planar"):
        hand_mjcf(load_hand("planar-two-finger"))
    with pytest.raises(ValueError, match=r"pieces\[0\]"):
        verify_grasp(hand, mesh_O, g.X_PO, g.q, g.q, g.q, pieces=[np.zeros((3, 3))])
