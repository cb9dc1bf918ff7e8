"""The env's observation and action spaces (the table in ``explore_env.env.HetGraphExploreEnv``'s docstring), and
synthetic observations in that format for the network's tests and benchmarks."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import Delaunay


def observation_space(n: int, max_edges: int, num_features: int, hint: bool = False) -> spaces.Dict:
    """The observation of ``n`` node slots and ``max_edges`` edge slots; ``hint``: with ``fael_hint``
    (``explore_env.decision.fael_hint``)."""
    big = np.float32(1e6)
    extra = {"fael_hint": spaces.Box(0.0, 1.0, (n, 2), np.float32)} if hint else {}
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
            **extra,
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


def synthetic_observation(rng, n_real: int, max_nodes: int, side_m: float = 30.0, homo: bool = False,
                          n_valid: int | None = None) -> dict:
    """One observation in the env's format, not from a map: ``n_real`` nodes uniform in a ``side_m`` square (the
    robot at a random index, random node types and features, Delaunay edges, graph distances from the robot)
    padded to ``max_nodes``; the viewpoints reachable from the robot are the valid actions (or ``n_valid`` random
    nodes). ``homo``: every node of one type. For testing and timing the network without running the env."""
    xy = rng.uniform(0.0, side_m, (n_real, 2)).astype(np.float32)
    tri = Delaunay(xy.astype(np.float64))
    pairs = set()
    for s in tri.simplices:
        for a, b in ((0, 1), (1, 2), (0, 2)):
            i, j = sorted((int(s[a]), int(s[b])))
            pairs.add((i, j))
    edges = np.array(sorted(pairs), dtype=np.int64).T
    types = rng.integers(0, 4, n_real)
    robot = int(rng.integers(n_real))
    types[robot] = 4
    feats = np.zeros((n_real, 4), np.float32)
    feats[:, :2] = xy
    feats[types == 2, 2] = rng.uniform(0.2, 4.0, (types == 2).sum())
    feats[types == 3, 3] = rng.uniform(1.0, 80.0, (types == 3).sum())
    w = np.linalg.norm(xy[edges[0]] - xy[edges[1]], axis=1)
    adj = coo_matrix((w, (edges[0], edges[1])), shape=(n_real, n_real))
    dist = dijkstra(adj, directed=False, indices=robot)
    action = (types == 3) & np.isfinite(dist)
    if n_valid is not None:
        action = np.zeros(n_real, bool)
        action[rng.choice(np.flatnonzero(np.arange(n_real) != robot), n_valid, replace=False)] = True
    if not action.any():
        action[robot] = True
    if homo:
        types[:] = 0
    max_edges = 3 * max_nodes
    obs = dict(
        node_features=np.zeros((max_nodes, 4), np.float32), node_type=np.zeros(max_nodes, np.int64),
        node_mask=np.zeros(max_nodes, np.int8), node_dist=np.full(max_nodes, -1.0, np.float32),
        edge_index=np.zeros((2, max_edges), np.int64), edge_mask=np.zeros(max_edges, np.int8),
        action_mask=np.zeros(max_nodes, np.int8), robot_index=np.int64(robot),
    )
    obs["node_features"][:n_real] = feats
    obs["node_type"][:n_real] = types
    obs["node_mask"][:n_real] = 1
    obs["node_dist"][:n_real] = np.where(np.isfinite(dist), dist, -1.0)
    obs["edge_index"][:, : edges.shape[1]] = edges
    obs["edge_mask"][: edges.shape[1]] = 1
    obs["action_mask"][:n_real] = action
    return obs


def batch(obs_list):
    return {k: np.stack([o[k] for o in obs_list]) for k in obs_list[0]}


def stack_observations(obs_list: list) -> dict:
    """Observations (dicts of arrays) stacked into one batch."""
    return {k: np.stack([o[k] for o in obs_list]) for k in obs_list[0]}
