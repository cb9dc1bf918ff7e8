"""Boundary cells of the belief map and their thinning into graph nodes (paper III-B-1).

In:  ``belief`` (H, W) int8 with UNKNOWN / FREE / OCCUPIED.
Out: boolean masks of frontier cells (FREE with a 4-neighbour UNKNOWN) and border cells
     (FREE with a 4-neighbour OCCUPIED); ``thin_cells`` turns a mask into node cells
     (K, 2) int (row, col), at most one per ``spacing_cells`` x ``spacing_cells`` block,
     with the number of mask cells each node stands for.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..world.maps import FREE, OCCUPIED, UNKNOWN


@njit(cache=True, nogil=True)
def _boundaries(belief):
    """Both masks of one pass: FREE cells with a 4-neighbour UNKNOWN, and with one OCCUPIED (off-map does
    not count)."""
    H, W = belief.shape
    front = np.zeros((H, W), np.bool_)
    border = np.zeros((H, W), np.bool_)
    for r in range(H):
        for c in range(W):
            if belief[r, c] != FREE:
                continue
            u = o = False
            if r > 0:
                v = belief[r - 1, c]
                u |= v == UNKNOWN
                o |= v == OCCUPIED
            if r < H - 1:
                v = belief[r + 1, c]
                u |= v == UNKNOWN
                o |= v == OCCUPIED
            if c > 0:
                v = belief[r, c - 1]
                u |= v == UNKNOWN
                o |= v == OCCUPIED
            if c < W - 1:
                v = belief[r, c + 1]
                u |= v == UNKNOWN
                o |= v == OCCUPIED
            front[r, c] = u
            border[r, c] = o
    return front, border


def boundary_masks(belief: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(frontier mask, border mask): FREE cells with a 4-neighbour UNKNOWN, and with one OCCUPIED; one pass."""
    return _boundaries(np.ascontiguousarray(belief))


def frontier_cells(belief: np.ndarray) -> np.ndarray:
    """Free cells with at least one 4-connected UNKNOWN neighbour."""
    return boundary_masks(belief)[0]


def border_cells(belief: np.ndarray) -> np.ndarray:
    """Free cells with at least one 4-connected OCCUPIED neighbour."""
    return boundary_masks(belief)[1]


@njit(cache=True, nogil=True)
def _collect(cnt, br, bc):
    """The blocks with cells, in row-major order: their chosen cells (K, 2) and counts (K,)."""
    k = 0
    for i in range(cnt.shape[0]):
        for j in range(cnt.shape[1]):
            if cnt[i, j] > 0:
                k += 1
    cells = np.empty((k, 2), np.int64)
    weight = np.empty(k, np.int64)
    k = 0
    for i in range(cnt.shape[0]):
        for j in range(cnt.shape[1]):
            if cnt[i, j] > 0:
                cells[k, 0] = br[i, j]
                cells[k, 1] = bc[i, j]
                weight[k] = cnt[i, j]
                k += 1
    return cells, weight


@njit(cache=True, nogil=True)
def _block_arrays(bh, bw):
    """Per-block count, row and column sums, best squared distance, chosen row and column."""
    return (np.zeros((bh, bw), np.int64), np.zeros((bh, bw), np.float64), np.zeros((bh, bw), np.float64),
            np.full((bh, bw), 1e30), np.zeros((bh, bw), np.int64), np.zeros((bh, bw), np.int64))


@njit(cache=True, nogil=True, inline="always")
def _choose(r, c, s, cnt, sr, sc, best, br, bc):
    """Keep mask cell (r, c) as its block's node if it is the closest yet to the block's centroid (strict: the
    first cell in row-major order wins ties)."""
    i = r // s
    j = c // s
    n = cnt[i, j]
    d = (r - sr[i, j] / n) ** 2 + (c - sc[i, j] / n) ** 2
    if d < best[i, j]:
        best[i, j] = d
        br[i, j] = r
        bc[i, j] = c


@njit(cache=True, nogil=True)
def _thin(mask, s):
    H, W = mask.shape
    bh = (H + s - 1) // s
    bw = (W + s - 1) // s
    cnt, sr, sc, best, br, bc = _block_arrays(bh, bw)
    for r in range(H):
        for c in range(W):
            if mask[r, c]:
                cnt[r // s, c // s] += 1
                sr[r // s, c // s] += r
                sc[r // s, c // s] += c
    for r in range(H):
        for c in range(W):
            if mask[r, c]:
                _choose(r, c, s, cnt, sr, sc, best, br, bc)
    return _collect(cnt, br, bc)


@njit(cache=True, nogil=True)
def _thin_list(rows, cols, H, W, s):
    """``_thin`` of the mask whose set cells are (rows, cols), listed in row-major order."""
    bh = (H + s - 1) // s
    bw = (W + s - 1) // s
    cnt, sr, sc, best, br, bc = _block_arrays(bh, bw)
    for q in range(rows.shape[0]):
        r, c = rows[q], cols[q]
        cnt[r // s, c // s] += 1
        sr[r // s, c // s] += r
        sc[r // s, c // s] += c
    for q in range(rows.shape[0]):
        _choose(rows[q], cols[q], s, cnt, sr, sc, best, br, bc)
    return _collect(cnt, br, bc)


def thin_cell_list(cells: np.ndarray, shape, spacing_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """``thin_cells`` of the mask of ``shape`` whose set cells are ``cells`` (K, 2), distinct and listed in
    row-major order (as ``np.argwhere`` lists them): the same result without a pass over the whole grid."""
    cells = np.asarray(cells, np.int64).reshape(-1, 2)
    s = max(1, int(spacing_cells))
    return _thin_list(np.ascontiguousarray(cells[:, 0]), np.ascontiguousarray(cells[:, 1]), int(shape[0]),
                      int(shape[1]), s)


def thin_cells(mask: np.ndarray, spacing_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Thin a cell mask to at most one node per ``spacing_cells``-sized block.

    In each block the chosen cell is the mask cell closest to the block's mask centroid
    (the first in row-major order on ties), so the node lies on the boundary it stands
    for. Returns ``(cells (K, 2) int64, weight (K,) int64)`` where ``weight`` counts the
    mask cells of the block. Order is by block (row-major), hence deterministic.
    """
    s = max(1, int(spacing_cells))
    return _thin(np.ascontiguousarray(mask, dtype=np.bool_), s)


@njit(cache=True, nogil=True)
def _thin_blocks(mask, s, i0, i1, j0, j1, cnt, br, bc):
    """``_thin``'s per-block results (count, chosen row and column) for blocks rows i0:i1, columns j0:j1,
    written into ``cnt``, ``br``, ``bc`` (the same sums in the same order, so the same floats)."""
    H, W = mask.shape
    for i in range(i0, i1):
        for j in range(j0, j1):
            n = 0
            sr = 0.0
            sc = 0.0
            for r in range(i * s, min((i + 1) * s, H)):
                for c in range(j * s, min((j + 1) * s, W)):
                    if mask[r, c]:
                        n += 1
                        sr += r
                        sc += c
            cnt[i, j] = n
            best = 1e30
            for r in range(i * s, min((i + 1) * s, H)):
                for c in range(j * s, min((j + 1) * s, W)):
                    if mask[r, c]:
                        d = (r - sr / n) ** 2 + (c - sc / n) ** 2
                        if d < best:
                            best = d
                            br[i, j] = r
                            bc[i, j] = c


class _Blocks:
    """One mask's ``thin_cells`` result kept block by block."""

    def __init__(self, mask: np.ndarray, s: int):
        H, W = mask.shape
        self.s = s
        bh, bw = (H + s - 1) // s, (W + s - 1) // s
        self.cnt = np.zeros((bh, bw), np.int64)
        self.br = np.zeros((bh, bw), np.int64)
        self.bc = np.zeros((bh, bw), np.int64)
        self.redo(mask, 0, H, 0, W)

    def redo(self, mask, r0, r1, c0, c1):
        s = self.s
        _thin_blocks(mask, s, r0 // s, (r1 + s - 1) // s, c0 // s, (c1 + s - 1) // s, self.cnt, self.br, self.bc)

    def cells(self):
        return _collect(self.cnt, self.br, self.bc)


class BoundaryCache:
    """The frontier and border masks and their thinned node cells kept between decisions, and computed again
    only around the cells that changed: a cell's masks depend on it and its 4 neighbours, and a block's node
    on the mask cells of that block alone, so the masks are redone on the changed cells' bounding box grown
    by one cell and the nodes on the blocks that box touches. The result is the from-scratch one, bit for
    bit (the same per-block sums in the same order)."""

    def __init__(self):
        self.belief = None
        self.last_window_share = 1.0  # share of the grid the last update computed again (diagnostic)

    def update(self, belief: np.ndarray, frontier_spacing: int, border_spacing: int):
        """(frontier mask, border mask, frontier node cells, border node cells) of ``belief``, as
        ``boundary_masks`` and ``thin_cells(frontier)``, ``thin_cells(border & ~frontier)`` give them."""
        belief = np.ascontiguousarray(belief)
        H, W = belief.shape
        fs, bs = max(1, int(frontier_spacing)), max(1, int(border_spacing))
        if self.belief is None or self.belief.shape != belief.shape or (self.fs, self.bs) != (fs, bs):
            self.belief = belief.copy()
            self.fs, self.bs = fs, bs
            self.front, self.border = boundary_masks(belief)
            self.border_only = self.border & ~self.front
            self.fblocks, self.bblocks = _Blocks(self.front, fs), _Blocks(self.border_only, bs)
            self.last_window_share = 1.0
        else:
            changed = belief != self.belief
            rows, cols = np.flatnonzero(changed.any(1)), np.flatnonzero(changed.any(0))
            if len(rows):
                r0, r1 = max(rows[0] - 1, 0), min(rows[-1] + 2, H)
                c0, c1 = max(cols[0] - 1, 0), min(cols[-1] + 2, W)
                a0, a1, b0, b1 = max(r0 - 1, 0), min(r1 + 1, H), max(c0 - 1, 0), min(c1 + 1, W)
                f, b = boundary_masks(belief[a0:a1, b0:b1])  # with a one-cell halo: the same neighbours
                self.front[r0:r1, c0:c1] = f[r0 - a0:r1 - a0, c0 - b0:c1 - b0]
                self.border[r0:r1, c0:c1] = b[r0 - a0:r1 - a0, c0 - b0:c1 - b0]
                self.border_only[r0:r1, c0:c1] = self.border[r0:r1, c0:c1] & ~self.front[r0:r1, c0:c1]
                self.fblocks.redo(self.front, r0, r1, c0, c1)
                self.bblocks.redo(self.border_only, r0, r1, c0, c1)
                self.belief[r0:r1, c0:c1] = belief[r0:r1, c0:c1]
                self.last_window_share = (r1 - r0) * (c1 - c0) / float(H * W)
            else:
                self.last_window_share = 0.0
        fcells, _ = self.fblocks.cells()
        bcells, _ = self.bblocks.cells()
        return self.front.copy(), self.border.copy(), fcells, bcells
