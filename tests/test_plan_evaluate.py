"""A plan's grasp evaluated: ``planner.evaluate`` (core, ``grasp-planner evaluate PLAN.json``
and ``GET /v1/plans/{id}/evaluation``) gives back every measure the plan computed, to 1e-9,
with the plan's curvature-narrowed friction per contact, its torque scale and its task frame;
and every way of asking for a grasp that is not there is refused, naming what is wrong."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner.cli import main
from planner.evaluate import evaluate_grasp, plan_evaluation_input
from planner.hands.description import load_hand
from planner.hands.description_writer import hand_to_dict
from planner.plan import PlanOptions, plan
from planner.serialize import jsonable

SHARED = (
    "mu_t_task",
    "mu_w_task",
    "mu_t_minmax",
    "mu_w_minmax",
    "mu_t_volume",
    "mu_w_volume",
    "sigma_min_G",
    "isotropy",
    "epsilon_l1",
    "pm_task",
    "pm_minmax",
    "pm_volume",
    "pm",
    "force_closure_margin",
)
"""The measures a plan's grasp carries and an evaluation gives: they must agree."""


def as_json(result) -> dict:
    """What a user holds: the plan written to JSON and read back."""
    return json.loads(json.dumps(jsonable(result.to_dict())))


def assert_same_measures(out: dict, grasp: dict) -> None:
    """Every measure both give, to 1e-9 relative, and the ranking PM."""
    measures = grasp["measures"]
    assert set(SHARED) <= set(measures) and set(SHARED) <= set(out)
    for key in SHARED:
        assert out[key] == pytest.approx(measures[key], rel=1e-9, abs=1e-12), key
    assert out["pm"] == pytest.approx(grasp["pm"], rel=1e-9, abs=1e-12)
    assert out["force_closure"] is measures["force_closure"]


def assert_plan_measures(out: dict, grasp: dict, *, posture: bool = True) -> None:
    """The same measures, G, and with a posture J_h and the fingertips' residual."""
    assert_same_measures(out, grasp)
    np.testing.assert_allclose(out["G"], grasp["G"], rtol=0, atol=1e-12)
    if posture:  # J_h computed again from q and X_PO, and the plan's IK residual apart
        np.testing.assert_allclose(out["J_h"], grasp["J_h"], rtol=0, atol=1e-10)
        assert out["tip_residual"] == pytest.approx(grasp["measures"]["ik_residual"], abs=1e-12)
    else:
        assert "tip_residual" not in out


@pytest.fixture(scope="module")
def mug_plan():
    """Curved surfaces: each contact's mu_e narrowed by its own curvature (Appendix A), a
    refined grasp first, a mesh_at_com task whose frame is not O's."""
    result = plan("sample:mug", "three-finger", "pour", PlanOptions(candidates=64, seed=0))
    assert result.found
    return as_json(result)


@pytest.fixture(scope="module")
def box_plan():
    options = PlanOptions(candidates=64, refine=0, seed=0)
    return as_json(plan("sample:box", "three-finger", "lift_and_place", options))


def test_every_grasp_of_a_curved_plan_gets_its_plans_measures(mug_plan):
    assert mug_plan["task"] == "pour" and not np.allclose(
        np.asarray(mug_plan["X_MO"])[:3, :3], np.eye(3)
    )
    friction = [c["mu_e"] for g in mug_plan["top"] for c in g["contacts"]]
    assert np.ptp(friction) > 1e-3  # the contacts' friction differs: per-contact mu matters
    assert {g["stage"] for g in mug_plan["top"]} >= {"refined"}
    for i, grasp in enumerate(mug_plan["top"]):
        assert_plan_measures(evaluate_grasp(plan_evaluation_input(mug_plan, i)), grasp)


def test_without_the_plans_friction_torque_scale_or_frame_the_measures_differ(mug_plan):
    """The three things that make an evaluation equal its plan, each left out in turn."""
    grasp = mug_plan["grasp"]
    data = plan_evaluation_input(mug_plan)
    one_mu = {**data, "mu": mug_plan["mu0"]}
    one_mu["contacts"] = [
        {k: v for k, v in c.items() if k not in ("mu", "mu_torsion")} for c in data["contacts"]
    ]
    default_scale = {k: v for k, v in data.items() if k != "torque_scale"}
    no_frame = {**data, "task_frame_rotation": np.eye(3).tolist()}
    assert evaluate_grasp(one_mu)["epsilon_l1"] != pytest.approx(
        grasp["measures"]["epsilon_l1"], rel=1e-6
    )
    assert evaluate_grasp(default_scale)["epsilon_l1"] != pytest.approx(
        grasp["measures"]["epsilon_l1"], rel=1e-6
    )
    assert evaluate_grasp(no_frame)["pm"] != pytest.approx(grasp["pm"], rel=1e-6)


@pytest.mark.parametrize("measure", ["volume", "epsilon", "minmax"])
def test_the_plans_measure_family_is_the_evaluations_pm(measure):
    options = PlanOptions(candidates=48, refine=0, seed=1, measure=measure)
    result = as_json(plan("sample:box", "three-finger", "lift_and_place", options))
    out = evaluate_grasp(plan_evaluation_input(result))
    assert out["measure"] == measure
    assert_plan_measures(out, result["grasp"])
    expected = out["epsilon_l1"] if measure == "epsilon" else out[f"pm_{measure}"]
    assert out["pm"] == expected


def test_a_plan_without_a_task_evaluates_with_unit_balls():
    options = PlanOptions(candidates=48, refine=0, seed=2)
    result = as_json(plan("sample:box", "three-finger", None, options))
    data = plan_evaluation_input(result)
    assert "task" not in data and "task_frame_rotation" not in data
    assert_plan_measures(evaluate_grasp(data), result["grasp"])


def test_a_hand_from_a_file_is_given_or_its_J_h_stands_in(box_plan, tmp_path):
    description = hand_to_dict(load_hand("three-finger")) | {"name": "my-hand"}
    hand_file = tmp_path / "my-hand.json"
    hand_file.write_text(json.dumps(jsonable(description)))
    renamed = {**box_plan, "hand": "my-hand"}  # a name load_hand does not know
    data = plan_evaluation_input(renamed)
    assert "posture" not in data and data["J_h"] == box_plan["grasp"]["J_h"]
    assert_plan_measures(evaluate_grasp(data), box_plan["grasp"], posture=False)
    given = plan_evaluation_input(renamed, hand=str(hand_file))
    assert_plan_measures(evaluate_grasp(given), box_plan["grasp"])


def test_per_contact_friction_replaces_the_top_level_one(box_plan):
    data = plan_evaluation_input(box_plan)
    uniform = {**data, "mu": 0.7, "mu_torsion": 0.001}
    uniform["contacts"] = [
        {k: v for k, v in c.items() if k not in ("mu", "mu_torsion")} for c in data["contacts"]
    ]
    each = {**data, "mu": 0.2, "mu_torsion": 0.0}  # overridden at every contact
    each["contacts"] = [c | {"mu": 0.7, "mu_torsion": 0.001} for c in uniform["contacts"]]
    assert evaluate_grasp(each) == evaluate_grasp(uniform)
    # one contact with less friction: a smaller cone there, never a larger epsilon
    less = {**uniform, "contacts": [uniform["contacts"][0] | {"mu": 0.1}, *each["contacts"][1:]]}
    assert evaluate_grasp(less)["epsilon_l1"] < evaluate_grasp(uniform)["epsilon_l1"]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"mu": -0.1}, r"contacts\[1\]\.mu: must lie in \[0, 10\]"),
        ({"mu": "high"}, r"contacts\[1\]\.mu: expected a finite number"),
        ({"mu": True}, r"contacts\[1\]\.mu: expected a finite number"),
        ({"mu_torsion": float("nan")}, r"contacts\[1\]\.mu_torsion: expected a finite number"),
        ({"friction": 0.5}, r"contacts\[1\]: unknown field 'friction'"),
    ],
)
def test_bad_per_contact_friction_names_the_contact(box_plan, change, message):
    data = plan_evaluation_input(box_plan)
    data["contacts"][1] |= change
    with pytest.raises(ValueError, match=message):
        evaluate_grasp(data)


def test_bad_measure_is_refused(box_plan):
    with pytest.raises(ValueError, match="measure: unknown 'best'; allowed: task, minmax"):
        evaluate_grasp({**plan_evaluation_input(box_plan), "measure": "best"})


def test_asking_for_a_grasp_that_is_not_there(box_plan):
    with pytest.raises(
        ValueError, match=r"top: must be an integer in \[0, 4\] \(the plan's grasps\), got 5"
    ):
        plan_evaluation_input(box_plan, len(box_plan["top"]))
    with pytest.raises(ValueError, match="top: must be an integer"):
        plan_evaluation_input(box_plan, -1)
    nothing = {**box_plan, "found": False, "top": [], "reason": "not in force closure"}
    with pytest.raises(
        ValueError,
        match=r"plan: no grasp was found \(not in force closure\); there is nothing to evaluate",
    ):
        plan_evaluation_input(nothing)
    with pytest.raises(ValueError, match="plan: expected a plan document"):
        plan_evaluation_input({"contacts": []})


def test_cli_evaluates_a_plans_output(box_plan, tmp_path, capsys):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(box_plan))
    assert main(["evaluate", str(path), "--top", "2", "--with-matrices"]) == 0
    assert_plan_measures(json.loads(capsys.readouterr().out), box_plan["top"][2])
    assert main(["evaluate", str(path), "--top", "7"]) == 2
    assert "top: must be an integer in [0, 4] (the plan's grasps), got 7" in capsys.readouterr().err
    grasp = tmp_path / "grasp.json"
    grasp.write_text(json.dumps(plan_evaluation_input(box_plan)))
    assert main(["evaluate", str(grasp), "--top", "1"]) == 2
    assert "--top and --hand apply to a plan's JSON" in capsys.readouterr().err


def test_cli_plan_out_then_evaluate(tmp_path, capsys):
    """The README's way: plan --out, then evaluate the file as it is."""
    out = tmp_path / "plan.json"
    argv = ["plan", "--mesh", "sample:box", "--task", "lift_and_place", "--out", str(out)]
    assert main([*argv, "--candidates", "48", "--refine", "0"]) == 0
    capsys.readouterr()
    written = json.loads(out.read_text())
    assert main(["evaluate", str(out)]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert "G" not in plain and "J_h" not in plain
    assert_same_measures(plain, written["grasp"])
    assert main(["evaluate", str(out), "--with-matrices"]) == 0
    assert_plan_measures(json.loads(capsys.readouterr().out), written["grasp"])


# --------------------------------------------------------------------------------------------
# GET /v1/plans/{id}/evaluation
# --------------------------------------------------------------------------------------------


@pytest.fixture
def client(tmp_path):
    pytest.importorskip("fastapi")
    from tests.test_api import make_client

    with make_client(tmp_path) as c:
        yield c


def test_api_evaluation_of_a_stored_plan_with_an_uploaded_hand_and_custom_task(client):
    from tests.test_api import CUSTOM_TASK

    description = json.loads(json.dumps(jsonable(hand_to_dict(load_hand("three-finger")))))
    hand = client.post("/v1/hands", json=description | {"name": "uploaded-three"})
    assert hand.status_code == 201, hand.text
    assert client.post("/v1/tasks", json=CUSTOM_TASK).status_code == 201
    body = {
        "mesh": "sample:mug",
        "hand": hand.json()["id"],
        "task": CUSTOM_TASK["id"],
        "options": {"candidates": 64, "refine": 1, "seed": 0},
    }
    served = client.post("/v1/plans?wait=true", json=body)
    assert served.status_code == 201, served.text
    record = served.json()
    assert record["found"], record["reason"]
    for i in range(len(record["top"])):
        response = client.get(f"/v1/plans/{record['id']}/evaluation", params={"top": i})
        assert response.status_code == 200, response.text
        out = response.json()
        assert out["dimension"] == 6 and out["task"] == CUSTOM_TASK["id"]
        assert_plan_measures(out, record["top"][i])


def test_api_evaluation_errors(client):
    from tests.test_api import assert_problem

    assert_problem(client.get(f"/v1/plans/{'0' * 32}/evaluation"), 404, "unknown plan id")
    base = {"mesh": "sample:box", "hand": "three-finger", "task": "lift_and_place"}
    options = {"candidates": 48, "refine": 0, "seed": 0}
    found = client.post("/v1/plans?wait=true", json=base | {"options": options}).json()
    n = len(found["top"])
    response = client.get(f"/v1/plans/{found['id']}/evaluation", params={"top": n})
    assert_problem(
        response, 422, f"top: must be an integer in [0, {n - 1}] (the plan's grasps), got {n}"
    )
    response = client.get(f"/v1/plans/{found['id']}/evaluation", params={"top": -1})
    assert response.status_code == 422 and "top" in response.text
    nothing = client.post(
        "/v1/plans?wait=true", json=base | {"options": options | {"mu": 0.0}}
    ).json()
    assert nothing["found"] is False
    assert_problem(client.get(f"/v1/plans/{nothing['id']}/evaluation"), 409, "found no grasp")
