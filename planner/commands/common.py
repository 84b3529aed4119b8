"""What every command of ``grasp-planner`` shares: :class:`UsageError`, the user error of the
command line itself (reported by :func:`planner.cli.main` in one line, exit status 2), reading
a JSON input (a file, or ``-`` for standard input; a file that cannot be read or invalid JSON
is a usage error) and printing a JSON output.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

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
