"""Explore one map with a shipped policy (or a classical planner) and keep the pictures.

    python -m explore_env.explore --map my_map.yaml            # the shipped policy
    python -m explore_env.explore --map my_map.png --planner tare
    python -m explore_env.explore --map my_map.png --checkpoint runs/<run>/checkpoint.pt

In:  a map file (PNG in the DungeonMaps convention, or a ROS map_server YAML + PGM).
Out: under ``--out`` (default ``results/explore/<map name>``): ``run.gif`` (the
     exploration, one frame every ``--frame-every`` decisions), ``final.png`` (the final
     belief and the trajectory, blue to red by time) and ``summary.json``; a summary line
     (coverage, exploration time, distance) on the terminal.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import numpy as np
import tyro
from tqdm import tqdm

#: The policy used when no --checkpoint is given (trained with ppo_hetgraph.py; see README).
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent.parent / "checkpoints" / "proposed.pt"


@dataclass
class Args:
    map: str
    """the map file: a PNG (grey 127 occupied, >150 free, 208 start block) or a ROS YAML"""
    planner: Literal["policy", "nearest_frontier", "fael", "tare"] = "policy"
    """who chooses the viewpoints: the learned policy or a classical planner"""
    checkpoint: Optional[str] = None
    """policy checkpoint (default: the shipped checkpoints/proposed.pt)"""
    res_m: Optional[float] = None
    """map resolution in metres per cell (default: the YAML's, or 0.2 for a PNG)"""
    sensor_range_m: float = 40.0
    """LiDAR range in metres"""
    decision_hz: Optional[float] = 2.0
    """decisions per second of motion; None means drive to each chosen viewpoint"""
    coverage_goal: float = 0.95
    """stop when this fraction of the free space reachable from the start is known"""
    max_decisions: Optional[int] = None
    """cap on decisions (default: the env's)"""
    seed: int = 0
    """seed for the start cell when the map file has none"""
    out: Optional[str] = None
    """output folder (default: results/explore/<map name>)"""
    frame_every: int = 4
    """decisions between GIF frames"""
    frame_scale: int = 1
    """pixels per map cell in the GIF"""


def main(args: Args) -> dict:
    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import explore_env  # noqa: F401
    from explore_env.planners import make_planner
    from explore_env.render import draw_frame, plot_trajectory, save_gif

    if not os.path.exists(args.map):
        raise SystemExit(f"error: map file not found: {args.map}")
    planner_kw = {}
    if args.planner == "policy":
        ckpt = args.checkpoint or str(DEFAULT_CHECKPOINT)
        if not os.path.exists(ckpt):
            raise SystemExit(f"error: no policy checkpoint at {ckpt}; pass --checkpoint PATH or --planner tare")
        planner_kw["checkpoint"] = ckpt
    try:
        planner = make_planner(args.planner, **planner_kw)
        if args.res_m is None:
            from explore_env.maps import load_map

            res_m = load_map(args.map).res_m  # the YAML's resolution, or the PNG default (0.2 m)
        else:
            res_m = args.res_m
        env_kw = dict(map_path=args.map, res_m=res_m, sensor_range_m=args.sensor_range_m,
                      decision_hz=args.decision_hz, coverage_goal=args.coverage_goal, max_decisions=args.max_decisions)
        env_kw.update(getattr(planner, "env_kwargs", {}))
        env = gym.make("explore_env/HetGraphExplore-v0", **env_kw).unwrapped
    except ValueError as e:
        raise SystemExit(f"error: {e}") from None

    name = Path(args.map).stem
    out = Path(args.out or os.path.join("results", "explore", name))
    out.mkdir(parents=True, exist_ok=True)
    obs, info = env.reset(seed=args.seed)
    planner.reset(env)
    frames = [draw_frame(env.truth, env.belief, env.graph, np.asarray(env.trajectory), env.res_m, args.frame_scale)]
    bar = tqdm(total=env.max_decisions, desc=f"exploring {name}", unit="decision")
    runtime = []
    while True:
        a = planner(env, obs)
        obs, _, term, trunc, info = env.step(a)
        runtime.append(env.last_compute_s)
        bar.update(1)
        bar.set_postfix(coverage=f"{info['coverage']:.2f}", t=f"{info['exploration_time_s']:.0f}s",
                        d=f"{info['distance_m']:.0f}m")
        if info["decisions"] % max(1, args.frame_every) == 0 or term or trunc:
            frames.append(draw_frame(env.truth, env.belief, env.graph, np.asarray(env.trajectory), env.res_m,
                                     args.frame_scale))
        if term or trunc:
            break
    bar.close()
    save_gif(frames, out / "run.gif", fps=8)
    fig, ax = plt.subplots(figsize=(6, 6))
    plot_trajectory(ax, env.truth, env.trajectory, env.res_m, title=f"{name}: {args.planner}", belief=env.belief)
    fig.tight_layout()
    fig.savefig(out / "final.png", dpi=120)
    plt.close(fig)
    summary = {
        "map": args.map, "planner": args.planner, "checkpoint": planner_kw.get("checkpoint"),
        "coverage": info["coverage"], "completed": bool(info["completed"]),
        "exploration_time_s": info["exploration_time_s"], "distance_m": info["distance_m"],
        "decisions": info["decisions"], "median_compute_s": float(np.median(runtime)),
    }
    with open(out / "summary.json", "w") as f:
        json.dump(summary, f, indent=2)
    print(f"{name}: coverage {info['coverage']:.1%}{' (goal reached)' if info['completed'] else ''}, "
          f"exploration time {info['exploration_time_s']:.1f} s, distance {info['distance_m']:.1f} m, "
          f"{info['decisions']} decisions -> {out}/run.gif, final.png, summary.json")
    return summary


if __name__ == "__main__":
    main(tyro.cli(Args))
