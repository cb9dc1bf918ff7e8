"""Table I's derived columns (benchmarks/table1.py's summarise, _progress, markdown, markdown_progress,
relabel_shared_labels) recomputed by hand from raw episode records, with Python's `statistics` module as the
reference: a column other than distance averaged the wrong way, a std with the wrong ddof, a velocity taken per
trial, an oracle ratio without its trial's own oracle, a median that skips a trial that never reached a level,
or a bold mark on the wrong cell each fails here. Fast: no episode is run."""

import math
import statistics

import numpy as np
import pytest

from benchmarks import table1
from explore_env.episode import COVERAGE_LEVELS


def ramp(scale, never_after=None):
    """distance_at_coverage: `scale` m per 5 % of coverage; None from level index `never_after` on."""
    d = [scale * (k + 1) for k in range(len(COVERAGE_LEVELS))]
    if never_after is not None:
        d[never_after:] = [None] * (len(d) - never_after)
    return d


def ep(label, scene, trial, dist, time_s, runtime, cov, done, switches, decisions, scale, never_after=None):
    return dict(label=label, scene=scene, trial=trial, distance_m=dist, exploration_time_s=time_s,
                runtime_s=runtime, coverage=cov, completed=done, goal_switches=switches, decisions=decisions,
                distance_at_coverage=ramp(scale, never_after))


MAPS = [dict(scene="maze", trial=0, area_m2=100.0, complexity=0.5, oracle_length_m=50.0, oracle_lower_time_s=25.0,
             oracle_coverage=0.97),
        dict(scene="maze", trial=1, area_m2=140.0, complexity=0.7, oracle_length_m=80.0, oracle_lower_time_s=41.0,
             oracle_coverage=0.99),
        dict(scene="maze", trial=2, area_m2=120.0, complexity=0.9, oracle_length_m=60.0, oracle_lower_time_s=30.0,
             oracle_coverage=0.96)]
# trials out of order, to catch a summary that pairs by position instead of by trial
EPISODES = [ep("A", "maze", 2, 90.0, 60.0, 0.02, 0.96, True, 3, 30, 4.0),
            ep("A", "maze", 0, 100.0, 50.0, 0.01, 0.95, True, 5, 20, 5.0),
            ep("A", "maze", 1, 200.0, 120.0, 0.03, 0.91, False, 0, 40, 10.0, never_after=18),
            ep("B", "maze", 0, 70.0, 40.0, 0.5, 0.97, True, 1, 10, 3.0),
            ep("B", "maze", 1, 160.0, 70.0, 0.7, 0.95, True, 2, 50, 8.0),
            ep("B", "maze", 2, 75.0, 44.0, 0.6, 0.95, True, 4, 25, 3.5)]


@pytest.fixture()
def summary():
    return table1.summarise(EPISODES, MAPS, ["A", "B", "absent"])


def hand_row(label):
    eps = [e for e in EPISODES if e["label"] == label]
    oracle = {m["trial"]: m["oracle_length_m"] for m in MAPS}
    d = [e["distance_m"] for e in eps]
    t = [e["exploration_time_s"] for e in eps]
    return dict(runtime_s=statistics.fmean(e["runtime_s"] for e in eps), time_avg=statistics.fmean(t),
                time_std=statistics.stdev(t), dist_avg=statistics.fmean(d), dist_std=statistics.stdev(d),
                velocity=statistics.fmean(d) / statistics.fmean(t),
                ratio=statistics.fmean(e["distance_m"] / oracle[e["trial"]] for e in eps),
                completed=sum(1 for e in eps if e["completed"]), n=len(eps),
                coverage=statistics.fmean(e["coverage"] for e in eps),
                switches_per_100=statistics.fmean(100 * e["goal_switches"] / e["decisions"] for e in eps))


@pytest.mark.parametrize("label", ["A", "B"])
def test_every_column_is_its_hand_computed_value(summary, label):
    row, want = summary["maze"]["rows"][label], hand_row(label)
    for key, v in want.items():
        assert row[key] == pytest.approx(v, rel=1e-12), key


def test_scene_columns_and_the_rows_present(summary):
    s = summary["maze"]
    assert list(s["rows"]) == ["A", "B", "Oracle"]  # the order asked for, a label without episodes left out
    assert s["area_m2"] == pytest.approx(120.0) and s["complexity"] == pytest.approx(0.7)


def test_the_oracle_row_from_the_maps(summary):
    o = summary["maze"]["rows"]["Oracle"]
    assert o["dist_avg"] == pytest.approx(statistics.fmean([50, 80, 60]))
    assert o["dist_std"] == pytest.approx(statistics.stdev([50, 80, 60]))
    assert o["time_avg"] == pytest.approx(statistics.fmean([25, 41, 30]))
    assert o["time_std"] == pytest.approx(statistics.stdev([25, 41, 30]))
    assert o["velocity"] == pytest.approx(statistics.fmean([50, 80, 60]) / statistics.fmean([25, 41, 30]))
    assert o["ratio"] == 1.0 and o["completed"] == 3 and o["n"] == 3 and math.isnan(o["runtime_s"])
    assert o["coverage"] == pytest.approx(statistics.fmean([0.97, 0.99, 0.96]))
    no_oracle = [{k: v for k, v in m.items() if k != "oracle_length_m"} for m in MAPS]
    assert "Oracle" not in table1.summarise(EPISODES, no_oracle, ["A"])["maze"]["rows"]


def test_a_ratio_uses_only_trials_with_an_oracle_and_is_nan_without_one():
    maps = [dict(m) for m in MAPS]
    maps[1]["oracle_length_m"] = 0.0  # no tour: trial 1 left out of the ratio
    row = table1.summarise(EPISODES, maps, ["A"])["maze"]["rows"]["A"]
    assert row["ratio"] == pytest.approx(statistics.fmean([100 / 50, 90 / 60]))
    for m in maps:
        m["oracle_length_m"] = 0.0
    assert math.isnan(table1.summarise(EPISODES, maps, ["A"])["maze"]["rows"]["A"]["ratio"])


def test_one_trial_has_a_zero_std_and_no_time_a_nan_velocity():
    one = [dict(EPISODES[1])]
    row = table1.summarise(one, MAPS[:1], ["A"])["maze"]["rows"]["A"]
    assert row["dist_std"] == 0.0 and row["time_std"] == 0.0 and row["n"] == 1
    zero = [dict(EPISODES[1], exploration_time_s=0.0)]
    assert math.isnan(table1.summarise(zero, MAPS[:1], ["A"])["maze"]["rows"]["A"]["velocity"])


def test_distance_at_coverage_is_the_median_over_trials_and_none_where_one_never_reached_it(summary):
    for label in ("A", "B"):
        eps = [e for e in EPISODES if e["label"] == label]
        got = summary["maze"]["rows"][label]["distance_at_coverage"]
        assert len(got) == len(COVERAGE_LEVELS)
        for q in range(len(COVERAGE_LEVELS)):
            vals = [e["distance_at_coverage"][q] for e in eps]
            if None in vals:
                assert got[q] is None, (label, q)
            else:
                assert got[q] == pytest.approx(statistics.median(vals)), (label, q)
    assert summary["maze"]["rows"]["A"]["distance_at_coverage"][17] is not None  # 90 %: every trial reached it
    assert summary["maze"]["rows"]["A"]["distance_at_coverage"][18] is None  # 95 %: trial 1 never did


def test_zero_decisions_count_as_one_in_the_switch_rate():
    e = [dict(EPISODES[1], goal_switches=0, decisions=0), dict(EPISODES[0], goal_switches=2, decisions=1)]
    got = table1._progress(e)
    assert got["switches_per_100"] == pytest.approx(statistics.fmean([0.0, 200.0]))
    assert table1._progress([dict(EPISODES[1], distance_at_coverage=None)]) == {}


def md_rows(md):
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in md.splitlines()[2:]]
    return {r[1]: r for r in rows}


def test_markdown_prints_each_column_and_bolds_the_best_non_oracle_value(summary):
    md = table1.markdown(summary)
    head = md.splitlines()[0]
    assert head.count("|") == 11  # scene, method and the 8 columns
    rows = md_rows(md)
    a, b, o = rows["A"], rows["B"], rows["Oracle"]
    ha, hb = hand_row("A"), hand_row("B")
    assert a[0].startswith("Maze 120 m²") and b[0] == "" and o[0] == ""
    assert a[2] == f"**{ha['runtime_s']:.3f}**" and b[2] == f"{hb['runtime_s']:.3f}"  # A decides faster
    assert b[5] == f"**{hb['dist_avg']:.1f}**" and a[5] == f"{ha['dist_avg']:.1f}"  # B drives less
    assert b[8] == f"**{hb['ratio']:.2f}**" and o[8] == "1.00"  # the oracle is never bold
    assert b[7] == f"{hb['velocity']:.3f}" and a[7] == f"{ha['velocity']:.3f}"  # velocity: no best
    assert a[9] == "2/3" and b[9] == "3/3" and o[9] == "3/3"
    assert o[2] == "–"  # the oracle's runtime: none


def test_a_single_method_gets_no_bold_and_a_single_trial_no_bold_std():
    one = table1.summarise([e for e in EPISODES if e["label"] == "A"], MAPS, ["A"])
    assert "**" not in table1.markdown(one)
    two = table1.summarise([EPISODES[1], EPISODES[3]], MAPS[:1], ["A", "B"])
    rows = md_rows(table1.markdown(two))
    assert rows["A"][4] == "0.0" and rows["B"][4] == "0.0" and rows["A"][6] == "0.0"  # n = 1: no std is best
    assert rows["B"][5] == "**70.0**"


def test_the_diagnostics_table_prints_the_medians_at_five_levels_and_the_switch_rate(summary):
    rows = md_rows(table1.markdown_progress(summary))
    assert set(rows) == {"A", "B"}  # the oracle has no diagnostics row
    for label in ("A", "B"):
        d = summary["maze"]["rows"][label]["distance_at_coverage"]
        want = ["–" if d[COVERAGE_LEVELS.index(v)] is None else f"{d[COVERAGE_LEVELS.index(v)]:.0f}"
                for v in (0.25, 0.5, 0.75, 0.9, 0.95)]
        assert rows[label][2:7] == want
        assert rows[label][7] == f"{hand_row(label)['switches_per_100']:.1f}"
    assert rows["A"][6] == "–" and rows["B"][6] == f"{statistics.median([3.0 * 19, 8.0 * 19, 3.5 * 19]):.0f}"
    assert rows["A"][0] == "Maze" and rows["B"][0] == ""


def test_shared_labels_get_their_file_names_or_their_paths():
    recs = [dict(label="Proposed", checkpoint="a/x.pt"), dict(label="Proposed", checkpoint="b/y.pt"),
            dict(label="FAEL-like", checkpoint=None), dict(label="Other", checkpoint="c/z.pt")]
    table1.relabel_shared_labels(recs)
    assert [r["label"] for r in recs] == ["Proposed (x.pt)", "Proposed (y.pt)", "FAEL-like", "Other"]
    same = [dict(label="Proposed", checkpoint="a/x.pt"), dict(label="Proposed", checkpoint="b/x.pt"),
            dict(label="Proposed", checkpoint="a/x.pt")]
    table1.relabel_shared_labels(same)
    assert [r["label"] for r in same] == ["Proposed (a/x.pt)", "Proposed (b/x.pt)", "Proposed (a/x.pt)"]


def test_stats_is_the_mean_and_the_sample_std():
    xs = [3.0, 7.0, 8.0, 1.5]
    m, s = table1._stats(xs)
    assert m == pytest.approx(statistics.fmean(xs)) and s == pytest.approx(statistics.stdev(xs))
    assert table1._stats([4.0]) == (4.0, 0.0)
    assert isinstance(table1._stats(np.array([1, 2]))[1], float)


def test_both_tables_headers_and_a_whole_row_as_printed(summary):
    md = table1.markdown(summary).splitlines()
    assert md[0] == ("| Scene & Expl. Area & Complexity | Method | Runtime (s) | Expl. time avg (s) | Expl. time std | "
                     "Distance avg (m) | Distance std | Velocity (m/s) | Distance / oracle | Completed |")
    assert md[1] == "|---|---|" + "---|" * 8
    h = hand_row("A")
    cells = [f"{h['runtime_s']:.3f}", f"{h['time_avg']:.1f}", f"{h['time_std']:.1f}", f"{h['dist_avg']:.1f}",
             f"{h['dist_std']:.1f}", f"{h['velocity']:.3f}", f"{h['ratio']:.2f}", "2/3"]
    bold = {"runtime_s": 0}  # A is best on runtime only (B on times and distances)
    cells = [f"**{c}**" if i in bold.values() else c for i, c in enumerate(cells)]
    assert md[2] == "| Maze 120 m² 0.700 | A | " + " | ".join(cells) + " |"
    prog = table1.markdown_progress(summary).splitlines()
    assert prog[0] == ("| Scene | Method | Distance to 25% (m) | Distance to 50% (m) | Distance to 75% (m) | "
                       "Distance to 90% (m) | Distance to 95% (m) | Goal switches / 100 |")
    assert prog[1] == "|---|---|" + "---|" * 6


def test_two_trials_take_the_sample_std_and_a_bold_std_and_an_empty_label_does_not_end_the_rows():
    assert table1._stats([1.0, 3.0]) == (2.0, pytest.approx(math.sqrt(2.0)))
    eps = [EPISODES[1], EPISODES[2], EPISODES[3], EPISODES[4]]  # A and B on trials 0 and 1
    s = table1.summarise(eps, MAPS[:2], ["absent", "A", "B"])
    assert list(s["maze"]["rows"]) == ["A", "B", "Oracle"]
    rows = md_rows(table1.markdown(s))
    a_std = statistics.stdev([50.0, 120.0])
    b_std = statistics.stdev([40.0, 70.0])
    assert rows["B"][4] == f"**{b_std:.1f}**" and rows["A"][4] == f"{a_std:.1f}"  # two trials: a std can be best


def test_velocity_under_a_second_and_ratios_of_short_or_missing_tours():
    short = [dict(EPISODES[1], exploration_time_s=0.5, distance_m=0.4)]
    maps = [dict(MAPS[0], oracle_length_m=0.5, oracle_lower_time_s=0.25)]
    row = table1.summarise(short, maps, ["A"])["maze"]["rows"]
    assert row["A"]["velocity"] == pytest.approx(0.8) and row["A"]["ratio"] == pytest.approx(0.8)
    assert row["Oracle"]["velocity"] == pytest.approx(2.0)
    zero = [dict(MAPS[0], oracle_lower_time_s=0.0)]
    assert math.isnan(table1.summarise(short, zero, ["A"])["maze"]["rows"]["Oracle"]["velocity"])
    orphan = [dict(EPISODES[1]), dict(EPISODES[0], trial=7)]  # trial 7 has no map record: no ratio from it
    row = table1.summarise(orphan, MAPS, ["A"])["maze"]["rows"]["A"]
    assert row["ratio"] == pytest.approx(100 / 50)


def test_the_oracle_row_is_never_bold_and_a_column_without_any_finite_value_prints_dashes():
    # the oracle's tours have B's distances (mean 101.7 m): the same printed value, and only B's cell is bold
    maps = [dict(m, oracle_length_m=v) for m, v in zip(MAPS, (70.0, 160.0, 75.0))]
    s = table1.summarise(EPISODES, maps, ["A", "B"])
    rows = md_rows(table1.markdown(s))
    assert rows["Oracle"][5] == rows["B"][5].strip("*") and rows["B"][5].startswith("**")
    assert "**" not in "".join(rows["Oracle"])
    no_oracle = [{k: v for k, v in m.items() if not k.startswith("oracle")} for m in MAPS]
    rows = md_rows(table1.markdown(table1.summarise(EPISODES, no_oracle, ["A", "B"])))
    assert rows["A"][8] == rows["B"][8] == "–"  # no tour: no ratio, and no best among none
