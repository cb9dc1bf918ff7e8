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

from .maps import FREE, OCCUPIED, UNKNOWN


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
def _thin(mask, s):
    H, W = mask.shape
    bh = (H + s - 1) // s
    bw = (W + s - 1) // s
    cnt = np.zeros((bh, bw), np.int64)
    sr = np.zeros((bh, bw), np.float64)
    sc = np.zeros((bh, bw), np.float64)
    for r in range(H):
        for c in range(W):
            if mask[r, c]:
                cnt[r // s, c // s] += 1
                sr[r // s, c // s] += r
                sc[r // s, c // s] += c
    best = np.full((bh, bw), 1e30)
    br = np.zeros((bh, bw), np.int64)
    bc = np.zeros((bh, bw), np.int64)
    for r in range(H):
        for c in range(W):
            if mask[r, c]:
                i = r // s
                j = c // s
                n = cnt[i, j]
                d = (r - sr[i, j] / n) ** 2 + (c - sc[i, j] / n) ** 2
                if d < best[i, j]:  # strict: the first cell (row-major) wins ties
                    best[i, j] = d
                    br[i, j] = r
                    bc[i, j] = c
    k = 0
    for i in range(bh):
        for j in range(bw):
            if cnt[i, j] > 0:
                k += 1
    cells = np.empty((k, 2), np.int64)
    weight = np.empty(k, np.int64)
    k = 0
    for i in range(bh):
        for j in range(bw):
            if cnt[i, j] > 0:
                cells[k, 0] = br[i, j]
                cells[k, 1] = bc[i, j]
                weight[k] = cnt[i, j]
                k += 1
    return cells, weight


def thin_cells(mask: np.ndarray, spacing_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Thin a cell mask to at most one node per ``spacing_cells``-sized block.

    In each block the chosen cell is the mask cell closest to the block's mask centroid
    (the first in row-major order on ties), so the node lies on the boundary it stands
    for. Returns ``(cells (K, 2) int64, weight (K,) int64)`` where ``weight`` counts the
    mask cells of the block. Order is by block (row-major), hence deterministic.
    """
    s = max(1, int(spacing_cells))
    return _thin(np.ascontiguousarray(mask, dtype=np.bool_), s)
