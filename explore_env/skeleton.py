"""Clearance (ESDF) and the medial-axis skeleton of known free space (paper III-B-1).

In:  ``belief`` (H, W) int8, resolution ``res_m``.
Out: ``esdf_m`` (H, W) float32, the distance in metres from each FREE cell to the nearest
     cell that is not FREE (occupied or unknown: clearance that is known to be safe), 0
     elsewhere; ``skeleton_nodes`` (K, 2) int (row, col) skeleton node cells with their
     clearance.

The skeleton is scikit-image's medial axis (``skimage.morphology.medial_axis``) of the
known free space. ``medial_axis`` rebuilds two 512-entry lookup tables with 1,024
``ndimage.label`` calls on every call (about half its run time at 370 x 370); here the
tables are built once and the same ordered thinning is run with scikit-image's own
compiled loop. The public function is used instead if those internals are missing.
The axis is computed on a grid coarsened by ``coarsen`` (a coarse cell is free when all
its fine cells are): skeleton nodes are thinned to metre spacing anyway, and the work
falls by ``coarsen**2``.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit
from scipy import ndimage as ndi

from .boundaries import thin_cells
from .maps import FREE
from .viewpoints import coarse_belief

try:  # scikit-image internals used by medial_axis itself
    from skimage.morphology._skeletonize import _table_lookup
    from skimage.morphology._skeletonize_various_cy import _skeletonize_loop

    _HAVE_LOOP = True
except ImportError:  # pragma: no cover - other scikit-image layouts
    _HAVE_LOOP = False
from skimage.morphology import medial_axis as _sk_medial_axis

_EIGHT = np.ones((3, 3), bool)


def _pattern_of(index: int) -> np.ndarray:
    return np.array([bool(index & (1 << k)) for k in range(9)]).reshape(3, 3)


@functools.lru_cache(maxsize=1)
def _tables() -> tuple[np.ndarray, np.ndarray]:
    """The medial-axis deletion table and the cornerness table (as in scikit-image)."""
    centre = (np.arange(512) & (1 << 4)).astype(bool)
    changes = np.array(
        [
            ndi.label(_pattern_of(i), _EIGHT)[1] != ndi.label(_pattern_of(i & ~(1 << 4)), _EIGHT)[1]
            for i in range(512)
        ]
    )
    few = np.array([_pattern_of(i).sum() < 3 for i in range(512)])
    table = np.ascontiguousarray(centre & (changes | few), dtype=np.uint8)
    corner = np.array([9 - _pattern_of(i).sum() for i in range(512)])
    return table, corner


def medial_axis(free: np.ndarray, distance: np.ndarray | None = None) -> np.ndarray:
    """Medial axis of a boolean free mask; same algorithm as skimage's, tables cached.

    Ties in the thinning order are broken by cell index (deterministic) instead of a
    random permutation. ``distance`` (the distance transform of ``free``) may be passed
    in when the caller has it.
    """
    free = np.ascontiguousarray(free, dtype=bool)
    if not _HAVE_LOOP:
        return _sk_medial_axis(free, rng=0)
    if not free.any():
        return free.copy()
    table, corner_table = _tables()
    if distance is None:
        distance = ndi.distance_transform_edt(free)
    corner = _table_lookup(free, corner_table)
    ii, jj = np.nonzero(free)
    result = np.ascontiguousarray(free, np.uint8)
    order = np.lexsort((np.arange(ii.size), corner[ii, jj], distance[ii, jj]))
    _skeletonize_loop(
        result,
        np.ascontiguousarray(ii, np.intp),
        np.ascontiguousarray(jj, np.intp),
        np.ascontiguousarray(order, np.int32),
        table,
    )
    return result.astype(bool)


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


def skeleton_mask(belief: np.ndarray, coarsen: int = 2, esdf_m: np.ndarray | None = None,
                  coarse: np.ndarray | None = None) -> np.ndarray:
    """(H, W) bool medial axis of known free space, computed on a ``coarsen``-times coarser grid.

    Each coarse skeleton cell maps back to one free fine cell of its block (the block's
    free cell with the largest clearance is not needed: any free one lies within one
    coarse cell of the axis).
    """
    free = belief == FREE
    H, W = free.shape
    k = max(1, int(coarsen))
    if k == 1:
        return medial_axis(free)
    coarse_free = (coarse_belief(belief, k) if coarse is None else coarse) == FREE  # free if all its cells are
    Hc, Wc = coarse_free.shape
    dist = None
    if esdf_m is not None:
        # ordering distance for the coarse thinning: the fine clearance at each block's
        # centre cell (in coarse cells); avoids a second distance transform
        rr = np.minimum(np.arange(Hc) * k + k // 2, H - 1)
        cc = np.minimum(np.arange(Wc) * k + k // 2, W - 1)
        dist = np.where(coarse_free, esdf_m[np.ix_(rr, cc)], 0.0)
    axis = medial_axis(coarse_free, dist)
    out = np.zeros((H, W), bool)
    rc, cc = np.nonzero(axis)
    # map to the block centre cell (free, since the whole block is free)
    rr = np.minimum(rc * k + k // 2, H - 1)
    cl = np.minimum(cc * k + k // 2, W - 1)
    out[rr, cl] = True
    return out & free


def skeleton_nodes(
    belief: np.ndarray,
    esdf_m: np.ndarray,
    res_m: float,
    spacing_cells: int,
    min_clearance_m: float = 0.3,
    coarsen: int = 2,
    coarse: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Skeleton node cells (K, 2) and their clearance d (K,) in metres (``coarse``: the ``coarsen``-times
    coarser belief, ``viewpoints.coarse_belief``, when the caller has it).

    Skeleton cells with clearance below ``min_clearance_m`` (the spurs the medial axis
    sends into corners) are dropped before thinning.
    """
    res = float(res_m) * max(1, int(coarsen))
    mask = skeleton_mask(belief, coarsen, esdf_m / res, coarse) & (esdf_m >= min_clearance_m)
    cells, _ = thin_cells(mask, spacing_cells)
    d = esdf_m[cells[:, 0], cells[:, 1]] if cells.size else np.zeros(0, np.float32)
    return cells, d.astype(np.float32)
