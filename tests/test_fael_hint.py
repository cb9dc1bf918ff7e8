"""Issue 33's arm ``--fael-hint``: the observation's ``fael_hint`` against FAEL-like's own choice and a utility
recomputed by hand, a widened network against the one it was widened from, and a hint checkpoint in every place
a policy acts (Table I's env, the online explorer)."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch

import explore_env  # noqa: F401
import ppo_hetgraph as ph
from explore_env.episode import run_episode
from explore_env.planners.classical import FAEL
from explore_env.planners.policy import DEFAULT_CHECKPOINT, PolicyPlanner
from explore_env.training.resume import save_policy, widen_inputs

ENV = "explore_env/HetGraphExplore-v0"


def test_the_hint_is_fael_likes_utility_and_choice_at_every_decision():
    env = gym.make(ENV, scene="pillars", map_side_m=24, res_m=0.4, fael_hint=True).unwrapped
    obs, _ = env.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(30):
        assert env.observation_space.contains(obs)
        g, hint = env.graph, obs["fael_hint"]
        # the candidates and the utility written out here: valid, not the robot, at least 0.5 m away unless none is
        valid = np.flatnonzero(obs["action_mask"][: g.n])
        valid = valid[valid != g.robot]
        far = valid[g.dist[valid] >= 0.5]
        cand = far if len(far) else valid
        util = np.array([g.attr[v, 1] * np.exp(-0.15 * g.dist[v]) for v in cand])
        np.testing.assert_allclose(hint[cand, 0], util / util.max(), rtol=1e-5, atol=1e-7)
        off = np.setdiff1d(np.arange(env.max_nodes), cand)
        assert not hint[off, 0].any()
        # the choice: a fresh FAEL-like (no loop breaking can fire on its first call) picks the hinted node
        assert hint[:, 1].sum() == 1 and int(np.argmax(hint[:, 1])) == FAEL()(env, obs)
        obs, _, term, trunc, _ = env.step(int(rng.choice(np.flatnonzero(obs["action_mask"]))))  # a random driver
        if term or trunc:
            break
    plain = gym.make(ENV, scene="pillars", map_side_m=24, res_m=0.4).unwrapped
    o, _ = plain.reset(seed=5)
    assert "fael_hint" not in o and "fael_hint" not in plain.observation_space.spaces


@pytest.fixture(scope="module")
def widened():
    agent, args = ph.load_policy(str(DEFAULT_CHECKPOINT))
    args2 = dataclasses.replace(args, fael_hint=True)
    wide = ph.Agent(args2)
    wide.load_state_dict(widen_inputs(agent.state_dict(), wide.state_dict()))
    return agent, wide.eval(), args2


def real_obs(seeds=(3, 4)):
    out = []
    for s in seeds:
        env = gym.make(ENV, scene="maze", map_side_m=30, res_m=0.4, fael_hint=True).unwrapped
        obs, _ = env.reset(seed=s)
        for _ in range(3):
            obs, *_ = env.step(int(np.flatnonzero(obs["action_mask"])[-1]))
        out.append(obs)
    return out


def test_a_widened_network_computes_what_its_source_did_until_its_new_weights_move(widened):
    agent, wide, _ = widened
    src, dst = agent.state_dict(), wide.state_dict()
    changed = [k for k in dst if dst[k].shape != src[k].shape]
    assert changed == [f"embed.mlps.{t}.0.weight" for t in range(5)]  # the five type MLPs' first layers only
    for k in changed:
        assert dst[k].shape[1] == src[k].shape[1] + 2 and torch.equal(dst[k][:, :-2], src[k])
        assert not dst[k][:, -2:].any()
    for obs in real_obs():
        assert obs["fael_hint"][:, 1].sum() == 1  # a real hint, which the zero weights must ignore
        t = ph.obs_to_tensors(obs)
        plain = {k: v for k, v in t.items() if k != "fael_hint"}
        with torch.no_grad():
            torch.testing.assert_close(wide.policy(t)[0], agent.policy(plain)[0], rtol=0, atol=1e-6)
    moved = ph.Agent(widened[2])
    moved.load_state_dict(dst)
    with torch.no_grad():
        moved.embed.mlps[3][0].weight[:, -1] = 1.0  # the viewpoints read the choice column
        t = ph.obs_to_tensors(real_obs((3,))[0])
        assert not torch.allclose(moved.policy(t)[0], wide.policy(t)[0])


def test_widening_refuses_nothing_else_and_leaves_equal_shapes_alone():
    src = {"a": torch.ones(3, 2), "b": torch.ones(4), "c": torch.ones(3, 3)}
    dst = {"a": torch.zeros(3, 4), "b": torch.zeros(4), "c": torch.zeros(3, 3)}
    out = widen_inputs(src, dst)
    assert torch.equal(out["a"], torch.tensor([[1.0, 1.0, 0.0, 0.0]] * 3))
    assert out["b"] is src["b"] and out["c"] is src["c"]
    fewer_rows = widen_inputs({"a": torch.ones(2, 2)}, {"a": torch.zeros(3, 4)})  # not a widening: left to fail
    assert fewer_rows["a"].shape == (2, 2)


@pytest.fixture(scope="module")
def hint_checkpoint(widened, tmp_path_factory):
    path = tmp_path_factory.mktemp("hint") / "hint.pt"
    save_policy(str(path), widened[1], widened[2], 0, 0)
    return str(path)


@pytest.mark.slow  # whole episodes
def test_a_hint_checkpoint_builds_its_env_with_the_hint_and_runs_an_episode(hint_checkpoint):
    planner = PolicyPlanner(hint_checkpoint)
    assert planner.args.fael_hint and planner.env_kwargs["fael_hint"] is True
    assert "fael_hint" not in PolicyPlanner().env_kwargs  # the shipped policy's env is the paper's
    env = gym.make(ENV, scene="maze", map_side_m=20, res_m=0.4, **planner.env_kwargs).unwrapped
    ref = gym.make(ENV, scene="maze", map_side_m=20, res_m=0.4).unwrapped
    a = run_episode(env, planner, seed=2)
    b = run_episode(ref, PolicyPlanner(), seed=2)  # zero hint weights: the shipped policy's episode
    assert a["completed"] and a["distance_m"] == pytest.approx(b["distance_m"])


@pytest.mark.slow  # whole episodes
def test_a_hint_checkpoint_in_an_env_built_without_the_hint_computes_it_the_same(hint_checkpoint):
    planner = PolicyPlanner(hint_checkpoint)
    with_hint = gym.make(ENV, scene="pillars", map_side_m=24, res_m=0.4, fael_hint=True).unwrapped
    without = gym.make(ENV, scene="pillars", map_side_m=24, res_m=0.4).unwrapped
    obs_a, _ = with_hint.reset(seed=4)
    obs_b, _ = without.reset(seed=4)
    assert "fael_hint" not in obs_b
    np.testing.assert_array_equal(planner.with_hint(without, obs_b)["fael_hint"], obs_a["fael_hint"])
    assert planner.with_hint(with_hint, obs_a) is obs_a  # given: used as it is
    assert PolicyPlanner().with_hint(without, obs_b) is obs_b  # a network without the input: nothing added
    a = run_episode(with_hint, planner, seed=6)
    b = run_episode(without, planner, seed=6)
    assert a["distance_m"] == b["distance_m"] and a["decisions"] == b["decisions"]


def test_the_online_explorer_hands_a_hint_checkpoint_its_hint(hint_checkpoint):
    from explore_env.robot.online import OnlineExplorer
    from explore_env.world.maps import FREE, UNKNOWN

    env = gym.make(ENV, scene="maze", map_side_m=20, res_m=0.4).unwrapped
    env.reset(seed=2)
    grid = np.where(env.belief == UNKNOWN, -1, np.where(env.belief == FREE, 0, 100)).astype(np.int8)
    ex = OnlineExplorer(checkpoint=hint_checkpoint, sensor_range_m=env.sensor_range_m)
    goal = ex.update(grid, 0.4, (0.0, 0.0), (*env.pos, 0.0))
    assert ex.hint and not goal.done and goal.node is not None
    assert not OnlineExplorer("fael").hint
