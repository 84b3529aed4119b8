"""The JSON evaluation entry point and the CLI: results, invariances and every error path."""

import copy
import json
import subprocess
import sys

import numpy as np
import pytest

from planner.cli import main
from planner.evaluate import evaluate_grasp
from planner.reproduce.figure11 import example_3_8_hand_jacobian
from planner.tasks import get_task
from tests.conftest import random_rotation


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
    assert out["d"] == 3 and out["n"] == 4 and out["rank_G"] == 3 and out["stable"]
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
    ({**BASE, "mu": -0.5}, "mu: must be >= 0"),
    ({**BASE, "mu": "lots"}, "mu: expected a finite number"),
    ({**BASE, "mu_torsion": float("inf")}, "mu_torsion: expected a finite number"),
    ({**BASE, "contact_model": "glue"}, "allowed: 'frictionless', 'pcwf', 'soft'"),
    ({**BASE, "cone_edges": 2}, "cone_edges: expected an integer >= 3"),
    ({**BASE, "cone_edges": True}, "cone_edges: expected an integer >= 3"),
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
    ({**BASE, "gamma": -1}, "gamma: must be >= 0"),
    ({**BASE, "torque_scale": 0}, "torque_scale: must be > 0"),
    ({**BASE, "center_of_mass": [0, 0]}, r"center_of_mass: expected shape \[3\]"),
    ({**BASE, "task": "lift_and_place", "mass": -1}, "mass: must be > 0"),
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


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "cannot read"),
        ("{not json", "invalid JSON at line 1 column 2"),
        (json.dumps({**EXAMPLE_3_8, "mu": -1}), "mu: must be >= 0"),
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
