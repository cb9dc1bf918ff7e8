"""Where the robot can go: its standing space, grid distances over it, the frontier it can
still reach, and the space it can reach in the true map.

In:  ``belief`` (H, W) int8, its ESDF clearance (m), the robot cell; the true occupancy.
Out: grid distances (and predecessors) from the robot over the standing space; the frontier
     cells the robot can still reach, and the cells to stand on to look at them (fallback
     viewpoints); where the robot can stand and what it can cover in the true map
     (coverage's denominator). The bridges that follow these grid paths to keep the graph
     connected are in ``explore_env.graph.bridges``.

Standing space: FREE cells whose ESDF clearance (cell centre to the nearest non-FREE cell
centre, as ``skeleton.esdf``) is at least the robot radius, plus the FREE cells under the
robot's own body (within the radius of its position), 8-connected with no corner cutting
(a diagonal step needs both side cells), which connects exactly what 4-connectivity does.
Grid distances use the chamfer weights 5 (a side step) and 7 (a diagonal), in fifths of a
cell: never longer than the true 8-connected length (7/5 < sqrt 2), and found in linear
time by Dial's bucket queue.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..world.grid import cells_at_least, segment_is_free
from ..world.maps import FREE, OCCUPIED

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
    window = max(1, cells_at_least(reach_m, res_m))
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

    truth_belief = np.where(occupied, OCCUPIED, FREE).astype(np.int8)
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


__all__ = ["standing_mask", "grid_distance", "reachable_frontier", "true_standing", "true_reach"]
