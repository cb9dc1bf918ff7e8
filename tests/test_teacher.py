"""Issue 26's teacher that knows the map (the DAgger term of ppo_hetgraph.py) against plain references, and the
checkpoints of the arms that lost their screens and were removed (they still act; their results stay in
docs/training/issue26)."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

import explore_env  # noqa: F401  (registers the env)
import ppo_hetgraph as ph
from explore_env.training.run import check_run_args


def args(**kw):
    a = ph.Args(**kw)
    check_run_args(a, 1, len(ph.CURRICULUM))
    return a


# --------------------------------------------------------------------------- checkpoints of the removed arms

def test_a_checkpoint_of_the_removed_map_reading_critic_acts_with_its_own_actor(tmp_path):
    """Arm 2's checkpoints (docs/training/issue26/checkpoints) hold an extra critic input the actor never read: they
    load, with every actor weight as saved; resuming such a run, or a shaped one, is refused by name."""
    from dataclasses import asdict

    from explore_env.training.checkpoint import CheckpointError
    from explore_env.training.resume import check_resumable, save_policy

    torch.manual_seed(3)
    agent = ph.Agent(ph.Args())
    d = ph.Args().embed_dim
    weights = {**agent.state_dict(), "critic_map.weight": torch.randn(d, 2), "critic_map.bias": torch.randn(d)}
    saved = {**asdict(ph.Args()), "critic_inputs": "map"}

    class Holder(torch.nn.Module):  # save_policy stores whatever state_dict() gives
        def state_dict(self):
            return weights

    save_policy(str(tmp_path / "a2.pt"), Holder(), saved)
    loaded, largs = ph.load_policy(str(tmp_path / "a2.pt"))
    for k, v in agent.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[k], v, rtol=0, atol=0)
    assert not any(k.startswith("critic_map") for k in loaded.state_dict())
    with pytest.raises(CheckpointError, match="--critic-inputs map, which this version removed"):
        check_resumable(saved)
    with pytest.raises(CheckpointError, match="--shaping-coef 0.001"):
        check_resumable({**asdict(ph.Args()), "shaping_coef": 1e-3})
    with pytest.raises(CheckpointError, match="--lr-schedule stage"):
        check_resumable({**asdict(ph.Args()), "lr_schedule": "stage", "stage_shares": [0.25, 0.125, 0.125, 0.5]})
    with pytest.raises(CheckpointError, match="--stage-ent-coefs"):
        check_resumable({**asdict(ph.Args()), "stage_ent_coefs": [0.01, 0.01, 0.01, 0.0]})
    check_resumable(asdict(ph.Args()))  # a run without them resumes
    # and their settings load as the fields they were (dropped: this version has no such field)
    stage_run = {**asdict(ph.Args()), "lr_schedule": "stage", "stage_shares": [0.25, 0.125, 0.125, 0.5],
                 "stage_ent_coefs": [0.01, 0.01, 0.01, 0.0]}
    save_policy(str(tmp_path / "a05.pt"), agent, stage_run)
    assert ph.load_policy(str(tmp_path / "a05.pt"))[1] == ph.load_policy(str(tmp_path / "a2.pt"))[1]


# --------------------------------------------------------------------------- arm 4: the teacher that knows the map

def test_teacher_loss_is_the_cross_entropy_to_the_labels_that_exist():
    logp = torch.log(torch.tensor([[0.5, 0.25, 0.25], [0.1, 0.6, 0.3], [0.2, 0.2, 0.6]]))
    ce, agree = ph.teacher_loss(logp, torch.tensor([0, 2, -1]))  # the third decision has no label
    assert ce.item() == pytest.approx(-(math.log(0.5) + math.log(0.3)) / 2)
    assert agree.item() == pytest.approx(0.5)  # row 0's greedy choice is its label, row 1's (node 1) is not
    ce, agree = ph.teacher_loss(logp, torch.tensor([-1, -1, -1]))
    assert ce.item() == 0.0 and agree.item() == 0.0


def test_the_top_k_teacher_loss_counts_only_labels_the_policy_already_ranks_among_its_k_likeliest():
    logp = torch.log(torch.tensor([[0.5, 0.25, 0.25], [0.1, 0.6, 0.3], [0.2, 0.2, 0.6], [0.7, 0.2, 0.1]]))
    labels = torch.tensor([2, 0, 1, 0])  # ranks by hand: 1 (a tie with node 1, in the label's favour), 2, 1, 0
    ce, agree = ph.teacher_loss(logp, labels, topk=2)
    assert ce.item() == pytest.approx(-(math.log(0.25) + math.log(0.2) + math.log(0.7)) / 3)  # row 1's rank is 2
    assert agree.item() == pytest.approx(0.25)  # over every label: only row 3's greedy choice is its label
    ce, _ = ph.teacher_loss(logp, labels, topk=1)
    assert ce.item() == pytest.approx(-math.log(0.7))
    ce, _ = ph.teacher_loss(logp, labels, topk=3)  # every label: the plain loss
    assert ce.item() == pytest.approx(ph.teacher_loss(logp, labels)[0].item())
    ce, _ = ph.teacher_loss(logp, torch.tensor([1, 0, 0, 2]), topk=1)  # no label is a top choice
    assert ce.item() == 0.0
    logp.requires_grad_(True)
    ce, _ = ph.teacher_loss(logp, labels, topk=2)
    ce.backward()
    assert logp.grad[1].abs().sum() == 0 and logp.grad[0, 2] < 0  # a dropped label pushes nothing


def test_true_gain_sets_equal_a_scan_over_the_whole_map():
    """The windowed scans against the plain reference: one scan into a map-sized unknown grid, then the target cells
    it saw; points near the map's edges and corners, where the window is cut."""
    from explore_env.planners.oracle import true_gain_sets
    from explore_env.world.lidar import scan
    from explore_env.world.maps import UNKNOWN

    rng = np.random.default_rng(5)
    truth = rng.random((60, 80)) < 0.08
    truth[[0, -1], :] = truth[:, [0, -1]] = True
    target = rng.random(truth.shape) < 0.6
    pts = np.array([[1.0, 1.0], [31.5, 23.0], [15.2, 2.3], [30.0, 11.9], [4.4, 20.0]])  # metres at 0.4 m/cell
    got = true_gain_sets(truth, target, pts, 6.0, 0.4)
    for p, g in zip(pts, got):
        seen = np.full(truth.shape, UNKNOWN, np.int8)
        scan(truth, seen, p, 6.0, 0.4)
        want = np.flatnonzero((seen != UNKNOWN) & target)
        assert np.array_equal(np.sort(g), want)
        assert len(want) > 0


def test_the_teacher_labels_every_decision_with_a_valid_action_and_only_when_asked():
    plain = gym.make("explore_env/HetGraphExplore-v0", scene="maze", map_side_m=20, res_m=0.4)
    _, info = plain.reset(seed=4)
    assert "teacher_action" not in info
    env = gym.make("explore_env/HetGraphExplore-v0", scene="maze", map_side_m=20, res_m=0.4, teacher=True)
    obs, info = env.reset(seed=4)
    for _ in range(200):
        a = info["teacher_action"]
        assert obs["action_mask"][a] == 1
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert info["completed"]  # driven by its own labels, the teacher explores the map to the goal


def test_the_teachers_stops_cover_the_cells_the_episode_still_needs():
    """Reference: the union of the chosen stops' true sets against the cells still needed (or, if short of them,
    no other candidate that would add at least min_new_cells)."""
    from explore_env.planners.oracle import TruthTeacher, true_gain_sets
    from explore_env.world.maps import UNKNOWN

    env = gym.make("explore_env/HetGraphExplore-v0", scene="partitions", map_side_m=30, res_m=0.4).unwrapped
    obs, _ = env.reset(seed=8)
    teacher = TruthTeacher()
    teacher.reset(env)
    for _ in range(3):
        obs, *_ = env.step(teacher(env, obs))
    cand = teacher.candidates(env, obs)
    stops = teacher.stops(env, cand)
    assert len(stops) >= 1 and set(stops) <= set(cand)
    target = (env.belief == UNKNOWN) & env._reach
    need = math.ceil(env.coverage_goal * env._n_reach) - (env._n_reach - int(target.sum()))
    sets = dict(zip(cand, true_gain_sets(env.truth, target, env.graph.pos[cand], env.sensor_range_m, env.res_m)))
    covered = set().union(*(set(sets[s]) for s in stops))
    if len(covered) < need:
        assert all(len(set(sets[c]) - covered) < teacher.min_new_cells for c in cand)
    assert len(covered) > 0


def test_the_fael_teacher_labels_each_decision_with_fael_likes_own_choice_on_the_learners_belief():
    from explore_env.planners.classical import FAEL
    env = gym.make("explore_env/HetGraphExplore-v0", scene="pillars", map_side_m=24, res_m=0.4, teacher="fael")
    obs, info = env.reset(seed=5)
    ref = FAEL()  # a separate instance driven alongside: the label must be its choice, decision by decision
    ref.reset(env.unwrapped)
    rng = np.random.default_rng(0)
    for _ in range(40):
        assert info["teacher_action"] == ref(env.unwrapped, obs)
        valid = np.flatnonzero(obs["action_mask"])
        obs, _, term, trunc, info = env.step(int(rng.choice(valid)))  # the learner, not the teacher, drives
        if term or trunc:
            break
    with pytest.raises(ValueError, match="teacher must be one of"):
        gym.make("explore_env/HetGraphExplore-v0", scene="maze", map_side_m=20, teacher="oracles")


def test_bad_teacher_settings_are_refused_by_name():
    with pytest.raises(ValueError, match="--teacher-coef"):
        args(teacher_coef=-1.0)
    with pytest.raises(ValueError, match="--teacher-topk must be at least 0, got -1"):
        args(teacher_topk=-1)
    with pytest.raises(ValueError, match="--teacher-decay"):
        args(teacher_coef=1.0, teacher_decay=0.0)


@pytest.mark.slow
def test_a_run_with_the_teacher_logs_its_loss_and_its_weight_decays(tmp_path):
    """End to end."""
    import pickle

    from tests.test_ppo_e2e import TINY, only_run_dir, run, scalars

    proc = run(TINY + ["--exp-name", "t4", "--total-timesteps", "128", "--teacher-coef", "1.0",
                       "--teacher-decay", "0.5", "--save-model"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = scalars(only_run_dir(tmp_path, "t4"))
    assert s["charts/teacher_coef"] == pytest.approx([1.0, 0.5])  # 4 iterations: 1 - progress / 0.5, then 0
    assert len(s["losses/teacher_ce"]) == 2 and all(0 < v < 10 for v in s["losses/teacher_ce"])
    assert all(0 <= v <= 1 for v in s["charts/teacher_agreement"])
    # once its weight is 0 the envs stop labelling: the saved envs hold no teacher
    ckpt = torch.load(f"{only_run_dir(tmp_path, 't4')}/checkpoint.pt", weights_only=False)
    envs = [pickle.loads(e) for e in pickle.loads(ckpt["resume_state"])["env_states"]]
    assert len(envs) == 2 and all(e.teacher is None for e in envs)


@pytest.mark.slow
def test_table1_runs_the_teacher_as_a_reference_row(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    proc = subprocess.run([sys.executable, str(root / "benchmarks" / "table1.py"), "--quick", "--methods", "teacher",
                           "--scenes", "maze", "--no-oracle", "--workers", "1", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    eps = json.loads((tmp_path / "results.json").read_text())["episodes"]
    assert [(e["method"], e["label"], e["completed"]) for e in eps] == [("teacher", "Teacher (true map)", True)]
