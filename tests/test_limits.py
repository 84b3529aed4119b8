"""Magnitudes the computation cannot represent are refused, naming the field and the range
(:mod:`planner.limits`), on every entry point; property-based (hypothesis) over the schemas:
any number of a valid evaluation, task, hand or plan-options document replaced by an extreme
value is either refused with a ValueError or gives an answer with no NaN, and a grasp scaled
by any factor is either refused or gives the answer of the grasp at scale 1."""

from __future__ import annotations

import copy
import json
import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.evaluate import evaluate_grasp
from planner.hands.description import hand_from_dict, load_hand
from planner.hands.description_writer import hand_to_dict
from planner.hands.kinematics import forward_kinematics
from planner.limits import (
    MAX_LENGTH,
    MIN_GRASP_SIZE,
    check_array,
    check_grasp_size,
    check_number,
)
from planner.plan import PlanOptions
from planner.problem import check_options
from planner.serialize import jsonable
from planner.tasks import get_task, task_from_dict

PROPERTY = settings(
    max_examples=150, deadline=None, database=None, suppress_health_check=list(HealthCheck)
)
EXTREMES = [0.0, -0.0, 1e-300, -1e-300, 1e-12, 1e12, -1e12, 1e155, -1e155, 1e300, -1e300, 2**63]
numbers = st.one_of(
    st.sampled_from(EXTREMES),
    st.floats(allow_nan=False, allow_infinity=False),
    st.integers(min_value=-(2**70), max_value=2**70),
)


def sphere_grasp(seed: int = 3) -> dict:
    """Three contacts on the unit sphere, outward normals, a J_h of full rank."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(3, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return {
        "contacts": [{"point": pi.tolist(), "normal": pi.tolist()} for pi in p],
        "normals": "outward",
        "mu": 0.8,
        "task": "lift_and_place",
        "mass": 0.3,
        "J_h": (np.eye(9) + 0.1 * rng.normal(size=(9, 9))).tolist(),
    }


def numeric_paths(document, prefix=()) -> list[tuple]:
    """Paths to every number (not bool) of a JSON document."""
    if isinstance(document, dict):
        return [p for k, v in document.items() for p in numeric_paths(v, (*prefix, k))]
    if isinstance(document, list):
        return [p for i, v in enumerate(document) for p in numeric_paths(v, (*prefix, i))]
    if isinstance(document, int | float) and not isinstance(document, bool):
        return [prefix]
    return []


def replaced(document, path: tuple, value):
    out = copy.deepcopy(document)
    target = out
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return out


def all_numbers(value) -> list[float]:
    if isinstance(value, dict):
        return [x for v in value.values() for x in all_numbers(v)]
    if isinstance(value, list | tuple):
        return [x for v in value for x in all_numbers(v)]
    if isinstance(value, int | float) and not isinstance(value, bool):
        return [float(value)]
    return []


# --------------------------------------------------------------------------------------------
# the checks themselves
# --------------------------------------------------------------------------------------------


def test_check_number_names_the_field_and_range():
    assert check_number(0.5, "mu", 10.0) == 0.5
    with pytest.raises(ValueError, match=r"^mu: must lie in \[0, 10\], got 11$"):
        check_number(11, "mu", 10.0)
    with pytest.raises(ValueError, match=r"^mass: must lie in \(0, 10\] kg, got 0$"):
        check_number(0, "mass", 10.0, strict_low=True, unit="kg")
    with pytest.raises(ValueError, match=r"^x: expected a finite number at most 5 in magnitude"):
        check_number(math.inf, "x", 5.0, low=None)
    with pytest.raises(ValueError, match="expected a finite number"):
        check_number(True, "x", 5.0)
    with pytest.raises(ValueError, match=r"^p: entries must be at most 1000 m in magnitude; "):
        check_array(np.array([[0.0, 1.0], [2e3, 0.0]]), "p", MAX_LENGTH, "m")
    with pytest.raises(ValueError, match=r"entry \[1\]\[0\] is 2000$"):
        check_array(np.array([[0.0, 1.0], [2e3, 0.0]]), "p", MAX_LENGTH, "m")


def test_grasp_size_zero_is_allowed_and_tiny_refused():
    assert check_grasp_size(np.zeros((3, 3)), np.zeros(3)) == 0.0
    assert check_grasp_size(np.eye(3) * MIN_GRASP_SIZE, np.zeros(3)) == MIN_GRASP_SIZE
    with pytest.raises(ValueError, match="within 5e-07 m of the centre of mass"):
        check_grasp_size(np.eye(3) * 5e-7, np.zeros(3))


# --------------------------------------------------------------------------------------------
# evaluations: scale, and every number replaced
# --------------------------------------------------------------------------------------------

UNIT = evaluate_grasp({k: v for k, v in sphere_grasp().items() if k not in ("task", "mass")})


@PROPERTY
@given(exponent=st.floats(min_value=-15, max_value=15))
def test_a_scaled_grasp_is_refused_or_gives_the_unit_grasps_answer(exponent):
    """The 1e9 grasp of the issue had rank 4 where the same grasp at scale 1 has rank 6."""
    s = 10.0**exponent
    data = {k: v for k, v in sphere_grasp().items() if k not in ("task", "mass")}
    data["contacts"] = [
        {**c, "point": (s * np.asarray(c["point"])).tolist()} for c in data["contacts"]
    ]
    representable = (
        MIN_GRASP_SIZE
        <= s
        <= MAX_LENGTH / np.abs([c["point"] for c in sphere_grasp()["contacts"]]).max()
    )
    if not representable:
        with pytest.raises(ValueError, match=r"contacts(\[\d\]\.point)?: "):
            evaluate_grasp(data)
        return
    out = evaluate_grasp(data)
    for key in ("rank_G", "stable", "force_closure", "manipulable", "rank_J_h"):
        assert out[key] == UNIT[key], key
    # epsilon, the hull and the margin are scale-free (torques divided by the grasp's size)
    for key in ("epsilon_l1", "epsilon_linf", "hull_volume", "force_closure_margin"):
        assert out[key] == pytest.approx(UNIT[key], rel=1e-6), key


EVALUATION = sphere_grasp()
EVALUATION_PATHS = numeric_paths(EVALUATION)


@PROPERTY
@given(path=st.sampled_from(EVALUATION_PATHS), value=numbers)
def test_any_number_of_an_evaluation_replaced_is_refused_or_answered_without_nan(path, value):
    data = replaced(EVALUATION, path, value)
    try:
        out = evaluate_grasp(data)
    except ValueError as error:  # one line naming a field: "contacts[1].point: ..."
        assert re.match(r"^[\w\[\].]+: \S", str(error)), error
        return
    assert not any(math.isnan(x) for x in all_numbers(jsonable(out))), (path, value)
    assert out["stable"] == (out["rank_G"] == 6)
    assert not out["force_closure"] or out["rank_G"] == 6
    json.dumps(jsonable(out), allow_nan=False)  # what the service serves: no NaN, no inf


# --------------------------------------------------------------------------------------------
# tasks, hands, plan options
# --------------------------------------------------------------------------------------------

TASK = get_task("lift_and_place").to_dict()


@PROPERTY
@given(path=st.sampled_from(numeric_paths(TASK)), value=numbers)
def test_any_number_of_a_task_replaced_is_refused_or_representable(path, value):
    try:
        task = task_from_dict(replaced(TASK, path, value))
    except ValueError as error:
        assert ".".join(str(p) for p in path[:2] if isinstance(p, str)) in str(error)
        return
    shapes = [task.wrench_shape(), task.wrench_centre(1.0), task.twist_shape()]
    assert all(np.all(np.isfinite(a)) for a in shapes)
    assert np.all(np.abs(task.wrench_centre(1.0)) < 1e13)


HAND = json.loads(json.dumps(jsonable(hand_to_dict(load_hand("three-finger")))))


@PROPERTY
@given(path=st.sampled_from(numeric_paths(HAND)), value=numbers)
def test_any_number_of_a_hand_replaced_is_refused_or_representable(path, value):
    try:
        hand = hand_from_dict(replaced(HAND, path, value))
    except ValueError:
        return
    X = forward_kinematics(hand, np.zeros(hand.dof))
    assert np.all(np.isfinite(X)) and np.abs(X[:, :3, 3]).max() < 1e5


@PROPERTY
@given(
    name=st.sampled_from(["mu", "mu_torsion", "clearance", "mass", "gamma", "time_budget"]),
    value=numbers,
)
def test_plan_options_out_of_range_are_refused(name, value):
    try:
        check_options(PlanOptions(**{name: value}))
    except ValueError as error:
        assert str(error).startswith(f"{name}: ")
        return
    assert math.isfinite(value) and value >= 0
    high = {"mu": 10, "mu_torsion": 1, "clearance": 1, "mass": 1e4, "gamma": 1}
    assert value <= high.get(name, math.inf)


def test_fixed_contacts_far_away_are_refused():
    from planner.plan import FixedContacts, plan

    far = FixedContacts(points=[[2e3, 0], [-2e3, 0]], normals=[[1, 0], [-1, 0]])
    with pytest.raises(ValueError, match=r"contacts\.points: entries must be at most 1000 m"):
        plan(None, "planar-two-finger", "planar_unit", PlanOptions(contacts=far))


# --------------------------------------------------------------------------------------------
# the service: an absurd plan option is a 422 before any planning
# --------------------------------------------------------------------------------------------


def above(low: float):
    return st.floats(min_value=low, exclude_min=True, allow_infinity=False)


def below(high: float):
    return st.floats(max_value=high, allow_infinity=False)


ABSURD_OPTIONS = {
    "mu": st.one_of(above(10.0), below(-1e-9)),
    "mu_torsion": above(1.0),
    "mass": st.one_of(above(1e4), below(0.0)),
    "gamma": st.one_of(above(1.0), below(-1e-9)),
    "clearance": above(1.0),
    "time_budget": st.one_of(below(0.0), above(1e6)),
    "candidates": st.one_of(st.integers(max_value=0), st.integers(min_value=10**6)),
    "refine": st.integers(min_value=17),
    "top_k": st.one_of(st.integers(max_value=0), st.integers(min_value=51)),
    "cone_edges": st.one_of(st.integers(max_value=2), st.integers(min_value=65)),
    "seed": st.one_of(st.integers(max_value=-1), st.integers(min_value=2**63)),
}


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    pytest.importorskip("fastapi")
    from tests.test_api import make_client

    with make_client(tmp_path_factory.mktemp("store")) as c:
        yield c


@settings(max_examples=80, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_an_absurd_plan_option_is_a_422_naming_it(client, data):
    name = data.draw(st.sampled_from(sorted(ABSURD_OPTIONS)))
    value = data.draw(ABSURD_OPTIONS[name])
    body = {"mesh": "sample:box", "hand": "three-finger", "task": "pour"}
    response = client.post("/v1/plans", json=body | {"options": {name: value}})
    assert response.status_code == 422, (name, value, response.text)
    assert response.headers["content-type"].startswith("application/problem+json")
    assert name in response.json()["detail"], response.text
