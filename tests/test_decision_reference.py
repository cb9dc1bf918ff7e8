"""One decision's pieces (explore_env.decision), shared by the env and the online explorer, against references that
share none of their code: the scanned disc cell by cell over the whole grid, the masks by their definitions, the
observation by the graph module's own builder, and the route choice by its rule."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from explore_env.decision import (
    PREV_GOAL_M,
    action_mask,
    decision_observation,
    mark_scanned,
    mask_blacklisted,
    route_to,
)
from explore_env.graph.hetgraph import build_graph, homogeneous, observation
from explore_env.world.maps import FREE, OCCUPIED


@settings(max_examples=80, deadline=None)
@given(st.floats(-1.0, 9.0), st.floats(-1.0, 7.0), st.sampled_from([0.3, 0.5, 1.2]), st.sampled_from([0.1, 0.2, 0.4]),
       st.integers(0, 10**6))
def test_mark_scanned_sets_exactly_the_cells_whose_centres_lie_in_the_disc_and_keeps_the_rest(x, y, visited, res,
                                                                                           seed):
    H, W = 7 * round(1 / res) // 1, 8 * round(1 / res) // 1
    before = np.random.default_rng(seed).random((H, W)) < 0.1
    grid = before.copy()
    mark_scanned(grid, (x, y), visited, res)
    rows, cols = np.indices((H, W))
    d = np.hypot((rows + 0.5) * res - y, (cols + 0.5) * res - x)
    inside, outside = d <= visited - 1e-9, d > visited + 1e-9  # a centre on the circle may go either way
    assert (grid[inside | before]).all()
    assert np.array_equal(grid[outside], before[outside])


def test_mark_scanned_at_the_grids_corners_marks_what_lies_on_the_grid():
    grid = np.zeros((10, 10), bool)
    mark_scanned(grid, (0.0, 0.0), 0.5, 0.2)
    assert grid[0, 0] and grid[1, 1] and not grid[2, 2] and grid.sum() == 4  # centres within 0.5 m of 0, 0
    grid = np.zeros((10, 10), bool)
    mark_scanned(grid, (2.0, 2.0), 0.5, 0.2)  # the far corner
    assert grid[9, 9] and grid[8, 8] and grid.sum() == 4
    grid = np.zeros((10, 10), bool)
    for off in [(-1.0, 1.0), (1.0, -1.0), (-0.8, -0.8), (3.0, 1.0), (1.0, 3.0)]:  # discs off the grid: nothing
        mark_scanned(grid, off, 0.3, 0.2)
    assert not grid.any()


class G:
    """The fields the masks read, set by hand."""

    def __init__(self, n, robot=0, dist=None, reachable=(), pos=None):
        self.n, self.robot = n, robot
        self.dist = np.zeros(n) if dist is None else np.asarray(dist, float)
        self.reachable_viewpoints = np.asarray(reachable, np.int64)
        self.pos = np.zeros((n, 2), np.float32) if pos is None else np.asarray(pos, np.float32)


def test_action_masks_by_their_definitions():
    g = G(5, robot=1, dist=[3.0, 0.0, np.inf, 2.0, np.inf], reachable=[0, 1, 3])
    m, none_left = action_mask(g, "viewpoint")
    assert m.dtype == np.int8 and m.tolist() == [1, 0, 0, 1, 0] and not none_left  # the robot's own node never
    m, _ = action_mask(g, "none")
    assert m.dtype == np.int8 and m.tolist() == [1, 1, 0, 1, 0]  # every reachable node
    empty = G(4, robot=2, dist=[np.inf] * 4, reachable=[])
    for kind in ("viewpoint", "none"):
        m, none_left = action_mask(empty, kind)
        assert m.tolist() == [0, 0, 1, 0] and none_left  # nothing valid: staying put, and no viewpoint is left
    one = G(3, robot=0, dist=[0.0, 1.0, 2.0], reachable=[2])
    assert action_mask(one, "viewpoint")[1] is False  # one reachable viewpoint: something is left


def test_mask_blacklisted_counts_nothing_without_discs_and_a_node_on_the_circle_is_inside():
    g = G(4, robot=0, pos=[[0, 0], [1, 0], [3, 0], [0, 2]])
    mask = np.array([0, 1, 1, 1], np.int8)
    assert mask_blacklisted(g, mask, []) == 0 and mask.tolist() == [0, 1, 1, 1]
    assert mask_blacklisted(g, mask, [(2.0, 0.0, 1.0)]) == 2 and mask.tolist() == [0, 0, 0, 1]  # both at 1.0 m
    assert mask_blacklisted(g, mask, [(0.0, 2.0, 0.5)]) == 1 and mask.tolist() == [1, 0, 0, 0]  # all gone: stay
    assert mask.dtype == np.int8


@pytest.fixture(scope="module")
def graph():
    belief = np.full((40, 40), FREE, np.int8)
    belief[:, 30:] = -1  # unknown beyond x = 6 m: frontiers and viewpoints
    belief[10:12, 5:20] = OCCUPIED
    return build_graph(belief, np.array([2.0, 2.0]), 0.2, 5.0, 256)


@pytest.mark.parametrize("kind", ["hetero", "homo"])
def test_the_observation_is_the_graph_modules_own_with_the_goal_being_driven_to_marked(graph, kind):
    g = graph
    mask, _ = action_mask(g, "viewpoint")
    obs = decision_observation(g, 256, mask, kind)
    ref = observation(homogeneous(g) if kind == "homo" else g, 256, mask, homo=kind == "homo")
    for k, v in ref.items():
        assert np.array_equal(obs[k], v), k
    assert obs["prev_goal"].dtype == np.int8 and not obs["prev_goal"].any()
    v = int(np.flatnonzero(mask)[0])
    on_circle = g.pos[v].astype(float) + [PREV_GOAL_M, 0.0]  # exactly PREV_GOAL_M from the node: still it
    near = [u for u in np.flatnonzero(mask) if np.hypot(*(g.pos[u] - on_circle)) < PREV_GOAL_M]
    if not near:
        marked = decision_observation(g, 256, mask, kind, on_circle)["prev_goal"]
        assert np.flatnonzero(marked).tolist() == [v]
    far = g.pos[v].astype(float) + [PREV_GOAL_M + 1e-3, 0.0]
    if not [u for u in np.flatnonzero(mask) if np.hypot(*(g.pos[u] - far)) <= PREV_GOAL_M]:
        assert not decision_observation(g, 256, mask, kind, far)["prev_goal"].any()


class R:
    """A graph whose shortest path to any node is a given polyline."""

    def __init__(self, path, goal):
        self._path = np.asarray(path, float)
        self.pos = np.asarray([goal], np.float32)

    def path_xy(self, a):
        return self._path


def test_the_route_keeps_the_rest_of_the_driven_route_only_for_the_same_goal_when_it_is_shorter():
    goal = (4.0, 0.0)
    g = R([[0, 0], [0, 3], [4, 0]], goal)  # 3 + 5 = 8 m
    shorter = (np.asarray(goal, np.float32), np.array([[0, 0], [4, 0]], float))  # 4 m
    assert route_to(g, 0, shorter) is shorter[1]
    longer = (np.asarray(goal, np.float32), np.array([[0, 0], [0, 5], [4, 0]], float))
    assert route_to(g, 0, longer) is g._path
    same = (np.asarray(goal, np.float32), np.array([[0, 0], [0, 3], [4, 0]], float))  # equal: the graph's path
    assert route_to(g, 0, same) is g._path
    hair = (np.asarray(goal, np.float32), np.array([[0, 0], [0, 3], [4, 0]], float) * (1 - 1e-13))
    assert route_to(g, 0, hair) is g._path  # shorter by less than the tolerance: the graph's path
    other = (np.asarray((4.0, 0.5), np.float32), shorter[1])
    assert route_to(g, 0, other) is g._path  # another goal's route is never kept
    assert route_to(g, 0, None) is g._path
    bent = (np.asarray(goal, np.float32), np.array([[0, 0], [2, 3], [4, 0]], float))  # 7.2 m: shorter overall,
    assert route_to(g, 0, bent) is bent[1]                                             # not at its first leg
    assert math.isclose(float(np.sum(np.hypot(*np.diff(bent[1], axis=0).T))), 2 * math.hypot(2, 3))
