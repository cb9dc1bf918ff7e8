"""--anchor: a classical planner labels every PPO decision and the loss adds the cross-entropy of its choice."""

import os

import gymnasium as gym
import numpy as np
import torch

import ppo_hetgraph as P
from explore_env.planners import make_planner
from test_imitation import agreement, expert_data, small_args
from test_ppo_e2e import TINY, ok, only_run_dir, run, scalars


def test_planner_label_is_the_planners_choice_at_every_observation():
    """The wrapper's label equals a separate TARE-like (a planner with memory) fed the same observations, is a
    valid action, and is -1 on the step that ends the episode; the env is driven off the planner's path."""
    env = P.PlannerLabel(gym.make("explore_env/HetGraphExplore-v0", map_side_m=20.0, res_m=0.4, max_nodes=256,
                                  decision_hz=2.0), "tare")
    reference = make_planner("tare")
    obs, info = env.reset(seed=4)
    reference.reset(env.unwrapped)
    rng = np.random.default_rng(0)
    labels, differs, done = 0, 0, False
    while not done:
        want = int(reference(env.unwrapped, obs))
        assert info["planner_action"] == want and obs["action_mask"][want] == 1
        labels += 1
        valid = np.flatnonzero(obs["action_mask"])
        action = int(rng.choice(valid)) if rng.random() < 0.3 else want
        differs += action != want
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc
    assert info["planner_action"] == -1 and labels > 5 and differs > 0


def test_anchor_pulls_the_policy_towards_the_planner(tmp_path):
    """The same seed and rollout settings with and without --anchor fael: the anchored run logs its terms and
    ends closer to FAEL-like's choices on expert states it never saw."""
    common = ["--total-timesteps", "128", "--learning-rate", "1e-3", "--save-model", *TINY]
    ok(run(["--exp-name", "plain", *common], tmp_path))
    ok(run(["--exp-name", "anchored", "--anchor", "fael", "--anchor-coef", "5", *common], tmp_path))
    tags = scalars(only_run_dir(tmp_path, "anchored"))
    assert len(tags["losses/anchor_cross_entropy"]) == 4 and set(tags["charts/anchor_coef"]) == {5.0}
    assert all(0 <= a <= 1 for a in tags["charts/anchor_agreement"])
    assert "losses/anchor_cross_entropy" not in scalars(only_run_dir(tmp_path, "plain"))
    import json
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))
    import plot_curves

    png = tmp_path / "curves.png"
    plot_curves.main(plot_curves.Args(run_dir=only_run_dir(tmp_path, "anchored"), out=str(png), window=5))
    drawn = json.loads((tmp_path / "curves.json").read_text())
    assert png.stat().st_size > 0 and drawn["charts/anchor_agreement"]["iterations"] == 4  # the anchor's panel
    a = small_args()
    a.map_side_m, a.sensor_range_m, a.seed, a.imitate_episodes = (16.0, 16.0), 40.0, 11, 12  # TINY maps, other episodes
    states = expert_data(a)
    got = {}
    for name in ("plain", "anchored"):
        agent, _ = P.load_policy(os.path.join(only_run_dir(tmp_path, name), "checkpoint.pt"))
        got[name] = agreement(agent, states)
    assert got["anchored"] > got["plain"] + 0.15, got


def test_a_restored_env_carries_the_planners_memory():
    """TARE-like keeps its last goal; it lives on the unwrapped env, which is what a checkpoint pickles, so the env
    rebuilt on --resume labels with the same memory."""
    import pickle

    kw = dict(map_side_m=20.0, res_m=0.4, max_nodes=256)
    env = P.make_env("explore_env/HetGraphExplore-v0", kw, anchor="tare")()
    obs, info = env.reset(seed=2)
    for _ in range(4):
        obs, *_ = env.step(info["planner_action"])
        info = _[-1]
    goal = env.unwrapped.anchor_planner._goal_xy
    assert goal is not None
    restored = P.make_env("explore_env/HetGraphExplore-v0", kw, pickle.dumps(env.unwrapped), anchor="tare")()
    assert np.array_equal(restored.get_wrapper_attr("_planner")()._goal_xy, goal)
    obs2, _, _, _, info2 = restored.step(info["planner_action"])
    _, _, _, _, info1 = env.step(info["planner_action"])
    assert info2["planner_action"] == info1["planner_action"]


def test_anchored_run_resumes_exactly(tmp_path):
    """A stopped and resumed anchored run (the pending labels and TARE-like's memory travel in the checkpoint)
    ends with the uninterrupted run's weights."""
    common = ["--anchor", "tare", "--total-timesteps", "96", "--save-model", "--save-every", "1", *TINY]
    full, part = tmp_path / "full", tmp_path / "part"
    full.mkdir(), part.mkdir()
    ok(run(["--exp-name", "a", *common], full))
    ok(run(["--exp-name", "a", "--exit-after-iterations", "1", *common], part))
    ckpt = os.path.join(only_run_dir(part, "a"), "checkpoint.pt")
    ok(run(["--resume", ckpt, "--no-progress-bar"], part))
    a = torch.load(os.path.join(only_run_dir(full, "a"), "checkpoint.pt"), weights_only=True)
    b = torch.load(ckpt, weights_only=True)
    assert (a["iteration"], a["global_step"]) == (b["iteration"], b["global_step"]) == (3, 96)
    for k, v in a["model_state_dict"].items():
        assert torch.equal(v, b["model_state_dict"][k]), k
