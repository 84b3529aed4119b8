"""Tests of the task library and its strict loader (planner/tasks.py, tasks_library/)."""

from __future__ import annotations

import copy
import itertools
import math
import re
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import yaml

from planner.tasks import (
    STANDARD_GRAVITY,
    Gravity,
    Task,
    TaskError,
    get_task,
    load_task_file,
    task_from_dict,
    task_library,
)

LIBRARY_DIR = Path(str(resources.files("tasks_library")))
EXPECTED_IDS = {
    "peg_in_hole",
    "scribing",
    "planar_unit",
    "lift_and_place",
    "pour",
    "screw_driving",
    "press_fit",
    "wipe",
    "cut",
    "turn_key",
    "hand_over",
}
F, M = slice(0, 3), slice(3, 6)  # force and moment rows of a spatial wrench
FX, FY, FZ, MX, MY, MZ = range(6)
VX, VY, VZ, WX, WY, WZ = range(6)


def minimal(**overrides):
    """A small valid spatial entry; ``overrides`` replace top-level fields."""
    data = {
        "id": "demo",
        "title": "Demo",
        "description": "A demo task.",
        "axes": "x, y, z: mesh axes",
        "wrench": {"radii": [1, 2, 3, 4, 5, 6]},
        "twist": {"radii": [1, 1, 1, 1, 1, 1]},
        "gamma": 0.5,
        "rationale": "For tests.",
    }
    data.update(overrides)
    return data


# --- the library ------------------------------------------------------------------------------


def test_library_has_every_task_sorted():
    library = task_library()
    assert EXPECTED_IDS <= set(library)
    assert list(library) == sorted(library)
    assert len([t for t in library.values() if t.source is None]) >= 8  # the everyday tasks


def test_every_file_id_matches_stem_and_dimension_matches_lengths():
    files = sorted(LIBRARY_DIR.glob("*.yaml"))
    assert {p.stem for p in files} == set(task_library())
    for path in files:
        task = load_task_file(path)
        assert task.id == path.stem
        d = task.dimension
        for vector in (task.wrench_radii, task.wrench_center, task.twist_radii):
            assert vector.shape == (d,)
        assert task.wrench_shape().shape == task.twist_shape().shape == (d, d)
        if task.gravity is not None:
            assert task.gravity.direction.shape == (3 if d == 6 else 2,)
            assert math.isclose(np.linalg.norm(task.gravity.direction), 1.0)
        assert 0.0 <= task.gamma <= 1.0


def test_readme_lists_every_task():
    readme = (LIBRARY_DIR / "README.md").read_text(encoding="utf-8")
    for task_id in task_library():
        assert f"`{task_id}`" in readme


def test_library_tasks_are_immutable():
    task = get_task("peg_in_hole")
    with pytest.raises(ValueError):
        task.wrench_radii[0] = 0.0
    with pytest.raises(AttributeError):
        task.gamma = 0.1  # type: ignore[misc]


# --- the paper's examples ---------------------------------------------------------------------

PEG_LEVER = 0.04  # m, centre of mass to the peg tip (peg_in_hole.yaml, axes and rationale)


def test_peg_in_hole_follows_the_papers_likelihood_ordering():
    task = get_task("peg_in_hole")
    r = task.wrench_radii
    # Example 3-1: -f_y, tau_z, tau_x, f_x, f_z, tau_y in decreasing likelihood; moments
    # compared as forces at the peg tip.
    ranked = [r[FY], r[MZ] / PEG_LEVER, r[MX] / PEG_LEVER, r[FX], r[FZ], r[MY] / PEG_LEVER]
    assert all(a > b for a, b in itertools.pairwise(ranked))
    c = task.wrench_center
    assert c[FY] < 0  # (f_y + c1): the offset is towards -f_y, so -f_y reaches further
    assert abs(c[FY] - r[FY]) > abs(c[FY] + r[FY])
    assert np.all(np.delete(c, FY) == 0)  # c2 comes from the gravity block, not a number
    # (3.0-1b): delta_2 (v_y), delta_3 (v_z), delta_4 (w_x) larger than the others
    # (angular velocities compared as velocities at the tip).
    d = task.twist_radii * np.array([1, 1, 1, PEG_LEVER, PEG_LEVER, PEG_LEVER])
    assert min(d[VY], d[VZ], d[WX]) > max(d[VX], d[WY], d[WZ])
    assert task.gamma > 0.5


@pytest.mark.parametrize("mass", [0.1, 0.25, 3.0])
def test_peg_in_hole_gravity_gives_plus_m_g_on_f_z(mass):
    task = get_task("peg_in_hole")
    centre = task.wrench_centre(mass)
    expected = task.wrench_center.copy()
    expected[FZ] += mass * 9.81
    assert task.gravity == Gravity(np.array([0.0, 0.0, -1.0]), 9.81)
    assert np.array_equal(centre, expected)
    assert centre[FZ] == mass * 9.81


def test_scribing_shape_follows_example_3_3():
    task = get_task("scribing")
    lever = 0.07  # m, centre of mass to the lead (scribing.yaml)
    r = task.wrench_radii
    force_like = np.array([r[FX], r[FY], r[FZ], r[MX] / lever, r[MY] / lever, r[MZ] / lever])
    assert np.argmax(force_like) == FX  # long in f_x ...
    rest = force_like[[FY, FZ, MZ]]
    assert min(force_like[MX], force_like[MY]) > rest.max()  # ... then tau_x and tau_y
    assert task.wrench_center[FX] < 0 and np.all(task.wrench_center[1:] == 0)  # (f_x + c)
    d = task.twist_radii
    long = min(d[WY], d[WZ])
    assert long > 5 * max(d[WX], d[VX] / lever, d[VY] / lever, d[VZ] / lever)
    assert task.gamma > 0.5


def test_planar_unit_is_the_proposition_3_7_setting():
    task = get_task("planar_unit")
    assert task.dimension == 3
    assert np.array_equal(task.wrench_shape(), np.eye(3))
    assert np.array_equal(task.twist_shape(), np.eye(3))
    assert np.array_equal(task.wrench_centre(), np.zeros(3))
    assert task.gravity is None and task.gamma == 0.5


@pytest.mark.parametrize("task_id", ["lift_and_place", "hand_over", "press_fit"])
def test_stability_oriented_tasks(task_id):
    assert get_task(task_id).gamma < 0.5


@pytest.mark.parametrize(
    ("task_id", "axis"), [("screw_driving", WZ), ("turn_key", WZ), ("pour", WX), ("cut", VX)]
)
def test_task_motion_is_longest_along_its_axis(task_id, axis):
    d = get_task(task_id).twist_radii
    rows = slice(0, 3) if axis < 3 else slice(3, 6)
    assert np.argmax(d[rows]) == axis % 3
    assert d[axis] >= 3 * np.delete(d[rows], axis % 3).max()


# --- wrench_centre ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("direction", "acceleration"),
    [([1.0, 2.0, -2.0], 9.81), ([0.0, -3.0, 4.0], 1.62), ([-1e-3, 0.0, 0.0], 3.71)],
)
def test_wrench_centre_closed_form_any_direction(direction, acceleration):
    center = [0.5, -1.0, 2.0, 0.1, -0.2, 0.3]
    gravity = {"direction": direction, "acceleration": acceleration}
    task = task_from_dict(minimal(wrench={"radii": [1] * 6, "center": center, "gravity": gravity}))
    mass = 0.7
    unit = np.asarray(direction) / np.linalg.norm(direction)
    centre = task.wrench_centre(mass)
    np.testing.assert_allclose(centre[F], np.asarray(center[:3]) - mass * acceleration * unit)
    assert np.array_equal(centre[M], center[3:])  # moments unchanged
    np.testing.assert_allclose(np.linalg.norm(centre[F] - center[:3]), mass * acceleration)


def test_wrench_centre_planar_gravity_acts_on_f_x_f_y_only():
    wrench = {"radii": [1, 1, 1], "center": [0, 0, 0.25], "gravity": {"direction": [0, -2]}}
    task = task_from_dict(minimal(dimension=3, wrench=wrench, twist={"radii": [1, 1, 1]}))
    assert task.gravity.acceleration == STANDARD_GRAVITY
    np.testing.assert_allclose(task.wrench_centre(2.0), [0.0, 2.0 * STANDARD_GRAVITY, 0.25])


def test_wrench_centre_without_gravity_is_the_centre_and_a_copy():
    task = task_from_dict(minimal(wrench={"radii": [1] * 6, "center": [1, 2, 3, 4, 5, 6]}))
    centre = task.wrench_centre()
    assert np.array_equal(centre, [1, 2, 3, 4, 5, 6])
    assert np.array_equal(task.wrench_centre(5.0), centre)  # no weight to add
    centre[0] = 99.0  # the caller's copy is writable and does not touch the task
    assert task.wrench_center[0] == 1.0


def test_wrench_centre_needs_a_mass_when_there_is_gravity():
    with pytest.raises(TaskError, match=r"mass \(kg\)") as info:
        get_task("lift_and_place").wrench_centre()
    assert "gravity" in str(info.value) and "lift_and_place" in str(info.value)


@pytest.mark.parametrize("mass", [0.0, -1.0, math.nan, math.inf, "1", True])
def test_wrench_centre_rejects_bad_mass(mass):
    with pytest.raises(TaskError, match="mass"):
        get_task("lift_and_place").wrench_centre(mass)


# --- round trip and equality ------------------------------------------------------------------


@pytest.mark.parametrize("task_id", sorted(EXPECTED_IDS))
def test_to_dict_round_trips(task_id):
    task = get_task(task_id)
    data = task.to_dict()
    again = task_from_dict(data)
    assert again == task
    assert again.to_dict() == data
    assert isinstance(data["wrench"]["radii"], list)
    assert yaml.safe_load(yaml.safe_dump(data)) == data  # plain YAML types only


def test_task_equality_and_hash():
    a = task_from_dict(minimal())
    b = task_from_dict(minimal())
    c = task_from_dict(minimal(gamma=0.4))
    assert a == b and hash(a) == hash(b) and a != c
    assert isinstance(a, Task) and a != "demo"


def test_defaults():
    task = task_from_dict(minimal())
    assert task.dimension == 6 and task.frame == "mesh_at_com"
    assert task.gravity is None and task.source is None
    assert np.array_equal(task.wrench_center, np.zeros(6))


def test_gravity_direction_is_normalised_once():
    data = minimal(wrench={"radii": [1] * 6, "gravity": {"direction": [0, -1, -1]}})
    task = task_from_dict(data)
    np.testing.assert_allclose(task.gravity.direction, [0, -(0.5**0.5), -(0.5**0.5)])
    assert np.array_equal(task_from_dict(task.to_dict()).gravity.direction, task.gravity.direction)


def test_numpy_arrays_are_accepted_in_task_from_dict():
    data = minimal(wrench={"radii": np.arange(1.0, 7.0)}, twist={"radii": np.ones(6)})
    assert np.array_equal(task_from_dict(data).wrench_radii, np.arange(1.0, 7.0))


# --- strict schema: every error path ----------------------------------------------------------


def without(data, *path):
    data = copy.deepcopy(data)
    *parents, last = path
    target = data
    for key in parents:
        target = target[key]
    del target[last]
    return data


def with_value(data, value, *path):
    data = copy.deepcopy(data)
    *parents, last = path
    target = data
    for key in parents:
        target = target[key]
    target[last] = value
    return data


GRAVITY_ENTRY = minimal(wrench={"radii": [1] * 6, "gravity": {"direction": [0, 0, -1]}})


@pytest.mark.parametrize(
    ("data", "field"),
    [
        (with_value(minimal(), 1, "colour"), "colour"),
        (with_value(minimal(), [1] * 6, "wrench", "centre"), "wrench.centre"),
        (with_value(minimal(), [1] * 6, "twist", "center"), "twist.center"),
        (with_value(GRAVITY_ENTRY, 1.0, "wrench", "gravity", "g"), "wrench.gravity.g"),
    ],
)
def test_unknown_field_is_named(data, field):
    with pytest.raises(TaskError, match=re.escape(f"unknown field '{field}'")) as info:
        task_from_dict(data, source="entry.yaml")
    assert "entry.yaml" in str(info.value)


REQUIRED_PATHS = [
    ("id",),
    ("title",),
    ("description",),
    ("axes",),
    ("wrench",),
    ("twist",),
    ("gamma",),
    ("rationale",),
    ("wrench", "radii"),
    ("twist", "radii"),
]


@pytest.mark.parametrize("path", REQUIRED_PATHS, ids=".".join)
def test_missing_required_field_is_named(path):
    message = re.escape(f"missing required field '{'.'.join(path)}'")
    with pytest.raises(TaskError, match=message) as info:
        task_from_dict(without(minimal(), *path), source="entry.yaml")
    assert "entry.yaml" in str(info.value)


def test_missing_gravity_direction_is_named():
    data = without(GRAVITY_ENTRY, "wrench", "gravity", "direction")
    message = re.escape("missing required field 'wrench.gravity.direction'")
    with pytest.raises(TaskError, match=message):
        task_from_dict(data)


BAD_VALUES = [
    # (path, value, field named, what the message says is allowed)
    (("wrench", "radii"), [1, 2, 3], "wrench.radii", r"6 numbers in \[1e-09, 1e\+09\]"),
    (("twist", "radii"), [1] * 7, "twist.radii", r"6 numbers in \[1e-09, 1e\+09\]"),
    (("twist", "radii"), [1, 1, 1, 1, 1, 1e300], "twist.radii", "entry 5 is float 1e"),
    (("wrench", "radii"), [1e-12, 1, 1, 1, 1, 1], "wrench.radii", "entry 0 is float 1e-12"),
    (("wrench", "radii"), [1, 1, 0, 1, 1, 1], "wrench.radii", "entry 2"),
    (("wrench", "radii"), [1, 1, 1, -2, 1, 1], "wrench.radii", "entry 3"),
    (("twist", "radii"), [1, 1, 1, 1, math.nan, 1], "twist.radii", "entry 4"),
    (("twist", "radii"), [1, 1, 1, 1, 1, math.inf], "twist.radii", "entry 5"),
    (("wrench", "radii"), [1, 1, 1, 1, 1, "1e-3"], "wrench.radii", "1.0e-3"),
    (("wrench", "radii"), [1, 1, 1, 1, 1, True], "wrench.radii", "entry 5"),
    (("wrench", "radii"), "1 2 3 4 5 6", "wrench.radii", "a list of 6"),
    (("wrench", "center"), [0, 0, math.nan, 0, 0, 0], "wrench.center", "entry 2 is float nan"),
    (("wrench", "center"), [0, 0, 0], "wrench.center", "a list of 6 numbers at most 1e\\+09"),
    (
        ("wrench", "center"),
        [0, 0, -1e10, 0, 0, 0],
        "wrench.center",
        "entry 2 is float -10000000000.0",
    ),
    (("wrench",), [1, 2, 3], "wrench", "a mapping"),
    (("twist",), None, "twist", "a mapping"),
    (("gamma",), 1.5, "gamma", r"in \[0, 1\]"),
    (("gamma",), -0.1, "gamma", r"in \[0, 1\]"),
    (("gamma",), math.nan, "gamma", r"in \[0, 1\]"),
    (("gamma",), "0.5", "gamma", r"in \[0, 1\]"),
    (("dimension",), 4, "dimension", "one of 3, 6"),
    (("dimension",), 6.0, "dimension", "one of 3, 6"),
    (("dimension",), True, "dimension", "one of 3, 6"),
    (("frame",), "world", "frame", "'mesh_at_com', 'principal_axes'"),
    (("id",), "Peg-In-Hole", "id", r"\[a-z0-9_\]\+"),
    (("id",), "peg in hole", "id", r"\[a-z0-9_\]\+"),
    (("id",), 7, "id", "non-empty string"),
    (("title",), "", "title", "non-empty string"),
    (("rationale",), ["a"], "rationale", "non-empty string"),
    (("source",), 3, "source", "non-empty string"),
    (("source",), None, "source", "non-empty string"),
]


@pytest.mark.parametrize(
    ("path", "value", "field", "allowed"), BAD_VALUES, ids=[f"{b[2]}={b[1]!r}" for b in BAD_VALUES]
)
def test_bad_value_names_field_and_what_is_allowed(path, value, field, allowed):
    with pytest.raises(TaskError, match=allowed) as info:
        task_from_dict(with_value(minimal(), value, *path), source="entry.yaml")
    assert f"entry.yaml: field '{field}'" in str(info.value)


@pytest.mark.parametrize(
    ("gravity", "field", "allowed"),
    [
        ({"direction": [0, 0, 0]}, "wrench.gravity.direction", "nonzero"),
        ({"direction": [0, -1]}, "wrench.gravity.direction", "a list of 3"),
        (
            {"direction": [0, 0, -1], "acceleration": 0},
            "wrench.gravity.acceleration",
            r"\(0, 1000\]",
        ),
        (
            {"direction": [0, 0, -1], "acceleration": -9.81},
            "wrench.gravity.acceleration",
            r"\(0, 1000\]",
        ),
        (
            {"direction": [0, 0, -1], "acceleration": 1e9},
            "wrench.gravity.acceleration",
            r"\(0, 1000\]",
        ),
        ([0, 0, -1], "wrench.gravity", "a mapping"),
    ],
)
def test_bad_gravity(gravity, field, allowed):
    data = minimal(wrench={"radii": [1] * 6, "gravity": gravity})
    with pytest.raises(TaskError, match=allowed) as info:
        task_from_dict(data)
    assert f"field '{field}'" in str(info.value)


def test_planar_lengths_follow_dimension():
    data = minimal(dimension=3, twist={"radii": [1, 1, 1]})  # wrench radii still has 6
    with pytest.raises(TaskError, match=r"'wrench.radii'.*3 numbers in \[1e-09, 1e\+09\]"):
        task_from_dict(data)
    wrench = {"radii": [1, 1, 1], "gravity": {"direction": [0, 0, -1]}}
    with pytest.raises(TaskError, match=r"'wrench.gravity.direction'.*a list of 2"):
        task_from_dict(minimal(dimension=3, wrench=wrench, twist={"radii": [1, 1, 1]}))


def test_top_level_must_be_a_mapping():
    with pytest.raises(TaskError, match="expected a mapping"):
        task_from_dict([1, 2, 3])  # type: ignore[arg-type]


# --- files and directories --------------------------------------------------------------------


def write(directory: Path, name: str, data) -> Path:
    path = directory / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding="utf-8")
    return path


def test_load_task_file_round_trips_through_yaml(tmp_path):
    task = get_task("pour")
    path = write(tmp_path, "pour.yaml", task.to_dict())
    assert load_task_file(path) == task
    assert load_task_file(str(path)) == task


def test_id_must_match_file_stem(tmp_path):
    path = write(tmp_path, "other_name.yaml", minimal())
    with pytest.raises(TaskError, match="stem 'other_name'") as info:
        load_task_file(path)
    assert str(path) in str(info.value) and "'id'" in str(info.value)


def test_file_errors_name_the_file(tmp_path):
    path = write(tmp_path, "demo.yaml", with_value(minimal(), 2.0, "gamma"))
    with pytest.raises(TaskError, match="gamma") as info:
        load_task_file(path)
    assert str(path) in str(info.value)


def test_non_mapping_yaml_is_an_error(tmp_path):
    path = write(tmp_path, "demo.yaml", "- id: demo\n- title: Demo\n")
    with pytest.raises(TaskError, match=r"expected a mapping of task fields.*got list") as info:
        load_task_file(path)
    assert str(path) in str(info.value)


def test_empty_file_is_an_error(tmp_path):
    with pytest.raises(TaskError, match="empty document"):
        load_task_file(write(tmp_path, "demo.yaml", ""))


def test_invalid_yaml_names_the_file(tmp_path):
    path = write(tmp_path, "broken.yaml", "id: broken\nwrench: {radii: [1, 2\n")
    with pytest.raises(TaskError, match="invalid YAML") as info:
        load_task_file(path)
    assert str(path) in str(info.value)


def test_duplicate_yaml_key_is_an_error(tmp_path):
    text = yaml.safe_dump(minimal()) + "gamma: 0.9\n"  # PyYAML alone would keep the last
    with pytest.raises(TaskError, match="duplicate key 'gamma'"):
        load_task_file(write(tmp_path, "demo.yaml", text))


def test_missing_file_is_a_task_error(tmp_path):
    with pytest.raises(TaskError, match="cannot read"):
        load_task_file(tmp_path / "absent.yaml")


def test_task_library_of_a_directory(tmp_path):
    write(tmp_path, "b_task.yaml", minimal(id="b_task"))
    write(tmp_path, "a_task.yml", minimal(id="a_task"))
    write(tmp_path, "notes.txt", "not a task")
    library = task_library(tmp_path)
    assert list(library) == ["a_task", "b_task"]


def test_duplicate_ids_in_a_directory(tmp_path):
    write(tmp_path, "demo.yaml", minimal())
    write(tmp_path, "demo.yml", minimal(gamma=0.9))
    with pytest.raises(TaskError, match="duplicate task id 'demo'"):
        task_library(tmp_path)


def test_task_library_of_a_missing_directory(tmp_path):
    with pytest.raises(TaskError, match="not a directory"):
        task_library(tmp_path / "nowhere")


def test_task_library_reports_the_bad_file(tmp_path):
    write(tmp_path, "good.yaml", minimal(id="good"))
    bad = write(tmp_path, "bad.yaml", without(minimal(id="bad"), "twist"))
    with pytest.raises(TaskError, match="missing required field 'twist'") as info:
        task_library(tmp_path)
    assert str(bad) in str(info.value)


def test_get_task_unknown_id_lists_the_available_ids():
    with pytest.raises(TaskError, match="unknown task id 'juggle'") as info:
        get_task("juggle")
    for task_id in EXPECTED_IDS:
        assert task_id in str(info.value)


def test_task_library_returns_a_fresh_dict():
    library = task_library()
    library.pop("pour")
    assert "pour" in task_library()
    assert get_task("pour") is task_library()["pour"]
