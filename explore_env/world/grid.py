"""The grid primitives every stage shares: the grid walk (Amanatides & Woo) and a segment's freedom on it, the
belief on a coarser grid, the unique rows of a cell list, the robot's and walls' sizes, and metres to cells.

Grid convention (``explore_env.world.maps``): cell ``(r, c)`` spans ``x in [c, c + 1) * res_m``,
``y in [r, r + 1) * res_m``; cells are UNKNOWN, FREE or OCCUPIED (``explore_env.world.maps`` re-exports the codes).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .specs import ROBOT

UNKNOWN, FREE, OCCUPIED = 0, 1, 2  # the belief's cell codes (_coarse ranks them by x ^ 1)

ROBOT_RADIUS_M = ROBOT.robot_radius_m  # the robot's radius (its home: specs): where it fits, unless a caller says so
WALL_M = 0.4  # the generated scenes' outer border and partition walls

# Metres to cells: one rule for each kind of conversion, used everywhere. A position's cell is its floor. A length
# the grid must hold at least (a wall, a gap, a window that must reach as far) takes the fewest cells that span it;
# a length it must not exceed, the most cells within it; a spacing or size with no side to err on, the nearest
# whole number of cells. The hair keeps float rounding of lengths that are whole numbers of cells (0.6 m at
# 0.2 m/cell is 2.9999999999999996 cells) from adding or losing a cell.
HAIR_CELLS = 1e-9


def cell_index(x_m: float, res_m: float) -> int:
    """The index of the cell that holds coordinate ``x_m`` (metres from the grid's origin)."""
    return int(math.floor(x_m / res_m))


def cells_at_least(length_m: float, res_m: float) -> int:
    """The fewest whole cells that span ``length_m``."""
    return int(math.ceil(length_m / res_m - HAIR_CELLS))


def cells_at_most(length_m: float, res_m: float) -> int:
    """The most whole cells within ``length_m``."""
    return int(math.floor(length_m / res_m + HAIR_CELLS))


def cells_nearest(length_m: float, res_m: float) -> int:
    """``length_m`` as the nearest whole number of cells (halves to even, as Python's round)."""
    return int(round(length_m / res_m))


@njit(cache=True, nogil=True, inline="always")
def axis_step(p0, cell, d):
    """One axis of the 4-connected grid walk (Amanatides & Woo) from coordinate ``p0`` in
    cell ``cell`` along direction component ``d``: (step, parameter per cell, parameter to
    the first cell boundary); (0, 1e30, 1e30) when the ray is parallel to the axis."""
    if d > 0:
        td = 1.0 / d
        return 1, td, (cell + 1.0 - p0) * td
    if d < 0:
        td = -1.0 / d
        return -1, td, (p0 - cell) * td
    return 0, 1e30, 1e30


@njit(cache=True, nogil=True)
def segment_is_free(belief, x0, y0, x1, y1):
    """True when every cell a segment (cell units, continuous) crosses is FREE.

    The same 4-connected walk as the rays; at an exact corner crossing both side cells
    are checked, so a segment never squeezes between two diagonal obstacle cells.
    """
    H, W = belief.shape
    cx = int(math.floor(x0))
    cy = int(math.floor(y0))
    ex = int(math.floor(x1))
    ey = int(math.floor(y1))
    if cx < 0 or cx >= W or cy < 0 or cy >= H or ex < 0 or ex >= W or ey < 0 or ey >= H:
        return False
    dx = x1 - x0
    dy = y1 - y0
    sx, tdx, tmx = axis_step(x0, cx, dx)
    sy, tdy, tmy = axis_step(y0, cy, dy)
    n = abs(ex - cx) + abs(ey - cy)
    for _ in range(n + 1):
        if belief[cy, cx] != FREE:
            return False
        if cx == ex and cy == ey:
            return True
        if abs(tmx - tmy) < 1e-12:
            # exact corner: both side cells must be free too
            if belief[cy, cx + sx] != FREE or belief[cy + sy, cx] != FREE:
                return False
            tmx += tdx
            tmy += tdy
            cx += sx
            cy += sy
        elif tmx < tmy:
            tmx += tdx
            cx += sx
        else:
            tmy += tdy
            cy += sy
        if cx < 0 or cx >= W or cy < 0 or cy >= H:
            return False
    return belief[ey, ex] == FREE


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


def unique_rows(pos: np.ndarray):
    """``np.unique(pos, axis=0, return_index=True, return_inverse=True)`` for an (N, 2) array, the same
    three arrays (rows sorted by x then y; the first occurrence's index; each row's unique index), by one
    stable lexsort instead of numpy's sort of structured rows (about 8x faster at 2,000 rows)."""
    order = np.lexsort((pos[:, 1], pos[:, 0]))
    sp = pos[order]
    new = np.ones(len(pos), bool)
    new[1:] = (sp[1:, 0] != sp[:-1, 0]) | (sp[1:, 1] != sp[:-1, 1])
    group = np.cumsum(new) - 1
    inv = np.empty(len(pos), np.int64)
    inv[order] = group
    return sp[new], order[new], inv
