"""The grasp as a static picture (PNG), drawn with matplotlib on the Agg canvas (no pyplot:
headless, the global backend untouched): :func:`render_png` draws one grasp in one to six
views, :func:`render_grid_png` several grasps side by side, one panel each, with the same
code as the first view. The mesh and the hand's visual meshes are decimated; a legend says
what the colours are.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import trimesh
from numpy.typing import ArrayLike

from planner.errors import InputError
from planner.hands.model import Hand
from planner.render.geometry import COLOURS, _count, _Grasp, _grasp, _suffix

__all__ = ["MAX_GRID_PANELS", "render_grid_png", "render_png"]

_MAX_PNG_FACES = 3000
_MAX_PNG_VISUAL_FACES = 6000  # every visual mesh of the hand together, in a PNG
_MIN_PNG_VISUAL_FACES = 60  # one visual mesh at least (a box has 12)
_VISUAL_ALPHA = 0.3  # the visual meshes' opacity in a PNG
MAX_GRID_PANELS = 12
"""Panels of :func:`render_grid_png` at most."""


def _cluster(vertices: np.ndarray, faces: np.ndarray, max_faces: int):
    """Vertex clustering on a grid, coarsened until at most ``max_faces`` faces remain."""
    cell = np.ptp(vertices, axis=0).max() / math.sqrt(max_faces)
    while True:
        keys = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
        _, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        f = inverse[faces]
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
        f = f[np.unique(np.sort(f, axis=1), axis=0, return_index=True)[1]]
        if len(f) <= max_faces:
            count = np.bincount(inverse)
            v = np.stack([np.bincount(inverse, vertices[:, i]) for i in range(3)], 1)
            return v / count[:, None], f
        cell *= 1.25


def _decimated(mesh: trimesh.Trimesh, max_faces: int = _MAX_PNG_FACES):
    """Vertices and faces of ``mesh`` with at most ``max_faces`` faces."""
    if len(mesh.faces) <= max_faces:
        return np.asarray(mesh.vertices), np.asarray(mesh.faces)
    try:  # needs the optional fast_simplification package
        small = mesh.simplify_quadric_decimation(face_count=max_faces)
        if 0 < len(small.faces) <= max_faces:
            return np.asarray(small.vertices), np.asarray(small.faces)
    except Exception:  # any failure (e.g. the package missing) falls back to clustering
        pass
    return _cluster(np.asarray(mesh.vertices), np.asarray(mesh.faces), max_faces)


def _shaded(triangles: np.ndarray) -> np.ndarray:
    """Grey RGBA per triangle, lit from a fixed direction (both sides lit)."""
    normal = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    light = np.array([0.4, -0.3, 0.87]) / np.linalg.norm([0.4, -0.3, 0.87])
    grey = COLOURS["object"][0] / 255 * (0.55 + 0.45 * np.abs(normal @ light))
    alpha = np.full_like(grey, 0.35)
    return np.column_stack([grey, grey, grey, alpha])


def _limits(g: _Grasp, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower corner and ranges (3,) of everything drawn, padded by 5%."""
    pts = [vertices, g.segments.reshape(-1, 3), g.tips, g.points, *g.cones]
    pts += [np.asarray(mesh.vertices) for _, mesh in g.visuals]
    pad = max(g.radii.max(initial=0.0), g.tip_radii.max(initial=0.0))
    lo = np.min([p.min(axis=0) for p in pts if len(p)], axis=0) - pad
    hi = np.max([p.max(axis=0) for p in pts if len(p)], axis=0) + pad
    span = hi - lo
    span = np.maximum(span, 1e-3 * span.max())
    return lo - 0.05 * span, 1.1 * span


def _rgb(kind: str, alpha: float | None = None) -> tuple[float, float, float, float]:
    r, g, b, a = (c / 255 for c in COLOURS[kind])
    return (r, g, b, a if alpha is None else alpha)


def _draw(ax, g: _Grasp, triangles: np.ndarray, colours: np.ndarray, per_m: float) -> None:
    """Mesh, capsules, fingertips, contacts and cones on one 3-D axes; ``per_m`` points per
    metre, for line widths and marker sizes."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.add_collection3d(Poly3DCollection(triangles, facecolors=colours, linewidths=0))
    budget = max(_MIN_PNG_VISUAL_FACES, _MAX_PNG_VISUAL_FACES // max(len(g.visuals), 1))
    for name, mesh in g.visuals:  # light and translucent: the collision geometry shows through
        v, f = _decimated(mesh, budget)
        ax.add_collection3d(Poly3DCollection(
            v[f], facecolors=_rgb("visual", _VISUAL_ALPHA), linewidths=0,
            gid=f"hand/visual/{name}",
        ))  # fmt: skip
    for _, mesh in g.shapes:
        ax.add_collection3d(Poly3DCollection(
            np.asarray(mesh.triangles), facecolors=_rgb("link", 0.55), linewidths=0
        ))  # fmt: skip
    for (a, b), r in zip(g.segments, g.radii, strict=True):
        lw = float(np.clip(2 * r * per_m, 0.8, 25))
        ax.plot(*np.column_stack([a, b]), color=_rgb("link"), lw=lw, solid_capstyle="round")
    sizes = np.clip(2 * g.tip_radii * per_m, 3, 60) ** 2
    ax.scatter(*g.tips.T, s=sizes, color=_rgb("fingertip"), depthshade=False)
    if len(g.points):
        ax.scatter(*g.points.T, s=16, color=_rgb("contact"), depthshade=False)
    for cone in g.cones:
        ring = cone[1 : 3 if g.planar else -1]
        for v in ring:
            ax.plot(*np.column_stack([cone[0], v]), color=_rgb("cone", 0.9), lw=0.8)
        closed = ring if g.planar else np.vstack([ring, ring[:1]])
        ax.plot(*closed.T, color=_rgb("cone", 0.9), lw=0.8)


def render_png(
    path: str | os.PathLike,
    mesh_O: trimesh.Trimesh,
    hand: Hand,
    q: ArrayLike,
    X_PO: ArrayLike,
    contact_points_O: ArrayLike,
    contact_normals_O: ArrayLike,
    mu: ArrayLike,
    *,
    title: str | None = None,
    cone_height: float | None = None,
    cone_edges: int = 8,
    views: int = 2,
    dpi: int = 120,
    legend: bool = True,
):
    """Draw the grasp of :func:`grasp_scene` into a PNG: ``views`` 3-D axes side by side.

    The mesh is decimated to at most 3000 faces (quadric decimation when available, else
    vertex clustering) and shaded grey; capsules are line segments as wide as their
    diameter, other collision shapes translucent surfaces, fingertips markers as large as
    their spheres, contacts red dots and cones green wire frames (apex to base vertices, and
    the base polygon); the hand's visual meshes (``Hand.visuals``), where it has them, light
    grey translucent surfaces (at most 6000 faces together, each decimated alike; the
    artist's ``gid`` is the GLB's node name, ``hand/visual/<name>``).
    Axes have equal scale, in m. The views turn about z by 360/``views`` degrees from
    azimuth -60; a planar hand's first view looks down the z axis. Each fingertip is
    labelled with its finger's name, each axis has at most four ticks, and a legend below
    says what the colours are. The frame is the one the inputs are in (a plan draws in the
    mesh file's frame M, upright as given).

    Parameters
    ----------
    path : str or os.PathLike
        Must end in ``.png``.
    mesh_O, hand, q, X_PO, contact_points_O, contact_normals_O, mu, cone_height, cone_edges
        As :func:`grasp_scene`.
    title : str, optional
        Drawn above the views.
    views : int
        Number of views, 1 to 6.
    dpi : int
        Resolution, >= 10 (each view is 4.5 x 4.5 inches).
    legend : bool
        Draw the legend (object, links, fingertips, contacts, friction cones).

    Returns
    -------
    matplotlib.figure.Figure
        The figure written (one 3-D axes per view).

    Raises
    ------
    InputError
        As :func:`grasp_scene`; ``path`` without ``.png``; ``views`` or ``dpi`` out of range.
    """
    path = _suffix(path, ".png")
    views = _count(views, "views", 1)
    if views > 6:
        raise InputError(f"views: expected an integer from 1 to 6, got {views}")
    dpi = _count(dpi, "dpi", 10)
    g = _grasp(
        mesh_O, hand, q, X_PO, contact_points_O, contact_normals_O, mu, cone_height, cone_edges
    )
    fig = _figure(1, views, title, legend, dpi)
    for i in range(views):
        _panel(fig.add_subplot(1, views, i + 1, projection="3d"), g, i, views)
    return _finish(fig, path, g, title, legend)


def render_grid_png(
    path: str | os.PathLike,
    grasps: list[tuple],
    *,
    titles: list[str] | None = None,
    title: str | None = None,
    columns: int = 3,
    cone_height: float | None = None,
    cone_edges: int = 8,
    dpi: int = 100,
    legend: bool = True,
):
    """Draw several grasps side by side into one PNG: one 3-D panel per grasp, as the first
    view of :func:`render_png` draws it, in rows of ``columns``, under one title and one
    legend.

    Parameters
    ----------
    path : str or os.PathLike
        Must end in ``.png``.
    grasps : list of tuple
        Per panel, the positional arguments of :func:`render_png` after ``path``:
        ``(mesh_O, hand, q, X_PO, contact_points_O, contact_normals_O, mu)``; 1 to
        :data:`MAX_GRID_PANELS` of them.
    titles : list of str, optional
        One title per panel (e.g. the grasp's rank and PM).
    title : str, optional
        Drawn above the panels.
    columns : int
        Panels per row at most, >= 1.
    cone_height, cone_edges
        As :func:`grasp_scene`, for every panel.
    dpi : int
        Resolution, >= 10 (each panel is 4.5 x 4.5 inches).
    legend : bool
        Draw the legend once, below the panels.

    Returns
    -------
    matplotlib.figure.Figure
        The figure written: ``len(grasps)`` 3-D axes, in the order given.

    Raises
    ------
    InputError
        As :func:`grasp_scene` (naming the panel); ``path`` without ``.png``; no grasps or
        more than :data:`MAX_GRID_PANELS`; ``titles`` not one per grasp; ``columns`` or
        ``dpi`` out of range.
    """
    path = _suffix(path, ".png")
    count = len(grasps) if isinstance(grasps, list | tuple) else 0
    if not 1 <= count <= MAX_GRID_PANELS:
        raise InputError(
            f"grasps: expected a list of 1 to {MAX_GRID_PANELS} grasps, got "
            f"{count if isinstance(grasps, list | tuple) else type(grasps).__name__}"
        )
    if titles is not None and len(titles) != count:
        raise InputError(f"titles: expected one per grasp ({count}), got {len(titles)}")
    columns, dpi = min(_count(columns, "columns", 1), count), _count(dpi, "dpi", 10)
    drawn = []
    for k, args in enumerate(grasps):
        try:
            drawn.append(_grasp(*(*args, cone_height, cone_edges)))  # args: any length, to mypy
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"grasps[{k}]: {exc}") from None
    rows = math.ceil(count / columns)
    fig = _figure(rows, columns, title, legend, dpi)
    for k, g in enumerate(drawn):
        ax = fig.add_subplot(rows, columns, k + 1, projection="3d")
        _panel(ax, g, 0, 1)
        if titles is not None:
            ax.set_title(titles[k], fontsize=9)
    return _finish(fig, path, drawn[0], title, legend)


def _figure(rows: int, columns: int, title: str | None, legend: bool, dpi: int):
    """An empty figure of ``rows`` x ``columns`` panels of 4.5 inches, with room for the
    title and the legend, on the Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    extra = (0.4 if title else 0.0) + (0.5 if legend else 0.0)
    fig = Figure(figsize=(4.5 * columns, 4.5 * rows + extra), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _panel(ax, g: _Grasp, view: int, views: int) -> None:
    """Draw ``g`` on one 3-D axes as view ``view`` of ``views`` (:func:`render_png`)."""
    from matplotlib.ticker import MaxNLocator

    vertices, faces = _decimated(g.mesh)
    triangles = vertices[faces]
    lo, span = _limits(g, vertices)
    _draw(ax, g, triangles, _shaded(triangles), 0.45 * 4.5 * 72 / span.max())
    for name, tip in zip(g.tip_names, g.tips, strict=True):
        ax.text(*tip, f" {name.removesuffix('.tip')}", fontsize=7, zorder=10)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax.tick_params(labelsize=7)
    ax.set(xlim=(lo[0], lo[0] + span[0]), ylim=(lo[1], lo[1] + span[1]))
    ax.set(zlim=(lo[2], lo[2] + span[2]), xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ax.set_box_aspect(tuple(span))  # (it scales an array argument in place)
    top = g.planar and view == 0
    ax.view_init(elev=90 if top else 25, azim=-90 if top else -60 + 360 * view / views)
    if top:  # z points at the viewer
        ax.set(zticks=[], zlabel="")


def _finish(fig, path: Path, g: _Grasp, title: str | None, legend: bool):
    """Add the title and the legend, write the PNG; the figure."""
    if title:
        fig.suptitle(title)
    if legend:
        handles = _legend_handles(g)
        fig.legend(
            handles=handles,
            loc="lower center",
            ncol=len(handles),
            fontsize=8,
            frameon=False,
        )
    fig.savefig(path, dpi=fig.dpi)
    return fig


def _legend_handles(g: _Grasp) -> list:
    """Proxy artists for the legend of :func:`render_png`."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    def dot(kind: str, label: str, size: float) -> Line2D:
        return Line2D([], [], ls="", marker="o", ms=size, color=_rgb(kind), label=label)

    handles = [
        Patch(color=_rgb("object", 0.5), label="object"),
        Line2D([], [], color=_rgb("link"), lw=3, label="links and palm"),
        dot("fingertip", "fingertips (named)", 8),
        dot("contact", "contacts", 5),
        Line2D([], [], color=_rgb("cone", 0.9), lw=1, label="friction cones (mu_e)"),
    ]
    if g.visuals:
        handles.insert(2, Patch(color=_rgb("visual", 0.6), label="visual meshes"))
    return handles
