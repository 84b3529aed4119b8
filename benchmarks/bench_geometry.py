"""Benchmark surface curvature and the curvature-adjusted friction of Appendix A.

One process run does, for two meshes (about 16k and about 100k faces):

1. ``surface_curvature`` (quadric method, patch radius ``--patch-radius``) at ``--n`` surface
   points: cold (first call: the sample cloud and its KD-tree are built) and warm (cached
   cloud), with and without the closest-point projection. Baseline measured in the same run:
   ``igl.principal_curvature`` on the whole mesh (the bare libigl call), and the full
   ``surface_curvature(method="libigl")`` at the same points. Reported as seconds and as the
   ratio quadric / libigl.
2. The conforming coefficient c (a-7) and mu_e (a-9) for ``--n`` candidate contacts (points
   with their faces, as ``sample_surface_contacts`` returns them), for a hemispherical
   fingertip (the isotropic fast path) and for an anisotropic one: cold (the first call also
   evaluates the shape-operator field of the mesh at the node scale a/3: site fits and
   voxels) and warm (target: under 0.2 s).
3. The machine: CPU model, cores, numpy / scipy / trimesh versions.

Meshes: if a YCB cache exists (``$GRASP_PLANNER_CACHE/ycb``,
``$XDG_CACHE_HOME/grasp-planner/ycb`` or ``~/.cache/grasp-planner/ycb``), its mesh with a
face count closest to 16k is the ~16k-face case; otherwise a torus (major radius 5 cm, minor
2 cm, 128 x 64 sections = 16,384 faces). The ~100k-face case is a torus of 320 x 160
sections (102,400 faces).

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_geometry.py [--n 10000] [--patch-radius 0.005] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np
import scipy
import trimesh
from machine import cpu_model  # benchmarks/machine.py, beside this script

from planner.geometry import clouds, shape_field, ycb
from planner.geometry.body import body_frame
from planner.geometry.conforming import conforming_coefficient, normalized_conforming_coefficient
from planner.geometry.curvature import surface_curvature
from planner.geometry.fingertips import Fingertip
from planner.geometry.friction import effective_friction
from planner.geometry.mesh import load_mesh
from planner.geometry.sampling import sample_surface_contacts

TARGET_C_SECONDS = 0.2


def machine() -> dict:
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "trimesh": trimesh.__version__,
    }


YCB_OBJECT = "025_mug"


def ycb_mesh() -> tuple[trimesh.Trimesh, str] | None:
    """The fetched YCB mug (16,384 faces), loaded and repaired, or None before a fetch."""
    if YCB_OBJECT not in ycb.ycb_ids():
        return None
    return load_mesh(f"ycb:{YCB_OBJECT}").mesh, f"YCB {YCB_OBJECT}"


def object_preparation(n: int, a: float) -> dict | None:
    """Seconds of the whole object side for the YCB mug, cold: load and repair, body frame,
    curvature at n sampled points, and c and mu_e there (which builds the curvature field)."""
    if YCB_OBJECT not in ycb.ycb_ids():
        return None
    clear_caches()
    start = time.perf_counter()
    obj = load_mesh(f"ycb:{YCB_OBJECT}")
    loaded = time.perf_counter()
    body_frame(obj)
    framed = time.perf_counter()
    points, _, face = sample_surface_contacts(obj.mesh, n, seed=0)
    surface_curvature(obj.mesh, points, a, face_index=face)
    curved = time.perf_counter()
    c = conforming_coefficient(obj.mesh, points, Fingertip.sphere(2 * a), a, face_index=face)
    effective_friction(normalized_conforming_coefficient(c, a), 0.5)
    done = time.perf_counter()
    clear_caches()
    return {
        "load_repair_s": loaded - start,
        "body_frame_s": framed - loaded,
        "sample_and_curvature_s": curved - framed,
        "c_mu_first_call_s": done - curved,
        "total_s": done - start,
        "total_without_c_field_s": curved - start,
    }


def meshes() -> list[tuple[str, trimesh.Trimesh]]:
    found = ycb_mesh()
    if found is None:
        small = trimesh.creation.torus(
            major_radius=0.05, minor_radius=0.02, major_sections=128, minor_sections=64
        )
        small_name = "torus R=0.05 r=0.02, 128x64 sections"
    else:
        small, small_name = found
    large = trimesh.creation.torus(
        major_radius=0.05, minor_radius=0.02, major_sections=320, minor_sections=160
    )
    return [(small_name, small), ("torus R=0.05 r=0.02, 320x160 sections", large)]


def clear_caches() -> None:
    clouds._CLOUD_CACHE.clear()
    shape_field._FIELD_CACHE.clear()


def timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return time.perf_counter() - start, out


def best_of(repeats, fn, *args, **kwargs):
    return min(timed(fn, *args, **kwargs)[0] for _ in range(repeats))


def bench_mesh(name: str, mesh: trimesh.Trimesh, n: int, a: float, repeats: int) -> dict:
    import igl  # the baseline; optional dependency

    points, _, face = sample_surface_contacts(mesh, n, seed=0)
    clear_caches()
    row: dict = {"mesh": name, "faces": len(mesh.faces), "vertices": len(mesh.vertices)}

    # 1. curvature
    row["quadric_cold_s"], _ = timed(surface_curvature, mesh, points, a)
    row["quadric_warm_s"] = best_of(repeats, surface_curvature, mesh, points, a)
    row["quadric_warm_no_projection_s"] = best_of(
        repeats, surface_curvature, mesh, points, a, face_index=face
    )
    V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    F = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    row["igl_principal_curvature_s"] = best_of(repeats, igl.principal_curvature, V, F)
    row["libigl_method_s"] = best_of(repeats, surface_curvature, mesh, points, a, method="libigl")
    row["ratio_quadric_cold_vs_igl_call"] = row["quadric_cold_s"] / row["igl_principal_curvature_s"]
    row["ratio_quadric_warm_vs_libigl_method"] = row["quadric_warm_s"] / row["libigl_method_s"]

    # 2. c and mu_e at n candidate contacts
    def c_and_mu(tip):
        c = conforming_coefficient(mesh, points, tip, a, face_index=face)
        return effective_friction(normalized_conforming_coefficient(c, a), 0.5, 0.005)

    sphere = Fingertip.sphere(2 * a)
    general = Fingertip.general(1 / (2 * a), -1 / (8 * a), 0.3)
    row["c_mu_cold_s"], (mu_e, _) = timed(c_and_mu, sphere)
    row["c_mu_warm_sphere_s"] = best_of(repeats, c_and_mu, sphere)
    row["c_mu_warm_general_s"] = best_of(repeats, c_and_mu, general)
    field = shape_field._FIELD_CACHE.values()[-1]  # the one just used
    row["field_sites"] = len(field)
    row["field_voxels"] = field.evaluated_voxels
    row["mu_e_over_mu0_mean"] = float(np.mean(mu_e) / 0.5)
    row["c_target_met"] = row["c_mu_warm_sphere_s"] < TARGET_C_SECONDS
    clear_caches()
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000, help="query points / contacts")
    parser.add_argument("--patch-radius", type=float, default=0.005, help="a (m)")
    parser.add_argument("--repeats", type=int, default=3, help="warm timings: best of")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args(argv)

    result = {
        "machine": machine(),
        "object_preparation": object_preparation(args.n, args.patch_radius),
        "n": args.n,
        "patch_radius": args.patch_radius,
        "meshes": [
            bench_mesh(name, mesh, args.n, args.patch_radius, args.repeats)
            for name, mesh in meshes()
        ],
    }
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
        return 0
    m = result["machine"]
    print(
        f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, numpy {m['numpy']}, "
        f"scipy {m['scipy']}, trimesh {m['trimesh']}"
    )
    print(f"N = {args.n} points, patch radius a = {args.patch_radius} m")
    prep = result["object_preparation"]
    if prep is None:
        print("(no YCB cache: 'grasp-planner meshes fetch ycb' enables the object-side timing)")
    else:
        print(
            f"\nobject side, YCB {YCB_OBJECT}, cold: load + repair {prep['load_repair_s']:.3f} s, "
            f"body frame {prep['body_frame_s']:.3f} s, sampling + curvature at {args.n} points "
            f"{prep['sample_and_curvature_s']:.3f} s, first c + mu_e (builds the field) "
            f"{prep['c_mu_first_call_s']:.3f} s; total {prep['total_s']:.3f} s "
            f"(target < 0.5 s: {'met' if prep['total_s'] < 0.5 else 'NOT met'}; without the c "
            f"field {prep['total_without_c_field_s']:.3f} s)"
        )
    for row in result["meshes"]:
        print(f"\n{row['mesh']}: {row['faces']} faces, {row['vertices']} vertices")
        print(
            f"  quadric curvature: cold {row['quadric_cold_s']:.3f} s, "
            f"warm {row['quadric_warm_s']:.3f} s, "
            f"warm without projection {row['quadric_warm_no_projection_s']:.3f} s"
        )
        print(
            f"  igl.principal_curvature (whole mesh) {row['igl_principal_curvature_s']:.3f} s; "
            f"method='libigl' at the points {row['libigl_method_s']:.3f} s"
        )
        print(
            f"  ratio quadric cold / igl call {row['ratio_quadric_cold_vs_igl_call']:.2f}; "
            f"quadric warm / method='libigl' {row['ratio_quadric_warm_vs_libigl_method']:.2f}"
        )
        print(
            f"  c + mu_e: cold {row['c_mu_cold_s']:.3f} s (field: {row['field_sites']} sites, "
            f"{row['field_voxels']} voxels), warm sphere {row['c_mu_warm_sphere_s']:.3f} s, "
            f"warm general {row['c_mu_warm_general_s']:.3f} s "
            f"(target < {TARGET_C_SECONDS} s: {'met' if row['c_target_met'] else 'NOT met'})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
