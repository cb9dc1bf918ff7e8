"""The env's observation and action spaces (the table in ``explore_env.env.HetGraphExploreEnv``'s docstring)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces


def observation_space(n: int, max_edges: int, num_features: int) -> spaces.Dict:
    """The observation of ``n`` node slots and ``max_edges`` edge slots."""
    big = np.float32(1e6)
    return spaces.Dict(
        {
            "node_features": spaces.Box(-big, big, (n, num_features), np.float32),
            "node_type": spaces.Box(0, 4, (n,), np.int64),
            "node_mask": spaces.Box(0, 1, (n,), np.int8),
            "node_dist": spaces.Box(-1.0, big, (n,), np.float32),
            "edge_index": spaces.Box(0, n - 1, (2, max_edges), np.int64),
            "edge_mask": spaces.Box(0, 1, (max_edges,), np.int8),
            "action_mask": spaces.Box(0, 1, (n,), np.int8),
            "robot_index": spaces.Discrete(n),
            "prev_goal": spaces.Box(0, 1, (n,), np.int8),
        }
    )


class MaskedDiscrete(spaces.Discrete):
    """``Discrete(n)`` whose ``sample()`` draws among the currently valid actions.

    The env writes its action mask into ``valid`` at every decision, so generic tools
    that sample random actions (``gymnasium.utils.env_checker``, random baselines) only
    produce legal ones; an explicit ``mask`` or ``probability`` works as in ``Discrete``.
    """

    def __init__(self, n: int, seed=None):
        super().__init__(n, seed=seed)
        self.valid = np.ones(n, np.int8)

    def sample(self, mask=None, probability=None):
        if mask is None and probability is None:
            mask = self.valid
        return super().sample(mask=mask, probability=probability)
