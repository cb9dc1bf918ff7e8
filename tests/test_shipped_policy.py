"""The shipped checkpoints load and complete an episode on each scene (small size)."""

import os

import gymnasium as gym
import pytest

import explore_env  # noqa: F401
from explore_env.episode import run_episode
from explore_env.planners.policy import PolicyPlanner

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = {  # file under checkpoints/ -> its Table I row label
    "proposed.pt": "Proposed",
    "proposed_v1.pt": "Proposed",
    "drle_like.pt": "DRLE-like",
    "proposed_imitate.pt": "Proposed",
    "proposed_long.pt": "Proposed",
}


@pytest.mark.parametrize("scene", ["pillars", "partitions", "maze"])
@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_policy_completes_an_episode(name, scene):
    planner = PolicyPlanner(os.path.join(ROOT, "checkpoints", name))
    assert planner.label == SHIPPED[name]
    env = gym.make("explore_env/HetGraphExplore-v0", scene=scene, map_side_m=20.0, sensor_range_m=10.0,
                   **planner.env_kwargs)
    rec = run_episode(env, planner, seed=7)  # raises if a masked action is ever chosen
    assert rec["completed"] and rec["coverage"] >= 0.95 and not rec["truncated"]
