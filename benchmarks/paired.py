"""Paired comparison of Table I rows: each method against a reference, seed by seed.

Every trial of ``benchmarks/table1.py`` resets all methods with the same seed (the same map and start), so the
per-seed difference of two methods' distances removes the map-to-map spread that dominates a mean's standard error.
Reads one or more ``results.json`` (e.g. Table I's seeds 0-9 and a held-out run on 1000-1009), pairs each method's
episode with the reference's on the same scene and seed (pairs where either did not complete are left out and
counted, and each side's own incomplete episodes are counted apart: a method that truncates where the reference
completes has failed there, which the mean of the remaining pairs does not show), and prints per scene: the mean
difference in metres with its standard error, the per-cent difference of the means, and the wins (episodes shorter
than the reference). Writes JSON.

    python benchmarks/paired.py results/table1/results.json results/heldout/results.json --reference fael

With ``--between LO HI`` the paired quantity is the distance driven from first reaching coverage LO to first
reaching HI (each episode's ``distance_at_coverage``, levels of 5 %), e.g. the end game ``--between 0.8 0.95``;
an episode that never reached HI is left out like one that did not complete.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Optional

import numpy as np
import tyro
from report import write_json

from explore_env.episode import COVERAGE_LEVELS


@dataclass
class Args:
    results: tyro.conf.Positional[list[str]]
    """results.json files of benchmarks/table1.py (all at the same protocol)"""
    reference: str = "fael"
    """the method to compare with: a planner name (fael, tare, nearest_frontier) or a checkpoint's file name"""
    out: str = "results/paired.json"
    """where to write the JSON"""
    between: Optional[tuple[float, float]] = None
    """LO HI: pair the distance driven from coverage LO to HI (levels of 5 %, e.g. 0.8 0.95) instead of the whole"""


def method_key(e: dict) -> str:
    """A row's name: the planner, or for a policy its checkpoint's file name (with "+commitK" when run with
    table1.py's --policy-commit K)."""
    if e["method"] != "policy" or not e.get("checkpoint"):
        return e["method"]
    name = os.path.basename(e["checkpoint"])
    return name if e.get("commit") is None else f"{name}+commit{e['commit']:g}"


def level_index(level: float) -> int:
    """The index of a coverage level in an episode's ``distance_at_coverage``; SystemExit for one not recorded."""
    for i, v in enumerate(COVERAGE_LEVELS):
        if abs(v - level) < 1e-9:
            return i
    levels = ", ".join(f"{v:g}" for v in COVERAGE_LEVELS)
    raise SystemExit(f"error: coverage {level} is not a recorded level ({levels})")


def episode_value(e: dict, between) -> tuple[float, bool]:
    """(the paired quantity, whether it counts): the distance and completion, or with ``between`` = (lo, hi) the
    distance from first reaching lo to first reaching hi (counting when hi was reached)."""
    if between is None:
        return float(e["distance_m"]), bool(e["completed"])
    d = e.get("distance_at_coverage")
    if not d:
        raise SystemExit("error: these results hold no distance_at_coverage (run by an older table1.py)")
    lo, hi = (d[level_index(x)] for x in between)
    return (float(hi - lo), True) if lo is not None and hi is not None else (float("nan"), False)


def load(paths: list[str], between=None) -> dict:
    """{method: {(scene, seed): (value, counts)}} over all files (``episode_value``); a (scene, seed) seen twice for
    a method must agree (the same protocol), else the files are not comparable."""
    rows: dict = {}
    protocol = None
    for p in paths:
        try:
            with open(p) as f:
                r = json.load(f)
            episodes, args = r["episodes"], r["meta"]["args"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise SystemExit(f"error: {p} is not a results.json of benchmarks/table1.py ({e})") from None
        prot = {k: args.get(k) for k in ("decision_hz", "coverage_goal", "map_side_m", "map_dir", "max_decisions")}
        if protocol is not None and prot != protocol:
            raise SystemExit(f"error: {p} was run at another protocol ({prot}) than the first file ({protocol})")
        protocol = prot
        for e in episodes:
            if e.get("method") == "map":
                continue
            key, cell = method_key(e), (e["scene"], int(e["seed"]))
            val = episode_value(e, between)
            old = rows.setdefault(key, {}).setdefault(cell, val)
            if old[1] != val[1] or abs(old[0] - val[0]) > 1e-6:
                raise SystemExit(f"error: {key} on {cell} has two different results ({old[0]:.1f} and {val[0]:.1f} m)")
    return rows


def compare(rows: dict, reference: str) -> dict:
    if reference not in rows:
        raise SystemExit(f"error: no {reference!r} rows in the results; they hold {sorted(rows)}")
    ref = rows[reference]
    out = {}
    for name, cells in sorted(rows.items()):
        if name == reference:
            continue
        for scene in sorted({s for s, _ in cells}):
            keys = sorted(k for k in cells if k[0] == scene and k in ref)
            both = [k for k in keys if cells[k][1] and ref[k][1]]
            if not both:
                continue
            d = np.array([cells[k][0] - ref[k][0] for k in both])
            m, r = float(np.mean([cells[k][0] for k in both])), float(np.mean([ref[k][0] for k in both]))
            out.setdefault(name, {})[scene] = dict(
                pairs=len(both), left_out=len(keys) - len(both), incomplete=sum(not cells[k][1] for k in keys),
                reference_incomplete=sum(not ref[k][1] for k in keys), mean_m=m, reference_mean_m=r,
                diff_m=float(d.mean()), diff_se_m=float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else None,
                diff_pct=100.0 * (m / r - 1.0), wins=int((d < 0).sum()), seeds=[k[1] for k in both])
    return out


def main(args: Args) -> dict:
    if args.between is not None and not args.between[0] < args.between[1]:
        raise SystemExit(f"error: --between takes LO HI with LO < HI, got {args.between[0]} {args.between[1]}")
    result = compare(load(args.results, args.between), args.reference)
    what = "distance" if args.between is None else \
        f"distance from {args.between[0]:.0%} to {args.between[1]:.0%} coverage"
    print(f"{what}, paired against {args.reference} (same scene and seed; episodes either did not complete left out)")
    print(f"{'method':<26} {'scene':<11} {'pairs':>5} {'mean m':>8} {'ref m':>8} {'diff m':>8} {'+- SE':>7} "
          f"{'diff %':>7} {'wins':>5}")
    for name, scenes in result.items():
        for scene, s in scenes.items():
            se = "-" if s["diff_se_m"] is None else f"{s['diff_se_m']:.1f}"
            print(f"{name:<26} {scene:<11} {s['pairs']:>5} {s['mean_m']:>8.1f} {s['reference_mean_m']:>8.1f} "
                  f"{s['diff_m']:>+8.1f} {se:>7} {s['diff_pct']:>+7.1f} {s['wins']:>5}"
                  + (f"  ({s['left_out']} left out: {s['incomplete']} of this method's and "
                     f"{s['reference_incomplete']} of the reference's did not complete)" if s["left_out"] else ""))
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    write_json(args.out, dict(reference=args.reference, results=args.results, between=args.between, methods=result),
               indent=2)
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main(tyro.cli(Args))
