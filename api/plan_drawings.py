"""A stored plan's grasps drawn by ``planner.render``, rebuilt from the stored request and
result (the mesh and the hand resolved again): the PNG of the grasp ``top[rank]`` in the mesh
file's frame M, or of the ``grid`` best side by side, and the GLB scene in the body frame O or
in M. The default drawings (the best grasp; the GLB in O) are cached in the store, the others
drawn on every request (:func:`make_artifact`)."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from api.resolve import is_upload_id, resolve_hand, resolve_mesh
from api.settings import Settings
from api.store import Store
from planner.geometry.body import body_frame, mesh_in_body_frame
from planner.hands.model import Hand
from planner.render.picture import render_grid_png, render_png
from planner.render.scene import grasp_scene, taking_overlays, write_scene
from planner.results import grasp_caption, plan_title

__all__ = ["ARTIFACTS", "GLB", "PNG", "make_artifact"]

PNG = "image/png"
GLB = "model/gltf-binary"
ARTIFACTS = {"render_png": (PNG, ".png"), "scene_glb": (GLB, ".glb")}


def _ranked(result: dict[str, Any], rank: int) -> dict[str, Any]:
    """The grasp ``top[rank]`` of a plan's result (rank 0: the best, ``grasp``)."""
    return result["top"][rank] if result.get("top") else result["grasp"]


def _drawing_args(
    store: Store, settings: Settings, record: dict[str, Any], frame: str = "O", rank: int = 0
) -> tuple:
    """What ``planner.render`` draws, rebuilt from the stored plan: the object (in the mesh
    file's frame M, upright as the file has it, or in its body frame O: the same mesh,
    ``body_frame(obj, mass=stored mass)``), the hand and the grasp ``top[rank]`` (rank 0:
    the best) in that frame."""
    return _grid_args(store, settings, record, frame, [rank])[0]


def _grid_args(
    store: Store, settings: Settings, record: dict[str, Any], frame: str, ranks: list[int]
) -> list[tuple]:
    """:func:`_drawing_args` of each grasp ``top[rank]`` of ``ranks``, the mesh and the hand
    resolved once."""
    request, result = record["request"], record["result"]
    obj = resolve_mesh(store, settings, request["mesh"])
    hand = resolve_hand(store, request["hand"])
    if frame == "M":
        mesh, X_OF = obj.mesh, np.linalg.inv(np.asarray(result["X_MO"], dtype=float))
    else:
        mesh, X_OF = mesh_in_body_frame(obj, body_frame(obj, mass=result["mass"])), np.eye(4)
    return [_grasp_args(mesh, hand, _ranked(result, rank), X_OF, frame) for rank in ranks]


def _grasp_args(mesh, hand: Hand, grasp: dict[str, Any], X_OF: np.ndarray, frame: str) -> tuple:
    """The positional arguments of ``planner.render`` for one stored grasp in ``frame``
    (``X_OF`` the frame F in O)."""
    contacts = grasp["contacts"]
    X_PF = np.asarray(grasp["X_PO"], dtype=float) @ X_OF
    return (
        mesh,
        hand,
        np.asarray(grasp["q"], dtype=float),
        X_PF,
        np.array([c[f"point_{frame}"] for c in contacts], dtype=float),
        np.array([c[f"normal_{frame}"] for c in contacts], dtype=float),
        np.array([c["mu_e"] for c in contacts], dtype=float),
    )


def _mesh_label(store: Store, reference: str) -> str:
    """How a picture names the mesh: an upload by its file name, else the reference."""
    if is_upload_id(reference):
        stored = store.get_mesh(reference)
        if stored is not None and stored.get("filename"):
            return str(stored["filename"])
    return reference


def _draw(
    store: Store, settings: Settings, record: dict[str, Any], kind: str, frame: str, rank: int
) -> bytes:
    """The PNG (always in M) or the GLB (in ``frame``) of the plan's grasp ``top[rank]``."""
    result, grasp = record["result"], _ranked(record["result"], rank)
    _, suffix = ARTIFACTS[kind]
    with tempfile.TemporaryDirectory(prefix="grasp-plan-") as folder:
        path = Path(folder) / f"grasp{suffix}"
        if kind == "render_png":  # upright, as the user's file stands the object
            args = _drawing_args(store, settings, record, "M", rank)
            mesh = _mesh_label(store, record["request"]["mesh"])
            title = plan_title(result["hand"], mesh, result["task"], grasp["pm"])
            render_png(path, *args, title=f"{title} (frame M)")
        else:
            args = _drawing_args(store, settings, record, frame, rank)
            R = np.asarray(result["X_MO"], dtype=float)[:3, :3] if frame == "M" else None
            overlays = taking_overlays(grasp.get("taking"), grasp["G"], len(grasp["contacts"]), R)
            write_scene(path, grasp_scene(*args, **overlays))
        return path.read_bytes()


def _cached_kind(kind: str, frame: str, rank: int, grid: int | None = None) -> str | None:
    """The store's column caching this drawing: only the default ones (the best grasp; the
    GLB in O) are cached, the others (other ranks, frame M, grids) are drawn on every
    request."""
    default = rank == 0 and grid is None and (kind == "render_png" or frame == "O")
    return kind if default else None


def _draw_grid(store: Store, settings: Settings, record: dict[str, Any], grid: int) -> bytes:
    """The PNG of the plan's ``grid`` best grasps, one panel each, in the mesh file's frame
    M, titled by the plan (never an id) and each panel by its grasp's rank, PM, holdable and
    verified."""
    result = record["result"]
    top = result.get("top") or [result["grasp"]]
    args = _grid_args(store, settings, record, "M", list(range(grid)))
    captions = [grasp_caption(k, g["pm"], g.get("taking")) for k, g in enumerate(top[:grid])]
    mesh = _mesh_label(store, record["request"]["mesh"])
    title = plan_title(result["hand"], mesh, result["task"], None)
    with tempfile.TemporaryDirectory(prefix="grasp-plan-") as folder:
        path = Path(folder) / "grid.png"
        render_grid_png(path, args, titles=captions, title=f"{title} (frame M)")
        return path.read_bytes()


def make_artifact(
    store: Store,
    settings: Settings,
    record: dict[str, Any],
    kind: str,
    frame: str = "O",
    rank: int = 0,
    grid: int | None = None,
) -> bytes:
    """The PNG or GLB of the plan's grasp ``top[rank]`` (the GLB in ``frame``), or the PNG
    of its ``grid`` best grasps, from the store's cache when it is there
    (:func:`_cached_kind`)."""
    column = _cached_kind(kind, frame, rank, grid)
    cached = None if column is None else store.get_plan_artifact(record["id"], column)
    if cached is not None:
        return cached
    if grid is not None:
        content = _draw_grid(store, settings, record, grid)
    else:
        content = _draw(store, settings, record, kind, frame, rank)
    if column is not None:
        store.put_plan_artifact(record["id"], column, content)
    return content
