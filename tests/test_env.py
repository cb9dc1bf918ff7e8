"""The gymnasium environment: API conformance, vectorisation, episodes, errors."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import explore_env
from explore_env.env import HetGraphExploreEnv, reward_scale_ok
from explore_env.graph.hetgraph import VIEWPOINT

SMALL = dict(map_side_m=20.0, res_m=0.2, sensor_range_m=10.0, max_nodes=256)


def run_random(env, seed, max_steps=3000):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    total, trace = 0.0, []
    for _ in range(max_steps):
        a = int(rng.choice(np.flatnonzero(obs["action_mask"])))
        obs, r, term, trunc, info = env.step(a)
        total += r
        trace.append((a, round(info["distance_m"], 9)))
        if term or trunc:
            return term, trunc, info, total, trace
    raise AssertionError("episode did not end")


def test_check_env_passes_on_the_env_as_users_get_it():
    """gymnasium's checker on ``gym.make(...).unwrapped``, no wrapper: info holds no
    wall-clock timing, so two same-seed runs compare equal."""
    env = gym.make(explore_env.ENV_ID, scene="pillars", render_mode="rgb_array", **SMALL).unwrapped
    check_env(env)
    _, info = env.reset(seed=3)
    assert not any("time" in k and k != "exploration_time_s" for k in info)
    assert env.last_compute_s > 0 and env.last_compute_s < 60


def test_registered_id_and_rgb_render():
    env = gym.make(explore_env.ENV_ID, scene="maze", render_mode="rgb_array", **SMALL)
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[:2] == env.unwrapped.belief.shape


def test_runs_in_async_vector_env():
    envs = gym.vector.AsyncVectorEnv(
        [lambda s=s: gym.make(explore_env.ENV_ID, scene=s, **SMALL) for s in ("pillars", "partitions")]
    )
    obs, _ = envs.reset(seed=0)
    assert obs["node_features"].shape == (2, 256, 4)
    for _ in range(5):
        acts = [int(np.flatnonzero(m)[0]) for m in obs["action_mask"]]
        obs, r, term, trunc, info = envs.step(np.array(acts))
    assert r.shape == (2,) and "coverage" in info
    envs.close()


@pytest.mark.parametrize("scene", ["pillars", "partitions", "maze"])
def test_random_masked_policy_always_finishes_an_episode(scene):
    env = HetGraphExploreEnv(scene=scene, **SMALL)
    term, trunc, info, _, _ = run_random(env, seed=1)
    assert term and not trunc
    assert info["completed"] or info["no_viewpoints"]
    assert info["coverage"] >= 0.8
    assert info["dropped_edges"] == 0 and info["dropped_nodes"] >= 0


def test_same_seed_same_episode():
    a = run_random(HetGraphExploreEnv(scene="partitions", **SMALL), seed=4)
    b = run_random(HetGraphExploreEnv(scene="partitions", **SMALL), seed=4)
    assert a[3] == b[3] and a[4] == b[4]


def test_mask_allows_only_reachable_viewpoints():
    env = HetGraphExploreEnv(scene="pillars", **SMALL)
    obs, _ = env.reset(seed=2)
    m = obs["action_mask"].astype(bool)
    assert m.any()
    assert (obs["node_type"][m] == VIEWPOINT).all()
    assert (obs["node_dist"][m] >= 0).all()


def test_no_mask_variant_allows_every_reachable_node_including_staying():
    env = HetGraphExploreEnv(scene="pillars", action_mask="none", **SMALL)
    obs, _ = env.reset(seed=2)
    assert obs["action_mask"][int(obs["robot_index"])] == 1
    t0 = env.clock_s
    obs, r, *_ = env.step(int(obs["robot_index"]))
    assert r == 0.0 and np.isclose(env.clock_s - t0, 0.5)  # waited one 2 Hz period


def test_reward_is_path_cost_plus_completion():
    env = HetGraphExploreEnv(scene="maze", lam=0.1, r_f=5.0, **SMALL)
    obs, info = env.reset(seed=3)
    rng = np.random.default_rng(0)
    while True:
        a = int(rng.choice(np.flatnonzero(obs["action_mask"])))
        obs, r, term, trunc, info = env.step(a)
        bonus = 5.0 if info["completed"] else 0.0
        assert np.isclose(r, -0.1 * info["path_cost_m"] + bonus)
        if term or trunc:
            break


def test_curriculum_hook_changes_the_period_at_reset():
    env = HetGraphExploreEnv(scene="pillars", decision_hz=2.0, **SMALL)
    env.reset(seed=0)
    _, info = env.reset(seed=0, options={"decision_hz": None})
    assert env.decision_hz is None and info["decision_hz"] == 0.0
    _, info = env.reset(seed=1)  # without the option the last frequency stays
    assert env.decision_hz is None
    obs, info = env.reset(seed=0, options={"decision_hz": 0.5})
    assert env.decision_hz == 0.5
    obs, _, _, _, info = env.step(int(np.flatnonzero(obs["action_mask"])[0]))
    assert info["exploration_time_s"] <= 2.0 + 1e-9


def test_full_traversal_reaches_the_chosen_viewpoint():
    env = HetGraphExploreEnv(scene="partitions", decision_hz=None, **SMALL)
    obs, _ = env.reset(seed=5)
    a = int(np.flatnonzero(obs["action_mask"])[0])
    target = env.graph.pos[a].copy()
    env.step(a)
    assert np.allclose(env.pos, target)


def test_reward_scale_condition():
    assert reward_scale_ok(0.01, 10.0, 0.99, 100, 1.0)
    assert not reward_scale_ok(0.01, 10.0, 0.99, 3000, 1.0)
    env = HetGraphExploreEnv(scene="maze", max_decisions=100, **SMALL)
    env.reset(seed=0)
    assert env.reward_scale_ok  # 0.01 * 1 m < 0.99**100 * 10
    strict = HetGraphExploreEnv(scene="maze", check_reward_scale=True, max_decisions=3000, **SMALL)
    with pytest.raises(ValueError, match="reward scale"):
        strict.reset(seed=0)


def test_bad_actions_and_arguments_get_clear_errors():
    env = HetGraphExploreEnv(scene="pillars", **SMALL)
    obs, _ = env.reset(seed=0)
    masked = int(np.flatnonzero(obs["action_mask"] == 0)[0])
    with pytest.raises(ValueError, match="masked"):
        env.step(masked)
    with pytest.raises(ValueError, match="out of range"):
        env.step(10_000)
    with pytest.raises(ValueError, match="node index"):
        env.step("left")
    with pytest.raises(ValueError, match="unknown"):
        HetGraphExploreEnv(scene="forest")
    with pytest.raises(ValueError, match="decision_hz"):
        HetGraphExploreEnv(decision_hz=-1)
    with pytest.raises(ValueError, match="graph"):
        HetGraphExploreEnv(graph="dense")
    with pytest.raises(ValueError, match="action_mask"):
        HetGraphExploreEnv(action_mask="all")
    with pytest.raises(ValueError, match="res_m"):
        HetGraphExploreEnv(res_m=0)
    with pytest.raises(ValueError, match="coverage_goal"):
        HetGraphExploreEnv(coverage_goal=1.5)
    with pytest.raises(ValueError, match="gamma"):
        HetGraphExploreEnv(gamma=1.5)
    with pytest.raises(ValueError, match="lam"):
        HetGraphExploreEnv(lam=-0.1)
    with pytest.raises(ValueError, match="max_decisions"):
        HetGraphExploreEnv(max_decisions=0)
    with pytest.raises(RuntimeError, match="reset"):
        HetGraphExploreEnv().step(0)


def test_the_robot_keeps_the_shorter_of_its_route_and_the_graphs_new_path_to_an_unchanged_goal():
    """Driving to the same goal decision after decision, what is left to drive never exceeds what was left
    before minus what was driven: a rebuilt graph whose path to that goal is longer (a bridge built from one
    spot but not the next) does not send the robot round the other way."""
    from explore_env.world.motion import polyline_cum

    longer = 0
    for scene, seed in (("office", 1), ("maze", 2), ("partitions", 3)):
        env = HetGraphExploreEnv(scene=scene, map_side_m=24.0, sensor_range_m=8.0, decision_hz=2.0, res_m=0.4)
        obs, _ = env.reset(seed=seed)
        goal = None
        for _ in range(120):
            valid = np.flatnonzero(obs["action_mask"])
            keep = [a for a in valid if goal is not None and np.array_equal(env.graph.pos[a], goal)]
            a = int(keep[0]) if keep else int(valid[np.argmax(env.graph.dist[valid])])  # far goals, kept
            left_before = polyline_cum(env._route[1])[-1] if keep and env._route is not None else None
            graph_len = float(env.graph.dist[a])
            goal = env.graph.pos[a].copy()
            odo = env.odometer_m
            obs, _, term, trunc, _ = env.step(a)
            if left_before is not None and env._route is not None:
                driven = env.odometer_m - odo
                left = polyline_cum(env._route[1])[-1]
                assert left <= min(left_before, graph_len) - driven + 1e-6
                longer += graph_len > left_before + 1e-6
            if env._route is None:
                goal = None
            if term or trunc:
                break
    assert longer > 0  # the graph did offer a longer path to a kept goal, and the robot did not take it
