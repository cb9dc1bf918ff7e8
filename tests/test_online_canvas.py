"""The online explorer's canvas and memory against references written out here: the canvas grown on each of its
four sides by what the map overflows plus the margin (the low sides rounded out to whole periods of the graph's
block grids), every known cell of every map found again at its world position; ``reset`` leaving nothing of the
run before (a fresh explorer's decision, exactly); the candidates as world points on free cells of the grid the
explorer was given; and the scan points' input checks."""

import math

import numpy as np
import pytest

from explore_env.graph.hetgraph import GraphParams, lattice_cells
from explore_env.robot.online import OnlineExplorer
from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN

RES = 0.2
MARGIN_M = 2.0
M = int(round(MARGIN_M / RES))  # the margin in cells
P = lattice_cells(GraphParams(), RES)  # 60 cells: the low sides grow in whole periods of the block grids


def room(h=30, w=40):
    g = np.zeros((h, w), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    g[1:-1, 30:-1] = -1  # a frontier to go to
    return g


def pad(g, left=0, right=0, down=0, up=0):
    """The same world in a larger grid: ``down`` rows added at row 0 (the origin's side), ``left`` columns at col 0."""
    big = np.full((g.shape[0] + down + up, g.shape[1] + left + right), -1, np.int8)
    big[down:down + g.shape[0], left:left + g.shape[1]] = g
    return big


def cells_found_at_their_world_positions(ex, grid, origin):
    """Every cell of ``grid`` (origin yaw 0) looked up at its centre's world position in the explorer's canvas."""
    h, w = grid.shape
    rr, cc = np.mgrid[0:h, 0:w]
    world = np.stack([origin[0] + (cc.ravel() + 0.5) * RES, origin[1] + (rr.ravel() + 0.5) * RES], 1)
    canvas = ex.to_canvas(world)
    r, c = np.floor(canvas[:, 1] / RES).astype(int), np.floor(canvas[:, 0] / RES).astype(int)
    assert r.min() >= 0 and c.min() >= 0 and r.max() < ex.belief.shape[0] and c.max() < ex.belief.shape[1]
    want = np.where(grid.ravel() < 0, UNKNOWN, np.where(grid.ravel() >= 65, OCCUPIED, FREE))
    np.testing.assert_array_equal(ex.belief[r, c], want)


@pytest.mark.parametrize("side", ["left", "right", "down", "up"])
def test_the_canvas_grows_on_the_side_the_map_overflows_by_the_overflow_and_the_margin(side):
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0, canvas_margin_m=MARGIN_M)
    g = room()
    pose = (3.0, 3.0)
    ex.update(g, RES, (0.0, 0.0), pose)
    H, W = ex.belief.shape
    corner = ex.corner.copy()
    k = 7  # cells the new map overflows by
    big = pad(g, **{side: k})
    origin = (-k * RES if side == "left" else 0.0, -k * RES if side == "down" else 0.0)
    ex.update(big, RES, origin, pose)
    assert ex.canvas_regrowths == 1
    low = -(-(k + M) // P) * P  # the overflow plus the margin, rounded up to whole periods
    grow_rows = {"down": low, "up": k + M}.get(side, 0)
    grow_cols = {"left": low, "right": k + M}.get(side, 0)
    assert ex.belief.shape == (H + grow_rows, W + grow_cols)
    # the corner moves only when a low side grows, by what it grew
    np.testing.assert_allclose(ex.corner, corner - RES * np.array([grow_cols if side == "left" else 0,
                                                                   grow_rows if side == "down" else 0]))
    cells_found_at_their_world_positions(ex, big, origin)
    np.testing.assert_allclose(ex.to_world(ex.pos), pose)  # the robot did not move
    before = ex.belief.shape
    ex.update(g, RES, (0.0, 0.0), pose)  # the first map again: inside the grown canvas, nothing grows
    assert ex.belief.shape == before and ex.canvas_regrowths == 1
    cells_found_at_their_world_positions(ex, g, (0.0, 0.0))


def test_a_map_overflowing_two_sides_at_once_grows_both():
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0, canvas_margin_m=MARGIN_M)
    g = room()
    ex.update(g, RES, (0.0, 0.0), (3.0, 3.0))
    big = pad(g, left=3, up=4)
    ex.update(big, RES, (-3 * RES, 0.0), (3.0, 3.0))
    assert ex.belief.shape == (30 + 4 + M, 40 + P) and ex.canvas_regrowths == 1
    cells_found_at_their_world_positions(ex, big, (-3 * RES, 0.0))


def test_after_reset_a_decision_is_a_fresh_explorers_exactly():
    a = OnlineExplorer("fael", sensor_range_m=5.0, canvas_margin_m=MARGIN_M)
    g = room()
    for p in ((3.0, 3.0), (4.0, 3.5)):  # a run on one map: a route, scanned places, the planner's memory
        a.update(g, RES, (0.0, 0.0), p)
    a.update(pad(g, left=5), RES, (-1.0, 0.0), (4.0, 3.5))  # a grown canvas too
    a.reset()
    assert (a.res_m, a.belief, a.graph, a.mask, a.pos, a.decisions, a.canvas_regrowths) == \
        (None, None, None, None, None, 0, 0)
    assert a.yaw == 0.0 and not a.corner.any() and len(a.candidates_world()) == 0
    other = np.rot90(room(40, 30)).copy()  # another map, another frame, another yaw
    origin, pose = (5.0, -3.0, 0.4), (5.0 + 1.5 * math.cos(0.4) - 1.5 * math.sin(0.4),
                                      -3.0 + 1.5 * math.sin(0.4) + 1.5 * math.cos(0.4))
    ga = a.update(other, RES, origin, pose)
    gb = OnlineExplorer("fael", sensor_range_m=5.0, canvas_margin_m=MARGIN_M).update(other, RES, origin, pose)
    assert (ga.x, ga.y, ga.node) == (gb.x, gb.y, gb.node) and np.array_equal(ga.route, gb.route)
    assert a.belief.shape == other.shape and a.decisions == 1


def test_the_candidates_are_the_valid_goals_in_the_world_on_free_cells_of_the_given_grid():
    ex = OnlineExplorer("fael", sensor_range_m=5.0)
    assert ex.candidates_world().shape == (0, 2)  # before any map
    g = room()
    yaw, o = 0.6, np.array([2.0, -1.0])
    local = np.array([3.0, 3.0])
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    goal = ex.update(g, RES, (*o, yaw), tuple(o + R @ local))
    cand = ex.candidates_world()
    valid = np.flatnonzero(ex.mask)
    assert len(cand) == len(valid[valid != ex.graph.robot]) > 0
    grid_xy = (cand - o) @ R  # back into the grid's own frame, by hand
    rows, cols = np.floor(grid_xy[:, 1] / RES).astype(int), np.floor(grid_xy[:, 0] / RES).astype(int)
    assert (g[rows, cols] == 0).all()
    assert np.min(np.hypot(*(cand - [goal.x, goal.y]).T)) < 1e-9  # the goal is one of them
    rx, ry = o + R @ local
    assert np.min(np.hypot(cand[:, 0] - rx, cand[:, 1] - ry)) > 0  # the robot's own node is not offered
    blocked = ex.update(g, RES, (*o, yaw), tuple(o + R @ local), blacklist=[(x, y, 0.05) for x, y in cand])
    assert blocked.blocked and ex.candidates_world().shape == (0, 2)


@pytest.mark.parametrize("points, ok", [
    ([(1.0, 2.0), (3.0, 3.0)], True), (np.array([1.0, 2.0, 3.0, 3.0]), True), ([], True),
    ([(1.0, math.inf)], False), ([1.0, 2.0, 3.0], False), ("here", False),
])
def test_scan_points_are_any_list_of_finite_pairs(points, ok):
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0)
    g = room()
    if ok:
        ex.update(g, RES, (0.0, 0.0), (3.0, 3.0), scan_points=points)
        marked = ex.scanned_from
        for x, y in np.asarray(points, float).reshape(-1, 2):
            assert marked[int(y / RES), int(x / RES)]
        assert marked.sum() == 0 or len(points)  # nothing but the given points: an empty list marks nothing
    else:
        with pytest.raises(ValueError, match="scan_points must be"):
            ex.update(g, RES, (0.0, 0.0), (3.0, 3.0), scan_points=points)


def test_a_second_regrowth_counts_two_and_the_planner_is_told_each_move_of_the_frame():
    ex = OnlineExplorer("fael", sensor_range_m=5.0, canvas_margin_m=MARGIN_M)
    g = room()
    ex.update(g, RES, (0.0, 0.0), (3.0, 3.0))
    handed, shift = [], ex.planner.shift
    ex.planner.shift = lambda dxy: (handed.append(np.asarray(dxy, float).copy()), shift(dxy))  # the planner's memory
    ex.update(pad(g, left=3), RES, (-3 * RES, 0.0), (3.0, 3.0))
    ex.update(pad(g, left=3, down=4), RES, (-3 * RES, -4 * RES), (3.0, 3.0))
    assert ex.canvas_regrowths == 2
    np.testing.assert_allclose(handed, [[P * RES, 0.0], [0.0, P * RES]])  # each move of the frame, in metres


def test_the_path_from_the_last_pose_is_marked_where_it_lies_in_a_grown_canvas():
    """Without scan points, the straight path from the previous pose to this one is marked as scanned from, every
    sense_every_m; the previous pose must move with the canvas when it grows under it."""
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0, canvas_margin_m=MARGIN_M)
    g = room()
    a, b = np.array([1.5, 3.0]), np.array([4.5, 3.0])
    ex.update(g, RES, (0.0, 0.0), tuple(a))
    big = pad(g, left=3)
    ex.update(big, RES, (-3 * RES, 0.0), tuple(b))
    assert ex.canvas_regrowths == 1
    for t in np.linspace(0.0, 1.0, 7):  # points along the path, in the world, found in the canvas
        p = ex.to_canvas(a + t * (b - a))
        assert ex.scanned_from[int(p[1] / RES), int(p[0] / RES)], t
    far = ex.to_canvas(np.array([1.5, 0.6]))  # 2.4 m off the path: never scanned from
    assert not ex.scanned_from[int(far[1] / RES), int(far[0] / RES)]


def kept_reference(route, pos, goal):
    """_kept_route by brute force: the route's point nearest ``pos`` (each segment sampled finely; the first of equal
    distances), None when farther than 1 m or when what is left is of no length; else ``pos`` then every vertex after
    that segment."""
    route = np.asarray(route, float)
    if len(route) < 2:
        return None
    best = None
    for i in range(len(route) - 1):
        t = np.linspace(0.0, 1.0, 20001)[:, None]
        pts = route[i] + t * (route[i + 1] - route[i])
        d = np.hypot(*(pts - pos).T)
        j = int(np.argmin(d))
        if best is None or d[j] < best[0] - 1e-6:
            best = (d[j], i)
    if best[0] > 1.0:
        return None
    rest = np.concatenate([np.asarray(pos, float)[None], route[best[1] + 1:]])
    length = np.hypot(*np.diff(rest, axis=0).T).sum()
    return None if length <= 1e-9 else (goal, rest)


@pytest.mark.parametrize("route, pos", [
    ([(0.0, 0.0), (4.0, 0.0)], (1.0, 0.5)),                           # two points: kept
    ([(0.0, 0.0), (4.0, 0.0)], (1.0, 0.0)),                           # on it
    ([(0.0, 0.0), (2.0, 0.0), (2.0, 3.0), (5.0, 3.0)], (2.4, 2.0)),  # nearest the second of three segments
    ([(0.0, 0.0), (2.0, 0.0), (2.0, 3.0), (5.0, 3.0)], (4.0, 3.9)),  # the last segment, 0.9 m off
    ([(0.0, 0.0), (2.0, 0.0), (2.0, 3.0), (5.0, 3.0)], (3.0, 4.5)),  # 1.5 m off: planned afresh
    ([(0.0, 0.0), (3.0, 0.0)], (1.5, 1.0)),                           # exactly 1 m off: still kept
    ([(0.0, 0.0), (3.0, 0.0)], (1.5, 1.9)),                           # 1.9 m off: afresh
    ([(0.0, 0.0), (3.0, 0.0)], (3.0, 0.0)),                           # at the goal: nothing left
    ([(0.0, 0.0), (3.0, 0.0)], (-0.5, 0.0)),                          # before its start: the whole route
    ([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)], (1.0, 1.0)),               # at the goal of a bent route
    ([(0.0, 0.0)], (0.0, 0.0)),                                       # one point: nothing to keep
    ([(0.0, 0.0), (0.6, 0.0), (0.6, 0.6)], (0.5, 0.05)),             # legs under 1 m: the first, 0.05 m off
    ([(0.0, 0.0), (3.0, 0.0)], (2.5, 0.0)),                           # half a metre left: still kept
    ([(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)], (2.0, 0.0)),               # on a vertex: a leg of no length, then 2 m
    ([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)], (1.0, -0.3)),              # behind the second leg's start: the first's end
])
def test_the_kept_route_is_the_rest_of_the_route_from_its_nearest_point(route, pos):
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0)
    goal = np.asarray(route[-1], float)
    ex._route, ex.pos = (goal, np.asarray(route, float)), np.asarray(pos, float)
    got, want = ex._kept_route(), kept_reference(route, np.asarray(pos, float), goal)
    if want is None:
        assert got is None
    else:
        assert got is not None and np.array_equal(got[0], want[0])
        np.testing.assert_allclose(got[1], want[1], atol=1e-9)


def test_places_scanned_before_a_regrowth_stay_scanned_and_the_canvas_stays_int8():
    ex = OnlineExplorer("nearest_frontier", sensor_range_m=3.0, canvas_margin_m=MARGIN_M)
    g = room()
    ex.update(g, RES, (0.0, 0.0), (1.5, 3.0))
    ex.update(pad(g, left=3), RES, (-3 * RES, 0.0), (5.5, 3.0))  # 4 m away: beyond the LiDAR, the pose alone
    assert ex.canvas_regrowths == 1 and ex.belief.dtype == np.int8
    for xy in ((1.5, 3.0), (5.5, 3.0)):
        p = ex.to_canvas(np.array(xy))
        assert ex.scanned_from[int(p[1] / RES), int(p[0] / RES)], xy
    mid = ex.to_canvas(np.array([3.5, 3.0]))
    assert not ex.scanned_from[int(mid[1] / RES), int(mid[0] / RES)]  # the jump itself was not scanned from


@pytest.mark.parametrize("k", [55, 51])
def test_a_low_side_overflow_near_a_period_grows_by_two_periods_with_the_margin(k):
    """Overflow plus margin past one period: two periods (the margin is not lost to the rounding)."""
    for side in ("left", "down"):
        ex = OnlineExplorer("nearest_frontier", sensor_range_m=5.0, canvas_margin_m=MARGIN_M)
        g = room()
        ex.update(g, RES, (0.0, 0.0), (3.0, 3.0))
        big = pad(g, **{side: k})
        ex.update(big, RES, (-k * RES if side == "left" else 0.0, -k * RES if side == "down" else 0.0), (3.0, 3.0))
        grown = np.subtract(ex.belief.shape, g.shape)
        assert tuple(grown) == ((2 * P, 0) if side == "down" else (0, 2 * P)), side


def test_after_done_or_blocked_the_next_decision_plans_afresh_and_both_report_snap_and_time():
    ex = OnlineExplorer("fael", sensor_range_m=5.0)
    known = room()
    known[1:-1, 30:-1] = 0  # every cell known: nothing left
    done = ex.update(known, RES, (0.0, 0.0), (0.19, 3.05))  # on the wall cell next to free space: snapped
    assert done.done and done.pose_snapped and done.decision_s > 0 and ex._route is None
    goal = ex.update(room(), RES, (0.0, 0.0), (3.0, 3.0))  # unknown again: a goal, from no remembered route
    assert not goal.done and not goal.blocked and len(goal.route) >= 2
    cand = ex.candidates_world()
    blocked = ex.update(room(), RES, (0.0, 0.0), (0.19, 3.05), blacklist=[(x, y, 0.05) for x, y in cand])
    assert blocked.blocked and not blocked.done and blocked.pose_snapped and blocked.decision_s > 0
    assert ex._route is None
    again = ex.update(room(), RES, (0.0, 0.0), (3.0, 3.0))
    assert not again.done and not again.blocked


@pytest.mark.parametrize("yaw", [0.0, 0.6])
def test_no_goal_is_offered_where_the_robot_already_scanned_from(yaw):
    """Places scanned from show nothing new (a static world), so no candidate lies within ``visited_m`` of a scan
    point, to a cell: checked in the world frame against the scan points themselves. Here the scans ran along the
    frontier's edge, where the nearest standing cells (0.3 m from them) would otherwise be the viewpoints."""
    g = room()
    o = np.array([2.0, -1.0])
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    local = np.array([[5.4, y] for y in np.arange(0.3, 5.8, 0.25)])  # in the grid's frame, 0.6 m from the frontier
    pts = o + local @ R.T
    ex = OnlineExplorer("fael", sensor_range_m=5.0)
    goal = ex.update(g, RES, (*o, yaw), tuple(o + R @ [3.0, 3.0]), scan_points=pts)
    cand = ex.candidates_world()
    assert not goal.done and len(cand) > 0
    d = np.hypot(cand[:, None, 0] - pts[None, :, 0], cand[:, None, 1] - pts[None, :, 1]).min(1)
    assert d.min() >= GraphParams().visited_m - RES / 2 - 1e-9, d
