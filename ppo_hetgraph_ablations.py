# The paper's ablation studies (Figs. 3, 4, 6, 7, 8), one command each.
#
#   python ppo_hetgraph_ablations.py --ablation mask --total-timesteps 20000 --seeds 1 2 3 --workers 2
#
# Every variant is a plain `ppo_hetgraph.py` run started as a subprocess (its own TensorBoard log, checkpoint and,
# with --track, a wandb run grouped by ablation), so each one can be resumed like any CleanRL run. After training,
# each checkpoint plays the same fixed evaluation episodes (greedy policy, 2 Hz by default); then the event files
# are read back and one figure per ablation is drawn, with a summary table (mean, std over seeds).
#
# Layout under --out:  runs/{variant_key}/seed{S}/  (the subprocess's working directory: it holds ppo_hetgraph's
# runs/{run_name}/ with the events and checkpoint.pt, train.log, train.json and done.json), {ablation}.png,
# summary.json, summary.md. A variant whose done.json exists (same command) is skipped on rerun; one whose training
# was cut short resumes from its checkpoint. The command is compared without the interpreter and the script's path,
# so a sweep folder moved to another checkout or machine keeps its finished runs. The paper's configuration (full
# curriculum, hybrid encoder, heterogeneous graph, viewpoint mask) is the reference arm of all four ablations and is
# trained once per seed.
#
# Peak memory: psutil is not a dependency, so a thread polls /proc every 0.2 s while a run trains. peak_rss_mib is
# the largest sampled sum of VmRSS over the run's process tree (learner + env workers); learner_hwm_mib is the
# learner process's own VmHWM (the kernel's exact high-water mark, where the network lives), as last read.
import glob
import json
import os
import shlex
import subprocess
import sys
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np
import tyro
from tqdm import tqdm

from explore_env.training.run import exploration_rate
from explore_env.world.specs import ROBOT, hz_label

HERE = os.path.dirname(os.path.abspath(__file__))
TRAIN_SCRIPT = os.path.join(HERE, "ppo_hetgraph.py")


@dataclass
class Args:
    ablation: Literal["curriculum", "encoder", "graph", "mask", "all"] = "all"
    """which ablation to run: curriculum (Fig. 3), encoder (Fig. 4), graph (Fig. 6), mask (Figs. 7-8), or all"""
    total_timesteps: int = 20_000
    """training decisions of every variant (passed to ppo_hetgraph.py)"""
    seeds: tuple[int, ...] = (1, 2, 3)
    """training seeds; every variant is trained once per seed"""
    workers: int = 2
    """runs trained at the same time (each is one ppo_hetgraph.py process and its env workers)"""
    track: bool = False
    """mirror each run to Weights and Biases, grouped by ablation (WANDB_RUN_GROUP)"""
    wandb_project_name: str = "hetgraph-explore"
    """the wandb's project name"""
    out: str = "results/ablations"
    """output folder: runs, figures and summary.json / summary.md"""
    teacher_coef: float = 0.0
    """every run's --teacher-coef: 0 trains the paper's PPO alone, as the paper's ablations did (ppo_hetgraph.py's
    default adds DAgger from a teacher that knows the map, 0.5)"""
    train_args: str = ""
    """extra flags for every ppo_hetgraph.py run, as one shell-quoted string given with `=` (e.g.
    --train-args="--map-side-m 16 24 --res-m 0.4");
    the variant's own flags come after them and win"""
    eval_episodes: int = 5
    """evaluation episodes per run; the same episode seeds (maps, scenes, starts) for every variant and seed"""
    eval_seed: int = 12345
    """seed of the evaluation episodes (episode e uses ppo_hetgraph.episode_seed(eval_seed, e))"""
    eval_decision_hz: Optional[float] = ROBOT.decision_hz
    """decision frequency of the evaluation (the paper's 2 Hz target); None is full traversal"""
    eval_map_side_m: Optional[float] = None
    """map side of the evaluation episodes in metres; None draws from the training range"""
    eval_max_decisions: Optional[int] = 400
    """truncation horizon of an evaluation episode (decisions); None is the env's default"""
    bins: int = 30
    """points of each training curve: episodes are averaged in this many bins of environment steps"""
    dry_run: bool = False
    """print the commands that would run, and run nothing"""
    progress_bar: bool = True
    """show a progress bar over runs"""


# The paper's configuration; each ablation arm changes one part of it.
PAPER = dict(curriculum="full", encoder="hybrid", graph="hetero", action_mask="viewpoint")
ABLATIONS = {  # ablation -> [(variant label, overrides of PAPER)]
    "curriculum": [("stage 1 only", dict(curriculum="stage1")), ("stage 4 only (2 Hz)", dict(curriculum="stage4")),
                   ("full curriculum", {})],
    "encoder": [("GCN-only", dict(encoder="gcn")), ("MHA-only", dict(encoder="mha")), ("hybrid (proposed)", {})],
    "graph": [("heterogeneous", {}), ("homogeneous", dict(graph="homo"))],
    "mask": [("viewpoint mask", {}), ("no mask", dict(action_mask="none"))],
}
FIGURE = {"curriculum": "Fig. 3", "encoder": "Fig. 4", "graph": "Fig. 6", "mask": "Figs. 7-8"}
CURVES = {  # ablation -> training curves drawn (TensorBoard tags)
    "curriculum": ["charts/episodic_return", "charts/exploration_rate", "charts/curriculum_stage"],
    "encoder": ["charts/episodic_return", "charts/travel_distance", "charts/SPS"],
    "graph": ["charts/episodic_return", "charts/travel_distance"],
    "mask": ["charts/episodic_return", "charts/travel_distance", "charts/exploration_rate"],
}
SUMMARY_METRICS = ["return", "travel_distance_m", "exploration_rate", "coverage", "completed", "exploration_time_s",
                   "wall_s", "peak_rss_mib", "learner_hwm_mib"]


def variant_key(cfg: dict) -> str:
    """A run folder name for a configuration: 'paper', or the parts that differ from it."""
    diff = [cfg[k] for k in PAPER if cfg[k] != PAPER[k]]
    return "paper" if not diff else "_".join({"none": "nomask"}.get(d, d) for d in diff)


def variant_flags(cfg: dict) -> list[str]:
    """ppo_hetgraph.py flags for a configuration (all four parts, explicitly)."""
    cur = {"full": ["--curriculum"], "stage1": ["--stage", "1"], "stage4": ["--stage", "4"]}[cfg["curriculum"]]
    return cur + ["--encoder", cfg["encoder"], "--graph", cfg["graph"], "--action-mask", cfg["action_mask"]]


def plan(args: Args) -> tuple[list[dict], dict]:
    """(jobs: one per distinct (configuration, seed), variants: ablation -> [(label, key)])."""
    names = list(ABLATIONS) if args.ablation == "all" else [args.ablation]
    jobs, variants = {}, {}
    for name in names:
        variants[name] = []
        for label, over in ABLATIONS[name]:
            cfg = {**PAPER, **over}
            key = variant_key(cfg)
            variants[name].append((label, key))
            for seed in args.seeds:
                job = jobs.setdefault((key, seed), dict(
                    key=key, seed=seed, ablations=[], labels=[], run_dir=os.path.abspath(os.path.join(args.out, "runs", key, f"seed{seed}")),
                    command=[sys.executable, TRAIN_SCRIPT, "--teacher-coef", str(args.teacher_coef),
                             *shlex.split(args.train_args), *variant_flags(cfg),
                             "--exp-name", key, "--seed", str(seed), "--total-timesteps", str(args.total_timesteps),
                             "--save-model", "--no-progress-bar"]
                            + (["--track", "--wandb-project-name", args.wandb_project_name] if args.track else []),
                ))
                job["ablations"].append(name)
                job["labels"].append(label)
    return list(jobs.values()), variants


def process_tree(pid: int) -> list[int]:
    pids, todo = [], [pid]
    while todo:
        p = todo.pop()
        pids.append(p)
        try:
            with open(f"/proc/{p}/task/{p}/children") as f:
                todo += [int(c) for c in f.read().split()]
        except OSError:
            pass
    return pids


def proc_kib(pid: int, field: str) -> int:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def run_training(job: dict, resume: Optional[str]) -> dict:
    """Run ppo_hetgraph.py in the job's folder; wall time and peak memory (see the header)."""
    cmd = job["command"] + (["--resume", os.path.abspath(resume)] if resume else [])
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    if "--track" in cmd:
        env["WANDB_RUN_GROUP"] = job["ablations"][0] if len(job["ablations"]) == 1 else "paper-config"
        env["WANDB_TAGS"] = ",".join(job["ablations"])
    peak = {"rss": 0, "hwm": 0}
    t0 = time.perf_counter()
    with open(os.path.join(job["run_dir"], "train.log"), "a") as log:
        proc = subprocess.Popen(cmd, cwd=job["run_dir"], stdout=log, stderr=subprocess.STDOUT, env=env)

        def poll():
            while proc.poll() is None:
                peak["rss"] = max(peak["rss"], sum(proc_kib(p, "VmRSS") for p in process_tree(proc.pid)))
                peak["hwm"] = max(peak["hwm"], proc_kib(proc.pid, "VmHWM"))
                time.sleep(0.2)

        watcher = threading.Thread(target=poll, daemon=True)
        watcher.start()
        rc = proc.wait()
        watcher.join()
    wall_s = time.perf_counter() - t0
    if rc != 0:
        raise RuntimeError(f"ppo_hetgraph.py exited with {rc} (see {job['run_dir']}/train.log)")
    return dict(wall_s=wall_s, peak_rss_mib=peak["rss"] / 1024, learner_hwm_mib=peak["hwm"] / 1024)


def evaluate_checkpoint(ckpt: str, args: Args) -> dict:
    """Greedy episodes of a checkpoint on the fixed evaluation seeds: the per-episode means of the paper's metrics."""
    import gymnasium as gym
    import torch

    import ppo_hetgraph as ph
    from explore_env.episode import run_episode
    from explore_env.planners.policy import PolicyPlanner

    torch.set_num_threads(1)
    planner = PolicyPlanner(ckpt)
    targs = planner.args
    if args.eval_max_decisions is not None:
        targs.max_decisions = args.eval_max_decisions
    side = args.eval_map_side_m
    if side is None:
        side = targs.map_side_m[0] if targs.map_side_m[0] == targs.map_side_m[1] else tuple(targs.map_side_m)
    env = gym.make(targs.env_id, **{**ph.env_kwargs(targs, side), "decision_hz": args.eval_decision_hz})
    rows = []
    for e in range(args.eval_episodes):
        r = run_episode(env, planner, ph.episode_seed(args.eval_seed, e))
        rows.append(dict(return_=r["return"], travel_distance_m=r["distance_m"], coverage=r["coverage"],
                         exploration_rate=exploration_rate(r["coverage"] - r["start_coverage"], r["distance_m"]),
                         completed=float(r["completed"]), exploration_time_s=r["exploration_time_s"]))
    env.close()
    return {k.rstrip("_"): float(np.mean([r[k] for r in rows])) for k in rows[0]}


def newest_checkpoint(run_dir: str) -> Optional[str]:
    """The checkpoint a run folder resumes from: the last of its runs/*/checkpoint.pt by name (CleanRL's run names end
    in the start's unix time), or None."""
    ckpts = sorted(glob.glob(os.path.join(run_dir, "runs", "*", "checkpoint.pt")))
    return ckpts[-1] if ckpts else None


def run_job(job: dict, args: Args) -> dict:
    """Train (or resume, or skip) one run, then evaluate it; writes done.json. Runs in a worker process."""
    os.makedirs(job["run_dir"], exist_ok=True)
    done_path = os.path.join(job["run_dir"], "done.json")
    if os.path.exists(done_path):
        with open(done_path) as f:
            done = json.load(f)
        if done["command"][2:] != job["command"][2:]:
            raise RuntimeError(f"{job['run_dir']} holds a finished run of another command; use another --out")
        # the folder may have moved (another checkout or machine): the run is the one beside done.json now
        ckpt = newest_checkpoint(job["run_dir"])
        return dict(done, run=os.path.dirname(ckpt) if ckpt else done["run"], skipped=True)
    train_path = os.path.join(job["run_dir"], "train.json")
    if os.path.exists(train_path):  # trained earlier; only the evaluation is missing
        with open(train_path) as f:
            train = json.load(f)
    else:
        train = run_training(job, resume=newest_checkpoint(job["run_dir"]))
        with open(train_path, "w") as f:
            json.dump(dict(train, command=job["command"]), f, indent=1)
    ckpt = newest_checkpoint(job["run_dir"])
    if ckpt is None:
        raise RuntimeError(f"no checkpoint under {job['run_dir']}/runs")
    done = dict(key=job["key"], seed=job["seed"], command=job["command"], run=os.path.dirname(ckpt),
                train={k: train[k] for k in ("wall_s", "peak_rss_mib", "learner_hwm_mib")},
                eval=evaluate_checkpoint(ckpt, args))
    with open(done_path, "w") as f:
        json.dump(done, f, indent=1)
    return dict(done, skipped=False)


def read_scalars(run: str, tags: list[str]) -> dict:
    """tag -> (steps, values) from a run's TensorBoard event files."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(run, size_guidance={"scalars": 0})
    acc.Reload()
    have = set(acc.Tags()["scalars"])
    return {t: (np.array([e.step for e in acc.Scalars(t)]), np.array([e.value for e in acc.Scalars(t)]))
            for t in tags if t in have}


def binned(steps: np.ndarray, values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Mean of the values in each step bin; an empty bin repeats the last one (NaN before the first episode)."""
    idx = np.clip(np.digitize(steps, edges) - 1, 0, len(edges) - 2)
    out = np.full(len(edges) - 1, np.nan)
    for b in range(len(out)):
        sel = idx == b
        out[b] = values[sel].mean() if sel.any() else (out[b - 1] if b else np.nan)
    return out


def draw(name: str, variants: list, results: dict, args: Args, path: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tags = CURVES[name]
    edges = np.linspace(0, args.total_timesteps, args.bins + 1)
    mid = 0.5 * (edges[1:] + edges[:-1])
    fig, axes = plt.subplots(1, len(tags) + 1, figsize=(4.2 * (len(tags) + 1), 3.4))
    for label, key in variants:
        runs = [results[(key, s)] for s in args.seeds if (key, s) in results]
        curves = {t: [] for t in tags}
        for r in runs:
            for t, (st, va) in read_scalars(r["run"], tags).items():
                curves[t].append(binned(st, va, edges))
        for ax, t in zip(axes, tags):
            if not curves[t]:
                continue
            c = np.array(curves[t])
            with warnings.catch_warnings():  # bins before a variant's first episode are NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                m, s = np.nanmean(c, 0), np.nanstd(c, 0)
            (line,) = ax.plot(mid, m, label=label)
            ax.fill_between(mid, m - s, m + s, color=line.get_color(), alpha=0.25)
    for ax, t in zip(axes, tags):
        ax.set_title(t, fontsize=9)
        ax.set_xlabel("environment steps")
    axes[0].legend(fontsize=8)
    # Last panel: the fixed evaluation episodes' return, mean and std over seeds.
    ax = axes[-1]
    for i, (label, key) in enumerate(variants):
        vals = [results[(key, s)]["eval"]["return"] for s in args.seeds if (key, s) in results]
        if vals:
            ax.bar(i, np.mean(vals), yerr=np.std(vals), capsize=4)
    ax.set_xticks(range(len(variants)), [lab for lab, _ in variants], rotation=15, fontsize=8)
    hz = hz_label(args.eval_decision_hz)
    ax.set_title(f"eval return ({args.eval_episodes} fixed episodes, {hz})", fontsize=9)
    fig.suptitle(f"{FIGURE[name]} ablation: {name} ({args.total_timesteps} steps, {len(args.seeds)} seed(s))",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summarise(name: str, variants: list, results: dict, args: Args) -> dict:
    out = dict(figure=FIGURE[name], total_timesteps=args.total_timesteps, seeds=list(args.seeds),
               train_args=args.train_args, eval_episodes=args.eval_episodes, eval_seed=args.eval_seed,
               eval_decision_hz=args.eval_decision_hz, eval_max_decisions=args.eval_max_decisions, variants={})
    for label, key in variants:
        runs = [results[(key, s)] for s in args.seeds if (key, s) in results]
        if not runs:
            out["variants"][label] = dict(key=key, failed=True)
            continue
        metrics = {}
        for m in SUMMARY_METRICS:
            vals = [{**r["eval"], **r["train"]}[m] for r in runs]
            metrics[m] = dict(mean=float(np.mean(vals)), std=float(np.std(vals)), per_seed=vals)
        out["variants"][label] = dict(key=key, seeds=[r["seed"] for r in runs], metrics=metrics)
    return out


def write_markdown(summary: dict, path: str):
    lines = ["# Ablation summary", "",
             "Evaluation metrics are per-episode means over the fixed evaluation episodes (greedy policy), then mean "
             "± std over seeds; wall time and peak memory are per training run. Written by "
             "`ppo_hetgraph_ablations.py`.", ""]
    for name, s in summary.items():
        hz = hz_label(s["eval_decision_hz"])
        lines += [f"## {name} ({s['figure']})", "",
                  f"{s['total_timesteps']} training steps, seeds {s['seeds']}, train args `{s['train_args']}`; "
                  f"{s['eval_episodes']} evaluation episodes (seed {s['eval_seed']}) at {hz}, at most "
                  f"{s['eval_max_decisions']} decisions each.", "",
                  "| variant | " + " | ".join(SUMMARY_METRICS) + " |", "|---" * (len(SUMMARY_METRICS) + 1) + "|"]
        for label, v in s["variants"].items():
            if v.get("failed"):
                lines.append(f"| {label} | " + " | ".join(["failed"] * len(SUMMARY_METRICS)) + " |")
                continue
            cells = [f"{v['metrics'][m]['mean']:.3g} ± {v['metrics'][m]['std']:.2g}" for m in SUMMARY_METRICS]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines.append("")
    with open(path, "w") as f:
        f.write("\n".join(lines))


if __name__ == "__main__":
    args = tyro.cli(Args)
    jobs, variants = plan(args)
    if args.dry_run:
        for name, vs in variants.items():
            print(f"# {name} ({FIGURE[name]})")
            for label, key in vs:
                for job in jobs:
                    if job["key"] == key:
                        print(f"[{name}] {label} seed {job['seed']}: (cd {shlex.quote(job['run_dir'])} && "
                              f"{shlex.join(job['command'])})")
        sys.exit(0)

    os.makedirs(args.out, exist_ok=True)
    results, failed = {}, []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {pool.submit(run_job, job, args): job for job in jobs}
        bar = tqdm(total=len(jobs), desc="ablation runs", disable=not args.progress_bar)
        for fut in as_completed(futures):
            job = futures[fut]
            try:
                r = fut.result()
                results[(job["key"], job["seed"])] = r
                bar.set_postfix_str(f"{job['key']} seed {job['seed']}{' (skipped: done)' if r['skipped'] else ''}")
            except Exception as e:  # a failed variant is reported; the others still finish
                failed.append(f"{'/'.join(job['labels'])} [{job['key']}] seed {job['seed']}: {e}")
            bar.update(1)
        bar.close()

    summary_path = os.path.join(args.out, "summary.json")
    summary = {}
    if os.path.exists(summary_path):  # other ablations written earlier into the same --out are kept
        with open(summary_path) as f:
            summary = json.load(f)
    for name, vs in variants.items():
        summary[name] = summarise(name, vs, results, args)
        if any((key, s) in results for _, key in vs for s in args.seeds):
            draw(name, vs, results, args, os.path.join(args.out, f"{name}.png"))
            print(f"wrote {os.path.join(args.out, name + '.png')}")
    with open(summary_path, "w") as f:
        json.dump(summary, f, indent=1)
    write_markdown(summary, os.path.join(args.out, "summary.md"))
    print(f"wrote {summary_path} and summary.md")
    if failed:
        print("failed runs:\n  " + "\n  ".join(failed), file=sys.stderr)
        sys.exit(1)
