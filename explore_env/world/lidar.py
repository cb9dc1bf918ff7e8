"""2D grid LiDAR: cast rays from the robot into the true map and write what they see
into the belief grid.

In:  ``truth`` (H, W) bool occupied grid, ``belief`` (H, W) int8 (UNKNOWN/FREE/OCCUPIED,
     updated in place), the sensor position in map-frame metres, the range in metres.
Out: the number of cells that became known.

Each ray is traversed with a 4-connected grid walk (Amanatides & Woo), so it visits every
cell it crosses and can never slip between the two cells of a one-cell diagonal wall. A
ray stops at the first occupied cell (which it marks OCCUPIED) or at the range limit; the
cells before it are marked FREE. Rays are spaced so that neighbouring rays are at most
0.7 cells apart at the range limit, so every cell at full range is crossed by a ray.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .grid import axis_step
from .maps import FREE, OCCUPIED, UNKNOWN


def num_rays(range_cells: float) -> int:
    """Rays per 360-degree scan so that adjacent rays are <= 0.7 cells apart at range."""
    return max(64, int(math.ceil(2.0 * math.pi * range_cells / 0.7)))


@njit(cache=True, nogil=True)
def _scan(truth, belief, x0, y0, range_cells, n_rays):
    H, W = truth.shape
    newly = 0
    ci0 = int(math.floor(x0))
    ri0 = int(math.floor(y0))
    if ri0 < 0 or ri0 >= H or ci0 < 0 or ci0 >= W:
        return 0
    for k in range(n_rays):
        ang = 2.0 * math.pi * (k + 0.5) / n_rays
        dx = math.cos(ang)
        dy = math.sin(ang)
        cx = ci0
        cy = ri0
        sx, tdx, tmx = axis_step(x0, cx, dx)
        sy, tdy, tmy = axis_step(y0, cy, dy)
        t = 0.0
        while True:
            if truth[cy, cx]:
                if belief[cy, cx] != OCCUPIED:
                    if belief[cy, cx] == UNKNOWN:
                        newly += 1
                    belief[cy, cx] = OCCUPIED
                break
            if belief[cy, cx] == UNKNOWN:
                belief[cy, cx] = FREE
                newly += 1
            # step to the next cell the ray enters
            if tmx < tmy:
                t = tmx
                tmx += tdx
                cx += sx
            else:
                t = tmy
                tmy += tdy
                cy += sy
            if t > range_cells:
                break
            if cx < 0 or cx >= W or cy < 0 or cy >= H:
                break
    return newly


def scan(truth: np.ndarray, belief: np.ndarray, xy_m, range_m: float, res_m: float) -> int:
    """One 360-degree scan from ``xy_m`` (map-frame metres); updates ``belief`` in place.

    Returns the number of cells that changed from UNKNOWN to known.
    """
    x = float(xy_m[0]) / res_m
    y = float(xy_m[1]) / res_m
    range_cells = float(range_m) / res_m
    return int(_scan(truth, belief, x, y, range_cells, num_rays(range_cells)))
