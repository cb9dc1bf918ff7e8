"""Graph construction: collision-free Delaunay edges, reachable actions, observation packing."""

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from explore_env.graph.edges import delaunay_edges
from explore_env.graph.hetgraph import (
    ROBOT,
    VIEWPOINT,
    build_graph,
    dropped_edges,
    homogeneous,
    max_edges,
    observation,
)
from explore_env.world.lidar import scan
from explore_env.world.maps import FREE


def explored_belief(seed, h=70, w=70, n_obst=12):
    """A random true map, and the belief after two scans from a free start."""
    rng = np.random.default_rng(seed)
    truth = np.zeros((h, w), bool)
    truth[:2], truth[-2:], truth[:, :2], truth[:, -2:] = True, True, True, True
    for _ in range(n_obst):
        r, c = rng.integers(2, h - 8), rng.integers(2, w - 8)
        truth[r : r + rng.integers(2, 8), c : c + rng.integers(2, 8)] = True
    free = np.argwhere(~truth)
    start = free[rng.integers(len(free))]
    xy = np.array([(start[1] + 0.5) * 0.2, (start[0] + 0.5) * 0.2])
    belief = np.zeros((h, w), np.int8)
    scan(truth, belief, xy, 6.0, 0.2)
    belief[start[0], start[1]] = FREE
    return truth, belief, xy


def brute_edge_ok(belief, a, b, res_m):
    """Sample the segment densely; every sampled cell must be FREE."""
    n = int(np.linalg.norm(b - a) / res_m * 40) + 2
    ts = np.linspace(0, 1, n)
    pts = a[None] + ts[:, None] * (b - a)[None]
    rc = np.floor(pts[:, ::-1] / res_m).astype(int)
    return bool((belief[rc[:, 0], rc[:, 1]] == FREE).all())


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_no_kept_edge_crosses_an_occupied_or_unknown_cell(seed):
    _, belief, xy = explored_belief(seed)
    g = build_graph(belief, xy, 0.2, 6.0)
    for i, j in g.edges:
        legs = g.via.get((i, j), g.pos[[i, j]])  # a bridge: every straight leg of its polyline
        assert np.allclose(legs[0], g.pos[i]) and np.allclose(legs[-1], g.pos[j])
        for a, b in zip(legs[:-1], legs[1:]):
            assert brute_edge_ok(belief, a, b, 0.2)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_every_offered_viewpoint_is_reachable_along_kept_edges(seed):
    _, belief, xy = explored_belief(seed)
    g = build_graph(belief, xy, 0.2, 6.0)
    edges = {tuple(e) for e in g.edges}
    for v in g.reachable_viewpoints:
        path = g.path_to(v)
        assert path[0] == g.robot and path[-1] == v
        for a, b in zip(path[:-1], path[1:]):
            assert (min(a, b), max(a, b)) in edges
        assert np.isclose(np.sum(np.linalg.norm(np.diff(g.path_xy(v), axis=0), axis=1)), g.dist[v])


def test_nodes_lie_in_known_free_space_with_the_paper_attributes():
    _, belief, xy = explored_belief(3)
    g = build_graph(belief, xy, 0.2, 6.0)
    rc = np.floor(g.pos[:, ::-1] / 0.2).astype(int)
    assert (belief[rc[:, 0], rc[:, 1]] == FREE).all()
    assert g.node_type[g.robot] == ROBOT and np.allclose(g.pos[g.robot], xy)
    vp = g.node_type == VIEWPOINT
    assert vp.any()
    assert (g.attr[vp, 1] > 0).all() and (g.attr[~vp, 1] == 0).all()
    sk = g.node_type == 2
    assert (g.attr[sk, 0] > 0).all() and (g.attr[~sk, 0] == 0).all()


def test_delaunay_handles_degenerate_inputs():
    assert delaunay_edges(np.zeros((1, 2))).shape == (0, 2)
    assert len(delaunay_edges(np.array([[0.0, 0.0], [1.0, 0.0]]))) == 1
    line = np.stack([np.arange(5.0), np.zeros(5)], 1)
    assert len(delaunay_edges(line)) == 4
    dup = np.array([[0.0, 0], [1, 0], [0, 1], [1, 1], [1, 1]])
    e = delaunay_edges(dup)
    assert set(np.unique(e)) == set(range(5))  # the duplicate is joined too


def test_overflow_keeps_robot_and_viewpoints_and_never_exceeds_max_nodes():
    _, belief, xy = explored_belief(5)
    full = build_graph(belief, xy, 0.2, 6.0)
    cap = max(full.viewpoints.size + 3, 10)
    assert full.n > cap
    g = build_graph(belief, xy, 0.2, 6.0, max_nodes=cap)
    assert g.n == cap and g.dropped == full.n - cap
    assert g.node_type[g.robot] == ROBOT
    assert (g.node_type == VIEWPOINT).sum() == full.viewpoints.size


def test_observation_is_padded_and_homogeneous_variant_has_one_type():
    _, belief, xy = explored_belief(7)
    g = build_graph(belief, xy, 0.2, 6.0)
    mask = np.zeros(g.n, np.int8)
    mask[g.reachable_viewpoints] = 1
    o = observation(g, 600, mask)
    assert o["node_features"].shape == (600, 4) and o["edge_index"].shape == (2, 1800)
    assert o["node_mask"].sum() == g.n and o["edge_mask"].sum() == len(g.edges)
    assert (o["action_mask"][g.n :] == 0).all()
    h = homogeneous(g)
    oh = observation(h, 600, mask, homo=True)
    assert (oh["node_type"] == 0).all()
    assert (oh["node_features"][:, 2] == 0).all()
    assert np.allclose(oh["node_features"][: g.n, 3], np.where(g.node_type == VIEWPOINT, g.attr[:, 1], 0))
    assert dropped_edges(g, 600) == 0


def test_edges_beyond_the_observation_slots_are_counted_as_dropped():
    _, belief, xy = explored_belief(7)
    g = build_graph(belief, xy, 0.2, 6.0)
    # the same graph with every edge listed twice: more edges than the 3 * n slots
    doubled = dataclasses.replace(g, edges=np.concatenate([g.edges, g.edges]))
    assert 2 * len(g.edges) > max_edges(g.n)
    assert dropped_edges(doubled, g.n) == 2 * len(g.edges) - 3 * g.n
    o = observation(doubled, g.n, np.ones(g.n, np.int8))
    assert o["edge_mask"].sum() == 3 * g.n and (o["edge_index"][:, : len(g.edges)] == g.edges.T).all()


def test_triangle_and_scipy_backends_give_the_same_delaunay_edges():
    rng = np.random.default_rng(0)
    pts = rng.random((400, 2)) * 50
    a = delaunay_edges(pts, "scipy")
    b = delaunay_edges(pts, "triangle")
    assert {tuple(e) for e in a} == {tuple(e) for e in b}
    with pytest.raises(ValueError, match="backend"):
        delaunay_edges(pts, "cgal")
