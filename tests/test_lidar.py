"""LiDAR: the ray caster against a brute-force line-of-sight check on hand-drawn grids."""

import numpy as np
import pytest
from scipy import ndimage as ndi

from explore_env.world.grid import segment_is_free
from explore_env.world.lidar import num_rays, scan
from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN


def clear_line(truth, x0, y0, px, py, target, samples_per_cell):
    """True when the segment (x0, y0) -> (px, py), sampled finely, crosses no occupied cell
    other than the ``target`` cell (row, col) it ends in."""
    d = np.hypot(px - x0, py - y0)
    ts = np.linspace(0, 1, max(2, int(d * samples_per_cell)), endpoint=False)
    xs, ys = x0 + ts * (px - x0), y0 + ts * (py - y0)
    cells = set(zip(ys.astype(int), xs.astype(int))) - {target}
    return not any(truth[a, b] for a, b in cells)


def brute_visible(truth, x0, y0, range_cells, sub=5):
    """(H, W) bool: some sample point of the cell is seen from (x0, y0) along a straight
    segment (sampled finely) that crosses no occupied cell before reaching it."""
    H, W = truth.shape
    vis = np.zeros((H, W), bool)
    offs = (np.arange(sub) + 0.5) / sub
    for r in range(H):
        for c in range(W):
            pts = [(c + ox, r + oy) for oy in offs for ox in offs]
            vis[r, c] = any(np.hypot(px - x0, py - y0) <= range_cells and clear_line(truth, x0, y0, px, py, (r, c), 20)
                            for px, py in pts)
    return vis


def centre_visible(truth, x0, y0, range_cells):
    """Cells whose centre is seen along the centre-to-centre segment (sampled finely)."""
    H, W = truth.shape
    vis = np.zeros((H, W), bool)
    for r in range(H):
        for c in range(W):
            px, py = c + 0.5, r + 0.5
            vis[r, c] = np.hypot(px - x0, py - y0) <= range_cells and clear_line(truth, x0, y0, px, py, (r, c), 50)
    return vis


def room(h=21, w=21):
    t = np.zeros((h, w), bool)
    t[0], t[-1], t[:, 0], t[:, -1] = True, True, True, True
    return t


def test_open_room_sees_everything_in_range_and_nothing_beyond():
    t = room(41, 41)
    b = np.zeros(t.shape, np.int8)
    scan(t, b, (20.5 * 0.1, 20.5 * 0.1), range_m=1.2, res_m=0.1)  # 12 cells
    rr, cc = np.mgrid[:41, :41]
    d = np.hypot(cc + 0.5 - 20.5, rr + 0.5 - 20.5)
    assert (b[d <= 11.0] == FREE).all()
    assert (b[d > 13.5] == UNKNOWN).all()


def test_rays_stop_at_the_first_occupied_cell():
    t = room()
    t[5:16, 12] = True  # a wall east of the sensor
    b = np.zeros(t.shape, np.int8)
    scan(t, b, (6.5, 10.5), range_m=30, res_m=1.0)
    assert (b[6:15, 12] == OCCUPIED).all()
    assert (b[7:14, 13:20] == UNKNOWN).all()  # the shadow behind it


def test_one_cell_diagonal_wall_is_never_passed():
    t = np.zeros((30, 30), bool)
    for i in range(30):
        t[i, i] = True  # a one-cell thick diagonal wall
    b = np.zeros(t.shape, np.int8)
    scan(t, b, (5.5, 20.5), range_m=60, res_m=1.0)  # sensor above the diagonal (row > col)
    rr, cc = np.mgrid[:30, :30]
    below = cc > rr
    assert not (b[below] != UNKNOWN).any()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scan_agrees_with_brute_force_line_of_sight(seed):
    rng = np.random.default_rng(seed)
    t = room(23, 23)
    for _ in range(8):
        r, c = rng.integers(2, 20, 2)
        t[r : r + rng.integers(1, 4), c : c + rng.integers(1, 4)] = True
    t[11, 11] = False
    b = np.zeros(t.shape, np.int8)
    scan(t, b, (11.5, 11.5), range_m=9.0, res_m=1.0)
    seen = b != UNKNOWN
    # every seen cell has a point with a clear line of sight within range (+1 cell), up to
    # grazing rays through an exact obstacle corner (the seen cell then touches one)
    loose = brute_visible(t, 11.5, 11.5, 10.0)
    grazing = ndi.binary_dilation(loose, np.ones((3, 3), bool))
    assert not (seen & ~grazing).any()
    assert (seen & ~loose).sum() <= 2
    # nearly every cell whose centre is clearly visible well within range is seen
    strict = centre_visible(t, 11.5, 11.5, 8.0)
    assert (seen & strict).sum() >= 0.98 * strict.sum()


def test_enough_rays_to_hit_every_cell_at_full_range():
    R = 200
    n = num_rays(R)
    assert 2 * np.pi * R / n <= 0.7 + 1e-9
    t = np.zeros((2 * R + 10, 2 * R + 10), bool)
    b = np.zeros(t.shape, np.int8)
    c0 = R + 5.5
    scan(t, b, (c0, c0), range_m=R, res_m=1.0)
    rr, cc = np.mgrid[: t.shape[0], : t.shape[1]]
    d = np.hypot(cc + 0.5 - c0, rr + 0.5 - c0)
    ring = (d > R - 1.5) & (d <= R - 0.75)
    assert (b[ring] == FREE).all()


def test_segment_check_blocks_diagonal_squeeze_and_unknown():
    b = np.full((5, 5), FREE, np.int8)
    b[1, 2] = OCCUPIED
    b[2, 1] = OCCUPIED
    # from the centre of (1,1) to the centre of (2,2): passes the exact corner between two walls
    assert not segment_is_free(b, 1.5, 1.5, 2.5, 2.5)
    b2 = np.full((5, 5), FREE, np.int8)
    assert segment_is_free(b2, 0.5, 0.5, 4.5, 3.5)
    b2[2, 2] = UNKNOWN
    assert not segment_is_free(b2, 0.5, 2.5, 4.5, 2.5)
