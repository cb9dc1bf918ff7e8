"""Explore one map with a shipped policy (or a classical planner) and keep the pictures.

    python explore.py --map my_map.yaml            # the shipped policy (checkpoints/proposed.pt)
    python explore.py --map my_map.png --planner tare
    python explore.py --map my_map.png --checkpoint runs/<run>/checkpoint.pt

(``pip install .`` installs it as the ``explore`` command, with the shipped policy inside the package.)

In:  a map file (PNG in the DungeonMaps convention, or a ROS map_server YAML + PGM).
Out: under ``--out`` (default ``results/explore/<map name>``): ``run.gif`` (the
     exploration, one frame every ``--frame-every`` decisions), ``final.png`` (the final
     belief and the trajectory, blue to red by time) and ``summary.json``; a summary line
     (coverage, exploration time, distance) on the terminal.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import numpy as np
import tyro
from tqdm import tqdm

from explore_env.planners.policy import DEFAULT_CHECKPOINT, PolicyPlanner
from explore_env.world.specs import ROBOT


@dataclass
class Args:
    map: str
    """the map file: a PNG (grey 127 occupied, >150 free, 208 start block) or a ROS YAML"""
    planner: Literal["policy", "nearest_frontier", "fael", "tare"] = "policy"
    """who chooses the viewpoints: the learned policy or a classical planner"""
    checkpoint: Optional[str] = None
    """policy checkpoint (default: the shipped checkpoints/proposed.pt)"""
    loop_breaker: bool = True
    """the policy keeps its goal when a state recurs (as the classical planners do): an exact loop cannot repeat"""
    res_m: Optional[float] = None
    """map resolution in metres per cell (default: the YAML's, or 0.2 for a PNG)"""
    sensor_range_m: float = ROBOT.sensor_range_m
    """LiDAR range in metres"""
    decision_hz: Optional[float] = ROBOT.decision_hz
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
    from explore_env.episode import run_episode
    from explore_env.planners.classical import make_planner
    from explore_env.render import draw_frame, plot_trajectory, save_gif
    from explore_env.world.mapio import load_map

    if not os.path.exists(args.map):
        raise SystemExit(f"error: map file not found: {args.map}")
    ckpt = None
    try:
        if args.planner == "policy":
            ckpt = args.checkpoint or str(DEFAULT_CHECKPOINT)
            if not os.path.exists(ckpt):
                raise SystemExit(f"error: no policy checkpoint at {ckpt}; pass --checkpoint PATH or --planner tare")
            from ppo_hetgraph import CheckpointError

            try:
                planner = PolicyPlanner(ckpt, loop_breaker=args.loop_breaker)
            except CheckpointError as e:
                raise SystemExit(f"error: {e}") from None
        else:
            planner = make_planner(args.planner)
        res_m = load_map(args.map).res_m if args.res_m is None else args.res_m  # the YAML's, or 0.2 m for a PNG
        env_kw = dict(map_path=args.map, res_m=res_m, sensor_range_m=args.sensor_range_m,
                      decision_hz=args.decision_hz, coverage_goal=args.coverage_goal, max_decisions=args.max_decisions)
        env_kw.update(getattr(planner, "env_kwargs", {}))
        env = gym.make("explore_env/HetGraphExplore-v0", **env_kw).unwrapped
    except ValueError as e:
        raise SystemExit(f"error: {e}") from None

    name = Path(args.map).stem
    out = Path(args.out or os.path.join("results", "explore", name))
    out.mkdir(parents=True, exist_ok=True)
    frames, runtime = [], []
    bar = tqdm(total=env.max_decisions, desc=f"exploring {name}", unit="decision")

    def frame(u):
        frames.append(draw_frame(u.truth, u.belief, u.graph, np.asarray(u.trajectory), u.res_m, args.frame_scale))

    def on_step(u, obs, action):  # before each step; decision n's state is the one after step n
        n = len(runtime)
        if n % max(1, args.frame_every) == 0:
            frame(u)
        if n:
            bar.update(1)
            bar.set_postfix(coverage=f"{u._coverage():.2f}", d=f"{u.odometer_m:.0f}m")
        runtime.append(u.last_compute_s)

    rec = run_episode(env, planner, seed=args.seed, on_step=on_step)
    runtime = runtime[1:] + [env.last_compute_s]  # each decision's own sensing and graph update
    frame(env)  # the final state
    bar.update(1)
    bar.close()
    save_gif(frames, out / "run.gif", fps=8)
    fig, ax = plt.subplots(figsize=(6, 6))
    plot_trajectory(ax, env.truth, env.trajectory, env.res_m, title=f"{name}: {args.planner}", belief=env.belief)
    fig.tight_layout()
    fig.savefig(out / "final.png", dpi=120)
    plt.close(fig)
    summary = {
        "map": args.map, "planner": args.planner, "checkpoint": ckpt,
        "coverage": rec["coverage"], "completed": rec["completed"],
        "exploration_time_s": rec["exploration_time_s"], "distance_m": rec["distance_m"],
        "decisions": rec["decisions"], "median_compute_s": float(np.median(runtime)),
    }
    with open(out / "summary.json", "w") as f:
        json.dump(summary, f, indent=2)
    print(f"{name}: coverage {rec['coverage']:.1%}{' (goal reached)' if rec['completed'] else ''}, "
          f"exploration time {rec['exploration_time_s']:.1f} s, distance {rec['distance_m']:.1f} m, "
          f"{rec['decisions']} decisions -> {out}/run.gif, final.png, summary.json")
    return summary


def cli() -> None:
    main(tyro.cli(Args))


if __name__ == "__main__":
    cli()
