"""Each quantity pinned against an independent reference: a small hand-made map or graph whose answer is known by
construction, or a brute-force computation, with cases on both sides of each boundary. (The kinds of one-line
bug that once slipped through every test: what coverage divides by, which cells a viewpoint's gain counts, the
step an episode truncates at, which distance a planner's choice and horizon use, the network's mixing weights
away from their defaults.)"""

import math
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch

import explore_env  # noqa: F401
import ppo_hetgraph as ph
from explore_env.graph.hetgraph import HetGraph, shortest_paths
from explore_env.graph.viewpoints import gain_m2
from explore_env.planners.classical import FAEL, NearestFrontier
from explore_env.world.mapio import save_png
from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN, GridMap

torch.set_num_threads(1)


# --------------------------------------------------------------------------- coverage's denominator

def two_rooms(door: bool, res=0.2):
    """Room A (10 x 10 m inside, the start at its centre) and room B (6 x 6 m) beside it, behind a wall with or
    without a 1.2 m door. Nothing in A hides anything else in A."""
    w, h = int(18.4 / res), int(10.4 / res)
    occ = np.ones((h, w), bool)
    occ[1:-1, 1:int(10.2 / res)] = False  # A: x 0.2..10.2
    occ[int(2.2 / res):int(8.2 / res), int(10.6 / res):int(16.6 / res)] = False  # B: x 10.6..16.6, y 2.2..8.2
    if door:
        occ[int(4.6 / res):int(5.8 / res), int(10.2 / res):int(10.6 / res)] = False
    return GridMap(occ, res, start_xy=(5.2, 5.2))


@pytest.mark.parametrize("door", [False, True])
def test_coverage_divides_by_the_free_space_reachable_from_the_start(door, tmp_path):
    """A sealed room B is not part of the task: from A's centre everything reachable is seen at once, coverage 1.
    With a door B is reachable and unseen: coverage is A's share of A + B (by counting), well below 1."""
    gm = two_rooms(door)
    save_png(gm, tmp_path / "rooms.png")
    env = gym.make("explore_env/HetGraphExplore-v0", map_path=str(tmp_path / "rooms.png"), res_m=0.2,
                   sensor_range_m=40.0).unwrapped
    _, info = env.reset(seed=0)
    if not door:
        assert info["coverage"] == 1.0
    else:
        # the reference: the cells of A and B the robot can reach; unknown are those of B it cannot see yet
        reach = env._reach
        seen = reach & (env.belief != UNKNOWN)
        assert info["coverage"] == pytest.approx(seen.sum() / reach.sum())
        area_a, area_b = 10.0 * 10.0, 6.0 * 6.0
        assert 0.6 < info["coverage"] < (area_a + 0.5 * area_b) / (area_a + area_b)
        assert reach[int(5.2 / 0.2), int(13.6 / 0.2)]  # B's centre counts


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


# --------------------------------------------------------------------------- the truncation step

@pytest.mark.parametrize("cap", [1, 5])
def test_an_episode_truncates_exactly_at_max_decisions(cap):
    env = gym.make("explore_env/HetGraphExplore-v0", scene="pillars", map_side_m=60.0, res_m=0.4,
                   sensor_range_m=5.0, max_decisions=cap).unwrapped
    obs, _ = env.reset(seed=0)
    for k in range(1, cap + 1):
        obs, _, term, trunc, info = env.step(int(np.flatnonzero(obs["action_mask"])[0]))
        assert not term and info["decisions"] == k
        assert trunc == (k == cap)


@pytest.mark.parametrize("hz, cap", [(2.0, 3000), (0.5, 750), (0.3, 450), (0.125, 400), (None, 400)])
def test_the_default_cap_is_1500_s_of_decisions_and_at_least_400(hz, cap):
    env = gym.make("explore_env/HetGraphExplore-v0", scene="maze", map_side_m=20.0, res_m=0.4,
                   decision_hz=hz).unwrapped
    assert env.max_decisions == cap


# --------------------------------------------------------------------------- which distance a planner uses

def detour_graph(gain=(10.0, 10.0)):
    """Robot 0 at (0, 0); viewpoint A (1) at (1, 0), 1 m away in a straight line but 13 m by the graph (round a
    wall, through skeleton nodes 3 (0, 6) and 4 (1, 6)); viewpoint B (2) at (3, 0), 3 m by both."""
    pos = np.array([[0, 0], [1, 0], [3, 0], [0, 6], [1, 6]], np.float64)
    types = np.array([4, 3, 3, 2, 2])
    attr = np.zeros((5, 2))
    attr[1, 1], attr[2, 1] = gain
    edges = np.array([[0, 2], [0, 3], [3, 4], [1, 4]])
    dist, pred = shortest_paths(pos, edges, 0)
    g = HetGraph(pos, types, attr, edges, 0, dist, pred)
    env = SimpleNamespace(graph=g, pos=pos[0], res_m=0.2, belief=np.zeros((4, 4), np.int8), sensor_range_m=10.0)
    mask = np.zeros(5, np.int8)
    mask[[1, 2]] = 1
    return env, {"action_mask": mask}


def test_the_detour_graph_is_what_it_says():
    env, _ = detour_graph()
    assert env.graph.dist[1] == pytest.approx(13.0) and env.graph.dist[2] == pytest.approx(3.0)


def test_nearest_frontier_measures_by_graph_path_not_straight_line():
    env, obs = detour_graph()
    p = NearestFrontier()
    p.reset(env)
    assert p(env, obs) == 2


def test_fael_discounts_by_graph_path_and_its_horizon_is_a_graph_radius():
    env, obs = detour_graph()
    p = FAEL(local_radius_m=10.0)
    p.reset(env)
    assert p(env, obs) == 2
    assert 1 not in p.last_route.tolist()  # A is 13 m away by the graph: outside a 10 m horizon
    p = FAEL(local_radius_m=15.0)
    p.reset(env)
    assert p(env, obs) == 2 and 1 in p.last_route.tolist()  # inside a 15 m one, and still second
    # with A worth enough more, it is first even 13 m away: the utility really reads the gain
    env, obs = detour_graph(gain=(400.0, 10.0))
    p = FAEL(local_radius_m=15.0)
    p.reset(env)
    assert p(env, obs) == 1


# --------------------------------------------------------------------------- the network's mixing weights

def one_graph_obs(rng, n=9, max_nodes=12):
    obs = {k: np.zeros(s, d) for k, s, d in (
        ("node_features", (1, max_nodes, 4), np.float32), ("node_type", (1, max_nodes), np.int64),
        ("node_mask", (1, max_nodes), np.int8), ("node_dist", (1, max_nodes), np.float32),
        ("action_mask", (1, max_nodes), np.int8), ("robot_index", (1,), np.int64))}
    obs["node_features"][0, :n] = rng.normal(size=(n, 4))
    obs["node_type"][0, :n] = rng.integers(0, 5, n)
    obs["node_type"][0, 0] = 4
    obs["node_mask"][0, :n] = 1
    obs["node_dist"][0, :n] = rng.uniform(0, 10, n)
    obs["node_dist"][0, 0] = 0.0
    obs["action_mask"][0, 1:n] = 1
    edges = np.array([[0, i] for i in range(1, n)] + [[i, i + 1] for i in range(1, n - 1)]).T
    obs["edge_index"] = np.zeros((1, 2, 3 * max_nodes), np.int64)
    obs["edge_mask"] = np.zeros((1, 3 * max_nodes), np.int8)
    obs["edge_index"][0, :, :edges.shape[1]] = edges
    obs["edge_mask"][0, :edges.shape[1]] = 1
    return {k: torch.as_tensor(v) for k, v in obs.items()}, edges, n


@pytest.mark.parametrize("alpha, beta", [(0.2, 0.7), (0.9, 0.1), (0.0, 1.0), (1.0, 0.0)])
def test_encoder_mixes_eqs_4_and_5_with_alpha_and_beta_as_written(alpha, beta):
    """h_g = beta D^-1 [V + Q~K~^T V / N] + (1 - beta) h0 (eq. 4); h_o = (1 - alpha) h_g + alpha GN(h0, A)
    (eq. 5): every matrix formed densely, from the module's own weights, at weights away from the default 0.5
    (where swapping alpha with 1 - alpha, or the two terms of eq. 4, would go unseen)."""
    torch.manual_seed(0)
    agent = ph.Agent(ph.Args(alpha=alpha, beta=beta, embed_dim=16))
    obs, edges, n = one_graph_obs(np.random.default_rng(3))
    with torch.no_grad():
        h_o, _ = agent.encode(obs)
        node_mask = obs["node_mask"].bool()[:, :n]
        x = ph.node_input_features(obs["node_features"][:, :n].float(), obs["node_type"][:, :n], node_mask,
                                   obs["node_dist"][:, :n].float(), obs["robot_index"])
        h0 = agent.embed(x, obs["node_type"][:, :n], node_mask)[0].double()  # the reference in float64
        ga = agent.global_attn
        W = lambda lin: lin.weight.double().T  # noqa: E731
        q, k, v = h0 @ W(ga.f_q), h0 @ W(ga.f_k), h0 @ W(ga.f_v)
        qt, kt = q / torch.linalg.norm(q), k / torch.linalg.norm(k)
        a = qt @ kt.T
        d = 1.0 + a.sum(1, keepdim=True) / n
        h_g = beta * (v + a @ v / n) / d + (1 - beta) * h0
        adj = torch.zeros(n, n, dtype=torch.float64)
        adj[edges[0], edges[1]] = adj[edges[1], edges[0]] = 1.0
        a_hat = adj + torch.eye(n, dtype=torch.float64)
        s = torch.diag(a_hat.sum(1).rsqrt())
        h = h0
        for i, lin in enumerate(agent.gcn.layers):
            h = s @ a_hat @ s @ h @ W(lin) + lin.bias.double()
            if i < len(agent.gcn.layers) - 1:
                h = torch.relu(h)
        ref = (1 - alpha) * h_g + alpha * h
    torch.testing.assert_close(h_o[0, :n].double(), ref, rtol=1e-4, atol=1e-5)


# --------------------------------------------------------------------------- boundary values a careless edit would shift by one

def test_a_cell_exactly_at_the_lidar_range_is_seen_and_the_next_one_is_not():
    from explore_env.world.lidar import scan
    from explore_env.world.maps import FREE, UNKNOWN

    t = np.zeros((41, 41), bool)
    t[0], t[-1], t[:, 0], t[:, -1] = True, True, True, True
    b = np.zeros(t.shape, np.int8)
    scan(t, b, (20.5 * 0.1, 20.5 * 0.1), range_m=1.2, res_m=0.1)  # 12 cells from the centre of cell (20, 20)
    for at, beyond in (((20, 32), (20, 33)), ((20, 8), (20, 7)), ((32, 20), (33, 20)), ((8, 20), (7, 20))):
        assert b[at] == FREE, at  # its centre lies exactly at the range
        assert b[beyond] == UNKNOWN, beyond


def test_coverage_exactly_at_the_goal_completes_the_episode():
    from explore_env.env import HetGraphExploreEnv

    kw = dict(scene="maze", map_side_m=24.0, sensor_range_m=6.0, decision_hz=2.0)
    probe = HetGraphExploreEnv(coverage_goal=0.999, **kw)
    obs, _ = probe.reset(seed=3)
    a = int(np.flatnonzero(obs["action_mask"])[0])
    _, _, _, _, info = probe.step(a)
    reached = info["coverage"]
    env = HetGraphExploreEnv(coverage_goal=reached, **kw)  # the goal set to exactly the coverage this step reaches
    env.reset(seed=3)
    _, reward, terminated, _, info = env.step(a)
    assert info["coverage"] == reached and info["completed"] and terminated


def test_a_decision_period_ending_exactly_on_arrival_arrives():
    from explore_env.world.motion import drive

    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 2.0]])
    full = drive(path, 0.0, 0.0)
    assert full.reached
    exact = drive(path, 0.0, 0.0, duration_s=full.time_s)
    assert exact.reached and exact.speed == 0.0 and np.allclose(exact.pos, path[-1])
    short = drive(path, 0.0, 0.0, duration_s=full.time_s - 1e-3)
    assert not short.reached


def test_table1_means_count_every_episode_completed_or_not():
    from benchmarks.table1 import summarise

    maps = [dict(scene="maze", trial=t, area_m2=100.0, complexity=1.0) for t in range(3)]
    eps = [dict(scene="maze", trial=t, label="FAEL-like", exploration_time_s=s, distance_m=d, runtime_s=0.01,
                completed=c, coverage=cov, goal_switches=0, decisions=10)
           for t, (s, d, c, cov) in enumerate([(100.0, 200.0, True, 0.95), (300.0, 600.0, False, 0.6),
                                               (200.0, 400.0, True, 0.96)])]
    row = summarise(eps, maps, ["FAEL-like"])["maze"]["rows"]["FAEL-like"]
    assert row["dist_avg"] == pytest.approx(400.0) and row["time_avg"] == pytest.approx(200.0)
    assert row["completed"] == 2 and row["n"] == 3
    assert row["dist_std"] == pytest.approx(200.0)


@pytest.mark.parametrize("length_m, res_m, at_least, at_most, nearest", [
    (0.6, 0.2, 3, 3, 3),  # 2.9999999999999996 cells: a whole number, by the hair
    (0.61, 0.2, 4, 3, 3),
    (0.59, 0.2, 3, 2, 3),
    (0.25, 0.4, 1, 0, 1),  # 0.625 cells
    (0.5, 0.2, 3, 2, 2),  # 2.5 cells: halves to even
    (1.1, 0.1, 11, 11, 11),  # 11.000000000000002 cells
])
def test_metres_to_cells_by_each_rule(length_m, res_m, at_least, at_most, nearest):
    from explore_env.world.grid import cells_at_least, cells_at_most, cells_nearest

    assert (cells_at_least(length_m, res_m), cells_at_most(length_m, res_m), cells_nearest(length_m, res_m)) == \
        (at_least, at_most, nearest)


@pytest.mark.parametrize("x_m, res_m, cell", [(0.0, 0.2, 0), (0.1999, 0.2, 0), (0.2, 0.2, 1), (3.9, 0.4, 9),
                                                (4.0, 0.4, 10), (-0.1, 0.2, -1)])
def test_a_position_is_in_the_cell_that_spans_it(x_m, res_m, cell):
    from explore_env.world.grid import cell_index

    assert cell_index(x_m, res_m) == cell  # cell c spans [c, c + 1) * res_m
