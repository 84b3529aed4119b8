r"""The repairs of :func:`planner.geometry.mesh.load_mesh` and the edges of a triangle mesh.

:func:`repaired` applies, in this order (the module docstring of :mod:`planner.geometry.mesh`
says what each means for a loaded mesh):

1. duplicate vertices merged, to within ``MERGE_TOL`` (trimesh's ``tol.merge``, 1e-8 m);
2. degenerate faces (a repeated vertex, or zero area) removed, the neighbour across a
   zero-area sliver's long edge split at its middle vertex so that no T-junction opens;
3. duplicate faces collapsed to their net orientation (zero or one face);
4. unreferenced vertices removed;
5. the winding made consistent, flipping the fewer faces of each connected piece (a spanning
   forest of the face adjacency);
6. closed pieces turned outward by the sign of their volume, a piece inside another's
   bounding box (perhaps a cavity) with the piece containing it;

and says what it changed, with the counts (:func:`count`) the messages use.

The edges: an :class:`_EdgeTable` of the undirected edges, with each face side's edge and
direction and each edge's count and balance; :func:`edge_balance` gives its statistics
(closed, boundary, non-manifold and inconsistent edges), :func:`signed_volume` the volume a
closed mesh encloses by the divergence theorem (:func:`signed_volumes`, per face).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy import sparse
from scipy.sparse import csgraph

__all__ = [
    "MERGE_TOL",
    "count",
    "edge_balance",
    "repaired",
    "signed_volume",
    "signed_volumes",
]

MERGE_TOL = trimesh.tol.merge
"""Vertices closer than this (m, after scaling) are merged; faces thinner than this are
degenerate."""


# --------------------------------------------------------------------------------------------
# repairs
# --------------------------------------------------------------------------------------------


def repaired(
    vertices: np.ndarray, faces: np.ndarray, *, weld_silently: bool
) -> tuple[np.ndarray, np.ndarray, list[str], dict[str, int]]:
    """Apply the repairs of the module docstring.

    Returns the vertices, the faces, what was done, and the topology of the result (the
    counts of :func:`edge_balance` and ``bodies``).
    """
    repairs: list[str] = []
    vertices, faces, merged = _welded(vertices, faces)
    if merged and not weld_silently:
        repairs.append(f"merged {count(merged, 'duplicate vertex', 'duplicate vertices')}")
    faces, removed, split = _without_degenerate_faces(vertices, faces)
    if removed:
        text = f"removed {count(removed, 'degenerate face')}"
        if split:
            text += f" (split {count(split, 'neighbouring face')} to close the T-junctions)"
        repairs.append(text)
    faces, removed = _without_duplicate_faces(faces)
    if removed:
        repairs.append(f"removed {count(removed, 'duplicate face')}")
    vertices, faces, removed = _without_unreferenced_vertices(vertices, faces)
    if removed:
        repairs.append(f"removed {count(removed, 'unreferenced vertex', 'unreferenced vertices')}")
    if len(faces) == 0:
        return vertices, faces, repairs, {**edge_balance(faces), "bodies": 0}
    table = _EdgeTable.of(faces)
    faces, flipped = _consistently_wound(faces, table)
    if flipped:
        repairs.append(f"fixed winding of {count(flipped, 'face')}")
        table = _EdgeTable.of(faces)
    pieces = _pieces(faces, len(vertices))
    faces, text = _outward(vertices, faces, table, pieces)
    if text:
        repairs.append(text)
    # flipping whole pieces changes no edge's count or |balance|: the table still describes faces
    return vertices, faces, repairs, {**table.stats(), "bodies": int(pieces.max()) + 1}


def count(n: int, singular: str, plural: str | None = None) -> str:
    """``"1 face"``, ``"3 faces"``."""
    return f"{n} {singular if n == 1 else plural or singular + 's'}"


def _welded(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Merge vertices equal to within :data:`MERGE_TOL`; return the count merged."""
    digits = trimesh.util.decimal_to_digits(MERGE_TOL)
    unique, inverse = trimesh.grouping.unique_rows(vertices, digits=digits)
    if len(unique) == len(vertices):
        return vertices, faces, 0
    return vertices[unique], inverse[faces], len(vertices) - len(unique)


def _without_degenerate_faces(
    vertices: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, int, int]:
    """Drop faces with a repeated vertex or zero area, closing the T-junctions of slivers.

    Returns the faces, how many were removed and how many neighbours were split.
    """
    good = _triangle_heights(vertices[faces]) > MERGE_TOL
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
    repeated |= faces[:, 0] == faces[:, 2]
    good &= ~repeated
    if good.all():
        return faces, 0, 0
    slivers = faces[~good & ~repeated]
    kept = faces[good]
    kept, split = _split_t_junctions(vertices, kept, slivers)
    return kept, int((~good).sum()), split


def _triangle_heights(triangles: np.ndarray) -> np.ndarray:
    """Each triangle's smallest height (twice its area over its longest edge), shape (m,), m."""
    edges = triangles[:, [1, 2, 0]] - triangles
    double_area = np.linalg.norm(np.cross(edges[:, 0], edges[:, 1]), axis=1)
    longest = np.linalg.norm(edges, axis=2).max(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(longest > 0, double_area / longest, 0.0)


def _split_t_junctions(
    vertices: np.ndarray, faces: np.ndarray, slivers: np.ndarray
) -> tuple[np.ndarray, int]:
    """Split, at a sliver's middle vertex, the one face across the sliver's long edge.

    A zero-area sliver (m, s, e) with m between s and e balances the edges of a closed surface
    whose face across s-e has no vertex at m. When exactly one face traverses that edge as
    e -> s (opposite to the sliver), that face (e, s, x) becomes (e, m, x) and (m, s, x), and the
    surface stays closed without the sliver. Slivers in other configurations are just removed.
    """
    if len(slivers) == 0 or len(slivers) > 10_000:
        return faces, 0
    n = len(vertices)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    keys = directed[:, 0] * n + directed[:, 1]
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    used = np.zeros(len(faces), dtype=bool)
    extra = []
    for sliver in slivers.tolist():
        i = sliver.index(_middle_corner(vertices, sliver))
        middle, start, end = sliver[i], sliver[(i + 1) % 3], sliver[(i + 2) % 3]
        lo, hi = np.searchsorted(sorted_keys, [end * n + start, end * n + start + 1])
        if hi - lo != 1 or used[order[lo] // 3]:
            continue
        k = order[lo] // 3
        f = faces[k].tolist()
        x = f[(f.index(end) + 2) % 3]
        used[k] = True
        extra.extend([(end, middle, x), (middle, start, x)])
    if not extra:
        return faces, 0
    kept = np.concatenate([faces[~used], np.array(extra, dtype=faces.dtype).reshape(-1, 3)])
    return kept, int(used.sum())


def _middle_corner(vertices: np.ndarray, face: list[int]) -> int:
    """The vertex of a collinear triangle that lies between the other two."""
    p = vertices[face]
    lengths = np.linalg.norm(p[[1, 2, 0]] - p[[2, 0, 1]], axis=1)  # opposite each corner
    return face[int(np.argmax(lengths))]


def _without_duplicate_faces(faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Collapse faces on the same three vertices to their net orientation (zero or one face)."""
    order = np.argsort(faces, axis=1)
    _, group, counts = np.unique(
        _row_keys(np.take_along_axis(faces, order, axis=1)), return_inverse=True, return_counts=True
    )
    group = group.reshape(-1)
    if (counts == 1).all():
        return faces, 0
    sign = _permutation_sign(order)
    net = np.sign(np.bincount(group, weights=sign, minlength=len(counts)))
    candidates = np.nonzero(sign == net[group])[0]  # members with the net orientation
    _, first = np.unique(group[candidates], return_index=True)
    keep = np.zeros(len(faces), dtype=bool)
    keep[candidates[first]] = True
    return faces[keep], int((~keep).sum())


def _permutation_sign(order: np.ndarray) -> np.ndarray:
    """+1 for an even permutation of (0, 1, 2) in each row of ``order``, -1 for odd."""
    even = (order == [0, 1, 2]).all(1) | (order == [1, 2, 0]).all(1) | (order == [2, 0, 1]).all(1)
    return np.where(even, 1.0, -1.0)


def _without_unreferenced_vertices(
    vertices: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, np.ndarray, int]:
    used = np.zeros(len(vertices), dtype=bool)
    used[faces] = True
    if used.all():
        return vertices, faces, 0
    new_index = np.cumsum(used) - 1
    return vertices[used], new_index[faces], int((~used).sum())


def _consistently_wound(faces: np.ndarray, table: _EdgeTable) -> tuple[np.ndarray, int]:
    """Flip faces so that faces sharing a manifold edge traverse it in opposite directions.

    Propagates orientation over a spanning forest of the face adjacency (edges shared by
    exactly two faces); in each connected piece the smaller of the two orientation classes is
    flipped. Returns the faces and the number flipped.
    """
    if table.stats()["inconsistent"] == 0:
        return faces, 0
    pairs, parity = _adjacent_face_pairs(table)
    if len(pairs) == 0 or not parity.any():
        return faces, 0
    flip = _flip_assignment(len(faces), pairs, parity)
    if not flip.any():
        return faces, 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return faces, int(flip.sum())


def _adjacent_face_pairs(table: _EdgeTable) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (k, 2) of faces sharing an edge used by exactly two faces, and whether the pair is
    inconsistently wound (both traverse the edge the same way)."""
    shared: np.ndarray = np.nonzero(table.counts[table.inverse] == 2)[0]
    shared = shared[np.argsort(table.inverse[shared], kind="stable")].reshape(-1, 2)
    pairs = shared // 3
    parity = table.forward[shared[:, 0]] == table.forward[shared[:, 1]]
    return pairs, parity


def _flip_assignment(n_faces: int, pairs: np.ndarray, parity: np.ndarray) -> np.ndarray:
    """Which faces to flip so that as many adjacent pairs as possible agree (bool, (n,))."""
    n_pieces, labels = csgraph.connected_components(
        sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), (n_faces, n_faces)),
        directed=False,
    )
    roots = np.full(n_pieces, n_faces)
    np.minimum.at(roots, labels, np.arange(n_faces))
    hub = n_faces  # a virtual node joined to each piece's root, so one BFS spans the forest
    rows = np.concatenate([pairs[:, 0], pairs[:, 1], np.full(n_pieces, hub)])
    cols = np.concatenate([pairs[:, 1], pairs[:, 0], roots])
    weight = np.concatenate([parity, parity, np.zeros(n_pieces, dtype=bool)]) + 1.0
    graph = sparse.csr_matrix((weight, (rows, cols)), (n_faces + 1, n_faces + 1))
    _, predecessor = csgraph.breadth_first_order(graph, hub, directed=True)
    parent = predecessor[:n_faces].copy()
    parent[parent < 0] = hub
    flip = (np.asarray(graph[np.arange(n_faces), parent]).ravel() - 1.0) > 0.5
    flip = np.append(flip, False)
    parent = np.append(parent, hub)
    while (parent != hub).any():  # pointer jumping: accumulate parity up to the hub
        flip = flip ^ flip[parent]
        parent = parent[parent]
    flip = flip[:n_faces]
    flipped = np.bincount(labels, weights=flip, minlength=n_pieces)
    size = np.bincount(labels, minlength=n_pieces)
    return flip ^ (flipped > size / 2)[labels]


def _outward(
    vertices: np.ndarray, faces: np.ndarray, table: _EdgeTable, pieces: np.ndarray
) -> tuple[np.ndarray, str]:
    """Turn closed surfaces outward; return the faces and the repair done ("" if none).

    A closed piece inside no other piece's bounding box is flipped when its volume is negative;
    a piece inside another's box (perhaps a cavity, whose normals rightly point into it) is
    flipped when a piece containing it is. With more than 1000 pieces, everything closed is
    flipped when the total volume is negative.
    """
    volume = np.bincount(pieces, weights=signed_volumes(vertices, faces))
    closed = _closed_pieces(table, pieces)
    if len(closed) > 1000:
        flip = closed & (volume[closed].sum() < 0)
    else:
        flip = _pieces_to_flip(vertices, faces, pieces, closed, volume)
    if not flip.any():
        return faces, ""
    chosen = flip[pieces]
    faces = faces.copy()
    faces[chosen] = faces[chosen][:, ::-1]
    if chosen.all():
        return faces, "flipped all normals outward (the mesh was inside out)"
    pieces_text = count(int(flip.sum()), "inside-out piece")
    return faces, f"flipped {count(int(chosen.sum()), 'face')} of {pieces_text} outward"


def _pieces_to_flip(
    vertices: np.ndarray,
    faces: np.ndarray,
    pieces: np.ndarray,
    closed: np.ndarray,
    volume: np.ndarray,
) -> np.ndarray:
    """Which closed pieces to flip (bool, one per piece); see :func:`_outward`."""
    n = len(closed)
    corners = vertices[faces]
    low = np.full((n, 3), np.inf)
    high = np.full((n, 3), -np.inf)
    np.minimum.at(low, pieces, corners.min(axis=1))
    np.maximum.at(high, pieces, corners.max(axis=1))
    inside = (low[:, None] >= low[None]).all(axis=2) & (high[:, None] <= high[None]).all(axis=2)
    inside = np.asarray(inside)  # (n, n): numpy's stub of .all(axis=) also allows a scalar
    np.fill_diagonal(inside, False)  # inside[i, j]: piece i lies in piece j's box
    outer = closed & ~(inside & closed[None]).any(axis=1)
    flip = outer & (volume < 0)
    nested = closed & ~outer
    flip[nested] = (inside[nested] & flip[None]).any(axis=1)
    return flip


def signed_volumes(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Each face's contribution det(v0, v1, v2) / 6 to the enclosed volume, shape (m,)."""
    v = vertices[faces] - vertices.mean(axis=0)
    return np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])) / 6.0


def _pieces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """The connected piece (through shared vertices) of each face, labels 0..k-1, shape (m,).

    Every vertex must be referenced by a face.
    """
    rows, cols = faces.ravel(), faces[:, [1, 2, 0]].ravel()
    graph = sparse.coo_matrix(
        (np.ones(rows.size, dtype=np.float32), (rows, cols)), (n_vertices, n_vertices)
    )
    _, labels = csgraph.connected_components(graph, directed=False)
    return labels[faces[:, 0]]


def _closed_pieces(table: _EdgeTable, pieces: np.ndarray) -> np.ndarray:
    """Whether each piece's edges are balanced (bool, one per piece)."""
    unbalanced_face = np.zeros(len(pieces), dtype=bool)
    unbalanced_face[np.nonzero(table.balance[table.inverse] != 0)[0] // 3] = True
    return np.bincount(pieces, weights=unbalanced_face, minlength=pieces.max() + 1) == 0


@dataclass(frozen=True)
class _EdgeTable:
    """The undirected edges of a triangle mesh.

    ``inverse`` (3m,): the edge of each face side (side k of face f at 3 f + k, from corner k
    to corner k + 1); ``forward`` (3m,): whether that side runs from the lower vertex index to
    the higher; ``counts`` (E,): sides per edge; ``balance`` (E,): forward minus backward sides.
    """

    inverse: np.ndarray
    forward: np.ndarray
    counts: np.ndarray
    balance: np.ndarray

    @classmethod
    def of(cls, faces: np.ndarray) -> _EdgeTable:
        sides = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        forward = sides[:, 0] < sides[:, 1]
        _, inverse, counts = np.unique(
            _row_keys(np.sort(sides, axis=1)), return_inverse=True, return_counts=True
        )
        inverse = inverse.reshape(-1)
        balance = np.bincount(inverse, weights=np.where(forward, 1, -1), minlength=len(counts))
        return cls(inverse=inverse, forward=forward, counts=counts, balance=balance)

    def stats(self) -> dict[str, int]:
        """The counts :func:`edge_balance` returns."""
        return {
            "edges": len(self.counts),
            "unbalanced": int((self.balance != 0).sum()),
            "boundary": int((self.counts == 1).sum()),
            "nonmanifold": int((self.counts > 2).sum()),
            "inconsistent": int(((self.counts == 2) & (self.balance != 0)).sum()),
        }


def _row_keys(rows: np.ndarray) -> np.ndarray:
    """One sortable key per row of small non-negative ints, equal exactly for equal rows, (k,).

    An int64 ``sum(row[i] * n**i)`` when that cannot overflow, else a byte view of the row.
    """
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    n = int(rows.max()) + 1 if rows.size else 1
    width = rows.shape[1]
    if n**width < 2**63:
        keys = np.zeros(len(rows), dtype=np.int64)
        for k in range(width):
            keys = keys * n + rows[:, k]
        return keys
    return rows.view(np.dtype((np.void, 8 * width))).ravel()


def edge_balance(faces: np.ndarray) -> dict[str, int]:
    """Edge statistics of a triangle mesh.

    Parameters
    ----------
    faces : array_like of int, shape (m, 3)

    Returns
    -------
    dict
        ``edges`` (unique undirected edges), ``unbalanced`` (edges not traversed equally often
        in both directions: 0 for a closed surface), ``boundary`` (edges used by one face),
        ``nonmanifold`` (edges used by more than two faces), ``inconsistent`` (edges used by two
        faces in the same direction).
    """
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        return {"edges": 0, "unbalanced": 0, "boundary": 0, "nonmanifold": 0, "inconsistent": 0}
    return _EdgeTable.of(faces).stats()


def signed_volume(mesh: trimesh.Trimesh) -> float:
    """The volume enclosed by a closed mesh, m^3 (negative when inside out), shape ()."""
    return float(signed_volumes(np.asarray(mesh.vertices), np.asarray(mesh.faces)).sum())
