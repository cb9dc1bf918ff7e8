"""benchmarks/stage_stats.py: per-stage means read back from a run's events, against the values written."""

import json

import pytest
from torch.utils.tensorboard import SummaryWriter

from benchmarks import stage_stats


def test_stage_means_and_the_2hz_stage_entropy_ends(tmp_path):
    w = SummaryWriter(str(tmp_path / "run"))
    stages = [1, 1, 2, 3, 4, 4, 4]
    for step, (k, ent) in enumerate(zip(stages, [1.0, 3.0, 2.0, 2.5, 1.0, 2.0, 4.0])):
        w.add_scalar("charts/curriculum_stage", k, step)
        w.add_scalar("charts/learning_rate", 0.1 * k, step)
        w.add_scalar("losses/approx_kl", 0.01, step)
        w.add_scalar("losses/entropy", ent, step)
        w.add_scalar("losses/explained_variance", 0.5, step)
    w.close()
    rows = stage_stats.main(stage_stats.Args(runs=(str(tmp_path / "run"),), edge=2, out=str(tmp_path / "s.json")))
    r = rows[0]
    assert r["losses/entropy"] == {1: 2.0, 2: 2.0, 3: 2.5, 4: pytest.approx(7 / 3)}
    assert r["charts/learning_rate"][4] == pytest.approx(0.4)
    assert r["stage4_iterations"] == 3 and r["stage4_entropy_start_end"] == [1.5, 3.0]
    assert json.loads((tmp_path / "s.json").read_text())[0]["stage4_iterations"] == 3
