"""The PPO core of ppo_hetgraph.py as the training loop calls it (compute_gae, ppo_loss, kl_says_stop), checked
against values worked out by hand; the decoder's robot query; and the learner's pinned weights. (The world's and
Table I's boundary values: tests/test_boundaries_of_units.py.)"""

from pathlib import Path

import numpy as np
import pytest
import torch

import ppo_hetgraph as ph
from explore_env.training.run import kl_says_stop

ROOT = Path(__file__).resolve().parent.parent

torch.set_num_threads(1)


# --------------------------------------------------------------------------- GAE

def test_gae_on_a_four_step_rollout_with_one_termination_and_one_truncation():
    """gamma = lambda = 0.5. Step 1 terminates (its successor is worth 0 and the recursion restarts); step 3 is
    truncated (its successor is worth V(final observation) = 4, not the next rollout's first value 10).
        t=3: delta = 4 + .5*4 - 2 = 4;        A3 = 4
        t=2: delta = 3 + .5*2 - 1.5 = 2.5;    A2 = 2.5 + .25*A3 = 3.5
        t=1: delta = 2 + .5*0 - 1 = 1;        A1 = 1   (the episode ended: nothing of A2 flows back)
        t=0: delta = 1 + .5*1 - .5 = 1;       A0 = 1 + .25*A1 = 1.25"""
    col = lambda v: torch.tensor(v, dtype=torch.float32).view(-1, 1)  # noqa: E731  (T steps x 1 env)
    rewards, values = col([1.0, 2.0, 3.0, 4.0]), col([0.5, 1.0, 1.5, 2.0])
    ends, bootstrap = col([0.0, 1.0, 0.0, 1.0]), col([0.0, 0.0, 0.0, 4.0])
    adv = ph.compute_gae(rewards, values, ends, bootstrap, torch.tensor([[10.0]]), 0.5, 0.5)
    assert adv.view(-1).tolist() == [1.25, 1.0, 3.5, 4.0]


def test_gae_bootstraps_from_the_next_rollout_when_the_last_step_did_not_end():
    col = lambda v: torch.tensor(v, dtype=torch.float32).view(-1, 1)  # noqa: E731
    adv = ph.compute_gae(col([1.0, 1.0]), col([0.0, 0.0]), col([0.0, 0.0]), col([0.0, 0.0]),
                         torch.tensor([[2.0]]), 0.5, 1.0)
    # t=1: 1 + .5*2 = 2; t=0: 1 + .5*0 - 0 + .5*1*2 = 2
    assert adv.view(-1).tolist() == [2.0, 2.0]


# --------------------------------------------------------------------------- the clipped loss

def loss_args(**kw):
    return ph.Args(**{"clip_coef": 0.2, "ent_coef": 0.0, "vf_coef": 0.0, "norm_adv": False, "clip_vloss": True, **kw})


def parts(args, logratio, adv, newvalue=(0.0,), oldvalue=(0.0,), returns=(0.0,), entropy=(0.0,)):
    t = lambda v: torch.tensor(v, dtype=torch.float32)  # noqa: E731
    new = t(logratio)
    return ph.ppo_loss(args, new, torch.zeros_like(new), t(adv), t(newvalue), t(oldvalue), t(returns), t(entropy))


def test_policy_loss_is_clipped_at_one_plus_and_minus_the_clip_coefficient():
    # ratio e^0.5 = 1.65 with advantage +1: clipped to 1.2 -> -1.2; ratio e^-0.5 = 0.61 with advantage +1: the
    # unclipped -0.61 is larger (the min of the objective) -> -0.61; with advantage -1 and ratio 0.61: clipped 0.8
    # and ratio e^0.1 = 1.105 (inside the band) with advantage +1: -1.105
    loss, s = parts(loss_args(), [0.5, -0.5, -0.5, 0.1], [1.0, 1.0, -1.0, 1.0], *[[0.0] * 4] * 4)
    expected = np.mean([-1.2, -np.exp(-0.5), 0.8, -np.exp(0.1)])
    assert s["policy_loss"].item() == pytest.approx(expected, rel=1e-6)
    assert s["clipfrac"] == pytest.approx(3 / 4)  # three ratios outside [0.8, 1.2]


def test_advantages_are_normalised_per_minibatch():
    """With norm_adv the loss does not change when every advantage is scaled and shifted; without it, it does."""
    lr = [0.1, -0.05, 0.02, 0.0]
    a = [1.0, -2.0, 0.5, 3.0]
    b = [10.0 * v + 7.0 for v in a]
    on = loss_args(norm_adv=True)
    assert parts(on, lr, a, *[[0.0] * 4] * 4)[1]["policy_loss"].item() == \
        pytest.approx(parts(on, lr, b, *[[0.0] * 4] * 4)[1]["policy_loss"].item(), rel=1e-5)
    off = loss_args(norm_adv=False)
    assert parts(off, lr, a, *[[0.0] * 4] * 4)[1]["policy_loss"].item() != \
        pytest.approx(parts(off, lr, b, *[[0.0] * 4] * 4)[1]["policy_loss"].item(), rel=1e-3)
    # normalised: zero mean, unit std -> the loss at ratio 1 is -mean(adv_norm) = 0
    assert parts(on, [0.0] * 4, a, *[[0.0] * 4] * 4)[1]["policy_loss"].item() == pytest.approx(0.0, abs=1e-6)


def test_value_loss_is_clipped_around_the_old_value():
    """old 0, new 1, return 1: unclipped error 0, clipped value 0.2 -> error 0.64; the max is taken: 0.5 * 0.64."""
    _, s = parts(loss_args(), [0.0], [0.0], newvalue=[1.0], oldvalue=[0.0], returns=[1.0])
    assert s["value_loss"].item() == pytest.approx(0.32, rel=1e-6)
    _, s = parts(loss_args(clip_vloss=False), [0.0], [0.0], newvalue=[1.0], oldvalue=[0.0], returns=[1.0])
    assert s["value_loss"].item() == pytest.approx(0.0, abs=1e-12)


def test_loss_weighs_the_value_and_entropy_terms():
    args = loss_args(ent_coef=0.01, vf_coef=0.5)
    base, _ = parts(args, [0.0], [0.0], newvalue=[0.0], oldvalue=[0.0], returns=[2.0], entropy=[1.0])
    more_entropy, _ = parts(args, [0.0], [0.0], newvalue=[0.0], oldvalue=[0.0], returns=[2.0], entropy=[3.0])
    assert more_entropy.item() - base.item() == pytest.approx(-0.02, rel=1e-5)  # the bonus: - ent_coef x entropy
    assert base.item() == pytest.approx(0.5 * 0.5 * 4.0 - 0.01, rel=1e-6)  # vf_coef x 0.5 x err^2 - ent_coef


def test_kl_stop_compares_the_approximate_kl_with_the_target():
    assert kl_says_stop(torch.tensor(0.03), 0.02, 1)
    assert not kl_says_stop(torch.tensor(0.01), 0.02, 1)


@pytest.mark.slow  # a training run
def test_target_kl_stops_the_update_after_the_first_epoch(tmp_path):
    """With a large learning rate the first epoch moves the policy far past a small target KL, so 1 and 6 update
    epochs train the same weights: the stop fired after the first epoch. Without it six epochs move further."""
    from tests.test_ppo_e2e import ok, run

    base = ["--map-side-m", "16", "16", "--res-m", "0.4", "--num-envs", "2", "--num-steps", "16", "--num-minibatches",
            "2", "--no-progress-bar", "--no-async-envs", "--seed", "3", "--total-timesteps", "32", "--learning-rate",
            "0.05"]
    sums = {}
    for name, extra in (("1", ["--target-kl", "1e-6", "--update-epochs", "1"]),
                        ("6", ["--target-kl", "1e-6", "--update-epochs", "6"]),
                        ("6-no-stop", ["--update-epochs", "6"])):
        ok(run([*base, *extra, "--rank-checksum-dir", f"sums{name}"], tmp_path))
        sums[name] = (tmp_path / f"sums{name}" / "rank0.sha256").read_text()
    assert sums["1"] == sums["6"] != sums["6-no-stop"]


# --------------------------------------------------------------------------- the decoder's query

def test_a_trained_policys_logits_follow_the_robot_when_its_index_moves():
    """Permuting the nodes of an observation (the robot to another index) permutes the trained policy's logits
    the same way: the decoder's query is the robot's node, wherever it is stored."""
    import gymnasium as gym

    import explore_env  # noqa: F401

    agent, targs = ph.load_policy(str(ROOT / "checkpoints" / "proposed.pt"))
    env = gym.make("explore_env/HetGraphExplore-v0", scene="partitions", map_side_m=24.0, max_nodes=256,
                   graph=targs.graph, action_mask=targs.action_mask)
    obs, _ = env.reset(seed=4)
    for _ in range(3):
        obs, *_ = env.step(int(agent.act(obs)))
    n, r = int(obs["node_mask"].sum()), int(obs["robot_index"])
    rng = np.random.default_rng(0)
    perm = np.concatenate([rng.permutation(n), np.arange(n, len(obs["node_mask"]))])  # new slot i holds old perm[i]
    inv = np.argsort(perm)
    assert inv[r] != r
    moved = {k: v.copy() for k, v in obs.items()}
    for k in ("node_features", "node_type", "node_mask", "node_dist", "action_mask"):
        moved[k] = obs[k][perm]
    em = obs["edge_mask"].astype(bool)
    moved["edge_index"] = np.where(em, inv[obs["edge_index"]], obs["edge_index"])
    moved["robot_index"] = np.asarray(inv[r], obs["robot_index"].dtype)
    with torch.no_grad():
        a = agent.policy(ph.obs_to_tensors(obs))[0][0, :n]
        b = agent.policy(ph.obs_to_tensors(moved))[0][0, :n]
    valid = obs["action_mask"][:n].astype(bool)
    torch.testing.assert_close(b[inv[:n]][valid], a[valid], rtol=1e-4, atol=1e-4)
    assert a[valid].std() > 1e-3  # the trained logits are not flat, so a wrong query would show


# --------------------------------------------------------------------------- the learner, pinned

PINNED_RUN = ["--map-side-m", "16", "16", "--res-m", "0.4", "--num-envs", "2", "--num-steps", "16",
              "--num-minibatches", "2", "--update-epochs", "2", "--no-progress-bar", "--no-async-envs", "--seed", "3",
              "--total-timesteps", "64", "--save-model"]
PINNED = {  # fingerprint file -> the learner it pins: the paper's PPO alone, and the default (DAgger from the teacher)
    "learner_fingerprint.json": ["--teacher-coef", "0"],
    "learner_fingerprint_teacher.json": [],
}


def learner_fingerprint(cwd, extra=()) -> dict:
    """What 2 PPO iterations of a fixed-seed run do to the weights: per parameter, the sum and the L2 norm of
    (trained - initial) weights, the initial weights being a learning-rate-0 run's. Any change to the rollout,
    GAE, the loss or the optimiser step moves these by far more than float rounding across machines (~1e-6)."""
    from tests.test_ppo_e2e import ok, only_run_dir, run

    w = {}
    extra_args = list(extra)
    for name, lr in (("trained", []), ("initial", ["--learning-rate", "0"])):
        ok(run([*PINNED_RUN, *extra_args, *lr, "--exp-name", name], cwd))
        w[name] = torch.load(f"{only_run_dir(cwd, name)}/checkpoint.pt", weights_only=True)["model_state_dict"]
    out = {}
    for k, v in w["trained"].items():
        if v.is_floating_point():
            d = (v - w["initial"][k]).double()
            out[k] = [float(d.sum()), float(d.norm())]
    return out


@pytest.mark.slow  # four training processes
@pytest.mark.parametrize("pinned", sorted(PINNED))
def test_a_short_fixed_seed_run_trains_the_pinned_weights(tmp_path, pinned):
    """Regenerate on purpose, when the learner is meant to change: `python tests/test_ppo_core.py --regenerate`."""
    import json

    pinned_fp = json.load(open(ROOT / "tests" / "data" / pinned))
    got = learner_fingerprint(tmp_path, PINNED[pinned])
    assert set(got) == set(pinned_fp["parameters"])
    moved = sum(n for _, n in got.values())
    assert moved > 1e-3  # the run did train
    for k, (s, n) in pinned_fp["parameters"].items():
        assert got[k][1] == pytest.approx(n, rel=1e-3, abs=1e-7), k
        assert got[k][0] == pytest.approx(s, rel=1e-3, abs=1e-5), k


def test_the_two_pinned_learners_differ():
    """The teacher's loss moves the weights: the two pins are not the same run twice."""
    import json

    a, b = (json.load(open(ROOT / "tests" / "data" / f))["parameters"] for f in sorted(PINNED))
    assert max(abs(a[k][1] - b[k][1]) / max(abs(a[k][1]), 1e-9) for k in a) > 0.01


if __name__ == "__main__":
    import json
    import sys
    import tempfile

    if "--regenerate" in sys.argv:
        for name, extra in PINNED.items():
            with tempfile.TemporaryDirectory() as d:
                fp = learner_fingerprint(d, extra)
            path = ROOT / "tests" / "data" / name
            json.dump(dict(command="python ppo_hetgraph.py " + " ".join(PINNED_RUN + extra), torch=torch.__version__,
                           parameters=fp), open(path, "w"), indent=1)
            print(f"wrote {path} ({len(fp)} parameters)")
