"""The ``grasp-planner`` command line: every command of the core. The web layer's commands
(``serve``, ``view``) are added by :mod:`api.cli`, the console script's entry point, since
``planner/`` never imports ``api/``; ``python -m planner.cli`` runs the core's commands only.

Errors in the user's input (a :class:`planner.errors.PlannerError`, or a usage error of the
command line itself) print one line on stderr and exit with status 2; a download that fails
(``hands fetch``: offline, pip failing, a corrupt wheel) prints one line and exits with
status 1. Any other exception is a bug, not the user's to fix: it prints an "internal error"
line and its traceback, and exits with status 1.

This module is the parser (every command's flags and their help) and :func:`main`; the
commands it runs are in :mod:`planner.commands`, one module per group.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Callable, Sequence
from typing import Any

from planner.commands.common import UsageError
from planner.commands.grasps import _evaluate, _export, _verify
from planner.commands.hands import _hands
from planner.commands.library import _meshes, _tasks
from planner.commands.paper import _reproduce, _simulate
from planner.commands.planning import _batch, _plan
from planner.errors import PlannerError
from planner.options import OptionSpec, option_specs

__all__ = ["UsageError", "build_parser", "main"]

EXIT_USAGE = 2
"""A user error: a :class:`UsageError` or a :class:`planner.errors.PlannerError`, in one line."""
EXIT_INTERNAL = 1
"""Any other exception: a bug, reported as :data:`INTERNAL_ERROR` and its traceback."""
INTERNAL_ERROR = "grasp-planner: internal error (a bug, please report it with this traceback):"
EXIT_BROKEN_PIPE = 141
"""128 + SIGPIPE: what a shell reports for a command whose reader closed the pipe."""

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

    p = sub.add_parser("plan", help="plan the grasp that maximises a task's PM (3.1-6)")
    p.add_argument("--mesh", required=True, help="a mesh file, sample:<name> or ycb:<id>")
    p.add_argument(
        "--scale",
        type=float,
        default=1.0,
        help="multiplies the mesh's coordinates into metres (0.001 for a file in millimetres)",
    )
    p.add_argument(
        "--format", help="mesh file format when the suffix does not say (stl, obj, ply, off, glb)"
    )
    p.add_argument(
        "--hand",
        default="three-finger",
        help="a built-in or vendor hand (grasp-planner hands list) or a hand file",
    )
    p.add_argument("--task", help="a library task id (grasp-planner tasks list), or none")
    _add_option_flags(p)
    p.add_argument("--out", metavar="grasp.json", help="write the whole result as JSON")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--render", metavar="grasp.png", help="draw the best grasp (frame M)")
    p.add_argument(
        "--render-grid",
        metavar="grid.png",
        help="draw the top grasps side by side, one panel each (frame M)",
    )
    p.add_argument(
        "--grid",
        type=int,
        metavar="K",
        help="with --render-grid: the K best grasps, 1 to --top-k (default: all of top, at most 6)",
    )
    p.add_argument("--scene", metavar="grasp.glb", help="write the best grasp as a glTF scene")
    p.add_argument(
        "--scene-frame",
        choices=["O", "M"],
        default="O",
        help="the scene's frame: O, the body frame (default), or M, the mesh file's",
    )
    p.set_defaults(run=_plan)

    b = sub.add_parser("batch", help="plan every item of a manifest, resumably")
    b.add_argument("manifest", help="a YAML, JSON or JSON-lines manifest")
    b.add_argument("--out", required=True, metavar="results.jsonl", help="one line per item")
    b.add_argument("--workers", type=int, help="processes (default: every CPU)")
    b.add_argument(
        "--ray", nargs="?", const="", metavar="ADDRESS", help="run on Ray (local when no address)"
    )
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.set_defaults(run=_batch)

    evaluate = sub.add_parser(
        "evaluate",
        help="measures of one grasp given as JSON, or of a plan's grasp (its --out JSON)",
    )
    evaluate.add_argument(
        "file",
        help="a JSON file, or - for standard input: a grasp (planner.evaluate's schema) or a "
        "plan (grasp-planner plan --out), whose grasp then gets the plan's own measures",
    )
    evaluate.add_argument(
        "--top", type=int, default=0, help="with a plan: which grasp of its top list (0: first)"
    )
    evaluate.add_argument(
        "--hand",
        help="with a plan: the hand file it was planned with, when the hand is neither built "
        "in nor a vendor hand (without it the plan's J_h stands in for the posture)",
    )
    evaluate.add_argument(
        "--with-matrices",
        action="store_true",
        help="include G (and the J_h of a posture) in the output",
    )
    evaluate.set_defaults(run=_evaluate)

    verify = sub.add_parser(
        "verify", help="hold a planned grasp in MuJoCo under a published protocol"
    )
    verify.add_argument("plan", help="a plan's JSON (grasp-planner plan --out)")
    verify.add_argument(
        "--protocol", default="dexgraspbench", help="dexgraspbench (default) or strict"
    )
    verify.add_argument(
        "--hand", help="the hand file, when the plan's hand is neither built in nor a vendor hand"
    )
    verify.add_argument("--mesh", help="the object, when the plan's mesh source is not loadable")
    verify.add_argument("--top", type=int, default=0, help="which grasp of the top list (0: best)")
    verify.set_defaults(run=_verify)

    export = sub.add_parser(
        "export",
        help="a plan's grasp for a robot: a MoveIt grasp, a joint state or the palm's pose",
    )
    export.add_argument("plan", help="a plan's JSON (grasp-planner plan --out), or - for stdin")
    export.add_argument(
        "--format",
        required=True,
        choices=["moveit-grasp", "joint-state", "palm-pose"],
        help="moveit-grasp: moveit_msgs/Grasp (pose in the mesh frame); joint-state: "
        "sensor_msgs/JointState; palm-pose: the palm's pose in the mesh frame and its inverse",
    )
    export.add_argument("--top", type=int, default=0, help="which grasp of the top list (0: best)")
    export.add_argument(
        "--posture",
        choices=["grasp", "squeeze", "pregrasp"],
        help="joint-state: which posture (default grasp, the plan's q); moveit-grasp: the "
        "grasp_posture's positions, grasp (default) or squeeze (the squeeze targets)",
    )
    export.add_argument(
        "--frame-id",
        help="moveit-grasp: the object's name in the planning scene, whose frame is the mesh "
        "file's (default object)",
    )
    export.add_argument(
        "--approach-frame",
        choices=["object", "palm"],
        help="moveit-grasp: the frame of the approach and retreat directions (default object)",
    )
    export.add_argument("--out", metavar="FILE.json", help="write the JSON here instead")
    export.set_defaults(run=_export)

    reproduce = sub.add_parser("reproduce", help="reproduce a figure of the paper")
    reproduce.add_argument("figure", choices=["figure-11", "figure-5", "figure-6"])
    reproduce.add_argument("--plot", metavar="FILE.png", help="figure-11: write the plot")
    reproduce.add_argument("--json", action="store_true", help="figure-11: print JSON")
    reproduce.add_argument(
        "--step", type=float, default=6.0, help="figure-11: grid step in degrees (the paper's is 6)"
    )
    reproduce.set_defaults(run=_reproduce)

    simulate = sub.add_parser("simulate", help="Section 4.2: the coordinated control law")
    simulate.add_argument(
        "--internal-force",
        type=float,
        default=10.0,
        metavar="F",
        help="desired squeeze per contact (the paper's 0 or 10 units)",
    )
    simulate.add_argument(
        "--duration", type=float, default=10.0, metavar="T", help="simulated seconds"
    )
    simulate.add_argument("--plot", metavar="FILE.png", help="write the plot (Figures 13-15)")
    simulate.add_argument("--animation", metavar="FILE.gif", help="write a GIF (needs Pillow)")
    simulate.add_argument("--json", action="store_true", help="print the time series as JSON")
    simulate.set_defaults(run=_simulate)

    meshes = sub.add_parser("meshes", help="object meshes: inspect, list, fetch ycb")
    meshes.add_argument("action", choices=["inspect", "list", "fetch"])
    meshes.add_argument("ref", nargs="?", help="inspect: a path, sample:NAME or ycb:ID; fetch: ycb")
    meshes.add_argument(
        "--format", help="file format when the suffix does not say (stl, obj, ply, off, glb)"
    )
    meshes.add_argument(
        "--scale",
        type=float,
        default=1.0,
        help="multiplies coordinates into metres (0.001 for millimetres)",
    )
    meshes.add_argument("--density", type=float, help="kg/m^3 (default: water)")
    meshes.add_argument("--mass", type=float, help="kg (instead of a density)")
    meshes.add_argument(
        "--at",
        metavar="POINTS.json",
        help="a JSON list of points in the mesh file's frame to query",
    )
    meshes.add_argument(
        "--fingertip",
        default="sphere:0.01",
        help="sphere:R, cup:R, pad or general:K1,K2[,ANGLE] (default sphere:0.01)",
    )
    meshes.add_argument(
        "--patch-radius",
        type=float,
        default=0.005,
        help="contact patch radius a in m (default 0.005)",
    )
    meshes.add_argument("--mu", type=float, default=0.5, help="nominal Coulomb coefficient")
    meshes.add_argument(
        "--mu-torsion", type=float, default=0.0, help="nominal torsional coefficient (m)"
    )
    meshes.add_argument(
        "--json", action="store_true", help="list: print JSON (inspect always prints JSON)"
    )
    meshes.set_defaults(run=_meshes)

    hands = sub.add_parser(
        "hands", help="hands: list, show, fetch vendor hands, import URDF/MJCF, kinematics"
    )
    hands.add_argument("action", choices=["list", "show", "fetch", "import", "fk", "export"])
    hands.add_argument(
        "ref",
        nargs="*",
        help="a built-in or vendor hand name or a hand file; import: the URDF or MJCF file; "
        "fetch: vendor hand names (default: all)",
    )
    hands.add_argument("--json", action="store_true", help="list: print JSON (show: always)")
    hands.add_argument(
        "--wheels",
        metavar="DIR",
        help="fetch: a folder holding the pinned wheels, downloaded elsewhere (offline)",
    )
    hands.add_argument(
        "--q",
        metavar="Q.json",
        help="fk: joint values (object name -> value, or a list in the order 'show' prints)",
    )
    hands.add_argument("--palm", help="import: the palm link (URDF) or body (MJCF)")
    hands.add_argument("--tips", help="import: fingertip links/bodies/sites, comma-separated")
    hands.add_argument(
        "--tip-radius",
        type=float,
        help="import: fingertip sphere radius (m) where the file has none",
    )
    hands.add_argument(
        "--tip-offset",
        metavar="X,Y,Z[;X,Y,Z...]",
        help="import: fingertip sphere centre (m) in the tip link's frame, for all tips or one "
        "per tip ('-' keeps the file's); default the file's sphere, capsule end or mesh fit",
    )
    hands.add_argument(
        "--pad-direction",
        metavar="X,Y,Z[;X,Y,Z...]",
        help="import: the fingertip's usable side, a direction in the fingertip frame",
    )
    hands.add_argument(
        "--pad-cone",
        type=float,
        metavar="DEG",
        help="import: half-angle (degrees) of the usable side around the pad direction",
    )
    hands.add_argument("--mjcf", metavar="FILE.xml", help="export: the MuJoCo MJCF to write")
    hands.add_argument("--name", help="import: the hand's name (default: the file's stem)")
    hands.add_argument("--out", help="import: the hand description to write (YAML)")
    hands.set_defaults(run=_hands)

    tasks = sub.add_parser("tasks", help="the task library")
    tasks.add_argument("action", choices=["list", "show"])
    tasks.add_argument("id", nargs="?")
    tasks.set_defaults(run=_tasks)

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
