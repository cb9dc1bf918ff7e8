"""Clearance (ESDF) and the medial-axis skeleton of known free space (paper III-B-1).

In:  ``belief`` (H, W) int8, resolution ``res_m``.
Out: ``esdf_m`` (H, W) float32, the distance in metres from each FREE cell to the nearest
     cell that is not FREE (occupied or unknown: clearance that is known to be safe), 0
     elsewhere; ``skeleton_nodes`` (K, 2) int (row, col) skeleton node cells with their
     clearance.

The skeleton is the medial axis of the known free space (``explore_env.graph.axis``, scikit-image's
algorithm), computed on a grid coarsened by ``coarsen`` (a coarse cell is free when all
its fine cells are): skeleton nodes are thinned to metre spacing anyway, and the work
falls by ``coarsen**2``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..world.grid import coarse_belief
from ..world.maps import FREE
from .axis import AxisCache, medial_axis
from .boundaries import thin_cell_list


@njit(cache=True, nogil=True)
def _edt_1d(f, d, v, z, n):
    """Squared distance transform of one line (Felzenszwalb & Huttenlocher, 2012)."""
    k = 0
    v[0] = 0
    z[0] = -1e20
    z[1] = 1e20
    for q in range(1, n):
        s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
        while s <= z[k]:
            k -= 1
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = 1e20
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        d[q] = (q - v[k]) * (q - v[k]) + f[v[k]]


@njit(cache=True, nogil=True)
def _edt_rows(g):
    """In place: 1D squared distance transform along every row of ``g``."""
    H, W = g.shape
    f = np.empty(W)
    d = np.empty(W)
    v = np.empty(W, np.int64)
    z = np.empty(W + 1)
    for r in range(H):
        for c in range(W):
            f[c] = g[r, c]
        _edt_1d(f, d, v, z, W)
        for c in range(W):
            g[r, c] = d[c]


def _edt(free: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance (cells) from each free cell to the nearest non-free cell,
    the map's outside counting as non-free. Two separable passes over contiguous rows."""
    g = np.zeros((free.shape[0] + 2, free.shape[1] + 2))
    g[1:-1, 1:-1][free] = 1e20
    gt = np.ascontiguousarray(g.T)
    _edt_rows(gt)  # along columns of g
    g = np.ascontiguousarray(gt.T)
    _edt_rows(g)
    return np.sqrt(g[1:-1, 1:-1]).astype(np.float32)


def esdf(belief: np.ndarray, res_m: float) -> np.ndarray:
    """Distance (m) from each FREE cell to the nearest non-FREE cell (occupied, unknown or
    off the map); 0 off free space. Exact Euclidean distance transform on the grid."""
    free = np.ascontiguousarray(belief == FREE)
    if not free.any():
        return np.zeros(belief.shape, np.float32)
    return _edt(free) * np.float32(res_m)


class ESDFCache:
    """The ESDF of the belief kept between decisions and recomputed only where the free space changed.

    Exactness: a cell's distance to the nearest non-FREE cell can change only if a changed cell (one that
    became FREE or stopped being FREE) lies within its old distance; so every affected cell lies within
    ``R = max old distance`` of the changed cells' bounding box, the window S. The new distances on S come
    from an exact transform of S grown by a margin M in which the cells beyond the margin count as non-FREE:
    that can only shorten a distance, and only past M, so wherever it returns at most M it is the true
    distance. When some cell of S comes out above M the margin doubles (up to the whole map). The result is
    bit for bit ``esdf(belief, res_m)`` (integer squared distances, the same transform); a test compares
    the two at every decision of whole episodes."""

    def __init__(self, res_m: float):
        self.res_m = float(res_m)
        self.free: np.ndarray | None = None
        self.cells: np.ndarray | None = None  # distance in cells (float32), 0 off free space
        self.last_window_share = 1.0  # share of the grid the last update recomputed (diagnostic)

    def update(self, belief: np.ndarray) -> np.ndarray:
        """The ESDF (m) of ``belief``, float32 (H, W)."""
        free = np.ascontiguousarray(belief == FREE)
        H, W = free.shape
        if self.free is None or self.free.shape != free.shape:
            self._full(free)
            return self.cells * np.float32(self.res_m)
        changed = free != self.free
        if changed.any():
            rows, cols = np.flatnonzero(changed.any(1)), np.flatnonzero(changed.any(0))
            r_old = int(np.ceil(float(self.cells.max()))) + 1
            s = (max(rows[0] - r_old, 0), min(rows[-1] + r_old + 1, H), max(cols[0] - r_old, 0),
                 min(cols[-1] + r_old + 1, W))
            margin = r_old
            while True:
                p = (max(s[0] - margin, 0), min(s[1] + margin, H), max(s[2] - margin, 0), min(s[3] + margin, W))
                if p == (0, H, 0, W):
                    self._full(free)
                    break
                win = _edt(free[p[0]:p[1], p[2]:p[3]]) if free[p[0]:p[1], p[2]:p[3]].any() else \
                    np.zeros((p[1] - p[0], p[3] - p[2]), np.float32)
                inner = win[s[0] - p[0]:s[1] - p[0], s[2] - p[2]:s[3] - p[2]]
                if float(inner.max(initial=0.0)) <= margin:
                    self.cells[s[0]:s[1], s[2]:s[3]] = inner
                    self.free = free
                    self.last_window_share = (p[1] - p[0]) * (p[3] - p[2]) / float(H * W)
                    break
                margin *= 2
        else:
            self.last_window_share = 0.0
        return self.cells * np.float32(self.res_m)

    def _full(self, free: np.ndarray) -> None:
        self.free = free
        self.cells = _edt(free) if free.any() else np.zeros(free.shape, np.float32)
        self.last_window_share = 1.0


def axis_inputs(belief, coarsen, esdf_m=None, scale=1.0, coarse=None):
    """What the coarse medial axis thins: the coarse free mask (a coarse cell is free when all its cells are)
    and the thinning distance, the fine clearance ``esdf_m / scale`` at each block's centre cell (None without
    ``esdf_m``: ``medial_axis`` then takes the coarse mask's own distance transform)."""
    k = max(1, int(coarsen))
    coarse = np.ascontiguousarray(coarse_belief(belief, k) if coarse is None else coarse)
    if esdf_m is None:
        return coarse == FREE, None
    esdf_m = np.ascontiguousarray(esdf_m)
    return _block_centres(coarse, esdf_m, k, esdf_m.dtype.type(scale))


@njit(cache=True, nogil=True)
def _block_centres(coarse, esdf_m, k, scale):
    """``axis_inputs``' two arrays in one pass: coarse == FREE, and where it is, the fine ``esdf_m`` at the
    block's centre cell divided by ``scale`` (of ``esdf_m``'s type, as numpy divides them)."""
    H, W = esdf_m.shape
    Hc, Wc = coarse.shape
    free = np.empty((Hc, Wc), np.bool_)
    dist = np.zeros((Hc, Wc), esdf_m.dtype)
    for i in range(Hc):
        r = min(i * k + k // 2, H - 1)
        for j in range(Wc):
            f = coarse[i, j] == FREE
            free[i, j] = f
            if f:
                dist[i, j] = esdf_m[r, min(j * k + k // 2, W - 1)] / scale
    return free, dist


def _axis_cells(belief, coarsen, esdf_m, scale, coarse, axis_cache):
    """The fine cells (K, 2) of ``skeleton_mask`` in row-major order, with ``esdf_m / scale`` as its
    ``esdf_m`` (only the block centres' values are divided)."""
    H, W = belief.shape
    k = max(1, int(coarsen))
    if k == 1:
        return np.argwhere(medial_axis(belief == FREE))
    coarse_free, dist = axis_inputs(belief, k, esdf_m, scale, coarse)
    axis = medial_axis(coarse_free, dist) if axis_cache is None or dist is None else \
        axis_cache.update(coarse_free, dist)
    rc, cc = np.nonzero(axis)
    # map to the block centre cell (free, since the whole block is free); row-major order is kept
    rr = np.minimum(rc * k + k // 2, H - 1)
    cl = np.minimum(cc * k + k // 2, W - 1)
    keep = belief[rr, cl] == FREE
    return np.stack([rr[keep], cl[keep]], 1).astype(np.int64)


def skeleton_mask(belief: np.ndarray, coarsen: int = 2, esdf_m: np.ndarray | None = None,
                  coarse: np.ndarray | None = None, axis_cache: AxisCache | None = None) -> np.ndarray:
    """(H, W) bool medial axis of known free space, computed on a ``coarsen``-times coarser grid
    (``axis_cache``, kept between calls, thins again only where the coarse grid changed: the same result).

    Each coarse skeleton cell maps back to one free fine cell of its block (the block's
    free cell with the largest clearance is not needed: any free one lies within one
    coarse cell of the axis).
    """
    cells = _axis_cells(belief, coarsen, esdf_m, 1.0, coarse, axis_cache)
    out = np.zeros(belief.shape, bool)
    out[cells[:, 0], cells[:, 1]] = True
    return out


def skeleton_nodes(
    belief: np.ndarray,
    esdf_m: np.ndarray,
    res_m: float,
    spacing_cells: int,
    min_clearance_m: float = 0.3,
    coarsen: int = 2,
    coarse: np.ndarray | None = None,
    axis_cache: AxisCache | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Skeleton node cells (K, 2) and their clearance d (K,) in metres (``coarse``: the ``coarsen``-times
    coarser belief, ``viewpoints.coarse_belief``, when the caller has it; ``axis_cache``: see
    ``skeleton_mask``).

    Skeleton cells with clearance below ``min_clearance_m`` (the spurs the medial axis
    sends into corners) are dropped before thinning.
    """
    res = float(res_m) * max(1, int(coarsen))
    cells = _axis_cells(belief, coarsen, esdf_m, res, coarse, axis_cache)  # skeleton_mask's, as a list
    cells = cells[esdf_m[cells[:, 0], cells[:, 1]] >= min_clearance_m]
    cells, _ = thin_cell_list(cells, belief.shape, spacing_cells)
    d = esdf_m[cells[:, 0], cells[:, 1]] if cells.size else np.zeros(0, np.float32)
    return cells, d.astype(np.float32)
