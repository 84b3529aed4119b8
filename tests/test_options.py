"""One source of truth for the plan options (``planner.options``) and the result schema.

Every entry point takes its options from the table of :class:`planner.options.PlanOptions`: the
``grasp-planner plan`` flags, the option fields of a batch manifest and the service's
``PlanOptionsModel`` / ``JobOptionsModel``. These tests fail when an option is added, renamed
or bounded in one place only, and when ``PlanResult.to_dict()`` and the API's ``PlanRecord``
differ by a key.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field, fields

import pytest

from api.models.options import (
    JOB_ONLY_OPTIONS,
    SERVICE_MAXIMA,
    JobOptionsModel,
    PlanOptionsModel,
)
from api.models.plans import PlanRecord, PlanRequest
from api.plan_runner import done_record
from planner import cli
from planner.batch import OPTION_FIELDS, ManifestError, load_manifest
from planner.commands.planning import _plan
from planner.contacts import contact_model
from planner.geometry.mesh import load_mesh
from planner.object_model import prepare_object
from planner.options import PYTHON_ONLY, OptionSpec, PlanOptions, option, option_specs
from planner.plan import plan
from planner.problem import check_options

CLI_EXTRAS = {
    "mesh",
    "scale",
    "format",
    "hand",
    "task",
    "out",
    "json",
    "render",
    "render_grid",
    "grid",
    "scene",
    "scene_frame",
}
"""The ``plan`` flags that are not options of the table (what to plan for, what to write)."""
API_PLAN_OPTIONS = (
    "measure",
    "gamma",
    "contact_model",
    "mu",
    "mu_torsion",
    "curvature",
    "candidates",
    "refine",
    "time_budget",
    "seed",
    "top_k",
    "cone_edges",
    "clearance",
    "mass",
    "fingertip_only",
    "verify",
    "fingers",
)
"""The public contract of ``POST /v1/plans``'s options: a rename in the table must show here."""
SPECS = option_specs()
BY_NAME = {spec.name: spec for spec in SPECS}


# the table ----------------------------------------------------------------------------------


def test_every_field_is_in_the_table_or_python_only():
    names = [f.name for f in fields(PlanOptions)]
    python_only = [f.name for f in fields(PlanOptions) if f.metadata == PYTHON_ONLY]
    assert python_only == ["contacts", "motion"]
    assert [spec.name for spec in SPECS] == [n for n in names if n not in python_only]
    for spec in SPECS:
        assert spec.help and getattr(PlanOptions(), spec.name) == spec.default
        assert spec.choices is None or spec.type is str


def test_a_field_without_a_row_is_refused():
    @dataclass(frozen=True)
    class Options:
        top_k: int = option(5, "grasps listed", minimum=1)
        forgotten: int = 3

    with pytest.raises(TypeError, match=r"Options\.forgotten: declare it with option"):
        option_specs(Options)


def test_an_option_of_a_type_json_cannot_hold_is_refused():
    @dataclass(frozen=True)
    class Options:
        weights: list = field(default=None, metadata={"option": {"help": "?"}})

    with pytest.raises(TypeError, match="must be bool, int, float or str"):
        option_specs(Options)


def _outside(spec: OptionSpec) -> list:
    """Values just outside the row's bounds and choices."""
    step = 1 if spec.type is int else 1e-9
    out = [] if spec.choices is None else ["nonsense"]
    if spec.minimum is not None:
        out.append(spec.minimum if spec.exclusive_minimum else spec.minimum - step)
    if spec.maximum is not None:
        out.append(spec.maximum + step * max(1.0, spec.maximum))
    return out


def _inside(spec: OptionSpec) -> list:
    """Values on the row's bounds (just inside an exclusive one) and every choice."""
    out = list(spec.choices or [])
    if spec.minimum is not None:
        out.append(spec.minimum + (1e-9 if spec.exclusive_minimum else 0))
    if spec.maximum is not None:
        out.append(spec.maximum)
    return out


def _planner_check(name: str, value) -> None:
    """The planner's own check of one option: the plan's, or where it is made later (the
    contact model when it is resolved, the pool size when the object is prepared)."""
    if name == "contact_model":
        contact_model(value)
    elif name == "pool_size":
        prepare_object(load_mesh("sample:box"), pool_size=value)
    else:
        check_options(PlanOptions(**{name: value}))


CHECKED_BY_THE_PLANNER = [s for s in SPECS if s.name != "seed"]
"""Every option but ``seed`` (numpy refuses a negative one)."""


@pytest.mark.parametrize("spec", CHECKED_BY_THE_PLANNER, ids=lambda s: s.name)
def test_the_table_bounds_and_choices_are_the_planners(spec):
    for value in _inside(spec):
        _planner_check(spec.name, spec.type(value))
    for value in _outside(spec):
        with pytest.raises(ValueError, match=spec.name):
            _planner_check(spec.name, value)


# the service --------------------------------------------------------------------------------


def _bounds(info) -> dict[str, float]:
    return {
        kind: getattr(rule, kind)
        for rule in info.metadata
        for kind in ("ge", "gt", "le")
        if getattr(rule, kind, None) is not None
    }


def _expected_bounds(spec: OptionSpec) -> dict[str, float]:
    out = {}
    if spec.minimum is not None:
        out["gt" if spec.exclusive_minimum else "ge"] = spec.minimum
    maximum = SERVICE_MAXIMA.get(spec.name, spec.maximum)
    if maximum is not None:
        out["le"] = maximum
    return out


@pytest.mark.parametrize(
    ("model", "leave_out"),
    [(PlanOptionsModel, JOB_ONLY_OPTIONS), (JobOptionsModel, ("seed",))],
    ids=["plan", "job"],
)
def test_the_api_models_are_the_table_field_by_field(model, leave_out):
    assert list(model.model_fields) == [s.name for s in SPECS if s.name not in leave_out]
    schema = model.model_json_schema()["properties"]
    for name, info in model.model_fields.items():
        spec = BY_NAME[name]
        assert info.default == spec.default and info.description == spec.help, name
        assert _bounds(info) == _expected_bounds(spec), name
        members = schema[name].get("anyOf", [schema[name]])
        enums = [m["enum"] for m in members if "enum" in m]
        assert enums == ([] if spec.choices is None else [list(spec.choices)]), name
        assert ({"type": "null"} in members) == spec.nullable, name


def test_the_service_only_tightens_the_planners_bounds():
    for name, maximum in SERVICE_MAXIMA.items():
        assert BY_NAME[name].maximum is None or maximum <= BY_NAME[name].maximum, name


def test_the_api_option_names_are_the_public_contract():
    assert tuple(PlanOptionsModel.model_fields) == API_PLAN_OPTIONS


def test_a_request_without_options_plans_with_the_planners_defaults():
    assert PlanOptions(**PlanOptionsModel().model_dump()) == PlanOptions()
    assert PlanOptions(**JobOptionsModel().model_dump()) == PlanOptions()


def test_the_api_refuses_an_option_the_table_does_not_have():
    with pytest.raises(ValueError, match="extra"):
        PlanOptionsModel.model_validate({"top": 3})


# the command line ---------------------------------------------------------------------------


def _plan_parser() -> argparse.ArgumentParser:
    sub = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices["plan"]


def _parse(*flags: str) -> argparse.Namespace:
    return cli.build_parser().parse_args(["plan", "--mesh", "sample:box", *flags])


def test_the_plan_flags_are_the_table_and_the_extras():
    dests = {a.dest for a in _plan_parser()._actions} - {"help"}
    assert dests == {spec.name for spec in SPECS} | CLI_EXTRAS


def test_the_cli_parses_every_option_with_its_default():
    args = _parse()
    for spec in SPECS:
        assert getattr(args, spec.name) == spec.default, spec.name


def _other_value(spec: OptionSpec) -> str:
    if spec.choices is not None:
        return spec.choices[-1]
    if spec.maximum is not None:
        return str(spec.maximum)
    base = 0 if spec.minimum is None else spec.minimum
    return str(spec.type(base + 7))


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.name)
def test_the_cli_parses_every_option_by_its_table_name(spec):
    flag = "--" + spec.name.replace("_", "-")
    if spec.type is bool:
        assert getattr(_parse(flag), spec.name) is True
        assert getattr(_parse("--no-" + flag[2:]), spec.name) is False
        return
    text = _other_value(spec)
    assert getattr(_parse(flag, text), spec.name) == spec.type(text)
    assert spec.type(text) != spec.default


def test_the_older_flags_still_work():
    assert _parse("--top", "3").top_k == 3 == _parse("--top-k", "3").top_k
    assert _parse("--no-curvature").curvature is False
    assert _parse("--verify").verify == "dexgraspbench"
    assert _parse("--verify", "strict").verify == "strict"


def test_the_cli_refuses_a_choice_the_table_does_not_have(capsys):
    with pytest.raises(SystemExit):
        _parse("--measure", "nonsense")
    assert "invalid choice" in capsys.readouterr().err


class _Planned(Exception):
    """Raised by a stand-in planner with the options it was given."""


def test_the_cli_plans_with_the_options_it_parsed(monkeypatch):
    def fake_plan(mesh, hand, task, options):
        raise _Planned(options)

    monkeypatch.setattr("planner.plan.plan", fake_plan)
    args = _parse("--top", "3", "--no-curvature", "--cone-edges", "12", "--pool-size", "64")
    with pytest.raises(_Planned) as planned:
        _plan(args)
    expected = PlanOptions(top_k=3, curvature=False, cone_edges=12, pool_size=64)
    assert planned.value.args[0] == expected


# batch manifests ----------------------------------------------------------------------------


def test_a_manifest_option_field_is_an_option_of_the_table():
    assert OPTION_FIELDS == tuple(s.name for s in SPECS if s.name != "seed")
    options = {spec.name: spec.default for spec in SPECS if spec.name != "seed"}
    (item,) = load_manifest({"items": [{"mesh": "sample:box", "options": options}]})
    assert item["options"] == dict(sorted(options.items()))


@pytest.mark.parametrize("unknown", ["top", "seed", "colour"])
def test_a_manifest_with_an_unknown_option_is_refused_naming_the_allowed(unknown):
    manifest = {"items": [{"mesh": "sample:box", "options": {unknown: 3}}]}
    with pytest.raises(ManifestError, match=f"unknown field.*'{unknown}'") as error:
        load_manifest(manifest)
    allowed = str(error.value).split("allowed: ", 1)[1]
    assert json.loads(allowed.replace("'", '"')) == list(OPTION_FIELDS)


# evaluate's dimension -----------------------------------------------------------------------


def test_evaluate_names_the_dimension_as_the_api_and_keeps_d(capsys):
    assert cli.main(["evaluate", "docs/examples/example_3_8.json"]) in (0, None)
    out = json.loads(capsys.readouterr().out)
    assert out["dimension"] == out["d"] == 3


# the result schema --------------------------------------------------------------------------

API_ONLY_KEYS = {"id", "status", "request"}
"""``PlanRecord`` keys the service adds to ``PlanResult.to_dict()``."""
REQUEST = {
    "mesh": "sample:box",
    "hand": "three-finger",
    "task": "lift_and_place",
    "options": {"candidates": 64, "refine": 0, "seed": 0, "top_k": 2},
}


@pytest.fixture(scope="module")
def planned() -> dict:
    request = PlanRequest.model_validate(REQUEST)
    options = PlanOptions(**request.options.model_dump())
    result = plan("sample:box", "three-finger", "lift_and_place", options)
    assert result.found
    return result.to_dict()


def test_a_plans_dict_is_a_plan_record(planned):
    record = PlanRecord.model_validate(done_record("0" * 32, REQUEST, planned))
    assert record.found and len(record.top) == 2
    assert math.isclose(record.grasp["pm"], planned["grasp"]["pm"])


def test_a_plans_dict_has_every_key_the_record_declares_and_no_other(planned):
    declared = set(PlanRecord.model_fields) - API_ONLY_KEYS
    assert set(planned) - declared == set(), "keys PlanRecord does not declare"
    assert declared - set(planned) == set(), "keys PlanRecord declares and the plan lacks"
    assert API_ONLY_KEYS <= set(PlanRecord.model_fields)
