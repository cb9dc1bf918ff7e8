"""The paper's ablation claims, each with a verdict, from a folder of ablation runs (issue 37).

    python benchmarks/ablation_verdicts.py --sweep results/ablations --out results/ablation_verdicts \
        --seed 2100 --trials 20 --res-m 0.4

Three steps, each resumable (a stopped command continues where it stopped):

1. **Export** (with ``--sweep``): every finished run of ``ppo_hetgraph_ablations.py`` (``runs/<key>/seed<k>/done.json``)
   becomes ``<out>/policies/<key>_seed<k>.pt`` (the policy alone) and ``<out>/events/<key>_seed<k>/`` (its done.json and
   TensorBoard events). ``<out>`` alone then holds everything the later steps read.
2. **Evaluate** (unless ``--no-evaluate``): each policy without results is run by ``benchmarks/table1.py`` on the same
   held-out episodes (the paper's three scenes at paper size, ``--trials`` seeds from ``--seed``, 2 Hz, the network
   alone), one table1 process per policy and scene into ``<out>/eval/<key>_seed<k>/<scene>/results.json``.
3. **Verdicts**: every variant paired against the reference arm (the paper's configuration, ``paper``), episode by
   episode on the same scene and seed and training seed by training seed, and each claim of the paper judged:
   **held** when the paired difference lies beyond ``--z`` standard errors in the direction the paper claims, **not
   held** when it lies beyond them the other way, **unresolved at this budget** otherwise (or with fewer than two
   pairs). Writes ``verdicts.md``, ``verdicts.json`` and ``curves.png`` (reward, exploration rate and distance over
   training decisions, mean and the band of one standard deviation over seeds, one row per ablation).

Episode metrics (per held-out episode, from table1's rows): ``exploration_rate`` (coverage gained per metre, x100:
counts every episode, so a truncated one weighs as the distance it drove for what it saw), ``completed`` (reaching
the coverage goal within the env's horizon), ``distance_m`` (pairs where both completed), ``return`` (eq. 1 at 2 Hz)
and ``plan_time_s`` (the network's seconds per decision). A cell's difference is the mean over the training seeds
both arms have of (variant - reference); its standard error is over cells (scene, seed). Run metrics (per training
run, from done.json): ``wall_s``, ``peak_rss_mib`` and ``learner_hwm_mib``, and ``train_return`` (the mean
episodic return over the last ``--tail`` of each run's training episodes); paired by training seed, standard error
over seeds. ``wall_s`` is read from the events (the sum over a resumed run's legs), the memory from done.json.
"""

from __future__ import annotations

import fnmatch
import glob
import json
import math
import os
import shutil
import subprocess
import sys
import warnings
from dataclasses import dataclass
from typing import Optional

import numpy as np
import tyro
from report import machine_info, write_json

import ppo_hetgraph_ablations as sweep

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
REFERENCE = "paper"
SCENES = ("pillars", "partitions", "maze")

#: the paper's claims: (id, figure, the claim in words, variant key, [(metric, the sign of variant - reference the
#: paper claims)]). +1: the variant is higher; -1: lower.
CLAIMS = [
    ("curriculum>stage1", "Fig. 3", "the curriculum beats stage 1 only (full traversal throughout)", "stage1",
     [("exploration_rate", -1), ("completed", -1)]),
    ("curriculum>stage4", "Fig. 3", "the curriculum beats stage 4 only (2 Hz throughout)", "stage4",
     [("exploration_rate", -1), ("completed", -1)]),
    ("gcn weaker", "Fig. 4", "GCN-only is weaker than the hybrid in large environments", "gcn",
     [("exploration_rate", -1), ("completed", -1)]),
    ("mha costlier", "Fig. 4", "MHA-only costs more time and memory than the hybrid", "mha",
     [("plan_time_s", +1), ("learner_hwm_mib", +1)]),
    ("mha no better", "Fig. 4", "MHA-only explores no better than the hybrid (the hybrid is the best balance)", "mha",
     [("exploration_rate", -1)]),
    ("hetero>homo", "Fig. 6", "heterogeneous nodes give higher reward and shorter distance than [x, y, gain]", "homo",
     [("return", -1), ("exploration_rate", -1)]),
    ("no mask: reward up", "Figs. 7-8", "without the viewpoint mask the training reward rises", "nomask",
     [("train_return", +1)]),
    ("no mask: rate down", "Figs. 7-8", "without the viewpoint mask the exploration rate collapses", "nomask",
     [("exploration_rate", -1)]),
]
EPISODE_METRICS = ("exploration_rate", "completed", "distance_m", "return", "plan_time_s")
RUN_METRICS = ("wall_s", "peak_rss_mib", "learner_hwm_mib", "train_return")
#: "ablation (figure)" -> the run keys of its arms, in the sweep's own order (ppo_hetgraph_ablations.ABLATIONS)
ABLATIONS = {f"{name} ({sweep.FIGURE[name]})": [sweep.variant_key({**sweep.PAPER, **over}) for _, over in arms]
             for name, arms in sweep.ABLATIONS.items()}
CURVE_TAGS = ("charts/episodic_return", "charts/exploration_rate", "charts/travel_distance")


@dataclass
class Args:
    out: str = "results/ablation_verdicts"
    """the folder of policies/, events/, eval/ and the verdicts"""
    sweep: Optional[str] = None
    """an --out folder of ppo_hetgraph_ablations.py: export its finished runs into --out first"""
    evaluate: bool = True
    """run table1.py for every policy without results (--no-evaluate: verdicts from the results already there)"""
    seed: int = 2100
    """the first held-out episode seed (table1.py --seed); validation seeds, read by nothing else (docs/seeds.md)"""
    trials: int = 20
    """held-out episodes per scene"""
    scenes: tuple[str, ...] = SCENES
    """the scenes of the evaluation (paper size)"""
    res_m: float = 0.4
    """the evaluation's grid resolution (the training's)"""
    max_decisions: Optional[int] = 1000
    """the evaluation's truncation horizon in decisions (None: the env's 3,000 at 2 Hz). FAEL-like needs 460-550 in the
    paper scenes (at most 873); a from-scratch policy at 10k decisions drives to the horizon, 150-210 s of this VM
    per episode at 3,000 decisions, so the default stops it at 1,000 (about 2x FAEL-like's median)"""
    workers: int = 1
    """table1.py's worker processes per policy"""
    only: tuple[str, ...] = ()
    """evaluate only the policies these names or patterns match (e.g. 'nomask_*' mha_seed2), in this order; the
    verdicts still read every result there (default: every policy, alphabetically)"""
    z: float = 2.0
    """a verdict needs the paired difference beyond this many standard errors"""
    tail: float = 0.2
    """train_return: the mean over this last fraction of a run's training episodes"""


# ------------------------------------------------------------------------------------------------ 1. export
def export(sweep: str, out: str) -> list[str]:
    """Each finished run of the sweep as <out>/policies/<key>_seed<k>.pt and <out>/events/<key>_seed<k>/ (skipped when
    already there). Returns the names exported now."""
    import torch

    from explore_env.training.resume import save_policy
    from ppo_hetgraph import load_policy

    new = []
    for done_path in sorted(glob.glob(os.path.join(sweep, "runs", "*", "seed*", "done.json"))):
        with open(done_path) as f:
            done = json.load(f)
        name = f"{done['key']}_seed{done['seed']}"
        dst = os.path.join(out, "policies", name + ".pt")
        if os.path.exists(dst):
            continue
        run_dirs = sorted(glob.glob(os.path.join(os.path.dirname(done_path), "runs", "*", "checkpoint.pt")))
        if not run_dirs:
            raise SystemExit(f"error: {done_path} has no runs/*/checkpoint.pt beside it")
        ckpt = run_dirs[-1]
        agent, targs = load_policy(ckpt)
        c = torch.load(ckpt, weights_only=False, map_location="cpu")
        ev = os.path.join(out, "events", name)
        os.makedirs(ev, exist_ok=True)
        for e in glob.glob(os.path.join(os.path.dirname(ckpt), "events.out.tfevents.*")):
            shutil.copy2(e, ev)
        shutil.copy2(done_path, os.path.join(ev, "done.json"))
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        save_policy(dst, agent, targs, c.get("global_step", 0), c.get("iteration", 0))
        new.append(name)
    return new


# ------------------------------------------------------------------------------------------------ 2. evaluate
def policies(out: str) -> dict:
    """{name: path} of <out>/policies/*.pt."""
    return {os.path.basename(p)[:-3]: p for p in sorted(glob.glob(os.path.join(out, "policies", "*.pt")))}


def selected(found: dict, only) -> list[tuple[str, str]]:
    """The (name, path) of ``found`` to evaluate: all, alphabetically, or those ``only``'s names or fnmatch patterns
    match, in its order (each once); SystemExit naming a pattern that matches no policy."""
    if not only:
        return list(found.items())
    out: dict = {}
    for pattern in only:
        hits = [n for n in found if fnmatch.fnmatchcase(n, pattern)]
        if not hits:
            raise SystemExit(f"error: --only {pattern!r} matches no policy in policies/ ({', '.join(found) or 'none'})")
        out.update((n, found[n]) for n in hits if n not in out)
    return list(out.items())


def table1_command(args: Args, policy: str, dst: str, scene: str) -> list[str]:
    cmd = [sys.executable, os.path.join(HERE, "table1.py"), "--methods", "--scenes", scene,
           "--trials", str(args.trials), "--seed", str(args.seed), "--res-m", str(args.res_m), "--checkpoint", policy,
           "--no-oracle", "--workers", str(args.workers), "--out", dst]
    return cmd + (["--max-decisions", str(args.max_decisions)] if args.max_decisions is not None else [])


def evaluate(args: Args) -> list[str]:
    """table1.py for each policy and scene whose <out>/eval/<name>/<scene>/results.json is missing (one run per scene,
    so a stopped evaluation loses at most one scene's episodes); returns the "<name>/<scene>" run now."""
    ran = []
    for name, path in selected(policies(args.out), args.only):
        for scene in args.scenes:
            dst = os.path.join(args.out, "eval", name, scene)
            if os.path.exists(os.path.join(dst, "results.json")):
                continue
            print(f"evaluating {name} in {scene}: {args.trials} episodes", flush=True)
            proc = subprocess.run(table1_command(args, path, dst, scene), cwd=ROOT)
            if proc.returncode != 0:
                raise SystemExit(f"error: table1.py failed on {name} in {scene} (exit {proc.returncode})")
            ran.append(f"{name}/{scene}")
    return ran


# ------------------------------------------------------------------------------------------------ 3. verdicts
def split_name(name: str) -> tuple[str, int]:
    """'<key>_seed<k>' -> (key, k); SystemExit for another name."""
    key, sep, seed = name.rpartition("_seed")
    if not sep or not seed.isdigit():
        raise SystemExit(f"error: {name!r} is not named <variant>_seed<k>")
    return key, int(seed)


def episode_metrics(e: dict) -> dict:
    """The episode metrics of one table1 row."""
    d = float(e["distance_m"])
    rate = 100.0 * (float(e["coverage"]) - float(e["start_coverage"])) / d if d > 0 else 0.0
    return dict(exploration_rate=rate, completed=float(bool(e["completed"])),
                distance_m=d if e["completed"] else math.nan, **{"return": float(e["return"])},
                plan_time_s=float(e["plan_time_s"]))


def load_episodes(*outs: str) -> dict:
    """{(key, training seed): {(scene, episode seed): metrics}} from <out>/eval/<name>/<scene>/results.json of each
    folder, all at one protocol."""
    rows: dict = {}
    protocol = None
    paths = [p for out in outs for p in sorted(glob.glob(os.path.join(out, "eval", "*", "*", "results.json")))]
    for path in paths:
        name = os.path.basename(os.path.dirname(os.path.dirname(path)))
        with open(path) as f:
            r = json.load(f)
        a = r["meta"]["args"]
        prot = {k: a.get(k) for k in ("decision_hz", "coverage_goal", "res_m", "max_decisions", "map_side_m", "seed",
                                      "trials")}
        if protocol is not None and prot != protocol:
            raise SystemExit(f"error: {path} was evaluated at another protocol ({prot}) than the others ({protocol})")
        protocol = prot
        cells = rows.setdefault(split_name(name), {})
        for e in r["episodes"]:
            if e.get("method") == "policy":
                cells[(e["scene"], int(e["seed"]))] = episode_metrics(e)
    return rows


def tail_return(events_dir: str, tail: float) -> float:
    """The mean episodic return over the last ``tail`` of a run's training episodes (its TensorBoard events)."""
    from plot_curves import read

    c = read(events_dir) if glob.glob(os.path.join(events_dir, "events.out.tfevents.*")) else {}
    if "charts/episodic_return" not in c:
        return math.nan
    _, y = c["charts/episodic_return"]
    k = max(1, int(math.ceil(tail * len(y))))
    return float(np.mean(y[-k:]))


def train_wall_s(events_dir: str) -> float:
    """A run's training time: over its event files (one per leg of a resumed run), the sum of each file's last
    logged scalar's wall time minus its first's. (done.json's wall_s is the last leg's alone.) NaN without events."""
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

    total, found = 0.0, False
    for f in sorted(glob.glob(os.path.join(events_dir, "events.out.tfevents.*"))):
        times = [e.wall_time for e in EventFileLoader(f).Load() if e.HasField("summary")]  # the logged scalars
        if len(times) > 1:
            total, found = total + max(times) - min(times), True
    return total if found else math.nan


def load_runs(out: str, tail: float) -> dict:
    """{(key, training seed): run metrics} from <out>/events/*/done.json and the events beside it: wall_s from the
    events (every leg), the memory figures from done.json (the last leg's)."""
    runs = {}
    for path in sorted(glob.glob(os.path.join(out, "events", "*", "done.json"))):
        with open(path) as f:
            done = json.load(f)
        d = os.path.dirname(path)
        runs[(done["key"], int(done["seed"]))] = dict(
            wall_s=train_wall_s(d), **{k: float(done["train"][k]) for k in ("peak_rss_mib", "learner_hwm_mib")},
            train_return=tail_return(d, tail))
    return runs


def paired_episodes(rows: dict, key: str, metric: str) -> dict:
    """Variant ``key`` - the reference on ``metric``: per cell the mean over common training seeds, then the mean and
    standard error over cells. Cells where a value is NaN for a seed (distance of an incomplete episode) drop that
    seed there."""
    seeds = sorted({s for k, s in rows if k == key} & {s for k, s in rows if k == REFERENCE})
    per_cell, per_seed = {}, {s: [] for s in seeds}
    for s in seeds:
        v, r = rows[(key, s)], rows[(REFERENCE, s)]
        for cell in sorted(set(v) & set(r)):
            d = v[cell][metric] - r[cell][metric]
            if math.isfinite(d):
                per_cell.setdefault(cell, []).append(d)
                per_seed[s].append(d)
    diffs = np.array([np.mean(v) for v in per_cell.values()])
    return summary(diffs, seeds, {s: float(np.mean(v)) if v else None for s, v in per_seed.items()},
                   [f"{c[0]} {c[1]}" for c in per_cell])


def paired_runs(runs: dict, key: str, metric: str) -> dict:
    """Variant ``key`` - the reference on a run metric, paired by training seed."""
    seeds = sorted({s for k, s in runs if k == key} & {s for k, s in runs if k == REFERENCE})
    d = {s: runs[(key, s)][metric] - runs[(REFERENCE, s)][metric] for s in seeds}
    d = {s: v for s, v in d.items() if math.isfinite(v)}
    return summary(np.array(list(d.values())), seeds, d, None)


def summary(diffs: np.ndarray, seeds, per_seed, cells) -> dict:
    n = len(diffs)
    se = float(diffs.std(ddof=1) / math.sqrt(n)) if n > 1 else None
    return dict(diff=float(diffs.mean()) if n else None, se=se, n=n, training_seeds=list(seeds), per_seed=per_seed,
                **({} if cells is None else {"cells": len(cells)}))


def verdict(diff, se, sign: int, z: float) -> str:
    """held / not held / unresolved for a paired difference whose sign the paper claims ("not measured" without
    pairs; unresolved with one pair, which has no standard error)."""
    if diff is None:
        return "not measured"
    if se is None:
        return "unresolved"
    if se == 0:
        return "held" if diff * sign > 0 else "not held" if diff * sign < 0 else "unresolved"
    t = diff * sign / se
    return "held" if t > z else "not held" if t < -z else "unresolved"


def judge(rows: dict, runs: dict, z: float) -> list[dict]:
    """Every claim of CLAIMS with its metrics' paired differences and verdicts."""
    out = []
    for cid, fig, text, key, metrics in CLAIMS:
        parts = []
        for metric, sign in metrics:
            p = paired_runs(runs, key, metric) if metric in RUN_METRICS else paired_episodes(rows, key, metric)
            parts.append(dict(metric=metric, sign=sign, **p, verdict=verdict(p["diff"], p["se"], sign, z)))
        vs = [p["verdict"] for p in parts]
        overall = ("held" if all(v == "held" for v in vs) else "not held" if "not held" in vs else
                   "not measured" if all(v == "not measured" for v in vs) else "unresolved")
        out.append(dict(id=cid, figure=fig, claim=text, variant=key, metrics=parts, verdict=overall))
    return out


def arm_table(rows: dict, runs: dict) -> list[dict]:
    """Each arm's means over its training seeds and held-out episodes (unpaired, for the record)."""
    out = []
    for key in sorted({k for k, _ in list(rows) + list(runs)}):
        ep = [m for (k, _), cells in rows.items() if k == key for m in cells.values()]
        rn = [m for (k, _), m in runs.items() if k == key]
        rec = dict(variant=key, training_seeds=sorted({s for k, s in list(rows) + list(runs) if k == key}),
                   episodes=len(ep))
        for m in EPISODE_METRICS:
            v = [e[m] for e in ep if math.isfinite(e[m])]
            rec[m] = float(np.mean(v)) if v else None
        for m in RUN_METRICS:
            v = [r[m] for r in rn if math.isfinite(r[m])]
            rec[m] = float(np.mean(v)) if v else None
        out.append(rec)
    return out


def fmt(v, nd=3):
    return "-" if v is None else f"{v:+.{nd}g}" if isinstance(v, float) else str(v)


def markdown(claims: list[dict], arms: list[dict], args: Args, protocol: str) -> str:
    lines = ["# The paper's ablation claims: verdicts", "",
             f"Written by `python benchmarks/ablation_verdicts.py --out {args.out}`. {protocol} A claim is **held** "
             f"when every metric's paired difference (variant - the paper's configuration) lies beyond {args.z:g} "
             "standard errors in the direction the paper claims, **not held** when one lies beyond them the other "
             "way, and **unresolved at this budget** otherwise.", "",
             "| figure | claim | arm | metric | variant - paper | +- SE | pairs | per training seed | verdict |",
             "|-|-|-|-|-|-|-|-|-|"]
    for c in claims:
        for i, p in enumerate(c["metrics"]):
            seeds = ", ".join(f"{s}: {fmt(v)}" for s, v in p["per_seed"].items())
            head = (c["figure"], c["claim"], c["variant"]) if i == 0 else ("", "", "")
            v = f"**{c['verdict']}**" if i == len(c["metrics"]) - 1 else ""
            lines.append(f"| {' | '.join(head)} | {p['metric']} ({'higher' if p['sign'] > 0 else 'lower'} claimed: "
                         f"{p['verdict']}) | {fmt(p['diff'])} | {fmt(p['se'])} | {p['n']} | {seeds} | {v} |")
    lines += ["", "## Each arm (means over its training seeds and the held-out episodes)", "",
              "| arm | training seeds | episodes | " + " | ".join(EPISODE_METRICS + RUN_METRICS) + " |",
              "|-" * (3 + len(EPISODE_METRICS) + len(RUN_METRICS)) + "|"]
    for a in arms:
        cells = [("-" if a[m] is None else f"{a[m]:.4g}") for m in EPISODE_METRICS + RUN_METRICS]
        lines.append(f"| {a['variant']} | {a['training_seeds']} | {a['episodes']} | " + " | ".join(cells) + " |")
    lines += ["", "![curves](curves.png)", ""]
    return "\n".join(lines)


def draw_curves(out: str, path: str, bins: int = 30) -> bool:
    """Reward, exploration rate and distance over training decisions: mean and one standard deviation over seeds,
    one row per ablation. False when no run has events."""
    from plot_curves import read

    series = {}
    for d in sorted(glob.glob(os.path.join(out, "events", "*"))):
        try:
            key, seed = split_name(os.path.basename(d))
        except SystemExit:
            continue
        c = read(d) if glob.glob(os.path.join(d, "events.out.tfevents.*")) else {}
        if c:
            series[(key, seed)] = c
    if not series:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    top = max(float(x[-1]) for c in series.values() for t, (x, _) in c.items() if t in CURVE_TAGS)
    edges = np.linspace(0, top, bins + 1)
    mid = 0.5 * (edges[1:] + edges[:-1])
    fig, axes = plt.subplots(len(ABLATIONS), len(CURVE_TAGS), figsize=(4.2 * len(CURVE_TAGS), 3.0 * len(ABLATIONS)),
                             squeeze=False)
    for row, (name, keys) in enumerate(ABLATIONS.items()):
        for col, tag in enumerate(CURVE_TAGS):
            ax = axes[row, col]
            for key in keys:
                curves = []
                for (k, _), c in sorted(series.items()):
                    if k == key and tag in c:
                        curves.append(sweep.binned(*c[tag], edges))  # an empty bin repeats the last
                if not curves:
                    continue
                a = np.array(curves)
                with warnings.catch_warnings():  # bins before a run's first episode are NaN
                    warnings.simplefilter("ignore", RuntimeWarning)
                    m, s = np.nanmean(a, 0), np.nanstd(a, 0)
                (line,) = ax.plot(mid, m, label=f"{key} ({len(curves)} seeds)")
                ax.fill_between(mid, m - s, m + s, color=line.get_color(), alpha=0.2)
            ax.set_title(f"{name}: {tag.split('/')[-1]}", fontsize=9)
            ax.set_xlabel("training decisions", fontsize=8)
            if col == 0:
                ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def protocol_text(out: str) -> str:
    paths = sorted(glob.glob(os.path.join(out, "eval", "*", "*", "results.json")))
    if not paths:
        return "No policy has been evaluated yet."
    with open(paths[0]) as f:
        a = json.load(f)["meta"]["args"]
    scenes = sorted({os.path.basename(os.path.dirname(p)) for p in paths})
    names = {os.path.basename(os.path.dirname(os.path.dirname(p))) for p in paths}
    return (f"Held-out episodes: {a.get('trials')} seeds from {a.get('seed')} per scene ({', '.join(scenes)}, paper "
            f"size), {a.get('res_m')} m/cell, {a.get('decision_hz')} Hz, the network alone, at most "
            f"{a.get('max_decisions') or 'the env default of'} decisions; {len(paths)} (policy, scene) evaluations of "
            f"{len(names)} policies.")


def main(args: Args) -> dict:
    os.makedirs(args.out, exist_ok=True)
    if args.sweep is not None:
        if not os.path.isdir(os.path.join(args.sweep, "runs")):
            raise SystemExit(f"error: --sweep {args.sweep!r} holds no runs/ folder of ppo_hetgraph_ablations.py")
        new = export(args.sweep, args.out)
        print(f"exported {len(new)} finished run(s): {', '.join(new) or 'none new'}")
    if args.evaluate:
        evaluate(args)
    rows, runs = load_episodes(args.out), load_runs(args.out, args.tail)
    claims, arms = judge(rows, runs, args.z), arm_table(rows, runs)
    curves = draw_curves(args.out, os.path.join(args.out, "curves.png"))
    md = markdown(claims, arms, args, protocol_text(args.out))
    with open(os.path.join(args.out, "verdicts.md"), "w") as f:
        f.write(md)
    write_json(os.path.join(args.out, "verdicts.json"),
               dict(claims=claims, arms=arms, z=args.z, tail=args.tail, machine=machine_info()), indent=1)
    for c in claims:
        print(f"{c['figure']:<10} {c['claim']:<80} {c['verdict']}")
    print(f"wrote {os.path.join(args.out, 'verdicts.md')}" + (" and curves.png" if curves else ""))
    return dict(claims=claims, arms=arms)


if __name__ == "__main__":
    main(tyro.cli(Args))
