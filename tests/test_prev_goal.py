"""The previous goal in the observation ("prev_goal"), and that the shipped network does not read it. (The network
input that read the flag, --goal-memory, and the kernel global attention, --global-attention kernel, were measured
not to help and removed: docs/training/issue17.)"""

import os

import gymnasium as gym
import numpy as np
import torch

import explore_env  # noqa: F401
import ppo_hetgraph as ph
from explore_env.decision import PREV_GOAL_M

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


def test_the_shipped_network_does_not_read_the_previous_goal():
    agent, _ = ph.load_policy(PROPOSED)
    obs, moved = real_obs()
    assert torch.equal(logits(agent, obs), logits(agent, moved))
