"""The online explorer's cost per decision (explore_env.robot.online.OnlineExplorer.update, network included), and how
torch's thread count behaves on an idle and on a busy machine.

The simulator plays the robot: each decision its belief goes to the explorer as a ROS-style int8 OccupancyGrid
with the pose and the scan positions, and the env drives to the goal the explorer returns. Every ``update`` is
timed (the map's conversion, the graph with its incremental caches, the mask, the network or planner, the
route). Runs, each ``--episodes`` episodes on ``--scene`` at the paper's size (0.2 m/cell, 40 m LiDAR, 2 Hz):

- ``one_core``: the process pinned to one core, one torch thread (the issue's target: median <= 30 ms);
- ``threads=T, idle|busy``: on every core, for each T in ``--threads`` (0: torch's default), alone and beside
  ``--busy-procs`` processes that spin (as SLAM and drivers keep a robot's computer busy);
- ``one_core, threads=1, blacklist K`` (with ``--blacklist K``): as the first, with what the ROS node adds: the
  first K goals blacklisted as they are chosen (1 m discs passed to every later ``update``) and the candidates'
  map-frame positions (its RViz markers) read after each decision.

    python benchmarks/bench_online.py --out results/bench_online.json
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import tyro
from report import machine_info, write_json
from tqdm import tqdm

from explore_env.env import HetGraphExploreEnv
from explore_env.robot.online import OnlineExplorer
from explore_env.world.maps import FREE, UNKNOWN
from explore_env.world.specs import GRID, ROBOT


@dataclass
class Args:
    scene: str = "pillars"
    """scene (paper size)"""
    episodes: int = 1
    """episodes per run (seeds 0..episodes-1)"""
    planner: str = "policy"
    """policy (the shipped checkpoint unless --checkpoint) or a classical planner"""
    checkpoint: str | None = None
    """policy checkpoint (default: the shipped one)"""
    threads: list[int] = field(default_factory=lambda: [1, 0])
    """torch thread counts to compare on all cores (0: torch's default, the core count)"""
    busy_procs: int = 1
    """spinning processes beside the explorer in the busy runs"""
    blacklist: int = 0
    """K > 0: one more one-core run with the first K goals blacklisted as they are chosen, and the markers' read"""
    max_decisions: int = 1500
    """cap on decisions per episode"""
    out: str = "results/bench_online.json"
    """where to write the JSON"""


def grid_of(belief):
    return np.where(belief == UNKNOWN, -1, np.where(belief == FREE, 0, 100)).astype(np.int8)


def run(args: Args, threads: int, blacklist: int = 0) -> dict:
    import torch

    torch.set_num_threads(threads if threads > 0 else os.cpu_count())
    ex = OnlineExplorer(args.planner, args.checkpoint, threads=None)  # the count set just above
    ms, decisions = [], 0
    for ep in range(args.episodes):
        env = HetGraphExploreEnv(scene=args.scene, max_decisions=args.max_decisions)
        scans, sense = [], env._sense
        env._sense = lambda xy: (scans.append(np.array(xy, float)), sense(xy))
        env.reset(seed=ep)
        ex.reset()
        discs = []
        bar = tqdm(total=args.max_decisions, desc=f"{args.scene} ep{ep} threads={threads}", leave=False)
        while True:
            pts = scans[:]
            scans.clear()
            grid = grid_of(env.belief)
            t0 = time.perf_counter()
            goal = ex.update(grid, env.res_m, (0.0, 0.0), (*env.pos, env.heading), scan_points=pts,
                             blacklist=discs if blacklist else None)
            if blacklist:
                ex.candidates_world()
            ms.append((time.perf_counter() - t0) * 1000.0)
            decisions += 1
            bar.update(1)
            if goal.done or goal.blocked:
                break
            if len(discs) < blacklist:
                discs.append((goal.x, goal.y, 1.0))
            _, _, term, trunc, info = env.step(goal.node)
            if term or trunc:
                break
        bar.close()
    return {"median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)), "decisions": decisions,
            "torch_threads": torch.get_num_threads()}


def main(args: Args) -> dict:
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    # warm-up: numba kernels and the network, on a tiny room with a frontier
    warm = np.zeros((22, 22), np.int8)
    warm[0, :] = warm[-1, :] = warm[:, 0] = warm[:, -1] = 100
    warm[1:-1, 15:-1] = -1
    OnlineExplorer(args.planner, args.checkpoint).update(warm, GRID.res_m, (0.0, 0.0), (1.0, 2.0))
    results = {"machine": machine_info(cores_used=len(cores) if cores else os.cpu_count()),
               "settings": {"scene": args.scene, "episodes": args.episodes, "planner": args.planner,
                            "checkpoint": args.checkpoint, "res_m": GRID.res_m, "sensor_range_m": ROBOT.sensor_range_m,
                            "decision_hz": ROBOT.decision_hz,
                            "busy_procs": args.busy_procs, "blacklist": args.blacklist},
               "runs": {}}
    if cores:
        os.sched_setaffinity(0, {cores[0]})
    results["runs"]["one_core, threads=1"] = run(args, 1)
    if args.blacklist:
        results["runs"][f"one_core, threads=1, blacklist {args.blacklist}"] = run(args, 1, args.blacklist)
    if cores:
        os.sched_setaffinity(0, set(cores))
    for busy in (False, True):
        spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy_procs)] \
            if busy else []
        try:
            for t in args.threads:
                results["runs"][f"threads={t or 'default'}, {'busy' if busy else 'idle'}"] = run(args, t)
        finally:
            for p in spinners:
                p.kill()
                p.wait()
    print(f"OnlineExplorer.update on {args.scene} (paper size, 0.2 m/cell, 40 m LiDAR, 2 Hz), {args.planner}:")
    print(f"{'run':<26}{'median ms':>10}{'p90 ms':>9}{'decisions':>11}")
    for k, r in results["runs"].items():
        print(f"{k:<26}{r['median_ms']:>10.1f}{r['p90_ms']:>9.1f}{r['decisions']:>11d}")
    write_json(args.out, results, indent=2)
    print(f"wrote {args.out}")
    return results


if __name__ == "__main__":
    main(tyro.cli(Args))
