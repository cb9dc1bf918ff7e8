"""The training run's plumbing (explore_env/training/run.py) in one process, against references that do not share
its code: what the all-reduces combine, checked with a simulated second rank (``dist.all_reduce`` replaced by one
that adds the other rank's buffer, as gloo's SUM would); the optimiser step against a hand-written clip and SGD
step; the minibatch chunking against exhaustive search over every partition of small batches; the run checks at
their boundaries. The real two-process runs are tests/test_distributed_learner.py (slow)."""

import itertools
import math
import os
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import torch.nn as nn

from explore_env.training import run


class OtherRank:
    """``dist.all_reduce`` as two ranks' SUM: this rank's tensor plus the next buffer the other rank sends."""

    def __init__(self, *sent):
        self.sent = list(sent)
        self.calls = 0

    def __call__(self, t, op=None):
        assert op == torch.distributed.ReduceOp.SUM
        t += self.sent[self.calls].to(t.dtype)
        self.calls += 1


def small_net(seed=0):
    torch.manual_seed(seed)
    return nn.Sequential(nn.Linear(3, 4), nn.Tanh(), nn.Linear(4, 2))


def grads_of(net, x):
    net.zero_grad(set_to_none=True)
    net(x).pow(2).sum().backward()
    return [p.grad.clone() for p in net.parameters()]


def flat_of(grads, present=None):
    present = present or [True] * len(grads)
    return torch.cat([g.reshape(-1) for g in grads] + [torch.tensor([float(h) for h in present])])


def test_all_reduce_gradients_averages_the_two_ranks_gradients(monkeypatch):
    net = small_net()
    xa, xb = torch.randn(5, 3), torch.randn(7, 3)
    gb = grads_of(net, xb)
    ga = grads_of(net, xa)
    monkeypatch.setattr(run.dist, "all_reduce", OtherRank(flat_of(gb)))
    assert run.all_reduce_gradients(net, 2, finite=True)
    for p, a, b in zip(net.parameters(), ga, gb):
        torch.testing.assert_close(p.grad, (a + b) / 2, rtol=0, atol=1e-7)
        assert p.grad.shape == p.shape


def test_a_gradient_none_on_every_rank_stays_none_and_one_rank_alone_counts_half(monkeypatch):
    net = small_net()
    ga = grads_of(net, torch.randn(4, 3))
    params = list(net.parameters())
    params[0].grad = None  # rank 0 has no gradient for the first weight; rank 1 neither
    params[3].grad = None  # rank 0 has none for the last bias; rank 1 has one
    other = [torch.zeros_like(p) for p in params]
    other[3] = torch.full_like(params[3], 4.0)
    present = [False, True, True, True]
    monkeypatch.setattr(run.dist, "all_reduce", OtherRank(flat_of(other, present)))
    assert run.all_reduce_gradients(net, 2, finite=True)
    assert params[0].grad is None
    torch.testing.assert_close(params[3].grad, torch.full_like(params[3], 2.0))  # (0 + 4) / 2
    torch.testing.assert_close(params[1].grad, ga[1] / 2)


@pytest.mark.parametrize("this_finite, other_nan", [(False, False), (True, True)])
def test_a_non_finite_rank_makes_every_rank_skip(monkeypatch, this_finite, other_nan):
    net = small_net()
    g = grads_of(net, torch.randn(4, 3))
    other = flat_of(g)
    if other_nan:
        other[3] = float("nan")
    monkeypatch.setattr(run.dist, "all_reduce", OtherRank(other))
    assert not run.all_reduce_gradients(net, 2, finite=this_finite)
    for p, old in zip(net.parameters(), g):  # gradients untouched: the step is skipped
        assert torch.equal(p.grad, old)


def reference_step(net, x, lr, max_norm, other_grads=None):
    """What one guarded step should do, written out: mean gradient, clip to max_norm by the global norm, SGD."""
    g = grads_of(net, x)
    if other_grads is not None:
        g = [(a + b) / 2 for a, b in zip(g, other_grads)]
    norm = math.sqrt(sum(float((t ** 2).sum()) for t in g))
    scale = min(1.0, max_norm / (norm + 1e-6))
    return [p.detach() - lr * scale * t for p, t in zip(net.parameters(), g)]


@pytest.mark.parametrize("max_norm", [1e-3, 1e3])  # clipped, and not
def test_guarded_step_is_a_clipped_sgd_step(max_norm):
    net, x = small_net(1), torch.randn(6, 3)
    want = reference_step(net, x, 0.1, max_norm)
    opt = torch.optim.SGD(net.parameters(), lr=0.1)
    assert run.guarded_step(net, opt, net(x).pow(2).sum(), max_norm)
    for p, w in zip(net.parameters(), want):
        torch.testing.assert_close(p.detach(), w, rtol=1e-6, atol=1e-7)


def test_guarded_step_under_two_ranks_steps_on_the_mean_gradient(monkeypatch):
    net, xa, xb = small_net(2), torch.randn(6, 3), torch.randn(3, 3)
    gb = grads_of(net, xb)
    want = reference_step(net, xa, 0.05, 0.5, other_grads=gb)
    monkeypatch.setattr(run.dist, "all_reduce", OtherRank(flat_of(gb)))
    opt = torch.optim.SGD(net.parameters(), lr=0.05)
    assert run.guarded_step(net, opt, net(xa).pow(2).sum(), 0.5, world_size=2)
    for p, w in zip(net.parameters(), want):
        torch.testing.assert_close(p.detach(), w, rtol=1e-6, atol=1e-7)


def test_guarded_step_under_two_ranks_skips_when_the_other_rank_is_not_finite(monkeypatch):
    net, x = small_net(3), torch.randn(4, 3)
    before = [p.detach().clone() for p in net.parameters()]
    other = flat_of(grads_of(net, x))
    other[0] = float("inf")
    monkeypatch.setattr(run.dist, "all_reduce", OtherRank(other))
    opt = torch.optim.SGD(net.parameters(), lr=0.1)
    assert not run.guarded_step(net, opt, net(x).pow(2).sum(), 0.5, world_size=2)
    assert all(torch.equal(p, b) for p, b in zip(net.parameters(), before))
    assert all(p.grad is None for p in net.parameters())
    # this rank's loss not finite: it still joins the all-reduce (sending NaN), so the other rank is not left waiting
    sent = OtherRank(flat_of(grads_of(net, x)))
    monkeypatch.setattr(run.dist, "all_reduce", sent)
    assert not run.guarded_step(net, opt, net(x).sum() * float("nan"), 0.5, world_size=2)
    assert sent.calls == 1 and all(torch.equal(p, b) for p, b in zip(net.parameters(), before))


def test_counts_and_the_kl_stop_combine_over_the_ranks(monkeypatch):
    assert run.all_ranks_sum(7, 1, "cpu") == 7
    monkeypatch.setattr(run.dist, "all_reduce", OtherRank(torch.tensor([5.0])))
    assert run.all_ranks_sum(7, 2, "cpu") == 12
    # the mean KL: this rank's 0.01 and the other's 0.05 average to 0.03 > 0.02, though 0.01 alone would not stop
    monkeypatch.setattr(run.dist, "all_reduce", OtherRank(torch.tensor(0.05)))
    kl = torch.tensor(0.01)
    assert run.kl_says_stop(kl, 0.02, 2) and float(kl) == pytest.approx(0.03)
    monkeypatch.setattr(run.dist, "all_reduce", OtherRank(torch.tensor(0.02)))
    assert not run.kl_says_stop(torch.tensor(0.01), 0.02, 2)  # mean 0.015
    monkeypatch.setattr(run.dist, "all_reduce", OtherRank(torch.tensor(0.03)))
    assert not run.kl_says_stop(torch.tensor(0.01), 0.02, 2)  # mean exactly 0.02: not above the target


def brute_force_cost(sizes, overhead):
    """The cheapest partition of the batch into chunks (any subsets, not only runs of the sorted order): each chunk
    costs its length x its largest size + the overhead."""
    n = len(sizes)
    best = math.inf
    for labels in itertools.product(range(n), repeat=n):  # chunk labels; duplicates are harmless for a minimum
        cost = 0.0
        for c in set(labels):
            members = [sizes[i] for i in range(n) if labels[i] == c]
            cost += len(members) * max(members) + overhead
        best = min(best, cost)
    return best


def chunk_cost(chunks, sizes, overhead):
    return sum(len(c) * max(sizes[int(i)] for i in c) + overhead for c in chunks)


@pytest.mark.parametrize("seed", range(6))
def test_size_chunks_is_the_cheapest_partition_of_small_batches(seed):
    rng = np.random.default_rng(seed)
    B, N = int(rng.integers(1, 7)), 12
    sizes = rng.integers(0, N + 1, B)  # 0: an empty graph counts as one node
    mask = torch.zeros(B, N, dtype=torch.bool)
    for b, s in enumerate(sizes):
        mask[b, :s] = True
        if s > 1 and rng.random() < 0.5:  # a hole: a graph's size is its last valid index + 1
            mask[b, int(rng.integers(0, s))] = False
    eff = [max(1, int(np.flatnonzero(m.numpy()).max() + 1)) if m.any() else 1 for m in mask]
    overhead = float(rng.choice([0, 3, 256]))
    chunks = run.size_chunks(mask, overhead_nodes=overhead)
    assert sorted(int(i) for c in chunks for i in c) == list(range(B))
    assert chunk_cost(chunks, eff, overhead) == pytest.approx(brute_force_cost(eff, overhead))


def args_ok(**kw):
    a = dict(stage=None, map_side_m=(40.0, 60.0), total_timesteps=10, num_steps=4, num_minibatches=2,
             update_epochs=1, save_every=1, max_skipped_updates=1, torch_threads=1, update_threads=None, gamma=0.99,
             gae_lambda=0.95, teacher_coef=0.0, teacher_decay=1.0, local_num_envs=None, num_envs=4)
    a.update(kw)
    return SimpleNamespace(**a)


def test_run_checks_split_the_envs_over_the_ranks():
    a = args_ok(num_envs=6)
    run.check_run_args(a, 3, 4)
    assert (a.world_size, a.num_envs, a.local_num_envs) == (3, 6, 2)
    b = args_ok(local_num_envs=3, num_envs=1)
    run.check_run_args(b, 2, 4)
    assert (b.num_envs, b.local_num_envs) == (6, 3)
    with pytest.raises(ValueError, match="does not split over 4 ranks"):
        run.check_run_args(args_ok(num_envs=6), 4, 4)
    with pytest.raises(ValueError, match="at least 1"):
        run.check_run_args(args_ok(local_num_envs=0), 1, 4)


@pytest.mark.parametrize("kw, ok", [
    (dict(stage=1), True), (dict(stage=4), True), (dict(stage=0), False), (dict(stage=5), False),
    (dict(map_side_m=(40.0, 40.0)), True), (dict(map_side_m=(0.0, 40.0)), False),
    (dict(map_side_m=(50.0, 40.0)), False), (dict(map_side_m=(40.0, math.inf)), False),
    (dict(num_steps=1), True), (dict(num_steps=0), False), (dict(update_threads=0), False),
    (dict(update_threads=1), True), (dict(gamma=1.0), True), (dict(gamma=0.0), False), (dict(gamma=1.01), False),
    (dict(gae_lambda=0.0), True), (dict(gae_lambda=1.0), True), (dict(gae_lambda=-0.01), False),
    (dict(gae_lambda=1.01), False), (dict(teacher_coef=0.0), True), (dict(teacher_coef=-0.1), False),
    (dict(teacher_decay=1.0), True), (dict(teacher_decay=0.0), False), (dict(teacher_decay=1.1), False),
    (dict(num_minibatches=16), True), (dict(num_minibatches=17), False),  # 4 envs x 4 steps = 16 transitions
])
def test_run_checks_at_their_boundaries(kw, ok):
    a = args_ok(**kw)
    if ok:
        run.check_run_args(a, 1, 4)
    else:
        with pytest.raises(ValueError):
            run.check_run_args(a, 1, 4)


def test_each_positive_field_is_checked_by_its_flag_name():
    for name in run.POSITIVE_FIELDS:
        with pytest.raises(ValueError, match=f"--{name.replace('_', '-')} must be at least 1, got 0"):
            run.check_run_args(args_ok(**{name: 0}), 1, 4)


def test_checksums_see_every_weight_and_its_name(tmp_path):
    a, b = small_net(0), small_net(0)
    assert run.weights_checksum(a) == run.weights_checksum(b)
    with torch.no_grad():
        b[2].bias[1] += 1e-6
    assert run.weights_checksum(a) != run.weights_checksum(b)
    run.write_rank_checksum(str(tmp_path / "sums"), 3, a)
    assert (tmp_path / "sums" / "rank3.sha256").read_text() == run.weights_checksum(a) + "\n"
    assert run.weights_are_finite(a)
    with torch.no_grad():
        a[0].weight[0, 0] = float("nan")
    assert not run.weights_are_finite(a)


def test_a_resumed_run_writes_back_beside_its_checkpoint(tmp_path):
    ck = tmp_path / "my_run" / "checkpoint.pt"
    name, folder, path = run.run_paths(SimpleNamespace(resume=str(ck)))
    assert (name, folder, path) == ("my_run", str(tmp_path / "my_run"), str(ck))
    fresh = SimpleNamespace(resume=None, env_id="explore_env/HetGraphExplore-v0", exp_name="x", seed=5)
    name, folder, path = run.run_paths(fresh)
    assert name.startswith("HetGraphExplore-v0__x__5__") and folder == os.path.join("runs", name)
    assert path == os.path.join("runs", name, "checkpoint.pt")


def test_the_update_threads_are_the_cores_over_the_local_ranks(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(8)), raising=False)
    monkeypatch.setenv("LOCAL_WORLD_SIZE", "3")
    assert run.default_update_threads() == 2
    monkeypatch.setenv("LOCAL_WORLD_SIZE", "16")
    assert run.default_update_threads() == 1
    monkeypatch.delenv("LOCAL_WORLD_SIZE")
    assert run.default_update_threads() == 8


def test_the_episode_log_writes_every_chart_with_its_value():
    seen = {}

    class W:
        def add_scalar(self, tag, v, step):
            seen[tag] = (v, step)

    info = dict(coverage=0.9, distance_m=40.0, exploration_time_s=30.0, completed=True, decision_hz=2.0)
    run.log_episode(W(), 77, 3.5, 12, 0.1, info)
    assert seen == {"charts/episodic_return": (3.5, 77), "charts/episodic_length": (12, 77),
                    "charts/coverage": (0.9, 77), "charts/travel_distance": (40.0, 77),
                    "charts/exploration_time": (30.0, 77),
                    "charts/exploration_rate": (pytest.approx(100 * 0.8 / 40.0), 77),
                    "charts/completed": (1.0, 77), "charts/decision_hz": (2.0, 77)}


@pytest.mark.parametrize("kw, match", [
    (dict(stage=7), r"--stage must be 1, 2, 3 or 4, got 7"),
    (dict(map_side_m=(60.0, 40.0)), r"--map-side-m takes LO HI with 0 < LO <= HI, got 60.0 40.0"),
    (dict(gamma=2.0), r"--gamma must be in \(0, 1\] and --gae-lambda in \[0, 1\], got 2.0 and 0.95"),
    (dict(teacher_coef=-1.0), r"--teacher-coef must be at least 0 and --teacher-decay in \(0, 1\], got -1.0 and 1.0"),
    (dict(num_minibatches=17), r"--num-minibatches 17 is more than the 16 transitions of a rank's rollout"),
])
def test_each_run_check_says_what_is_wrong(kw, match):
    with pytest.raises(ValueError, match=match):
        run.check_run_args(args_ok(**kw), 1, 4)


def test_the_smallest_accepted_values_and_a_script_without_the_teacher_flags():
    a = args_ok(map_side_m=(0.5, 0.5), num_envs=1, num_steps=2, num_minibatches=2)
    run.check_run_args(a, 1, 4)
    assert a.local_num_envs == 1 and type(a.local_num_envs) is int
    b = args_ok(num_envs=6)
    run.check_run_args(b, 2, 4)
    assert b.local_num_envs == 3 and type(b.local_num_envs) is int
    plain = args_ok()
    del plain.teacher_coef, plain.teacher_decay  # a script whose Args have no teacher (ppo_hetgraph_imitate.py)
    run.check_run_args(plain, 1, 4)


def test_update_threads_without_sched_getaffinity_take_the_cpu_count(monkeypatch):
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.delenv("LOCAL_WORLD_SIZE", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 6)
    assert run.default_update_threads() == 6
    monkeypatch.setattr(os, "cpu_count", lambda: None)  # unknown: one
    assert run.default_update_threads() == 1


def test_guarded_step_on_one_rank_skips_a_non_finite_loss_or_gradient_and_clears_the_gradients():
    net, x = small_net(4), torch.randn(4, 3)
    before = [p.detach().clone() for p in net.parameters()]
    opt = torch.optim.SGD(net.parameters(), lr=0.1)
    grads_of(net, x)  # stale gradients from an earlier backward
    assert not run.guarded_step(net, opt, net(x).sum() * float("nan"), 0.5)
    assert all(p.grad is None for p in net.parameters())
    w = torch.zeros(3, requires_grad=True)  # sqrt at 0: a finite loss whose gradient is infinite
    lin = nn.Linear(3, 1)
    lin.weight = nn.Parameter(w[None].clone())
    loss = torch.sqrt(lin.weight.abs().sum())
    opt2 = torch.optim.SGD(lin.parameters(), lr=0.1)
    w0 = lin.weight.detach().clone()
    assert not run.guarded_step(lin, opt2, loss, 0.5)
    assert torch.equal(lin.weight.detach(), w0) and all(p.grad is None for p in lin.parameters())
    assert all(torch.equal(p, b) for p, b in zip(net.parameters(), before))


def test_size_chunks_default_overhead_is_256_node_rows():
    # sizes 1 and 258: one chunk costs 2 x 258 + o, two cost 1 + 258 + 2 o: apart only while o < 257
    mask = torch.zeros(2, 258, dtype=torch.bool)
    mask[0, 0] = True
    mask[1, :] = True
    assert len(run.size_chunks(mask)) == 2
    assert len(run.size_chunks(mask, overhead_nodes=257)) == 1


def test_run_name_of_an_env_id_with_and_without_a_namespace():
    a = run.run_name(SimpleNamespace(env_id="HetGraphExplore-v0", exp_name="e", seed=1))
    b = run.run_name(SimpleNamespace(env_id="explore_env/HetGraphExplore-v0", exp_name="e", seed=1))
    assert a.split("__")[:3] == b.split("__")[:3] == ["HetGraphExplore-v0", "e", "1"]


def test_ranks_write_their_checksums_into_one_folder(tmp_path):
    for rank in (0, 1):
        run.write_rank_checksum(str(tmp_path / "s"), rank, small_net(rank))
    assert sorted(os.listdir(tmp_path / "s")) == ["rank0.sha256", "rank1.sha256"]


def test_exploration_rate_is_percent_of_the_map_per_metre():
    assert run.exploration_rate(0.5, 100.0) == pytest.approx(0.5)
    assert run.exploration_rate(0.3, 0.5) == pytest.approx(60.0)  # under a metre driven
    assert run.exploration_rate(0.5, 0.0) == 0.0
    assert run.exploration_rate(0.5, -1.0) == 0.0


def test_ranks_start_from_rank_0s_weights_and_their_own_streams(monkeypatch):
    src = small_net(0)
    want = nn.utils.parameters_to_vector(src.parameters()).detach().clone()

    def broadcast(t, src=None):
        assert src == 0
        t.copy_(want)

    monkeypatch.setattr(run.dist, "broadcast", broadcast)
    net = small_net(9)
    run.start_ranks_together(net, 1234)
    torch.testing.assert_close(nn.utils.parameters_to_vector(net.parameters()), want)
    import random
    draws = (random.random(), float(np.random.random()), float(torch.rand(())))
    random.seed(1234)
    np.random.seed(1234)
    torch.manual_seed(1234)
    assert draws == (random.random(), float(np.random.random()), float(torch.rand(())))
    run.start_ranks_together(net, 2**32 + 5)  # a rank seed past numpy's range: numpy gets it modulo 2^32
    draw = float(np.random.random())
    np.random.seed(5)
    assert draw == float(np.random.random())


def test_init_distributed_picks_gloo_on_cpu_and_nccl_on_cuda(monkeypatch, capsys):
    got = {}
    monkeypatch.setattr(run.dist, "init_process_group", lambda backend: got.setdefault("backend", backend))
    monkeypatch.setattr(run.dist, "get_backend", lambda: got["backend"])
    run.init_distributed(None, 1, 0, False, 2, 3)
    assert got["backend"] == "gloo"
    assert capsys.readouterr().err.strip() == "ppo_hetgraph: rank 1 of 2, 3 envs, gloo"
    got.clear()
    set_device = []
    monkeypatch.setattr(run.torch.cuda, "set_device", set_device.append)
    run.init_distributed(None, 0, 1, True, 2, 1, name="imitate")
    assert got["backend"] == "nccl" and set_device == [1]
    assert capsys.readouterr().err.strip() == "imitate: rank 0 of 2, 1 envs, nccl"
    got.clear()
    run.init_distributed("gloo", 0, 0, False, 1, 1)
    assert got["backend"] == "gloo"


def test_only_rank_0_writes_the_logs_and_its_hyperparameters(tmp_path):
    args = SimpleNamespace(track=False, seed=3, exp_name="x")
    w = run.make_writer(args, "name", str(tmp_path / "r0"), True)
    w.add_scalar("a", 1.0, 0)
    w.close()
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(str(tmp_path / "r0"), size_guidance={"tensors": 0})
    ea.Reload()
    assert [e.value for e in ea.Scalars("a")] == [1.0]
    text = ea.Tensors("hyperparameters/text_summary")[0].tensor_proto.string_val[0].decode()
    assert text.split("\n") == ["|param|value|", "|-|-|", "|track|False|", "|seed|3|", "|exp_name|x|"]
    other = run.make_writer(args, "name", str(tmp_path / "r1"), False)
    assert isinstance(other, run.NullWriter) and not (tmp_path / "r1").exists()
    other.add_scalar("a", 1.0, 0)
    other.add_text("t", "x")
    other.close()


def test_a_stopped_run_says_where_its_last_good_checkpoint_is(tmp_path, capsys):
    ck = tmp_path / "checkpoint.pt"
    run.say_stopped("ppo_hetgraph", 12, 3, str(ck))
    assert capsys.readouterr().err.strip() == (
        "ppo_hetgraph: stopping at iteration 12: 3 consecutive updates had a non-finite loss or gradient and were "
        "skipped; the last good checkpoint is (none was written)")
    ck.write_bytes(b"x")
    run.say_stopped("imitate", 1, 5, str(ck))
    assert capsys.readouterr().err.strip().endswith(f"5 consecutive updates had a non-finite loss or gradient and "
                                                    f"were skipped; the last good checkpoint is {ck}")


def test_track_starts_wandb_on_rank_0_only_mirroring_tensorboard(tmp_path, monkeypatch):
    import sys
    import types

    calls = []
    fake = types.ModuleType("wandb")
    fake.init = lambda **kw: calls.append(kw)
    monkeypatch.setitem(sys.modules, "wandb", fake)
    args = SimpleNamespace(track=True, wandb_project_name="p", wandb_entity="e", wandb_mode="offline", seed=1)
    run.make_writer(args, "the_run", str(tmp_path / "a"), False).close()
    assert calls == []
    run.make_writer(args, "the_run", str(tmp_path / "b"), True).close()
    assert calls == [dict(project="p", entity="e", sync_tensorboard=True, config=vars(args), name="the_run",
                          monitor_gym=False, save_code=True, mode="offline")]
