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

from ..world.grid import axis_step, cells_nearest, coarse_belief, unique_rows
from ..world.maps import FREE, OCCUPIED, UNKNOWN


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
def _ray(belief, cx, cy, ang, range_cells, dth):
    """One ray of the gain from the centre of coarse cell (cy, cx): (its unknown area in cells^2, the ray
    parameter where it stopped). Every cell the ray read lies within that length of the ray."""
    H, W = belief.shape
    x0 = cx + 0.5
    y0 = cy + 0.5
    dx = math.cos(ang)
    dy = math.sin(ang)
    sx, tdx, tmx = axis_step(x0, cx, dx)
    sy, tdy, tmy = axis_step(y0, cy, dy)
    t = 0.0
    acc = 0.0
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
    return acc, t


@njit(cache=True, nogil=True)
def _gain_rays(belief, cells, range_cells, n_rays, sums, stops, redo):
    """Unknown area (in cells^2) visible from each coarse cell (K, 2), rays through FREE/UNKNOWN: the sum
    over rays, in ray order, of each ray's area. ``sums``/``stops`` (K, n_rays) hold each ray's area and
    stopping length; the rays marked in ``redo`` are traced (and written there), the others are taken as
    they are."""
    n = cells.shape[0]
    out = np.zeros(n, np.float64)
    dth = 2.0 * math.pi / n_rays
    for k in range(n):
        acc = 0.0
        for q in range(n_rays):
            if redo[k, q]:
                sums[k, q], stops[k, q] = _ray(belief, cells[k, 1], cells[k, 0], (q + 0.5) * dth, range_cells, dth)
            acc += sums[k, q]
        out[k] = acc
    return out


@njit(cache=True, nogil=True)
def _slab(p0, d, a, b, lo, hi):
    """Liang-Barsky on one axis: the part of the ray parameter interval [lo, hi] where p0 + t d lies in
    [a, b] (empty when lo > hi)."""
    if d == 0.0:
        return (lo, hi) if a <= p0 <= b else (1.0, 0.0)
    ta = (a - p0) / d
    tb = (b - p0) / d
    return max(lo, min(ta, tb)), min(hi, max(ta, tb))


@njit(cache=True, nogil=True)
def _rays_crossing(cells, stops, n_rays, r0, r1, c0, c1):
    """(K, n_rays) bool: the rays (from coarse cells (K, 2), of lengths ``stops``) that come within one cell
    of the block of cells rows r0..r1, columns c0..c1 (a slab clip of the ray against the block grown by a
    cell, so that rounding in the grid walk cannot hide a read cell from it)."""
    n = cells.shape[0]
    out = np.zeros((n, n_rays), np.bool_)
    dth = 2.0 * math.pi / n_rays
    for q in range(n_rays):
        ang = (q + 0.5) * dth
        dx = math.cos(ang)
        dy = math.sin(ang)
        for k in range(n):
            lo, hi = _slab(cells[k, 1] + 0.5, dx, c0 - 1.0, c1 + 2.0, 0.0, stops[k, q])
            lo, hi = _slab(cells[k, 0] + 0.5, dy, r0 - 1.0, r1 + 2.0, lo, hi)
            out[k, q] = lo <= hi
    return out


class GainCache:
    """The gains' rays kept between decisions, traced again only where the belief changed.

    Exactness: a ray's area and stopping point depend only on the coarse cells it read, all of which lie on
    the ray within its stopping length. A ray kept from the previous call whose length does not come within
    a cell of the block spanning every coarse cell that changed since then read only unchanged cells, so
    tracing it again would read the same cells and give the same numbers. A candidate is the same ray
    origin when it has the same coarse cell; only the previous call's rays are kept. The gains are the
    same floats as ``gain_m2`` without a cache (the same per-ray sums added in the same order); a test
    compares them at every decision of whole episodes."""

    def __init__(self):
        self.coarse = None  # the coarse belief of the previous call
        self.params = None
        self.keys = np.zeros(0, np.int64)  # its candidates' coarse flat indices, sorted
        self.sums = self.stops = np.zeros((0, 0))
        self.last_reuse_share = 0.0  # share of rays taken from the previous call (diagnostic)

    def gains(self, coarse: np.ndarray, cells: np.ndarray, range_cells: float, n_rays: int) -> np.ndarray:
        """Gains (cells^2 of ``coarse``) from coarse cells (K, 2), as ``_gain_rays`` traces them."""
        K = len(cells)
        Wc = coarse.shape[1]
        keys = cells[:, 0] * Wc + cells[:, 1]
        sums = np.zeros((K, n_rays))
        stops = np.zeros((K, n_rays))
        redo = np.ones((K, n_rays), np.bool_)
        params = (coarse.shape, float(range_cells), int(n_rays))
        if self.coarse is not None and self.params == params and len(self.keys) and K:
            at = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
            hit = self.keys[at] == keys
            sums[hit], stops[hit] = self.sums[at[hit]], self.stops[at[hit]]
            changed = coarse != self.coarse
            rows, cols = np.flatnonzero(changed.any(1)), np.flatnonzero(changed.any(0))
            if len(rows):
                redo[hit] = _rays_crossing(np.ascontiguousarray(cells[hit]), np.ascontiguousarray(stops[hit]),
                                           n_rays, rows[0], rows[-1], cols[0], cols[-1])
            else:
                redo[hit] = False
        g = _gain_rays(coarse, cells, float(range_cells), n_rays, sums, stops, redo)
        self.last_reuse_share = 1.0 - float(redo.mean()) if K else 0.0
        self.keys, first = np.unique(keys, return_index=True)
        self.sums, self.stops = sums[first], stops[first]
        self.coarse, self.params = coarse.copy(), params
        return g


def gain_m2(belief: np.ndarray, cells: np.ndarray, range_m: float, res_m: float, n_rays: int = 60,
            coarsen: int = 2, coarse: np.ndarray | None = None, cache: GainCache | None = None):
    """Optimistic visible unknown area (m^2) from each of ``cells`` (K, 2) (fine-grid cells).

    Rays are cast on the ``coarsen``-times coarser belief (see ``coarse_belief``; ``coarse``: that belief,
    when the caller has it). ``cache`` (the env's, kept between decisions) traces again only the rays the
    changed cells can touch; the result is the same."""
    if len(cells) == 0:
        return np.zeros(0, np.float64)
    k = max(1, int(coarsen))
    cb = np.ascontiguousarray(coarse_belief(belief, k) if coarse is None else coarse)
    cc = np.ascontiguousarray(np.asarray(cells, np.int64) // k)
    if cache is None:
        shape = (len(cc), int(n_rays))
        g = _gain_rays(cb, cc, range_m / (res_m * k), int(n_rays), np.zeros(shape), np.zeros(shape),
                       np.ones(shape, np.bool_))
    else:
        g = cache.gains(cb, cc, range_m / (res_m * k), int(n_rays))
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
    gain_cache: GainCache | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Viewpoint cells (V, 2) int64 and gains (V,) float64 in m^2 (see module docstring); ``coarse``: the
    ``coarsen``-times coarser belief, when the caller has it; ``gain_cache``: see ``gain_m2``."""
    if len(frontier_nodes) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    blocked = np.zeros(belief.shape, np.bool_) if scanned_from is None else np.ascontiguousarray(scanned_from, np.bool_)
    cand = _candidates(
        belief,
        esdf_m,
        np.ascontiguousarray(frontier_nodes, np.int64),
        max(1, cells_nearest(search_m, res_m)),
        float(min_clearance_m),
        blocked,
    )
    cand = cand[cand[:, 0] >= 0]
    if len(cand) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    cand = unique_rows(cand)[0]  # np.unique(cand, axis=0), by one lexsort
    g = gain_m2(belief, cand, sensor_range_m, res_m, n_rays, coarsen, coarse, gain_cache)
    good = g >= min_gain_m2
    cand, g = cand[good], g[good]
    if len(cand) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    keep = nms(cand, g, nms_m / res_m)
    return cand[keep], g[keep]
