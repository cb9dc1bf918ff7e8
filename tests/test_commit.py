"""Commitment to the goal being driven to (PolicyPlanner(commit=K), table1.py --policy-commit K): the rule on
hand-made logits at its boundary, and in an episode: commitment 1 is the network alone, a very large one keeps
every goal the robot is still driving to."""

import math

import gymnasium as gym
import numpy as np
import pytest

import explore_env  # noqa: F401  (registers the env)
from explore_env.planners.policy import PolicyPlanner, committed_choice


def obs_with(prev=None, valid=(0, 1, 2, 3), n=6):
    mask = np.zeros(n, np.int8)
    mask[list(valid)] = 1
    pg = np.zeros(n, np.int8)
    if prev is not None:
        pg[prev] = 1
    return dict(action_mask=mask, prev_goal=pg)


LOGITS = np.array([0.0, 2.0, 2.0 - math.log(3.0), -1.0, -1e30, -1e30])  # node 1 is 3x as probable as node 2


@pytest.mark.parametrize("commit, want", [(1.0, 1), (2.9, 1), (3.0 + 1e-9, 2), (100.0, 2)])
def test_the_goal_is_kept_while_the_favourite_is_at_most_commit_times_as_probable(commit, want):
    assert committed_choice(LOGITS, obs_with(prev=2), commit) == want


def test_without_a_goal_being_driven_to_or_with_an_invalid_one_the_favourite_is_chosen():
    assert committed_choice(LOGITS, obs_with(prev=None), 1e9) == 1
    assert committed_choice(LOGITS, obs_with(prev=4), 1e9) == 1  # marked but not a valid action
    assert committed_choice(LOGITS, obs_with(prev=1), 1.0) == 1  # the goal is the favourite
    tie = np.array([1.0, 1.0, 0.0, 0.0, -1e30, -1e30])
    assert committed_choice(tie, obs_with(prev=1), 1.0) == 1  # a tie keeps the goal


def test_a_bad_commitment_is_refused_by_name():
    for bad in (0.5, 0.0, -1.0, "2", float("nan")):
        with pytest.raises(ValueError, match="commit must be None or a number of at least 1"):
            PolicyPlanner(None, commit=bad)


def drive(planner, seed=3, steps=60):
    env = gym.make("explore_env/HetGraphExplore-v0", scene="pillars", map_side_m=30, res_m=0.4)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(steps):
        logits = planner.logits(obs)
        a = planner(env.unwrapped, obs)
        prev = np.flatnonzero(obs["prev_goal"] & obs["action_mask"])
        out.append((a, int(np.argmax(logits)), int(prev[0]) if len(prev) else None))
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break
    env.close()
    return out


def test_in_an_episode_commitment_1_is_the_network_alone_and_a_huge_one_keeps_every_goal_on_the_way():
    alone = drive(PolicyPlanner(None, commit=1.0))
    assert all(a == best or prev == a for a, best, prev in alone)
    plain = drive(PolicyPlanner(None))
    assert [a for a, _, _ in plain] == [a for a, _, _ in alone]  # no exact ties here: the same episode
    kept = drive(PolicyPlanner(None, commit=1e12))
    assert all(a == prev for a, _, prev in kept if prev is not None)
    assert any(prev is not None for _, _, prev in kept)  # the rule was exercised


def test_paired_keeps_a_committed_row_apart_from_the_same_checkpoint():
    from benchmarks.paired import method_key

    assert method_key(dict(method="policy", checkpoint="a/p.pt")) == "p.pt"
    assert method_key(dict(method="policy", checkpoint="a/p.pt", commit=None)) == "p.pt"
    assert method_key(dict(method="policy", checkpoint="a/p.pt", commit=4.0)) == "p.pt+commit4"
    assert method_key(dict(method="fael", checkpoint=None, commit=None)) == "fael"
