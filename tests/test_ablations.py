"""ppo_hetgraph_ablations.py end to end, as CleanRL tests its scripts: a dry run of every ablation, and a tiny real
run of one ablation that must leave its figure and summary behind."""
import json
import os
import shutil
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow  # end to end: left out of the inner loop (-m "not slow")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "ppo_hetgraph_ablations.py")
TINY = "--map-side-m 14 16 --res-m 0.4 --sensor-range-m 8 --num-envs 2 --num-steps 64 --no-async-envs"


def run(*argv, timeout=170):
    return subprocess.run([sys.executable, SCRIPT, *argv], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def test_dry_run_of_all_lists_every_variants_command(tmp_path):
    p = run("--ablation", "all", "--dry-run", "--seeds", "1", "2", "--total-timesteps", "256",
            f"--train-args={TINY}", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    lines = [line for line in p.stdout.splitlines() if line.startswith("[")]
    expected = {  # (ablation, variant) -> the flags that make it that variant
        ("curriculum", "stage 1 only"): "--stage 1", ("curriculum", "stage 4 only (2 Hz)"): "--stage 4",
        ("curriculum", "full curriculum"): "--curriculum", ("encoder", "GCN-only"): "--encoder gcn",
        ("encoder", "MHA-only"): "--encoder mha", ("encoder", "hybrid (proposed)"): "--encoder hybrid",
        ("graph", "heterogeneous"): "--graph hetero", ("graph", "homogeneous"): "--graph homo",
        ("mask", "viewpoint mask"): "--action-mask viewpoint", ("mask", "no mask"): "--action-mask none",
    }
    for (ablation, label), flags in expected.items():
        for seed in (1, 2):
            hits = [line for line in lines if line.startswith(f"[{ablation}] {label} seed {seed}:")]
            assert len(hits) == 1, (ablation, label, seed)
            assert "ppo_hetgraph.py" in hits[0] and flags in hits[0] and TINY in hits[0]
            assert f"--seed {seed}" in hits[0] and "--total-timesteps 256" in hits[0]
            assert "--teacher-coef 0.0" in hits[0]  # the paper's PPO alone, not the training script's DAgger
    assert len(lines) == 2 * len(expected)
    assert not os.path.exists(tmp_path / "summary.json")  # a dry run runs nothing


def test_tiny_mask_ablation_writes_its_figure_and_summary_and_skips_on_rerun(tmp_path):
    argv = ["--ablation", "mask", "--seeds", "1", "--total-timesteps", "128", "--eval-episodes", "2",
            f"--train-args={TINY}", "--out", str(tmp_path), "--no-progress-bar"]
    p = run(*argv)
    assert p.returncode == 0, p.stdout + p.stderr
    assert (tmp_path / "mask.png").stat().st_size > 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    variants = summary["mask"]["variants"]
    assert set(variants) == {"viewpoint mask", "no mask"}
    for v in variants.values():
        for m in ("return", "travel_distance_m", "exploration_rate", "wall_s", "peak_rss_mib"):
            assert m in v["metrics"] and v["metrics"][m]["per_seed"]
        assert v["metrics"]["peak_rss_mib"]["mean"] > 0
    md = (tmp_path / "summary.md").read_text()
    assert "viewpoint mask" in md and "no mask" in md
    for key in ("paper", "nomask"):
        assert (tmp_path / "runs" / key / "seed1" / "done.json").exists()

    # Rerunning skips the finished runs: no new training, so no new event files.
    events = sorted(str(p) for p in tmp_path.glob("runs/*/seed1/runs/*/events.out.tfevents.*"))
    p = run(*argv, timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    assert sorted(str(p) for p in tmp_path.glob("runs/*/seed1/runs/*/events.out.tfevents.*")) == events

    # Moved to another place, as if by another checkout with another interpreter: still skipped, and the summary
    # still reads the runs' curves and evaluations from where they are now.
    moved = tmp_path.parent / (tmp_path.name + "_moved")
    shutil.move(str(tmp_path), moved)
    for done_path in moved.glob("runs/*/seed1/done.json"):
        done = json.loads(done_path.read_text())
        done["command"][:2] = ["/elsewhere/bin/python", "/elsewhere/ppo_hetgraph.py"]
        done_path.write_text(json.dumps(done))
    events = sorted(str(p) for p in moved.glob("runs/*/seed1/runs/*/events.out.tfevents.*"))
    (moved / "summary.json").unlink()
    p = run(*argv[:-3], "--out", str(moved), "--no-progress-bar", timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    assert sorted(str(p) for p in moved.glob("runs/*/seed1/runs/*/events.out.tfevents.*")) == events
    again = json.loads((moved / "summary.json").read_text())["mask"]["variants"]
    assert again == variants
