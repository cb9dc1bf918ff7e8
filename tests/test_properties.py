"""Property-based tests (hypothesis) of the whole env: random scenes, sizes, resolutions, LiDAR ranges, decision
frequencies and start cells. At every decision of a random masked episode the graph must hold its invariants,
checked against the env's own belief map by obvious brute-force code:

- every node lies in a known-free cell;
- no edge passes through an occupied or unknown cell (the segment, or each leg of a bridge's polyline,
  sampled densely);
- every offered action is a node reachable from the robot along kept edges, with the path length it reports;

and every episode ends (terminated or truncated at its horizon), without an exception.
"""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from explore_env.env import HetGraphExploreEnv
from explore_env.world.mapio import save_ros
from explore_env.world.maps import FREE, GridMap, clearance_map, largest_free_component
from explore_env.world.scenes import SCENES, make_scene

HORIZON = 60  # decisions per episode: keeps the file well under a minute


def cells_of(xy, res_m):
    return np.floor(np.asarray(xy)[..., ::-1] / res_m).astype(int)


def edges_are_free(belief, pos, edges, res_m, via=None):
    """Sample every edge at 8 points per cell of its length; every sample's cell must be FREE.
    A bridge (``via``) is checked leg by leg along its polyline."""
    if len(edges) == 0:
        return True
    legs = [leg for e in map(tuple, edges) if via and e in via for leg in zip(via[e][:-1], via[e][1:])]
    straight = np.array([e for e in map(tuple, edges) if not via or e not in via], np.int64).reshape(-1, 2)
    a = np.concatenate([pos[straight[:, 0]], np.array([p for p, _ in legs]).reshape(-1, 2)])
    b = np.concatenate([pos[straight[:, 1]], np.array([q for _, q in legs]).reshape(-1, 2)])
    k = int(np.linalg.norm(b - a, axis=1).max() / res_m * 8) + 2
    t = np.linspace(0.0, 1.0, k)[None, :, None]
    rc = cells_of(a[:, None] + t * (b - a)[:, None], res_m)
    return bool((belief[rc[..., 0], rc[..., 1]] == FREE).all())


def check_invariants(env, obs):
    g, belief, res = env.unwrapped.graph, env.unwrapped.belief, env.unwrapped.res_m
    n = int(obs["node_mask"].sum())
    assert n == g.n
    rc = cells_of(g.pos, res)
    assert (belief[rc[:, 0], rc[:, 1]] == FREE).all(), "a node lies outside known free space"
    assert edges_are_free(belief, g.pos, g.edges, res, g.via), "an edge crosses an occupied or unknown cell"
    for (i, j), poly in g.via.items():
        assert np.allclose(poly[0], g.pos[i]) and np.allclose(poly[-1], g.pos[j])
    edges = {tuple(e) for e in g.edges}
    offered = np.flatnonzero(obs["action_mask"])
    assert len(offered) > 0
    for v in offered:
        assert v < n and np.isfinite(g.dist[v]) and obs["node_dist"][v] >= 0
        path = g.path_to(int(v))
        assert path[0] == g.robot and path[-1] == v
        assert all((min(p, q), max(p, q)) in edges for p, q in zip(path[:-1], path[1:]))
        assert np.isclose(np.linalg.norm(np.diff(g.path_xy(int(v)), axis=0), axis=1).sum(), g.dist[v])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(
    scene=st.sampled_from(SCENES),
    map_seed=st.integers(0, 2**31 - 1),
    side_m=st.floats(8.0, 16.0),
    res_m=st.sampled_from([0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5]),
    sensor_range_m=st.floats(3.0, 20.0),
    decision_hz=st.sampled_from([None, 0.125, 0.5, 2.0]),
    start_pick=st.integers(0, 2**31 - 1),
    policy_seed=st.integers(0, 2**31 - 1),
)
def test_graph_invariants_hold_and_every_episode_ends(tmp_path_factory, scene, map_seed, side_m, res_m,
                                                      sensor_range_m, decision_hz, start_pick, policy_seed):
    gm = make_scene(scene, map_seed, side_m, side_m, res_m)
    ok = largest_free_component(gm) & (clearance_map(gm) >= 0.25)  # the robot radius
    start_rc = np.argwhere(ok)[start_pick % int(ok.sum())]
    start_xy = tuple(float(v) for v in gm.cell_to_xy(start_rc))
    path = tmp_path_factory.mktemp("map") / "map.yaml"
    save_ros(GridMap(gm.occupied, gm.res_m, start_xy, name="prop"), path)

    env = HetGraphExploreEnv(map_path=str(path), res_m=res_m, sensor_range_m=sensor_range_m,
                             decision_hz=decision_hz, max_decisions=HORIZON)
    obs, info = env.reset(seed=policy_seed)
    assert np.allclose(env.pos, start_xy)
    rng = np.random.default_rng(policy_seed)
    for decisions in range(1, HORIZON + 1):
        check_invariants(env, obs)
        obs, reward, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(obs["action_mask"]))))
        assert np.isfinite(reward)
        if term or trunc:
            break
    assert term or trunc, "the episode did not end at its horizon"
    assert trunc == (not term and decisions == HORIZON)
    assert info["decisions"] == decisions
    env.close()
