"""The oracle's rules one at a time, each against a reference that does not share its code: the cheapest insertion
and the prune recomputed from whole tour lengths by brute force, and the replanned oracle's decision rules (hold,
reached, seen, the goal on the way) in a straight corridor, where every geodesic between two cells of its centre
row is a whole number of quarter metres, so the rules' boundaries can be hit exactly."""

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from explore_env.planners import oracle
from explore_env.world.lidar import scan
from explore_env.world.maps import FREE, UNKNOWN
from explore_env.world.motion import points_at, polyline_cum

RES = 0.25  # a quarter metre: sums of cell steps are exact in binary
ROW = 4  # the corridor's centre row


# --------------------------------------------------------------------------- tours by brute force

def open_length(tour, D):
    """The length of an open tour (stop ids, the start -1 first) under a full matrix ``D`` (start last)."""
    return float(sum(D[a][b] for a, b in zip(tour[:-1], tour[1:])))


def random_metric(rng, n):
    """Manhattan distances between random lattice points: a metric in whole metres (exact sums); the start last."""
    p = rng.integers(0, 6, size=(n + 1, 2))
    D = np.abs(p[:, None, :] - p[None, :, :]).sum(-1).astype(np.float64)
    return {k: D[k] for k in range(n)} | {-1: D[n]}, D


@pytest.mark.parametrize("trial", range(40))
def test_cheapest_insertion_is_the_least_added_length_over_every_place(trial):
    rng = np.random.default_rng(trial)
    n = int(rng.integers(1, 7))
    dist, D = random_metric(rng, n)
    Dd = {a: {b: D[a][b] for b in range(-1, n)} for a in range(-1, n)}
    stops = list(rng.permutation(n)[: int(rng.integers(0, n))])
    tour = [-1] + [int(s) for s in stops]
    ins, at = oracle.cheapest_insertion(dist, tour)
    base = open_length(tour, Dd)
    for k in range(n):
        places = [len(tour)] + list(range(1, len(tour)))  # the end first, then front to back: the tie order
        added = [open_length(tour[:p] + [k] + tour[p:], Dd) - base for p in places]
        best = int(np.argmin(added))  # the first of equal ones
        assert ins[k] == added[best]
        assert at[k] == places[best]


def test_cheapest_insertion_between_two_stops_counts_both_legs_less_the_one_replaced():
    # start S=-1 at 0, stop 0 at 10 on a line; candidate 1 at 5 goes between them for nothing, candidate 2 at 12
    # is cheapest at the end (2 m), candidate 3 at -1 at the front (2 m: 1 + 11 - 10), and the stop itself adds
    # nothing at the end (a tie with its place before itself, which the end wins)
    x = {-1: 0.0, 0: 10.0, 1: 5.0, 2: 12.0, 3: -1.0}
    dist = {a: np.array([abs(x[a] - x[b]) for b in (0, 1, 2, 3, -1)]) for a in x}
    ins, at = oracle.cheapest_insertion(dist, [-1, 0])
    assert ins.tolist() == [0.0, 0.0, 2.0, 2.0]
    assert at.tolist() == [2, 1, 2, 1]
    ins, at = oracle.cheapest_insertion(dist, [-1])  # no stop yet: each goes at the end, from the start
    assert ins.tolist() == [10.0, 5.0, 12.0, 1.0] and at.tolist() == [1, 1, 1, 1]


def reference_prune(tour, D, enough):
    while len(tour) > 1:
        base = open_length(tour, D)
        saved = [(base - open_length(tour[:q] + tour[q + 1:], D), q) for q in range(1, len(tour))]
        for _, q in sorted(saved, key=lambda sq: (-sq[0], sq[1])):  # the largest saving first, ties in tour order
            trial = tour[:q] + tour[q + 1:]
            if enough(trial):
                tour = trial
                break
        else:
            return tour
    return tour


@pytest.mark.parametrize("trial", range(40))
def test_the_prune_drops_the_stop_that_saves_most_while_the_rest_is_enough(trial):
    rng = np.random.default_rng(100 + trial)
    n = int(rng.integers(1, 7))
    dist, D = random_metric(rng, n)
    Dd = {a: {b: D[a][b] for b in range(-1, n)} for a in range(-1, n)}
    sets = [set(rng.choice(8, size=int(rng.integers(1, 5)), replace=False).tolist()) for _ in range(n)]
    need = int(rng.integers(1, 8))
    tour = [-1] + [int(s) for s in rng.permutation(n)]

    def enough(trial_tour):
        return len(set().union(*[sets[k] for k in trial_tour[1:]])) >= need

    got = oracle.prune_stops(list(tour), dist, enough)
    assert got == reference_prune(list(tour), Dd, enough)
    if enough(got):  # no stop of what is left may go: each one is needed
        assert all(not enough(got[:q] + got[q + 1:]) for q in range(1, len(got)))


def test_the_prune_keeps_a_tour_of_the_start_alone_and_one_stop_that_is_needed():
    dist = {-1: np.array([3.0, 0.0]), 0: np.array([0.0, 3.0])}
    assert oracle.prune_stops([-1], dist, lambda t: True) == [-1]
    assert oracle.prune_stops([-1, 0], dist, lambda t: len(t) > 1) == [-1, 0]
    assert oracle.prune_stops([-1, 0], dist, lambda t: True) == [-1]


# --------------------------------------------------------------------------- the corridor

def corridor(cols=50):
    """A corridor five cells wide (rows 2-6, 1.25 m) along x; the lattice's candidates lie on its centre row at
    columns 4, 12, 20, ... (every 2 m)."""
    t = np.ones((9, cols), bool)
    t[2:7, 1:cols - 1] = False
    return t


def xy(col, row=ROW):
    return np.array([(col + 0.5) * RES, (row + 0.5) * RES])


def stand_in(t, pos, node_cols, graph_dist, belief=None, coverage_goal=0.95, node_rows=None):
    """The parts of the env the replanned oracle reads: the true map, the robot's place, the belief, the graph's
    node positions and path lengths from the robot."""
    rows = [ROW] * len(node_cols) if node_rows is None else node_rows
    return SimpleNamespace(
        truth=t, res_m=RES, sensor_range_m=2.0, coverage_goal=coverage_goal, pos=np.asarray(pos, np.float64),
        belief=np.full(t.shape, UNKNOWN, np.int8) if belief is None else belief,
        graph=SimpleNamespace(pos=np.array([xy(c, r) for c, r in zip(node_cols, rows)]),
                              dist=np.asarray(graph_dist, np.float64)))


def holding(planner, env, stop, gain0=0):
    """``planner`` reset on ``env`` at its start, then holding candidate ``stop`` as if it had chosen it."""
    planner.reset(env)
    planner.stop, planner._gain0 = stop, gain0
    planner._stop_d = planner.cover.metres_from(int(planner.cover.cand_nodes[stop]))[0]
    return planner


def test_the_corridors_candidates_and_geodesics_are_as_drawn():
    t = corridor()
    cover = oracle.OracleCover(t, xy(2), RES, 2.0, min_clearance_m=0.1)
    assert cover.cand.tolist() == [[ROW, c] for c in (4, 12, 20, 28, 36, 44)]
    d = cover.metres_from(int(cover.cand_nodes[5]))[0]
    for c in range(1, 49):
        assert d[cover.node_of(xy(c))] == abs(c - 44) * RES  # straight along the centre row, exact


def test_each_decision_heads_for_the_candidate_nearest_the_stop_of_those_on_the_way():
    """The goal rule against brute force: of the candidates whose graph path plus the true map's geodesic on to
    the held stop is within ``slack_m`` of the least such sum (the bound included), the one nearest the stop;
    ties: the shorter graph path, then the lower node id. Geodesics on the centre row are exact, and graph path
    lengths and slacks whole quarter metres, so sums land on the bound exactly."""
    t = corridor()
    rng = np.random.default_rng(7)
    hit_bound = 0
    for _ in range(150):
        n = int(rng.integers(2, 9))
        cols = rng.integers(3, 48, size=n)
        gdist = rng.integers(1, 30, size=n) * RES
        slack = float(rng.integers(0, 9)) * RES
        planner = oracle.ReplannedOracle(reach_m=0.5, slack_m=slack)
        env = stand_in(t, xy(2), cols, gdist)  # the robot at column 2, 10.5 m from the stop at column 44
        holding(planner, env, 5)
        cand = rng.permutation(n)
        a = planner.choose(env, None, cand)
        d_stop = np.abs(cols - 44) * RES
        via = gdist + d_stop
        on_way = [j for j in range(n) if via[j] <= via.min() + slack]
        hit_bound += any(via[j] == via.min() + slack for j in on_way) and slack > 0
        assert a == min(on_way, key=lambda j: (d_stop[j], gdist[j], j))
        assert planner.stop == 5 and planner.replans == 0  # held: neither reached nor seen
    assert hit_bound > 10  # the bound itself was tested


def test_a_stop_within_reach_m_is_reached_banned_and_replaced_by_one_new_tour():
    t = corridor()
    env = stand_in(t, xy(2), [10, 40, 45], [0.5, 9.0, 11.0])
    planner = holding(oracle.ReplannedOracle(reach_m=1.5), env, 5)
    env.pos = xy(38)  # 6 cells, exactly 1.5 m from the stop at column 44
    planner.choose(env, None, np.array([0, 1, 2]))
    assert 5 in planner.banned and planner.stop != 5 and planner.replans == 1
    planner = holding(oracle.ReplannedOracle(reach_m=1.5), env, 5)
    env.pos = xy(37)  # 1.75 m: not within reach, and column 40 and 45 are nearer the stop than the robot
    assert planner.choose(env, None, np.array([0, 1, 2])) == 2 and planner.stop == 5 and not planner.banned


def test_a_stop_no_candidate_is_nearer_than_the_robot_counts_as_reached():
    t = corridor()
    env = stand_in(t, xy(37), [10, 30, 37], [5.0, 2.0, 1.0])  # the nearest candidate to the stop: as near as the robot
    planner = holding(oracle.ReplannedOracle(reach_m=0.5), env, 5)
    planner.choose(env, None, np.array([0, 1, 2]))
    assert 5 in planner.banned and planner.replans == 1
    env = stand_in(t, xy(37), [10, 30, 38], [5.0, 2.0, 1.0])  # one a cell nearer: held
    planner = holding(oracle.ReplannedOracle(reach_m=0.5), env, 5)
    assert planner.choose(env, None, np.array([0, 1, 2])) == 2 and planner.stop == 5 and planner.replans == 0


def fresh_left(t, stop_col, belief, reach):
    """Reachable cells not yet known that one scan from the stop sees on the true map, counted afresh."""
    seen = np.full(t.shape, UNKNOWN, np.int8)
    scan(t, seen, xy(stop_col), 2.0, RES)
    return int(np.count_nonzero((seen != UNKNOWN) & (belief == UNKNOWN) & reach))


def test_what_a_held_stop_still_adds_is_a_fresh_scans_count():
    t = corridor()
    env = stand_in(t, xy(2), [10], [1.0])
    planner = holding(oracle.ReplannedOracle(), env, 4)
    rng = np.random.default_rng(3)
    for _ in range(5):
        belief = np.where(rng.random(t.shape) < 0.5, FREE, UNKNOWN).astype(np.int8)
        bits = planner.cover.bits(belief != UNKNOWN)
        assert planner._left(bits) == fresh_left(t, 36, belief, planner.cover.tm.reach) > 0


@pytest.mark.parametrize("extra, let_go", [(0, False), (1, True)])
def test_a_held_stop_is_let_go_when_it_adds_less_than_keep_frac_of_what_it_did(extra, let_go):
    """Seen: a held stop goes when what it adds falls strictly below ``keep_frac`` of what it added when chosen."""
    t = corridor()
    env = stand_in(t, xy(2), [10, 30], [1.0, 6.0])
    planner = oracle.ReplannedOracle(keep_frac=0.25)
    planner.reset(env)
    left = fresh_left(t, 44, env.belief, planner.cover.tm.reach)
    holding(planner, env, 5, gain0=4 * left + extra)  # left == 0.25 gain0: kept; a cell more: let go
    planner.choose(env, None, np.array([0, 1]))
    assert (planner.replans == 1) == let_go and not planner.banned


def test_a_held_stop_that_added_one_cell_goes_once_that_cell_is_seen():
    t = corridor()
    belief = np.where(t, 2, FREE).astype(np.int8)  # everything known: the stop adds nothing now
    env = stand_in(t, xy(2), [10, 30], [1.0, 6.0], belief=belief)
    planner = holding(oracle.ReplannedOracle(keep_frac=0.25), env, 5, gain0=1)
    a = planner.choose(env, None, np.array([1, 0]))
    assert planner.replans == 1 and planner.stop is None  # let go; nothing left to plan for
    assert a == 0  # with no tour left, the candidate with the shortest graph path
    planner = holding(oracle.ReplannedOracle(keep_frac=0.25), env, 5, gain0=0)  # chosen for its legs: kept
    assert planner.choose(env, None, np.array([1, 0])) == 1 and planner.stop == 5 and planner.replans == 0


def test_with_no_tour_left_the_goal_is_the_shortest_graph_path_ties_to_the_lower_node():
    t = corridor()
    belief = np.where(t, 2, FREE).astype(np.int8)
    env = stand_in(t, xy(2), [10, 20, 30, 40], [2.0, 1.0, 1.0, 3.0], belief=belief)
    planner = oracle.ReplannedOracle()
    planner.reset(env)
    assert planner.choose(env, None, np.array([3, 2, 1, 0])) == 1
    assert planner.stop is None and planner.replans == 1
    planner.reset(env)
    assert planner.replans == 0 and planner.stop is None and not planner.banned


def test_a_tour_of_one_stop_is_driven_to_not_dropped():
    """The one cell left unseen (column 48's centre) is seen only from the last candidate (column 44): the tour
    has that one stop, and the goal is the candidate nearest it, not the one with the shortest graph path."""
    t = corridor()
    belief = np.where(t, 2, FREE).astype(np.int8)
    belief[ROW, 48] = UNKNOWN
    env = stand_in(t, xy(2), [5, 46], [0.5, 11.0], belief=belief, coverage_goal=1.0)
    planner = oracle.ReplannedOracle()
    planner.reset(env)
    assert planner.cover.tour(xy(2), belief != UNKNOWN).stop_ids.tolist() == [5]
    assert planner.choose(env, None, np.array([0, 1])) == 1 and planner.stop == 5 and planner.replans == 1


def test_the_tour_sees_the_last_unseen_cell_from_the_only_stop_that_sees_it():
    """Greedy to the last cell: one reachable cell left, seen by one candidate alone (it adds exactly one cell)."""
    t = corridor()
    known = ~t
    known[ROW, 48] = False
    cover = oracle.OracleCover(t, xy(2), RES, 2.0, coverage_goal=1.0, min_clearance_m=0.1)
    o = cover.tour(xy(2), known)
    assert o.stop_ids.tolist() == [5] and o.coverage == 1.0


def test_a_replan_after_reaching_bans_the_stop_and_plans_over_what_is_known():
    """Known: everything but the corridor's far end, which only the last candidate sees. Reached there, the
    stop is banned, and the new tour, over what the belief leaves unseen without it, has no stop: the goal
    is then the shortest graph path. Planned without the ban, or over nothing known, it would have one."""
    t = corridor()
    belief = np.where(t, 2, FREE).astype(np.int8)
    belief[2:7, 47:49] = UNKNOWN
    env = stand_in(t, xy(2), [10, 44], [0.5, 5.0], belief=belief, coverage_goal=1.0)
    planner = holding(oracle.ReplannedOracle(reach_m=1.5), env, 5)
    env.pos = xy(38)  # 1.5 m from the stop: reached
    assert planner.choose(env, None, np.array([0, 1])) == 0
    assert planner.banned == {5} and planner.stop is None and planner.replans == 1


def test_a_lattice_of_one_candidate_reached_leaves_the_shortest_graph_path():
    t = corridor(cols=15)  # one candidate, at column 4 (column 12 is too near the wall)
    env = stand_in(t, xy(10), [2, 7], [1.0, 0.5])  # 1.5 m from it, seeing all but column 1
    planner = oracle.ReplannedOracle()
    planner.reset(env)
    assert len(planner.cover.cand) == 1
    assert planner.choose(env, None, np.array([0, 1])) == 1  # its stop reached at once, and banned
    assert planner.banned == {0} and planner.replans == 2 and planner.stop is None


def test_the_grid_node_zero_counts_for_the_robot_and_for_a_candidate():
    """Node 0 is the first cell the robot may drive on (row 2, column 1): a robot there is 0.96 m from the stop at
    column 4, within reach; a candidate there is the one nearest that stop."""
    t = corridor()
    env = stand_in(t, xy(1, 2), [12], [2.0])
    planner = holding(oracle.ReplannedOracle(reach_m=1.5), env, 0)
    assert planner.cover.node_of(env.pos) == 0
    planner.choose(env, None, np.array([0]))
    assert 0 in planner.banned
    # the candidate on node 0 (0.96 m from the stop) against one 2 m from it
    env = stand_in(t, xy(30), [1, 12], [5.0, 2.0], node_rows=[2, ROW])
    planner = holding(oracle.ReplannedOracle(reach_m=0.5), env, 0)
    assert planner.choose(env, None, np.array([0, 1])) == 0
    # and against one 0.75 m from it (row 4, column 1): node 0's own geodesic, not its neighbour's (0.71 m)
    env = stand_in(t, xy(30), [1, 1], [5.0, 5.0], node_rows=[2, ROW])
    planner = holding(oracle.ReplannedOracle(reach_m=0.5), env, 0)
    assert planner.choose(env, None, np.array([0, 1])) == 1


def test_a_robot_off_the_drivable_cells_never_counts_as_within_reach():
    """The robot's cell a wall (no grid node): it is reached only if no candidate is nearer the stop, never by
    reach_m (the last grid node, 1.21 m from the stop at column 44, stands in for nothing)."""
    t = corridor()
    env = stand_in(t, xy(2), [40, 46], [3.0, 4.0])
    planner = holding(oracle.ReplannedOracle(reach_m=1.5), env, 5)
    env.pos = xy(0, 0)
    assert planner.cover.node_of(env.pos) == -1
    assert planner.choose(env, None, np.array([0, 1])) == 1 and planner.stop == 5 and not planner.banned


def test_the_replanned_oracles_settings_defaults_and_fresh_state():
    p = oracle.ReplannedOracle()
    assert (p.reach_m, p.keep_frac, p.slack_m) == (1.5, 0.25, 3.0)
    assert p.cover is None and p.stop is None and p.banned == set() and p.replans == 0
    for kw in (dict(keep_frac=0.0), dict(keep_frac=1.0), dict(slack_m=0.0), dict(reach_m=0.5)):
        oracle.ReplannedOracle(**kw)  # the bounds themselves are allowed
    with pytest.raises(RuntimeError, match=r"^ReplannedOracle\.choose before reset\(env\)$"):
        p.choose(None, None, np.array([0]))


def test_reset_builds_the_cover_for_the_envs_own_coverage_goal():
    t = corridor()
    env = stand_in(t, xy(2), [10], [1.0], coverage_goal=0.5)
    p = oracle.ReplannedOracle()
    p.reset(env)
    assert p.cover.coverage_goal == 0.5 and p.cover.need == math.ceil(0.5 * p.cover.tm.n_reach)


# --------------------------------------------------------------------------- the cover's tour

def test_a_tour_may_start_on_the_first_grid_node_and_nothing_known_is_no_known_array():
    t = corridor()
    cover = oracle.OracleCover(t, xy(2), RES, 2.0, min_clearance_m=0.1)
    assert cover.node_of(xy(1, 2)) == 0
    assert cover.tour(xy(1, 2)).coverage >= 0.95
    a, b = cover.tour(xy(2)), cover.tour(xy(2), np.zeros(t.shape, bool))
    assert a.stop_ids.tolist() == b.stop_ids.tolist() and a.length_m == b.length_m and a.coverage == b.coverage


def test_along_a_polyline_whose_first_step_has_no_length():
    pts = oracle._along(np.array([[0.0, 0.0], [0.0, 0.0], [3.0, 0.0]]), 1.0)
    np.testing.assert_allclose(pts, [[1, 0], [2, 0], [3, 0]])
    np.testing.assert_allclose(oracle._along(np.array([[0.0, 0.0], [0.5, 0.0]]), 1.0), [[0.5, 0.0]])  # shorter than a step
    np.testing.assert_allclose(oracle._along(np.array([[2.0, 1.0], [2.0, 1.0]]), 1.0), [[2.0, 1.0]])  # no length


def test_oracle_tour_passes_its_cost_offset_on_and_times_itself():
    t = np.ones((60, 80), bool)
    t[1:-1, 1:-1] = False
    for r, c in ((12, 15), (12, 50), (35, 30), (40, 60)):
        t[r:r + 6, c:c + 6] = True
    start = (1.0, 1.0)
    for off in (0.5, 2.0, 40.0):
        t0 = time.perf_counter()
        o = oracle.oracle_tour(t, start, 0.2, 3.0, cost_offset_m=off)
        wall = time.perf_counter() - t0
        ref = oracle.OracleCover(t, start, 0.2, 3.0, cost_offset_m=off).tour(start)
        assert o.stop_ids.tolist() == ref.stop_ids.tolist() and o.length_m == ref.length_m
        assert 0 < o.time_s <= wall
    default = oracle.oracle_tour(t, start, 0.2, 3.0)
    assert default.stop_ids.tolist() == oracle.OracleCover(t, start, 0.2, 3.0).tour(start).stop_ids.tolist()


def recount(t, start, path, known, reach, every=0.5):
    """Coverage of ``reach`` after a fresh drive: the known cells, the start's scan, then scans every ``every`` m
    along ``path`` up to each sample; returns (samples, coverage after each)."""
    belief = np.full(t.shape, UNKNOWN, np.int8)
    belief[known] = FREE
    scan(t, belief, np.asarray(start, np.float64), 2.0, RES)
    cum = polyline_cum(path)
    samples = np.append(np.arange(every, cum[-1], every), cum[-1]) if cum[-1] > 0 else np.zeros(0)
    cov = []
    for p in points_at(path, cum, samples) if len(samples) else []:
        scan(t, belief, p, 2.0, RES)
        cov.append(np.count_nonzero(belief[reach] != UNKNOWN) / reach.sum())
    return samples, np.array(cov)


@pytest.mark.parametrize("known_to", [None, 30])
def test_a_whole_corridor_needs_the_one_stop_that_sees_its_far_end_and_is_cut_where_it_does(known_to):
    """Goal 1.0 from column 2: every cell must be seen, and only the last candidate (column 44) sees column 48, while
    the drive to it passes every other cell; so the pruned tour is that one stop, driven until its scans see the
    last cell (recounted by fresh scans every 0.5 m, with the known cells counted; none before the cut is
    enough)."""
    t = corridor()
    cover = oracle.OracleCover(t, xy(2), RES, 2.0, coverage_goal=1.0, min_clearance_m=0.1)
    known = None if known_to is None else (~t) & (np.arange(t.shape[1]) <= known_to)[None, :]
    t0 = time.perf_counter()
    o = cover.tour(xy(2), known)
    assert 0 < o.time_s <= time.perf_counter() - t0
    assert o.stop_ids.tolist() == [5] and o.coverage == 1.0
    samples, cov = recount(t, xy(2), o.path_xy, np.zeros(t.shape, bool) if known is None else known,
                           cover.tm.reach)
    assert samples[-1] == pytest.approx(o.length_m) and cov[-1] == 1.0 and (cov[:-1] < 1.0).all()


def test_a_candidate_off_the_drivable_cells_is_never_the_goal():
    t = corridor()
    env = stand_in(t, xy(2), [0, 40, 20], [0.5, 9.0, 4.0], node_rows=[0, ROW, ROW])  # node 0 lies in the wall
    planner = holding(oracle.ReplannedOracle(reach_m=0.5, slack_m=100.0), env, 5)
    assert planner.cover.node_of(env.graph.pos[0]) == -1
    assert planner.choose(env, None, np.array([0, 1, 2])) == 1


# --------------------------------------------------------------------------- the map-knowing teacher's stops

def teacher_stand_in(rng, t):
    """A graph on the corridor's centre row: nodes at distinct columns joined in column order (path lengths are
    column differences, in closed form), one of them the robot, some joined to nothing (unreachable), some with no
    belief gain; a belief with random cells known."""
    n = int(rng.integers(3, 10))
    cols = np.sort(rng.choice(np.arange(2, 48), size=n, replace=False))
    lone = rng.random(n) < 0.15
    robot = int(rng.choice(np.flatnonzero(~lone)))
    linked = np.flatnonzero(~lone)
    edges = np.stack([linked[:-1], linked[1:]], 1) if len(linked) > 1 else np.zeros((0, 2), np.int64)
    weights = (cols[edges[:, 1]] - cols[edges[:, 0]]) * RES if len(edges) else np.zeros(0)
    path = np.where(lone[:, None] | lone[None, :], np.inf, np.abs(cols[:, None] - cols[None, :]) * RES)
    np.fill_diagonal(path, 0.0)
    attr = np.zeros((n, 3))
    attr[:, 1] = np.where(rng.random(n) < 0.7, rng.integers(1, 50, n), 0)
    g = SimpleNamespace(n=n, pos=np.array([xy(c) for c in cols]), attr=attr, robot=robot, edges=edges,
                        weights=weights, dist=path[robot])
    belief = np.where(rng.random(t.shape) < rng.uniform(0.0, 0.9), FREE, UNKNOWN).astype(np.int8)
    belief[t] = np.where(rng.random(t.shape) < 0.5, 2, UNKNOWN)[t]
    cover = oracle.OracleCover(t, xy(2), RES, 2.0, min_clearance_m=0.1)  # for its reachable cells only
    reach = cover.tm.reach
    env = SimpleNamespace(graph=g, truth=t, belief=belief, _reach=reach, _n_reach=int(reach.sum()),
                          coverage_goal=float(rng.choice([0.3, 0.6, 0.95, 1.0])), sensor_range_m=2.0, res_m=RES)
    return env, path


def reference_teacher_stops(env, cand, path, min_new, offset):
    """The documented rule, by sets and whole tour lengths: score candidates with belief gain (all if none has
    any); cover the cells still needed, each round inserting, at its cheapest place (the end first, then front to
    back), the candidate with the most new true cells per metre added plus ``offset``, among those adding at least
    max(min_new, 1) cells and reachable; until the cells still needed (at most all they see) are covered."""
    g, t = env.graph, env.truth
    scored = [int(c) for c in cand if g.attr[c, 1] > 0] or [int(c) for c in cand]
    target = (env.belief == UNKNOWN) & env._reach
    need = math.ceil(env.coverage_goal * env._n_reach) - (env._n_reach - int(target.sum()))
    if need <= 0:
        return []
    sets = []
    for c in scored:
        seen = np.full(t.shape, UNKNOWN, np.int8)
        scan(t, seen, g.pos[c], env.sensor_range_m, env.res_m)
        sets.append({int(i) for i in np.flatnonzero((seen != UNKNOWN) & target)})
    union = set().union(*sets)
    if not union:
        return []
    need = min(need, len(union))

    def length(tour):
        return sum(path[a, b] for a, b in zip(tour[:-1], tour[1:]))

    tour, left, seen = [g.robot], set(union), 0
    while seen < need:
        best = None
        for j, c in enumerate(scored):
            gain = len(sets[j] & left)
            base = length(tour)
            places = [len(tour)] + list(range(1, len(tour)))
            added = [length(tour[:p] + [c] + tour[p:]) - base for p in places]
            q = int(np.argmin(added))
            if gain < max(min_new, 1.0) or not np.isfinite(added[q]):
                continue
            score = gain / (added[q] + offset)
            if best is None or score > best[0]:
                best = (score, j, places[q])
        if best is None:
            break
        _, j, p = best
        tour.insert(p, scored[j])
        seen += len(sets[j] & left)
        left -= sets[j]
    return tour[1:]


@pytest.mark.parametrize("trial", range(30))
def test_the_teachers_stops_follow_the_documented_cover_rule(trial):
    rng = np.random.default_rng(500 + trial)
    t = corridor()
    env, path = teacher_stand_in(rng, t)
    min_new = float(rng.choice([0.0, 1.0, 5.0, 30.0]))
    offset = float(rng.choice([0.0, 2.0, 10.0]))
    cand = np.array([k for k in rng.permutation(env.graph.n) if k != env.graph.robot])
    teacher = oracle.TruthTeacher(cost_offset_m=offset, min_new_cells=min_new)
    got = teacher.stops(env, cand)
    assert got.dtype == np.int64
    assert got.tolist() == reference_teacher_stops(env, cand, path, min_new, offset)


def test_the_teachers_stops_with_nothing_left_to_see_are_none():
    rng = np.random.default_rng(1)
    env, path = teacher_stand_in(rng, corridor())
    env.belief = np.where(env.truth, 2, FREE).astype(np.int8)
    cand = np.array([k for k in range(env.graph.n) if k != env.graph.robot])
    got = oracle.TruthTeacher().stops(env, cand)
    assert got.dtype == np.int64 and got.shape == (0,)
    assert oracle.TruthTeacher().cost_offset_m == 2.0


def test_grid_nodes_at_the_maps_edges():
    """A map whose free cells touch its edge: the cell at row 0, column 0 is a grid node; a point on the far
    edge (x = W res or y = H res) lies outside and has none."""
    t = np.ones((10, 12), bool)
    t[0:6, 0:8] = False  # free up to the low edges
    cover = oracle.OracleCover(t, (0.5, 0.5), RES, 2.0)
    assert cover.node_of((0.1, 0.1)) == cover.tm.index[0, 0] == 0
    assert cover.node_of((1.1, 0.1)) == cover.tm.index[0, 4] and cover.node_of((0.1, 1.1)) == cover.tm.index[4, 0]
    assert cover.nodes_of(np.array([[12 * RES, 0.1], [0.1, 10 * RES], [-0.01, 0.1], [0.1, -0.01]])).tolist() == [-1] * 4


def test_a_lattice_of_every_cell_keeps_the_cells_beside_a_wall_at_their_clearance():
    """Spacing one cell: every free cell is on the lattice; a cell beside a wall has (1 - 0.5) cells of clearance,
    0.1 m at 0.2 m/cell, so at min_clearance_m 0.1 all 64 free cells of a walled 10 x 10 room are candidates, and
    at 0.11 only the 36 not beside a wall."""
    t = np.ones((10, 10), bool)
    t[1:-1, 1:-1] = False
    assert len(oracle.OracleCover(t, (1.0, 1.0), 0.2, 2.0, spacing_m=0.2, min_clearance_m=0.1).cand) == 64
    assert len(oracle.OracleCover(t, (1.0, 1.0), 0.2, 2.0, spacing_m=0.2, min_clearance_m=0.11).cand) == 36


def test_candidates_lie_in_the_starts_own_room_only():
    t = np.ones((20, 41), bool)
    t[1:-1, 1:20] = False  # the start's room
    t[1:-1, 21:40] = False  # a sealed room beside it
    cover = oracle.OracleCover(t, (1.0, 1.0), 0.2, 2.0)
    assert len(cover.cand) and (cover.cand[:, 1] < 20).all()
    assert cover.tm.move.sum() == 18 * 19 and not cover.tm.move[:, 21:].any()


def test_the_tour_takes_the_polished_order_when_it_drives_shorter():
    """A small Partitions map (seed 0) where the stops' insertion order drives 10.5 m longer than the order 2-opt
    finds: the tour's drive is no longer than its stops driven in any order (each order's legs on the true map,
    cut where its scans first reach the goal)."""
    import itertools

    import gymnasium as gym

    import explore_env  # noqa: F401  (registers the env)
    from explore_env.world.specs import ROBOT

    env = gym.make("explore_env/HetGraphExplore-v0", scene="partitions", map_side_m=(24.0, 30.0), res_m=0.4,
                   sensor_range_m=8.0).unwrapped
    env.reset(seed=0)
    cover = oracle.OracleCover(env.truth, env.pos, env.res_m, env.sensor_range_m)
    o = cover.tour(env.pos)
    assert len(o.stop_ids) == 2
    lengths = []
    for perm in itertools.permutations(o.stop_ids.tolist()):
        nodes = [cover.node_of(env.pos)] + [int(cover.cand_nodes[k]) for k in perm]
        path = np.concatenate([env.pos[None]] + [cover.tm.leg(cover.metres_from(a)[1], a, b)[1:]
                                                 for a, b in zip(nodes[:-1], nodes[1:])])
        belief = np.full(env.truth.shape, UNKNOWN, np.int8)
        scan(env.truth, belief, env.pos, env.sensor_range_m, env.res_m)
        _, length, c = oracle._drive_until_covered(env.truth, cover.tm.reach, belief, path, env.res_m,
                                                   env.sensor_range_m, 0.95, ROBOT.sense_every_m)
        lengths.append(length if c >= 0.95 else np.inf)
    assert o.length_m == pytest.approx(min(lengths)) and max(lengths) > min(lengths) + 5.0


def line_teacher_env(t, robot_col, node_cols, belief, coverage_goal, gains=None):
    """The teacher's stand-in on the corridor's centre row with the given belief: nodes joined in column order."""
    cols = np.asarray(node_cols)
    n = len(cols)
    edges = np.stack([np.arange(n - 1), np.arange(1, n)], 1)
    attr = np.zeros((n, 3))
    attr[:, 1] = 0 if gains is None else gains
    robot = int(np.flatnonzero(cols == robot_col)[0])
    g = SimpleNamespace(n=n, pos=np.array([xy(c) for c in cols]), attr=attr, robot=robot, edges=edges,
                        weights=np.diff(cols) * RES, dist=np.abs(cols - robot_col) * RES)
    reach = oracle.OracleCover(t, xy(2), RES, 2.0, min_clearance_m=0.1).tm.reach
    env = SimpleNamespace(graph=g, truth=t, belief=belief, _reach=reach, _n_reach=int(reach.sum()),
                          coverage_goal=coverage_goal, sensor_range_m=2.0, res_m=RES)
    path = np.abs(cols[:, None] - cols[None, :]) * RES
    return env, path, np.array([k for k in range(n) if k != robot])


def test_the_teacher_covers_a_last_single_cell_even_with_no_belief_gain_anywhere():
    """One reachable cell left unseen, seen only from the node at column 44: at goal 1.0 exactly one cell is
    still needed, and the teacher's one stop is that node. No node has belief gain, so every candidate is scored."""
    t = corridor()
    belief = np.where(t, 2, FREE).astype(np.int8)
    belief[ROW, 48] = UNKNOWN
    env, path, cand = line_teacher_env(t, 10, [4, 10, 20, 44], belief, 1.0)
    got = oracle.TruthTeacher(min_new_cells=1.0).stops(env, cand)
    assert got.tolist() == [3] == reference_teacher_stops(env, cand, path, 1.0, 2.0)


def test_the_teacher_has_no_stop_when_no_candidate_sees_what_is_still_needed():
    t = corridor()
    belief = np.where(t, 2, FREE).astype(np.int8)
    belief[2:7, 47:49] = UNKNOWN  # seen from column 40 on; the nodes stop at column 20
    env, path, cand = line_teacher_env(t, 10, [4, 10, 20], belief, 1.0, gains=[3, 3, 3])
    got = oracle.TruthTeacher(min_new_cells=1.0).stops(env, cand)
    assert got.dtype == np.int64 and got.shape == (0,)


def test_the_teacher_stops_as_soon_as_the_cells_still_needed_are_covered():
    """Unknown: ten cells at the far end (seen from column 44) and five at the near end (from column 4). At a
    goal that needs exactly ten more cells, the far node (ten cells for 6 m) is chosen first and is enough."""
    t = corridor()
    belief = np.where(t, 2, FREE).astype(np.int8)
    belief[2:7, 47:49] = UNKNOWN
    belief[2:7, 1] = UNKNOWN
    env, path, cand = line_teacher_env(t, 20, [4, 20, 44], belief, 0.979, gains=[5, 0, 10])
    still = math.ceil(0.979 * env._n_reach) - (env._n_reach - 15)
    assert still == 10
    got = oracle.TruthTeacher(min_new_cells=1.0).stops(env, cand)
    assert got.tolist() == [2] == reference_teacher_stops(env, cand, path, 1.0, 2.0)


def test_the_drive_counts_the_cells_already_known_when_it_is_cut():
    """The corridor's far part known (columns 30 on): from column 2 the tour must see columns 1-29 only; its drive
    is cut at the first 0.5 m sample whose scans, with the known cells, reach the goal of 1.0."""
    t = corridor()
    known = (~t) & (np.arange(t.shape[1]) >= 30)[None, :]
    cover = oracle.OracleCover(t, xy(2), RES, 2.0, coverage_goal=1.0, min_clearance_m=0.1)
    o = cover.tour(xy(2), known)
    assert o.coverage == 1.0 and len(o.stop_ids) >= 1
    samples, cov = recount(t, xy(2), o.path_xy, known, cover.tm.reach)
    assert samples[-1] == pytest.approx(o.length_m) and cov[-1] == 1.0 and (cov[:-1] < 1.0).all()
    assert o.length_m < 44 * RES - 2 * RES  # never driven to the far end, which is known


def test_a_tour_at_no_cost_offset_still_reaches_its_goal():
    t = np.ones((60, 80), bool)
    t[1:-1, 1:-1] = False
    t[20:26, 30:36] = True
    o = oracle.oracle_tour(t, (1.0, 1.0), 0.2, 3.0, cost_offset_m=0.0)
    assert o.coverage >= 0.95 and len(o.stop_ids) >= 2
