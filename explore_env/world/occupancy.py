"""Small operations on occupancy grids ((H, W) bool, True = occupied) that the scene
generators of ``scenes``, ``floorplans``, ``warehouse`` and ``caves`` share."""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def two_cells_thick(occ: np.ndarray) -> np.ndarray:
    """Free every obstacle cell that lies in no 2x2 block of obstacle cells (the odd
    protruding cell of a rasterized disc), so that every obstacle is two cells thick."""
    block = occ[:-1, :-1] & occ[1:, :-1] & occ[:-1, 1:] & occ[1:, 1:]
    covered = np.zeros_like(occ)
    for dr in (0, 1):
        for dc in (0, 1):
            covered[dr:dr + block.shape[0], dc:dc + block.shape[1]] |= block
    return occ & covered


def largest_region(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: the largest 4-connected region of ``mask`` (all False if it is empty)."""
    labels, n = ndimage.label(mask)
    if n <= 1:
        return labels > 0
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(np.argmax(sizes))
