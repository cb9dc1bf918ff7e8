"""explore_env: the simulated world for learned exploration on heterogeneous graphs.

Importing the package registers the gymnasium environment
``explore_env/HetGraphExplore-v0`` (class :class:`explore_env.env.HetGraphExploreEnv`).
"""

from gymnasium.envs.registration import register, registry

ENV_ID = "explore_env/HetGraphExplore-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="explore_env.env:HetGraphExploreEnv")

__all__ = ["ENV_ID"]
