"""Link and palm capsules against an object mesh."""

import numpy as np
import pytest
import trimesh

from planner.geometry.mesh import load_mesh
from planner.hands.collision import (
    capsule_names,
    fingertip_clearances,
    in_collision,
    link_clearances,
)
from planner.hands.description import load_hand
from planner.hands.ik import solve_ik
from planner.hands.kinematics import forward_kinematics, joint_frames


@pytest.fixture(scope="module")
def hand():
    return load_hand("three-finger")


def pose(p):
    X = np.eye(4)
    X[:3, 3] = p
    return X


def test_a_link_through_a_box_collides_and_a_clear_posture_does_not(hand):
    q = np.array([0.0, 0.4, 0.6] * 3)
    frames = joint_frames(hand, q)
    middle = frames[0][1, :3, :3] @ [0, 0, 0.025] + frames[0][1, :3, 3]  # finger 1's proximal
    box = trimesh.creation.box((0.02, 0.02, 0.02))
    gaps = dict(zip(capsule_names(hand), link_clearances(hand, q, box, pose(middle)), strict=True))
    assert gaps["finger1.finger1_2[0]"] < -0.009  # the axis runs through the box's middle
    assert in_collision(hand, q, box, pose(middle))
    assert gaps["finger2.finger2_2[0]"] > 0 and gaps["thumb.thumb_2[0]"] > 0
    assert not in_collision(hand, q, box, pose([0.0, 0.0, 0.5]))
    # batched over postures and poses, one answer each
    flags = in_collision(hand, np.stack([q, q]), box, np.stack([pose(middle), pose([0, 0, 0.5])]))
    assert flags.tolist() == [True, False]


def test_clearance_of_the_palm_from_a_flat_face_is_exact(hand):
    """Palm capsules lie at z = -0.012 with radius 0.012: a box whose top face is at
    z = -0.05 leaves 0.05 - 0.024 = 0.026 between them (the closest points are on a face)."""
    box = trimesh.creation.box((0.2, 0.2, 0.02))
    gaps = link_clearances(hand, np.zeros(9), box, pose([0, 0, -0.06]))
    assert np.allclose(gaps[:3], 0.026, atol=1e-12)
    assert np.all(gaps[3:] > 0.026)


def test_fingertips_touching_their_contacts_are_not_collisions(hand):
    """A sphere grasped by IK: every fingertip surface touches it, no link collides."""
    radius = 0.025
    directions = np.array([[0.03, 0.025, 0.0], [0.03, -0.025, 0.0], [-1.0, 0.0, 0.0]])
    n = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
    X_PO = pose([0, 0, 0.09])
    result = solve_ik(hand, X_PO, radius * n, n)
    assert result.success
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    tips = forward_kinematics(hand, result.q)[:, :3, 3] - X_PO[:3, 3]
    assert np.allclose(np.linalg.norm(tips, axis=-1), radius + 0.009)  # touching
    assert not in_collision(hand, result.q, sphere, X_PO, tip_tolerance=1e-4)
    assert np.all(link_clearances(hand, result.q, sphere, X_PO) > 0)
    # only the contact patch is exempt: with contacts far away every sample counts, still clear
    far = np.full((3, 3), 10.0)
    assert np.all(link_clearances(hand, result.q, sphere, X_PO, contacts_O=far) > 0)
    # the mesh's facets lie inside the true sphere by at most ~0.3 mm: tips just touch it
    assert np.all(np.abs(fingertip_clearances(hand, result.q, sphere, X_PO)) < 3e-4)
    # a 5 mm larger object: the fingertips sit 5 mm deep; only the fingertip check sees it
    larger = trimesh.creation.icosphere(subdivisions=4, radius=radius + 0.005)
    assert np.allclose(fingertip_clearances(hand, result.q, larger, X_PO), -0.005, atol=3e-4)
    assert in_collision(hand, result.q, larger, X_PO, tip_tolerance=1e-3)
    assert not in_collision(hand, result.q, larger, X_PO)


def test_planar_example_3_8_hand_on_a_box():
    """Figure 12's fingers hold a 2 x 1 box at its sides; the point fingertips touch it."""
    hand = load_hand("planar-two-finger")
    theta11 = np.radians(30.0)
    q = np.array([theta11, np.pi - 2 * theta11, np.pi - theta11, np.pi - 2 * theta11])
    box = trimesh.creation.box((2.0, 1.0, 1.0))
    X_PO = pose([0.0, 2 * np.sin(theta11), 0.0])
    assert not in_collision(hand, q, box, X_PO)
    assert in_collision(hand, q, box, pose([0.0, 2 * np.sin(theta11) - 1.2, 0.0]))


def test_object_mesh_is_accepted_and_bad_meshes_are_refused(hand, tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box((0.02, 0.02, 0.02)).export(path)
    obj = load_mesh(path)
    assert link_clearances(hand, np.zeros(9), obj, pose([0, 0, 0.3])).shape == (12,)
    with pytest.raises(TypeError, match=r"trimesh\.Trimesh or ObjectMesh"):
        link_clearances(hand, np.zeros(9), "box.stl", np.eye(4))


@pytest.mark.parametrize("name", ["three-finger", "parallel-jaw"])
def test_spared_queries_keep_the_least_clearance_exact_and_the_rest_bounded(name):
    """``least`` spares the pieces whose Lipschitz lower bound exceeds another piece's
    clearance, ``cutoff`` those that cannot come within it: the least clearance of every
    posture is the exact one, the clearances below the cutoff are exact, and every spared
    value is a lower bound of the exact one."""
    hand = load_hand(name)
    mesh = load_mesh("sample:mug")
    q, X = _random_postures(hand, 48, seed=3, height=0.08)
    exact = link_clearances(hand, q, mesh, X)
    least = link_clearances(hand, q, mesh, X, least=True)
    np.testing.assert_array_equal(least.min(axis=1), exact.min(axis=1))
    assert np.all(least <= exact)
    assert np.any(least < exact), "some pieces were spared"
    cut = link_clearances(hand, q, mesh, X, cutoff=0.01)
    below = exact < 0.01
    np.testing.assert_array_equal(cut[below], exact[below])
    assert np.all(cut[~below] >= 0.01) and np.all(cut <= exact)
    assert np.any(exact < 0) and np.any(exact > 0.01), "postures inside and clear of the mug"


def test_a_screening_decides_every_posture_as_the_exact_clearances_do():
    """``decided_below`` stops querying a posture once one representative sample clears the
    object by less: every posture is on the same side of the threshold as with exact
    clearances, and those above it keep their exact least clearance."""
    hand = load_hand("three-finger")
    mesh = load_mesh("sample:mug")
    q, X = _random_postures(hand, 64, seed=5, height=0.09)
    exact = link_clearances(hand, q, mesh, X).min(axis=1)
    for threshold in (0.0, 0.004):
        screened = link_clearances(hand, q, mesh, X, decided_below=threshold).min(axis=1)
        np.testing.assert_array_equal(screened < threshold, exact < threshold)
        clear = exact >= threshold
        np.testing.assert_array_equal(screened[clear], exact[clear])
        assert 0 < clear.sum() < len(q), "postures on both sides of the threshold"


def _random_postures(hand, count: int, seed: int, height: float):
    """Random postures within the limits and object poses scattered 3 cm around ``height``
    along the palm's z: some postures inside the object, some clear of it."""
    from planner.hands.ik_solver import joint_limits

    rng = np.random.default_rng(seed)
    lower, upper = joint_limits(hand)
    q = rng.uniform(lower, upper, size=(count, hand.dof))
    X = np.broadcast_to(np.eye(4), (count, 4, 4)).copy()
    X[:, :3, 3] = rng.normal(scale=0.03, size=(count, 3)) + np.array([0.0, 0.0, height])
    return q, X


@pytest.mark.parametrize("name", ["three-finger", "parallel-jaw"])
def test_the_sample_hierarchy_bounds_every_group(name):
    """Each level of the hierarchy partitions the samples into groups within one piece, and
    a group's spread bounds ``|s - rep| + rho_s`` over its samples (what makes
    ``sd(rep) - spread`` a lower bound of its clearances); the finer levels have more,
    tighter groups."""
    from planner.hands.collision import GROUP_CELLS, _samples

    samples = _samples(load_hand(name), None)
    assert len(samples.levels) == 1 + len(GROUP_CELLS)
    np.testing.assert_array_equal(samples.levels[0].group, samples.owner)
    for level in samples.levels:
        assert sorted(level.order) == list(range(len(samples.local)))
        for g, rep in enumerate(level.reps):
            members = np.flatnonzero(level.group == g)
            assert rep in members and len(set(samples.owner[members])) == 1
            reach = np.linalg.norm(samples.local[members] - samples.local[rep], axis=1)
            assert np.all(reach + samples.radius[members] <= level.spread[g] + 1e-15)
    sizes = [len(level.reps) for level in samples.levels]
    assert sizes == sorted(sizes) and sizes[-1] > sizes[0]
    spreads = [level.spread.max() for level in samples.levels]
    assert spreads[-1] < spreads[0]
