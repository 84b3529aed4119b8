"""The commands of ``grasp-planner`` on the libraries a plan draws on: ``meshes`` (inspect a
mesh, with the contact geometry at given points; list the meshes; fetch the YCB objects) and
``tasks`` (list the task library, show one task).
"""

from __future__ import annotations

import argparse
import sys

from planner.commands.common import UsageError, _print_json, _read_json


def _tasks(args: argparse.Namespace) -> None:
    from planner.tasks import get_task, task_library

    if args.action == "list":
        for task in task_library().values():
            print(f"{task.id:<16} d={task.dimension} gamma={task.gamma:<5g} {task.title}")
    else:
        if not args.id:
            raise UsageError("tasks show: give a task id (see 'grasp-planner tasks list')")
        _print_json(get_task(args.id).to_dict())


def _meshes(args: argparse.Namespace) -> None:
    if args.action == "list":
        from planner.geometry.summary import list_meshes

        entries = list_meshes()
        if args.json:
            _print_json(entries)
            return
        for entry in entries:
            print(f"{entry['ref']:<32} {entry.get('description', entry.get('path', ''))}")
        if not any(entry["kind"] == "ycb" for entry in entries):
            print("(no YCB objects yet: 'grasp-planner meshes fetch ycb' downloads them)")
        return
    if args.action == "fetch":
        from planner.geometry.ycb import fetch_ycb

        if args.ref != "ycb":
            raise UsageError(f"meshes fetch: only 'ycb' can be fetched, got {args.ref!r}")
        path = fetch_ycb(progress=lambda message: print(message, file=sys.stderr))
        print(path)
        return
    if not args.ref:
        raise UsageError("meshes inspect: give a mesh (a path, sample:NAME or ycb:ID)")
    from planner.geometry.body import body_frame
    from planner.geometry.mesh import load_mesh
    from planner.geometry.summary import mesh_summary

    obj = load_mesh(args.ref, file_type=args.format, scale=args.scale)
    result = mesh_summary(obj, body_frame(obj, density=args.density, mass=args.mass))
    if args.at:
        from planner.geometry.friction import contact_geometry

        points = _read_json(args.at)
        result["contacts"] = contact_geometry(
            obj.mesh, points, args.fingertip, args.patch_radius, args.mu, args.mu_torsion
        ).to_dict()
    _print_json(result)


def add_meshes_parser(subparsers: argparse._SubParsersAction) -> None:
    """Add ``meshes``, its flags and help, to the subcommands ``subparsers`` of
    :func:`planner.cli.build_parser` (before ``hands``; ``tasks`` comes after it)."""
    meshes = subparsers.add_parser("meshes", help="object meshes: inspect, list, fetch ycb")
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


def add_tasks_parser(subparsers: argparse._SubParsersAction) -> None:
    """Add ``tasks``, its arguments and help, to the subcommands ``subparsers`` of
    :func:`planner.cli.build_parser` (after ``hands``)."""
    tasks = subparsers.add_parser("tasks", help="the task library")
    tasks.add_argument("action", choices=["list", "show"])
    tasks.add_argument("id", nargs="?")
    tasks.set_defaults(run=_tasks)
