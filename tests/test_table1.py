"""benchmarks/table1.py end to end, with tiny budgets (--quick), as a subprocess."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # end to end: left out of the inner loop (-m "not slow")

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "table1.py"
METHODS = ("nearest_frontier", "fael", "tare")
SCENES = ("pillars", "partitions", "maze")
LABELS = ("Nearest frontier", "FAEL-like", "TARE-like")
FIELDS = ("method", "scene", "map", "trial", "seed", "completed", "coverage", "exploration_time_s", "distance_m",
          "decisions", "runtime_s", "start_xy")


def run(*argv, timeout=300):
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    p = subprocess.run([sys.executable, str(SCRIPT), *argv], cwd=ROOT, capture_output=True, text=True,
                       timeout=timeout, env=env)
    assert p.returncode == 0, p.stderr[-3000:]
    return p


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("table1")
    run("--quick", "--methods", *METHODS, "--scenes", *SCENES, "--out", str(out), "--workers", "2")
    return out


def table_rows(md: str, table: int = 0):
    """(scene, method, cells) of every data row of the file's `table`-th markdown table (0: Table I, 1: the
    diagnostics); the scene cell is filled on a group's first row."""
    rows, scene = [], None
    tables = [t for t in re.split(r"\n\s*\n", md) if t.lstrip().startswith("| Scene")]
    for line in tables[table].splitlines():
        if not line.startswith("| ") or line.startswith("| Scene") or line.startswith("|---"):
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        scene = cells[0].split()[0].lower() if cells[0] else scene
        rows.append((scene, cells[1], cells))
    return rows


def test_quick_writes_its_four_files(quick):
    for name in ("results.json", "table1.md", "trajectories.png", "coverage.png"):
        assert (quick / name).stat().st_size > 0, name
    for name in ("trajectories.png", "coverage.png"):
        assert (quick / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_diagnostics_table_matches_the_episode_records(quick):
    js = json.loads((quick / "results.json").read_text())
    rows = {(s, m): c for s, m, c in table_rows((quick / "table1.md").read_text(), table=1)}
    for e in js["episodes"]:  # one trial: the median is the episode's own value
        label = js["summary"][e["scene"]]["rows"]
        cells = rows[(e["scene"], e["label"])]
        assert cells[3] == f"{e['distance_at_coverage'][9]:.0f}"  # distance to 50 %
        assert cells[-1] == f"{100 * e['goal_switches'] / e['decisions']:.1f}"
        assert label[e["label"]]["distance_at_coverage"][18] <= e["distance_m"]


def test_results_json_has_one_record_per_episode_with_the_fields(quick):
    js = json.loads((quick / "results.json").read_text())
    eps = js["episodes"]
    assert sorted((e["method"], e["scene"]) for e in eps) == sorted((m, s) for m in METHODS for s in SCENES)
    for e in eps:
        for f in FIELDS:
            assert f in e, f
        assert e["runtime_s"] > 0 and e["decisions"] > 0
    assert js["meta"]["args"]["quick"] is True and js["meta"]["wall_time_s"] > 0


def test_identical_starts_per_trial_across_methods(quick):
    js = json.loads((quick / "results.json").read_text())
    for scene in SCENES:
        eps = [e for e in js["episodes"] if e["scene"] == scene]
        assert len({e["seed"] for e in eps}) == 1
        assert len({e["map"] for e in eps}) == 1
        np.testing.assert_allclose([e["start_xy"] for e in eps], [eps[0]["start_xy"]] * len(eps))
        m = next(m for m in js["maps"] if m["scene"] == scene)
        np.testing.assert_allclose(m["start_xy"], eps[0]["start_xy"])


def test_markdown_table_has_a_row_for_every_method_and_scene(quick):
    rows = table_rows((quick / "table1.md").read_text())
    have = {(s, m) for s, m, _ in rows}
    for scene in SCENES:
        for label in LABELS + ("Oracle",):
            assert (scene, label) in have, (scene, label)
    assert all(len(c) == 10 for _, _, c in rows)


def test_the_oracle_is_below_every_planner_in_the_table(quick):
    js = json.loads((quick / "results.json").read_text())
    for m in js["maps"]:
        for e in js["episodes"]:
            if e["scene"] == m["scene"] and e["trial"] == m["trial"]:
                assert m["oracle_length_m"] < e["distance_m"], (e["method"], e["scene"])


def test_map_dir_runs_on_every_map_file(tmp_path):
    from explore_env.world.mapio import save_png, save_ros
    from explore_env.world.scenes import make_scene

    maps = tmp_path / "maps"
    maps.mkdir()
    save_png(make_scene("maze", seed=3, width_m=20, height_m=20), maps / "a.png")
    save_ros(make_scene("partitions", seed=4, width_m=20, height_m=20), maps / "b.yaml")
    out = tmp_path / "out"
    run("--map-dir", str(maps), "--methods", "nearest_frontier", "--trials", "1", "--no-oracle", "--workers", "1",
        "--out", str(out))
    js = json.loads((out / "results.json").read_text())
    assert sorted(e["scene"] for e in js["episodes"]) == ["a", "b"]  # b.pgm is b.yaml's image, not a map of its own
    assert {s for s, _, _ in table_rows((out / "table1.md").read_text())} == {"a", "b"}


def test_map_dir_runs_at_the_given_resolution_and_sensor_range(tmp_path):
    """--res-m / --sensor-range-m: the map folder's files are read at that resolution and sensed at that range;
    results.json records both, and --merge refuses a run at another resolution."""
    from explore_env.world.mapio import save_png
    from explore_env.world.scenes import make_scene

    maps = tmp_path / "maps"
    maps.mkdir()
    gm = make_scene("partitions", seed=4, width_m=16, height_m=16, res_m=0.4)  # 40 x 40 px
    save_png(gm, maps / "a.png")
    out = tmp_path / "out"
    run("--map-dir", str(maps), "--res-m", "0.4", "--sensor-range-m", "16", "--methods", "nearest_frontier",
        "--trials", "1", "--no-oracle", "--workers", "1", "--out", str(out))
    js = json.loads((out / "results.json").read_text())
    assert js["meta"]["args"]["res_m"] == 0.4 and js["meta"]["args"]["sensor_range_m"] == 16
    (e,) = js["episodes"]
    assert e["res_m"] == 0.4 and e["sensor_range_m"] == 16 and e["completed"]
    # 40 x 40 px at 0.4 m is 256 m^2; at the default 0.2 m the same file would hold at most 64 m^2
    assert 64 < js["maps"][0]["area_m2"] <= 0.16 * gm.free.sum() + 1e-6
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    p = subprocess.run([sys.executable, str(SCRIPT), "--map-dir", str(maps), "--res-m", "0.2", "--sensor-range-m",
                        "16", "--trials", "1", "--merge", str(out / "results.json"), "--out", str(tmp_path / "o2")],
                       cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode != 0 and "res_m: 0.4 there, 0.2 here" in p.stderr, p.stderr[-2000:]


def test_shipped_policy_row_with_the_planners_graph_size(tmp_path):
    """--checkpoint adds the "Proposed" row; --policy-max-nodes gives it a chosen graph size."""
    run("--quick", "--methods", "--scenes", "maze", "--no-oracle", "--checkpoint",
        str(ROOT / "checkpoints" / "proposed.pt"), "--policy-max-nodes", "300", "--out", str(tmp_path),
        "--workers", "1")
    js = json.loads((tmp_path / "results.json").read_text())
    eps = [e for e in js["episodes"] if e["method"] == "policy"]
    assert len(eps) == 1 and eps[0]["label"] == "Proposed" and eps[0]["max_nodes"] == 300
    assert "Proposed" in (tmp_path / "table1.md").read_text()


def test_two_checkpoints_of_one_encoder_get_their_own_rows_on_the_env_graph_size(tmp_path):
    """Two hybrid checkpoints would both be "Proposed": their file names tell the rows apart; without
    --policy-max-nodes the policy runs on the env's default graph size, like the classical planners."""
    import shutil

    for name in ("a.pt", "b.pt"):
        shutil.copy(ROOT / "checkpoints" / "proposed.pt", tmp_path / name)
    out = tmp_path / "out"
    run("--quick", "--methods", "--scenes", "maze", "--no-oracle", "--checkpoint", str(tmp_path / "a.pt"),
        str(tmp_path / "b.pt"), "--out", str(out), "--workers", "1")
    eps = json.loads((out / "results.json").read_text())["episodes"]
    assert sorted(e["label"] for e in eps) == ["Proposed (a.pt)", "Proposed (b.pt)"]
    assert {e["max_nodes"] for e in eps} == {2048}
    md_labels = {label for _, label, _ in table_rows((out / "table1.md").read_text())}
    assert {"Proposed (a.pt)", "Proposed (b.pt)"} <= md_labels


def test_merge_adds_a_new_row_to_an_earlier_run_without_rerunning_it(quick, tmp_path):
    """--merge: the earlier run's planner rows and oracle join this run's policy row in one table (the same
    numbers as in the earlier table), a row this run produces again replaces the earlier one, and the
    trajectory figure draws every row."""
    prev = json.loads((quick / "results.json").read_text())
    run("--quick", "--methods", "fael", "--scenes", *SCENES, "--no-oracle", "--checkpoint",
        str(ROOT / "checkpoints" / "proposed.pt"), "--merge", str(quick / "results.json"), "--out", str(tmp_path))
    js = json.loads((tmp_path / "results.json").read_text())
    assert sorted(js["meta"]["merged_from"]["rows"]) == ["Nearest frontier", "TARE-like"]
    by = {(e["method"], e["scene"]): e for e in js["episodes"]}
    assert len(js["episodes"]) == len(SCENES) * 4 == len(by)  # 3 planners + the policy, once each
    for e in prev["episodes"]:
        assert by[(e["method"], e["scene"])]["distance_m"] == pytest.approx(e["distance_m"])  # deterministic
    for scene in SCENES:
        rows = js["summary"][scene]["rows"]
        assert set(rows) == {"Nearest frontier", "FAEL-like", "TARE-like", "Proposed", "Oracle"}
        assert rows["Oracle"]["dist_avg"] == pytest.approx(prev["summary"][scene]["rows"]["Oracle"]["dist_avg"])
    md = (tmp_path / "table1.md").read_text()
    assert "come from the earlier run" in md
    assert {m for _, m, _ in table_rows(md)} == {"Nearest frontier", "FAEL-like", "TARE-like", "Proposed", "Oracle"}
    # the trajectory figure draws every row, the earlier run's too (their trajectories came back from its JSON)
    assert all(isinstance(e.get("path"), list) and len(e["path"]) > 2 for e in js["episodes"] if e["trial"] == 0)
    assert "trajectory figure shows only" not in md
    import imageio.v3 as iio

    assert iio.imread(tmp_path / "trajectories.png").shape[1] == round(3.2 * 4 * 110)  # one column per method


def test_merge_refuses_another_protocol_or_a_broken_file(quick, tmp_path):
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    for extra, msg in ((["--quick", "--trials", "2"], r"another protocol:\n  trials: 1 there, 2 here"),
                       (["--quick", "--decision-hz", "1"], r"decision_hz: 2.0 there, 1.0 here")):
        p = subprocess.run([sys.executable, str(SCRIPT), *extra, "--merge", str(quick / "results.json"), "--out",
                            str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
        assert p.returncode != 0 and re.search(msg, p.stderr) and "Traceback" not in p.stderr, p.stderr[-2000:]
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    p = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--merge", str(bad), "--out", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode != 0 and "is not a results.json of this program" in p.stderr

