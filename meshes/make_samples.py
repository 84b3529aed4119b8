"""Regenerate every sample mesh file: ``python meshes/make_samples.py``.

Writes ``meshes/<name>.stl`` (binary STL, zero header, float32 coordinates in metres) for each
entry of ``planner.geometry.samples.SAMPLES``. The builders are closed forms with no randomness,
so the bytes are the same on every run; ``tests/test_mesh.py`` checks that the shipped files
match them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from planner.geometry.samples import SAMPLES, sample_mesh, stl_bytes

HERE = Path(__file__).resolve().parent


def write_samples(folder: Path = HERE) -> list[Path]:
    """Write every sample's STL file into ``folder``; return the paths written."""
    written = []
    for name in SAMPLES:
        path = folder / f"{name}.stl"
        path.write_bytes(stl_bytes(sample_mesh(name)))
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE, help="folder to write (default: here)")
    args = parser.parse_args(argv)
    for path in write_samples(args.out):
        mesh = sample_mesh(path.stem)
        print(f"{path}: {len(mesh.faces)} faces, extents {mesh.extents.round(4).tolist()} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
