"""Parts of the graph kept between decisions and updated where the map changed equal a from-scratch build at every
decision of whole episodes, on every scene family and on a map file."""

import numpy as np
import pytest

from explore_env.env import HetGraphExploreEnv
from explore_env.episode import run_episode
from explore_env.graph.hetgraph import build_graph
from explore_env.graph.skeleton import ESDFCache, esdf
from explore_env.graph.viewpoints import GainCache, gain_m2
from explore_env.planners.classical import make_planner
from explore_env.world.scenes import SCENES

# the floor-plan families are the heaviest cases (about 25 s of the fast suite's worker time): full suite only
FAMILIES = [pytest.param(s, marks=pytest.mark.slow) if s in ("office", "warehouse") else s for s in SCENES]


@pytest.mark.parametrize("decision_hz", [2.0, None])
@pytest.mark.parametrize("scene", FAMILIES)
def test_the_kept_esdf_equals_a_fresh_one_at_every_decision(scene, decision_hz):
    env = HetGraphExploreEnv(scene=scene, map_side_m=32.0, sensor_range_m=8.0, decision_hz=decision_hz)
    shares = []

    def check(u, obs, action):
        fresh = esdf(u.belief, u.res_m)
        kept = u._esdf.cells * np.float32(u.res_m)
        assert kept.dtype == fresh.dtype and np.array_equal(kept, fresh), u.decisions
        shares.append(u._esdf.last_window_share)

    rec = run_episode(env, make_planner("fael"), seed=5, on_step=check)
    assert rec["decisions"] == len(shares) > 5
    assert min(shares) < 0.5  # the window path ran, not only full rebuilds


@pytest.mark.parametrize("scene", FAMILIES)
def test_the_graph_built_with_the_kept_parts_equals_a_fresh_build_at_every_decision(scene):
    env = HetGraphExploreEnv(scene=scene, map_side_m=32.0, sensor_range_m=10.0, decision_hz=2.0)
    reuse, axis_share = [], []

    def check(u, obs, action):
        g = u.graph
        fresh = build_graph(u.belief, u.pos, u.res_m, u.sensor_range_m, u.max_nodes, u.graph_params, u.scanned_from)
        for name in ("pos", "node_type", "attr", "edges", "weights", "dist"):
            assert np.array_equal(getattr(g, name), getattr(fresh, name)), (u.decisions, name)
        reuse.append(u._gains.last_reuse_share)
        axis_share.append(max(u._axis.last_window_share, u._boundaries.last_window_share))

    rec = run_episode(env, make_planner("fael"), seed=5, on_step=check)
    assert rec["decisions"] == len(reuse) > 5
    assert np.median(reuse) > 0.2  # most decisions took rays from the one before
    assert np.median(axis_share) < 0.5  # most decisions redid the axis and the boundaries on a window, not all


def test_the_kept_gains_follow_random_edits_and_candidates_that_come_and_go():
    """Random edits of a random belief (walls, unknown, free, on the map's edge), a candidate set that
    changes every call, axis-parallel rays (60 rays include 0 and 90 degrees only at half-steps, so 4 rays
    as well), and a range past the map: the kept rays give the fresh floats."""
    from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN

    rng = np.random.default_rng(1)
    belief = np.full((96, 80), UNKNOWN, np.int8)
    belief[20:70, 10:60] = FREE
    belief[rng.random(belief.shape) < 0.01] = OCCUPIED
    for n_rays in (60, 4):
        cache, used = GainCache(), []
        for k in range(50):
            r, c = rng.integers(0, 96), rng.integers(0, 80)
            h, w = rng.integers(1, 8, 2)
            belief[r:r + h, c:c + w] = rng.choice([FREE, OCCUPIED, UNKNOWN], p=[0.5, 0.2, 0.3])
            cells = np.argwhere(belief == FREE)
            cells = cells[rng.random(len(cells)) < 0.05]
            kept = gain_m2(belief, cells, 30.0, 0.2, n_rays, 2, cache=cache)
            assert np.array_equal(kept, gain_m2(belief, cells, 30.0, 0.2, n_rays, 2)), (n_rays, k)
            used.append(cache.last_reuse_share)
        assert max(used) > 0.1


def test_the_kept_esdf_follows_cells_that_close_and_open_anywhere():
    """Random edits of a random belief: obstacles appearing (distances shrink), unknown turning free far from
    every obstacle (distances grow past the old maximum), edits on the map's edge."""
    from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN

    rng = np.random.default_rng(0)
    belief = np.full((90, 70), FREE, np.int8)
    belief[rng.random(belief.shape) < 0.02] = OCCUPIED
    belief[:30, :30] = UNKNOWN
    cache = ESDFCache(0.2)
    for k in range(60):
        r, c = rng.integers(0, 90), rng.integers(0, 70)
        h, w = rng.integers(1, 12, 2)
        belief[r:r + h, c:c + w] = rng.choice([FREE, OCCUPIED, UNKNOWN], p=[0.6, 0.2, 0.2])
        assert np.array_equal(cache.update(belief), esdf(belief, 0.2)), k


def test_bench_incremental_times_both_and_writes_json(tmp_path):
    import json

    from benchmarks import bench_incremental

    out = tmp_path / "b.json"
    res = bench_incremental.main(bench_incremental.Args(scenes=["maze"], decisions=4, out=str(out), pin=False))
    r = json.loads(out.read_text())["scenes"]["maze"]
    assert r["decisions"] == 4 and r["esdf_fresh_ms"]["median"] > 0 and r["esdf_kept_ms"]["median"] > 0
    assert res["scenes"]["maze"]["window_share"]["median"] <= 1.0
    assert r["gain_calls"] >= 4 and r["gains_fresh_ms"]["median"] > 0 and r["gains_kept_ms"]["median"] > 0
    assert 0.0 <= r["ray_reuse_share"]["median"] <= 1.0
    for stage in ("axis", "boundaries"):
        assert r[f"{stage}_fresh_ms"]["median"] > 0 and r[f"{stage}_kept_ms"]["median"] > 0
        assert 0.0 <= r[f"{stage}_window_share"]["median"] <= 1.0


def test_the_kept_medial_axis_follows_random_edits():
    """Random edits of a random free mask (blocks opening and closing, on the grid's edge too), the thinning
    distance its own distance transform (many ties) or noise redrawn where edited: the axis thinned again in a
    window equals a thinning of the whole grid, and both the window and the widened-window paths ran."""
    from scipy import ndimage as ndi

    from explore_env.graph.axis import AxisCache, medial_axis

    rng = np.random.default_rng(2)
    for kind in ("edt", "noise"):
        free = rng.random((70, 90)) < 0.9
        free[:20, :25] = False
        noise = rng.random(free.shape)
        cache, shares, widened = AxisCache(), [], 0
        for k in range(80):
            r, c = rng.integers(0, 70), rng.integers(0, 90)
            h, w = rng.integers(1, 7, 2)
            free[r:r + h, c:c + w] = rng.random() < 0.6
            noise[r:r + h, c:c + w] = rng.random((len(noise[r:r + h]), len(noise[0, c:c + w])))
            dist = ndi.distance_transform_edt(free) if kind == "edt" else np.where(free, noise, 0.0)
            dist = dist.astype(np.float32)
            fresh = medial_axis(free, dist)
            kept = cache.update(free, dist)
            assert np.array_equal(kept, fresh), (kind, k)
            shares.append(cache.last_window_share)
            widened += cache.last_widenings
        assert min(shares) < 0.2 and widened > 0, (kind, shares)


def test_the_kept_boundaries_follow_random_edits():
    """Random edits of a random belief, on the grid's edge too, with block sizes that do not divide the grid:
    the kept masks and node cells equal the fresh ones."""
    from explore_env.graph.boundaries import BoundaryCache, boundary_masks, thin_cells
    from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN

    rng = np.random.default_rng(4)
    belief = np.full((53, 67), UNKNOWN, np.int8)
    belief[5:45, 8:60] = FREE
    cache, shares = BoundaryCache(), []
    for k in range(60):
        r, c = rng.integers(0, 53), rng.integers(0, 67)
        h, w = rng.integers(1, 6, 2)
        belief[r:r + h, c:c + w] = rng.choice([FREE, OCCUPIED, UNKNOWN], p=[0.5, 0.2, 0.3])
        f, b = boundary_masks(belief)
        want = (f, b, thin_cells(f, 5)[0], thin_cells(b & ~f, 4)[0])
        got = cache.update(belief, 5, 4)
        assert all(np.array_equal(x, y) for x, y in zip(want, got)), k
        shares.append(cache.last_window_share)
    assert 0 < np.median(shares) < 0.3


def test_kept_parts_left_from_another_episode_still_give_the_fresh_graph():
    """A resumed env (its state unpickled over a freshly reset one) may hold caches from another map: every kept
    stage compares with what it holds, so the graph still equals a fresh build."""
    a = HetGraphExploreEnv(scene="pillars", map_side_m=30.0, sensor_range_m=10.0, decision_hz=2.0)
    b = HetGraphExploreEnv(scene="pillars", map_side_m=30.0, sensor_range_m=10.0, decision_hz=2.0)
    pa, pb = make_planner("nearest_frontier"), make_planner("nearest_frontier")
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=2)
    pa.reset(a)
    pb.reset(b)
    for _ in range(8):
        oa, *_ = a.step(pa(a, oa))
        ob, *_ = b.step(pb(b, ob))
    assert a.belief.shape == b.belief.shape and not np.array_equal(a.belief, b.belief)
    a._esdf, a._gains, a._axis, a._boundaries = b._esdf, b._gains, b._axis, b._boundaries
    a._rebuild()
    fresh = build_graph(a.belief, a.pos, a.res_m, a.sensor_range_m, a.max_nodes, a.graph_params, a.scanned_from)
    for name in ("pos", "node_type", "attr", "edges", "weights", "dist"):
        assert np.array_equal(getattr(a.graph, name), getattr(fresh, name)), name
