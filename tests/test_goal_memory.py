"""The previous goal in the observation ("prev_goal") and the network input that reads it (--goal-memory)."""

import os
from dataclasses import replace

import gymnasium as gym
import numpy as np
import torch

import explore_env  # noqa: F401
import ppo_hetgraph as ph
from explore_env.env import PREV_GOAL_M

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROPOSED = os.path.join(ROOT, "checkpoints", "proposed.pt")


def farthest_valid(obs) -> int:
    valid = np.flatnonzero(obs["action_mask"])
    return int(valid[np.argmax(obs["node_dist"][valid])])


def test_prev_goal_flags_the_goal_still_being_driven_to_and_nothing_after_arrival():
    env = gym.make("explore_env/HetGraphExplore-v0", scene="maze", map_side_m=30.0, decision_hz=2.0).unwrapped
    obs, _ = env.reset(seed=3)
    assert not obs["prev_goal"].any()  # nothing chosen yet
    en_route = flagged = 0
    for _ in range(60):  # keep the flagged goal when there is one, else the farthest valid node
        k = np.flatnonzero(obs["prev_goal"])
        a = int(k[0]) if k.size else farthest_valid(obs)
        goal = env.graph.pos[a].copy()
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break
        k = np.flatnonzero(obs["prev_goal"])
        assert k.size <= 1 and obs in env.observation_space
        if env._route is None:  # arrived (or stayed): no goal is being driven to
            assert k.size == 0
            continue
        en_route += 1
        if k.size:  # a valid node where the goal was (its viewpoint may move a little or vanish when rebuilt)
            flagged += 1
            assert obs["action_mask"][k[0]] == 1
            assert np.hypot(*(env.graph.pos[k[0]] - goal)) <= PREV_GOAL_M
    assert en_route >= 20 and flagged >= 0.8 * en_route
    # full traversal: every decision ends on arrival, so there is never a goal still being driven to
    env = gym.make("explore_env/HetGraphExplore-v0", scene="partitions", map_side_m=24.0, decision_hz=None).unwrapped
    obs, _ = env.reset(seed=3)
    for _ in range(3):
        obs, *_ = env.step(farthest_valid(obs))
        assert not obs["prev_goal"].any()


def real_obs(seed=3):
    env = gym.make("explore_env/HetGraphExplore-v0", scene="maze", map_side_m=30.0, decision_hz=2.0).unwrapped
    obs, _ = env.reset(seed=seed)
    obs, *_ = env.step(farthest_valid(obs))
    assert obs["prev_goal"].any()
    moved = dict(obs, prev_goal=np.zeros_like(obs["prev_goal"]))
    moved["prev_goal"][np.flatnonzero(obs["action_mask"])[0]] = 1
    return obs, moved


def logits(agent, obs):
    with torch.no_grad():
        return agent.policy(ph.obs_to_tensors(obs))[0]


def test_goal_memory_network_reads_the_flag_and_the_paper_network_ignores_it():
    obs, moved = real_obs()
    torch.manual_seed(0)
    with_memory = ph.Agent(ph.Args(goal_memory=True))
    assert not torch.equal(logits(with_memory, obs), logits(with_memory, moved))
    torch.manual_seed(0)
    paper = ph.Agent(ph.Args())
    assert torch.equal(logits(paper, obs), logits(paper, moved))


def test_init_from_a_checkpoint_without_goal_memory_starts_as_that_checkpoint():
    agent, targs = ph.load_policy(PROPOSED)
    widened = ph.Agent(replace(targs, goal_memory=True))
    widened.load_state_dict(ph.with_goal_input(agent.state_dict()))
    obs, moved = real_obs()
    for o in (obs, moved):
        torch.testing.assert_close(logits(widened, o), logits(agent, o), rtol=1e-5, atol=1e-5)
    # and prepare_run accepts exactly that pairing (other network options still have to match)
    args, _, _, weights = ph.prepare_run(ph.Args(init_from=PROPOSED, goal_memory=True, **ph_sizes(targs)), 1)
    assert weights["embed.mlps.0.0.weight"].shape[1] == 7 and args.goal_memory


def ph_sizes(targs):
    return {f: getattr(targs, f) for f in ph.NETWORK_FIELDS if f != "goal_memory"}


def test_init_from_may_switch_the_global_attention_but_not_the_encoder():
    _, targs = ph.load_policy(PROPOSED)
    sizes = ph_sizes(targs)
    args, _, _, weights = ph.prepare_run(ph.Args(init_from=PROPOSED, **{**sizes, "global_attention": "kernel"}), 1)
    agent = ph.Agent(args)
    agent.load_state_dict(weights)  # the same parameters; only the global term differs
    paper = ph.Agent(targs)
    paper.load_state_dict(weights)
    obs, _ = real_obs()
    assert not torch.allclose(logits(agent, obs), logits(paper, obs))
