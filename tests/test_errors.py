"""The error contract: every error ``planner`` raises on purpose is a ``PlannerError`` (a 4xx,
a one-line CLI message); anything else is a bug (a logged 500 with no internals, a CLI
traceback)."""

from __future__ import annotations

import ast
import importlib
import inspect
import logging
import pkgutil
from pathlib import Path

import pytest

import planner
from planner import cli
from planner.errors import InputError, PlannerError

ROOT = Path(__file__).resolve().parents[1]

BARE_VALUE_ERRORS_ALLOWED: dict[str, str] = {}
"""``path:line`` of a ``raise ValueError`` left in ``planner/`` -> why it stays. Empty: every
deliberate one reports bad input and is an :class:`InputError`."""

NOT_PLANNER_ERRORS = {"planner.commands.common.UsageError": "the command line's own usage errors"}
"""Public exception classes of ``planner`` outside the family, and why."""

BUGS = [
    ValueError("operands could not be broadcast together with shapes (3,) (4,) /srv/secret"),
    KeyError("/srv/secret"),
]


def _modules():
    for info in pkgutil.walk_packages(planner.__path__, "planner."):
        try:
            yield importlib.import_module(info.name)
        except ImportError:  # an optional dependency missing: nothing of it can raise here
            continue


def test_every_public_error_class_of_planner_is_a_planner_error():
    found = {}
    for module in _modules():
        for name, cls in vars(module).items():
            if (
                inspect.isclass(cls)
                and issubclass(cls, BaseException)
                and cls.__module__ == module.__name__
                and not name.startswith("_")
            ):
                found[f"{module.__name__}.{name}"] = cls
    assert {"planner.errors.InputError", "planner.errors.MeshError"} <= set(found)
    wrong = sorted(
        name
        for name, cls in found.items()
        if not issubclass(cls, PlannerError) and name not in NOT_PLANNER_ERRORS
    )
    assert not wrong, f"not PlannerErrors: {wrong}"
    assert issubclass(PlannerError, ValueError)  # old ``except ValueError`` callers still work


def _bare_value_errors(source: str, label: str) -> list[str]:
    """``label:line`` of every ``raise ValueError``/``raise ValueError(...)`` in ``source``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Raise) and node.exc is not None:
            exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(exc, ast.Name) and exc.id == "ValueError":
                out.append(node.lineno)
    return [f"{label}:{line}" for line in sorted(out)]


def test_the_check_finds_a_bare_value_error():
    source = "def f(x):\n    if x:\n        raise ValueError('x')\n    raise ValueError\n"
    assert _bare_value_errors(source, "m.py") == ["m.py:3", "m.py:4"]
    assert _bare_value_errors("raise InputError('x')\n", "m.py") == []


def test_no_module_of_planner_raises_a_bare_value_error():
    found = []
    for path in sorted((ROOT / "planner").rglob("*.py")):
        label = path.relative_to(ROOT).as_posix()
        found += _bare_value_errors(path.read_text(), label)
    unexpected = sorted(set(found) - set(BARE_VALUE_ERRORS_ALLOWED))
    assert not unexpected, f"raise a PlannerError (planner.errors) instead: {unexpected}"


# the HTTP service ------------------------------------------------------------------------------

fastapi = pytest.importorskip("fastapi")
pytest.importorskip("httpx")

from fastapi.testclient import TestClient  # noqa: E402

from api.app import create_app  # noqa: E402
from api.errors import INTERNAL  # noqa: E402
from api.settings import Settings  # noqa: E402
from tests.test_api import SPHERE, assert_problem  # noqa: E402
from tests.test_api_plans import BOX_PLAN, accept_plan, poll_plan  # noqa: E402


@pytest.fixture
def client(tmp_path):
    app = create_app(Settings(storage_dir=tmp_path / "store"))
    with TestClient(app, raise_server_exceptions=False) as c:  # as a real server answers
        yield c


def _assert_internal(body: dict) -> None:
    assert body["status"] == 500 and body["detail"] == INTERNAL
    assert body["title"] == "Internal Server Error" and body["type"] == "about:blank"
    assert "secret" not in str(body) and "broadcast" not in str(body)


def _logged(caplog, error: BaseException) -> logging.LogRecord:
    (record,) = [r for r in caplog.records if r.exc_info and r.exc_info[1] is error]
    assert record.levelno == logging.ERROR and record.name == "api"
    return record


@pytest.mark.parametrize("bug", BUGS, ids=["ValueError", "KeyError"])
def test_a_bug_in_the_core_is_a_logged_500_without_internals(client, monkeypatch, caplog, bug):
    def broken(data):
        raise bug

    monkeypatch.setattr("api.routers.evaluations.evaluate_grasp", broken)
    with caplog.at_level(logging.ERROR, logger="api"):
        response = client.post("/v1/evaluations", json=SPHERE)
    _assert_internal(assert_problem(response, 500, INTERNAL))
    assert "/v1/evaluations" in _logged(caplog, bug).getMessage()


def test_a_planner_error_from_the_core_is_still_a_422_with_its_message(client, monkeypatch):
    def refusing(data):
        raise InputError("contacts[0].normal: zero vector")

    monkeypatch.setattr("api.routers.evaluations.evaluate_grasp", refusing)
    body = assert_problem(client.post("/v1/evaluations", json=SPHERE), 422, "zero vector")
    assert body["title"] == "Invalid input" and body["detail"] == "contacts[0].normal: zero vector"


def test_a_bug_in_a_background_plan_fails_it_with_a_logged_500(client, monkeypatch, caplog):
    import planner.problem as problem_module

    bug = BUGS[0]

    def broken(*args, **kwargs):
        raise bug

    monkeypatch.setattr(problem_module, "prepare_object", broken)
    with caplog.at_level(logging.ERROR, logger="api"):
        plan_id = accept_plan(client, BOX_PLAN)["id"]
        failed, _ = poll_plan(client, plan_id)
    assert failed["status"] == "failed"
    _assert_internal(failed["error"])
    assert plan_id in _logged(caplog, bug).getMessage()


# the command line ------------------------------------------------------------------------------


def test_the_cli_reports_a_bug_as_an_internal_error_with_its_traceback(monkeypatch, capsys):
    def broken():
        raise KeyError("tasks")

    monkeypatch.setattr("planner.tasks.task_library", broken)
    assert cli.main(["tasks", "list"]) == cli.EXIT_INTERNAL == 1
    err = capsys.readouterr().err
    assert err.startswith(cli.INTERNAL_ERROR)
    assert "Traceback (most recent call last)" in err and "KeyError: 'tasks'" in err


def test_the_cli_reports_a_planner_error_in_one_line(capsys):
    assert cli.main(["tasks", "show", "no_such_task"]) == cli.EXIT_USAGE == 2
    err = capsys.readouterr().err
    assert err.startswith("grasp-planner: error: ") and "no_such_task" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_the_cli_reports_a_bad_setting_in_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("GRASP_PLANNER_STORAGE_DIR", str(tmp_path / "store"))
    monkeypatch.setenv("GRASP_PLANNER_MAX_FACES", "many")  # stops serve before it listens
    from api import cli as console_script

    assert console_script.main(["serve", "--port", "0"]) == cli.EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("grasp-planner: error: settings: GRASP_PLANNER_MAX_FACES: ")
