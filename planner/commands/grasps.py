"""The commands of ``grasp-planner`` on one grasp, given as JSON or as a plan's (``plan --out``):
``evaluate`` (its measures), ``verify`` (hold it in MuJoCo under a published protocol; exit
status 0 when it holds, 1 when not) and ``export`` (for a robot: a MoveIt grasp, a joint state
or the palm's pose in the mesh frame).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from planner.commands.common import UsageError, _print_json, _read_json


def _evaluate(args: argparse.Namespace) -> None:
    from planner.evaluate import evaluate_grasp, plan_evaluation_input

    data = _read_json(args.file)
    if isinstance(data, dict) and "top" in data and "found" in data:  # a plan's --out
        data = plan_evaluation_input(data, args.top, hand=args.hand)
    elif args.top != 0 or args.hand is not None:
        raise UsageError("evaluate: --top and --hand apply to a plan's JSON (plan --out) only")
    result = evaluate_grasp(data)
    if not args.with_matrices:
        result.pop("G", None)
        result.pop("J_h", None)
    _print_json(result)


def _verify(args: argparse.Namespace) -> int:
    """Verify one grasp of a plan's JSON in MuJoCo; exit 0 when it holds, 1 when not."""
    import numpy as np

    from planner.geometry.body import body_frame, mesh_in_body_frame
    from planner.geometry.mesh import load_mesh
    from planner.hands.catalogue import hand_names
    from planner.hands.description import load_hand
    from planner.taking import verification

    data = _read_json(args.plan)
    if not isinstance(data, dict) or not data.get("found") or not data.get("top"):
        raise UsageError(f"verify: {args.plan} holds no found grasp (a plan's --out JSON)")
    if not 0 <= args.top < len(data["top"]):
        raise UsageError(f"verify: --top must lie in [0, {len(data['top']) - 1}]")
    grasp = data["top"][args.top]
    taking = grasp.get("taking")
    if not taking or "q_pregrasp" not in taking:
        raise UsageError("verify: the grasp has no pre-grasp and squeeze (plan it again)")
    if not args.hand and data.get("hand") not in hand_names():
        raise UsageError(
            f"verify: the plan's hand {data.get('hand')!r} is neither built in nor a vendor "
            "hand; give its file with --hand HAND.yaml"
        )
    if not args.mesh and not data.get("mesh"):
        raise UsageError("verify: the plan does not name its mesh; give it with --mesh FILE")
    hand = load_hand(args.hand or data["hand"])
    obj = load_mesh(args.mesh or data["mesh"])
    body = body_frame(obj, mass=data["mass"])
    result = verification(
        hand, taking, np.asarray(grasp["X_PO"]), mesh_in_body_frame(obj, body), data["mass"],
        data["mu0"], data["mu_torsion0"], protocol=args.protocol,
    )  # fmt: skip
    _print_json(result)
    return 0 if result["success"] else 1


def _export(args: argparse.Namespace) -> None:
    """A plan's grasp for a robot (planner.export): a MoveIt grasp, a joint state or the
    palm's pose in the mesh frame, printed as JSON or written to --out."""
    from planner.export import export

    options: dict[str, Any] = {}
    if args.posture is not None:
        if args.format == "palm-pose":
            raise UsageError("export: --posture applies to moveit-grasp and joint-state only")
        options["posture"] = args.posture
    if args.frame_id is not None:
        if args.format != "moveit-grasp":
            raise UsageError("export: --frame-id applies to moveit-grasp only")
        options["frame_id"] = args.frame_id
    if args.approach_frame is not None:
        if args.format != "moveit-grasp":
            raise UsageError("export: --approach-frame applies to moveit-grasp only")
        options["approach_frame"] = args.approach_frame
    result = export(_read_json(args.plan), args.format, args.top, **options)
    if args.out:
        try:
            Path(args.out).write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
        except OSError as error:
            raise UsageError(f"{args.out}: cannot write: {error.strerror}") from None
        print(f"wrote {args.out}: {args.format} of grasp {args.top}")
        return
    _print_json(result)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Add ``evaluate``, ``verify`` and ``export``, their flags and help, to the subcommands
    ``subparsers`` of :func:`planner.cli.build_parser`."""
    _add_evaluate_parser(subparsers)
    _add_verify_parser(subparsers)
    _add_export_parser(subparsers)


def _add_evaluate_parser(subparsers: argparse._SubParsersAction) -> None:
    """``evaluate``: the grasp or plan file, which grasp of a plan, its hand, the matrices."""
    evaluate = subparsers.add_parser(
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


def _add_verify_parser(subparsers: argparse._SubParsersAction) -> None:
    """``verify``: the plan, the protocol, the hand and mesh when not loadable, which grasp."""
    verify = subparsers.add_parser(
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


def _add_export_parser(subparsers: argparse._SubParsersAction) -> None:
    """``export``: the plan, the output format, which grasp and posture, the frames, the file."""
    export = subparsers.add_parser(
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
