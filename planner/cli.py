"""The ``grasp-planner`` command line: every command of the core. The web layer's commands
(``serve``, ``view``) are added by :mod:`api.cli`, the console script's entry point, since
``planner/`` never imports ``api/``; ``python -m planner.cli`` runs the core's commands only.

Errors in the user's input (a :class:`planner.errors.PlannerError`, or a usage error of the
command line itself) print one line on stderr and exit with status 2; a download that fails
(``hands fetch``: offline, pip failing, a corrupt wheel) prints one line and exits with
status 1. Any other exception is a bug, not the user's to fix: it prints an "internal error"
line and its traceback, and exits with status 1.

This module is :func:`build_parser`, which adds each group's commands in turn, and :func:`main`;
the commands it runs, and each group's flags and their help, are in :mod:`planner.commands`,
one module per group.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Callable, Sequence

from planner.commands import grasps, hands, library, paper, planning
from planner.commands.common import UsageError
from planner.errors import PlannerError

__all__ = ["UsageError", "build_parser", "main"]

EXIT_USAGE = 2
"""A user error: a :class:`UsageError` or a :class:`planner.errors.PlannerError`, in one line."""
EXIT_INTERNAL = 1
"""Any other exception: a bug, reported as :data:`INTERNAL_ERROR` and its traceback."""
INTERNAL_ERROR = "grasp-planner: internal error (a bug, please report it with this traceback):"
EXIT_BROKEN_PIPE = 141
"""128 + SIGPIPE: what a shell reports for a command whose reader closed the pipe."""


def build_parser(
    add_commands: Callable[[argparse._SubParsersAction], None] | None = None,
) -> argparse.ArgumentParser:
    """The core's command line; ``add_commands`` adds a higher layer's subcommands after the
    core's (``serve`` and ``view``: :func:`api.cli.add_web_commands`)."""
    parser = argparse.ArgumentParser(
        prog="grasp-planner",
        description="Task-oriented grasp analysis after Li, Hsu & Sastry (1987).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    planning.add_parser(sub)  # plan, batch
    grasps.add_parser(sub)  # evaluate, verify, export
    paper.add_parser(sub)  # reproduce, simulate
    library.add_meshes_parser(sub)
    hands.add_parser(sub)
    library.add_tasks_parser(sub)
    if add_commands is not None:
        add_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None, parser: argparse.ArgumentParser | None = None) -> int:
    """Run one command of ``parser`` (default :func:`build_parser`, the core's commands) and
    return the exit status. The ``grasp-planner`` console script is :func:`api.cli.main`, which
    adds the web layer's commands."""
    args = (parser or build_parser()).parse_args(argv)
    try:
        status = args.run(args)
    except (UsageError, PlannerError) as error:
        print(f"grasp-planner: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # the reader left (``| head``): stop quietly, as cat does
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except Exception:  # not the user's to fix: a bug, reported with its traceback
        print(INTERNAL_ERROR, file=sys.stderr)
        traceback.print_exc()
        return EXIT_INTERNAL
    return status if isinstance(status, int) else 0


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that flushing it at exit raises no second error."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


if __name__ == "__main__":
    sys.exit(main())
