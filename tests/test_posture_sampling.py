"""Stage 1's posture-first sampler (planner.posture_sampling) and how a batch is shared
between it and the contact-first one (planner.stage1._Batcher): each contact is the pool
point nearest its fingertip at the posture that made the set, the hand is placed across an
antipodal chord, and the share follows each sampler's survivors per IK problem."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from planner import stage1
from planner.geometry.mesh import load_mesh
from planner.hands.ik_solver import joint_limits
from planner.hands.kinematics import forward_kinematics
from planner.plan import PlanOptions
from planner.posture_sampling import CURLS, posture_contact_sets
from planner.problem import planning_problem
from planner.search import StageCounts, hand_geometry


@pytest.fixture(scope="module")
def problem():
    return planning_problem("sample:sphere", "four-finger", "lift_and_place", PlanOptions(seed=0))


@pytest.fixture(scope="module")
def drawn(problem):
    geometry = hand_geometry(problem.hand)
    weights = np.ones(len(problem.model))
    return posture_contact_sets(
        problem.model, problem.hand, geometry, 64, weights, np.random.default_rng(5)
    )


def _tips_O(hand, q0, X_PO):
    tips_P = forward_kinematics(hand, q0)[..., :3, 3]
    X_OP = np.linalg.inv(X_PO)
    return np.einsum("bij,bkj->bki", X_OP[:, :3, :3], tips_P) + X_OP[:, None, :3, 3]


def test_each_contact_is_the_pool_point_nearest_its_fingertip(problem, drawn):
    sets, q0, X_PO = drawn
    points = problem.model.points
    assert len(sets) >= 48  # of 64: the sphere's every point has an antipode
    tips = _tips_O(problem.hand, q0, X_PO)
    brute = np.argmin(np.linalg.norm(tips[:, :, None] - points[None, None], axis=-1), axis=-1)
    np.testing.assert_array_equal(sets, brute)
    assert all(len(set(s)) == len(problem.hand.fingers) for s in sets)  # one finger a point


def test_the_posture_is_one_curl_of_every_joint(problem, drawn):
    _, q0, _ = drawn
    lo, hi = joint_limits(problem.hand)
    moving = hi > lo
    curl = (q0[:, moving] - lo[moving]) / (hi - lo)[moving]
    np.testing.assert_allclose(curl, curl[:, :1].repeat(moving.sum(), axis=1), atol=1e-12)
    assert np.all((curl >= CURLS[0]) & (curl <= CURLS[1]))


def test_the_hand_is_placed_across_an_antipodal_chord(problem, drawn):
    """The fingertips' centroid at the midpoint of a pool point and its antipode, and the
    hand's opposition axis along the chord between them (rotation and translation of X_PO
    checked against the pool, independently of how they were built)."""
    _, q0, X_PO = drawn
    model = problem.model
    geometry = hand_geometry(problem.hand)
    has = np.flatnonzero(model.partner >= 0)
    mid = 0.5 * (model.points[has] + model.points[model.partner[has]])
    chord = model.points[model.partner[has]] - model.points[has]
    chord /= np.linalg.norm(chord, axis=1, keepdims=True)
    centroid = _tips_O(problem.hand, q0, X_PO).mean(axis=1)
    opposition_O = np.einsum("bji,j->bi", X_PO[:, :3, :3], geometry.opposition)
    for c, o in zip(centroid, opposition_O, strict=True):
        at = np.flatnonzero(np.linalg.norm(mid - c, axis=1) < 1e-9)
        assert at.size, "no chord midpoint at the fingertips' centroid"
        assert np.max(chord[at] @ o) == pytest.approx(1.0, abs=1e-9)


def test_the_posture_share_follows_the_survivors_per_ik_problem(problem):
    batcher = stage1._Batcher.of(problem)
    assert batcher.posture_share() == 0.5  # nothing seen yet: half each
    batcher.tally(0, 1000, 1)
    batcher.tally(1, 100, 30)
    assert batcher.posture_share() == stage1.POSTURE_SHARE[1]  # at its ceiling
    even = stage1._Batcher.of(problem)
    even.tally(0, 92, 9)  # (9 + 1) / (92 + 8) against (1 + 1) / (12 + 8): 0.1 each
    even.tally(1, 12, 1)
    assert even.posture_share() == pytest.approx(0.5)
    worse = stage1._Batcher.of(problem)
    worse.tally(0, 100, 50)
    worse.tally(1, 1000, 0)
    assert worse.posture_share() == stage1.POSTURE_SHARE[0]  # its floor
    planar = replace(batcher, problem=SimpleNamespace(planar=True, hand=problem.hand))
    assert planar.posture_share() == 0.0 and planar.placed(128) == 0


@pytest.mark.parametrize("rates", [(1, 30), (50, 0), (9, 1)])
def test_after_the_first_batch_each_goes_whole_to_the_sampler_short_of_its_share(problem, rates):
    batcher = stage1._Batcher.of(problem)
    assert batcher.placed(128) == 64  # the first batch: both samplers
    batcher.tally(0, 100, rates[0])
    batcher.tally(1, 100, rates[1])
    share = batcher.posture_share()
    placed = [batcher.placed(128) for _ in range(64)]
    assert set(placed) <= {0, 128}  # one sampler a batch
    drawn = 64 + sum(placed)
    assert drawn / (128 * 65) == pytest.approx(share, abs=128 / (128 * 65))
    assert batcher.given == [128 * 65 - drawn, drawn]


def test_a_posture_batch_counts_every_set_once(problem):
    batcher = stage1._Batcher.of(problem)
    counts, timings = StageCounts(), {}
    found = stage1.Candidates.empty(len(problem.hand.fingers), problem.hand.dof, 3)
    found = stage1._posture_batch(batcher, 96, found, counts, timings, np.random.default_rng(1))
    c = counts.to_dict()
    dropped = ("unreachable", "not_closure", "ik_failed", "off_pad", "collision",
               "self_collision", "zero_measure")  # fmt: skip
    assert c["tried"] == c["sampled"] == 96  # every draw, kept or dropped, is counted
    assert sum(c[key] for key in dropped) + c["scored"] == c["tried"]
    assert c["scored"] == len(found.pm) == batcher.survived[1]
    assert batcher.tried[1] == c["tried"] - c["unreachable"] - c["not_closure"]


def test_a_chord_the_hand_cannot_close_across_gives_no_set():
    """On a box twenty times the hand's size every chord is longer than the hand's widest
    opposition: nothing is drawn, and stage 1 counts every draw as unreachable."""
    huge = planning_problem(
        load_mesh("sample:box", scale=20.0), "four-finger", "lift_and_place", PlanOptions(seed=0)
    )
    geometry = hand_geometry(huge.hand)
    chords = np.linalg.norm(huge.model.points - huge.model.points[huge.model.partner], axis=1)
    assert chords.min() > geometry.upper[geometry.opposer].max()
    sets, q0, X = posture_contact_sets(
        huge.model, huge.hand, geometry, 64, np.ones(len(huge.model)), np.random.default_rng(0)
    )
    assert len(sets) == len(q0) == len(X) == 0
    batcher = stage1._Batcher.of(huge)
    counts = StageCounts()
    empty = stage1.Candidates.empty(len(huge.hand.fingers), huge.hand.dof, 3)
    stage1._posture_batch(batcher, 64, empty, counts, {}, np.random.default_rng(0))
    assert counts.sampled == counts.tried == counts.unreachable == 64
