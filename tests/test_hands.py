"""Hand descriptions: the strict schema, round trips, the built-in hands, summaries."""

import copy
import json

import numpy as np
import pytest
import yaml

from planner.hands import description as desc
from planner.hands.description import HandError, builtin_hands, hand_from_dict, load_hand
from planner.hands.description_values import origin_from_xyz_rpy, xyz_rpy_from_origin
from planner.hands.description_writer import hand_summary, hand_to_dict
from planner.hands.jacobians import hand_jacobian_at
from planner.hands.kinematics import forward_kinematics
from planner.hands.model import Hand
from planner.transforms import rotation_about

MINIMAL = {
    "name": "tiny",
    "fingers": [
        {
            "name": "f",
            "joints": [
                {
                    "name": "j1",
                    "type": "revolute",
                    "axis": [0, 0, 1],
                    "origin": {"xyz": [0.1, 0, 0], "rpy": [0, 0, 0]},
                    "limits": {"lower": -1, "upper": 1},
                    "link": {"capsules": [{"a": [0, 0, 0], "b": [0.05, 0, 0], "radius": 0.01}]},
                },
                {
                    "name": "j2",
                    "type": "prismatic",
                    "axis": [1, 0, 0],
                    "limits": {"lower": 0, "upper": 0.02},
                },
            ],
            "tip": {"origin": {"xyz": [0.05, 0, 0]}, "shape": "sphere", "radius": 0.01,
                    "patch_radius": 0.004},
        }
    ],
}  # fmt: skip


def _mutated(path, value=None, delete=False):
    data = copy.deepcopy(MINIMAL)
    node = data
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


J0 = ["fingers", 0, "joints", 0]
TIP = ["fingers", 0, "tip"]

SCHEMA_ERRORS = {
    "unknown top field": (_mutated(["colour"], "red"), "colour: unknown field"),
    "unknown nested field": (_mutated([*J0, "axes"], [0, 0, 1]), "fingers[0].joints[0].axes"),
    "did you mean": (_mutated([*J0, "limit"], {}), "did you mean 'limits'"),
    "missing name": (_mutated(["name"], delete=True), "name: missing"),
    "missing fingers": (_mutated(["fingers"], delete=True), "fingers: missing"),
    "missing joint type": (_mutated([*J0, "type"], delete=True), "joints[0].type: missing"),
    "missing tip shape": (_mutated([*TIP, "shape"], delete=True), "tip.shape: missing"),
    "missing axis": (_mutated([*J0, "axis"], delete=True), "joints[0].axis: missing"),
    "missing limits": (_mutated([*J0, "limits"], delete=True), "joints[0].limits: missing"),
    "zero axis": (_mutated([*J0, "axis"], [0, 0, 0]), "joints[0].axis: must be a non-zero"),
    "short axis": (_mutated([*J0, "axis"], [0, 1]), "joints[0].axis: must be a list of 3"),
    "lower > upper": (
        _mutated([*J0, "limits"], {"lower": 2, "upper": 1}),
        "joints[0].limits: lower (2) must be <= upper (1)",
    ),
    "bad joint type": (
        _mutated([*J0, "type"], "spherical"),
        "joints[0].type: must be one of revolute, prismatic, fixed",
    ),
    "bad fingertip": (_mutated([*TIP, "shape"], "cube"), "tip.shape: must be one of sphere, pad"),
    "pad with radius": (_mutated([*TIP, "shape"], "pad"), "tip.radius: a pad is flat"),
    "bad contact model": (
        _mutated(["contact_model"], "sticky"),
        "contact_model: must be one of frictionless, pcwf, soft",
    ),
    "negative tip radius": (_mutated([*TIP, "radius"], -0.01), "tip.radius: must be >= 0"),
    "negative capsule radius": (
        _mutated([*J0, "link", "capsules", 0, "radius"], -0.01),
        "joints[0].link.capsules[0].radius: must be > 0",
    ),
    "negative mu": (_mutated(["mu"], -0.1), "mu: must be >= 0"),
    "boolean number": (_mutated(["mu"], True), "mu: must be a number"),
    "text coordinate": (
        _mutated([*J0, "origin", "xyz"], [0, "a", 0]),
        "joints[0].origin.xyz[1]: must be a number",
    ),
    "bad matrix origin": (
        _mutated([*J0, "origin"], [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
        "joints[0].origin: the upper-left 3x3 block must be a rotation",
    ),
    "fixed joint with limits": (
        _mutated([*J0, "type"], "fixed"),
        "joints[0].limits: a fixed joint has no limits",
    ),
    "empty fingers": (_mutated(["fingers"], []), "fingers: must not be empty"),
    "planar soft": (
        {**_mutated(["planar"], True), "contact_model": "soft"},
        "contact_model: 'soft' has no planar form",
    ),
    "non-mapping finger": (_mutated(["fingers", 0], ["f"]), "fingers[0]: must be a mapping"),
    "non-mapping document": (["a", "b"], "must be a mapping"),
}


@pytest.mark.parametrize("case", list(SCHEMA_ERRORS))
def test_schema_errors_name_file_and_field(case):
    data, expected = SCHEMA_ERRORS[case]
    with pytest.raises(HandError) as info:
        hand_from_dict(data, "hands/tiny.yaml")
    message = str(info.value)
    assert message.startswith("hands/tiny.yaml"), message
    assert expected in message, message


def test_planar_hand_axes_must_be_along_z():
    data = _mutated(["planar"], True)
    assert hand_from_dict(data).planar  # the prismatic x axis lies in the plane
    data["fingers"][0]["joints"][0]["axis"] = [1, 0, 0]
    with pytest.raises(HandError, match=r"joints\[0\].axis: a planar hand's revolute axes"):
        hand_from_dict(data, "p.yaml")


def test_duplicate_joint_names_are_refused():
    data = copy.deepcopy(MINIMAL)
    data["fingers"][0]["joints"][1]["name"] = "j1"
    with pytest.raises(HandError, match=r"joints\[1\].name: duplicate joint name 'j1'"):
        hand_from_dict(data, "d.yaml")


def test_axis_is_normalised_and_parts_are_read():
    data = _mutated([*J0, "axis"], [0, 0, 2])
    hand = hand_from_dict(data)
    finger = hand.fingers[0]
    assert np.allclose(finger.joints[0].axis, [0, 0, 1])
    assert finger.joints[1].type == "prismatic" and finger.joints[1].upper == 0.02
    assert finger.capsules[0].joint == 0 and finger.capsules[0].radius == 0.01
    assert finger.fingertip.radius == 0.01 and finger.fingertip.patch_radius == 0.004
    assert hand.contact_model == "pcwf" and hand.mu == 0.5 and not hand.planar


def test_matrix_origin_equals_xyz_rpy():
    rng = np.random.default_rng(3)
    xyz, rpy = rng.normal(size=3), rng.uniform(-3, 3, size=3)
    X = origin_from_xyz_rpy(xyz, rpy)
    R = rotation_about([0, 0, 1], rpy[2]) @ rotation_about([0, 1, 0], rpy[1])
    assert np.allclose(X[:3, :3], R @ rotation_about([1, 0, 0], rpy[0]))  # URDF's Rz Ry Rx
    by_matrix = hand_from_dict(_mutated([*J0, "origin"], X.tolist()))
    by_rpy = hand_from_dict(_mutated([*J0, "origin"], {"xyz": xyz.tolist(), "rpy": rpy.tolist()}))
    assert np.allclose(by_matrix.fingers[0].joints[0].origin, by_rpy.fingers[0].joints[0].origin)


@pytest.mark.parametrize("pitch", [0.3, np.pi / 2, -np.pi / 2])
def test_rpy_inverse(pitch):
    X = origin_from_xyz_rpy([1, 2, 3], [0.4, pitch, -1.1])
    xyz, rpy = xyz_rpy_from_origin(X)
    assert np.allclose(origin_from_xyz_rpy(xyz, rpy), X, atol=1e-12)


def test_yaml_syntax_error_names_file_and_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\nfingers: [\n  - {a: 1\n")
    with pytest.raises(HandError) as info:
        load_hand(path)
    assert str(path) in str(info.value) and "not valid YAML" in str(info.value)
    assert "line" in str(info.value)


def test_json_syntax_error(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"name": "x",')
    with pytest.raises(HandError, match="not valid JSON"):
        load_hand(path)


def test_non_mapping_file(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- a\n- b\n")
    with pytest.raises(HandError, match=r"list.yaml: a hand description must be a mapping"):
        load_hand(path)


def test_unknown_reference_lists_builtins(tmp_path):
    with pytest.raises(HandError, match="did you mean 'three-finger'") as info:
        load_hand("three-fingers")
    assert "planar-two-finger" in str(info.value)
    with pytest.raises(HandError, match="no such file"):
        load_hand(tmp_path / "missing.yaml")


def _assert_same(a, b, path="hand"):
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for key in a:
            _assert_same(a[key], b[key], f"{path}.{key}")
    elif isinstance(a, list) and a and not isinstance(a[0], int | float):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, list | float | int) and not isinstance(a, bool):
        assert np.allclose(a, b, atol=1e-12), path
    else:
        assert a == b, path


@pytest.mark.parametrize("name", builtin_hands())
def test_round_trip_through_dict_yaml_and_json(name, tmp_path):
    hand = load_hand(name)
    data = hand_to_dict(hand)
    again = hand_from_dict(copy.deepcopy(data), "round-trip")
    _assert_same(hand_to_dict(again), data)
    (tmp_path / "h.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    (tmp_path / "h.json").write_text(json.dumps(data))
    q = np.random.default_rng(0).uniform(-1, 1, (4, hand.dof))
    for path in ("h.yaml", "h.json"):
        loaded = load_hand(tmp_path / path)
        assert loaded.joint_names == hand.joint_names
        assert np.allclose(forward_kinematics(loaded, q), forward_kinematics(hand, q))
    assert load_hand(hand) is hand


def test_builtins_load_with_their_dimensions():
    names = ["planar-two-finger", "three-finger", "four-finger", "parallel-jaw"]
    assert builtin_hands() == names
    planar, three, four, jaw = (load_hand(n) for n in builtin_hands())
    assert jaw.dof == 1 and [len(f.joints) for f in jaw.fingers] == [1, 1]  # one motor
    assert planar.planar and planar.dof == 4 and len(planar.fingers) == 2
    assert three.dof == 9 and len(three.fingers) == 3 and not three.planar
    assert four.dof == 16 and len(four.fingers) == 4
    assert all(f.fingertip.radius == 0.009 for f in three.fingers)
    assert all(f.fingertip.radius == 0.012 for f in four.fingers)
    links = [float(np.linalg.norm(j.origin[:3, 3])) for j in four.fingers[0].joints[1:]]
    assert np.allclose([*links, four.fingers[0].tip[2, 3]], [0.0164, 0.054, 0.0384, 0.044])
    # J_h is 9 x 9 for the three-finger hand (point contacts with friction), 12 x 16 for four
    for hand, shape in ((three, (9, 9)), (four, (12, 16))):
        q = np.zeros(hand.dof)
        tips = forward_kinematics(hand, q)[:, :3, 3]
        J_h = hand_jacobian_at(hand, q, tips, np.broadcast_to(np.eye(3), (len(tips), 3, 3)))
        assert J_h.shape == shape


def test_planar_two_finger_is_example_3_8():
    hand = load_hand("planar-two-finger")
    t11 = np.radians(np.arange(6, 90, 6))
    q = np.stack([t11, np.pi - 2 * t11, np.pi - t11, np.pi - 2 * t11], axis=-1)
    tips = forward_kinematics(hand, q)[..., :3, 3]
    y = 2 * np.sin(t11)
    assert np.allclose(tips[:, 0], np.stack([np.ones_like(y), y, 0 * y], -1))
    assert np.allclose(tips[:, 1], np.stack([-np.ones_like(y), y, 0 * y], -1))
    assert [j.axis[2] for f in hand.fingers for j in f.joints] == [1, 1, 1, -1]
    for finger in hand.fingers:  # (4.2-2): m = 1, h = l / 2, d = l / sqrt(12)
        for inertial in finger.inertials:
            assert inertial.mass == 1 and np.allclose(inertial.com, [0.5, 0, 0])
            assert np.isclose(inertial.inertia[2, 2], 1 / 12)


def test_summary_is_json_ready():
    summary = hand_summary(load_hand("three-finger"))
    assert json.loads(json.dumps(summary)) == summary
    assert summary["dof"] == 9 and summary["joint_names"][0] == "finger1_1"
    assert summary["fingers"][2]["name"] == "thumb"
    assert summary["fingers"][0]["joints"][1]["lower"] == -0.6
    assert summary["fingers"][0]["fingertip"] == {
        "shape": "sphere",
        "radius": 0.009,
        "patch_radius": 0.004,
    }


def test_importer_source_block(tmp_path, monkeypatch):
    """A ``source`` block calls the URDF importer by name, the file relative to the YAML."""
    import planner.hands.urdf as urdf

    calls = {}

    def fake(path, *, palm, tips, tip_radius=None, **kwargs):
        calls.update(path=path, palm=palm, tips=tips, tip_radius=tip_radius)
        return load_hand("three-finger")

    monkeypatch.setattr(urdf, "hand_from_urdf", fake)
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "h.urdf").write_text("<robot/>")
    entry = {
        "name": "imported",
        "mu": 0.8,
        "source": {
            "format": "urdf",
            "file": "robots/h.urdf",
            "palm": "palm",
            "tips": ["a", "b", "c"],
            "tip_radius": 0.01,
        },
    }
    (tmp_path / "hand.yaml").write_text(yaml.safe_dump(entry))
    hand = load_hand(tmp_path / "hand.yaml")
    assert isinstance(hand, Hand) and hand.name == "imported" and hand.mu == 0.8
    assert calls == {
        "path": str(tmp_path / "robots" / "h.urdf"),
        "palm": "palm",
        "tips": ["a", "b", "c"],
        "tip_radius": 0.01,
    }
    entry["source"]["format"] = "sdf"
    with pytest.raises(HandError, match=r"source\.format: must be one of urdf, mjcf"):
        hand_from_dict(entry, "x.yaml", base_dir=tmp_path)
    entry["source"]["format"], entry["fingers"] = "urdf", []
    with pytest.raises(HandError, match="fingers: unknown field"):
        hand_from_dict(entry, "x.yaml", base_dir=tmp_path)


def test_builtin_names_constant_matches_files():
    from importlib import resources

    files = {p.name for p in resources.files("planner.hands.builtin").iterdir()}
    assert {f"{n}.yaml" for n in desc.BUILTIN_HANDS} <= files
