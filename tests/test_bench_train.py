"""benchmarks/bench_train.py runs the training script per setting and reports what the runs logged."""

import json
import os

import pytest

from benchmarks import bench_train

pytestmark = pytest.mark.slow  # end to end: left out of the inner loop (-m "not slow")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def repo_runs() -> set:
    d = os.path.join(ROOT, "runs")
    return set(os.listdir(d)) if os.path.isdir(d) else set()


def test_bench_train_times_each_setting_and_writes_json(tmp_path):
    before = repo_runs()
    out = tmp_path / "bench_train.json"
    tiny = ("--stage 1 --seed 3 --map-side-m 16 16 --res-m 0.4 --num-envs 2 --num-steps 16 --num-minibatches 2 "
            "--update-epochs 1 --total-timesteps 64")
    res = bench_train.main(bench_train.Args(settings=["--update-threads 1", ""], train_args=tiny, iterations=1,
                                            repeats=1, out=str(out)))
    assert json.loads(out.read_text()) == res
    assert set(res["settings"]) == {"--update-threads 1", "(defaults)"}
    for v in res["settings"].values():
        assert len(v["wall_s"]) == len(v["sps"]) == 1
        assert v["median_wall_s"] > 0 and v["median_decisions_per_s"] > 0
    assert repo_runs() == before  # its runs go to a scratch folder, never the repository's runs/
