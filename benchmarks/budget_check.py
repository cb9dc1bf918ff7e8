"""Does more training change a policy's held-out results? The issue-37 "another 25 %" check, for any sweep.

Pairs a longer run's policy (``<check-out>/eval/<candidate>_seed<k>/<scene>/results.json``, evaluated as
``ablation_verdicts.py`` evaluates, e.g. by ``ablation_verdicts.py --out <check-out>``) with the sweep's reference
arm of the same training seed (``<sweep-out>/eval/paper_seed<k>/``) on the same held-out episodes, and prints each
metric's paired difference, its standard error and how many standard errors that is. The budget is short of the
plateau where the held-out distance moves beyond its standard error. Writes ``<check-out>/budget_check.json``.

    python benchmarks/budget_check.py --sweep-out docs/training/issue37/sweep_progress \\
        --check-out docs/training/issue37/budget_check --candidate paper12800 --seed 1
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass

import tyro

import ablation_verdicts as av

METRICS = ("distance_m", "exploration_rate", "completed", "return")


@dataclass
class Args:
    sweep_out: str
    """the verdicts folder holding the reference arm's evaluation (eval/paper_seed<k>/)"""
    check_out: str
    """the folder holding the longer run's evaluation (eval/<candidate>_seed<k>/); the JSON is written here"""
    candidate: str = "paper12800"
    """the longer run's variant name"""
    seed: int = 1
    """the training seed both runs share"""


def main(args: Args) -> dict:
    ref_key, new_key = (av.REFERENCE, args.seed), (args.candidate, args.seed)
    rows = av.load_episodes(args.sweep_out, args.check_out)  # refuses evaluations at two protocols
    for key, folder in ((ref_key, args.sweep_out), (new_key, args.check_out)):
        if key not in rows:
            raise SystemExit(f"error: no evaluation of {key[0]}_seed{key[1]} in {folder}/eval/")
    rows = {k: rows[k] for k in (ref_key, new_key)}
    out = {}
    print(f"{args.candidate} - {av.REFERENCE}, training seed {args.seed}, paired by held-out episode")
    for metric in METRICS:
        s = av.paired_episodes(rows, args.candidate, metric)
        z = abs(s["diff"]) / s["se"] if s["se"] else math.nan
        out[metric] = dict(diff=s["diff"], se=s["se"], n=s["n"], z=z)
        print(f"  {metric:<17} {s['diff']:+10.4f} +- {s['se']:.4f}  ({s['n']} episodes, {z:.1f} SE)")
    for key in (ref_key, new_key):
        done = [c["completed"] for c in rows[key].values()]
        out[f"completed_{key[0]}"] = sum(done)
        print(f"  {key[0]}: completed {sum(done):.0f} of {len(done)}")
    with open(os.path.join(args.check_out, "budget_check.json"), "w") as f:
        json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main(tyro.cli(Args))
