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
