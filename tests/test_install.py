"""`pip install .` (not editable) works away from the checkout: the env, a classical planner and `explore` with a
shipped checkpoint run from another folder, importing nothing from the checkout."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.slow  # end to end: left out of the inner loop (-m "not slow")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    import importlib.util

    target = tmp_path_factory.mktemp("site")
    # build with this environment's setuptools when it has one (no download); else pip fetches it
    isolation = ["--no-build-isolation"] if importlib.util.find_spec("setuptools") else []
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", *isolation,
                           "--target", str(target), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return target


def run_installed(target, cwd, code=None, argv=()):
    env = dict(os.environ, PYTHONPATH=str(target))  # the installed copy, as site-packages would hold it
    cmd = [sys.executable, "-c", code] if code else [sys.executable, *argv]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_installed_env_and_planner_run_outside_the_checkout(installed, tmp_path):
    code = """
import gymnasium as gym, explore_env, ppo_hetgraph
from explore_env.episode import run_episode
from explore_env.planners.classical import make_planner
env = gym.make("explore_env/HetGraphExplore-v0", scene="maze", map_side_m=16.0, sensor_range_m=8.0)
rec = run_episode(env, make_planner("fael"), seed=2)
print(explore_env.__file__, ppo_hetgraph.__file__, rec["completed"], rec["distance_m"] > 0)
"""
    p = run_installed(installed, tmp_path, code)
    assert p.returncode == 0, p.stderr[-3000:]
    pkg, script, completed, drove = p.stdout.split()
    assert pkg.startswith(str(installed)) and script.startswith(str(installed))  # not the checkout's files
    assert completed == "True" and drove == "True"


def test_installed_explore_runs_a_shipped_checkpoint_on_a_map_file(installed, tmp_path):
    from explore_env.world.mapio import save_png
    from explore_env.world.scenes import make_scene

    save_png(make_scene("partitions", 2, width_m=16, height_m=16), tmp_path / "small.png")
    p = run_installed(installed, tmp_path, argv=["-m", "explore", "--map", "small.png", "--sensor-range-m", "10",
                                                 "--out", "out"])  # no --checkpoint: the one installed with it
    assert p.returncode == 0, p.stderr[-3000:]
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["planner"] == "policy" and s["coverage"] > 0.5
    assert Path(s["checkpoint"]).resolve() == (installed / "explore_env" / "checkpoints" / "proposed.pt").resolve()
    assert (installed / "explore_env" / "checkpoints" / "proposed.pt").stat().st_size > 100_000


def test_installed_online_explorer_finds_its_default_policy(installed, tmp_path):
    code = """
import numpy as np
from explore_env.robot.online import OnlineExplorer
g = np.zeros((30, 40), np.int8); g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100; g[1:-1, 30:-1] = -1
goal = OnlineExplorer(sensor_range_m=5.0).update(g, 0.2, (0.0, 0.0), (2.0, 3.0))
print(goal.done, 0 < goal.x < 8)
"""
    p = run_installed(installed, tmp_path, code)
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.split() == ["False", "True"]
    assert (installed / "explore_env" / "env.py").exists() and not (installed / "tests").exists()
