"""benchmarks/paired.py (per-seed differences of Table I rows) and benchmarks/agreement.py (where a policy and
FAEL-like part ways)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from benchmarks import paired

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

PROTOCOL = dict(decision_hz=2.0, coverage_goal=0.95, map_side_m=None, map_dir=None, max_decisions=None)


def results(path, episodes, **protocol):
    recs = [dict(method="map", scene="pillars", seed=0)]  # map records are skipped
    for method, ckpt, scene, seed, d, done in episodes:
        recs.append(dict(method=method, checkpoint=ckpt, scene=scene, seed=seed, distance_m=d, completed=done))
    path.write_text(json.dumps(dict(meta=dict(args={**PROTOCOL, **protocol}), episodes=recs)))
    return str(path)


def test_paired_differences_over_files_leave_out_incomplete_pairs(tmp_path):
    a = results(tmp_path / "a.json", [("fael", None, "maze", 0, 100.0, True), ("fael", None, "maze", 1, 200.0, True),
                                      ("policy", "x/p.pt", "maze", 0, 90.0, True),
                                      ("policy", "x/p.pt", "maze", 1, 260.0, True)])
    b = results(tmp_path / "b.json", [("fael", None, "maze", 1000, 150.0, False),
                                      ("fael", None, "maze", 1001, 300.0, True),
                                      ("policy", "y/p.pt", "maze", 1000, 120.0, True),
                                      ("policy", "y/p.pt", "maze", 1001, 270.0, True)])
    out = paired.main(paired.Args(results=[a, b], out=str(tmp_path / "paired.json")))
    s = out["p.pt"]["maze"]
    d = np.array([-10.0, 60.0, -30.0])  # seeds 0, 1, 1001; 1000 left out (FAEL-like did not complete)
    assert s["pairs"] == 3 and s["left_out"] == 1 and s["seeds"] == [0, 1, 1001] and s["wins"] == 2
    assert s["incomplete"] == 0 and s["reference_incomplete"] == 1
    assert s["diff_m"] == pytest.approx(d.mean()) and s["diff_se_m"] == pytest.approx(d.std(ddof=1) / np.sqrt(3))
    assert s["diff_pct"] == pytest.approx(100 * ((90 + 260 + 270) / (100 + 200 + 300) - 1))
    assert json.loads((tmp_path / "paired.json").read_text())["methods"]["p.pt"]["maze"]["pairs"] == 3


def test_paired_end_game_is_the_distance_between_two_coverage_levels(tmp_path):
    """--between 0.8 0.95 pairs the distance from first reaching 80 % to first reaching 95 % (levels 16 and 19 of
    distance_at_coverage, 5 % apart); an episode that never reached 95 % is left out."""
    def ramp(at80, at95):  # distance_at_coverage: 5 %, 10 %, ..., 95 %
        d = [float(5 * k) for k in range(1, 20)]
        d[15], d[18] = at80, at95
        return d if at95 is not None else d[:18] + [None]
    path = tmp_path / "r.json"
    eps = [("fael", 0, 300.0, 400.0), ("fael", 1, 200.0, 260.0), ("fael", 2, 100.0, 150.0),
           ("policy", 0, 250.0, 330.0), ("policy", 1, 210.0, 330.0), ("policy", 2, 120.0, None)]
    recs = [dict(method=m, checkpoint="p.pt" if m == "policy" else None, scene="pillars", seed=s,
                 distance_m=hi or 999.0, completed=hi is not None, distance_at_coverage=ramp(lo, hi))
            for m, s, lo, hi in eps]
    path.write_text(json.dumps(dict(meta=dict(args=PROTOCOL), episodes=recs)))
    out = paired.main(paired.Args(results=[str(path)], between=(0.8, 0.95), out=str(tmp_path / "p.json")))
    s = out["p.pt"]["pillars"]
    d = np.array([80.0 - 100.0, 120.0 - 60.0])  # seeds 0 and 1; seed 2 never reached 95 %
    assert s["pairs"] == 2 and s["left_out"] == 1 and s["wins"] == 1
    assert s["incomplete"] == 1 and s["reference_incomplete"] == 0  # the policy never reached 95 % on seed 2
    assert s["diff_m"] == pytest.approx(d.mean()) and s["diff_se_m"] == pytest.approx(d.std(ddof=1) / np.sqrt(2))
    with pytest.raises(SystemExit, match="not a recorded level"):
        paired.load([str(path)], between=(0.8, 0.93))
    with pytest.raises(SystemExit, match="LO < HI"):
        paired.main(paired.Args(results=[str(path)], between=(0.95, 0.8), out=str(tmp_path / "q.json")))


def test_paired_rejects_files_it_cannot_compare(tmp_path):
    a = results(tmp_path / "a.json", [("fael", None, "maze", 0, 100.0, True)])
    full = results(tmp_path / "full.json", [("fael", None, "maze", 1, 100.0, True)], decision_hz=None)
    clash = results(tmp_path / "clash.json", [("fael", None, "maze", 0, 101.0, True)])
    for files, msg in (([a, full], "another protocol"), ([a, clash], "two different results"),
                       ([str(tmp_path / "none.json")], "is not a results.json")):
        with pytest.raises(SystemExit, match=msg):
            paired.load(files)
    with pytest.raises(SystemExit, match="no 'tare' rows"):
        paired.compare(paired.load([a]), "tare")


def test_paired_refuses_each_protocol_field_and_names_both_results(tmp_path):
    a = results(tmp_path / "a.json", [("fael", None, "maze", 0, 100.0, True)])
    for field, value in (("coverage_goal", 0.9), ("map_side_m", 50.0), ("map_dir", "maps"), ("max_decisions", 99)):
        other = results(tmp_path / f"{field}.json", [("fael", None, "maze", 1, 100.0, True)], **{field: value})
        with pytest.raises(SystemExit, match="another protocol"):
            paired.load([a, other])
    clash = results(tmp_path / "clash.json", [("fael", None, "maze", 0, 120.0, True)])
    with pytest.raises(SystemExit, match=r"fael on \('maze', 0\) has two different results \(100.0 and 120.0 m\)"):
        paired.load([a, clash])
    with pytest.raises(SystemExit, match=r"not a recorded level \(0.05, 0.1, 0.15, .*, 0.95\)"):
        paired.level_index(0.33)
    assert paired.level_index(0.05) == 0 and paired.level_index(0.95) == 18
    with pytest.raises(SystemExit, match=r"^error: these results hold no distance_at_coverage"):
        paired.episode_value(dict(distance_m=1.0, completed=True), (0.5, 0.75))


def test_paired_keeps_scenes_apart_a_tie_is_no_win_and_one_pair_has_no_error_bar(tmp_path):
    eps = [("fael", None, "maze", 0, 100.0, True), ("fael", None, "maze", 1, 150.0, True),
           ("fael", None, "pillars", 0, 300.0, False), ("fael", None, "pillars", 1, 310.0, True),
           ("fael", None, "warehouse", 0, 50.0, True),
           ("policy", "p.pt", "maze", 0, 100.0, True), ("policy", "p.pt", "maze", 1, 140.0, True),
           ("policy", "p.pt", "pillars", 0, 280.0, True), ("policy", "p.pt", "pillars", 1, 330.0, True),
           ("policy", "p.pt", "warehouse", 0, 55.0, True),
           ("policy", "q.pt", "pillars", 0, 200.0, True), ("policy", "q.pt", "maze", 5, 150.0, True),
           ("policy", "q.pt", "warehouse", 0, 45.0, True)]
    out = paired.compare(paired.load([results(tmp_path / "r.json", eps)]), "fael")
    p = out["p.pt"]
    assert sorted(p) == ["maze", "pillars", "warehouse"]
    assert p["maze"]["pairs"] == 2 and p["maze"]["wins"] == 1 and p["maze"]["seeds"] == [0, 1]  # the tie: no win
    assert p["pillars"]["pairs"] == 1 and p["pillars"]["left_out"] == 1 and p["pillars"]["diff_m"] == 20.0
    assert p["pillars"]["diff_se_m"] is None and p["warehouse"]["diff_se_m"] is None
    # q.pt: no pair in maze (FAEL-like has no seed 5) nor in pillars (FAEL-like did not complete seed 0): the scenes
    # after them still count
    assert sorted(out["q.pt"]) == ["warehouse"] and out["q.pt"]["warehouse"]["diff_m"] == -5.0
    assert paired.method_key(dict(method="fael", checkpoint="x.pt")) == "fael"  # a planner's row ignores the field
    assert paired.method_key(dict(method="policy", checkpoint=None)) == "policy"


def test_paired_prints_one_row_per_method_and_scene_and_writes_what_it_compared(tmp_path, capsys):
    import json

    a = results(tmp_path / "a.json", [("fael", None, "maze", 0, 100.0, True), ("fael", None, "maze", 1, 200.0, True),
                                      ("fael", None, "maze", 2, 300.0, False),
                                      ("policy", "x/p.pt", "maze", 0, 90.0, True),
                                      ("policy", "x/p.pt", "maze", 1, 230.0, True),
                                      ("policy", "x/p.pt", "maze", 2, 100.0, True)])
    out = tmp_path / "o" / "paired.json"
    paired.main(paired.Args(results=[a], out=str(out)))
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("distance, paired against fael (same scene and seed")
    assert lines[1].split() == ["method", "scene", "pairs", "mean", "m", "ref", "m", "diff", "m", "+-", "SE", "diff",
                                "%", "wins"]
    # differences -10 and +30: mean +10, SE 20; means 160 and 150: +6.7 %
    assert lines[2].split() == ["p.pt", "maze", "2", "160.0", "150.0", "+10.0", "20.0", "+6.7", "1", "(1", "left",
                                "out:", "0", "of", "this", "method's", "and", "1", "of", "the", "reference's", "did",
                                "not", "complete)"]
    assert lines[3] == f"wrote {out}"
    saved = json.loads(out.read_text())
    assert saved["reference"] == "fael" and saved["results"] == [a] and saved["between"] is None
    assert saved["methods"]["p.pt"]["maze"]["pairs"] == 2
    paired.main(paired.Args(results=[results(tmp_path / "b.json", [("fael", None, "maze", 0, 100.0, True),
                                                                    ("policy", "p.pt", "maze", 0, 90.0, True)])],
                            out=str(tmp_path / "b_out.json")))
    row = capsys.readouterr().out.splitlines()[2].split()
    assert row[5:7] == ["-10.0", "-"] and row[-1] == "1"  # one pair: no standard error; none left out
    assert '\n  "reference": "fael"' in out.read_text()  # indented for reading


def test_paired_between_is_named_in_the_header_and_the_file_and_an_empty_range_is_refused(tmp_path, capsys,
                                                                                           monkeypatch):
    import json

    ramp = [float(5 * k) for k in range(1, 20)]
    recs = [dict(method=m, checkpoint="p.pt" if m == "policy" else None, scene="maze", seed=0, distance_m=99.0,
                 completed=True, distance_at_coverage=ramp) for m in ("fael", "policy")]
    path = tmp_path / "r.json"
    path.write_text(json.dumps(dict(meta=dict(args=PROTOCOL), episodes=recs)))
    monkeypatch.chdir(tmp_path)
    paired.main(paired.Args(results=[str(path)], between=(0.5, 0.75), out="here.json"))  # no folder: the cwd
    assert capsys.readouterr().out.startswith("distance from 50% to 75% coverage, paired against fael")
    assert json.loads((tmp_path / "here.json").read_text())["between"] == [0.5, 0.75]
    assert sorted(os.listdir(tmp_path)) == ["here.json", "r.json"]
    for lo, hi in ((0.8, 0.8), (0.95, 0.8)):
        with pytest.raises(SystemExit, match=rf"--between takes LO HI with LO < HI, got {lo} {hi}"):
            paired.main(paired.Args(results=[str(path)], between=(lo, hi), out="x.json"))


@pytest.mark.slow  # benchmarks/agreement.py end to end
def test_agreement_labels_the_policys_decisions_and_runs_fael_with_and_without_its_route(tmp_path):
    out = tmp_path / "agreement.json"
    p = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "agreement.py"), "--checkpoint",
                        os.path.join(ROOT, "checkpoints", "proposed_imitate.pt"), "--scenes", "maze", "--trials", "2",
                        "--map-side-m", "24", "--workers", "2", "--out", str(out)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    s = json.loads(out.read_text())["scenes"]["maze"]
    assert s["decisions"] > 10 and 0 <= s["agreement"] <= 1 and 0 < s["fael_goal_is_argmax"] <= 1
    # the split is consistent: overall agreement is the argmax-weighted mix of the two parts
    parts = [(s["fael_goal_is_argmax"], s["agreement_where_argmax"]), (1 - s["fael_goal_is_argmax"],
                                                                        s["agreement_where_route"])]
    assert s["agreement"] == pytest.approx(sum(w * a for w, a in parts if a is not None))
    for kind in ("policy", "fael", "fael_no_route"):
        assert len(s[kind]["per_seed"]) == 2 and s[kind]["mean_m"] > 0
    assert "maze" in p.stdout and "agree" in p.stdout
