"""Table I of the paper: runtime, exploration time, movement distance and velocity of each
method on Pillars, Partitions and Maze, from identical random starts, to 95% coverage.

Every method runs in the same env (``explore_env/HetGraphExplore-v0``: 40 m LiDAR, 2 m/s,
2.5 m/s^2, 2 Hz decisions by default) through the planner interface of
``explore_env.planners.classical``. Trial ``t`` of a scene resets every method's env with the seed
``seed + t``, so all methods get the same map and start (both are recorded and checked).
The oracle (the true map known in advance: a greedy cover by viewpoints and a tour) is
the reference row; each method's distance is also given as a ratio to it.

    python benchmarks/table1.py --methods nearest_frontier fael tare --scenes pillars partitions maze --trials 10 --out results/table1
    python benchmarks/table1.py --quick                          # small maps, 1 trial: what the tests run
    python benchmarks/table1.py --map-dir maps/ --trials 3       # every PNG / ROS YAML map in a folder
    python benchmarks/table1.py --checkpoint runs/x/checkpoint.pt  # adds the learned policy ("Proposed")

Writes to ``--out``: ``results.json`` (settings, machine, one record per episode),
``table1.md`` (the paper's layout, then a diagnostics table: median distance to 25-95 %
coverage and goal switches per 100 decisions), ``trajectories.png`` (the paper's Fig. 2
idea: one panel per method for trial ``--fig-trial``, the path blue to red by time) and
``coverage.png`` (coverage against distance driven, median over trials, per scene).

Runtime is the mean wall-clock time per decision of the env's sensing and graph update
(``env.last_compute_s``) plus the planner's own planning time, measured inside the
worker processes (one episode per process at a time, so on a loaded machine it is slower
than on an idle one). Averages are over all trials; std is the sample standard deviation
(ddof=1); velocity is average distance / average time, as in the paper's table.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import tyro
from report import machine_info, write_json

from explore_env.planners.classical import LABELS, METHODS
from explore_env.world.scenes import PAPER_SCENES
from explore_env.world.specs import ROBOT, hz_label, positive


@dataclass
class Args:
    methods: list[str] = field(default_factory=lambda: list(METHODS))
    """classical planners to run: nearest_frontier, fael, tare (the policy comes with --checkpoint); also teacher,
    issue 26's teacher that knows the true map, oracle_replan, the first stop of the oracle's tour from where
    the robot is, and fael_rollout, FAEL-like improved by rollouts on a copy of the world (references, like the
    oracle, never classical rows)"""
    scenes: list[str] = field(default_factory=lambda: list(PAPER_SCENES))
    """generated scenes to run (ignored with --map-dir)"""
    trials: int = 10
    """trials per scene; trial t resets every method with the seed `seed + t`"""
    out: str = "results/table1"
    """output folder for results.json, table1.md, trajectories.png and coverage.png"""
    map_dir: Optional[str] = None
    """run on every map file (PNG or ROS YAML) in this folder instead of the generated scenes"""
    res_m: Optional[float] = None
    """grid resolution in metres per cell (generated scenes) or per pixel (map files; it also overrides a ROS
    YAML's resolution, as the env does); None is the env's default (0.2 m)"""
    sensor_range_m: Optional[float] = None
    """the LiDAR range in metres; None is the env's default (40 m)"""
    checkpoint: list[str] = field(default_factory=list)
    """ppo_hetgraph.py checkpoints to add as rows (hybrid encoder: "Proposed", mha: "DRLE-like")"""
    seed: int = 0
    """seed of trial 0"""
    map_side_m: Optional[float] = None
    """side of the generated maps in metres; None is the paper's size"""
    decision_hz: Optional[float] = ROBOT.decision_hz
    """decision frequency in Hz for every method; None is full traversal (drive to each goal)"""
    coverage_goal: float = 0.95
    """an episode ends at this coverage"""
    max_decisions: Optional[int] = None
    """truncate episodes after this many decisions; None is the env's default (1,500 s of decisions)"""
    oracle: bool = True
    """compute the oracle reference row (true map known in advance)"""
    workers: int = os.cpu_count() or 1
    """worker processes (one episode each at a time); 1 runs everything in this process"""
    fig_trial: int = 0
    """the trial drawn in trajectories.png"""
    policy_max_nodes: Optional[int] = None
    """graph nodes kept for the learned policy; None is the env's default (2048), the classical planners' size
    (the network is size-agnostic; a smaller cap than the other methods' would handicap it)"""
    policy_loop_breaker: bool = False
    """give the learned policy the classical planners' loop breaker (a state seen before keeps its goal)"""
    policy_loop_tol_m: float = 0.0
    """with --policy-loop-breaker: a state recurs when position and previous goal are within this many metres of an
    earlier one's (0: to the bit, as the classical planners)"""
    policy_commit: Optional[float] = None
    """commitment for the learned policy (at least 1; None: off): on its way to a goal it keeps that goal unless
    the network's favourite is more than this many times as probable (planners.policy.PolicyPlanner); its rows
    are labelled "(commit K)" and paired.py keeps them apart from the same checkpoint's other rows"""
    quick: bool = False
    """small maps (24 m side) and 1 trial: a couple of minutes"""
    merge: Optional[str] = None
    """an earlier run's results.json at the same protocol (scenes or maps, trials, seed, sizes, frequency,
    goal): its rows join this run's in one table, so a new checkpoint's row needs no rerun of the planners (a
    row this run also produces is replaced; runtimes come from the run that made each row)"""


# the settings two runs must share for their rows to stand in one table (--merge)
PROTOCOL = ("scenes", "map_dir", "res_m", "sensor_range_m", "trials", "seed", "map_side_m", "decision_hz",
            "coverage_goal", "max_decisions", "policy_max_nodes", "policy_loop_breaker", "policy_loop_tol_m")
LOWER_IS_BETTER = ("runtime_s", "time_avg", "time_std", "dist_avg", "dist_std", "ratio")


# --------------------------------------------------------------------------- workers

def _init_worker() -> None:
    import warnings

    warnings.filterwarnings("ignore", message=".*reward scale.*")
    try:
        import numba

        numba.set_num_threads(1)
    except (ImportError, ValueError):
        pass
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def _make_env(task: dict, extra: dict | None = None):
    import gymnasium as gym

    import explore_env  # noqa: F401  (registers the env)

    kw = dict(decision_hz=task["decision_hz"], coverage_goal=task["coverage_goal"])
    if task["map_path"] is not None:
        kw["map_path"] = task["map_path"]
    else:
        kw.update(scene=task["scene"], map_side_m=task["map_side_m"])
    kw.update({k: task[k] for k in ("res_m", "sensor_range_m") if task.get(k) is not None})
    if task["max_decisions"] is not None:
        kw["max_decisions"] = task["max_decisions"]
    kw.update(extra or {})
    return gym.make("explore_env/HetGraphExplore-v0", **kw)


def run_task(task: dict) -> dict:
    """One task: an episode of one method, or (method "map") the map's statistics and oracle."""
    _init_worker()
    from explore_env.episode import run_episode
    from explore_env.planners.classical import make_planner
    from explore_env.planners.oracle import ReplannedOracle, TruthTeacher, oracle_tour

    keep = task["trial"] == task["fig_trial"]
    base = {k: task[k] for k in ("scene", "trial", "seed")}
    t0 = time.perf_counter()
    if task["method"] == "map":
        from explore_env.world.maps import complexity

        env = _make_env(task)
        env.reset(seed=task["seed"])
        u = env.unwrapped
        rec = dict(base, method="map", map=u.gm.name, start_xy=[float(v) for v in u.pos],
                   area_m2=float(u._n_reach * u.res_m ** 2), complexity=float(complexity(u.gm)))
        if task["oracle"]:
            o = oracle_tour(u.truth, u.pos, u.res_m, u.sensor_range_m, task["coverage_goal"])
            rec.update(oracle_length_m=o.length_m, oracle_coverage=o.coverage, oracle_stops=len(o.stops_xy) - 1,
                       oracle_time_s=o.time_s, oracle_lower_time_s=o.length_m / u.v_max)
            if keep:
                rec["path"] = o.path_xy
        if keep:
            rec["truth"] = np.asarray(u.truth)
            rec["res_m"] = u.res_m
        env.close()
    else:
        if task["method"] == "policy":
            from explore_env.planners.policy import PolicyPlanner

            planner = PolicyPlanner(task["checkpoint"], loop_breaker=task.get("policy_loop_breaker", False),
                                    loop_tol_m=task.get("policy_loop_tol_m", 0.0),
                                    commit=task.get("policy_commit"))
            if planner.commit is not None:
                planner.label = f"{planner.label} (commit {planner.commit:g})"
        elif task["method"] == "teacher":  # knows the true map: a reference for imitation, never a classical row
            planner = TruthTeacher()
        elif task["method"] == "oracle_replan":  # the oracle's first stop from where the robot is (issue 33)
            planner = ReplannedOracle()
        elif task["method"] == "fael_rollout":  # FAEL-like's alternatives tried on a copy of the world (issue 33)
            from explore_env.planners.rollout import RolloutFAEL

            planner = RolloutFAEL()
        else:
            planner = make_planner(task["method"])
        _init_worker()  # again: the policy has just imported torch
        extra = dict(planner.env_kwargs)
        if task["method"] == "policy" and task.get("policy_max_nodes") is not None:
            extra["max_nodes"] = task["policy_max_nodes"]  # e.g. its training graph size, as an ablation
        env = _make_env(task, extra)
        rec = run_episode(env, planner, task["seed"], keep_trajectory=keep)
        if keep:
            rec["path"] = rec.pop("trajectory")
        rec.update(base, method=task["method"], label=getattr(planner, "label", task["method"]),
                   checkpoint=task.get("checkpoint"), commit=getattr(planner, "commit", None),
                   max_nodes=env.unwrapped.max_nodes,
                   res_m=env.unwrapped.res_m, sensor_range_m=env.unwrapped.sensor_range_m)
        env.close()
    rec["wall_s"] = time.perf_counter() - t0
    return rec


# --------------------------------------------------------------------------- the table

def _stats(xs) -> tuple[float, float]:
    xs = np.asarray(xs, np.float64)
    return float(xs.mean()), float(xs.std(ddof=1)) if len(xs) > 1 else 0.0


def relabel_shared_labels(records: list[dict]) -> None:
    """Two checkpoints with the same row label (e.g. two hybrid-encoder runs, both "Proposed") get their file
    names appended, "Proposed (a.pt)" and "Proposed (b.pt)", so their episodes stay in separate rows."""
    by_label: dict[str, set] = {}
    for r in records:
        if r.get("checkpoint"):
            by_label.setdefault(r["label"], set()).add(r["checkpoint"])
    for r in records:
        if r.get("checkpoint") and len(by_label[r["label"]]) > 1:
            names = {c: os.path.basename(c) for c in by_label[r["label"]]}
            if len(set(names.values())) < len(names):  # same file name in two folders: use the paths
                names = {c: c for c in names}
            r["label"] = f"{r['label']} ({names[r['checkpoint']]})"


def _progress(eps: list[dict]) -> dict:
    """Where a method spends its distance: the median over trials of the distance at which coverage first reached
    5 %, 10 %, ... 95 % (None where a trial never did), and goal switches (changes of mind) per 100 decisions."""
    levels = [e["distance_at_coverage"] for e in eps if e.get("distance_at_coverage")]
    if not levels:
        return {}
    med = [None if any(d[q] is None for d in levels) else float(np.median([d[q] for d in levels]))
           for q in range(len(levels[0]))]
    rate = float(np.mean([100.0 * e["goal_switches"] / max(e["decisions"], 1) for e in eps]))
    return dict(distance_at_coverage=med, switches_per_100=rate)


def summarise(episodes: list[dict], maps: list[dict], order: list[str]) -> dict:
    """Per scene and row label: the Table I numbers (and the oracle row)."""
    out: dict = {}
    for scene in dict.fromkeys(m["scene"] for m in maps):
        ms = {m["trial"]: m for m in maps if m["scene"] == scene}
        rows = {}
        for label in order:
            eps = sorted((e for e in episodes if e["scene"] == scene and e["label"] == label), key=lambda e: e["trial"])
            if not eps:
                continue
            t_avg, t_std = _stats([e["exploration_time_s"] for e in eps])
            d_avg, d_std = _stats([e["distance_m"] for e in eps])
            ratios = [e["distance_m"] / ms[e["trial"]]["oracle_length_m"] for e in eps
                      if ms.get(e["trial"], {}).get("oracle_length_m", 0) > 0]
            rows[label] = dict(runtime_s=float(np.mean([e["runtime_s"] for e in eps])), time_avg=t_avg, time_std=t_std,
                               dist_avg=d_avg, dist_std=d_std, velocity=d_avg / t_avg if t_avg > 0 else float("nan"),
                               ratio=float(np.mean(ratios)) if ratios else float("nan"),
                               completed=sum(e["completed"] for e in eps), n=len(eps),
                               coverage=float(np.mean([e["coverage"] for e in eps])), **_progress(eps))
        if all("oracle_length_m" in m for m in ms.values()):
            d_avg, d_std = _stats([m["oracle_length_m"] for m in ms.values()])
            t_avg, t_std = _stats([m["oracle_lower_time_s"] for m in ms.values()])
            rows["Oracle"] = dict(runtime_s=float("nan"), time_avg=t_avg, time_std=t_std, dist_avg=d_avg,
                                  dist_std=d_std, velocity=d_avg / t_avg if t_avg > 0 else float("nan"), ratio=1.0,
                                  completed=len(ms), n=len(ms),
                                  coverage=float(np.mean([m["oracle_coverage"] for m in ms.values()])))
        out[scene] = dict(area_m2=float(np.mean([m["area_m2"] for m in ms.values()])),
                          complexity=float(np.mean([m["complexity"] for m in ms.values()])), rows=rows)
    return out


def markdown(summary: dict) -> str:
    cols = [("runtime_s", "Runtime (s)", "{:.3f}"), ("time_avg", "Expl. time avg (s)", "{:.1f}"),
            ("time_std", "Expl. time std", "{:.1f}"), ("dist_avg", "Distance avg (m)", "{:.1f}"),
            ("dist_std", "Distance std", "{:.1f}"), ("velocity", "Velocity (m/s)", "{:.3f}"),
            ("ratio", "Distance / oracle", "{:.2f}"), ("completed", "Completed", "{}")]
    lines = ["| Scene & Expl. Area & Complexity | Method | " + " | ".join(c[1] for c in cols) + " |",
             "|---|---|" + "---|" * len(cols)]
    for scene, s in summary.items():
        methods = {k: v for k, v in s["rows"].items() if k != "Oracle"}
        best = {key: min((r[key] for r in methods.values() if np.isfinite(r[key])), default=None)
                for key in LOWER_IS_BETTER}
        for q, (label, r) in enumerate(s["rows"].items()):
            head = f"{scene.capitalize()} {s['area_m2']:.0f} m² {s['complexity']:.3f}" if q == 0 else ""
            cells = []
            for key, _, fmt in cols:
                v = r[key]
                if key == "completed":
                    cells.append(f"{v}/{r['n']}")
                    continue
                if not np.isfinite(v):
                    cells.append("–")
                    continue
                txt = fmt.format(v)
                if label != "Oracle" and key in LOWER_IS_BETTER and len(methods) > 1 and best[key] is not None \
                        and fmt.format(best[key]) == txt and not (key.endswith("_std") and r["n"] < 2):
                    txt = f"**{txt}**"
                cells.append(txt)
            lines.append(f"| {head} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def markdown_progress(summary: dict) -> str:
    """The diagnostics table: median distance to 25/50/75/90/95 % coverage and goal switches per 100 decisions."""
    from explore_env.episode import COVERAGE_LEVELS

    show = (0.25, 0.5, 0.75, 0.9, 0.95)
    idx = [COVERAGE_LEVELS.index(v) for v in show]
    lines = ["| Scene | Method | " + " | ".join(f"Distance to {v:.0%} (m)" for v in show) + " | Goal switches / 100 |",
             "|---|---|" + "---|" * (len(show) + 1)]
    for scene, s in summary.items():
        for q, (label, r) in enumerate((k, v) for k, v in s["rows"].items() if "distance_at_coverage" in v):
            d = r["distance_at_coverage"]
            cells = ["–" if d[i] is None else f"{d[i]:.0f}" for i in idx]
            lines.append(f"| {scene.capitalize() if q == 0 else ''} | {label} | " + " | ".join(cells) +
                         f" | {r['switches_per_100']:.1f} |")
    return "\n".join(lines) + "\n"


def coverage_figure(png: Path, summary: dict) -> None:
    """Coverage against distance driven, per scene: the median over trials of each method (a lower-right curve
    explores faster); the oracle's tour length as a dashed line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from explore_env.episode import COVERAGE_LEVELS

    scenes = list(summary)
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.2 * len(scenes), 3.4), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        for label, r in summary[scene]["rows"].items():
            if label == "Oracle":
                ax.axvline(r["dist_avg"], color="k", ls="--", lw=1, label=f"Oracle ({r['dist_avg']:.0f} m)")
                continue
            d = r.get("distance_at_coverage")
            if not d:
                continue
            pts = [(x, c) for x, c in zip(d, COVERAGE_LEVELS) if x is not None]
            ax.plot([0.0] + [p[0] for p in pts], [0.0] + [100 * p[1] for p in pts], marker=".", label=label)
        ax.set_title(scene)
        ax.set_xlabel("distance driven (m)")
        ax.set_ylabel("coverage (%), median over trials")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def figure(png: Path, episodes: list[dict], maps: list[dict], order: list[str], trial: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from explore_env.render import plot_trajectory

    scenes = [m["scene"] for m in maps if m["trial"] == trial and "truth" in m]
    drawn = {e["label"] for e in episodes if e["trial"] == trial and e.get("path") is not None}
    labels = [lb for lb in order if lb in drawn] + (["Oracle"] if any("path" in m for m in maps) else [])
    fig, axes = plt.subplots(len(scenes), len(labels), figsize=(3.2 * len(labels), 3.3 * len(scenes)), squeeze=False)
    for i, scene in enumerate(scenes):
        m = next(m for m in maps if m["scene"] == scene and m["trial"] == trial)
        for j, label in enumerate(labels):
            ax = axes[i, j]
            if label == "Oracle":
                path, title = m.get("path"), f"Oracle\n{m.get('oracle_length_m', 0):.0f} m"
            else:
                e = next((e for e in episodes
                          if e["scene"] == scene and e["trial"] == trial and e["label"] == label), None)
                path = None if e is None else e.get("path")
                title = label if e is None else f"{label}\n{e['distance_m']:.0f} m, {e['exploration_time_s']:.0f} s"
            plot_trajectory(ax, m["truth"], np.zeros((0, 2)) if path is None else path, m["res_m"],
                            title=f"{scene}: {title}" if j == 0 else title)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- main

def map_files(folder: str) -> list[str]:
    """Map files of a folder: ROS YAMLs, and images no YAML of the folder names."""
    from explore_env.world.mapio import IMAGE_EXTS, YAML_EXTS

    d = Path(folder)
    if not d.is_dir():
        raise SystemExit(f"table1: --map-dir {folder!r} is not a folder")
    files = sorted(p for p in d.iterdir() if p.suffix.lower() in IMAGE_EXTS + YAML_EXTS)
    named = set()
    for p in files:
        if p.suffix.lower() in YAML_EXTS:
            for line in p.read_text(errors="replace").splitlines():
                if line.strip().startswith("image:"):
                    named.add((d / line.split(":", 1)[1].strip().strip("'\"")).resolve())
    files = [str(p) for p in files if p.suffix.lower() in YAML_EXTS or p.resolve() not in named]
    if not files:
        raise SystemExit(f"table1: no map files (PNG or ROS YAML) in {folder!r}")
    return files


def load_merge(path: str, args: Args) -> dict:
    """--merge: an earlier results.json, checked against this run's protocol."""
    try:
        with open(path) as f:
            prev = json.load(f)
        prev_args, episodes, maps = prev["meta"]["args"], prev["episodes"], prev["maps"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise SystemExit(f"table1: --merge {path!r} is not a results.json of this program ({e})") from None
    now = asdict(args)
    if args.map_dir is not None:  # maps from a folder: the folder's files, not the (ignored) scene list
        now["scenes"] = prev_args.get("scenes")
    def same(v):  # JSON gives lists where the dataclass holds tuples
        return list(v) if isinstance(v, (list, tuple)) else v

    default = asdict(Args())  # a setting older files lack had its default there
    clash = [f"{k}: {prev_args.get(k, default[k])!r} there, {now[k]!r} here" for k in PROTOCOL
             if same(prev_args.get(k, default[k])) != same(now[k])]
    if clash:
        raise SystemExit(f"table1: --merge {path!r} was run at another protocol:\n  " + "\n  ".join(clash))
    return dict(episodes=episodes, maps=maps, command=prev["meta"].get("command", "?"))


def thin_path(path, step_m: float = 0.5) -> list:
    """A trajectory for results.json: its points at least ``step_m`` apart (and the last), to the centimetre."""
    p = np.asarray(path, np.float64).reshape(-1, 2)
    keep, last = [0], p[0]
    for i in range(1, len(p)):
        if np.hypot(*(p[i] - last)) >= step_m or i == len(p) - 1:
            keep.append(i)
            last = p[i]
    return np.round(p[keep], 2).tolist()


def merge_runs(prev: dict, episodes: list[dict], maps: list[dict]) -> list[dict]:
    """The earlier run's episodes joined to this run's (a row this run produced again is dropped from the
    earlier run), and the earlier run's oracle numbers given to this run's map records where it computed none.
    The maps must be the same: the same start on every scene and trial."""
    def key(r):  # one row per planner, or per checkpoint and commitment
        return (r.get("checkpoint"), r.get("commit")) if r.get("checkpoint") else r["method"]

    here = {key(e) for e in episodes}
    old_maps = {(m["scene"], m["trial"]): m for m in prev["maps"]}
    for m in maps:
        o = old_maps.get((m["scene"], m["trial"]))
        if o is None or not np.allclose(o["start_xy"], m["start_xy"]):
            raise SystemExit(f"table1: --merge: {m['scene']} trial {m['trial']} is not the same map and start in "
                             "both runs")
        for k, v in o.items():  # the oracle's numbers (run_task's oracle_* fields), where this run has none
            if k.startswith("oracle_") and k not in m:
                m[k] = v
    return [e for e in prev["episodes"] if key(e) not in here]


TABLE_METHODS = METHODS + ("teacher", "oracle_replan", "fael_rollout")  # the classical planners, three that know the map


def check_args(args: Args) -> None:
    """Exit with one line on a bad command line (an unknown method, a checkpoint that does not load, ...)."""
    for m in args.methods:
        if m not in TABLE_METHODS:
            raise SystemExit(f"table1: unknown method {m!r} ({', '.join(TABLE_METHODS)}; "
                             "the policy comes with --checkpoint)")
    if args.checkpoint:
        from ppo_hetgraph import CheckpointError, load_policy

        for c in args.checkpoint:  # a bad file fails here, with its reason, not in a worker
            try:
                load_policy(c)
            except CheckpointError as e:
                raise SystemExit(f"table1: {e}") from None
    if args.trials < 1:
        raise SystemExit("table1: --trials must be at least 1")
    if not args.policy_loop_tol_m >= 0:
        raise SystemExit(f"table1: --policy-loop-tol-m must be 0 or more metres, got {args.policy_loop_tol_m:g}")
    if args.policy_commit is not None and not args.policy_commit >= 1:
        raise SystemExit(f"table1: --policy-commit must be at least 1, got {args.policy_commit}")
    for name in ("res_m", "sensor_range_m"):
        if getattr(args, name) is not None:
            try:
                positive(getattr(args, name), f"--{name.replace('_', '-')}")
            except ValueError as e:
                raise SystemExit(f"table1: {e}") from None


def map_sources(args: Args) -> list:
    """(name, map file or None) per scene or map file of the run."""
    if args.map_dir is not None:
        return [(Path(p).stem, p) for p in map_files(args.map_dir)]
    from explore_env.world.scenes import SCENES

    bad = [s for s in args.scenes if s not in SCENES]
    if bad:
        raise SystemExit(f"table1: unknown scenes {bad}; choose from {', '.join(SCENES)}")
    return [(s, None) for s in args.scenes]


def make_tasks(args: Args, sources: list) -> list:
    """One task per (trial, map, method), and one "map" task per (trial, map) that records the map and its oracle."""
    runs = [(m, None) for m in args.methods] + [("policy", c) for c in args.checkpoint]
    common = dict(decision_hz=args.decision_hz, coverage_goal=args.coverage_goal, map_side_m=args.map_side_m,
                  max_decisions=args.max_decisions, fig_trial=args.fig_trial, oracle=args.oracle,
                  policy_max_nodes=args.policy_max_nodes, policy_loop_breaker=args.policy_loop_breaker,
                  policy_loop_tol_m=args.policy_loop_tol_m,
                  policy_commit=args.policy_commit, res_m=args.res_m, sensor_range_m=args.sensor_range_m)
    tasks = []
    for t in range(args.trials):
        for scene, path in sources:
            base = dict(common, scene=scene, map_path=path, trial=t, seed=args.seed + t)
            tasks.append(dict(base, method="map"))
            tasks += [dict(base, method=m, checkpoint=c) for m, c in runs]
    return tasks


def run_tasks(tasks: list, workers: int) -> list:
    """Every task's record, in this process or in a pool of `workers` (with a progress bar)."""
    from tqdm import tqdm

    results = []
    bar = tqdm(total=len(tasks), desc="table1", unit="task", dynamic_ncols=True)
    if workers <= 1:
        for task in tasks:
            results.append(run_task(task))
            bar.update(1)
    else:
        with mp.get_context("spawn").Pool(min(workers, len(tasks)), initializer=_init_worker) as pool:
            for rec in pool.imap_unordered(run_task, tasks):
                results.append(rec)
                bar.update(1)
                bar.set_postfix_str(f"{rec['method']} {rec['scene']} #{rec['trial']}")
    bar.close()
    return results


def collate(results: list, prev, sources: list, methods) -> tuple:
    """(maps, episodes, the rows' order, the episodes merged from `prev`) from the records of this run and an
    earlier one's; warns when an episode did not start where its trial's map did."""
    merged = []
    if prev is not None:
        merged = merge_runs(prev, [r for r in results if r["method"] != "map"],
                            [r for r in results if r["method"] == "map"])
        for e in merged:  # an earlier run's drawn trajectory (its figure trial's) comes back as an array
            if e.get("path") is not None:
                e["path"] = np.asarray(e["path"], np.float64).reshape(-1, 2)
        results = results + merged
    relabel_shared_labels(results)
    rank = {scene: q for q, (scene, _) in enumerate(sources)}
    maps = sorted((r for r in results if r["method"] == "map"), key=lambda r: (rank[r["scene"]], r["trial"]))
    episodes = sorted((r for r in results if r["method"] != "map"),
                      key=lambda r: (rank[r["scene"]], r["trial"], r["label"]))
    merged_planners = [LABELS[m] for m in METHODS if any(e["method"] == m for e in merged)]
    order = list(dict.fromkeys([LABELS[m] for m in methods] + merged_planners + [e["label"] for e in episodes]))
    start = {(m["scene"], m["trial"]): m["start_xy"] for m in maps}  # identical starts across methods, per trial
    mism = [e for e in episodes if not np.allclose(e["start_xy"], start[(e["scene"], e["trial"])])]
    if mism:
        print(f"table1: warning: {len(mism)} episodes did not start where their trial's map task did")
    return maps, episodes, order, merged


def table_note(args: Args, meta: dict, wall: float, prev, merged: list) -> str:
    """The protocol, the command and the definitions that head table1.md."""
    size = "paper size" if args.map_side_m is None else f"{args.map_side_m:g} m side"
    grid = "".join(f", {v:g} {u}" for v, u in ((args.res_m, "m/cell"), (args.sensor_range_m, "m LiDAR")) if v is not None)
    parts = [f"Table I: {args.trials} trial(s) per scene, {hz_label(args.decision_hz)}, maps {size}{grid}, stop at "
             f"{args.coverage_goal:.0%} coverage, seeds {args.seed}..{args.seed + args.trials - 1}"]
    if args.policy_loop_breaker:
        parts.append(", learned policies with the planners' loop breaker" +
                     (f" (states within {args.policy_loop_tol_m:g} m)" if args.policy_loop_tol_m else ""))
    if args.policy_commit is not None:
        parts.append(f", learned policies committed to their goal (commit {args.policy_commit:g})")
    parts.append(f". Wall time {wall:.0f} s with {args.workers} worker(s) on {meta['machine']['cores']} cores "
                 f"({meta['machine']['cpu']}).\n\nCommand: `python benchmarks/{meta['command']}`\n\n")
    if prev is not None and merged:
        all_drawn = all(e.get("path") is not None for e in merged if e["trial"] == args.fig_trial)
        parts.append(f"Rows {', '.join(meta['merged_from']['rows'])} come from the earlier run `python benchmarks/"
                     f"{prev['command']}` (same protocol and maps; their runtimes were measured in that run"
                     + ("" if all_drawn else ", and the trajectory figure shows only the rows whose trajectories "
                        "that run kept") + ").\n\n")
    parts.append("Runtime: mean wall-clock seconds per decision (env sensing and graph update + planning). "
                 "Std: sample (ddof=1). Velocity: avg distance / avg time. Distance / oracle: mean over trials of the "
                 "method's distance over the oracle's tour length on the same map. Oracle time: its tour length at "
                 "2 m/s (a lower bound). Best (lowest) value among the methods in bold.\n\n")
    return "".join(parts)


def main(args: Args) -> dict:
    if args.quick:
        args.trials = 1 if args.trials == Args.trials else args.trials
        args.map_side_m = 24.0 if args.map_side_m is None else args.map_side_m
    prev = load_merge(args.merge, args) if args.merge else None
    check_args(args)
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # inherited by the workers
    os.environ.setdefault("MKL_NUM_THREADS", "1")
    # (numba's threads: _init_worker sets them per process; NUMBA_NUM_THREADS set here, after numba was imported,
    # made numba refuse the next in-process compile with --workers 1)
    sources = map_sources(args)
    t_start = time.perf_counter()
    results = run_tasks(make_tasks(args, sources), args.workers)
    wall = time.perf_counter() - t_start
    maps, episodes, order, merged = collate(results, prev, sources, args.methods)
    summary = summarise(episodes, maps, order)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    meta = dict(command=" ".join([Path(sys.argv[0]).name] + sys.argv[1:]), args=asdict(args), wall_time_s=wall,
                machine=machine_info(),
                runtime_definition="mean wall-clock s per decision: env sensing + graph update + planning",
                date=time.strftime("%Y-%m-%d %H:%M:%S"))
    if prev is not None:
        meta["merged_from"] = dict(path=args.merge, command=prev["command"],
                                   rows=sorted({e["label"] for e in merged}))
    strip = ("path", "truth")
    # the figure trial's trajectories stay in the JSON (every 0.5 m, to the cm), so that a later --merge draws
    # every row of trajectories.png, not only its own
    js = dict(meta=meta,
              episodes=[{**{k: v for k, v in e.items() if k not in strip},
                         **({"path": thin_path(e["path"])} if e.get("path") is not None else {})}
                        for e in episodes],
              maps=[{k: v for k, v in m.items() if k not in strip} for m in maps],
              summary=summary)
    write_json(out / "results.json", js)
    table, progress = markdown(summary), markdown_progress(summary)
    (out / "table1.md").write_text(
        table_note(args, meta, wall, prev, merged) + table + "\nWhere the distance goes (median over trials; a change "
        "of mind is a decision whose goal is more than 1 m from the previous goal while that goal was still more "
        "than 1 m away):\n\n" + progress)
    figure(out / "trajectories.png", episodes, maps, order, args.fig_trial)
    coverage_figure(out / "coverage.png", summary)
    print(table)
    print(progress)
    print(f"wall time {wall:.1f} s; wrote {out / 'results.json'}, {out / 'table1.md'}, {out / 'trajectories.png'}, "
          f"{out / 'coverage.png'}")
    return js


if __name__ == "__main__":
    main(tyro.cli(Args))
