"""Boundary values a careless edit would shift by one: the LiDAR's range, coverage at the goal, arrival at the end of
a decision period, Table I's means over every episode, and the metres-to-cells rules at their edges."""


import numpy as np
import pytest
import torch

import explore_env  # noqa: F401
from explore_env.world.maps import FREE, UNKNOWN

torch.set_num_threads(1)


# --------------------------------------------------------------------------- boundary values a careless edit would shift by one

def test_a_cell_exactly_at_the_lidar_range_is_seen_and_the_next_one_is_not():
    from explore_env.world.lidar import scan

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


def test_every_derived_column_recomputed_by_hand_from_the_raw_episodes():
    """Table I's columns other than distance (time mean and sample std, velocity, distance / oracle, completed,
    coverage, runtime, where the distance goes, goal switches) recomputed with the statistics module from the raw
    episodes of the committed docs/table1/results.json: summarise() must agree with the hand computation, and so must
    the summary the file holds."""
    import json
    import os
    import statistics as stat

    from benchmarks import table1

    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "table1", "results.json")
    with open(path) as f:
        r = json.load(f)
    episodes, maps = r["episodes"], r["maps"]
    order = list(dict.fromkeys(e["label"] for e in episodes))
    fresh = table1.summarise(episodes, maps, order)
    checked = 0
    for scene, s in r["summary"].items():
        oracle = {m["trial"]: m["oracle_length_m"] for m in maps if m["scene"] == scene}
        for label, row in s["rows"].items():
            if label == "Oracle":
                continue
            eps = [e for e in episodes if e["scene"] == scene and e["label"] == label]
            t = [e["exploration_time_s"] for e in eps]
            d = [e["distance_m"] for e in eps]
            hand = dict(time_avg=stat.mean(t), time_std=stat.stdev(t), dist_avg=stat.mean(d), dist_std=stat.stdev(d),
                        velocity=stat.mean(d) / stat.mean(t),
                        ratio=stat.mean(e["distance_m"] / oracle[e["trial"]] for e in eps),
                        completed=sum(1 for e in eps if e["completed"]), n=len(eps),
                        coverage=stat.mean(e["coverage"] for e in eps), runtime_s=stat.mean(e["runtime_s"] for e in eps),
                        switches_per_100=stat.mean(100.0 * e["goal_switches"] / e["decisions"] for e in eps))
            levels = list(zip(*(e["distance_at_coverage"] for e in eps)))
            hand["distance_at_coverage"] = [None if None in lv else stat.median(lv) for lv in levels]
            for got in (row, fresh[scene]["rows"][label]):
                for k, v in hand.items():
                    if k == "distance_at_coverage":
                        assert [x is None for x in got[k]] == [x is None for x in v], (scene, label)
                        assert np.allclose([x for x in got[k] if x is not None], [x for x in v if x is not None])
                    else:
                        assert got[k] == pytest.approx(v, rel=1e-12), (scene, label, k)
            checked += 1
    assert checked >= 15  # 3 scenes x at least 5 rows
