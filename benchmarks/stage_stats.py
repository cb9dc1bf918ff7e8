"""Per curriculum stage means of a training run's learning rate, approx_kl, entropy and explained variance, read
from its TensorBoard events, and the entropy at the start and end of the 2 Hz stage (the issue 26 targets).

    python benchmarks/stage_stats.py runs/<run> [runs/<other run> ...] [--out stats.json]
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np
import tyro

TAGS = ("charts/learning_rate", "losses/approx_kl", "losses/entropy", "losses/explained_variance")


@dataclass
class Args:
    runs: tyro.conf.Positional[tuple[str, ...]]
    """run folders (each holds events.out.tfevents.*)"""
    edge: int = 10
    """iterations averaged at the start and the end of the 2 Hz stage"""
    out: str | None = None
    """also write the numbers as JSON here"""


def stage_stats(run: str, edge: int = 10) -> dict:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(run, size_guidance={"scalars": 0})
    ea.Reload()
    stage = {e.step: int(e.value) for e in ea.Scalars("charts/curriculum_stage")}
    out = {"run": os.path.basename(os.path.normpath(run))}
    for tag in TAGS:
        by = {k: [e.value for e in ea.Scalars(tag) if stage.get(e.step) == k] for k in (1, 2, 3, 4)}
        out[tag] = {k: (float(np.mean(v)) if v else None) for k, v in by.items()}
    ent = [e.value for e in ea.Scalars("losses/entropy") if stage.get(e.step) == 4]
    out["stage4_iterations"] = len(ent)
    out["stage4_entropy_start_end"] = [float(np.mean(ent[:edge])), float(np.mean(ent[-edge:]))] if ent else None
    return out


def main(args: Args) -> list:
    rows = [stage_stats(r, args.edge) for r in args.runs]
    for r in rows:
        print(r["run"])
        for tag in TAGS:
            vals = " / ".join("-" if v is None else f"{v:.3g}" for v in r[tag].values())
            print(f"  {tag:<28} stages 1/2/3/4: {vals}")
        if r["stage4_entropy_start_end"]:
            a, b = r["stage4_entropy_start_end"]
            print(f"  2 Hz stage entropy, first / last {args.edge} of {r['stage4_iterations']} iterations: {a:.2f} / {b:.2f}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=2)
    return rows


if __name__ == "__main__":
    main(tyro.cli(Args))
