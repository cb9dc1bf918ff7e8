"""ppo_hetgraph_imitate.py: behaviour cloning of a classical planner, a warm start for ppo_hetgraph.py."""

import os

import numpy as np
import pytest
import torch

import ppo_hetgraph as P
import ppo_hetgraph_imitate as I
from explore_env.training.run import NullWriter
from tests.test_ppo_e2e import ROOT, TINY, ok, only_run_dir, run, scalars

pytestmark = pytest.mark.slow  # end to end: left out of the inner loop (-m "not slow")

IMITATE = os.path.join(ROOT, "ppo_hetgraph_imitate.py")


def small_args(**kw):
    a = I.Args(map_side_m=(24.0, 24.0), res_m=0.4, sensor_range_m=6.0, max_nodes=256, planner="fael", episodes=3,
               epochs=8, seed=5, **kw)
    a.local_num_envs, a.local_minibatch_size = 2, 16
    return a


def expert_data(a):
    kw = {**P.env_kwargs(a, a.map_side_m[0]), "decision_hz": a.decision_hz}
    return [s for k in range(a.episodes)
            for s in I.expert_episode((a.env_id, kw, a.planner, I.imitation_seed(a.seed, k), None))[0]]


def agreement(agent, samples):
    with torch.no_grad():
        logits, _, _, _ = agent.policy(I.pad_observations(samples))
    return float((logits.argmax(-1).numpy() == np.array([s["action"] for s in samples])).mean())


def test_expert_episode_records_valid_expert_actions():
    samples = expert_data(small_args())
    assert len(samples) > 10
    for s in samples:
        n = len(s["node_type"])
        assert s["node_features"].shape == (n, 4) and s["edge_index"].max() < n
        assert s["action_mask"][s["action"]] == 1  # the planner only picks valid actions
    assert sum(s["end"] for s in samples) <= 3


def test_imitation_fits_the_planners_choices_and_is_deterministic():
    a = small_args()
    kw = P.env_kwargs(a, a.map_side_m[0])
    samples = expert_data(a)
    torch.set_num_threads(1)  # as the training process does: the same thread settings give the same weights
    torch.manual_seed(0)
    agent = P.Agent(a)
    before = agreement(agent, samples)
    summary = I.imitate(a, agent, kw, "cpu", NullWriter(), 1, False)
    after = agreement(agent, samples)
    assert summary["decisions"] == len(samples) and summary["episodes"] == 3
    assert after > before + 0.2 and after > 0.6, (before, after)
    torch.set_num_threads(1)
    torch.manual_seed(0)
    again = P.Agent(a)
    I.imitate(a, again, kw, "cpu", NullWriter(), 1, False)
    for (k, v), w in zip(agent.state_dict().items(), again.state_dict().values()):
        assert torch.equal(v, w), k


def test_imitate_writes_a_checkpoint_that_ppo_starts_from(tmp_path):
    proc = ok(run(["--planner", "fael", "--episodes", "2", "--epochs", "1", "--exp-name", "bc", *TINY], tmp_path,
                  script=IMITATE))
    assert "imitated fael" in proc.stderr
    d = only_run_dir(tmp_path, "bc")
    tags = scalars(d)
    for tag in ("imitation/cross_entropy", "imitation/accuracy", "imitation/expert_travel_distance"):
        assert tag in tags, tag
    import json

    from benchmarks import plot_curves

    png = tmp_path / "curves.png"
    plot_curves.main(plot_curves.Args(run_dir=d, out=str(png), window=5))
    drawn = json.loads((tmp_path / "curves.json").read_text())
    assert png.stat().st_size > 0 and drawn["imitation/accuracy"]["minibatches"] >= 1  # the fourth panel
    assert drawn["imitation/expert_travel_distance"]["episodes"] == 2
    cloned_path = os.path.join(d, "imitation.pt")
    cloned = torch.load(cloned_path, weights_only=True)  # the cloned policy, before any PPO
    assert cloned["global_step"] == 0 and "planner" not in cloned["args"]
    # PPO from the clone with learning rate 0 ends with the clone's weights: --init-from read them
    ok(run(["--init-from", cloned_path, "--learning-rate", "0", "--total-timesteps", "32", "--save-model",
            "--exp-name", "ft", *TINY], tmp_path))
    ft = torch.load(os.path.join(only_run_dir(tmp_path, "ft"), "checkpoint.pt"), weights_only=True)
    for k, v in cloned["model_state_dict"].items():
        assert torch.equal(v, ft["model_state_dict"][k]), k


def test_dagger_round_adds_network_driven_episodes_labelled_by_the_planner():
    a = small_args(dagger_rounds=1, dagger_episodes=2)
    a.epochs = 2
    kw = P.env_kwargs(a, a.map_side_m[0])
    torch.set_num_threads(1)
    torch.manual_seed(0)
    agent = P.Agent(a)
    expert_only = len(expert_data(a))
    summary = I.imitate(a, agent, kw, "cpu", NullWriter(), 1, False)
    assert summary["student_episodes"] == 2 and summary["episodes"] == 3
    assert summary["decisions"] > expert_only  # the student's decisions were added
    # the network drives a DAgger episode; the planner labels each of its decisions with a valid action
    driver = (I.policy_args(a), agent.state_dict())
    steps, distance, _ = I.expert_episode((a.env_id, {**kw, "decision_hz": a.decision_hz}, a.planner,
                                           I.imitation_seed(a.seed, 3), driver))
    assert distance > 0 and all(s["action_mask"][s["action"]] for s in steps)
