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
