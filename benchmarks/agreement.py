"""Where a trained policy and a classical planner part ways, and how much the planner's route is worth.

For each scene and trial (seeds ``seed + t``, Table I's protocol: paper size, 2 Hz, 95 % coverage) it runs
(1) the policy's own episode, with FAEL-like labelling every decision it meets: the share of decisions on which
the policy picks FAEL-like's goal, split by whether that goal is the argmax of FAEL-like's utility
``gain x exp(-lam x path metres)`` (the goal without the route) or one its route picked instead; and
(2) FAEL-like with and without its route (``FAEL(route=False)``: the goal is that argmax) driving the same
seeds, for their distances. Prints a table and writes JSON.

    python benchmarks/agreement.py --checkpoint checkpoints/proposed_imitate.pt --scenes pillars --trials 10 \\
        --seed 1000 --out results/agreement.json
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import tyro
from report import machine_info, write_json
from tqdm import tqdm

from explore_env.world.specs import ROBOT


@dataclass
class Args:
    checkpoint: str = "checkpoints/proposed_imitate.pt"
    """the ppo_hetgraph.py checkpoint whose decisions FAEL-like labels"""
    scenes: list[str] = field(default_factory=lambda: ["pillars", "partitions", "maze"])
    """generated scenes"""
    trials: int = 10
    """trials per scene; trial t uses the seed `seed + t`"""
    seed: int = 1000
    """seed of trial 0 (1000: held out from Table I's 0-9)"""
    map_side_m: float | None = None
    """side of the generated maps in metres; None is the paper's size"""
    decision_hz: float = ROBOT.decision_hz
    """decision frequency of every episode"""
    workers: int = 2
    """worker processes (one episode each at a time)"""
    out: str = "results/agreement.json"
    """where to write the JSON"""


def _env(scene: str, args: dict):
    import gymnasium as gym

    import explore_env  # noqa: F401  (registers the env)

    return gym.make("explore_env/HetGraphExplore-v0", scene=scene, map_side_m=args["map_side_m"],
                    decision_hz=args["decision_hz"], coverage_goal=0.95)


def run_job(job: tuple) -> dict:
    """One episode: ("policy", scene, seed, args) labelled by FAEL-like, or ("fael" / "fael_no_route", ...)."""
    kind, scene, seed, args = job
    import torch

    from explore_env.episode import run_episode
    from explore_env.planners.classical import FAEL

    torch.set_num_threads(1)
    env = _env(scene, args)
    if kind != "policy":
        rec = run_episode(env, FAEL(route=kind == "fael"), seed)
        env.close()
        return dict(kind=kind, scene=scene, seed=seed, distance_m=rec["distance_m"], completed=rec["completed"])
    from explore_env.planners.policy import PolicyPlanner

    policy, teacher, no_route = PolicyPlanner(args["checkpoint"]), FAEL(), FAEL(route=False)
    agree, on_argmax = [], []

    def label(u, obs, a):  # the two FAEL-like variants' choices at every observation the policy acts on
        if not agree:
            teacher.reset(u), no_route.reset(u)
        f, g = int(teacher(u, obs)), int(no_route(u, obs))
        agree.append(a == f)
        on_argmax.append(f == g)

    rec = run_episode(env, policy, seed, on_step=label)
    env.close()
    return dict(kind=kind, scene=scene, seed=seed, distance_m=rec["distance_m"], completed=rec["completed"],
                agree=agree, on_argmax=on_argmax)


def main(args: Args) -> dict:
    if not os.path.isfile(args.checkpoint):
        raise SystemExit(f"error: no checkpoint at {args.checkpoint!r}")
    if args.trials < 1 or args.workers < 1:
        raise SystemExit(f"error: --trials and --workers must be at least 1, got {args.trials} and {args.workers}")
    from explore_env.world.scenes import SCENES

    bad = [sc for sc in args.scenes if sc not in SCENES]
    if bad or not args.scenes:
        raise SystemExit(f"error: unknown scenes {bad}; choose from {', '.join(SCENES)}")
    shared = dict(checkpoint=args.checkpoint, map_side_m=args.map_side_m, decision_hz=args.decision_hz)
    jobs = [(kind, scene, args.seed + t, shared) for scene in args.scenes for t in range(args.trials)
            for kind in ("policy", "fael", "fael_no_route")]
    t0 = time.time()
    with multiprocessing.get_context().Pool(args.workers) as pool:
        recs = list(tqdm(pool.imap(run_job, jobs), total=len(jobs), desc="agreement", unit="ep", dynamic_ncols=True))
    out = dict(meta=dict(command="benchmarks/agreement.py " + " ".join(sys.argv[1:]), args=vars(args),
                         machine=machine_info(),
                         wall_s=time.time() - t0), scenes={})
    print(f"{'scene':<11} {'policy m':>9} {'FAEL m':>8} {'no route m':>10} {'agree':>6} {'on argmax':>9} "
          f"{'agree|argmax':>12} {'agree|route':>11} {'decisions':>9}")
    for scene in args.scenes:
        rs = [r for r in recs if r["scene"] == scene]
        pol = [r for r in rs if r["kind"] == "policy"]
        agree = np.concatenate([r["agree"] for r in pol]).astype(bool)
        on_argmax = np.concatenate([r["on_argmax"] for r in pol]).astype(bool)

        def dist(kind):
            d = [r for r in rs if r["kind"] == kind]
            return dict(mean_m=float(np.mean([r["distance_m"] for r in d])), completed=sum(r["completed"] for r in d),
                        per_seed={r["seed"]: r["distance_m"] for r in d})

        s = dict(policy=dist("policy"), fael=dist("fael"), fael_no_route=dist("fael_no_route"),
                 decisions=int(len(agree)), agreement=float(agree.mean()), fael_goal_is_argmax=float(on_argmax.mean()),
                 agreement_where_argmax=float(agree[on_argmax].mean()) if on_argmax.any() else None,
                 agreement_where_route=float(agree[~on_argmax].mean()) if (~on_argmax).any() else None)
        out["scenes"][scene] = s
        fmt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
        print(f"{scene:<11} {s['policy']['mean_m']:>9.1f} {s['fael']['mean_m']:>8.1f} "
              f"{s['fael_no_route']['mean_m']:>10.1f} {s['agreement']:>6.3f} {s['fael_goal_is_argmax']:>9.3f} "
              f"{fmt(s['agreement_where_argmax']):>12} {fmt(s['agreement_where_route']):>11} {s['decisions']:>9}")
    print("completed: " + ", ".join(f"{sc} policy {v['policy']['completed']}/{args.trials}, FAEL-like "
                                     f"{v['fael']['completed']}, no route {v['fael_no_route']['completed']}"
                                     for sc, v in out["scenes"].items()))
    write_json(args.out, out, indent=2)
    print(f"wrote {args.out} ({out['meta']['wall_s']:.0f} s)")
    return out


if __name__ == "__main__":
    main(tyro.cli(Args))
