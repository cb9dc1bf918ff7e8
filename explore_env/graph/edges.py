"""The graph's candidate edges and their geometry: the Delaunay triangulation
(``scipy.spatial.Delaunay``, or Shewchuk's Triangle when installed), the triangles that
contain a point, unique undirected edges, the collision check that keeps an edge only when
its straight segment crosses FREE cells alone, and edge lengths.

In:  node positions (N, 2) (metres; cell units, x = col and y = row, for the collision
     check), ``belief`` (H, W) int8.
Out: edges (E, 2) int64 with i < j, triangles (T, 3) int64, edge lengths (E,) (m).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.spatial import Delaunay, QhullError

from ..world.grid import segment_is_free, unique_rows


@njit(cache=True, nogil=True)
def _filter_edges(belief, pc, edges):
    keep = np.zeros(edges.shape[0], np.bool_)
    for k in range(edges.shape[0]):
        i = edges[k, 0]
        j = edges[k, 1]
        keep[k] = segment_is_free(belief, pc[i, 0], pc[i, 1], pc[j, 0], pc[j, 1])
    return keep


try:  # Shewchuk's Triangle: the same Delaunay triangulation, ~6x faster than Qhull here
    import triangle as _triangle
except ImportError:  # pragma: no cover - scipy is the reference backend
    _triangle = None


def _chain(pos: np.ndarray) -> np.ndarray:
    """Degenerate case (collinear or < 3 points): join the points along their main axis."""
    axis = int(np.argmax(np.ptp(pos, axis=0))) if len(pos) else 0
    order = np.argsort(pos[:, axis], kind="stable")
    return np.stack([order[:-1], order[1:]], 1)


def delaunay_edges(pos: np.ndarray, backend: str = "auto", return_triangles: bool = False):
    """Unique undirected Delaunay edges (E, 2) with i < j.

    ``backend``: "scipy" (``scipy.spatial.Delaunay``, Qhull), "triangle" (Shewchuk's
    Triangle, when installed) or "auto" (Triangle if installed, else scipy); both give
    the Delaunay triangulation (identical for points in general position; co-circular
    ties may be split differently). Duplicate positions are triangulated once and each
    duplicate is joined to its twin; < 3 or collinear points are chained along their
    main axis. With ``return_triangles`` also the triangles (T, 3), original indices.
    """
    pos = np.asarray(pos, np.float64)
    n = len(pos)
    if n < 2:
        empty = np.zeros((0, 2), np.int64)
        return (empty, np.zeros((0, 3), np.int64)) if return_triangles else empty
    uniq, first, inv = unique_rows(pos)
    twins = np.stack([first[inv], np.arange(n)], 1)
    twins = twins[twins[:, 0] != twins[:, 1]]
    use_triangle = backend == "triangle" or (backend == "auto" and _triangle is not None)
    if backend == "triangle" and _triangle is None:
        raise ValueError("delaunay backend 'triangle' is not installed (pip install triangle)")
    if backend not in ("auto", "scipy", "triangle"):
        raise ValueError(f"delaunay backend must be 'auto', 'scipy' or 'triangle', got {backend!r}")
    simplices = None
    if len(uniq) >= 3:
        if use_triangle:
            out = _triangle.triangulate({"vertices": uniq}, "QN")  # N: triangles only, no copy of the points back
            if "triangles" in out and len(out["triangles"]):
                simplices = out["triangles"]
        else:
            try:
                simplices = Delaunay(uniq).simplices
            except (QhullError, ValueError):
                simplices = None
    if simplices is None:
        e_u = _chain(uniq)
        tri = np.zeros((0, 3), np.int64)
    else:
        s_ = np.asarray(simplices, np.int64)
        e_u = np.concatenate([s_[:, [0, 1]], s_[:, [1, 2]], s_[:, [0, 2]]])
        tri = first[s_]
    e = first[e_u]  # unique-point index -> first original index
    edges = unique_edges(np.concatenate([e, twins]), n)
    return (edges, tri) if return_triangles else edges


def containing_triangles(pos: np.ndarray, tri: np.ndarray, p: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """Indices of the triangles ``tri`` (T, 3) over ``pos`` that contain point ``p`` (on an
    edge: both of its triangles)."""
    if len(tri) == 0:
        return np.zeros(0, np.int64)
    a, b, c = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]

    def cross(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    d1, d2, d3 = cross(a, b, p), cross(b, c, p), cross(c, a, p)
    neg = (d1 < -eps) | (d2 < -eps) | (d3 < -eps)
    pos_ = (d1 > eps) | (d2 > eps) | (d3 > eps)
    return np.flatnonzero(~(neg & pos_))


def unique_edges(e: np.ndarray, n: int) -> np.ndarray:
    """Sorted unique undirected edges (i < j) of an (E, 2) array over ``n`` nodes."""
    e = np.asarray(e, np.int64)
    lo, hi = np.minimum(e[:, 0], e[:, 1]), np.maximum(e[:, 0], e[:, 1])
    key = (lo * n + hi)[lo != hi]
    key.sort()
    if len(key) > 1:
        key = key[np.concatenate([[True], key[1:] != key[:-1]])]
    return np.stack([key // n, key % n], 1)


def free_edges(belief: np.ndarray, pos_cells: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The edges whose segment crosses only FREE cells. ``pos_cells`` in cell units (x=col, y=row)."""
    if len(edges) == 0:
        return edges
    keep = _filter_edges(belief, np.ascontiguousarray(pos_cells, np.float64), np.ascontiguousarray(edges))
    return edges[keep]


def edge_lengths(pos: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Euclidean lengths (E,) of straight edges, at least 1e-9 (a zero would read as no edge)."""
    if len(edges) == 0:
        return np.zeros(0)
    return np.maximum(np.linalg.norm(pos[edges[:, 0]] - pos[edges[:, 1]], axis=1), 1e-9)
