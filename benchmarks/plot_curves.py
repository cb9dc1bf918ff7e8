"""Training curves of a ppo_hetgraph.py run, drawn from its TensorBoard events.

    python benchmarks/plot_curves.py runs/<run> --out docs/training/curves.png

Three panels against environment steps: episodic return, exploration rate (percent of
the map per metre) and travel distance per episode; raw values faint, a moving average
bold, curriculum stages shaded; a run with ``--imitate`` gets one more panel, the imitation phase's
accuracy and cross-entropy against its minibatches, and a run with ``--anchor`` one more, the policy's
agreement with the anchoring planner and the anchor's cross-entropy against environment steps.

With ``--compare`` other runs are drawn over the first on the same panels, one colour each, with a fourth panel for
the policy's entropy (a controlled experiment's arms side by side):

    python benchmarks/plot_curves.py runs/<control> --compare runs/<variant> --out docs/training/compare.png
"""

from __future__ import annotations

import dataclasses
import glob
import json
import os
from dataclasses import dataclass

import numpy as np
import tyro


@dataclass
class Args:
    run_dir: tyro.conf.Positional[str]
    """the run's folder (holds events.out.tfevents.*)"""
    out: str = "docs/training/curves.png"
    """the PNG to write (a JSON of the binned curves is written beside it)"""
    window: int = 50
    """moving-average window, in episodes"""
    title: str = ""
    """figure title (default: the run folder's name)"""
    compare: list[str] = dataclasses.field(default_factory=list)
    """more run folders to draw over the first one (moving averages, one colour each, plus the policy entropy)"""


def read(run_dir: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(glob.glob(os.path.join(run_dir, "events.out.tfevents.*")))
    if not files:
        raise SystemExit(f"error: no TensorBoard events in {run_dir}")
    out: dict[str, list] = {}
    for f in files:
        ea = EventAccumulator(f, size_guidance={"scalars": 0})
        ea.Reload()
        for tag in ea.Tags()["scalars"]:
            out.setdefault(tag, []).extend((e.step, e.value) for e in ea.Scalars(tag))
    res = {}
    for tag, pairs in out.items():
        pairs.sort()
        a = np.asarray(pairs, float)
        res[tag] = (a[:, 0], a[:, 1])
    return res


def smooth(y: np.ndarray, w: int) -> np.ndarray:
    if len(y) < 2:
        return y
    w = max(1, min(w, len(y)))
    c = np.cumsum(np.insert(y, 0, 0.0))
    head = c[1:w] / np.arange(1, w)
    return np.concatenate([head, (c[w:] - c[:-w]) / w])


def save(fig, summary: dict, out: str) -> None:
    """The figure as PNG and its summary as JSON beside it."""
    fig.tight_layout()
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    fig.savefig(out, dpi=110)
    with open(os.path.splitext(out)[0] + ".json", "w") as f:
        json.dump(summary, f, indent=2)
    print(f"wrote {out}")


def run_label(run_dir: str) -> str:
    """A run's experiment name from its folder (<env>__<exp_name>__<seed>__<time>), else the folder's name."""
    name = os.path.basename(os.path.normpath(run_dir))
    parts = name.split("__")
    return f"{parts[1]} (seed {parts[2]})" if len(parts) == 4 else name


def compare_runs(args: Args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("charts/episodic_return", "episodic return"), ("charts/travel_distance", "travel distance (m)"),
              ("charts/completed", "completed (share of episodes)"), ("losses/entropy", "policy entropy (nats)"),
              ("losses/approx_kl", "approx. KL per update"), ("losses/explained_variance", "explained variance"),
              ("charts/learning_rate", "learning rate"), ("charts/curriculum_stage", "curriculum stage")]
    fig, axes = plt.subplots(2, len(panels) // 2, figsize=(18, 7.2))
    axes = axes.ravel()
    summary = {}
    for i, run in enumerate([args.run_dir] + list(args.compare)):
        s, label, colour = read(run), run_label(run), f"C{i}"
        summary[label] = {}
        for ax, (tag, title) in zip(axes, panels):
            if tag not in s:
                continue
            x, y = s[tag]
            w = 1 if tag.startswith(("losses/", "charts/learning_rate", "charts/curriculum_stage")) else args.window
            ax.plot(x, y, color=colour, alpha=0.12, lw=0.8)
            ax.plot(x, smooth(y, w), color=colour, lw=2, label=label)
            ax.set_title(title)
            ax.set_xlabel("environment steps (decisions)")
            ax.grid(alpha=0.3)
            summary[label][tag] = {"points": int(len(y)), "first_mean": float(np.mean(y[:w])),
                                   "last_mean": float(np.mean(y[-w:]))}
    axes[0].legend(fontsize=8)
    fig.suptitle(args.title or f"moving average over {args.window} episodes (losses: per iteration)", fontsize=10)
    save(fig, summary, args.out)
    for label, tags in summary.items():
        for tag, v in tags.items():
            print(f"{label}: {tag}: {v['points']} points, first {v['first_mean']:.3f}, last {v['last_mean']:.3f}")


def main(args: Args) -> None:
    if args.compare:
        return compare_runs(args)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = read(args.run_dir)
    panels = [("charts/episodic_return", "episodic return"), ("charts/exploration_rate", "exploration rate (%/m)"),
              ("charts/travel_distance", "travel distance (m)")]
    imitation = "imitation/accuracy" in s  # a run with --imitate: one more panel for that phase
    anchor = "charts/anchor_agreement" in s  # a run with --anchor: one more for the planner's labels
    n_panels = 3 + imitation + anchor
    fig, axes = plt.subplots(1, n_panels, figsize=(14 + 4.5 * (n_panels - 3), 3.6))
    stage = s.get("charts/curriculum_stage")
    summary = {}
    for ax, (tag, label) in zip(axes, panels):
        if tag not in s:
            ax.set_title(f"{label}: not logged")
            continue
        x, y = s[tag]
        ax.plot(x, y, color="tab:blue", alpha=0.15, lw=0.8)
        ys = smooth(y, args.window)
        ax.plot(x, ys, color="tab:blue", lw=2)
        if stage is not None:
            sx, sy = stage
            colours = {1: "#f0f0f0", 2: "#e0ecf8", 3: "#d0e0f0", 4: "#c0d4ec"}
            for k in range(len(sx)):
                x0 = sx[k]
                x1 = sx[k + 1] if k + 1 < len(sx) else x[-1]
                ax.axvspan(x0, x1, color=colours.get(int(sy[k]), "white"), lw=0, zorder=0)
        ax.set_xlabel("environment steps (decisions)")
        ax.set_title(label)
        ax.grid(alpha=0.3)
        summary[tag] = {"episodes": int(len(y)), "first_mean": float(np.mean(y[: args.window])),
                        "last_mean": float(np.mean(y[-args.window:]))}
    def agreement_panel(ax, acc_tag, ce_tag, xlabel, title):
        x, y = s[acc_tag]
        ax.plot(x, y, color="tab:green", lw=1.5)
        ax.set_ylim(0, 1)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("agreement with the planner", color="tab:green")
        ax2 = ax.twinx()
        cx, cy = s[ce_tag]
        ax2.plot(cx, cy, color="tab:red", lw=1.2)
        ax2.set_ylabel("cross-entropy (nats)", color="tab:red")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        return x, y

    if anchor:
        x, y = agreement_panel(axes[-1], "charts/anchor_agreement", "losses/anchor_cross_entropy",
                               "environment steps (decisions)", "anchor: policy vs planner (during PPO)")
        summary["charts/anchor_agreement"] = {"iterations": int(len(y)), "first": float(y[0]), "last": float(y[-1])}
    if imitation:
        x, y = agreement_panel(axes[3], "imitation/accuracy", "imitation/cross_entropy", "imitation minibatches",
                               "imitation phase (before PPO)")
        summary["imitation/accuracy"] = {"minibatches": int(x[-1]), "first": float(y[0]), "last": float(y[-1])}
        for who in ("expert", "student"):
            tag = f"imitation/{who}_travel_distance"
            if tag in s:
                summary[tag] = {"episodes": int(len(s[tag][1])), "mean": float(np.mean(s[tag][1]))}
    fig.suptitle(args.title or os.path.basename(os.path.normpath(args.run_dir)) +
                 "  (shading: curriculum stage 1 full traversal -> 4: 2 Hz)", fontsize=10)
    save(fig, summary, args.out)
    for tag, v in summary.items():
        if "first_mean" not in v:
            print(f"{tag}: {v}")
            continue
        print(f"{tag}: {v['episodes']} episodes, mean of first {args.window} {v['first_mean']:.3f}, "
              f"last {args.window} {v['last_mean']:.3f}")


if __name__ == "__main__":
    main(tyro.cli(Args))
