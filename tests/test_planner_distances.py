"""Which distance a classical planner's choice and horizon use, on a graph whose answer is known by construction."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

import explore_env  # noqa: F401
from explore_env.graph.hetgraph import HetGraph, shortest_paths
from explore_env.planners.classical import FAEL, NearestFrontier

torch.set_num_threads(1)


# --------------------------------------------------------------------------- which distance a planner uses

def detour_graph(gain=(10.0, 10.0)):
    """Robot 0 at (0, 0); viewpoint A (1) at (1, 0), 1 m away in a straight line but 13 m by the graph (round a
    wall, through skeleton nodes 3 (0, 6) and 4 (1, 6)); viewpoint B (2) at (3, 0), 3 m by both."""
    pos = np.array([[0, 0], [1, 0], [3, 0], [0, 6], [1, 6]], np.float64)
    types = np.array([4, 3, 3, 2, 2])
    attr = np.zeros((5, 2))
    attr[1, 1], attr[2, 1] = gain
    edges = np.array([[0, 2], [0, 3], [3, 4], [1, 4]])
    dist, pred = shortest_paths(pos, edges, 0)
    g = HetGraph(pos, types, attr, edges, 0, dist, pred)
    env = SimpleNamespace(graph=g, pos=pos[0], res_m=0.2, belief=np.zeros((4, 4), np.int8), sensor_range_m=10.0)
    mask = np.zeros(5, np.int8)
    mask[[1, 2]] = 1
    return env, {"action_mask": mask}


def test_the_detour_graph_is_what_it_says():
    env, _ = detour_graph()
    assert env.graph.dist[1] == pytest.approx(13.0) and env.graph.dist[2] == pytest.approx(3.0)


def test_nearest_frontier_measures_by_graph_path_not_straight_line():
    env, obs = detour_graph()
    p = NearestFrontier()
    p.reset(env)
    assert p(env, obs) == 2


def test_fael_discounts_by_graph_path_and_its_horizon_is_a_graph_radius():
    env, obs = detour_graph()
    p = FAEL(local_radius_m=10.0)
    p.reset(env)
    assert p(env, obs) == 2
    assert 1 not in p.last_route.tolist()  # A is 13 m away by the graph: outside a 10 m horizon
    p = FAEL(local_radius_m=15.0)
    p.reset(env)
    assert p(env, obs) == 2 and 1 in p.last_route.tolist()  # inside a 15 m one, and still second
    # with A worth enough more, it is first even 13 m away: the utility really reads the gain
    env, obs = detour_graph(gain=(400.0, 10.0))
    p = FAEL(local_radius_m=15.0)
    p.reset(env)
    assert p(env, obs) == 1
