"""The learner under torchrun against one process: two ranks, each with half of a minibatch, take the same PPO step
(ppo_loss, then guarded_step's all-reduced gradients, clipping and Adam) as one rank with the whole minibatch, and
the ranks' shared numbers (the KL stop, the episode counts) are combined as one process would compute them.

The ranks are two processes on gloo (torch.multiprocessing, 127.0.0.1); the reference is the same code in this
process with world_size 1, on the concatenated halves, so what is compared is the combination across ranks.
"""

import socket

import gymnasium as gym
import numpy as np
import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

import explore_env  # noqa: F401
import ppo_hetgraph as ph
from explore_env.training.run import all_ranks_sum, guarded_step, kl_says_stop

pytestmark = pytest.mark.slow  # two processes and gloo: end to end

N = 8  # the whole minibatch; each rank holds N // 2


def batch():
    """N observations of a real episode, with actions, old log-probabilities and made-up advantages and returns."""
    args = ph.Args(max_nodes=256, embed_dim=32, norm_adv=False)
    env = gym.make("explore_env/HetGraphExplore-v0", scene="pillars", map_side_m=16, res_m=0.4, max_nodes=256,
                   sensor_range_m=6.0)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    obs_list, actions = [], []
    for _ in range(N):
        a = int(rng.choice(np.flatnonzero(obs["action_mask"])))
        obs_list.append(obs)
        actions.append(a)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            obs, _ = env.reset(seed=4)
    b_obs = ph.obs_to_tensors({k: np.stack([o[k] for o in obs_list]) for k in obs_list[0]})
    g = torch.Generator().manual_seed(1)
    return args, b_obs, torch.as_tensor(actions), torch.randn(N, generator=g), torch.randn(N, generator=g), \
        torch.randn(N, generator=g)


def step(args, b_obs, actions, adv, returns, values, idx, world_size, sgd=False):
    """One PPO step of a fresh seeded agent on the samples ``idx``: (the new weights, the minibatch's approx KL).
    sgd: plain SGD without clipping, whose step shows the gradient's scale (Adam's and clipping's hide it)."""
    torch.manual_seed(0)
    agent = ph.Agent(args)
    optimizer = torch.optim.SGD(agent.parameters(), lr=0.1) if sgd else torch.optim.Adam(agent.parameters(), lr=1e-3,
                                                                                        eps=1e-5)
    if sgd:
        args = ph.Args(**{**vars(args), "max_grad_norm": 1e9})
    with torch.no_grad():
        _, logp_all, _, _ = agent.policy(b_obs)
        old = logp_all.gather(1, actions.view(-1, 1)).squeeze(1) - 0.05 * adv.sign()  # a ratio away from 1
    mb = {k: v[idx] for k, v in b_obs.items()}
    _, logp_all, entropy, newvalue = agent.policy(mb)
    newlogprob = logp_all.gather(1, actions[idx].view(-1, 1)).squeeze(1)
    loss, stats = ph.ppo_loss(args, newlogprob, old[idx], adv[idx], newvalue.view(-1), values[idx], returns[idx],
                              entropy)
    assert guarded_step(agent, optimizer, loss, args.max_grad_norm, world_size)
    return torch.nn.utils.parameters_to_vector(agent.parameters()).detach(), stats["approx_kl"].detach()


def _rank(rank, port, out):
    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=2)
    torch.set_num_threads(1)
    args, b_obs, actions, adv, returns, values = batch()
    idx = torch.arange(rank * N // 2, (rank + 1) * N // 2)
    weights, kl = step(args, b_obs, actions, adv, returns, values, idx, 2)
    sgd_weights, _ = step(args, b_obs, actions, adv, returns, values, idx, 2, sgd=True)
    kl_local = kl.clone()
    stop = kl_says_stop(kl, target_kl=0.0, world_size=2)  # kl now holds the ranks' mean
    counts = all_ranks_sum(rank + 3, 2, "cpu")  # 3 + 4
    out[rank] = dict(weights=weights.numpy(), sgd=sgd_weights.numpy(), kl_local=float(kl_local), kl_mean=float(kl),
                     stop=stop, counts=counts)
    dist.destroy_process_group()


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ranks():
    with mp.Manager() as m:
        out = m.dict()
        mp.spawn(_rank, args=(free_port(), out), nprocs=2, join=True)
        return dict(out)


@pytest.mark.parametrize("sgd", [False, True], ids=["adam-clipped", "sgd-unclipped"])
def test_two_ranks_with_half_a_minibatch_each_take_the_step_one_rank_takes_with_all_of_it(ranks, sgd):
    torch.set_num_threads(1)
    args, b_obs, actions, adv, returns, values = batch()
    one, _ = step(args, b_obs, actions, adv, returns, values, torch.arange(N), 1, sgd=sgd)
    key = "sgd" if sgd else "weights"
    w0, w1 = ranks[0][key], ranks[1][key]
    assert np.array_equal(w0, w1)  # the ranks agree bit for bit
    torch.manual_seed(0)
    init = torch.nn.utils.parameters_to_vector(ph.Agent(args).parameters()).detach().numpy()
    moved = np.abs(one.numpy() - init).max()
    assert moved > 1e-4  # the step did something
    np.testing.assert_allclose(w0, one.numpy(), rtol=0, atol=1e-6 * max(1.0, moved))


def test_the_ranks_combine_the_kl_stop_and_counts_as_one_process_would(ranks):
    a, b = ranks[0]["kl_local"], ranks[1]["kl_local"]
    assert ranks[0]["kl_mean"] == pytest.approx((a + b) / 2) == ranks[1]["kl_mean"]
    assert ranks[0]["stop"] == ranks[1]["stop"] == ((a + b) / 2 > 0.0)
    assert ranks[0]["counts"] == ranks[1]["counts"] == 7
