"""The oracle of Table I (explore_env.planners.oracle) against references that do not share its code: the path
sampler and the cell centres in closed form; the scan bit sets and the tour's coverage recounted with a fresh
scan over the true reachable cells; the drive's cut checked as the first sample that reaches the goal; the tour's
legs walked cell by cell; the candidate lattice counted by hand on an empty room."""

import math

import numpy as np
import pytest

from explore_env.graph.reach import true_reach
from explore_env.planners import oracle
from explore_env.world.grid import ROBOT_RADIUS_M, UNKNOWN
from explore_env.world.lidar import scan
from explore_env.world.motion import points_at, polyline_cum

RES = 0.2


def room(h=40, w=40):
    """Walls on the border, free inside."""
    t = np.zeros((h, w), bool)
    t[0, :] = t[-1, :] = t[:, 0] = t[:, -1] = True
    return t


def rooms_with_a_door():
    """Two 7.6 m x 7.6 m rooms side by side, a wall between them with a 1.6 m door."""
    t = room(40, 80)
    t[:, 40] = True
    t[16:24, 40] = False
    return t


def seen_count(truth, reach, points):
    """Reachable cells a fresh scan from each point sees, counted from scratch."""
    belief = np.full(truth.shape, UNKNOWN, np.int8)
    for p in points:
        scan(truth, belief, p, 4.0, RES)
    return int(np.count_nonzero((belief != UNKNOWN) & reach))


def test_along_samples_every_step_and_ends_at_the_end():
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]])
    got = oracle._along(path, 2.0)
    np.testing.assert_allclose(got, [[2, 0], [3, 1], [3, 3], [3, 4]])
    np.testing.assert_allclose(oracle._along(path, 7.0), [[3, 4]])  # a step of the whole length: the end only
    np.testing.assert_allclose(oracle._along(path, 10.0), [[3, 4]])
    np.testing.assert_allclose(oracle._along(np.array([[1.0, 2.0], [1.0, 2.0]]), 0.5), [[1, 2]])  # no length


def test_true_map_cell_centres_and_its_reachable_cells():
    truth = rooms_with_a_door()
    tm = oracle._TrueMap(truth, (3.0, 4.1), RES, 4.0)
    assert tm.start_rc == (20, 15)
    np.testing.assert_allclose(tm.xy([[0, 0], [20, 15], [3, 7]]), [[0.1, 0.1], [3.1, 4.1], [1.5, 0.7]])
    want = true_reach(truth, (20, 15), RES, ROBOT_RADIUS_M)
    assert np.array_equal(tm.reach, want) and tm.n_reach == int(want.sum())
    assert np.array_equal(tm.move, ~truth)  # one free region: both rooms
    assert tm.count(np.packbits(np.ones(13, bool))) == 13 and tm.count(np.packbits(np.zeros(13, bool))) == 0


@pytest.mark.parametrize("points", [[(3.0, 4.1)], [(3.0, 4.1), (12.0, 4.0)], [(7.7, 4.0)]])
def test_scan_bit_sets_count_the_reachable_cells_a_fresh_scan_sees(points):
    truth = rooms_with_a_door()
    tm = oracle._TrueMap(truth, (3.0, 4.1), RES, 4.0)
    bits = tm.seen(np.array(points))
    assert tm.count(bits) == seen_count(truth, tm.reach, points)
    seen = np.unpackbits(bits)[: tm.n_reach].astype(bool)  # the bits are the reachable cells in row-major order
    belief = np.full(truth.shape, UNKNOWN, np.int8)
    for p in points:
        scan(truth, belief, p, 4.0, RES)
    assert np.array_equal(seen, (belief != UNKNOWN)[tm.reach])


def test_a_leg_runs_from_cell_to_cell_through_free_space_no_longer_than_the_grid_path():
    from scipy.sparse.csgraph import dijkstra

    truth = rooms_with_a_door()
    tm = oracle._TrueMap(truth, (3.0, 4.1), RES, 4.0)
    a, b = int(tm.index[5, 5]), int(tm.index[5, 70])
    d, pred = dijkstra(tm.grid, directed=False, indices=a, return_predecessors=True)
    leg = tm.leg(pred, a, b)
    np.testing.assert_allclose(leg[0], tm.xy([5, 5]))
    np.testing.assert_allclose(leg[-1], tm.xy([5, 70]))
    length = polyline_cum(leg)[-1]
    straight = float(np.linalg.norm(leg[-1] - leg[0]))
    assert straight < length <= d[b] + 1e-9  # bent through the door, and string-pulled
    for p, q in zip(leg[:-1], leg[1:]):
        for f in np.linspace(0, 1, 200):
            x, y = p + f * (q - p)
            assert not truth[int(y / RES), int(x / RES)]


@pytest.mark.parametrize("goal, every", [(0.3, 0.5), (0.6, 0.5), (0.6, 1.3), (0.99, 0.5), (1.0, 0.5)])
def test_the_drive_is_cut_at_the_first_sample_that_reaches_the_goal(goal, every):
    truth = room(14, 150)  # a 30 m corridor
    start = np.array([1.0, 1.4])
    reach = true_reach(truth, (7, 5), RES, ROBOT_RADIUS_M)
    path = np.array([[1.0, 1.4], [15.0, 1.4], [29.0, 1.4]])
    belief = np.full(truth.shape, UNKNOWN, np.int8)
    scan(truth, belief, start, 4.0, RES)
    cut, length, cov = oracle._drive_until_covered(truth, reach, belief, path, RES, 4.0, goal, every)
    total = polyline_cum(path)[-1]
    samples = np.append(np.arange(every, total, every), total)
    n = int(reach.sum())

    def coverage(upto):  # a fresh drive: the start's scan, then every sample up to `upto`
        pts = [start] + list(points_at(path, polyline_cum(path), samples[samples <= upto + 1e-9]))
        return seen_count(truth, reach, pts) / n

    if coverage(total) < goal:  # never reached: the whole path
        assert length == total and np.array_equal(cut, path) and cov == pytest.approx(coverage(total))
        return
    assert np.isclose(samples, length).any()  # on a sample
    assert coverage(length) >= goal > coverage(length - every)  # the first that reaches it
    assert cov == pytest.approx(coverage(length))
    assert polyline_cum(cut)[-1] == pytest.approx(length)
    np.testing.assert_allclose(cut[-1], points_at(path, polyline_cum(path), np.array([length]))[0])


@pytest.mark.parametrize("goal", [0.95, 1.0])
def test_a_drive_that_starts_covered_does_not_move(goal):
    truth = room(14, 30)
    reach = true_reach(truth, (7, 5), RES, ROBOT_RADIUS_M)
    belief = np.full(truth.shape, UNKNOWN, np.int8)
    scan(truth, belief, (3.0, 1.4), 4.0, RES)
    assert np.count_nonzero(belief[reach] != UNKNOWN) == reach.sum()  # the start's scan sees it all: exactly 1.0
    path = np.array([[3.0, 1.4], [5.0, 1.4]])
    cut, length, cov = oracle._drive_until_covered(truth, reach, belief, path, RES, 4.0, goal, 0.5)
    assert length == 0.0 and np.array_equal(cut, path[:1]) and cov == 1.0


def test_a_drive_of_one_metre_is_driven():
    truth = room(14, 150)  # a 30 m corridor: a metre's scans see far from all of it
    reach = true_reach(truth, (7, 5), RES, ROBOT_RADIUS_M)
    belief = np.full(truth.shape, UNKNOWN, np.int8)
    scan(truth, belief, (1.0, 1.4), 4.0, RES)
    path = np.array([[1.0, 1.4], [2.0, 1.4]])  # exactly 1 m
    cut, length, cov = oracle._drive_until_covered(truth, reach, belief, path, RES, 4.0, 0.95, 0.5)
    assert length == 1.0 and np.array_equal(cut, path) and cov < 0.95
    assert cov == pytest.approx(seen_count(truth, reach, [(1.0, 1.4), (1.5, 1.4), (2.0, 1.4)]) / reach.sum())


def test_the_candidate_lattice_of_an_empty_room_counted_by_hand():
    # 40 x 40 cells, walls on the border: lattice rows and columns 5, 15, 25, 35 (spacing 2 m = 10 cells, offset
    # 5); every one has at least 0.4 m of clearance (the nearest wall is 4 cells off, (4 - 0.5) 0.2 = 0.7 m)
    o = oracle.oracle_tour(room(), (1.1, 1.1), RES, 2.0, coverage_goal=0.5)
    assert o.n_candidates == 16
    # a clearance of 0.8 m drops row and column 35 (4 cells from the far wall: 0.7 m; row 5 is 5 cells from the
    # near one: 0.9 m), leaving 3 x 3
    assert oracle.oracle_tour(room(), (1.1, 1.1), RES, 2.0, coverage_goal=0.5, min_clearance_m=0.8).n_candidates == 9
    assert oracle.oracle_tour(room(), (1.1, 1.1), RES, 2.0, coverage_goal=0.5, spacing_m=4.0).n_candidates == 4


def drive_coverage(truth, start_xy, path, every):
    """A fresh drive along the tour's path: the start's scan, then one every `every` m and at the end."""
    reach = true_reach(truth, (int(start_xy[1] / RES), int(start_xy[0] / RES)), RES, ROBOT_RADIUS_M)
    cum = polyline_cum(path)
    pts = [np.asarray(start_xy)]
    if cum[-1] > 0:
        pts += list(points_at(path, cum, np.append(np.arange(every, cum[-1], every), cum[-1])))
    return seen_count(truth, reach, pts) / int(reach.sum())


@pytest.mark.parametrize("goal", [0.5, 0.95])
def test_the_tour_reaches_its_goal_as_a_fresh_drive_counts_it_and_stays_in_free_space(goal):
    truth, start = rooms_with_a_door(), (2.0, 2.0)
    o = oracle.oracle_tour(truth, start, RES, 4.0, coverage_goal=goal)
    np.testing.assert_allclose(o.path_xy[0], start)
    np.testing.assert_allclose(o.stops_xy[0], start)
    assert o.length_m == pytest.approx(polyline_cum(o.path_xy)[-1])
    fresh = drive_coverage(truth, start, o.path_xy, 0.5)  # ROBOT.sense_every_m
    assert fresh >= goal and o.coverage == pytest.approx(fresh)
    # cut where the goal is first reached: the drive one sample shorter falls short of it
    cum = polyline_cum(o.path_xy)
    if o.length_m > 0.5:
        end = o.length_m - 0.5
        shorter = np.concatenate([o.path_xy[cum < end], points_at(o.path_xy, cum, np.array([end]))])
        assert drive_coverage(truth, start, shorter, 0.5) < goal
    for p, q in zip(o.path_xy[:-1], o.path_xy[1:]):
        for f in np.linspace(0, 1, 100):
            x, y = p + f * (q - p)
            assert not truth[int(y / RES), int(x / RES)]
    # each stop is a lattice candidate's cell centre (odd multiples of 1 m at this spacing)
    for x, y in o.stops_xy[1:]:
        assert math.isclose((x - 0.1) % 2.0, 1.0, abs_tol=1e-9) and math.isclose((y - 0.1) % 2.0, 1.0, abs_tol=1e-9)


def test_the_second_room_needs_a_tour_through_the_door_and_a_start_that_sees_enough_needs_none():
    truth = rooms_with_a_door()
    o = oracle.oracle_tour(truth, (2.0, 4.0), RES, 4.0, coverage_goal=0.9)
    assert o.path_xy[:, 0].max() > 8.1  # through the door into the right room
    assert len(o.stops_xy) >= 2
    small = room(12, 12)  # 2.4 m square: the start's scan sees it all
    s = oracle.oracle_tour(small, (1.1, 1.1), RES, 4.0)
    assert s.length_m == 0.0 and len(s.stops_xy) == 1 and s.coverage >= 0.95 and len(s.path_xy) == 1


def test_a_larger_coverage_goal_never_gives_a_shorter_cut_of_the_same_drive():
    truth = rooms_with_a_door()
    reach = true_reach(truth, (10, 10), RES, ROBOT_RADIUS_M)
    path = np.array([[2.1, 2.1], [14.0, 2.1], [14.0, 6.0], [2.1, 6.0]])
    lengths = []
    for goal in (0.2, 0.4, 0.6, 0.8):
        belief = np.full(truth.shape, UNKNOWN, np.int8)
        scan(truth, belief, path[0], 4.0, RES)
        lengths.append(oracle._drive_until_covered(truth, reach, belief, path, RES, 4.0, goal, 0.5)[1])
    assert lengths == sorted(lengths) and lengths[0] < lengths[-1]


def corridor():
    """30 m x 2.4 m, walls around: free cells x in [0.2, 29.8], y in [0.2, 2.6]."""
    return room(14, 150)


@pytest.mark.parametrize("goal, stop_x", [(0.5, 17.1), (0.95, 25.1)])
def test_a_corridor_needs_one_stop_and_is_cut_where_the_scans_reach_the_goal(goal, stop_x):
    """Closed form: the scans along the drive see up to 4 m ahead, so the goal is first met after s metres with
    1 + s + r = 0.2 + goal x 29.6 (r a little under 4 m: the scan disc's reach at the corridor's edge rows); the
    greedy cover ends in one stop, the first lattice one whose scan reaches that far, the others pruned."""
    kw = {} if goal == 0.95 else dict(coverage_goal=goal)  # 0.95: the default
    o = oracle.oracle_tour(corridor(), (1.0, 1.4), RES, 4.0, **kw)
    assert len(o.stops_xy) == 2 and o.stops_xy[1] == pytest.approx([stop_x, 1.1])
    assert o.n_candidates == 15  # x = 1.1, 3.1, ..., 29.1 on row 5 (y = 1.1): rows 15 and up are walls
    s = 0.2 + goal * 29.6 - 1.0 - 4.0
    assert s <= o.length_m <= s + 0.5 + 0.25 and o.length_m % 0.5 == pytest.approx(0.0, abs=1e-9)
    assert o.coverage >= goal


def test_a_t_junction_needs_a_stop_in_each_arm():
    t = np.ones((100, 150), bool)
    t[1:13, 1:149] = False  # a corridor along x, 2.4 m wide
    t[13:99, 70:82] = False  # a branch up from its middle, 17 m long
    o = oracle.oracle_tour(t, (1.0, 1.4), RES, 4.0)
    assert len(o.stops_xy) == 3
    arms = sorted("branch" if y > 2.6 else "corridor" for _, y in o.stops_xy[1:])
    assert arms == ["branch", "corridor"]
    far = [x for x, y in o.stops_xy[1:] if y <= 2.6][0]
    assert far > 16.4  # the corridor's stop lies beyond the branch: the start's side is seen on the way
    assert o.coverage >= 0.95 and drive_coverage(t, (1.0, 1.4), o.path_xy, 0.5) == pytest.approx(o.coverage)


def test_the_lattice_at_one_cell_and_at_the_exact_clearance():
    small = room(12, 12)  # free rows and columns 1..10
    # every cell with clearance >= 0.4 m: (edt - 0.5) 0.2 >= 0.4, so 3 cells or more from the wall: 3..8, 6 x 6
    assert oracle.oracle_tour(small, (1.1, 1.1), RES, 1.0, spacing_m=0.2).n_candidates == 36
    exact = (4 - 0.5) * RES  # row and column 35 of a 40-cell room: exactly this clearance, kept
    assert oracle.oracle_tour(room(), (1.1, 1.1), RES, 2.0, coverage_goal=0.5, min_clearance_m=exact).n_candidates == 16


def test_outside_the_map_counts_as_an_obstacle_for_clearance():
    open_map = np.zeros((38, 38), bool)  # no walls: the map's edge bounds the robot
    # lattice rows 5, 15, 25, 35; row 35 is 3 cells from the edge: (3 - 0.5) 0.2 = 0.5 m < 0.8
    assert oracle.oracle_tour(open_map, (1.1, 1.1), RES, 2.0, coverage_goal=0.3,
                              min_clearance_m=0.8).n_candidates == 9


def test_a_map_with_no_candidate_gives_the_start_alone():
    t = np.ones((3, 60), bool)
    t[1, 1:59] = False  # a one-cell corridor: no cell has 0.4 m of clearance
    o = oracle.oracle_tour(t, (1.1, 0.3), RES, 4.0)
    assert o.n_candidates == 0 and len(o.stops_xy) == 1 and o.length_m == 0.0
    np.testing.assert_allclose(o.path_xy, [[1.1, 0.3]])
