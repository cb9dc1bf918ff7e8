"""The medial axis of a free mask (paper III-B-1), from scratch and kept between decisions.

In:  ``free`` (H, W) bool and the thinning distance (H, W) (the distance transform of
     ``free``, or the clearance the caller has).
Out: the medial axis, (H, W) bool.

The algorithm is scikit-image's ``skimage.morphology.medial_axis``: an ordered thinning of
the free cells by (distance, cornerness, index). ``medial_axis`` there rebuilds two 512-entry
lookup tables with 1,024 ``ndimage.label`` calls on every call (about half its run time at
370 x 370); here the tables are built once and the same thinning is run with scikit-image's
own compiled loop (its public function is used instead if those internals are missing).
``AxisCache`` redoes the thinning only in a window around what changed (see there).
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit
from scipy import ndimage as ndi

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
def _earlier(d1, k1, f1, d2, k2, f2):
    """Whether key (d1, k1, f1) comes before (d2, k2, f2) in the thinning order (distance, cornerness, index)."""
    if d1 != d2:
        return d1 < d2
    if k1 != k2:
        return k1 < k2
    return f1 < f2


@njit(cache=True, nogil=True)
def _neighbourhood(state, r, c):
    """The 9-bit index of (r, c)'s 3 x 3 neighbourhood in ``state``, bit 4 (the cell itself) set; off the
    grid counts as unset."""
    H, W = state.shape
    idx = 16
    if r > 0:
        if c > 0 and state[r - 1, c - 1]:
            idx += 1
        if state[r - 1, c]:
            idx += 2
        if c < W - 1 and state[r - 1, c + 1]:
            idx += 4
    if c > 0 and state[r, c - 1]:
        idx += 8
    if c < W - 1 and state[r, c + 1]:
        idx += 32
    if r < H - 1:
        if c > 0 and state[r + 1, c - 1]:
            idx += 64
        if state[r + 1, c]:
            idx += 128
        if c < W - 1 and state[r + 1, c + 1]:
            idx += 256
    return idx


@njit(cache=True, nogil=True)
def _corners(free, r0, r1, c0, c1):
    """Cornerness of the cells in rows r0:r1, columns c0:c1: 9 minus the free cells of each one's 3 x 3
    neighbourhood (itself included, off the grid not free), the corner table's value there."""
    H, W = free.shape
    out = np.zeros((r1 - r0, c1 - c0), np.int64)
    for r in range(r0, r1):
        for c in range(c0, c1):
            n = 0
            for rr in range(max(r - 1, 0), min(r + 2, H)):
                for cc in range(max(c - 1, 0), min(c + 2, W)):
                    if free[rr, cc]:
                        n += 1
            out[r - r0, c - c0] = 9 - n
    return out


@njit(cache=True, nogil=True)
def _rethin(free_old, kept_old, dist_old, corner_old, free, dist, corner_win, table, r0, r1, c0, c1, order, cells):
    """The ordered thinning redone inside the window rows r0:r1, columns c0:c1 with every cell outside it
    following the old run: the window's free cells ``cells`` (M, 2) are taken in ``order`` (their new keys),
    and a ring cell (outside, next to the window) that the old run removed disappears at its own turn.
    Returns the window's new result (h, w) uint8 and whether it is exact: every free ring cell must find, at
    its turn, each window neighbour present in the new run exactly when it was in the old one (its own
    decision, and so everything outside, is then the old run's)."""
    H, W = free.shape
    a0, a1, b0, b1 = max(r0 - 1, 0), min(r1 + 1, H), max(c0 - 1, 0), min(c1 + 1, W)
    state = np.zeros((a1 - a0, b1 - b0), np.uint8)  # the window and its ring, in local coordinates
    ring = np.empty((2 * (a1 - a0 + b1 - b0), 2), np.int64)
    nr = 0
    for r in range(a0, a1):
        for c in range(b0, b1):
            inside = r0 <= r < r1 and c0 <= c < c1
            if inside:
                state[r - a0, c - b0] = free[r, c]
            else:
                state[r - a0, c - b0] = free_old[r, c]
                if free_old[r, c]:
                    ring[nr, 0] = r
                    ring[nr, 1] = c
                    nr += 1
    # the ring's removals of the old run, in its order (insertion sort: a ring is short)
    rem = np.empty(nr, np.int64)
    m = 0
    for q in range(nr):
        r, c = ring[q, 0], ring[q, 1]
        if not kept_old[r, c]:
            x = q
            b = m - 1
            while b >= 0:
                y = rem[b]
                if not _earlier(dist_old[r, c], corner_old[r, c], r * W + c, dist_old[ring[y, 0], ring[y, 1]],
                                corner_old[ring[y, 0], ring[y, 1]], ring[y, 0] * W + ring[y, 1]):
                    break
                rem[b + 1] = y
                b -= 1
            rem[b + 1] = x
            m += 1
    j = 0
    for t in range(order.shape[0]):
        k = order[t]
        r, c = cells[k, 0], cells[k, 1]
        d, kc, f = dist[r, c], corner_win[r - r0, c - c0], r * W + c
        while j < m:
            y = rem[j]
            rr, cc = ring[y, 0], ring[y, 1]
            if not _earlier(dist_old[rr, cc], corner_old[rr, cc], rr * W + cc, d, kc, f):
                break
            state[rr - a0, cc - b0] = 0
            j += 1
        state[r - a0, c - b0] = table[_neighbourhood(state, r - a0, c - b0)]
    out = state[r0 - a0:r1 - a0, c0 - b0:c1 - b0].copy()
    for q in range(nr):
        r, c = ring[q, 0], ring[q, 1]
        d, kc, f = dist_old[r, c], corner_old[r, c], r * W + c
        for rr in range(max(r - 1, r0), min(r + 2, r1)):
            for cc in range(max(c - 1, c0), min(c + 2, c1)):
                g = rr * W + cc
                was = free_old[rr, cc] and (kept_old[rr, cc] or not _earlier(dist_old[rr, cc], corner_old[rr, cc],
                                                                             g, d, kc, f))
                now = free[rr, cc] and (out[rr - r0, cc - c0] != 0 or not _earlier(
                    dist[rr, cc], corner_win[rr - r0, cc - c0], g, d, kc, f))
                if was != now:
                    return out, False
    return out, True


class AxisCache:
    """The medial axis (``medial_axis``, with its distance) kept between decisions and thinned again only
    around the cells whose freedom or distance changed.

    The thinning takes the free cells one by one in the order of their keys (distance, cornerness, index) and
    removes a cell when its 3 x 3 neighbourhood at its turn allows, so a cell's fate depends on the cells near
    it only. The cache redoes the thinning inside a window around every changed cell, the cells outside
    following the old run, and checks that each free cell just outside sees, at its turn, the same window
    neighbours as before: then by induction over the order its decision and every decision outside are the
    old run's, and the result equals a thinning of the whole grid bit for bit. A failed check doubles the
    window's margin (up to the whole grid)."""

    def __init__(self):
        self.free = self.kept = self.dist = self.corner = None
        self.last_window_share = 1.0  # share of the grid the last update thinned again (diagnostic)
        self.last_widenings = 0  # how often the last update's check failed and the margin doubled (diagnostic)

    def update(self, free: np.ndarray, distance: np.ndarray) -> np.ndarray:
        """The medial axis (bool) of the free mask ``free`` with thinning distance ``distance``."""
        free = np.ascontiguousarray(free, bool)
        distance = np.ascontiguousarray(distance)
        H, W = free.shape
        if not _HAVE_LOOP or self.free is None or self.free.shape != free.shape or self.dist.dtype != distance.dtype:
            return self._full(free, distance)
        changed = (free != self.free) | (distance != self.dist)
        rows, cols = np.flatnonzero(changed.any(1)), np.flatnonzero(changed.any(0))
        if len(rows) == 0:
            self.last_window_share = 0.0
            return self.kept.copy()
        q0, q1, p0, p1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        table, _ = _tables()
        pad = 2  # at least 1: a ring cell's cornerness must not see a changed cell
        self.last_widenings = 0
        while True:
            r0, r1 = max(q0 - pad, 0), min(q1 + pad, H)
            c0, c1 = max(p0 - pad, 0), min(p1 + pad, W)
            if (r0, r1, c0, c1) == (0, H, 0, W):
                return self._full(free, distance)
            corner = _corners(free, r0, r1, c0, c1)
            ii, jj = np.nonzero(free[r0:r1, c0:c1])
            order = np.lexsort((np.arange(ii.size), corner[ii, jj], distance[r0:r1, c0:c1][ii, jj]))
            cells = np.stack([ii + r0, jj + c0], 1).astype(np.int64)
            out, exact = _rethin(self.free, self.kept, self.dist, self.corner, free, distance, corner, table,
                                 r0, r1, c0, c1, order.astype(np.int64), cells)
            if exact:
                break
            pad *= 2
            self.last_widenings += 1
        self.free[r0:r1, c0:c1] = free[r0:r1, c0:c1]
        self.kept[r0:r1, c0:c1] = out != 0
        self.dist[r0:r1, c0:c1] = distance[r0:r1, c0:c1]
        self.corner[r0:r1, c0:c1] = corner
        self.last_window_share = (r1 - r0) * (c1 - c0) / float(H * W)
        return self.kept.copy()

    def _full(self, free: np.ndarray, distance: np.ndarray) -> np.ndarray:
        H, W = free.shape
        self.free, self.dist = free.copy(), distance.copy()
        self.corner = _corners(free, 0, H, 0, W)
        self.kept = medial_axis(free, distance)
        self.last_window_share = 1.0
        self.last_widenings = 0
        return self.kept.copy()
