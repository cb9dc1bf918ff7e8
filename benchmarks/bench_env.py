"""Per-decision cost of the environment (everything but the policy), by pipeline stage.

Runs episodes on each scene at the default settings (0.2 m/cell, 40 m LiDAR, 2 Hz, the
paper's map sizes) with a fixed greedy chooser (the nearest viewpoint by path length, so
the policy's own cost is excluded), times every decision's stages, and prints and writes
as JSON the median (and p90) milliseconds of: sensing, boundaries, skeleton (ESDF +
medial axis), viewpoints, reach (grid distances over the standing space, fallback
viewpoints), delaunay, edge_checks, paths, bridges, and the full decision. The
process is pinned to one core. Numba's compile time is kept out: every kernel is run
once on a tiny map first (and cached on disk).

    python benchmarks/bench_env.py --scenes pillars partitions maze --episodes 2 --out results/bench_env.json
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np
import tyro
from tqdm import tqdm

from explore_env.env import HetGraphExploreEnv
from explore_env.report import machine_info, write_json

STAGES = ("sensing", "boundaries", "skeleton", "viewpoints", "reach", "delaunay", "edge_checks", "paths", "bridges",
          "decision")


@dataclass
class Args:
    scenes: list[str] = field(default_factory=lambda: ["pillars", "partitions", "maze"])
    """scenes to measure"""
    episodes: int = 2
    """episodes per scene (seeds 0..episodes-1)"""
    max_decisions: int = 2000
    """cap on decisions per episode"""
    res_m: float = 0.2
    """map resolution (m/cell)"""
    decision_hz: float = 2.0
    """decision frequency"""
    one_core: bool = True
    """pin the process to a single CPU core"""
    out: str = "results/bench_env.json"
    """where to write the JSON"""


def main(args: Args) -> dict:
    if args.one_core and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    # warm-up: compile / load every numba kernel on a tiny map
    warm = HetGraphExploreEnv(scene="pillars", map_side_m=12.0, sensor_range_m=6.0)
    obs, _ = warm.reset(seed=0)
    warm.step(int(np.flatnonzero(obs["action_mask"])[0]))

    results = {"machine": machine_info(cores_used=1 if args.one_core else os.cpu_count()),
               "settings": {"res_m": args.res_m, "decision_hz": args.decision_hz, "sensor_range_m": 40.0,
                            "map_size": "paper default"}, "scenes": {}}
    for scene in args.scenes:
        per: dict[str, list[float]] = {k: [] for k in STAGES}
        nodes, wall = [], []
        for ep in range(args.episodes):
            env = HetGraphExploreEnv(scene=scene, res_m=args.res_m, decision_hz=args.decision_hz,
                                     max_decisions=args.max_decisions)
            obs, info = env.reset(seed=ep)
            bar = tqdm(total=args.max_decisions, desc=f"{scene} ep{ep}", leave=False)
            t_ep = time.perf_counter()
            while True:
                valid = np.flatnonzero(obs["action_mask"])
                a = int(valid[np.argmin(obs["node_dist"][valid])])
                obs, _, term, trunc, info = env.step(a)
                for k in STAGES:
                    per[k].append(env.timings[k] * 1000.0)
                nodes.append(env.graph.n)
                bar.update(1)
                bar.set_postfix(cov=f"{info['coverage']:.2f}", ms=f"{env.timings['decision'] * 1000:.1f}")
                if term or trunc:
                    break
            bar.close()
            wall.append(time.perf_counter() - t_ep)
        res = {k: {"median_ms": float(np.median(v)), "p90_ms": float(np.percentile(v, 90))} for k, v in per.items()}
        res["decisions"] = len(per["decision"])
        res["median_nodes"] = float(np.median(nodes))
        res["max_nodes_seen"] = int(np.max(nodes))
        res["episode_wall_s"] = [round(w, 2) for w in wall]
        results["scenes"][scene] = res

    hdr = f"{'stage':<12}" + "".join(f"{s:>22}" for s in args.scenes)
    print(f"median (p90) ms per decision, {args.res_m} m/cell, {args.decision_hz} Hz, one core")
    print(hdr)
    for k in STAGES:
        row = f"{k:<12}" + "".join(
            f"{results['scenes'][s][k]['median_ms']:>14.2f} ({results['scenes'][s][k]['p90_ms']:5.1f})" for s in args.scenes)
        print(row)
    print(f"{'nodes':<12}" + "".join(f"{results['scenes'][s]['median_nodes']:>22.0f}" for s in args.scenes))
    print(f"{'decisions':<12}" + "".join(f"{results['scenes'][s]['decisions']:>22d}" for s in args.scenes))
    write_json(args.out, results, indent=2)
    print(f"wrote {args.out}")
    return results


if __name__ == "__main__":
    main(tyro.cli(Args))
