r"""Convex pieces of an object mesh for collision in MuJoCo.

MuJoCo collides a mesh geom as the convex hull of its vertices, so a non-convex object must be
split into convex pieces. :func:`convex_pieces` returns the vertices of those pieces:

- a **convex** mesh (its volume within :data:`CONVEX_VOLUME_RTOL` of its convex hull's) is its
  own single piece, the hull's vertices, without running CoACD;
- otherwise CoACD (Wei et al., SIGGRAPH 2022, the ``coacd`` package) decomposes it, seeded and
  with its log level at "error". CoACD is deterministic for a given seed, and slow (a YCB mug
  takes some 10 to 30 s), so its result is cached on disk as an ``.npz`` named by a SHA-256 of
  the vertices, faces, parameters and CoACD's version, under
  ``planner.cache.cache_root() / "coacd"`` unless ``cache_dir`` is given. The file is
  written atomically (a temporary file renamed), and a read-only cache is ignored.
"""

from __future__ import annotations

import os
from importlib import metadata
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from planner.cache import atomic_write, cache_root, content_digest
from planner.errors import InputError
from planner.tolerances import CONVEX_VOLUME_RTOL

__all__ = ["CONVEX_VOLUME_RTOL", "DEFAULT_MAX_PIECES", "convex_pieces", "is_convex"]

DEFAULT_MAX_PIECES = 32
"""CoACD's ``max_convex_hull``: the most pieces a decomposition may have."""


def is_convex(mesh: trimesh.Trimesh) -> bool:
    """Whether ``mesh`` is closed with a volume within :data:`CONVEX_VOLUME_RTOL` of its hull's."""
    if not mesh.is_volume:
        return False
    hull_volume = float(mesh.convex_hull.volume)
    return hull_volume > 0 and abs(hull_volume - float(mesh.volume)) <= (
        CONVEX_VOLUME_RTOL * hull_volume
    )


def convex_pieces(
    mesh: trimesh.Trimesh,
    *,
    cache_dir: str | os.PathLike | None = None,
    threshold: float = 0.05,
    max_pieces: int = DEFAULT_MAX_PIECES,
    seed: int = 0,
) -> list[np.ndarray]:
    """The vertices of convex pieces whose union approximates ``mesh``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object, in the frame the pieces are wanted in (m).
    cache_dir : path, optional
        Folder of the CoACD cache; default ``cache_root() / "coacd"``.
    threshold : float
        CoACD's concavity threshold (smaller: more, tighter pieces).
    max_pieces : int
        The most pieces (CoACD's ``max_convex_hull``; -1 for no limit).
    seed : int
        CoACD's random seed.

    Returns
    -------
    pieces : list of ndarray, shapes (V_i, 3)
        Vertices of each convex piece (the pieces are their convex hulls).

    Raises
    ------
    InputError
        An empty mesh or a bad parameter.
    """
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("convex_pieces: expected a trimesh.Trimesh with faces")
    if not (np.isfinite(threshold) and 0 < threshold <= 1):
        raise InputError(f"threshold: expected a number in (0, 1], got {threshold!r}")
    if isinstance(max_pieces, bool) or not isinstance(max_pieces, int) or max_pieces == 0:
        raise InputError(f"max_pieces: expected a positive integer or -1, got {max_pieces!r}")
    if is_convex(mesh):
        return [np.asarray(mesh.convex_hull.vertices, dtype=float)]
    path = _cache_path(mesh, cache_dir, threshold, max_pieces, seed)
    cached = _read(path)
    if cached is not None:
        return cached
    pieces = _coacd_pieces(mesh, threshold, max_pieces, seed)
    _write(path, pieces)
    return pieces


def _coacd_version() -> str:
    try:
        return metadata.version("coacd")
    except metadata.PackageNotFoundError:  # pragma: no cover - an unpackaged build
        return "unknown"


def _cache_key(mesh: trimesh.Trimesh, threshold: float, max_pieces: int, seed: int) -> str:
    """SHA-256 of the mesh's vertices and faces, the parameters and CoACD's version."""
    text = f"{threshold!r}|{max_pieces}|{seed}|coacd {_coacd_version()}"
    return content_digest(mesh.vertices, mesh.faces, text)


def _cache_path(
    mesh: trimesh.Trimesh,
    cache_dir: str | os.PathLike | None,
    threshold: float,
    max_pieces: int,
    seed: int,
) -> Path:
    folder = cache_root() / "coacd" if cache_dir is None else Path(cache_dir).expanduser()
    return folder / f"{_cache_key(mesh, threshold, max_pieces, seed)}.npz"


def _read(path: Path) -> list[np.ndarray] | None:
    """The cached pieces, or None when the file is missing or unreadable."""
    try:
        with np.load(path) as data:
            count = int(data["count"])
            return [np.asarray(data[f"piece{i}"], dtype=float) for i in range(count)]
    except (OSError, KeyError, ValueError):
        return None


def _write(path: Path, pieces: list[np.ndarray]) -> None:
    """Write atomically; a cache that cannot be written is skipped (the result stands)."""
    arrays = {f"piece{i}": p for i, p in enumerate(pieces)}
    # numpy's stub lets **arrays fill savez's allow_pickle (bool): names piece0.. never do
    atomic_write(path, lambda f: np.savez(f, count=len(pieces), **arrays), ".npz.tmp")  # type: ignore[arg-type]


def _coacd_pieces(
    mesh: trimesh.Trimesh, threshold: float, max_pieces: int, seed: int
) -> list[np.ndarray]:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)),
        threshold=threshold,
        max_convex_hull=max_pieces,
        seed=seed,
    )
    pieces = [np.asarray(v, dtype=float) for v, _ in parts if _has_volume(np.asarray(v, float))]
    if not pieces:  # pragma: no cover - CoACD returns at least the hull
        pieces = [np.asarray(mesh.convex_hull.vertices, dtype=float)]
    return pieces


def _has_volume(vertices: np.ndarray) -> bool:
    """Whether the hull of ``vertices`` (V, 3) has a volume MuJoCo can compile (> 1e-12 m^3)."""
    if len(vertices) < 4:
        return False
    try:
        return float(ConvexHull(vertices).volume) > 1e-12
    except QhullError:
        return False
