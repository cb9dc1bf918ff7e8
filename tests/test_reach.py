"""The graph stays connected through doors and clutter (explore_env.graph.bridges, explore_env.graph.reach).

The invariant, checked at every decision of whole episodes against obvious brute-force code
(scipy's distance transform and Dijkstra over an 8-connected grid with sqrt(2) diagonals,
no corner cutting): every node standing in the robot's known free space (FREE cells with
clearance >= the robot radius, plus the robot's own body, connected to the robot's cell)
is reachable in the graph, at a graph distance of at most 1.2 x its grid shortest path + 1 m.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import ndimage as ndi
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from explore_env.env import HetGraphExploreEnv
from explore_env.graph.hetgraph import VIEWPOINT, GraphParams, build_graph
from explore_env.graph.reach import grid_distance, true_reach
from explore_env.world.lidar import scan
from explore_env.world.mapio import save_png
from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN, GridMap
from explore_env.world.scenes import make_scene

STRETCH, SLACK_M = 1.2, 1.0


def brute_grid_distance(belief, robot_xy, res_m, radius_m):
    """(H, W) metres from the robot's cell over its standing space (inf elsewhere)."""
    free = belief == FREE
    edt = ndi.distance_transform_edt(np.pad(free, 1, constant_values=False))[1:-1, 1:-1] * res_m
    stand = free & (edt >= radius_m - 1e-6)
    h, w = belief.shape
    yy, xx = np.mgrid[0:h, 0:w]
    body = (xx + 0.5 - robot_xy[0] / res_m) ** 2 + (yy + 0.5 - robot_xy[1] / res_m) ** 2 <= (radius_m / res_m) ** 2
    stand |= body & free
    r0, c0 = int(robot_xy[1] / res_m), int(robot_xy[0] / res_m)
    stand[r0, c0] = free[r0, c0]
    index = np.full((h, w), -1)
    cells = np.argwhere(stand)
    index[stand] = np.arange(len(cells))
    rows, cols, wts = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        for r, c in cells:
            rr, cc = r + dr, c + dc
            if not (0 <= rr < h and 0 <= cc < w and stand[rr, cc]):
                continue
            if dr and dc and not (stand[r, cc] and stand[rr, c]):
                continue
            rows.append(index[r, c])
            cols.append(index[rr, cc])
            wts.append(math.hypot(dr, dc) * res_m)
    n = len(cells)
    m = coo_matrix((wts, (rows, cols)), shape=(n, n)).tocsr()
    d = dijkstra(m, directed=False, indices=int(index[r0, c0]))
    out = np.full((h, w), np.inf)
    out[stand] = d
    return out


def violations(g, belief, robot_xy, res_m, radius_m=0.25):
    """(standing nodes, those unreachable or too far round in the graph, their graph and grid distances)."""
    D = brute_grid_distance(belief, robot_xy, res_m, radius_m)
    rc = np.floor(g.pos[:, ::-1] / res_m).astype(int)
    rc[g.robot] = (int(robot_xy[1] / res_m), int(robot_xy[0] / res_m))
    d_grid = D[rc[:, 0], rc[:, 1]]
    standing = np.isfinite(d_grid)
    bad = standing & ~(g.dist <= STRETCH * d_grid + SLACK_M + 1e-6)
    return int(standing.sum()), int(bad.sum()), g.dist[bad][:5], d_grid[bad][:5]


def assert_connected(g, belief, robot_xy, res_m, radius_m=0.25):
    n, bad, dg, dd = violations(g, belief, robot_xy, res_m, radius_m)
    assert bad == 0, f"{bad} standing nodes too far in the graph: graph {dg} vs grid {dd}"
    return n


def assert_robot_keeps_the_ends_of_the_leg_it_is_on(g, came_from=None, tol_m=0.02):
    """A robot stopped halfway along an edge (straight, or a bridge's leg) by the decision
    period has an edge to both of its ends, or it would walk back to the nearer one first.
    ``came_from`` (a point of its trajectory just before it stopped) picks the legs it was
    driving along; without it every leg through the robot's position counts. A robot within
    ``tol_m`` of a leg's end stands at that node, not halfway along the leg (found by hypothesis: a
    robot 0.8 mm past the node it had reached, on its way elsewhere)."""
    joined = {int(j) for i, j in g.edges if i == g.robot} | {int(i) for i, j in g.edges if j == g.robot}
    p = g.pos[g.robot]

    def on(q, a, ab):
        t = np.clip(np.dot(q - a, ab) / max(np.dot(ab, ab), 1e-18), 0.0, 1.0)
        return t, np.linalg.norm(a + t * ab - q) <= tol_m * 0.5

    for i, j in g.edges:
        if g.robot in (i, j):
            continue
        legs = g.via.get((int(i), int(j)), g.pos[[i, j]])
        for a, b in zip(legs[:-1], legs[1:]):
            ab = b - a
            t, near = on(p, a, ab)
            length = float(np.linalg.norm(ab))
            if tol_m < t * length < length - tol_m and near and (came_from is None or on(came_from, a, ab)[1]):
                assert {int(i), int(j)} <= joined, (i, j, joined)


def office_corridor(res_m=0.2, door_m=0.8):
    """Two rooms off a corridor, through doors of ``door_m``: Delaunay segments between
    sparse nodes cannot pass them."""
    c = lambda m: int(round(m / res_m))  # noqa: E731
    h, w = c(14), c(20)
    occ = np.zeros((h, w), bool)
    t = c(0.4)
    occ[:t], occ[-t:], occ[:, :t], occ[:, -t:] = True, True, True, True
    occ[c(6):c(6) + t, :] = True  # corridor wall, rooms above
    occ[c(6):, c(10):c(10) + t] = True  # between the two rooms
    for x0 in (c(4), c(14)):
        occ[c(6):c(6) + t, x0:x0 + c(door_m)] = False
    occ[c(9):c(10), c(3):c(4)] = True  # a box in the room
    return occ


def explored(truth, xy, res_m, range_m, scans=()):
    belief = np.zeros(truth.shape, np.int8)
    for p in [xy, *scans]:
        scan(truth, belief, p, range_m, res_m)
    belief[int(xy[1] / res_m), int(xy[0] / res_m)] = FREE
    return belief


def test_grid_distance_is_never_longer_than_the_true_grid_path_and_stops_early_at_its_targets():
    rng = np.random.default_rng(0)
    passable = rng.random((40, 50)) > 0.25
    passable[20, 25] = True
    D, pred = grid_distance(passable, (20, 25))
    belief = np.where(passable, FREE, OCCUPIED).astype(np.int8)
    # the brute force on the same passable set (radius 0: every free cell stands)
    ref = brute_grid_distance(belief, ((25 + 0.5) * 1.0, (20 + 0.5) * 1.0), 1.0, 0.0)
    reach = D >= 0
    assert np.array_equal(reach, np.isfinite(ref))
    d = D[reach] / 5.0
    assert (d <= ref[reach] + 1e-9).all() and (d >= ref[reach] / 1.0102 - 1e-9).all()
    # predecessors step to a neighbour with a smaller distance, down to the source
    r, c = np.argwhere(reach)[-1]
    steps = 0
    while (r, c) != (20, 25):
        p = pred[r, c]
        pr, pc = divmod(int(p), 50)
        assert max(abs(pr - r), abs(pc - c)) == 1 and D[pr, pc] < D[r, c]
        r, c = pr, pc
        steps += 1
    assert steps > 0
    near = np.argwhere(reach & (D > 0) & (D <= 25))[:3]
    D2, _ = grid_distance(passable, (20, 25), near)
    assert (D2[tuple(near.T)] == D[tuple(near.T)]).all()
    assert (D2 >= 0).sum() < reach.sum()


def test_coverage_counts_only_the_space_a_robot_of_its_radius_reaches():
    res = 0.2
    occ = np.zeros((40, 60), bool)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
    occ[:, 30:32] = True
    occ[20:22, 30:32] = False  # a 0.4 m slot: a 0.5 m robot does not pass
    reach = true_reach(occ, (20, 10), res, 0.25)
    assert reach[:, :30].sum() > 0.9 * (~occ[:, :30]).sum()
    assert not reach[:, 33:].any()
    occ[17:25, 30:32] = False  # 1.6 m: it does
    assert true_reach(occ, (20, 10), res, 0.25)[:, 33:].any()


def unreached_frontier(env):
    """Frontier cells within 1.5 m and in line of sight of a standing cell the robot reaches
    and has not scanned from (brute force)."""
    u = env.unwrapped
    b, res = u.belief, u.res_m
    D = brute_grid_distance(b, u.pos, res, u.graph_params.robot_radius_m)
    ok = np.isfinite(D) & ~u.scanned_from
    free = b == FREE
    unk = b == UNKNOWN
    nb = np.zeros_like(unk)
    nb[1:] |= unk[:-1]
    nb[:-1] |= unk[1:]
    nb[:, 1:] |= unk[:, :-1]
    nb[:, :-1] |= unk[:, 1:]
    fr = np.argwhere(free & nb)
    from explore_env.world.grid import segment_is_free

    k = int(math.ceil(1.5 / res))
    left = 0
    for r, c in fr:
        rr, cc = np.nonzero(ok[max(0, r - k):r + k + 1, max(0, c - k):c + k + 1])
        rr, cc = rr + max(0, r - k), cc + max(0, c - k)
        near = (rr - r) ** 2 + (cc - c) ** 2 <= (1.5 / res) ** 2
        if any(segment_is_free(b, x + 0.5, y + 0.5, c + 0.5, r + 0.5) for y, x in zip(rr[near], cc[near])):
            left += 1
    return left


def test_fallback_viewpoints_appear_where_classical_extraction_finds_none():
    res = 0.2
    truth = office_corridor(res, 0.8)
    start = np.array([2.0, 3.0])
    belief = explored(truth, start, res, 30.0)
    # classical viewpoints need 1000 m^2 of gain here: none; the frontier is still in reach
    p = GraphParams(vp_min_gain_m2=1000.0)
    g = build_graph(belief, start, res, 30.0, params=p)
    vp = np.flatnonzero(g.node_type == VIEWPOINT)
    assert g.n_fallback == len(vp) > 0 and np.isfinite(g.dist[vp]).all()
    assert not build_graph(belief, start, res, 30.0, params=GraphParams(vp_min_gain_m2=1000.0,
                                                                        fallback_viewpoints=False)).n_fallback


def _map_file(tmp_path, occ, res, name):
    gm = GridMap(occ, res, name=name)
    path = tmp_path / f"{name}.png"
    save_png(gm, path)
    return str(path)


@pytest.mark.slow  # 20 whole episodes
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(
    scene=st.sampled_from(["office", "warehouse", "cave", "partitions", "maze", "pillars"]),
    map_seed=st.integers(0, 2**31 - 1),
    side_m=st.floats(12.0, 20.0),
    res_m=st.sampled_from([0.2, 0.25, 0.4]),
    decision_hz=st.sampled_from([None, 2.0]),
    policy_seed=st.integers(0, 2**31 - 1),
)
def test_graph_is_connected_at_every_decision_and_episodes_end_only_when_they_should(
        scene, map_seed, side_m, res_m, decision_hz, policy_seed):
    env = HetGraphExploreEnv(scene=scene, map_side_m=side_m, res_m=res_m, sensor_range_m=8.0,
                             decision_hz=decision_hz, max_nodes=512, max_decisions=40)
    obs, info = env.reset(seed=map_seed)
    rng = np.random.default_rng(policy_seed)
    while True:
        g = env.graph
        assert_connected(g, env.belief, env.pos, env.res_m)
        # the legs it drove along to stop here (a leg that merely passes within a centimetre of a goal it
        # arrived at, from another direction, is not one it is halfway along)
        came_from = np.asarray(env.trajectory[-2]) if len(env.trajectory) > 1 else None
        assert_robot_keeps_the_ends_of_the_leg_it_is_on(g, came_from)
        obs, _, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(obs["action_mask"]))))
        if term or trunc:
            break
    if term and not info["completed"]:
        assert info["no_viewpoints"] and unreached_frontier(env) == 0


def test_make_scene_names_the_new_families():
    for scene in ("office", "warehouse", "cave"):
        gm = make_scene(scene, 0, 20.0, 20.0, 0.2)
        assert gm.free.any() and gm.start_xy is not None


@pytest.mark.parametrize("scene", [pytest.param("office", marks=pytest.mark.slow),  # the heaviest: full suite only
                                   pytest.param("warehouse", marks=pytest.mark.slow),
                                   "cave", "pillars", "partitions", "maze"])
def test_every_planner_completes_maps_of_every_family(scene):
    """No episode ends under the goal: every classical planner reaches 95 % on two 24 m maps
    of each family (full traversal and 2 Hz), which the graph of straight edges alone did not
    promise through 0.8 m doors."""
    from explore_env.episode import run_episode
    from explore_env.planners.classical import make_planner

    for seed, hz in ((0, 2.0), (1, None)):
        env = HetGraphExploreEnv(scene=scene, map_side_m=24.0, sensor_range_m=12.0, decision_hz=hz,
                                 max_nodes=1024)
        for method in ("nearest_frontier", "fael", "tare"):
            rec = run_episode(env, make_planner(method), seed)
            assert rec["completed"] and not rec["truncated"], (scene, seed, hz, method, rec["coverage"])


def test_reachable_frontier_needs_line_of_sight_and_a_place_to_stand_not_yet_scanned_from():
    from explore_env.graph.reach import reachable_frontier, standing_mask
    from explore_env.graph.skeleton import esdf

    res = 0.2
    belief = np.full((30, 30), FREE, np.int8)
    belief[:, :2] = belief[:, -2:] = belief[:2] = belief[-2:] = OCCUPIED
    belief[10:20, 20] = UNKNOWN  # a frontier in the open
    belief[2:28, 24] = OCCUPIED  # a wall, and a frontier behind it
    belief[10:20, 26] = UNKNOWN
    fmask = np.zeros_like(belief, bool)
    for r, c in np.argwhere(belief == UNKNOWN):
        for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            if belief[r + dr, c + dc] == FREE:
                fmask[r + dr, c + dc] = True
    robot = np.array([3.0, 3.0])
    stand = standing_mask(belief, esdf(belief, res), robot, res, 0.25)
    D, _ = grid_distance(stand, (15, 15))
    fr, st = reachable_frontier(belief, fmask, D, None, res, 1.5)
    assert len(fr) and (fr[:, 1] < 24).all()  # only the open one: the other is behind the wall
    assert (D[st[:, 0], st[:, 1]] >= 0).all()
    blocked = np.ones_like(fmask)
    assert len(reachable_frontier(belief, fmask, D, blocked, res, 1.5)[0]) == 0  # scanned from everywhere
