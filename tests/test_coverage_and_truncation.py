"""The env's episode bookkeeping pinned against hand-made maps and counts: what coverage divides by, the step an
episode truncates at, and the env's per-decision durations against its clock."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

import explore_env  # noqa: F401  (registers the env)
from explore_env.world.mapio import save_png
from explore_env.world.maps import UNKNOWN, GridMap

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


# --------------------------------------------------------------------------- the env's decision durations

@pytest.mark.parametrize("hz", [2.0, 0.5, None])
def test_duration_s_adds_up_to_the_episodes_clock(hz):
    env = gym.make("explore_env/HetGraphExplore-v0", scene="pillars", map_side_m=24.0, res_m=0.4,
                   decision_hz=hz, max_decisions=25)
    obs, info = env.reset(seed=3)
    assert info["duration_s"] == 0.0
    total = 0.0
    for _ in range(25):
        obs, _, term, trunc, info = env.step(int(np.flatnonzero(obs["action_mask"])[0]))
        assert info["duration_s"] >= 0.0
        if hz is not None:  # a period-bounded decision lasts one period, or less when it arrives early
            assert info["duration_s"] <= 1.0 / hz + 1e-9
        total += info["duration_s"]
        assert math.isclose(total, info["exploration_time_s"], rel_tol=0, abs_tol=1e-9)
        if term or trunc:
            break
    env.close()
