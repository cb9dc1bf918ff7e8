"""The shipped checkpoint loads and completes an episode on each scene (small size)."""

import os

import gymnasium as gym
import pytest

import explore_env  # noqa: F401
from explore_env.planners import make_planner, run_episode

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = os.path.join(ROOT, "checkpoints", "proposed.pt")


@pytest.mark.parametrize("scene", ["pillars", "partitions", "maze"])
def test_shipped_policy_completes_an_episode(scene):
    planner = make_planner("policy", checkpoint=SHIPPED)
    assert planner.label == "Proposed"
    env = gym.make("explore_env/HetGraphExplore-v0", scene=scene, map_side_m=20.0, sensor_range_m=10.0,
                   **planner.env_kwargs)
    rec = run_episode(env, planner, seed=7)  # raises if a masked action is ever chosen
    assert rec["completed"] and rec["coverage"] >= 0.95 and not rec["truncated"]
