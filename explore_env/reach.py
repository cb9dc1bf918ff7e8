"""Where the robot can go: its standing space, grid distances over it, and the bridges that
keep the graph connected through doors and clutter.

In:  ``belief`` (H, W) int8, its ESDF clearance (m), the robot cell, the graph's nodes and
     straight edges.
Out: grid distances from the robot over the standing space; bridge edges (polylines that
     follow the grid's shortest path) that make every standing node reachable in the graph
     within ``stretch`` x its grid distance + ``slack_m``; the frontier cells the robot can
     still reach, and fallback viewpoints there.

Standing space: FREE cells whose ESDF clearance (cell centre to the nearest non-FREE cell
centre, as ``skeleton.esdf``) is at least the robot radius, plus the FREE cells under the
robot's own body (within the radius of its position), 8-connected with no corner cutting
(a diagonal step needs both side cells), which connects exactly what 4-connectivity does.
Grid distances use the chamfer weights 5 (a side step) and 7 (a diagonal), in fifths of a
cell: never longer than the true 8-connected length (7/5 < sqrt 2), and found in linear
time by Dial's bucket queue.

A bridge from node ``j`` to node ``i`` is the grid shortest path from a cell ``c`` near
``j`` to ``i``'s cell, string-pulled by line of sight over FREE cells (so it is a few
straight legs), with ``j -> c`` in line of sight. It is added only where the straight
Delaunay edges leave ``i`` unreachable or too far round (see ``bridge``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .lidar import segment_is_free
from .maps import FREE

SIDE, DIAG = 5, 7  # chamfer step costs, fifths of a cell
_DR = np.array([-1, 1, 0, 0, -1, -1, 1, 1], np.int64)
_DC = np.array([0, 0, -1, 1, -1, 1, -1, 1], np.int64)


def standing_mask(belief: np.ndarray, esdf_m: np.ndarray, robot_xy, res_m: float, radius_m: float) -> np.ndarray:
    """(H, W) bool: FREE cells with clearance >= ``radius_m``, and the FREE cells within
    ``radius_m`` of the robot's position (its own body)."""
    free = belief == FREE
    out = free & (esdf_m >= radius_m - 1e-6)
    H, W = belief.shape
    x, y = float(robot_xy[0]) / res_m, float(robot_xy[1]) / res_m
    rad = radius_m / res_m
    ra, rb = max(0, int(math.floor(y - rad))), min(H, int(math.ceil(y + rad)) + 1)
    ca, cb = max(0, int(math.floor(x - rad))), min(W, int(math.ceil(x + rad)) + 1)
    rr, cc = np.ogrid[ra:rb, ca:cb]
    disk = (rr + 0.5 - y) ** 2 + (cc + 0.5 - x) ** 2 <= rad * rad
    out[ra:rb, ca:cb] |= disk & free[ra:rb, ca:cb]
    r0, c0 = min(max(int(y), 0), H - 1), min(max(int(x), 0), W - 1)
    out[r0, c0] = free[r0, c0]
    return out


@njit(cache=True, nogil=True)
def _dial(passable, r0, c0, dr, dc, target, n_target):
    """Dial's algorithm from (r0, c0): distances (H, W) int32 in fifths of a cell (-1 where
    unreachable, or not settled) and each cell's predecessor (flat index, -1 at the
    source). Each bucket is a doubly linked list over the cells, so a cell sits in at
    most one bucket. With ``n_target`` > 0 it stops once that many ``target`` cells are
    settled (every cell nearer than the last of them is settled too)."""
    H, W = passable.shape
    n = H * W
    dist = np.full(n, -1, np.int32)
    pred = np.full(n, -1, np.int32)
    if not passable[r0, c0]:
        return dist.reshape(H, W), pred.reshape(H, W)
    INF = 2**31 - 1
    tent = np.full(n, INF, np.int32)
    nxt = np.empty(n, np.int32)
    prv = np.empty(n, np.int32)
    head = np.full(8, -1, np.int32)
    src = r0 * W + c0
    tent[src] = 0
    nxt[src] = -1
    prv[src] = -1
    head[0] = src
    pending = 1
    d = 0
    while pending > 0:
        b = d & 7
        while head[b] >= 0:
            cell = head[b]
            head[b] = nxt[cell]
            if nxt[cell] >= 0:
                prv[nxt[cell]] = -1
            pending -= 1
            dist[cell] = d
            r = cell // W
            c = cell - r * W
            if n_target > 0 and target[r, c]:
                n_target -= 1
                if n_target == 0:
                    return dist.reshape(H, W), pred.reshape(H, W)
            for q in range(8):
                rr = r + dr[q]
                cc = c + dc[q]
                if rr < 0 or rr >= H or cc < 0 or cc >= W or not passable[rr, cc]:
                    continue
                if q >= 4 and (not passable[r, cc] or not passable[rr, c]):
                    continue  # no corner cutting
                nb = rr * W + cc
                nd = d + (7 if q >= 4 else 5)
                old = tent[nb]
                if nd >= old:
                    continue
                if old != INF:  # unlink from its bucket
                    ob = old & 7
                    if prv[nb] >= 0:
                        nxt[prv[nb]] = nxt[nb]
                    else:
                        head[ob] = nxt[nb]
                    if nxt[nb] >= 0:
                        prv[nxt[nb]] = prv[nb]
                    pending -= 1
                tent[nb] = nd
                pred[nb] = cell
                bb = nd & 7
                nxt[nb] = head[bb]
                prv[nb] = -1
                if head[bb] >= 0:
                    prv[head[bb]] = nb
                head[bb] = nb
                pending += 1
        d += 1
    return dist.reshape(H, W), pred.reshape(H, W)


def grid_distance(passable: np.ndarray, start_rc, targets=None) -> tuple[np.ndarray, np.ndarray]:
    """Chamfer distances (fifths of a cell, -1 unreachable) and predecessors over
    ``passable`` from ``start_rc``. With ``targets`` (K, 2) cells the search stops once all
    of them that it can reach are settled; cells farther than the last are left at -1."""
    passable = np.ascontiguousarray(passable, np.bool_)
    mark = np.zeros((1, 1), np.bool_)
    k = 0
    if targets is not None and len(targets):
        mark = np.zeros(passable.shape, np.bool_)
        t = np.asarray(targets, np.int64)
        mark[t[:, 0], t[:, 1]] = True
        mark &= passable
        k = int(mark.sum())
        if k == 0:
            mark = np.zeros((1, 1), np.bool_)
            k = -1  # nothing to reach: settle the source only
    if k == -1:
        D = np.full(passable.shape, -1, np.int32)
        P = np.full(passable.shape, -1, np.int32)
        if passable[int(start_rc[0]), int(start_rc[1])]:
            D[int(start_rc[0]), int(start_rc[1])] = 0
        return D, P
    return _dial(passable, int(start_rc[0]), int(start_rc[1]), _DR, _DC, mark, k)


# --------------------------------------------------------------------------- graph side

@njit(cache=True, nogil=True)
def _heap_push(hk, hv, n, key, val):
    i = n
    hk[i] = key
    hv[i] = val
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= hk[i]:
            break
        hk[p], hk[i] = hk[i], hk[p]
        hv[p], hv[i] = hv[i], hv[p]
        i = p
    return n + 1


@njit(cache=True, nogil=True)
def _heap_pop(hk, hv, n):
    key = hk[0]
    val = hv[0]
    n -= 1
    hk[0] = hk[n]
    hv[0] = hv[n]
    i = 0
    while True:
        a = 2 * i + 1
        if a >= n:
            break
        b = a + 1
        m = b if (b < n and hk[b] < hk[a]) else a
        if hk[i] <= hk[m]:
            break
        hk[m], hk[i] = hk[i], hk[m]
        hv[m], hv[i] = hv[i], hv[m]
        i = m
    return key, val, n


@njit(cache=True, nogil=True)
def _csr(n, ea, eb, w):
    """Undirected edges (ea, eb, w) as CSR arrays (indptr, neighbours, weights)."""
    deg = np.zeros(n + 1, np.int64)
    for k in range(ea.size):
        deg[ea[k] + 1] += 1
        deg[eb[k] + 1] += 1
    for i in range(n):
        deg[i + 1] += deg[i]
    fill = deg[:-1].copy()
    nbr = np.empty(2 * ea.size, np.int64)
    wt = np.empty(2 * ea.size)
    for k in range(ea.size):
        a = ea[k]
        b = eb[k]
        nbr[fill[a]] = b
        wt[fill[a]] = w[k]
        fill[a] += 1
        nbr[fill[b]] = a
        wt[fill[b]] = w[k]
        fill[b] += 1
    return deg, nbr, wt


@njit(cache=True, nogil=True)
def _dijkstra(n, ea, eb, w, source):
    indptr, nbr, wt = _csr(n, ea, eb, w)
    dist = np.full(n, np.inf)
    pred = np.full(n, -9999, np.int64)
    cap = 2 * ea.size + 2
    hk = np.empty(cap)
    hv = np.empty(cap, np.int64)
    dist[source] = 0.0
    m = _heap_push(hk, hv, 0, 0.0, source)
    while m > 0:
        d, u, m = _heap_pop(hk, hv, m)
        if d > dist[u]:
            continue
        for e in range(indptr[u], indptr[u + 1]):
            v = nbr[e]
            nd = d + wt[e]
            if nd < dist[v]:
                dist[v] = nd
                pred[v] = u
                m = _heap_push(hk, hv, m, nd, v)
    return dist, pred


def graph_dijkstra(n: int, edges: np.ndarray, weights: np.ndarray, source: int):
    """Shortest paths from ``source`` over undirected weighted edges: (dist (N,), inf where
    unreachable; pred (N,), -9999 at the source and where unreachable). Ties go to the
    first relaxation (edges in their given order)."""
    e = np.ascontiguousarray(edges, np.int64).reshape(-1, 2)
    return _dijkstra(int(n), np.ascontiguousarray(e[:, 0]), np.ascontiguousarray(e[:, 1]),
                     np.ascontiguousarray(weights, np.float64), int(source))


@njit(cache=True, nogil=True)
def _relax_from(src, dist, indptr, nbr, wt, ba, bb, bw, nb):
    """Dijkstra relaxation outwards from ``src`` (its ``dist`` just lowered), over the CSR
    edges and the first ``nb`` bridges (ba, bb, bw)."""
    cap = 4 * (len(nbr) + 2 * nb) + 16
    hk = np.empty(cap)
    hv = np.empty(cap, np.int64)
    n = _heap_push(hk, hv, 0, dist[src], src)
    while n > 0:
        d, u, n = _heap_pop(hk, hv, n)
        if d > dist[u]:
            continue
        for e in range(indptr[u], indptr[u + 1]):
            v = nbr[e]
            nd = d + wt[e]
            if nd < dist[v] and n < cap:
                dist[v] = nd
                n = _heap_push(hk, hv, n, nd, v)
        for e in range(nb):
            if ba[e] == u:
                v = bb[e]
            elif bb[e] == u:
                v = ba[e]
            else:
                continue
            nd = d + bw[e]
            if nd < dist[v] and n < cap:
                dist[v] = nd
                n = _heap_push(hk, hv, n, nd, v)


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
    indptr, nbr, wt = _csr(n, np.ascontiguousarray(e[:, 0]), np.ascontiguousarray(e[:, 1]),
                           np.ascontiguousarray(weights, np.float64))
    cap = max(4, len(todo))
    ba = np.zeros(cap, np.int64)
    bb = np.zeros(cap, np.int64)
    bw = np.zeros(cap)
    polys = []
    pos_c = np.ascontiguousarray(pos / res_m)
    window = max(1, int(round(window_m / res_m)))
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
        _relax_from(int(i), dist, indptr, nbr, wt, ba, bb, bw, nb)
    return np.stack([ba[:nb], bb[:nb]], 1), bw[:nb].copy(), polys


# --------------------------------------------------------------------------- frontier side

@njit(cache=True, nogil=True)
def _frontier_stands(belief, fr, D, blocked, window, r2):
    """For each frontier cell (F, 2): the nearest standing, reached, unblocked cell within
    the window (squared radius ``r2``) in line of sight, as a flat index, or -1."""
    H, W = belief.shape
    out = np.full(fr.shape[0], -1, np.int64)
    for k in range(fr.shape[0]):
        r0 = fr[k, 0]
        c0 = fr[k, 1]
        best = r2 + 1
        for r in range(max(0, r0 - window), min(H, r0 + window + 1)):
            for c in range(max(0, c0 - window), min(W, c0 + window + 1)):
                d2 = (r - r0) * (r - r0) + (c - c0) * (c - c0)
                if d2 > r2 or d2 >= best or D[r, c] < 0 or blocked[r, c]:
                    continue
                if segment_is_free(belief, c + 0.5, r + 0.5, c0 + 0.5, r0 + 0.5):
                    best = d2
                    out[k] = r * W + c
    return out


def reachable_frontier(belief, fmask, D, scanned_from, res_m, reach_m):
    """Frontier cells (F, 2) the robot can still look at: within ``reach_m`` and in line of
    sight of a standing cell it reaches on the grid (``D >= 0``) and has not scanned from;
    and for each, that nearest standing cell (F, 2)."""
    fr = np.argwhere(fmask)
    if len(fr) == 0:
        return fr, fr
    window = max(1, int(math.ceil(reach_m / res_m)))
    blocked = np.zeros(belief.shape, np.bool_) if scanned_from is None else np.ascontiguousarray(scanned_from)
    st = _frontier_stands(np.ascontiguousarray(belief), np.ascontiguousarray(fr, np.int64), D, blocked, window,
                          (reach_m / res_m) ** 2)
    ok = st >= 0
    W = belief.shape[1]
    return fr[ok], np.stack([st[ok] // W, st[ok] % W], 1)


def true_standing(occupied: np.ndarray, start_rc, res_m: float, radius_m: float) -> np.ndarray:
    """(H, W) bool: where a robot of ``radius_m`` can stand in the true map and reach from
    the start (clearance >= ``radius_m`` as the ESDF measures it, 4-connected, which is
    what 8-connected without corner cutting connects), plus the start's own body."""
    from scipy import ndimage as ndi

    from .skeleton import esdf

    truth_belief = np.where(occupied, 2, FREE).astype(np.int8)
    clear = esdf(truth_belief, res_m)
    r0, c0 = int(start_rc[0]), int(start_rc[1])
    xy = ((c0 + 0.5) * res_m, (r0 + 0.5) * res_m)
    stand = standing_mask(truth_belief, clear, xy, res_m, radius_m)
    labels, _ = ndi.label(stand)
    if labels[r0, c0] == 0:
        comp = np.zeros(occupied.shape, bool)
        comp[r0, c0] = not occupied[r0, c0]
        return comp
    return labels == labels[r0, c0]


def true_reach(occupied: np.ndarray, start_rc, res_m: float, radius_m: float) -> np.ndarray:
    """(H, W) bool: the free cells a robot of ``radius_m`` can cover in the true map: the
    cells within ``radius_m`` of a place it can stand and reach (``true_standing``).
    Coverage's denominator: every such cell is seen from a place the robot can get to."""
    from scipy import ndimage as ndi

    comp = true_standing(occupied, start_rc, res_m, radius_m)
    near = ndi.distance_transform_edt(~comp) <= radius_m / res_m + 1e-6
    return near & ~np.asarray(occupied, bool)


__all__ = ["standing_mask", "grid_distance", "graph_dijkstra", "bridge", "reachable_frontier", "true_standing",
           "true_reach"]
