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
def _free_next_to(belief, value):
    """(H, W) bool: FREE cells with a 4-neighbour equal to ``value`` (off-map does not count)."""
    H, W = belief.shape
    out = np.zeros((H, W), np.bool_)
    for r in range(H):
        for c in range(W):
            if belief[r, c] != FREE:
                continue
            if (r > 0 and belief[r - 1, c] == value) or (r < H - 1 and belief[r + 1, c] == value) or \
               (c > 0 and belief[r, c - 1] == value) or (c < W - 1 and belief[r, c + 1] == value):
                out[r, c] = True
    return out


def frontier_cells(belief: np.ndarray) -> np.ndarray:
    """Free cells with at least one 4-connected UNKNOWN neighbour."""
    return _free_next_to(np.ascontiguousarray(belief), UNKNOWN)


def border_cells(belief: np.ndarray) -> np.ndarray:
    """Free cells with at least one 4-connected OCCUPIED neighbour."""
    return _free_next_to(np.ascontiguousarray(belief), OCCUPIED)


def thin_cells(mask: np.ndarray, spacing_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Thin a cell mask to at most one node per ``spacing_cells``-sized block.

    In each block the chosen cell is the mask cell closest to the block's mask centroid,
    so the node lies on the boundary it stands for. Returns ``(cells (K, 2) int64,
    weight (K,) int64)`` where ``weight`` counts the mask cells of the block. Order is by
    block (row-major), hence deterministic.
    """
    s = max(1, int(spacing_cells))
    r, c = np.nonzero(mask)
    if r.size == 0:
        return np.zeros((0, 2), np.int64), np.zeros((0,), np.int64)
    nbc = mask.shape[1] // s + 1
    key = (r // s) * nbc + (c // s)
    uniq, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    mr = np.bincount(inv, weights=r) / counts
    mc = np.bincount(inv, weights=c) / counts
    d2 = (r - mr[inv]) ** 2 + (c - mc[inv]) ** 2
    order = np.lexsort((d2, inv))  # by block, then by distance to the centroid
    first = np.ones(order.size, bool)
    first[1:] = inv[order][1:] != inv[order][:-1]
    pick = order[first]
    cells = np.stack([r[pick], c[pick]], 1).astype(np.int64)
    return cells, counts.astype(np.int64)
