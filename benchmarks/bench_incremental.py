"""The graph stages kept between decisions against their from-scratch versions, on the beliefs of real episodes.

    python benchmarks/bench_incremental.py                       # paper-size Pillars, Partitions, Maze
    python benchmarks/bench_incremental.py --scenes office --decisions 200

One core (the process pins itself). An episode of the nearest-frontier planner at 2 Hz records its beliefs and
the viewpoint candidates its gains were asked for; then for each decision in turn the fresh and the kept version
of each stage are timed one after the other, so a busy machine slows both alike, and checked equal: the ESDF
(``skeleton.esdf`` against ``skeleton.ESDFCache.update``), the viewpoint gains (``viewpoints.gain_m2``
against the same with a ``viewpoints.GainCache``), the coarse medial axis (``axis.medial_axis`` against
``axis.AxisCache.update``) and the frontier and border cells (``boundaries.boundary_masks`` and
``thin_cells`` against ``boundaries.BoundaryCache.update``). Prints medians and p90 (ms), the share of the grid
each kept stage computed again and the share of rays the kept gains took from the decision before; writes JSON
with ``--out``.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np
import tyro
from report import machine_info, write_json
from tqdm import tqdm

from explore_env.env import HetGraphExploreEnv
from explore_env.graph.axis import AxisCache, medial_axis
from explore_env.graph.boundaries import BoundaryCache, boundary_masks, thin_cells
from explore_env.graph.skeleton import ESDFCache, axis_inputs, esdf
from explore_env.graph.viewpoints import GainCache, gain_m2
from explore_env.planners.classical import make_planner
from explore_env.world.specs import ROBOT


class _RecordingGains(GainCache):
    """The env's gain cache, also keeping what each call was asked (the coarse belief and candidate cells)."""

    def __init__(self):
        super().__init__()
        self.calls = []

    def gains(self, coarse, cells, range_cells, n_rays):
        self.calls.append((coarse.copy(), cells.copy()))
        return super().gains(coarse, cells, range_cells, n_rays)


@dataclass
class Args:
    scenes: list[str] = field(default_factory=lambda: ["pillars", "partitions", "maze"])
    """scenes, at the paper's size"""
    decisions: int = 400
    """decisions recorded per scene (fewer where the episode ends first)"""
    seed: int = 0
    """episode seed"""
    out: str = ""
    """write the results as JSON here as well"""
    pin: bool = True
    """pin this process to one core"""


def run(scene: str, args: Args) -> dict:
    env = HetGraphExploreEnv(scene=scene, decision_hz=ROBOT.decision_hz)
    planner = make_planner("nearest_frontier")
    obs, _ = env.reset(seed=args.seed)
    planner.reset(env)
    env._gains = recorder = _RecordingGains()  # from the first step on (reset's graph used the plain cache)
    beliefs = [env.belief.copy()]
    for _ in tqdm(range(args.decisions), desc=f"{scene}: episode", unit="decision", leave=False):
        obs, _, term, trunc, _ = env.step(planner(env, obs))
        beliefs.append(env.belief.copy())
        if term or trunc:
            break
    def time_both(what, inputs, fresh_fn, kept_fn, share_of):
        """Each input through the fresh and the kept version in turn: (fresh ms, kept ms, shares), checked equal."""
        fresh, kept, share = [], [], []
        for x in inputs:
            t0 = time.perf_counter()
            a = fresh_fn(x)
            t1 = time.perf_counter()
            b = kept_fn(x)
            t2 = time.perf_counter()
            if not _same(a, b):
                raise SystemExit(f"bench_incremental: {scene}: the kept {what} differ from the fresh ones")
            fresh.append(1e3 * (t1 - t0))
            kept.append(1e3 * (t2 - t1))
            share.append(share_of())
        return fresh, kept, share

    cache = ESDFCache(env.res_m)
    fresh, kept, share = time_both("ESDF", beliefs, lambda b: esdf(b, env.res_m), cache.update,
                                   lambda: cache.last_window_share)
    p, gains = env.graph_params, GainCache()
    k = p.vp_coarsen  # gain_m2 takes fine cells and divides them by k again
    g_fresh, g_kept, reuse = time_both(
        "gains", recorder.calls,
        lambda c: gain_m2(None, c[1] * k, env.sensor_range_m, env.res_m, p.vp_rays, k, c[0]),
        lambda c: gain_m2(None, c[1] * k, env.sensor_range_m, env.res_m, p.vp_rays, k, c[0], gains),
        lambda: gains.last_reuse_share)
    # the coarse medial axis: its inputs from each belief (as build_graph makes them), then thinned fresh or kept
    sk = p.skeleton_coarsen
    inputs = [axis_inputs(b, sk, esdf(b, env.res_m), env.res_m * sk) for b in beliefs]
    axis = AxisCache()
    a_fresh, a_kept, a_share = time_both("medial axes", inputs, lambda x: medial_axis(*x),
                                         lambda x: axis.update(*x), lambda: axis.last_window_share)
    fs, bs = round(p.frontier_spacing_m / env.res_m), round(p.border_spacing_m / env.res_m)
    bounds = BoundaryCache()

    def fresh_bounds(b):
        f, o = boundary_masks(b)
        return f, o, thin_cells(f, fs)[0], thin_cells(o & ~f, bs)[0]

    b_fresh, b_kept, b_share = time_both("boundaries", beliefs, fresh_bounds, lambda b: bounds.update(b, fs, bs),
                                         lambda: bounds.last_window_share)
    stat = lambda v: dict(median=float(np.median(v)), p90=float(np.percentile(v, 90)))  # noqa: E731
    return dict(grid=list(env.belief.shape), decisions=len(beliefs) - 1, esdf_fresh_ms=stat(fresh),
                esdf_kept_ms=stat(kept), window_share=stat(share), gain_calls=len(recorder.calls),
                gains_fresh_ms=stat(g_fresh), gains_kept_ms=stat(g_kept), ray_reuse_share=stat(reuse),
                axis_fresh_ms=stat(a_fresh), axis_kept_ms=stat(a_kept), axis_window_share=stat(a_share),
                boundaries_fresh_ms=stat(b_fresh), boundaries_kept_ms=stat(b_kept),
                boundaries_window_share=stat(b_share))


def _same(a, b) -> bool:
    """Equal arrays, or equal tuples of arrays."""
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    return np.array_equal(a, b)


def main(args: Args) -> dict:
    if args.pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    out = dict(machine=machine_info(cores_used=1, loadavg_at_start=os.getloadavg()[0]), settings=vars(args),
               scenes={})
    print(f"{'scene':<12} {'grid':>9} {'decisions':>9} {'fresh ESDF ms':>16} {'kept ESDF ms':>16} {'window share':>14}"
          f" {'fresh gains ms':>16} {'kept gains ms':>16} {'rays kept':>14} {'fresh axis ms':>16}"
          f" {'kept axis ms':>16} {'axis window':>14} {'fresh bounds ms':>16} {'kept bounds ms':>16}")
    for scene in args.scenes:
        r = out["scenes"][scene] = run(scene, args)
        print(f"{scene:<12} {r['grid'][0]:>4}x{r['grid'][1]:<4} {r['decisions']:>9} "
              f"{r['esdf_fresh_ms']['median']:>7.2f} ({r['esdf_fresh_ms']['p90']:5.2f}) "
              f"{r['esdf_kept_ms']['median']:>7.2f} ({r['esdf_kept_ms']['p90']:5.2f}) "
              f"{r['window_share']['median']:>7.3f} ({r['window_share']['p90']:.2f}) "
              f"{r['gains_fresh_ms']['median']:>7.2f} ({r['gains_fresh_ms']['p90']:5.2f}) "
              f"{r['gains_kept_ms']['median']:>7.2f} ({r['gains_kept_ms']['p90']:5.2f}) "
              f"{r['ray_reuse_share']['median']:>7.3f} ({r['ray_reuse_share']['p90']:.2f}) "
              f"{r['axis_fresh_ms']['median']:>7.2f} ({r['axis_fresh_ms']['p90']:5.2f}) "
              f"{r['axis_kept_ms']['median']:>7.2f} ({r['axis_kept_ms']['p90']:5.2f}) "
              f"{r['axis_window_share']['median']:>7.3f} ({r['axis_window_share']['p90']:.2f}) "
              f"{r['boundaries_fresh_ms']['median']:>7.2f} ({r['boundaries_fresh_ms']['p90']:5.2f}) "
              f"{r['boundaries_kept_ms']['median']:>7.2f} ({r['boundaries_kept_ms']['p90']:5.2f})")
    out["machine"]["loadavg_at_end"] = os.getloadavg()[0]
    if args.out:
        write_json(args.out, out, indent=2)
        print(f"wrote {args.out}")
    return out


if __name__ == "__main__":
    main(tyro.cli(Args))
