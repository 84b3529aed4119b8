"""Benchmark the link clearances' spared queries (:func:`planner.hands.collision.link_clearances`).

For each named hand, 64 random postures within the joint limits, the object (the YCB mustard
bottle) placed with its centre at the fingertips' centroid (the hand closes around it, as in
stage 1's inverse kinematics) or 4 cm beyond it along the palm's z, and in this process, in
alternating rounds (best of ``--rounds``):

1. **exact**: every sample queried (``link_clearances`` without options; the baseline);
2. **least**: ``least=True``, the pieces whose Lipschitz lower bound exceeds another piece's
   representative clearance spared (what the taking's path checks and the result's clearance
   ask for: only the least clearance);
3. **screen**: ``cutoff=clearance + 1 mm`` (the bounding-box and group bounds) with
   ``least`` and ``decided_below=clearance`` (stage 1's collision filter, clearance 0);
4. **least, pieces** and **screen, pieces**: the same with the pieces' bounds alone (the
   sample hierarchy cut to its first level, ``GROUP_CELLS = ()``), as before the finer
   levels.

Printed per hand and placement: samples per posture, the seconds of each mode and their
ratio to the exact one, and the checks that make the figures honest: the least clearance of
``least`` equals the exact one bit for bit, and the screen decides every posture (clear or
not) as the exact clearances do. Needs the YCB meshes (``grasp-planner meshes fetch ycb``)
and, for a vendor hand, its models (``grasp-planner hands fetch``).

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_clearances.py [--hands three-finger,allegro]
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import copy  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from machine import cpu_model  # noqa: E402  (benchmarks/machine.py, beside this script)

from planner.geometry.body import body_frame, mesh_in_body_frame  # noqa: E402
from planner.geometry.mesh import load_mesh  # noqa: E402
from planner.hands import collision  # noqa: E402
from planner.hands.collision import link_clearances  # noqa: E402
from planner.hands.description import load_hand  # noqa: E402
from planner.hands.ik_solver import joint_limits  # noqa: E402
from planner.hands.kinematics import forward_kinematics  # noqa: E402

CLEARANCE = 0.0
"""Stage 1's default clearance (PlanOptions.clearance), m."""


def postures(hand, mesh_O, count: int, offset: float, rng) -> tuple[np.ndarray, np.ndarray]:
    """Random postures and object poses: the object's origin at the fingertips' centroid,
    moved ``offset`` along the palm's z."""
    lo, hi = joint_limits(hand)
    q = lo + (hi - lo) * rng.random((count, hand.dof))
    X_PO = np.broadcast_to(np.eye(4), (count, 4, 4)).copy()
    X_PO[:, :3, 3] = forward_kinematics(hand, q)[..., :3, 3].mean(axis=1)
    X_PO[:, 2, 3] += offset
    return q, X_PO


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hands", default="three-finger,allegro")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    bottle = load_mesh("ycb:006_mustard_bottle")
    mesh_O = mesh_in_body_frame(bottle, body_frame(bottle))
    rng = np.random.default_rng(0)
    for name in args.hands.split(","):
        hand = load_hand(name)
        pieces_only = pieces_hand(hand)
        for offset in (0.0, 0.04):
            q, X_PO = postures(hand, mesh_O, 64, offset, rng)
            modes = {
                "exact": {},
                "least": {"least": True},
                "screen": {
                    "cutoff": CLEARANCE + 1e-3,
                    "least": True,
                    "decided_below": CLEARANCE,
                },
            }
            modes["least, pieces"] = modes["least"]
            modes["screen, pieces"] = modes["screen"]
            best = dict.fromkeys(modes, np.inf)
            values = {}
            for _ in range(args.rounds):
                for label, options in modes.items():
                    which = pieces_only if label.endswith("pieces") else hand
                    start = time.perf_counter()
                    values[label] = link_clearances(which, q, mesh_O, X_PO, **options)
                    best[label] = min(best[label], time.perf_counter() - start)
            exact = values["exact"].min(axis=1)
            same_least = np.array_equal(values["least"].min(axis=1), exact)
            screened = values["screen"].min(axis=1)
            same_decisions = np.array_equal(screened < CLEARANCE, exact < CLEARANCE)
            collided = int(np.sum(exact < CLEARANCE))
            print(f"\n{name}, object {offset * 100:.0f} cm beyond the fingertips' centroid "
                  f"({collided}/64 postures collide):")  # fmt: skip
            for label in modes:
                print(f"  {label:14s} {best[label]:.4f} s  exact / {label} "
                      f"{best['exact'] / best[label]:.2f}x")  # fmt: skip
            for mode in ("least", "screen"):
                print(f"  {mode}, pieces / {mode}: "
                      f"{best[mode + ', pieces'] / best[mode]:.2f}x")  # fmt: skip
            print(
                f"  least clearance of 'least' equals the exact one: {same_least}; "
                f"'screen' decides every posture as the exact one: {same_decisions}"
            )


def pieces_hand(hand):
    """A copy of ``hand`` whose sample hierarchy (cached by the hand object) has the pieces
    alone: built now, with ``GROUP_CELLS`` emptied for the moment."""
    twin = copy.copy(hand)
    cells, collision.GROUP_CELLS = collision.GROUP_CELLS, ()
    try:
        collision._samples(twin, None)  # built and cached for the twin
    finally:
        collision.GROUP_CELLS = cells
    return twin


if __name__ == "__main__":
    main()
