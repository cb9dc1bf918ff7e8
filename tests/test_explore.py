"""`python explore.py` on a small map writes its GIF, PNG and summary."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from explore_env.planners.policy import DEFAULT_CHECKPOINT
from explore_env.world.mapio import save_png
from explore_env.world.scenes import make_scene

ROOT = Path(__file__).resolve().parent.parent


def small_map(tmp_path):
    p = tmp_path / "small.png"
    save_png(make_scene("partitions", 2, width_m=16, height_m=16), p)
    return p


def run(args, tmp_path):
    return subprocess.run([sys.executable, str(ROOT / "explore.py"), *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.slow  # explore.py in a subprocess, a whole episode
@pytest.mark.parametrize("planner", ["tare", "policy"])
def test_explore_writes_gif_png_and_summary(tmp_path, planner):
    if planner == "policy":
        assert DEFAULT_CHECKPOINT.exists(), "the shipped policy checkpoint is missing"
    m = small_map(tmp_path)
    out = tmp_path / "out"
    r = run(["--map", str(m), "--planner", planner, "--out", str(out), "--sensor-range-m", "10"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    for f in ("run.gif", "final.png", "summary.json"):
        assert (out / f).stat().st_size > 0
    s = json.loads((out / "summary.json").read_text())
    assert s["coverage"] > 0.5 and s["distance_m"] > 0
    assert "coverage" in r.stdout and "distance" in r.stdout


@pytest.mark.slow  # explore.py in a subprocess a case
def test_explore_rejects_a_map_it_cannot_use(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    r = run(["--map", str(bad), "--planner", "tare"], tmp_path)
    assert r.returncode != 0 and "error" in r.stderr.lower() and "bad.png" in r.stderr
    r = run(["--map", str(tmp_path / "missing.png"), "--planner", "tare"], tmp_path)
    assert r.returncode != 0 and "not found" in r.stderr
