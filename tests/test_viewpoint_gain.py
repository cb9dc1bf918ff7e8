"""A viewpoint's gain (paper III-B-1) pinned against rings of known area: which cells it counts and where it stops."""

import math

import numpy as np
import pytest
import torch

import explore_env  # noqa: F401
from explore_env.graph.viewpoints import gain_m2
from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN

torch.set_num_threads(1)


# --------------------------------------------------------------------------- a viewpoint's gain

def ring_belief(inner_m, res=0.1, side_m=24.0, what=UNKNOWN, wall_m=None):
    """A FREE square; cells farther than inner_m from the centre are `what`; optionally an OCCUPIED ring at
    wall_m. Returns (belief, the centre cell)."""
    n = int(side_m / res)
    c = n // 2
    rr, cc = np.mgrid[0:n, 0:n]
    d = np.hypot(rr + 0.5 - (c + 0.5), cc + 0.5 - (c + 0.5)) * res
    b = np.full((n, n), FREE, np.int8)
    b[d > inner_m] = what
    if wall_m is not None:
        b[np.abs(d - wall_m) < 1.5 * res] = OCCUPIED
    return b, np.array([[c, c]])


def test_gain_counts_the_unknown_annulus_inside_the_sensor_range():
    """Unknown beyond 3 m, range 8 m: the unknown area in view is the annulus pi (8^2 - 3^2) = 172.8 m^2."""
    b, cell = ring_belief(3.0)
    g = gain_m2(b, cell, 8.0, 0.1)[0]
    assert g == pytest.approx(math.pi * (64 - 9), rel=0.05)


@pytest.mark.parametrize("inner_m, expected", [(7.5, math.pi * (64 - 56.25)), (8.5, 0.0), (12.0, 0.0)])
def test_gain_stops_at_the_sensor_range(inner_m, expected):
    """Rays run on the 0.2 m coarse grid: the edge of the range is known to one coarse cell, a ring of
    2 pi 8 m x 0.2 m = 10 m^2; unknown wholly beyond the range counts nothing."""
    b, cell = ring_belief(inner_m)
    g = gain_m2(b, cell, 8.0, 0.1)[0]
    assert g == pytest.approx(expected, abs=2 * math.pi * 8.0 * 0.2 if expected else 0.5)


def test_gain_counts_neither_free_nor_occupied_cells_nor_unknown_behind_a_wall():
    free_only, cell = ring_belief(30.0)  # nothing unknown within 8 m
    assert gain_m2(free_only, cell, 8.0, 0.1)[0] == 0.0
    occupied, cell = ring_belief(3.0, what=OCCUPIED)
    assert gain_m2(occupied, cell, 8.0, 0.1)[0] == 0.0
    walled, cell = ring_belief(3.0, wall_m=2.0)  # an occupied ring at 2 m hides the unknown beyond 3 m
    assert gain_m2(walled, cell, 8.0, 0.1)[0] == 0.0
