"""benchmarks/bench_env.py times the env's stages on generated scenes or on a folder of map files."""

import json

import numpy as np
import pytest

from benchmarks import bench_env


def test_bench_env_on_a_scene_writes_every_stage(tmp_path):
    out = tmp_path / "env.json"
    res = bench_env.main(bench_env.Args(scenes=["maze"], episodes=1, max_decisions=4, one_core=False, out=str(out)))
    assert json.loads(out.read_text()) == res
    row = res["scenes"]["maze"]
    assert row["decisions"] == 4 and set(bench_env.STAGES) <= set(row)
    assert row["decision"]["median_ms"] >= row["skeleton"]["median_ms"] > 0


def test_bench_env_on_map_files_runs_each_file_at_its_own_size(tmp_path):
    from PIL import Image

    for name, (h, w) in (("a.png", (60, 80)), ("b.png", (50, 70))):
        img = np.full((h, w), 255, np.uint8)
        img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0  # walls round a free room
        Image.fromarray(img).save(tmp_path / name)
    (tmp_path / "notes.txt").write_text("not a map")
    res = bench_env.main(bench_env.Args(map_dir=str(tmp_path), maps=2, sensor_range_m=4.0, max_decisions=3,
                                        one_core=False, out=str(tmp_path / "env.json")))
    row = res["scenes"]["maps"]
    assert row["grid_shapes"] == [[60, 80], [50, 70]]
    assert res["settings"]["maps"] == 2 and res["settings"]["sensor_range_m"] == 4.0
    assert 2 <= row["decisions"] <= 6


def test_bench_env_names_an_empty_map_folder(tmp_path):
    with pytest.raises(SystemExit, match="no map files"):
        bench_env.main(bench_env.Args(map_dir=str(tmp_path), out=str(tmp_path / "env.json")))
