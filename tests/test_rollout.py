"""FAEL-like improved by rollouts (``explore_env.planners.rollout``), against FAEL-like itself run beside it: with no
alternative it is FAEL-like to the metre; with alternatives it is never longer from the same start (one step of
policy iteration); and every option runs as it was simulated, so the winning rollouts' metres never grow and the
episode ends on the last one's."""

import gymnasium as gym
import numpy as np
import pytest

import explore_env  # noqa: F401
from explore_env.episode import run_episode
from explore_env.planners.classical import FAEL
from explore_env.planners.rollout import RolloutFAEL

CASES = [("pillars", 24.0, 0), ("pillars", 24.0, 1), ("maze", 24.0, 2), ("partitions", 24.0, 3)]


def make_env(scene, side, res_m=0.4):
    return gym.make("explore_env/HetGraphExplore-v0", scene=scene, map_side_m=side, res_m=res_m, decision_hz=2)


@pytest.mark.parametrize("scene,side,seed", CASES[:2])
def test_without_alternatives_it_is_fael_to_the_metre(scene, side, seed):
    env = make_env(scene, side)
    f = run_episode(env, FAEL(), seed, keep_trajectory=True)
    p = RolloutFAEL(alternatives=0)
    r = run_episode(env, p, seed, keep_trajectory=True)
    assert r["distance_m"] == f["distance_m"] and r["decisions"] == f["decisions"]
    np.testing.assert_array_equal(r["trajectory"], f["trajectory"])
    assert p.rollouts == 0 and p.evaluations >= f["decisions"] // p.hold


@pytest.mark.parametrize("scene,side,seed", CASES)
def test_never_longer_than_fael_and_every_option_runs_as_simulated(scene, side, seed):
    env = make_env(scene, side)
    f = run_episode(env, FAEL(), seed)
    p = RolloutFAEL()
    r = run_episode(env, p, seed)
    assert f["completed"] and r["completed"]
    assert r["distance_m"] <= f["distance_m"] + 1e-9
    assert p.rollouts >= len(p.best) > 0
    metres = [m for done, m in p.best]
    assert all(done for done, _ in p.best)
    # the first evaluation's "follow FAEL-like" rollout is FAEL-like's episode: its winner is no longer
    assert metres[0] <= f["distance_m"] + 1e-9
    assert all(b <= a + 1e-9 for a, b in zip(metres[:-1], metres[1:]))
    assert r["distance_m"] == pytest.approx(metres[-1], abs=1e-9)


def test_it_changes_fael_somewhere_and_gains_there():
    """On these small maps the rollouts find a shorter episode on at least one (a planner that always kept
    FAEL-like's choice would pass the test above)."""
    gains = []
    for scene, side, seed in CASES:
        env = make_env(scene, side)
        f = run_episode(env, FAEL(), seed)
        p = RolloutFAEL()
        r = run_episode(env, p, seed)
        gains.append((f["distance_m"] - r["distance_m"], p.changed))
    assert any(g > 0.5 and c > 0 for g, c in gains)
    assert all(c > 0 for g, c in gains if g > 1e-9)


def test_options_are_fael_first_then_distinct_viewpoints_away_from_the_robot():
    env = make_env("pillars", 24.0)
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    p = RolloutFAEL(alternatives=3)
    p.reset(u)
    opts = p.options(u, obs)
    assert opts[0] == ("fael", None) and 1 < len(opts) <= 4
    own = u.graph.pos[FAEL()(u, obs)]
    here = np.asarray(u.pos)
    seen = [own]
    valid = u.graph.pos[np.flatnonzero(obs["action_mask"][: u.graph.n])]
    for kind, xy in opts[1:]:
        assert kind == "goal"
        assert np.min(np.linalg.norm(valid - xy, axis=1)) < 1e-6  # a viewpoint the robot may choose now
        assert np.hypot(*(xy - here)) > p.reach_m
        assert min(np.hypot(*(xy - s)) for s in seen) > p.match_m
        seen.append(xy)
    # asking for the options leaves FAEL-like's state as it was
    assert p.fael._goal_xy is None and not p.fael._states


def expected_choice(results, margin):
    """The rule, written out: an alternative's completed metres count ``margin`` longer; completed before cut;
    ties to the earlier option."""
    keys = [(not done, m + (margin if i else 0.0)) for i, (done, m) in enumerate(results)]
    return min(range(len(keys)), key=lambda i: (keys[i], i))


@pytest.mark.parametrize("scene,seed", [("pillars", 0), ("pillars", 1), ("maze", 2)])
def test_a_margin_keeps_fael_unless_an_alternative_wins_by_more(scene, seed):
    """At states along FAEL-like's own episode, each option played out unbounded, by hand; the planner's choice
    under each margin is the rule's over those outcomes (its bounded rollouts stop only options that lose)."""
    env = make_env(scene, 24.0)
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    f = FAEL()
    f.reset(u)
    chosen = {m: [] for m in (0.0, 2.0, 3.5, 1e9)}
    for n in range(50):
        if n % 10 == 0:
            ref = RolloutFAEL()
            ref.reset(u)
            opts = ref.options(u, obs)
            results = [ref._play(o, u, obs) for o in opts]
            for margin, got in chosen.items():
                p = RolloutFAEL(margin_m=margin)
                p.reset(u)
                o = p._evaluate(u, obs)
                k = expected_choice(results, margin)
                assert o[0] == opts[k][0] and np.array_equal(o[1], opts[k][1]), (n, margin, results)
                assert p.best == [results[k]] and p.changed == int(k != 0)
                got.append(k)
        obs, _, term, trunc, _ = env.step(int(f(u, obs)))
        if term or trunc:
            break
    assert any(chosen[0.0]) and not any(chosen[1e9])  # the states include a change, and a huge margin keeps none
    assert sum(map(bool, chosen[3.5])) <= sum(map(bool, chosen[2.0])) <= sum(map(bool, chosen[0.0]))


def test_with_a_huge_margin_it_is_fael_to_the_metre():
    env = make_env("pillars", 24.0)
    f = run_episode(env, FAEL(), 1, keep_trajectory=True)
    p = RolloutFAEL(margin_m=1e9)
    r = run_episode(env, p, 1, keep_trajectory=True)
    np.testing.assert_array_equal(r["trajectory"], f["trajectory"])
    assert p.rollouts > 0 and p.changed == 0


@pytest.mark.parametrize("kw", [dict(hold=0), dict(alternatives=-1), dict(margin_m=-1.0), dict(margin_m=float("nan"))])
def test_bad_settings_are_refused(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        RolloutFAEL(**kw)


def test_table1_offers_it_as_a_reference_row():
    from benchmarks import table1

    assert "fael_rollout" in table1.TABLE_METHODS
    rec = table1.run_task(dict(method="fael_rollout", scene="pillars", trial=0, seed=0, fig_trial=-1,
                               map_side_m=20.0, res_m=0.4, sensor_range_m=None, decision_hz=2.0,
                               coverage_goal=0.95, max_decisions=None, map_path=None))
    assert rec["method"] == "fael_rollout" and rec["completed"] and rec["label"].startswith("FAEL-like with rollouts")


def test_as_a_teacher_it_labels_one_decision_in_every_from_the_learners_state():
    env = gym.make("explore_env/HetGraphExplore-v0", scene="pillars", map_side_m=24, res_m=0.4, decision_hz=2,
                   teacher="rollout")
    u = env.unwrapped
    assert u.teacher.every == 8
    obs, info = env.reset(seed=4)
    rng = np.random.default_rng(0)
    labelled = []
    for n in range(20):
        a = info["teacher_action"]
        if n % 8:
            assert a == -1
        else:
            labelled.append(n)
            assert obs["action_mask"][a] == 1
            ref = RolloutFAEL()  # a fresh planner at this state takes the same first action
            ref.reset(u)
            assert ref(u, obs) == a
        obs, _, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(obs["action_mask"]))))
        if term or trunc:
            break
    assert labelled[:2] == [0, 8] and u.teacher.labels == len(labelled)


def test_a_teacher_object_is_taken_as_it_is_and_a_wrong_one_is_refused():
    from explore_env.planners.rollout import RolloutTeacher

    t = RolloutTeacher(every=3)
    env = gym.make("explore_env/HetGraphExplore-v0", scene="maze", map_side_m=20, res_m=0.4, teacher=t)
    assert env.unwrapped.teacher is t
    with pytest.raises(ValueError, match="teacher object"):
        gym.make("explore_env/HetGraphExplore-v0", scene="maze", map_side_m=20, teacher=3.5)
    with pytest.raises(ValueError, match="every must be at least 1"):
        RolloutTeacher(every=0)


@pytest.mark.parametrize("phase", ["episode", "run"])
def test_in_a_vector_env_phase_run_labels_every_env_at_the_same_steps(phase):
    """Two envs whose episodes are cut at different lengths (5 and 7 decisions), labelling one decision in three: with
    phase "run" both label at vector steps 0, 3, 6, ... across their resets; with "episode" each restarts its count
    at its own episode's first decision, so they drift apart. (gymnasium 1.x: the step after an episode's last one
    resets that env, and the reset's observation is the next episode's first decision.)"""
    from explore_env.planners.rollout import RolloutTeacher

    def make(cut):
        return lambda: gym.make("explore_env/HetGraphExplore-v0", scene="pillars", map_side_m=32, res_m=0.4,
                                max_decisions=cut, teacher=RolloutTeacher(every=3, phase=phase, hold=2))

    envs = gym.vector.SyncVectorEnv([make(5), make(7)])
    obs, info = envs.reset(seed=[1, 2])
    rng = np.random.default_rng(0)
    labelled, first = [], []  # per step: which envs labelled; which envs were at their episode's first decision
    ended, starts = np.zeros(2, bool), np.ones(2, bool)
    for _ in range(16):
        labelled.append(info["teacher_action"] >= 0)
        first.append(starts.copy())
        acts = [int(rng.choice(np.flatnonzero(m))) for m in obs["action_mask"]]
        obs, _, term, trunc, info = envs.step(acts)
        starts, ended = ended, term | trunc
    labelled, first = np.array(labelled), np.array(first)
    assert first[1:, 0].sum() >= 2 and first[1:, 1].sum() >= 1  # both reset, at different steps
    assert (first[1:, 0] != first[1:, 1]).any()
    steps = np.arange(len(labelled))
    if phase == "run":
        np.testing.assert_array_equal(labelled, np.stack([steps % 3 == 0] * 2, axis=1))
    else:
        assert labelled[first].all()  # each episode's first decision is labelled
        assert (labelled[:, 0] != labelled[:, 1]).any()  # and the two envs fall out of step
    envs.close()


def test_a_phase_is_checked_by_name():
    from explore_env.planners.rollout import RolloutTeacher

    with pytest.raises(ValueError, match="phase must be one of 'episode', 'run', got 'step'"):
        RolloutTeacher(phase="step")


def test_teacher_every_is_checked_by_name():
    from tests.test_teacher import args

    with pytest.raises(ValueError, match="--teacher-every must be at least 1, got 0"):
        args(teacher_every=0)
    with pytest.raises(ValueError, match="--teacher-margin-m must be 0 or more metres, got -2.0"):
        args(teacher_margin_m=-2.0)


@pytest.mark.slow
def test_a_run_with_the_rollout_teacher_imitates_its_labels(tmp_path):
    from tests.test_ppo_e2e import TINY, only_run_dir, run, scalars

    proc = run(TINY + ["--exp-name", "t5", "--total-timesteps", "128", "--teacher-coef", "1.0", "--teacher",
                       "rollout", "--teacher-every", "2"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = scalars(only_run_dir(tmp_path, "t5"))
    assert len(s["losses/teacher_ce"]) >= 1 and all(0 < v < 10 for v in s["losses/teacher_ce"])
