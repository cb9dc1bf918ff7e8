"""Parts of the graph kept between decisions and updated where the map changed equal a from-scratch build at every
decision of whole episodes, on every scene family and on a map file."""

import numpy as np
import pytest

from explore_env.env import HetGraphExploreEnv
from explore_env.episode import run_episode
from explore_env.planners import make_planner
from explore_env.scenes import SCENES
from explore_env.skeleton import ESDFCache, esdf


@pytest.mark.parametrize("decision_hz", [2.0, None])
@pytest.mark.parametrize("scene", SCENES)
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


def test_the_kept_esdf_follows_cells_that_close_and_open_anywhere():
    """Random edits of a random belief: obstacles appearing (distances shrink), unknown turning free far from
    every obstacle (distances grow past the old maximum), edits on the map's edge."""
    from explore_env.maps import FREE, OCCUPIED, UNKNOWN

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
