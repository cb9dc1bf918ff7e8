"""Issue 37's "another 25 %" check: the paper's configuration trained for 12,800 decisions (seed 1) against the
sweep's 10,240-decision run of the same seed, on the same held-out episodes (seeds 2100-2119 of the three paper
scenes, paper size, 0.4 m/cell, 2 Hz, the network alone, at most 1,000 decisions), paired by episode.

    python docs/training/issue37/budget_check/budget_check.py

Reads ``eval/paper12800_seed1/<scene>/results.json`` here (``run.sh`` trains the run; the evaluation is
``benchmarks/table1.py`` with ``ablation_verdicts.py``'s flags) and ``../sweep_progress/eval/paper_seed1/``; prints
the paired differences and writes ``budget_check.json``. The budget is short of the plateau where one lies beyond
two standard errors.
"""

import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(HERE))))
sys.path[:0] = [ROOT, os.path.join(ROOT, "benchmarks")]

from benchmarks import ablation_verdicts as av  # noqa: E402


KEYS = ("decision_hz", "coverage_goal", "res_m", "max_decisions", "map_side_m", "seed", "trials")


def protocol(folder: str) -> tuple:
    """The evaluation protocol of a policy's eval folder (one per scene, all alike, as av.load_episodes checks)."""
    scenes = sorted(os.listdir(folder))
    with open(os.path.join(folder, scenes[0], "results.json")) as f:
        a = json.load(f)["meta"]["args"]
    return tuple(scenes) + tuple(a.get(k) for k in KEYS)


def main() -> dict:
    sweep = os.path.join(HERE, "..", "sweep_progress")
    ref = {k: v for k, v in av.load_episodes(sweep).items() if k == (av.REFERENCE, 1)}
    new = av.load_episodes(HERE)
    if (av.REFERENCE, 1) not in ref or ("paper12800", 1) not in new:
        raise SystemExit("error: the evaluations of paper_seed1 and paper12800_seed1 are not both there")
    prot = {protocol(os.path.join(d, "eval", n)) for d, n in ((sweep, "paper_seed1"), (HERE, "paper12800_seed1"))}
    if len(prot) != 1:
        raise SystemExit(f"error: the two evaluations ran at different protocols: {sorted(prot)}")
    rows = {**ref, **new}
    out = {}
    print("paper's configuration, seed 1: 12,800 - 10,240 decisions, paired by held-out episode")
    for metric in ("distance_m", "exploration_rate", "completed", "return"):
        s = av.paired_episodes(rows, "paper12800", metric)
        z = abs(s["diff"]) / s["se"] if s["se"] else float("nan")
        out[metric] = dict(diff=s["diff"], se=s["se"], n=s["n"], z=z)
        print(f"  {metric:<17} {s['diff']:+10.4f} +- {s['se']:.4f}  ({s['n']} episodes, {z:.1f} SE)")
    for key, r in (("10,240", ref[(av.REFERENCE, 1)]), ("12,800", new[("paper12800", 1)])):
        done = [c["completed"] for c in r.values()]
        print(f"  {key}: completed {sum(done):.0f} of {len(done)}")
        out[f"completed_{key.replace(',', '')}"] = sum(done)
    with open(os.path.join(HERE, "budget_check.json"), "w") as f:
        json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main()
