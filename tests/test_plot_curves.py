"""benchmarks/plot_curves.py draws one run, or several over each other with --compare."""

import json

from torch.utils.tensorboard import SummaryWriter

from benchmarks import plot_curves


def fake_run(folder, offset: float):
    w = SummaryWriter(str(folder))
    for step in range(0, 400, 20):
        w.add_scalar("charts/episodic_return", offset + step / 100, step)
        w.add_scalar("charts/travel_distance", 300 - step / 10, step)
        w.add_scalar("charts/completed", 1.0, step)
        w.add_scalar("losses/entropy", 2.0 - step / 1000, step)
    w.close()


def test_compare_draws_each_run_and_summarises_it_by_its_experiment_name(tmp_path):
    a, b = tmp_path / "HetGraphExplore-v0__control__7__100", tmp_path / "HetGraphExplore-v0__variant__7__101"
    fake_run(a, 0.0)
    fake_run(b, 5.0)
    out = tmp_path / "cmp.png"
    plot_curves.main(plot_curves.Args(run_dir=str(a), compare=[str(b)], window=5, out=str(out)))
    assert out.stat().st_size > 10_000
    summary = json.loads((tmp_path / "cmp.json").read_text())
    assert set(summary) == {"control (seed 7)", "variant (seed 7)"}
    ret_a, ret_b = (summary[k]["charts/episodic_return"] for k in ("control (seed 7)", "variant (seed 7)"))
    assert abs(ret_b["first_mean"] - ret_a["first_mean"] - 5.0) < 1e-5 and ret_a["points"] == 20
    assert summary["control (seed 7)"]["losses/entropy"]["last_mean"] < 2.0
