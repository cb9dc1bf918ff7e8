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

With ``--map-dir`` it runs one episode on each of the first ``--maps`` map files of a folder instead (all
of them as one row, "maps"), e.g. the DungeonMaps-size case (640 x 480 px at 0.2 m/px, a 16 m LiDAR):

    python benchmarks/bench_env.py --map-dir ../shared/maps/dungeon_train --maps 10 --sensor-range-m 16
"""

from __future__ import annotations

import glob
import os
import time
from dataclasses import dataclass, field

import numpy as np
import tyro
from tqdm import tqdm

from explore_env.env import HetGraphExploreEnv
from explore_env.world.specs import GRID, ROBOT
from report import machine_info, write_json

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
    res_m: float = GRID.res_m
    """map resolution (m/cell)"""
    decision_hz: float = ROBOT.decision_hz
    """decision frequency"""
    sensor_range_m: float = ROBOT.sensor_range_m
    """the LiDAR range in metres"""
    map_dir: str | None = None
    """run on the map files (PNG or ROS YAML) in this folder instead of the generated scenes"""
    maps: int = 10
    """with --map-dir: the first this many files, in name order, one episode each"""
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

    common = dict(res_m=args.res_m, decision_hz=args.decision_hz, sensor_range_m=args.sensor_range_m,
                  max_decisions=args.max_decisions)
    if args.map_dir is None:
        cases = {scene: [(dict(scene=scene), ep) for ep in range(args.episodes)] for scene in args.scenes}
    else:
        files = [f for f in glob.glob(os.path.join(args.map_dir, "*")) if f.lower().endswith((".png", ".yaml", ".yml"))]
        files = sorted(files, key=lambda f: (len(os.path.basename(f)), os.path.basename(f)))[: args.maps]
        if not files:
            raise SystemExit(f"error: no map files (.png, .yaml) in {args.map_dir!r}")
        cases = {"maps": [(dict(map_path=f), 0) for f in files]}
    results = {"machine": machine_info(cores_used=1 if args.one_core else os.cpu_count()),
               "settings": {"res_m": args.res_m, "decision_hz": args.decision_hz,
                            "sensor_range_m": args.sensor_range_m,
                            "map_size": "paper default" if args.map_dir is None else "map files",
                            "map_dir": args.map_dir, "maps": len(cases.get("maps", []))}, "scenes": {}}
    for scene, runs in cases.items():
        per: dict[str, list[float]] = {k: [] for k in STAGES}
        nodes, wall, shapes = [], [], []
        for where, ep in runs:
            env = HetGraphExploreEnv(**where, **common)
            obs, info = env.reset(seed=ep)
            shapes.append(list(env.belief.shape))
            bar = tqdm(total=args.max_decisions, desc=f"{os.path.basename(where.get('map_path', scene))} ep{ep}",
                       leave=False)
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
        res["grid_shapes"] = shapes
        results["scenes"][scene] = res

    names = list(cases)
    hdr = f"{'stage':<12}" + "".join(f"{s:>22}" for s in names)
    print(f"median (p90) ms per decision, {args.res_m} m/cell, {args.decision_hz} Hz, "
          f"{args.sensor_range_m:g} m LiDAR, {'one core' if args.one_core else 'all cores'}")
    print(hdr)
    for k in STAGES:
        row = f"{k:<12}" + "".join(
            f"{results['scenes'][s][k]['median_ms']:>14.2f} ({results['scenes'][s][k]['p90_ms']:5.1f})" for s in names)
        print(row)
    print(f"{'nodes':<12}" + "".join(f"{results['scenes'][s]['median_nodes']:>22.0f}" for s in names))
    print(f"{'decisions':<12}" + "".join(f"{results['scenes'][s]['decisions']:>22d}" for s in names))
    write_json(args.out, results, indent=2)
    print(f"wrote {args.out}")
    return results


if __name__ == "__main__":
    main(tyro.cli(Args))
