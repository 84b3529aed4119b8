"""Benchmark the surface samples of mesh links (:func:`planner.hands.shapes.shape_surface_points`).

For each named hand with mesh collision shapes, two sample sets of every link and the palm
are built in this process, at the stage-1 screen's spacing
(:data:`planner.hands.shapes.SCREEN_SHAPE_SPACING`) and at the default one:

1. **baseline**: the earlier construction, re-implemented here as it was: the hull's vertices
   and, per hull face, a barycentric grid of ``ceil(longest edge / spacing)`` steps along two
   of its edges (a sliver face gets a square grid of its longest edge);
2. **current**: :func:`planner.hands.shapes.shape_surface_points` (per-face grids along the
   longest and shortest edges, thinned to one point per cube of half the spacing).

Printed per hand and spacing: the number of samples, the covering radius actually measured
(the largest distance from 20,000 random points on the hulls to the nearest sample; the stated
bound is :func:`planner.hands.shapes.covering_radius`), and the seconds of one batched
``link_clearances`` over 64 random postures against the YCB mustard bottle with each set
(best of three), with their ratio. The vendor hands must be fetched (``grasp-planner hands
fetch``) and the YCB meshes too (``grasp-planner meshes fetch ycb``).

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_samples.py [--hands robotiq-2f85,allegro,leap]
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from unittest import mock  # noqa: E402

import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from machine import cpu_model  # noqa: E402  (benchmarks/machine.py, beside this script)
from scipy.spatial import cKDTree  # noqa: E402

from planner.geometry.mesh import load_mesh  # noqa: E402
from planner.hands import collision, shapes  # noqa: E402
from planner.hands.description import load_hand  # noqa: E402
from planner.hands.ik_solver import joint_limits  # noqa: E402


def baseline_mesh_points(shape, spacing: float) -> np.ndarray:
    """The construction before this benchmark's change (see the module docstring)."""
    hull = shapes._hull(shape)
    points = [np.asarray(hull.vertices)]
    for tri in np.asarray(hull.triangles):
        longest = max(np.linalg.norm(tri[1] - tri[0]), np.linalg.norm(tri[2] - tri[0]),
                      np.linalg.norm(tri[2] - tri[1]))  # fmt: skip
        n = math.ceil(longest / spacing)
        if n < 2:
            continue
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        u, v = i[keep] / n, j[keep] / n
        points.append(tri[0] + u[:, None] * (tri[1] - tri[0]) + v[:, None] * (tri[2] - tri[0]))
    return np.unique(np.round(np.concatenate(points), 12), axis=0)


def mesh_shapes(hand) -> list:
    return [s for s in (*hand.palm_shapes, *(s for f in hand.fingers for s in f.shapes))
            if s.kind == "mesh"]  # fmt: skip


def covering(shape_list, spacing: float, make) -> float:
    """The largest distance from random hull points to the nearest sample, over the shapes."""
    worst = 0.0
    for shape in shape_list:
        hull = shapes._hull(shape)
        probe, _ = trimesh.sample.sample_surface(hull, 20_000 // len(shape_list) + 1, seed=0)
        worst = max(worst, float(cKDTree(make(shape, spacing)).query(probe)[0].max()))
    return worst


def clearance_seconds(hand, spacing: float, mesh, q, X_PO, contacts) -> float:
    """Best of three batched queries, the samples built before (a first, untimed call)."""
    collision._SAMPLE_CACHE._items.clear()
    best = np.inf
    for attempt in range(4):
        start = time.perf_counter()
        collision.link_clearances(hand, q, mesh, X_PO, contacts_O=contacts,
                                  shape_spacing=spacing)  # fmt: skip
        if attempt:
            best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hands", default="robotiq-2f85,allegro,leap")
    args = parser.parse_args()
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    mesh = load_mesh("ycb:006_mustard_bottle").mesh
    rng = np.random.default_rng(0)
    for name in args.hands.split(","):
        hand = load_hand(name)
        meshes = mesh_shapes(hand)
        lo, hi = joint_limits(hand)
        q = lo + (hi - lo) * rng.random((64, hand.dof))
        X_PO = np.broadcast_to(np.eye(4), (64, 4, 4)).copy()
        X_PO[:, 2, 3] = 0.12  # the bottle between the fingers, 12 cm along the palm's z
        contacts = np.full((64, len(hand.fingers), 3), 10.0)  # no patch exempt
        print(f"\n{name}: {len(meshes)} mesh shapes")
        for spacing in (shapes.SCREEN_SHAPE_SPACING, shapes.DEFAULT_SHAPE_SPACING):
            rows = {}
            for label, make in (("baseline", baseline_mesh_points), ("current", None)):
                patch = mock.patch.object(shapes, "_mesh_points", make) if make else None
                if patch:
                    patch.start()
                try:
                    count = len(collision._sampled(hand, None, spacing).local)
                    radius = covering(meshes, spacing, shapes._mesh_points)
                    seconds = clearance_seconds(hand, spacing, mesh, q, X_PO, contacts)
                finally:
                    if patch:
                        patch.stop()
                rows[label] = (count, radius, seconds)
                print(f"  spacing {spacing * 1e3:.0f} mm {label:8s}: {count:7d} samples, "
                      f"covering {radius * 1e3:.2f} mm, link_clearances x64 "
                      f"{seconds:.3f} s")  # fmt: skip
            print(f"  spacing {spacing * 1e3:.0f} mm: current / baseline samples "
                  f"{rows['current'][0] / rows['baseline'][0]:.3f}, seconds "
                  f"{rows['current'][2] / rows['baseline'][2]:.3f}; stated bound "
                  f"{shapes.covering_radius(spacing, 'mesh') * 1e3:.2f} mm")  # fmt: skip


if __name__ == "__main__":
    main()
