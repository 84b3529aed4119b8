"""The ``grasp-planner`` console script: the core's commands (:mod:`planner.cli`) and the web
layer's, ``serve`` (the HTTP service) and ``view`` (the web page of one saved plan).

The commands live in the layer they run: :mod:`planner.cli` never imports ``api/``, so the
commands that need the web stack are added here, after the core's, and everything else
(parsing, the exit statuses, the one-line errors) is :func:`planner.cli.main`'s. The web stack
is imported when ``serve`` or ``view`` runs, so the other commands start without it.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from planner import cli
from planner.commands.common import UsageError

__all__ = ["add_web_commands", "build_parser", "main"]


def _serve(args: argparse.Namespace) -> None:
    """Run the HTTP service (:func:`api.server.serve`)."""
    try:  # imported when the command runs: the other commands start without the web stack
        from api.server import serve
    except ImportError as error:
        raise UsageError(
            f"serve needs the service dependencies ({error.name} is missing): "
            "reinstall grasp-planner (pip install grasp-planner)"
        ) from None
    if args.processes < 1:
        raise UsageError(f"--processes: at least 1, got {args.processes}")
    try:
        serve(
            args.host,
            args.port,
            workers=args.workers,
            processes=args.processes,
            access_log=not args.no_access_log,
        )
    except OSError as error:  # the address: in use, not this machine's, a privileged port
        raise UsageError(f"cannot listen on {args.host}:{args.port}: {error.strerror}") from None
    # a bad GRASP_PLANNER_* setting is an InputError: main reports it in one line


def _view(args: argparse.Namespace) -> None:
    """Serve the web page for one saved plan (``plan --out``) on 127.0.0.1; print its URL."""
    try:  # the web layer is imported here only, as for serve
        from api.view import view
    except ImportError as error:
        raise UsageError(
            f"view needs the service dependencies ({error.name} is missing): "
            "reinstall grasp-planner (pip install grasp-planner)"
        ) from None
    try:
        view(args.plan, port=args.port, mesh=args.mesh, hand=args.hand, scale=args.scale)
    except OSError as error:  # the port: in use, or privileged
        raise UsageError(f"cannot listen on 127.0.0.1:{args.port}: {error.strerror}") from None
    except KeyboardInterrupt:
        pass


def add_web_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``serve`` and ``view`` to the subcommands ``sub`` of :func:`planner.cli.build_parser`."""
    serve = sub.add_parser("serve", help="run the HTTP service (uvicorn)")
    serve.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    serve.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    serve.add_argument(
        "--workers",
        type=int,
        default=None,
        help="threads of the pool for CPU-bound work (default: GRASP_PLANNER_WORKERS)",
    )
    serve.add_argument(
        "--processes",
        type=int,
        default=1,
        help="server processes sharing the port and the store (default 1; one per core "
        "serves the most evaluations: they are mostly Python and hold the GIL)",
    )
    serve.add_argument("--no-access-log", action="store_true", help="no line per request on stderr")
    serve.set_defaults(run=_serve)

    view = sub.add_parser("view", help="the web page for one saved plan, on 127.0.0.1")
    view.add_argument("plan", help="a plan's JSON (grasp-planner plan --out)")
    view.add_argument("--port", type=int, default=0, help="port (default: a free one)")
    view.add_argument("--mesh", help="the mesh file, when not the one the plan names")
    view.add_argument("--scale", type=float, default=1.0, help="--mesh: coordinates to metres")
    view.add_argument("--hand", metavar="HAND.yaml", help="the hand, when it is not built in")
    view.set_defaults(run=_view)


def build_parser() -> argparse.ArgumentParser:
    """Every command of ``grasp-planner``: the core's, then ``serve`` and ``view``."""
    return cli.build_parser(add_web_commands)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``grasp-planner`` console script; returns the exit status."""
    return cli.main(argv, build_parser())


if __name__ == "__main__":
    sys.exit(main())
