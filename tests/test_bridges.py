"""The bridges that connect the graph through doors the robot fits (explore_env.graph.bridges): rooms behind narrow doors
reachable, a bridge driven along its polyline, both ways, drawn through the door, and graphs pickled before bridges
existed brought up to date. The connectivity invariant over whole episodes: tests/test_reach.py."""

import numpy as np
import pytest

from explore_env.env import HetGraphExploreEnv
from explore_env.graph.hetgraph import GraphParams, build_graph
from explore_env.world.maps import FREE
from tests.test_reach import assert_connected, explored, office_corridor, violations

SCANS = [(4.5, 5.0), (14.5, 5.0), (4.5, 8.0), (14.5, 8.0)]  # from the corridor and through both doors


def corridor_graph(door_m=0.8, scans=SCANS, res=0.2):
    """The office corridor of test_reach with two rooms behind doors of ``door_m``, seen by scans from ``scans``
    (not yet entered), and its graph: (res, truth, start, belief, graph)."""
    truth = office_corridor(res, door_m)
    start = np.array([2.0, 3.0])
    belief = explored(truth, start, res, 30.0, scans)
    return res, truth, start, belief, build_graph(belief, start, res, 30.0)


@pytest.mark.parametrize("door_m", [0.8, 1.0, 1.2])
def test_rooms_behind_narrow_doors_are_reachable_in_the_graph(door_m):
    res, truth, start, belief, g = corridor_graph(door_m)
    n = assert_connected(g, belief, start, res)
    room = (g.pos[:, 1] > 7.0) & np.isfinite(g.dist)
    assert room.sum() >= 3 and n >= 5
    assert len(g.via) >= 1  # the doors needed bridges
    without = build_graph(belief, start, res, 30.0, params=GraphParams(bridges=False))
    assert violations(without, belief, start, res)[1] > 0  # straight Delaunay edges alone fail here


def test_a_bridge_is_driven_along_its_polyline_through_the_door():
    res, truth, start, belief, g = corridor_graph(scans=[(4.5, 5.0), (4.5, 8.0)])
    inside = np.flatnonzero((g.pos[:, 1] > 8.0) & (g.pos[:, 0] < 9.5) & np.isfinite(g.dist))
    assert len(inside)
    path = g.path_xy(int(inside[0]))
    s = np.linspace(0, 1, 50)[:, None]
    pts = np.concatenate([a + s * (b - a) for a, b in zip(path[:-1], path[1:])])
    rc = np.floor(pts[:, ::-1] / res).astype(int)
    assert (belief[rc[:, 0], rc[:, 1]] == FREE).all()
    assert np.isclose(np.linalg.norm(np.diff(path, axis=0), axis=1).sum(), g.dist[inside[0]])


def test_a_bridge_reads_both_ways_and_old_pickled_graphs_are_brought_up_to_date():
    import pickle

    from explore_env.training.resume import upgrade_env_state

    res, truth, start, belief, g = corridor_graph()
    (i, j), poly = next(iter(g.via.items()))
    assert i < j and np.allclose(poly[0], g.pos[i]) and np.allclose(poly[-1], g.pos[j])
    e = int(np.flatnonzero((g.edges[:, 0] == i) & (g.edges[:, 1] == j))[0])
    assert np.isclose(g.weights[e], np.linalg.norm(np.diff(poly, axis=0), axis=1).sum())
    state = dict(g.__dict__)
    del state["via"], state["weights"]  # as pickled before bridges existed
    old = type(g).__new__(type(g))
    old.__dict__.update(state)
    env = HetGraphExploreEnv(scene="maze", map_side_m=12, res_m=0.4)
    env.reset(seed=0)
    env.graph = old
    upgrade_env_state(env)  # what resume.restore_env does to an env pickled then
    assert old.via == {} and np.allclose(old.weights, np.linalg.norm(old.pos[old.edges[:, 0]] - old.pos[old.edges[:, 1]],
                                                                     axis=1))
    assert pickle.loads(pickle.dumps(g)).via.keys() == g.via.keys()


def test_frames_draw_bridges_along_their_polylines():
    from explore_env.render import draw_frame

    res, truth, start, belief, g = corridor_graph()
    img = draw_frame(truth, belief, g, None, res)[::-1]  # back to row 0 at the bottom
    bridge_px = np.all(img == (120, 160, 230), axis=2)
    assert bridge_px.any()
    rc = np.argwhere(bridge_px)
    assert (belief[rc[:, 0], rc[:, 1]] == FREE).all()  # drawn through the door, not across walls
