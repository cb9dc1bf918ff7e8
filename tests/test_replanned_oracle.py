"""Issue 33's teacher candidate, the oracle replanned from where the robot is (``ReplannedOracle``), and the
oracle's cover it plans with (``OracleCover``), against references that do not share their code: closed-form
geodesics in an empty room, a T junction whose arms are known one at a time, and each decision's stop rule
recomputed from a fresh scan of the true map."""

import math

import gymnasium as gym
import numpy as np
import pytest

import explore_env  # noqa: F401  (registers the env)
from explore_env.episode import run_episode
from explore_env.planners import oracle
from explore_env.world.lidar import scan
from explore_env.world.mapio import save_png
from explore_env.world.maps import FREE, UNKNOWN, GridMap

RES = 0.2


def t_junction():
    t = np.ones((100, 150), bool)
    t[1:13, 1:149] = False  # a corridor along x, 2.4 m wide (y 0.2 .. 2.6)
    t[13:99, 70:82] = False  # a branch up from its middle, 17 m long (x 14 .. 16.4)
    return t


def test_the_cover_from_the_start_with_nothing_known_is_the_oracle_tour():
    t = t_junction()
    o = oracle.oracle_tour(t, (1.0, 1.4), RES, 4.0)
    c = oracle.OracleCover(t, (1.0, 1.4), RES, 4.0).tour((1.0, 1.4))
    np.testing.assert_array_equal(c.stops_xy, o.stops_xy)
    assert c.length_m == o.length_m and c.coverage == o.coverage
    cover = oracle.OracleCover(t, (1.0, 1.4), RES, 4.0)
    np.testing.assert_array_equal(c.stops_xy[1:], cover.tm.xy(cover.cand[c.stop_ids]))  # stop_ids name the stops


@pytest.mark.parametrize("known_arm", ["branch", "corridor"])
def test_with_one_arm_of_the_t_known_every_stop_lies_in_the_other(known_arm):
    """From the junction, the oracle needs a stop in each arm (tests/test_oracle_reference.py). With one arm's
    cells already known, the replanned tour from the same point has its stops in the other arm only, and its
    drive, counted with the known cells, reaches the goal."""
    t = t_junction()
    cover = oracle.OracleCover(t, (1.0, 1.4), RES, 4.0)
    rows = np.arange(t.shape[0])[:, None] * np.ones((1, t.shape[1]))
    branch = (~t) & (rows >= 13)
    known = branch if known_arm == "branch" else (~t) & ~branch
    start = (15.2, 1.4)  # the junction
    o = cover.tour(start, known)
    assert len(o.stop_ids) >= 1
    arms = {"branch" if y > 2.6 else "corridor" for _, y in o.stops_xy[1:]}
    assert arms == ({"corridor"} if known_arm == "branch" else {"branch"})
    # the coverage, recounted: the known cells, and fresh scans every 0.5 m along the driven path
    belief = np.full(t.shape, UNKNOWN, np.int8)
    belief[known] = FREE
    scan(t, belief, np.asarray(start), 4.0, RES)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(o.path_xy, axis=0), axis=1))])
    for s in np.append(np.arange(0.5, cum[-1], 0.5), cum[-1]):
        k = min(int(np.searchsorted(cum, s, side="right")) - 1, len(o.path_xy) - 2)
        f = (s - cum[k]) / max(cum[k + 1] - cum[k], 1e-12)
        scan(t, belief, o.path_xy[k] + f * (o.path_xy[k + 1] - o.path_xy[k]), 4.0, RES)
    reach = cover.tm.reach
    assert np.count_nonzero(belief[reach] != UNKNOWN) / reach.sum() >= 0.95


def test_everything_known_needs_no_stop_and_a_banned_candidate_is_never_one():
    t = t_junction()
    cover = oracle.OracleCover(t, (1.0, 1.4), RES, 4.0)
    done = cover.tour((15.2, 1.4), ~t)
    assert len(done.stop_ids) == 0 and done.length_m == 0.0 and len(done.stops_xy) == 1
    first = cover.tour((1.0, 1.4))
    again = cover.tour((1.0, 1.4), banned=set(first.stop_ids.tolist()))
    assert len(again.stop_ids) >= 1 and not set(again.stop_ids.tolist()) & set(first.stop_ids.tolist())
    assert again.coverage >= 0.95  # other stops still see the goal
    everything = cover.tour((1.0, 1.4), banned=set(range(len(cover.cand))))
    assert len(everything.stop_ids) == 0  # no stop left: the start alone


def test_a_tour_from_a_wall_is_refused_by_name():
    cover = oracle.OracleCover(t_junction(), (1.0, 1.4), RES, 4.0)
    with pytest.raises(ValueError, match=r"start \[5.0, 10.0\] is not on a cell the robot may drive on"):
        cover.tour((5.0, 10.0))
    with pytest.raises(ValueError, match="reach_m > 0, 0 <= keep_frac <= 1 and slack_m >= 0"):
        oracle.ReplannedOracle(keep_frac=1.5)
    with pytest.raises(ValueError, match="reach_m > 0"):
        oracle.ReplannedOracle(reach_m=0.0)
    with pytest.raises(ValueError, match="slack_m >= 0"):
        oracle.ReplannedOracle(slack_m=-1.0)


def test_geodesics_in_an_empty_room_are_the_octile_distance():
    """No obstacle: the true map's shortest path between cells is the octile distance in closed form."""
    t = np.ones((30, 40), bool)
    t[1:-1, 1:-1] = False
    cover = oracle.OracleCover(t, (1.1, 1.1), RES, 3.0)
    src = (7, 11)
    d, _ = cover.metres_from(int(cover.tm.index[src]))
    rr, cc = np.nonzero(~t)
    dr, dc = np.abs(rr - src[0]), np.abs(cc - src[1])
    octile = (np.maximum(dr, dc) - np.minimum(dr, dc) + math.sqrt(2) * np.minimum(dr, dc)) * RES
    np.testing.assert_allclose(d[cover.tm.index[rr, cc]], octile, rtol=1e-9)
    assert cover.node_of((11.5 * RES, 7.5 * RES)) == cover.tm.index[src]
    assert cover.node_of((0.1, 0.1)) == -1 and cover.node_of((-1.0, 3.0)) == -1  # a wall; outside the map


def pillars_png(tmp_path):
    occ = np.ones((90, 120), bool)
    occ[1:-1, 1:-1] = False
    for r, c in ((20, 30), (20, 80), (60, 40), (60, 95), (40, 60)):
        occ[r:r + 8, c:c + 8] = True
    gm = GridMap(occ, RES, start_xy=(2.0, 2.0))
    save_png(gm, tmp_path / "pillars.png")
    return str(tmp_path / "pillars.png")


def test_each_decision_keeps_its_stop_unless_reached_or_seen_and_drives_to_the_nearest_candidate(tmp_path):
    """A whole episode, each decision checked against the rule recomputed from the env itself: a held stop is let
    go only when the robot is within reach_m of it (or no candidate is nearer it than the robot), or a fresh scan
    of the true map from it would add less than keep_frac of what it added when chosen; the goal is, of the
    candidates within slack_m of the shortest graph-then-true-map path to the stop, the one nearest the stop."""
    env = gym.make("explore_env/HetGraphExplore-v0", map_path=pillars_png(tmp_path), res_m=RES, sensor_range_m=6.0,
                   decision_hz=2.0).unwrapped
    planner = oracle.ReplannedOracle(reach_m=1.5, keep_frac=0.25, slack_m=3.0)
    log = []

    def fresh_gain(stop):  # reachable cells not yet known that one scan from the stop sees on the true map
        xy = planner.cover.tm.xy(planner.cover.cand[stop])
        seen = np.full(env.truth.shape, UNKNOWN, np.int8)
        scan(env.truth, seen, xy, env.sensor_range_m, env.res_m)
        return int(np.count_nonzero((seen != UNKNOWN) & (env.belief == UNKNOWN) & planner.cover.tm.reach))

    def on_step(u, obs, a):
        held = log[-1]["stop"] if log else None
        cand = planner.candidates(u, obs)
        rec = dict(stop=planner.stop, action=int(a), held=held, gain=fresh_gain(planner.stop)
                   if planner.stop is not None else None)
        if held is not None:
            d, _ = planner.cover.metres_from(int(planner.cover.cand_nodes[held]))
            nodes = np.array([planner.cover.node_of(p) for p in u.graph.pos[cand]])
            robot = d[planner.cover.node_of(u.pos)]
            reached = robot <= 1.5 or np.where(nodes >= 0, d[np.maximum(nodes, 0)], np.inf).min() >= robot
            seen = log[-1]["gain0"] > 0 and fresh_gain(held) < 0.25 * log[-1]["gain0"]
            rec["kept"] = planner.stop == held
            rec["may_go"] = reached or seen
            if reached:
                assert held in planner.banned
        rec["gain0"] = log[-1]["gain0"] if log and rec["stop"] == held else rec["gain"]
        if planner.stop is not None and planner._commit_xy is None:
            d, _ = planner.cover.metres_from(int(planner.cover.cand_nodes[planner.stop]))
            nodes = np.array([planner.cover.node_of(p) for p in u.graph.pos[cand]])
            dc = np.where(nodes >= 0, d[np.maximum(nodes, 0)], np.inf)
            via = u.graph.dist[cand] + dc  # graph path to the candidate, then the true map's on to the stop
            on_way = np.flatnonzero(via <= via.min() + 3.0)
            assert dc[list(cand).index(a)] == dc[on_way].min()  # of those on the way, the nearest the stop
            assert a in cand[on_way]
        log.append(rec)

    rec = run_episode(env, planner, seed=0, on_step=on_step)
    assert rec["completed"]
    changes = [r for r in log if r["held"] is not None and not r["kept"]]
    assert changes and all(r["may_go"] for r in changes)  # a stop went only when reached or seen
    assert planner.replans >= 2
    assert any(r["held"] is not None and r["kept"] for r in log)  # stops are held across decisions


def test_the_env_labels_every_decision_with_the_replanned_oracle(tmp_path):
    env = gym.make("explore_env/HetGraphExplore-v0", map_path=pillars_png(tmp_path), res_m=RES, sensor_range_m=6.0,
                   decision_hz=2.0, teacher="oracle").unwrapped
    assert isinstance(env.teacher, oracle.ReplannedOracle)
    obs, info = env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(12):
        a = int(info["teacher_action"])
        assert obs["action_mask"][a] == 1 and a != env.graph.robot
        valid = np.flatnonzero(obs["action_mask"])
        obs, _, term, trunc, info = env.step(int(rng.choice(valid)))  # a random learner drives
        if term or trunc:
            break
    with pytest.raises(ValueError, match="'oracle'"):
        gym.make("explore_env/HetGraphExplore-v0", teacher="oracles")
