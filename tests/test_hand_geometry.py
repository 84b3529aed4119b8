"""The hand's real collision geometry: every shape type imported from URDF and MJCF has the
volume and pose the file's own library gives it; clearances of shapes against analytic cases;
only the contact patch is exempt; a hand without link geometry is refused."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from planner.hands.collision import link_clearances, piece_names
from planner.hands.description import hand_from_dict, load_hand
from planner.hands.description_writer import hand_to_dict
from planner.hands.kinematics import joint_frames
from planner.hands.mjcf import hand_from_mjcf
from planner.hands.model import Capsule, Finger, Fingertip, Hand, Joint, Shape
from planner.hands.shapes import capsule_volume, covering_radius, mesh_tip, shape_volume
from planner.hands.urdf import hand_from_urdf

URDF = """<?xml version="1.0"?>
<robot name="shapes">
  <link name="palm">
    <collision><origin xyz="0 0 -0.02" rpy="0.1 0.2 0.3"/>
      <geometry><box size="0.04 0.06 0.02"/></geometry></collision>
  </link>
  <link name="l1">
    <collision><origin xyz="0 0 0.02" rpy="0.3 0 0"/>
      <geometry><cylinder radius="0.008" length="0.04"/></geometry></collision>
    <collision><origin xyz="0.01 0 0.02" rpy="0 0.4 0"/>
      <geometry><capsule radius="0.006" length="0.03"/></geometry></collision>
    <collision><origin xyz="0 0.01 0.03" rpy="0.2 0.1 0"/>
      <geometry><mesh filename="tet.stl" scale="0.5 2 1"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="palm"/><child link="l1"/>
    <origin xyz="0.01 0 0.01" rpy="0 0.3 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="2" velocity="1"/></joint>
  <link name="tip">
    <collision><origin xyz="0 0 0.01"/><geometry><sphere radius="0.009"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="tip"/>
    <origin xyz="0 0 0.05"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="2" velocity="1"/></joint>
</robot>
"""

MJCF = """<mujoco model="shapes">
  <compiler angle="radian"/>
  <asset><mesh name="tet" file="tet.stl" scale="0.5 2 1" inertia="convex"/></asset>
  <worldbody>
    <body name="palm">
      <geom type="box" size="0.02 0.03 0.01" pos="0 0 -0.02" euler="0.1 0.2 0.3" density="1000"/>
      <body name="l1" pos="0.01 0 0.01" euler="0 0.3 0">
        <joint name="j1" axis="0 1 0" range="-1 1"/>
        <geom type="cylinder" size="0.008 0.02" pos="0 0 0.02" euler="0.3 0 0" density="1000"/>
        <geom type="ellipsoid" size="0.01 0.006 0.004" pos="0.01 0 0.02" density="1000"/>
        <geom type="mesh" mesh="tet" pos="0 0.01 0.03" euler="0.2 0.1 0" density="1000"/>
        <body name="tip" pos="0 0 0.05">
          <joint name="j2" axis="1 0 0" range="-1 1"/>
          <geom type="capsule" size="0.01 0.008" pos="0 0 0.012" density="1000"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator><position joint="j1" kp="3" forcerange="-0.5 0.5"/></actuator>
</mujoco>
"""


def _tetrahedron(folder: Path) -> Path:
    mesh = trimesh.Trimesh(
        [[0, 0, 0], [0.02, 0, 0], [0, 0.01, 0], [0, 0, 0.015]],
        [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    path = folder / "tet.stl"
    mesh.export(path)
    return path


@pytest.fixture()
def files(tmp_path):
    _tetrahedron(tmp_path)
    (tmp_path / "shapes.urdf").write_text(URDF)
    (tmp_path / "shapes.xml").write_text(MJCF)
    return tmp_path


def _pieces_in_palm(hand: Hand, q: np.ndarray) -> list[tuple[str, np.ndarray, float]]:
    """(kind, pose in the palm (4, 4), volume) of every piece at q, palm first."""
    frames = joint_frames(hand, q)
    out = [(s.kind, s.pose, shape_volume(s)) for s in hand.palm_shapes]
    for i, f in enumerate(hand.fingers):
        for c in f.capsules:
            X = frames[i][c.joint].copy()
            X[:3, 3] = X[:3, :3] @ (0.5 * (np.asarray(c.a) + np.asarray(c.b))) + X[:3, 3]
            out.append(("capsule", X, capsule_volume(c)))
        for s in f.shapes:
            out.append((s.kind, frames[i][s.joint] @ s.pose, shape_volume(s)))
    return out


def test_every_mjcf_shape_has_mujocos_volume_and_pose(files, rng):
    """MuJoCo's own volume (body mass / density for one-geom bodies, geom sizes otherwise)
    and the geoms' world poses at random joint values equal the imported pieces'."""
    path = files / "shapes.xml"
    hand = hand_from_mjcf(path, palm="palm", tips=["tip"])
    (finger,) = hand.fingers
    assert [s.kind for s in hand.palm_shapes] == ["box"]
    assert [s.kind for s in finger.shapes] == ["cylinder", "ellipsoid", "mesh"]
    assert len(finger.capsules) == 1  # the tip capsule stays a collision piece
    # the fingertip: the far end of the tip capsule, radius 1 cm, pad along its axis
    assert finger.fingertip.radius == pytest.approx(0.01)
    np.testing.assert_allclose(finger.tip[:3, 3], [0, 0, 0.02], atol=1e-12)
    np.testing.assert_allclose(finger.fingertip.pad_direction, [0, 0, 1], atol=1e-12)
    assert finger.fingertip.pad_cone == pytest.approx(math.pi / 2)
    # the actuator's gain and force range
    assert finger.joints[0].kp == 3.0 and finger.joints[0].effort == 0.5
    assert finger.joints[1].kp is None and math.isinf(finger.joints[1].effort)
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    for _ in range(3):
        q = rng.uniform(-1, 1, 2)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        ours = _pieces_in_palm(hand, q)
        order = [
            0,
            2,
            3,
            4,
            1,
        ]  # MuJoCo: box, cylinder, ellipsoid, mesh, capsule; ours: capsules first
        for geom, index in enumerate(order):
            kind, X, volume = ours[index]
            np.testing.assert_allclose(X[:3, 3], data.geom_xpos[geom], atol=1e-12)
            if kind != "capsule":
                np.testing.assert_allclose(
                    X[:3, :3], data.geom_xmat[geom].reshape(3, 3), atol=1e-12
                )
    # volumes: MuJoCo's masses at density 1000 (the palm and the tip carry one geom each)
    volume = {kind: v for kind, _, v in _pieces_in_palm(hand, np.zeros(2))}
    assert volume["box"] == pytest.approx(model.body("palm").mass[0] / 1000, rel=1e-9)
    assert volume["capsule"] == pytest.approx(model.body("tip").mass[0] / 1000, rel=1e-9)
    ellipsoid = 4 / 3 * math.pi * 0.01 * 0.006 * 0.004
    tet = 0.5 * 2 * 1 * 0.02 * 0.01 * 0.015 / 6
    cylinder = math.pi * 0.008**2 * 0.04
    assert volume["ellipsoid"] == pytest.approx(ellipsoid, rel=1e-9)
    assert volume["cylinder"] == pytest.approx(cylinder, rel=1e-9)
    assert volume["mesh"] == pytest.approx(tet, rel=1e-9)
    assert model.body("l1").mass[0] / 1000 == pytest.approx(cylinder + ellipsoid + tet, rel=1e-6)


def test_every_urdf_shape_has_yourdfpys_size_and_pose(files, rng):
    import yourdfpy

    path = files / "shapes.urdf"
    hand = hand_from_urdf(path, palm="palm", tips=["tip"])
    (finger,) = hand.fingers
    assert [s.kind for s in hand.palm_shapes] == ["box"]
    assert [s.kind for s in finger.shapes] == ["cylinder", "mesh"]
    (capsule,) = finger.capsules  # <capsule> read as a capsule, not as a cylinder
    assert capsule.radius == 0.006
    assert np.linalg.norm(capsule.b - capsule.a) == pytest.approx(0.03)
    assert [j.effort for j in finger.joints] == [2.0, 2.0]
    # yourdfpy does not read <capsule> (an extension): it sees it as the cylinder it encloses
    plain = files / "plain.urdf"
    plain.write_text(URDF.replace("<capsule", "<cylinder"))
    robot = yourdfpy.URDF.load(
        str(plain), build_collision_scene_graph=True, load_collision_meshes=True
    )
    box = robot.link_map["palm"].collisions[0]
    np.testing.assert_allclose(hand.palm_shapes[0].size * 2, box.geometry.box.size)
    np.testing.assert_allclose(hand.palm_shapes[0].pose, box.origin, atol=1e-12)
    for _ in range(3):
        q = rng.uniform(-1, 1, 2)
        robot.update_cfg(q)
        X_WP = robot.get_transform("palm", collision_geometry=True)
        frames = joint_frames(hand, q)
        cylinder, mesh = finger.shapes
        l1 = robot.link_map["l1"].collisions
        X_l1 = np.linalg.inv(X_WP) @ robot.get_transform("l1", collision_geometry=True)
        np.testing.assert_allclose(frames[0][0] @ cylinder.pose, X_l1 @ l1[0].origin, atol=1e-12)
        np.testing.assert_allclose(frames[0][0] @ mesh.pose, X_l1 @ l1[2].origin, atol=1e-12)
    # sizes and volumes: the cylinder exactly, the mesh scaled as the file says
    assert cylinder.size[:2].tolist() == [0.008, 0.02]
    assert shape_volume(cylinder) == pytest.approx(math.pi * 0.008**2 * 0.04, rel=1e-12)
    assert shape_volume(mesh) == pytest.approx(0.5 * 2 * 0.02 * 0.01 * 0.015 / 6, rel=1e-9)


def test_shapes_survive_a_description_round_trip(files):
    hand = hand_from_mjcf(files / "shapes.xml", palm="palm", tips=["tip"])
    again = hand_from_dict(hand_to_dict(hand))
    assert [s.kind for s in again.fingers[0].shapes] == ["cylinder", "ellipsoid", "mesh"]
    for a, b in zip(hand.fingers[0].shapes, again.fingers[0].shapes, strict=True):
        np.testing.assert_allclose(a.pose, b.pose, atol=1e-12)
        assert shape_volume(a) == pytest.approx(shape_volume(b), rel=1e-12)
    assert again.fingers[0].fingertip.pad_direction == pytest.approx((0, 0, 1))
    assert again.fingers[0].joints[0].kp == 3.0 and again.fingers[0].joints[0].effort == 0.5


def test_a_tip_mesh_gives_its_sphere():
    """A hemispherical cap of radius 12 mm on a short cylinder, 20 mm out along z: the fitted
    sphere is the cap's (centre on the axis, radius 12 mm), the pad direction +z."""
    cap = trimesh.creation.icosphere(subdivisions=3, radius=0.012)
    vertices = cap.vertices[cap.vertices[:, 2] > -0.004] + [0, 0, 0.02]
    centre, radius, pad = mesh_tip(vertices)
    assert radius == pytest.approx(0.012, rel=2e-3)
    np.testing.assert_allclose(centre, [0, 0, 0.02], atol=5e-5)
    np.testing.assert_allclose(pad, [0, 0, 1], atol=1e-2)


def _box_hand(box_centre, half) -> Hand:
    """A one-finger hand whose palm carries one box (for the analytic clearance cases)."""
    joint = Joint("j", "revolute", np.eye(4), np.array([0.0, 1.0, 0.0]), -1.0, 1.0)
    tip = np.eye(4)
    tip[2, 3] = 0.3
    finger = Finger("f", (joint,), tip, Fingertip("sphere", 0.005, 0.002))
    pose = np.eye(4)
    pose[:3, 3] = box_centre
    return Hand("box-palm", (finger,), palm_shapes=(Shape(-1, "box", pose, np.array(half)),))


def test_a_box_in_a_sphere_has_its_depth_within_the_sampling_bound():
    """A cube of half-side h centred at distance c from the centre of a sphere of radius R,
    wholly inside it (|(c + h, h, h)| < R): the signed distance inside is |p| - R, least at
    the box surface point nearest the centre, the face centre at distance c - h, so the
    clearance is (c - h) - R. The sampled value lies above it by at most the covering radius
    of the samples plus the tessellation's sagitta."""
    R, c, h = 0.05, 0.03, 0.01
    hand = _box_hand([c, 0, 0], [h, h, h])
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=R)
    chord = R * (1 - math.cos(math.radians(1.2)))  # icosphere level 6: edges under 1.2 degrees
    far = np.full((1, 3), 10.0)  # no contact patch near the box
    X_PO = np.eye(4)
    for spacing in (0.004, 0.002):
        gap = link_clearances(
            hand, np.zeros(1), sphere, X_PO, contacts_O=far, shape_spacing=spacing
        )
        assert piece_names(hand) == ["palm.box[0]"]
        exact = (c - h) - R  # the face centre at x = c - h is the deepest surface point
        assert exact - 1e-9 <= gap[0] <= exact + covering_radius(spacing) + chord
    # moved 1 cm clear of the sphere: clearance 1 cm (the nearest face is flat)
    hand = _box_hand([R + h + 0.01, 0, 0], [h, h, h])
    gap = link_clearances(hand, np.zeros(1), sphere, X_PO, contacts_O=far)
    assert 0.01 - 1e-9 <= gap[0] <= 0.01 + 2e-4  # the face's nearest sample: 2.8 mm off-axis


def test_only_the_contact_patch_is_exempt():
    """A capsule link lying 1 mm inside a flat face: counted, unless its ball reaches into
    the contact patch of its finger."""
    joint = Joint("j", "revolute", np.eye(4), np.array([0.0, 1.0, 0.0]), -1.0, 1.0)
    tip = np.eye(4)
    tip[:3, 3] = [0.04, 0, 0]
    link = Capsule(0, np.array([0.0, 0, 0]), np.array([0.03, 0, 0]), 0.006)
    finger = Finger("f", (joint,), tip, Fingertip("sphere", 0.009, 0.003), capsules=(link,))
    hand = Hand("one", (finger,))
    slab = trimesh.creation.box((0.2, 0.2, 0.02))  # top face at z = 0.01
    X_PO = np.eye(4)
    X_PO[2, 3] = -0.01 - 0.005  # face at z = -0.005: the capsule (r 6 mm) 1 mm inside
    far = np.array([[1.0, 0, 0]])
    gap = link_clearances(hand, np.zeros(1), slab, X_PO, contacts_O=far)
    assert gap[0] == pytest.approx(-0.001, abs=1e-9)
    # a contact under the capsule's end: that end's samples are exempt, the rest is not
    near = np.array([[0.03, 0, 0.01]])  # in O: on the slab's top face, under the end
    gap = link_clearances(hand, np.zeros(1), slab, X_PO, contacts_O=near)
    assert gap[0] == pytest.approx(-0.001, abs=1e-9)
    # the whole capsule within reach of the patch (a short link): exempt
    short = Capsule(0, np.array([0.03, 0, 0]), np.array([0.031, 0, 0]), 0.006)
    hand = Hand("one", (Finger("f", (joint,), tip, Fingertip("sphere", 0.009, 0.003),
                               capsules=(short,)),))  # fmt: skip
    gap = link_clearances(hand, np.zeros(1), slab, X_PO, contacts_O=near)
    assert np.isinf(gap[0])


def test_a_hand_without_link_geometry_is_refused_unless_fingertip_only():
    from planner.plan import PlanOptions, plan

    three = load_hand("three-finger")
    bare = Hand(
        "bare",
        tuple(Finger(f.name, f.joints, f.tip, f.fingertip) for f in three.fingers),
    )
    with pytest.raises(ValueError, match=r"no collision geometry (?s:.)*fingertip_only=True"):
        plan("sample:box", bare, "lift_and_place", PlanOptions(candidates=8, refine=0))
    result = plan(
        "sample:box",
        bare,
        "lift_and_place",
        PlanOptions(candidates=64, refine=0, fingertip_only=True),
    )
    assert result.fingertip_only
    assert result.to_dict()["fingertip_only"] is True


def test_the_scene_draws_the_collision_shapes():
    """The GLB scene's palm node is the palm's box, where the hand puts it (in O)."""
    from planner.render.scene import grasp_scene

    hand = _box_hand([0.03, 0.0, 0.0], [0.01, 0.02, 0.005])
    X_PO = np.eye(4)
    X_PO[:3, 3] = [0.0, 0.0, 0.1]  # O 10 cm above the palm origin: the box at z = -0.1 in O
    ball = trimesh.creation.icosphere(radius=0.02)
    scene = grasp_scene(ball, hand, np.zeros(1), X_PO, [[0, 0, -0.02]], [[0, 0, -1]], [0.5])
    palm = scene.geometry["palm"]
    np.testing.assert_allclose(
        palm.bounds, [[0.02, -0.02, -0.105], [0.04, 0.02, -0.095]], atol=1e-12
    )
    assert palm.volume == pytest.approx(0.02 * 0.04 * 0.01, rel=1e-9)
