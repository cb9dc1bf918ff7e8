"""Bridges: polyline edges that keep the graph connected through doors and clutter, and the
string pulling they need (their shortest paths: ``explore_env.graph.dijkstra``).

In:  ``belief`` (H, W) int8, the graph's nodes and straight edges with their graph distances
     from the robot, and the grid distances and predecessors over the standing space
     (``explore_env.graph.reach.grid_distance``).
Out: bridge edges (polylines that follow the grid's shortest path) that make every standing
     node reachable in the graph within ``stretch`` x its grid distance + ``slack_m``
     (``bridge``).

A bridge from node ``j`` to node ``i`` is the grid shortest path from a cell ``c`` near
``j`` to ``i``'s cell, string-pulled by line of sight over FREE cells (so it is a few
straight legs), with ``j -> c`` in line of sight. It is added only where the straight
Delaunay edges leave ``i`` unreachable or too far round (see ``bridge``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..world.grid import cells_nearest, segment_is_free
from .dijkstra import csr, relax_from


@njit(cache=True, nogil=True)
def string_pull(belief, pts):
    """String-pull a polyline (K, 2) in cell units (x, y): from each kept vertex, jump to
    the farthest later vertex in line of sight over FREE cells."""
    K = pts.shape[0]
    keep = np.zeros(K, np.bool_)
    keep[0] = True
    keep[K - 1] = True
    i = 0
    while i < K - 1:
        j = K - 1
        while j > i + 1:
            if segment_is_free(belief, pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1]):
                break
            j -= 1
        keep[j] = True
        i = j
    return pts[keep]


@njit(cache=True, nogil=True)
def _polyline_len(p):
    s = 0.0
    for k in range(p.shape[0] - 1):
        s += math.hypot(p[k + 1, 0] - p[k, 0], p[k + 1, 1] - p[k, 1])
    return s


@njit(cache=True, nogil=True)
def _walk_back(belief, D, pred, node_at, pos_c, dist, i, ci, window, limit_c):
    """Walk node ``i``'s grid path back towards the robot; at each path cell look for a
    node ``j`` within ``window`` cells, in line of sight, already reached in the graph, with
    dist[j] + |j c| + path(c -> i) <= ``limit_c`` (cell units). Returns (j, cell) of the
    first such cell from ``i``'s end (the cheapest j there), or (-1, -1)."""
    H, W = D.shape
    Di = D[ci // W, ci - (ci // W) * W]
    cell = ci
    while cell >= 0:
        r = cell // W
        c = cell - r * W
        along = (Di - D[r, c]) / 5.0
        bj = -1
        bcost = 1e300
        for rr in range(max(0, r - window), min(H, r + window + 1)):
            for cc in range(max(0, c - window), min(W, c + window + 1)):
                j = node_at[rr, cc]
                if j < 0 or j == i or not math.isfinite(dist[j]):
                    continue
                dx = pos_c[j, 0] - (c + 0.5)
                dy = pos_c[j, 1] - (r + 0.5)
                cost = dist[j] + math.hypot(dx, dy) + along
                if cost <= limit_c and cost < bcost:
                    if segment_is_free(belief, pos_c[j, 0], pos_c[j, 1], c + 0.5, r + 0.5):
                        bcost = cost
                        bj = j
        if bj >= 0:
            return bj, cell
        cell = pred[r, c]
    return -1, -1


def _path_cells(pred: np.ndarray, from_cell: int, to_cell: int) -> np.ndarray:
    """Flat cells of the grid path from ``from_cell`` (nearer the robot) to ``to_cell``."""
    out = [to_cell]
    W = pred.shape[1]
    while out[-1] != from_cell:
        p = int(pred.flat[out[-1]])
        if p < 0:
            break
        out.append(p)
    cells = np.asarray(out[::-1], np.int64)
    return np.stack([cells % W + 0.5, cells // W + 0.5], 1)  # (x, y) cell units


def bridge(belief, pos, node_cells, edges, weights, dist, D, pred, res_m, stretch=1.2, slack_m=1.0,
           window_m=1.0, robot=0):
    """Bridge edges so that every node standing on the grid search (``D >= 0`` at its
    cell) is reached in the graph within ``stretch`` x its grid distance + ``slack_m``
    (scalars, or one value per node).

    ``pos`` (N, 2) metres, ``node_cells`` (N, 2) (row, col), ``edges`` (E, 2) and their
    ``weights`` (m), ``dist`` (N,) the graph distances from the robot over them (updated in
    place). Nodes are taken by grid distance, nearest first; a node still too far gets one
    bridge: walking its grid path back towards the robot, from the first path cell with a
    node ``j`` near it (``window_m``, line of sight) that makes the bound; the robot's own
    cell (node ``robot``, the search's source) ends every walk, and where the string-pulled
    polyline overshoots the walk's chamfer estimate the robot's own bridge along the whole
    path is taken, so a bridge within the bound is always found. Returns (pairs (B, 2), lengths (B,),
    polylines: list of (K, 2) metres from the pair's first node to its second).
    """
    n = len(pos)
    H, W = D.shape
    rows, cols = node_cells[:, 0], node_cells[:, 1]
    Dn = D[rows, cols]
    standing = np.flatnonzero(Dn >= 0)
    if len(standing) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0), []
    limit = stretch * Dn * (res_m / 5.0) + slack_m
    todo = standing[np.argsort(Dn[standing], kind="stable")]
    if np.all(dist[todo] <= limit[todo] + 1e-9):
        return np.zeros((0, 2), np.int64), np.zeros(0), []
    node_at = np.full((H, W), -1, np.int32)
    node_at[rows, cols] = np.arange(n)  # later nodes win a shared cell
    # CSR of the straight edges (cell units for the walk, metres for the relaxation)
    e = np.ascontiguousarray(edges, np.int64).reshape(-1, 2)
    indptr, nbr, wt = csr(n, np.ascontiguousarray(e[:, 0]), np.ascontiguousarray(e[:, 1]),
                           np.ascontiguousarray(weights, np.float64))
    cap = max(4, len(todo))
    ba = np.zeros(cap, np.int64)
    bb = np.zeros(cap, np.int64)
    bw = np.zeros(cap)
    polys = []
    pos_c = np.ascontiguousarray(pos / res_m)
    window = max(1, cells_nearest(window_m, res_m))
    src = int(rows[robot]) * W + int(cols[robot])  # the grid search's source
    nb = 0
    for i in todo:
        if dist[i] <= limit[i] + 1e-9:
            continue
        ci = int(rows[i]) * W + int(cols[i])
        dist_c = dist / res_m
        j, cell = _walk_back(belief, D, pred, node_at, pos_c, dist_c, int(i), ci, window, limit[i] / res_m)
        length = np.inf
        if j >= 0:
            pts = np.concatenate([pos_c[j][None], _path_cells(pred, cell, ci), pos_c[i][None]])
            pts = string_pull(belief, np.ascontiguousarray(pts))
            length = _polyline_len(pts) * res_m
        if j < 0 or dist[j] + length > limit[i] + 1e-9:
            # the walk's estimate (chamfer steps) was a little short: the robot's own bridge
            # along the whole grid path, never longer than the path itself
            j = robot
            pts = np.concatenate([pos_c[j][None], _path_cells(pred, src, ci), pos_c[i][None]])
            pts = string_pull(belief, np.ascontiguousarray(pts))
            length = _polyline_len(pts) * res_m
        if dist[j] + length >= dist[i]:
            continue
        ba[nb], bb[nb], bw[nb] = j, i, length
        nb += 1
        polys.append(pts * res_m)
        dist[i] = dist[j] + length
        relax_from(int(i), dist, np.zeros(0, np.int64), indptr, nbr, wt, ba, bb, bw, nb)
    return np.stack([ba[:nb], bb[:nb]], 1), bw[:nb].copy(), polys


__all__ = ["string_pull", "bridge"]
