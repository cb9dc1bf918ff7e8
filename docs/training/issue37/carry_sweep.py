"""Carry issue 37's sweep folder across sessions whose checkouts start empty.

    python docs/training/issue37/carry_sweep.py save --sweep /work/train37/sweep   # at a session's end
    python docs/training/issue37/carry_sweep.py load --sweep /work/train37/sweep   # at the next one's start

``save`` keeps what a later session needs in this folder: every finished run (``runs/<key>/seed<k>/done.json``)
goes to ``sweep_progress/`` (its policy and events, as ``benchmarks/ablation_verdicts.py --no-evaluate`` exports
it), and every cut one's newest checkpoint and events to ``sweep_state/<key>_seed<k>/``. ``load`` puts both back
under ``--sweep``: a finished run as its done.json beside a run folder holding its events and its policy (which is
all the sweep reads of it), a cut one as ``runs/<run name>/checkpoint.pt``, which the sweep resumes. The sweep
compares a done.json's command without the interpreter and the script's path, so the checkout may be another one.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import shutil
import subprocess
import sys

from ppo_hetgraph_ablations import newest_checkpoint

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
PROGRESS = os.path.join(HERE, "sweep_progress")
STATE = os.path.join(HERE, "sweep_state")


def save(sweep: str) -> None:
    subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "ablation_verdicts.py"), "--sweep", sweep,
                    "--out", PROGRESS, "--no-evaluate"], check=True)
    shutil.rmtree(STATE, ignore_errors=True)
    for seed_dir in sorted(glob.glob(os.path.join(sweep, "runs", "*", "seed*"))):
        if os.path.exists(os.path.join(seed_dir, "done.json")):
            continue
        ckpt = newest_checkpoint(seed_dir)  # the one the sweep would resume from
        if ckpt is None:
            continue
        key, seed = seed_dir.split(os.sep)[-2:]
        dst = os.path.join(STATE, f"{key}_{seed}", os.path.basename(os.path.dirname(ckpt)))
        os.makedirs(dst)
        for f in [ckpt, *glob.glob(os.path.join(os.path.dirname(ckpt), "events.out.tfevents.*"))]:
            shutil.copy2(f, dst)
        print("cut run kept:", dst)


def load(sweep: str) -> None:
    for done_path in sorted(glob.glob(os.path.join(PROGRESS, "events", "*", "done.json"))):
        with open(done_path) as f:
            done = json.load(f)
        name = f"{done['key']}_seed{done['seed']}"
        seed_dir = os.path.join(sweep, "runs", done["key"], f"seed{done['seed']}")
        if os.path.exists(os.path.join(seed_dir, "done.json")):
            continue
        run = os.path.join(seed_dir, "runs", os.path.basename(done["run"]))
        os.makedirs(run, exist_ok=True)
        for e in glob.glob(os.path.join(os.path.dirname(done_path), "events.out.tfevents.*")):
            shutil.copy2(e, run)
        shutil.copy2(os.path.join(PROGRESS, "policies", name + ".pt"), os.path.join(run, "checkpoint.pt"))
        shutil.copy2(done_path, os.path.join(seed_dir, "done.json"))
        print("finished run put back:", seed_dir)
    for run_src in sorted(glob.glob(os.path.join(STATE, "*", "*"))):
        key, seed = os.path.basename(os.path.dirname(run_src)).rsplit("_", 1)
        dst = os.path.join(sweep, "runs", key, seed, "runs", os.path.basename(run_src))
        if os.path.exists(os.path.join(dst, "checkpoint.pt")):
            continue
        shutil.copytree(run_src, dst, dirs_exist_ok=True)
        print("cut run put back:", dst)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=["save", "load"])
    p.add_argument("--sweep", required=True, help="the sweep's --out folder")
    a = p.parse_args()
    (save if a.what == "save" else load)(os.path.abspath(a.sweep))
