"""Soak test: many episodes of a random masked policy, watching for exceptions and memory growth.

Every episode draws a scene (pillars, partitions, maze, in turn), a map side, a resolution, a LiDAR range and a
decision frequency at random, builds a fresh map from the episode's seed, and plays a uniformly random valid action
(from the action mask) until the episode ends. After each episode the process's resident memory (VmRSS from
/proc/self/status) is recorded. Prints the medians of the first and last 100 episodes' RSS and writes JSON with
the per-episode record. Never asserts: an exception is reported with the episode's settings and the run goes on.

    python benchmarks/soak.py --episodes 1000 --out results/soak.json
"""

from __future__ import annotations

import gc
import time
import traceback
from dataclasses import dataclass

import numpy as np
import tyro
from report import machine_info, write_json
from tqdm import tqdm

from explore_env.env import HetGraphExploreEnv
from explore_env.world.scenes import SCENES
from ppo_hetgraph import STAGE_HZ


@dataclass
class Args:
    episodes: int = 1000
    """episodes to play"""
    seed: int = 0
    """seed of the settings draw and of every episode"""
    map_side_m: tuple[float, float] = (12.0, 30.0)
    """map side range (lo, hi) in metres"""
    res_m: tuple[float, float] = (0.2, 0.4)
    """resolution range (lo, hi) in metres per cell"""
    sensor_range_m: tuple[float, float] = (8.0, 20.0)
    """LiDAR range (lo, hi) in metres"""
    max_decisions: int = 200
    """truncation horizon of every episode (decisions)"""
    window: int = 100
    """episodes in the first and last RSS windows"""
    out: str = "results/soak.json"
    """where to write the JSON"""


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main(args: Args) -> dict:
    rng = np.random.default_rng(args.seed)
    records, errors = [], []
    t0 = time.time()
    for e in (bar := tqdm(range(args.episodes), unit="ep", dynamic_ncols=True)):
        setting = dict(
            scene=SCENES[e % len(SCENES)], map_side_m=round(float(rng.uniform(*args.map_side_m)), 1),
            res_m=round(float(rng.uniform(*args.res_m)), 2),
            sensor_range_m=round(float(rng.uniform(*args.sensor_range_m)), 1),
            decision_hz=STAGE_HZ[int(rng.integers(len(STAGE_HZ)))],  # the curriculum's frequencies
        )
        decisions, ended, ok, env = 0, False, True, None
        try:
            env = HetGraphExploreEnv(**setting, max_decisions=args.max_decisions)
            obs, _ = env.reset(seed=args.seed * 1_000_003 + e)
            while not ended:
                action = int(rng.choice(np.flatnonzero(obs["action_mask"])))
                obs, _, term, trunc, info = env.step(action)
                decisions += 1
                ended = term or trunc
        except Exception:
            ok = False
            errors.append(dict(episode=e, setting=setting, traceback=traceback.format_exc()))
        if env is not None:
            env.close()
        del env
        gc.collect()
        records.append(dict(episode=e, **setting, decisions=decisions, ok=ok, rss_mib=rss_mib()))
        bar.set_postfix(rss_mib=f"{records[-1]['rss_mib']:.0f}", errors=len(errors), refresh=False)
    rss = np.array([r["rss_mib"] for r in records])
    w = min(args.window, len(rss))
    summary = dict(
        episodes=len(records), errors=len(errors), wall_s=round(time.time() - t0, 1),
        first_window_median_rss_mib=float(np.median(rss[:w])), last_window_median_rss_mib=float(np.median(rss[-w:])),
        max_rss_mib=float(rss.max()), window=w, decisions=int(sum(r["decisions"] for r in records)),
    )
    result = dict(machine=machine_info(), settings=vars(args), summary=summary, errors=errors,
                  episodes=records)
    write_json(args.out, result)
    print(f"{'episodes':>9} {'errors':>6} {'decisions':>9} {'wall_s':>7} {'rss first ' + str(w):>14} "
          f"{'rss last ' + str(w):>13} {'rss max':>8}")
    print(f"{summary['episodes']:>9} {summary['errors']:>6} {summary['decisions']:>9} {summary['wall_s']:>7} "
          f"{summary['first_window_median_rss_mib']:>10.1f} MiB {summary['last_window_median_rss_mib']:>9.1f} MiB "
          f"{summary['max_rss_mib']:>4.0f} MiB")
    for err in errors[:5]:
        print(f"episode {err['episode']} {err['setting']}:\n{err['traceback']}")
    return result


if __name__ == "__main__":
    main(tyro.cli(Args))
