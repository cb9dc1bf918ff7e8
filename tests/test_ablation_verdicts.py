"""benchmarks/ablation_verdicts.py (issue 37): the paired differences and verdicts recomputed by hand from a folder
of made-up runs, the verdict rule at its boundaries, and the export of a finished sweep run."""

import json
import math
import os

import numpy as np
import pytest
from torch.utils.tensorboard import SummaryWriter

from benchmarks import ablation_verdicts as av

PROTOCOL = dict(decision_hz=2.0, coverage_goal=0.95, res_m=0.4, max_decisions=None, map_side_m=None, trials=2,
                seed=2100, scenes=["pillars", "maze"])


def episode(scene, seed, d, cov, start, done, ret, plan):
    return dict(method="policy", checkpoint="x.pt", scene=scene, seed=seed, distance_m=d, coverage=cov,
                start_coverage=start, completed=done, **{"return": ret}, plan_time_s=plan)


def write_eval(out, name, episodes):
    """One results.json per scene, as the tool's evaluation writes them."""
    for scene in sorted({e["scene"] for e in episodes}):
        d = out / "eval" / name / scene
        d.mkdir(parents=True)
        mine = [e for e in episodes if e["scene"] == scene]
        (d / "results.json").write_text(json.dumps(dict(meta=dict(args={**PROTOCOL, "scenes": [scene]}),
                                                        episodes=[dict(method="map", scene=scene, seed=0)] + mine)))


def write_run(out, key, seed, wall, rss, hwm, returns):
    d = out / "events" / f"{key}_seed{seed}"
    d.mkdir(parents=True)
    (d / "done.json").write_text(json.dumps(dict(key=key, seed=seed, train=dict(wall_s=-1.0, peak_rss_mib=rss,
                                                                                learner_hwm_mib=hwm))))
    half = len(returns) // 2  # two legs, as a resumed run writes them: one event file each
    for leg, (lo, hi) in enumerate(((0, half), (half, len(returns)))):
        w = SummaryWriter(str(d), filename_suffix=f".leg{leg}")
        for i in range(lo, hi):
            t = 5000.0 * leg + wall * i  # each leg's events span wall x (its episodes - 1) seconds
            w.add_scalar("charts/episodic_return", returns[i], 100 * (i + 1), walltime=t)
            w.add_scalar("charts/exploration_rate", 0.3, 100 * (i + 1), walltime=t)
            w.add_scalar("charts/travel_distance", 400.0, 100 * (i + 1), walltime=t)
        w.close()


@pytest.fixture
def folder(tmp_path):
    """The reference (paper) and the no-mask arm, two training seeds each, two scenes x two episode seeds."""
    cells = [("pillars", 2100), ("pillars", 2101), ("maze", 2100), ("maze", 2101)]
    ref = {1: [(300, 0.95, 0.05, True), (320, 0.95, 0.05, True), (200, 0.96, 0.1, True), (210, 0.95, 0.1, True)],
           2: [(310, 0.95, 0.05, True), (330, 0.96, 0.05, True), (190, 0.95, 0.1, True), (220, 0.95, 0.1, True)]}
    var = {1: [(600, 0.60, 0.05, False), (700, 0.55, 0.05, False), (400, 0.90, 0.1, False), (230, 0.95, 0.1, True)],
           2: [(650, 0.70, 0.05, False), (500, 0.95, 0.05, True), (380, 0.80, 0.1, False), (260, 0.95, 0.1, True)]}
    for key, arm in (("paper", ref), ("nomask", var)):
        for s, eps in arm.items():
            write_eval(tmp_path, f"{key}_seed{s}", [episode(c[0], c[1], d, cov, st, done, 5.0 + s, 0.01 * s)
                                                    for c, (d, cov, st, done) in zip(cells, eps)])
    write_run(tmp_path, "paper", 1, 10.0, 900.0, 500.0, [1, 2, 3, 4, 5])
    write_run(tmp_path, "paper", 2, 11.0, 950.0, 520.0, [2, 2, 2, 2, 6])
    write_run(tmp_path, "nomask", 1, 12.0, 980.0, 530.0, [9, 9, 9, 9, 8])
    write_run(tmp_path, "nomask", 2, 13.0, 990.0, 540.0, [9, 9, 9, 9, 10])
    return tmp_path, cells, ref, var


def rate(d, cov, start):
    return 100.0 * (cov - start) / d


def test_the_paired_differences_are_the_per_cell_means_over_training_seeds(folder):
    out, cells, ref, var = folder
    result = av.main(av.Args(out=str(out), evaluate=False, tail=0.2))
    claims = {c["id"]: c for c in result["claims"]}
    # exploration rate: every episode counts; per cell the mean over seeds 1 and 2 of (variant - reference)
    want = np.array([np.mean([rate(*var[s][i][:3]) - rate(*ref[s][i][:3]) for s in (1, 2)]) for i in range(4)])
    p = claims["no mask: rate down"]["metrics"][0]
    assert p["n"] == 4 and p["diff"] == pytest.approx(want.mean())
    assert p["se"] == pytest.approx(want.std(ddof=1) / 2.0)
    assert p["per_seed"][1] == pytest.approx(np.mean([rate(*var[1][i][:3]) - rate(*ref[1][i][:3]) for i in range(4)]))
    t = -want.mean() / p["se"]
    assert p["verdict"] == ("held" if t > 2 else "not held" if t < -2 else "unresolved")
    # train return: the last 20 % of 5 episodes is the last one; paired by training seed
    q = claims["no mask: reward up"]["metrics"][0]
    d = np.array([8 - 5, 10 - 6])
    assert q["diff"] == pytest.approx(d.mean()) and q["se"] == pytest.approx(d.std(ddof=1) / math.sqrt(2))
    assert q["verdict"] == ("held" if d.mean() / q["se"] > 2 else "unresolved")
    # the arms' table: distance only over completed episodes
    arms = {a["variant"]: a for a in result["arms"]}
    assert arms["nomask"]["distance_m"] == pytest.approx(np.mean([230, 500, 260]))
    assert arms["nomask"]["completed"] == pytest.approx(3 / 8) and arms["paper"]["completed"] == 1.0
    # wall time: the legs' spans summed (5 episodes in legs of 2 and 3: 1 + 2 intervals), not done.json's last leg
    assert arms["paper"]["wall_s"] == pytest.approx(np.mean([3 * 10.0, 3 * 11.0])) and arms["nomask"]["episodes"] == 8
    assert arms["paper"]["learner_hwm_mib"] == 510.0
    md = (out / "verdicts.md").read_text()
    assert "without the viewpoint mask the exploration rate collapses" in md and (out / "curves.png").exists()
    assert claims["curriculum>stage1"]["verdict"] == "not measured"  # no stage-1 runs in the folder
    saved = json.loads((out / "verdicts.json").read_text())
    assert saved["claims"][0]["id"] == "curriculum>stage1" and saved["z"] == 2.0


def test_distance_pairs_only_where_both_completed():
    rows = {("paper", 1): {("maze", 1): dict(distance_m=100.0), ("maze", 2): dict(distance_m=200.0)},
            ("homo", 1): {("maze", 1): dict(distance_m=130.0), ("maze", 2): dict(distance_m=math.nan)},
            ("paper", 2): {("maze", 1): dict(distance_m=110.0), ("maze", 2): dict(distance_m=190.0)},
            ("homo", 2): {("maze", 1): dict(distance_m=150.0), ("maze", 2): dict(distance_m=250.0)}}
    p = av.paired_episodes(rows, "homo", "distance_m")
    # cell 1: seeds 1 and 2 (30, 40); cell 2: seed 2 only (60)
    assert p["n"] == 2 and p["diff"] == pytest.approx((35 + 60) / 2) and p["per_seed"] == {1: 30.0, 2: 50.0}


@pytest.mark.parametrize("diff, se, sign, want", [
    (2.01, 1.0, +1, "held"), (2.0, 1.0, +1, "unresolved"), (-2.01, 1.0, +1, "not held"), (-2.01, 1.0, -1, "held"),
    (0.5, 0.0, +1, "held"), (0.0, 0.0, +1, "unresolved"), (1.0, None, +1, "unresolved"), (None, None, +1, "not measured"),
])
def test_the_verdict_rule_at_its_boundaries(diff, se, sign, want):
    assert av.verdict(diff, se, sign, 2.0) == want


def test_a_claim_is_held_only_when_every_metric_is_and_not_held_when_any_is_not(monkeypatch):
    rows = {}
    runs = {("paper", 1): dict(wall_s=1.0, peak_rss_mib=1.0, learner_hwm_mib=100.0, train_return=0.0),
            ("paper", 2): dict(wall_s=1.0, peak_rss_mib=1.0, learner_hwm_mib=101.0, train_return=0.0),
            ("mha", 1): dict(wall_s=1.0, peak_rss_mib=1.0, learner_hwm_mib=200.0, train_return=0.0),
            ("mha", 2): dict(wall_s=1.0, peak_rss_mib=1.0, learner_hwm_mib=203.0, train_return=0.0)}
    claims = {c["id"]: c for c in av.judge(rows, runs, 2.0)}
    c = claims["mha costlier"]
    hwm = c["metrics"][1]
    assert hwm["diff"] == pytest.approx(101.0) and hwm["verdict"] == "held"  # 100 and 102 MiB more: se 1
    assert c["metrics"][0]["verdict"] == "not measured" and c["verdict"] == "unresolved"


def test_names_must_say_variant_and_seed():
    assert av.split_name("nomask_seed3") == ("nomask", 3)
    assert av.split_name("stage1_seed12") == ("stage1", 12)
    with pytest.raises(SystemExit, match="is not named <variant>_seed<k>"):
        av.split_name("proposed")


def test_results_at_another_protocol_are_refused(folder):
    out = folder[0]
    d = out / "eval" / "homo_seed1" / "maze"
    d.mkdir(parents=True)
    (d / "results.json").write_text(json.dumps(dict(meta=dict(args={**PROTOCOL, "decision_hz": None}), episodes=[])))
    with pytest.raises(SystemExit, match="another protocol"):
        av.load_episodes(str(out))


def test_export_writes_each_finished_run_once_as_a_policy_and_its_events(tmp_path):
    import torch

    import ppo_hetgraph as ph
    from explore_env.planners.policy import DEFAULT_CHECKPOINT

    run = tmp_path / "sweep" / "runs" / "homo" / "seed2"
    ck = run / "runs" / "HetGraphExplore-v0__homo__2__1"
    ck.mkdir(parents=True)
    agent, args = ph.load_policy(str(DEFAULT_CHECKPOINT))
    torch.save(dict(torch.load(str(DEFAULT_CHECKPOINT), weights_only=False), global_step=77), ck / "checkpoint.pt")
    SummaryWriter(str(ck)).close()
    (run / "done.json").write_text(json.dumps(dict(key="homo", seed=2, train=dict(wall_s=1, peak_rss_mib=2,
                                                                                  learner_hwm_mib=3))))
    (tmp_path / "sweep" / "runs" / "homo" / "seed3").mkdir()  # unfinished: no done.json, not exported
    out = tmp_path / "out"
    assert av.export(str(tmp_path / "sweep"), str(out)) == ["homo_seed2"]
    assert av.export(str(tmp_path / "sweep"), str(out)) == []  # already there
    got, _ = ph.load_policy(str(out / "policies" / "homo_seed2.pt"))
    for k, v in agent.state_dict().items():
        assert torch.equal(got.state_dict()[k], v), k
    assert torch.load(str(out / "policies" / "homo_seed2.pt"), weights_only=False)["global_step"] == 77
    assert sorted(os.listdir(out / "events" / "homo_seed2"))[0] == "done.json"
    cmd = av.table1_command(av.Args(out=str(out), trials=3, seed=2200), "p.pt", "dst", "maze")
    assert cmd[cmd.index("--trials") + 1] == "3" and cmd[cmd.index("--seed") + 1] == "2200"
    assert cmd[cmd.index("--methods") + 1] == "--scenes" and cmd[cmd.index("--scenes") + 1] == "maze"
    assert cmd[cmd.index("--scenes") + 2] == "--trials" and "--no-oracle" in cmd
    assert cmd[cmd.index("--max-decisions") + 1] == "1000"
    assert "--max-decisions" not in av.table1_command(av.Args(max_decisions=None), "p.pt", "dst", "maze")


def test_the_evaluation_runs_each_policy_and_scene_once_and_a_stopped_one_continues(tmp_path, monkeypatch):
    (tmp_path / "policies").mkdir()
    for name in ("paper_seed1", "homo_seed1"):
        (tmp_path / "policies" / f"{name}.pt").write_bytes(b"")
    done = tmp_path / "eval" / "paper_seed1" / "pillars"
    done.mkdir(parents=True)
    (done / "results.json").write_text("{}")  # finished before the stop
    (tmp_path / "eval" / "paper_seed1" / "maze").mkdir()  # cut mid-run: no results.json
    calls = []

    class Done:
        returncode = 0

    monkeypatch.setattr(av.subprocess, "run", lambda cmd, cwd: calls.append(cmd) or Done())
    ran = av.evaluate(av.Args(out=str(tmp_path)))
    assert ran == ["homo_seed1/pillars", "homo_seed1/partitions", "homo_seed1/maze", "paper_seed1/partitions",
                   "paper_seed1/maze"]
    assert [c[c.index("--out") + 1] for c in calls][-1] == str(tmp_path / "eval" / "paper_seed1" / "maze")

    class Failed:
        returncode = 3

    monkeypatch.setattr(av.subprocess, "run", lambda cmd, cwd: Failed())
    with pytest.raises(SystemExit, match="table1.py failed on homo_seed1 in pillars \\(exit 3\\)"):
        av.evaluate(av.Args(out=str(tmp_path)))


def test_only_evaluates_the_policies_it_names_in_its_order(tmp_path, monkeypatch):
    (tmp_path / "policies").mkdir()
    for name in ("homo_seed3", "mha_seed2", "nomask_seed1", "nomask_seed2", "paper_seed1"):
        (tmp_path / "policies" / f"{name}.pt").write_bytes(b"")
    calls = []

    class Done:
        returncode = 0

    monkeypatch.setattr(av.subprocess, "run", lambda cmd, cwd: calls.append(cmd) or Done())
    ran = av.evaluate(av.Args(out=str(tmp_path), scenes=("maze",), only=("nomask_*", "homo_seed3", "nomask_seed1")))
    assert ran == ["nomask_seed1/maze", "nomask_seed2/maze", "homo_seed3/maze"]  # each once, in the order asked
    assert [os.path.basename(c[c.index("--checkpoint") + 1]) for c in calls] == \
        ["nomask_seed1.pt", "nomask_seed2.pt", "homo_seed3.pt"]
    with pytest.raises(SystemExit, match="--only 'gcn_\\*' matches no policy in policies/ \\(homo_seed3, mha_seed2"):
        av.evaluate(av.Args(out=str(tmp_path), only=("gcn_*",)))


def test_budget_check_pairs_a_longer_run_with_the_reference_of_its_seed(folder, tmp_path_factory, capsys):
    from benchmarks import budget_check as bc

    out, cells, ref, _ = folder
    check = tmp_path_factory.mktemp("check")
    longer = [(280, 0.96, 0.05, True), (340, 0.95, 0.05, True), (200, 0.95, 0.1, True), (215, 0.80, 0.1, False)]
    write_eval(check, "paper125_seed2", [episode(c[0], c[1], d, cov, st, done, 7.0, 0.02)
                                         for c, (d, cov, st, done) in zip(cells, longer)])
    r = bc.main(bc.Args(sweep_out=str(out), check_out=str(check), candidate="paper125", seed=2))
    d = np.array([280 - 310, 340 - 330, 200 - 190])  # seed 2's reference; maze 2101 left out (not completed)
    assert r["distance_m"]["n"] == 3 and r["distance_m"]["diff"] == pytest.approx(d.mean())
    assert r["distance_m"]["se"] == pytest.approx(d.std(ddof=1) / np.sqrt(3))
    assert r["completed"]["diff"] == pytest.approx(-0.25) and r["return"]["diff"] == pytest.approx(7.0 - 7.0)
    assert r["completed_paper"] == 4 and r["completed_paper125"] == 3
    assert json.loads((check / "budget_check.json").read_text())["distance_m"]["n"] == 3
    with pytest.raises(SystemExit, match="no evaluation of paper125_seed1"):
        bc.main(bc.Args(sweep_out=str(out), check_out=str(check), candidate="paper125", seed=1))
