"""Training throughput of ppo_hetgraph.py: decisions per second for a few thread settings.

Runs the training script as a subprocess for a fixed number of PPO iterations (same seed, same
episodes, so every setting does exactly the same work), once per setting per repeat, and reports
the median of the whole-process wall time and of the decisions per second the run itself logged
(charts/SPS at its last iteration: the rollout and the update, without start-up). Settings are
lines of extra ppo_hetgraph.py options; by default the learner's PPO update on 1 thread
(`--update-threads 1`, what every run did before that option existed) against the default (the
update on all the cores the env workers leave idle while it runs).

    python benchmarks/bench_train.py --repeats 3 --out docs/benchmarks_data/bench_train.json
"""

from __future__ import annotations

import glob
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np
import tyro
from report import machine_info, write_json

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@dataclass
class Args:
    settings: list[str] = field(default_factory=lambda: ["--update-threads 1", ""])
    """extra ppo_hetgraph.py options per setting, one string each ("" is the defaults)"""
    train_args: str = (f"--stage 4 --seed 5 --init-from {os.path.join(ROOT, 'checkpoints', 'proposed_base.pt')} "
                       "--num-envs 2 --map-side-m 70 90 --res-m 0.4 --max-nodes 2048 --total-timesteps 64000")
    """options every setting shares (paper-size maps at 2 Hz from the shipped base weights: graphs of real size).
    The runs start in a scratch folder: give file paths absolute"""
    iterations: int = 4
    """PPO iterations per run (each: num_steps x num_envs decisions, then the update)"""
    repeats: int = 3
    """runs per setting; the settings alternate so that a slow spell of the machine hits them alike"""
    out: str = ""
    """write the results as JSON here as well"""


def training_run(cli: list[str]) -> dict:
    """Run `ppo_hetgraph.py *cli` in a scratch folder (its runs/ go there and are deleted) and return the
    command, its whole-process wall time and what it logged last: charts/SPS, its step, and the number of
    episodes; or the command and the tail of its stderr under "error" if it failed."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    cmd = [sys.executable, os.path.join(ROOT, "ppo_hetgraph.py"), *cli]
    command = "python ppo_hetgraph.py " + " ".join(cli)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            return dict(command=command, error=proc.stderr[-2000:])
        ea = EventAccumulator(glob.glob(os.path.join(tmp, "runs", "*", "events*"))[0])
        ea.Reload()
        sps = ea.Scalars("charts/SPS")
        episodes = len(ea.Scalars("charts/episodic_return")) if "charts/episodic_return" in ea.Tags()["scalars"] else 0
    return dict(command=command, sps=sps[-1].value, steps=sps[-1].step, episodes=episodes, wall_s=wall)


def main(args: Args) -> dict:
    if args.iterations < 1 or args.repeats < 1:
        sys.exit("bench_train: --iterations and --repeats must be at least 1")
    rows = {s: {"wall_s": [], "sps": []} for s in args.settings}
    for r in range(args.repeats):
        for setting in args.settings:
            run = training_run([*args.train_args.split(), *setting.split(), "--exit-after-iterations",
                                str(args.iterations), "--no-progress-bar"])
            if "error" in run:
                sys.exit(f"bench_train: setting {setting!r} failed:\n{run['error']}")
            rows[setting]["wall_s"].append(run["wall_s"])
            rows[setting]["sps"].append(float(run["sps"]))
            print(f"repeat {r + 1}/{args.repeats} {setting or '(defaults)'}: {run['wall_s']:.1f} s, "
                  f"{run['sps']:.0f} decisions/s", flush=True)
    result = dict(
        machine=machine_info(),
        train_args=args.train_args, iterations=args.iterations, repeats=args.repeats,
        settings={s or "(defaults)": dict(median_wall_s=float(np.median(v["wall_s"])),
                                          median_decisions_per_s=float(np.median(v["sps"])), **v)
                  for s, v in rows.items()},
    )
    print("\n| setting | median whole-process wall (s) | median decisions/s |\n|-|-|-|")
    for s, v in result["settings"].items():
        print(f"| `{s}` | {v['median_wall_s']:.1f} | {v['median_decisions_per_s']:.0f} |")
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        write_json(args.out, result)
        print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main(tyro.cli(Args))
