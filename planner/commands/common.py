"""What every command of ``grasp-planner`` shares: :class:`UsageError`, the user error of the
command line itself (reported by :func:`planner.cli.main` in one line, exit status 2), reading
a JSON input (a file, or ``-`` for standard input; a file that cannot be read or invalid JSON
is a usage error), printing a JSON output, and the flags of the option table
(:mod:`planner.options`) that a command's parser adds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from planner.options import OptionSpec, option_specs
from planner.serialize import jsonable

__all__ = ["UsageError"]


class UsageError(Exception):
    """A user error the CLI reports in one line."""


def _print_json(value: Any) -> None:
    print(json.dumps(jsonable(value), indent=2, allow_nan=False))


def _read_json(source: str) -> Any:
    try:
        text = sys.stdin.read() if source == "-" else Path(source).read_text()
    except OSError as error:
        raise UsageError(f"{source}: cannot read: {error.strerror}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        where = "stdin" if source == "-" else source
        raise UsageError(
            f"{where}: invalid JSON at line {error.lineno} column {error.colno}: {error.msg}"
        ) from None


OPTION_ALIASES = {"top_k": ("--top",)}
"""Older spellings of ``plan`` flags, kept working beside the table's ``--name-with-dashes``."""
OPTION_FLAG_EXTRAS = {
    "verify": {"nargs": "?", "const": "dexgraspbench", "metavar": "PROTOCOL"},
    "time_budget": {"metavar": "SECONDS"},
}
"""What the command line adds to an option's table row (``--verify`` alone: dexgraspbench)."""


def _option_flag(spec: OptionSpec) -> dict[str, Any]:
    """The ``add_argument`` keywords of an option of the table (:mod:`planner.options`)."""
    keywords: dict[str, Any] = {"dest": spec.name, "default": spec.default, "help": spec.help}
    if spec.choices is not None:
        keywords["help"] += f" ({', '.join(spec.choices)})"
    if spec.default is not None:
        keywords["help"] += " (default: %(default)s)"
    if spec.type is bool:  # --name / --no-name
        return keywords | {"action": argparse.BooleanOptionalAction}
    keywords |= {"type": spec.type, "choices": spec.choices}
    return keywords | OPTION_FLAG_EXTRAS.get(spec.name, {})


def _flag_words(name: str) -> str:
    return name.replace("_", "-")


def _add_option_flags(parser: argparse.ArgumentParser) -> None:
    """A flag per option of the table, ``--name-with-dashes`` (and its older spellings,
    :data:`OPTION_ALIASES`); booleans as ``--name`` / ``--no-name``."""
    for spec in option_specs():
        flags = (f"--{_flag_words(spec.name)}", *OPTION_ALIASES.get(spec.name, ()))
        parser.add_argument(*flags, **_option_flag(spec))
