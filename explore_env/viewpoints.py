"""Classical frontier-based viewpoint extraction (paper III-B-1, "inserting viewpoints").

In:  ``belief`` (H, W) int8, ``esdf_m`` (H, W) float32 clearance, frontier node cells
     (K, 2) int, the sensor range.
Out: viewpoint cells (V, 2) int (row, col) and their gain ``epsilon`` (V,) in m^2.

Candidates: for every frontier node, the nearest FREE cell within ``search_m`` whose
clearance is at least ``min_clearance_m`` (a place the robot can stand, pulled back from
the frontier into known free space).
Gain ``epsilon``: the unknown area (m^2) a 360-degree scan from the candidate would see,
estimated with ``n_rays`` rays cast through FREE and UNKNOWN cells up to the sensor range
(stopping at OCCUPIED cells), on a belief coarsened ``coarsen`` times (a coarse cell is
OCCUPIED if any of its cells is, else UNKNOWN if any is); an unknown cell at distance t contributes the area of its
ray's sector, ``t * dtheta * res^2``. This is the classical optimistic information gain.
Cells in ``scanned_from`` (within ``visited_m`` of a place the LiDAR already scanned
from, kept by the env) are not candidates: the world is static, so a scan from there
would show nothing new, whatever the optimistic gain says (rays count unknown cells that
lie inside obstacles whose faces were only grazed).
Selection: candidates with ``epsilon < min_gain_m2`` are dropped; the rest are kept by
non-maximum suppression, highest gain first, none closer than ``nms_m`` to a kept one.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .lidar import axis_step
from .maps import FREE, OCCUPIED, UNKNOWN

assert (UNKNOWN, FREE, OCCUPIED) == (0, 1, 2), "_coarse ranks the cell codes by x ^ 1"


@njit(cache=True, nogil=True)
def _candidates(belief, esdf_m, fcells, search_cells, min_clear_m, blocked):
    H, W = belief.shape
    n = fcells.shape[0]
    out = np.full((n, 2), -1, np.int64)
    s2 = search_cells * search_cells
    for k in range(n):
        r0 = fcells[k, 0]
        c0 = fcells[k, 1]
        best = 1 << 60
        br = -1
        bc = -1
        for dr in range(-search_cells, search_cells + 1):
            r = r0 + dr
            if r < 0 or r >= H:
                continue
            for dc in range(-search_cells, search_cells + 1):
                c = c0 + dc
                if c < 0 or c >= W:
                    continue
                d2 = dr * dr + dc * dc
                if d2 > s2 or d2 >= best:
                    continue
                if belief[r, c] == FREE and esdf_m[r, c] >= min_clear_m and not blocked[r, c]:
                    best = d2
                    br = r
                    bc = c
        out[k, 0] = br
        out[k, 1] = bc
    return out


@njit(cache=True, nogil=True)
def _gain(belief, cells, range_cells, n_rays):
    """Unknown area (in cells^2) visible from each cell, rays through FREE/UNKNOWN."""
    H, W = belief.shape
    n = cells.shape[0]
    out = np.zeros(n, np.float64)
    dth = 2.0 * math.pi / n_rays
    for k in range(n):
        x0 = cells[k, 1] + 0.5
        y0 = cells[k, 0] + 0.5
        acc = 0.0
        for q in range(n_rays):
            ang = (q + 0.5) * dth
            dx = math.cos(ang)
            dy = math.sin(ang)
            cx = cells[k, 1]
            cy = cells[k, 0]
            sx, tdx, tmx = axis_step(x0, cx, dx)
            sy, tdy, tmy = axis_step(y0, cy, dy)
            t = 0.0
            while True:
                v = belief[cy, cx]
                if v == OCCUPIED:
                    break
                if tmx < tmy:
                    tn = tmx
                    tmx += tdx
                    nx = cx + sx
                    ny = cy
                else:
                    tn = tmy
                    tmy += tdy
                    nx = cx
                    ny = cy + sy
                if v == UNKNOWN:
                    # the ray's length inside this cell times its sector width
                    acc += (tn - t) * (0.5 * (t + tn)) * dth
                t = tn
                cx = nx
                cy = ny
                if t > range_cells or cx < 0 or cx >= W or cy < 0 or cy >= H:
                    break
        out[k] = acc
    return out


@njit(cache=True, nogil=True)
def _coarse(belief, k):
    # UNKNOWN, FREE, OCCUPIED = 0, 1, 2: x ^ 1 ranks them FREE 0 < UNKNOWN 1 < OCCUPIED 3, so a block's
    # coarse value is the largest rank among its cells (branch-free), mapped back by ^ 1
    H, W = belief.shape
    Hc = (H + k - 1) // k
    Wc = (W + k - 1) // k
    out = np.empty((Hc, Wc), np.int8)
    for R in range(Hc):
        if (R + 1) * k > H:
            out[R, :] = OCCUPIED  # the block runs off the map
            continue
        for C in range(Wc):
            if (C + 1) * k > W:
                out[R, C] = OCCUPIED
                continue
            m = 0
            for r in range(R * k, R * k + k):
                for c in range(C * k, C * k + k):
                    m = max(m, belief[r, c] ^ 1)
            out[R, C] = m ^ 1
    return out


def coarse_belief(belief: np.ndarray, k: int) -> np.ndarray:
    """Belief on a ``k``-times coarser grid: OCCUPIED if any fine cell is (or the block
    runs off the map), else UNKNOWN if any fine cell is, else FREE (so a coarse ray is
    never more optimistic about walls than a fine one)."""
    if k <= 1:
        return belief
    return _coarse(np.ascontiguousarray(belief), int(k))


def gain_m2(belief: np.ndarray, cells: np.ndarray, range_m: float, res_m: float, n_rays: int = 60,
            coarsen: int = 2, coarse: np.ndarray | None = None):
    """Optimistic visible unknown area (m^2) from each of ``cells`` (K, 2) (fine-grid cells).

    Rays are cast on the ``coarsen``-times coarser belief (see ``coarse_belief``; ``coarse``: that belief,
    when the caller has it)."""
    if len(cells) == 0:
        return np.zeros(0, np.float64)
    k = max(1, int(coarsen))
    cb = coarse_belief(belief, k) if coarse is None else coarse
    g = _gain(cb, np.ascontiguousarray(np.asarray(cells, np.int64) // k), range_m / (res_m * k), n_rays)
    return g * (res_m * k) ** 2


@njit(cache=True, nogil=True)
def _nms(pts, order, r2):
    kept = np.empty(order.size, np.int64)
    nk = 0
    for q in range(order.size):
        i = order[q]
        ok = True
        for m in range(nk):
            j = kept[m]
            dr = pts[i, 0] - pts[j, 0]
            dc = pts[i, 1] - pts[j, 1]
            if dr * dr + dc * dc < r2:
                ok = False
                break
        if ok:
            kept[nk] = i
            nk += 1
    return kept[:nk]


def nms(cells: np.ndarray, score: np.ndarray, radius_cells: float) -> np.ndarray:
    """Indices kept by greedy non-maximum suppression (highest score first; ties by index)."""
    order = np.lexsort((np.arange(len(score)), -np.asarray(score))).astype(np.int64)
    return _nms(np.ascontiguousarray(cells, np.float64), order, float(radius_cells) ** 2)


def extract_viewpoints(
    belief: np.ndarray,
    esdf_m: np.ndarray,
    frontier_nodes: np.ndarray,
    res_m: float,
    sensor_range_m: float,
    search_m: float = 1.5,
    min_clearance_m: float = 0.4,
    min_gain_m2: float = 2.0,
    nms_m: float = 2.5,
    n_rays: int = 60,
    coarsen: int = 2,
    scanned_from: np.ndarray | None = None,
    coarse: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Viewpoint cells (V, 2) int64 and gains (V,) float64 in m^2 (see module docstring); ``coarse``: the
    ``coarsen``-times coarser belief, when the caller has it."""
    if len(frontier_nodes) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    blocked = np.zeros(belief.shape, np.bool_) if scanned_from is None else np.ascontiguousarray(scanned_from, np.bool_)
    cand = _candidates(
        belief,
        esdf_m,
        np.ascontiguousarray(frontier_nodes, np.int64),
        max(1, int(round(search_m / res_m))),
        float(min_clearance_m),
        blocked,
    )
    cand = cand[cand[:, 0] >= 0]
    if len(cand) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    cand = np.unique(cand, axis=0)
    g = gain_m2(belief, cand, sensor_range_m, res_m, n_rays, coarsen, coarse)
    good = g >= min_gain_m2
    cand, g = cand[good], g[good]
    if len(cand) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    keep = nms(cand, g, nms_m / res_m)
    return cand[keep], g[keep]
