"""The planner on the real YCB objects (issue 5's acceptance test), every grasp re-checked.

Every test here is slow: it plans on the 78 YCB meshes (fetched once into
``$GRASP_PLANNER_CACHE`` when set, else into a temporary cache, as ``tests/test_ycb.py`` does)
and, for the Allegro hand, on the vendored URDF (``planner.hands.vendor``).

Nothing the planner reports about a grasp is trusted. Each returned grasp is re-checked from
its contacts, joint values and object pose alone, with independent code paths:

- the contacts lie on the ORIGINAL file mesh (frame M) within 1e-4 m
  (``trimesh.proximity.closest_point``), and ``points_O = X_OM points_M``;
- forward kinematics mapped into O by ``inv(X_PO)`` puts each fingertip sphere centre at
  ``point + r * outward normal`` within 1e-4 m;
- no link or palm piece is inside the object: ``trimesh.proximity.signed_distance`` (not the
  planner's libigl path) at the swept-sphere samples of :mod:`planner.hands.collision`
  (capsule axis points minus the radius; the surface points of boxes, cylinders and meshes,
  such as the Allegro's link boxes), is >= -1e-6 m outside the contact patches that module
  exempts; no fingertip sphere sinks deeper than the planner's documented 5e-4 m tolerance;
- the PM equals, to 1e-6 relative, ``pm_task`` of :func:`planner.evaluate.evaluate_grasp`
  given the contacts (with the grasp's tangents, so that the rows of J_h match), the task,
  gamma, the mass and the task frame's orientation in O;
- the plan's JSON, given to the evaluator as a user would (``grasp-planner evaluate
  PLAN.json --top N``: :func:`planner.evaluate.plan_evaluation_input`), gives back every
  measure the plan reports to 1e-9 relative, with J_h computed again from the posture.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner.evaluate import evaluate_grasp, plan_evaluation_input
from planner.geometry import ycb
from planner.geometry.mesh import load_mesh
from planner.hands import vendor
from planner.hands.collision import _excluded, _sample_points, _samples
from planner.hands.description import load_hand
from planner.hands.kinematics import forward_kinematics
from planner.hands.mjcf import hand_from_mjcf
from planner.plan import PlanOptions, plan
from planner.tasks import get_task
from tests.test_plan_evaluate import SHARED

pytestmark = pytest.mark.slow

TASKS = ("lift_and_place", "pour", "hand_over")
"""Three spatial library tasks, all with a gravity term (the mass comes from the mesh)."""
SUBSET = (
    "002_master_chef_can",
    "004_sugar_box",
    "006_mustard_bottle",
    "011_banana",
    "013_apple",
    "025_mug",
    "035_power_drill",
    "077_rubiks_cube",
)
"""Objects of the smaller test (four-finger and Allegro hands)."""
ON_MESH_TOL = 1e-4
TIP_TOL = 1e-4
LINK_TOL = 1e-6
TIP_DEPTH_TOL = 5e-4  # planner.plan.TIP_TOLERANCE, as documented there
PM_RTOL = 1e-6
OPTIONS = PlanOptions(seed=0, time_budget=20.0)
"""Default options but a generous time budget, so that what is found does not depend on how
busy the CI machine is (the budget is wall-clock; benchmarks/bench_plan.py measures the
defaults)."""


@pytest.fixture(scope="module")
def cache() -> Path:
    """The cache the YCB meshes (and vendor hands) live in: ``$GRASP_PLANNER_CACHE`` when
    set, else a fresh temporary folder (as tests/test_ycb.py)."""
    given = os.environ.get("GRASP_PLANNER_CACHE")
    if given:
        return Path(given)
    import tempfile

    return Path(tempfile.mkdtemp(prefix="grasp-planner-cache-"))


@pytest.fixture(scope="module")
def ycb_meshes(cache) -> dict:
    ycb.fetch_ycb(cache)  # returns at once when already fetched
    ids = ycb.ycb_ids(cache)
    assert len(ids) == 78
    return {i: load_mesh(str(ycb.ycb_path(i, cache))) for i in ids}


@pytest.fixture(scope="module")
def allegro(cache):
    # the MJCF model: link boxes and capsule fingertips (the importer keeps every shape)
    models = vendor.fetch_vendor_models(cache)
    return hand_from_mjcf(models["allegro_right_mjcf"], **vendor.VENDOR_HANDS["allegro_right_mjcf"])


# --------------------------------------------------------------------------------------------
# the independent re-checks
# --------------------------------------------------------------------------------------------


def recheck(result, obj, hand) -> list[str]:
    """Every problem found with every grasp of ``result`` (empty when all is well)."""
    problems = []
    document = json.loads(json.dumps(result.to_dict()))  # what plan --out writes
    for rank, grasp in enumerate(result.top):
        for why in recheck_grasp(result, grasp, obj, hand):
            problems.append(f"top[{rank}] ({grasp.stage}): {why}")
        for why in recheck_evaluation(document, rank, hand):
            problems.append(f"top[{rank}] ({grasp.stage}): {why}")
    if result.found and result.grasp is not result.top[0]:
        problems.append("grasp is not top[0]")
    return problems


def recheck_grasp(result, grasp, obj, hand) -> list[str]:
    problems = []
    X_MO = np.asarray(result.X_MO, dtype=float)
    X_OM = np.linalg.inv(X_MO)
    mesh_M = obj.mesh
    # contacts on the file's mesh, and the two frames consistent
    _, dist, _ = trimesh.proximity.closest_point(mesh_M, grasp.points_M)
    if dist.max() > ON_MESH_TOL:
        problems.append(f"contact {dist.max():.2e} m off the mesh")
    points_O = grasp.points_M @ X_OM[:3, :3].T + X_OM[:3, 3]
    if np.abs(points_O - grasp.points_O).max() > ON_MESH_TOL:
        problems.append("points_O != X_OM points_M")
    normals_O = np.asarray(grasp.normals_O)
    if np.abs(np.linalg.norm(normals_O, axis=1) - 1).max() > 1e-9:
        problems.append("normals not unit")
    # the outward normal points out of the mesh: a point just outside is outside
    mesh_O = mesh_M.copy()
    mesh_O.apply_transform(X_OM)
    probe = grasp.points_O + 2e-3 * normals_O
    if np.any(trimesh.proximity.signed_distance(mesh_O, probe) > 0):
        problems.append("a normal points into the object")
    # fingertips at the contacts
    q = np.asarray(grasp.q, dtype=float)
    X_OP = np.linalg.inv(grasp.X_PO)
    tips_P = forward_kinematics(hand, q)[..., :3, 3]
    tips_O = tips_P @ X_OP[:3, :3].T + X_OP[:3, 3]
    radii = np.array([f.fingertip.radius for f in hand.fingers])
    centres = grasp.points_O + radii[:, None] * normals_O
    tip_error = np.linalg.norm(tips_O - centres, axis=1).max()
    if tip_error > TIP_TOL:
        problems.append(f"fingertip {tip_error:.2e} m from its contact")
    # no link inside the object (trimesh's signed distance: positive inside)
    if hand.has_link_geometry:
        samples = _samples(hand, None)
        points_P = _sample_points(hand, q, samples)
        points_SO = points_P @ X_OP[:3, :3].T + X_OP[:3, 3]
        inside = np.concatenate(  # in chunks: trimesh's query grows with points x faces
            [trimesh.proximity.signed_distance(mesh_O, chunk)
             for chunk in np.array_split(points_SO, max(1, len(points_SO) // 256))]
        )  # fmt: skip
        clearance = -inside - samples.radius
        contacts_P = grasp.points_O @ grasp.X_PO[:3, :3].T + grasp.X_PO[:3, 3]
        skip = _excluded(hand, points_P, contacts_P, samples)
        clearance = np.where(skip, np.inf, clearance)
        if clearance.min() < -LINK_TOL:
            worst = int(np.argmin(clearance))
            problems.append(
                f"piece {samples.owner[worst]} is {-clearance[worst]:.2e} m inside the object"
            )
    depth = trimesh.proximity.signed_distance(mesh_O, tips_O) - radii  # > 0: sunk in
    if depth.max() > TIP_DEPTH_TOL:
        problems.append(f"a fingertip is {depth.max():.2e} m inside the object")
    # PM re-computed by the JSON evaluator
    task = get_task(result.task)
    R_OT = X_MO[:3, :3].T if task.frame == "mesh_at_com" else np.eye(3)
    data = {
        "contacts": [
            {
                "point": grasp.points_O[i].tolist(),
                "normal": normals_O[i].tolist(),
                "tangent": np.asarray(grasp.frames_O)[i][:, 0].tolist(),
            }
            for i in range(len(hand.fingers))
        ],
        "normals": "outward",
        "contact_model": result.contact_model,
        "mu": float(result.mu0),
        "mu_torsion": float(result.mu_torsion0),
        "task": result.task,
        "gamma": float(result.gamma),
        "mass": float(result.mass),
        "task_frame_rotation": R_OT.tolist(),
        "J_h": np.asarray(grasp.J_h).tolist(),
    }
    pm = evaluate_grasp(data)["pm_task"]
    # the task PM from these inputs; any other measure (the epsilon of a gripper, which needs
    # each contact's narrowed mu_e) is compared by recheck_evaluation, with the plan's inputs
    if result.measure == "task" and not np.isclose(pm, grasp.pm, rtol=PM_RTOL, atol=0.0):
        problems.append(f"PM {grasp.pm!r} but the evaluator gives {pm!r}")
    return problems


def recheck_evaluation(document: dict, rank: int, hand) -> list[str]:
    """The plan's own measures of grasp ``rank`` against ``grasp-planner evaluate``'s."""
    out = evaluate_grasp(plan_evaluation_input(document, rank, hand=hand))
    measures = document["top"][rank]["measures"]
    problems = [
        f"evaluate gives {key} = {out[key]!r}, the plan {measures[key]!r}"
        for key in SHARED
        if not np.isclose(out[key], measures[key], rtol=1e-9, atol=1e-12)
    ]
    if out["force_closure"] is not measures["force_closure"]:
        problems.append("evaluate and the plan disagree on force closure")
    if abs(out["tip_residual"] - measures["ik_residual"]) > 1e-12:
        problems.append(f"tip residual {out['tip_residual']!r}, IK {measures['ik_residual']!r}")
    return problems


def run_plans(meshes: dict, ids, hand, tasks) -> list[dict]:
    rows = []
    for ycb_id in ids:
        for task in tasks:
            start = time.perf_counter()
            result = plan(meshes[ycb_id], hand, task, OPTIONS)
            seconds = time.perf_counter() - start
            rows.append({"object": ycb_id, "task": task, "result": result, "seconds": seconds})
    return rows


def check_rows(rows, meshes, hand, min_found: float) -> None:
    failures = [r for r in rows if not r["result"].found]
    found = len(rows) - len(failures)
    seconds = np.array([r["seconds"] for r in rows])
    print(
        f"\n{hand.name}: {found}/{len(rows)} plans found a grasp; wall time per plan "
        f"median {np.median(seconds):.2f} s, max {seconds.max():.2f} s, total {seconds.sum():.0f} s"
    )
    for r in failures:
        print(f"  not found: {r['object']} / {r['task']}: {r['result'].reason}")
    problems = []
    for r in rows:
        result = r["result"]
        if not result.found:
            if not result.reason:
                problems.append(f"{r['object']} / {r['task']}: no grasp and no reason")
            continue
        for why in recheck(result, meshes[r["object"]], hand):
            problems.append(f"{r['object']} / {r['task']} seed 0: {why}")
    for p in problems:
        print("  RECHECK FAILED", p)
    assert not problems, problems
    assert found >= min_found * len(rows), f"{found}/{len(rows)} found"


# --------------------------------------------------------------------------------------------
# the tests
# --------------------------------------------------------------------------------------------


THREE_FINGER_FOUND = 0.80
"""Issue 5 asked for 90% with a hand model that exempted a 17 mm ball around each fingertip
and never checked one finger against another. With the hand's real geometry (issue 13: only
the contact patch exempt, fingers and palm checked against each other, MuJoCo's exact
distances) 195 of the 234 plans find a grasp (83%, measured 2026-12-16): the 13 objects that
fail are small or thin (marbles, Lego Duplo, wood blocks, chain, clamps, toy airplanes, the
adjustable wrench) or the 14 cm soccer ball, where the links cannot clear the object."""
OTHER_HANDS_FOUND = 0.5
"""Measured 6 of 8 for each (2026-12-16) with the real geometry; some plans end on the time
budget on a busy machine, hence the margin."""


def test_three_finger_plans_on_all_ycb_objects(ycb_meshes):
    """Issue 5's acceptance, with issue 13's real geometry: 78 objects x 3 tasks with the
    three-finger hand, default options (a 20 s budget), seed 0: at least
    :data:`THREE_FINGER_FOUND` found, every failure with a reason, every grasp re-checked."""
    hand = load_hand("three-finger")
    rows = run_plans(ycb_meshes, sorted(ycb_meshes), hand, TASKS)
    assert len(rows) == 234
    check_rows(rows, ycb_meshes, hand, THREE_FINGER_FOUND)


@pytest.mark.parametrize("which", ["four-finger", "allegro"])
def test_other_hands_plan_on_ycb_subset(ycb_meshes, request, which):
    """The four-finger built-in hand and the imported Allegro MJCF (its link boxes, capsule
    fingertips with their usable side) on 8 YCB objects, one task: at least
    :data:`OTHER_HANDS_FOUND` found, every grasp re-checked against the real geometry."""
    hand = load_hand(which) if which != "allegro" else request.getfixturevalue("allegro")
    rows = run_plans(ycb_meshes, SUBSET, hand, ("lift_and_place",))
    check_rows(rows, ycb_meshes, hand, OTHER_HANDS_FOUND)


def test_allegro_postures_placed_first_survive_far_more_often(ycb_meshes, allegro):
    """With the Allegro's long fingers, contact sets drawn first are reached by postures that
    touch with a fingertip's back or push a link into the object; hands placed first
    (planner.posture_sampling) keep many more of their IK solutions (apple: about 1 in 5
    against 1 in 100 when measured)."""
    from planner import stage1
    from planner.problem import planning_problem
    from planner.search import StageCounts

    problem = planning_problem(
        ycb_meshes["013_apple"], allegro, "lift_and_place", PlanOptions(seed=0)
    )
    batcher = stage1._Batcher.of(problem)
    found = stage1.Candidates.empty(len(allegro.fingers), allegro.dof, 3)
    rng = np.random.default_rng(0)
    found = stage1._posture_batch(batcher, 256, found, StageCounts(), {}, rng)
    stage1._contact_batch(batcher, 128, found, StageCounts(), {}, rng, 0)
    contact_rate, posture_rate = np.array(batcher.survived) / np.array(batcher.tried)
    assert batcher.survived[1] >= 10 and posture_rate > 5 * contact_rate
