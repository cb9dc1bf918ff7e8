"""The network and PPO pieces of ppo_hetgraph.py, checked against obvious dense implementations.

Observations are synthetic: random points, Delaunay edges, random node types, padded exactly as the env's
observation contract says (see explore_env.env.HetGraphExploreEnv).
"""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import ppo_hetgraph as ph
from explore_env.spaces import stack_observations, synthetic_observation
from explore_env.training.run import exploration_rate, guarded_step, size_chunks
from tests.dense import dense_a_hat

torch.set_num_threads(1)


def linear_global_attention(q, k, v, node_mask):
    """Eqs. (2)-(4) without the beta residual, from the network's own terms: D^-1 [V + Q~(K~^T V)/N]."""
    bracket, diag = ph.linear_attention_terms(q, k, v, node_mask)
    return bracket / diag


def naive_linear_attention(q, k, v):
    """Eqs. (2)-(4) for one graph with every matrix formed densely, the N x N one included."""
    n = q.shape[0]
    qt, kt = q / torch.linalg.norm(q), k / torch.linalg.norm(k)  # Frobenius norms
    a = qt @ kt.T  # N x N
    ones = torch.ones(n, 1, dtype=q.dtype)
    diag = 1.0 + (a @ ones) / n  # eq. (3)
    return torch.linalg.inv(torch.diag(diag.squeeze(1))) @ (v + a @ v / n)  # eq. (4), D^-1 [V + Q~K~^T V / N]


def test_linear_attention_equals_naive_eqs_3_4():
    g = torch.Generator().manual_seed(0)
    for n in (1, 2, 7, 60):
        q, k, v = (torch.randn(n, 16, generator=g, dtype=torch.float64) for _ in range(3))
        out = linear_global_attention(q[None], k[None], v[None], torch.ones(1, n, dtype=torch.bool))[0]
        torch.testing.assert_close(out, naive_linear_attention(q, k, v), rtol=1e-9, atol=1e-9)


def test_linear_attention_padded_batch_equals_each_graph_alone():
    g = torch.Generator().manual_seed(1)
    sizes, n_max, d = (5, 40, 17), 48, 8
    q, k, v = (torch.randn(len(sizes), n_max, d, generator=g, dtype=torch.float64) * 5 for _ in range(3))
    mask = torch.zeros(len(sizes), n_max, dtype=torch.bool)
    for b, n in enumerate(sizes):
        mask[b, :n] = True
    out = linear_global_attention(q, k, v, mask)
    for b, n in enumerate(sizes):
        torch.testing.assert_close(out[b, :n], naive_linear_attention(q[b, :n], k[b, :n], v[b, :n]))
        assert torch.all(out[b, n:] == 0)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 30), pad=st.integers(1, 30), seed=st.integers(0, 2**16))
def test_linear_attention_real_nodes_unchanged_by_padding(n, pad, seed):
    g = torch.Generator().manual_seed(seed)
    q, k, v = (torch.randn(1, n, 8, generator=g, dtype=torch.float64) for _ in range(3))
    junk = [torch.randn(1, pad, 8, generator=g, dtype=torch.float64) * 100 for _ in range(3)]
    ref = linear_global_attention(q, k, v, torch.ones(1, n, dtype=torch.bool))
    mask = torch.cat([torch.ones(1, n), torch.zeros(1, pad)], 1).bool()
    out = linear_global_attention(*(torch.cat([a, j], 1) for a, j in zip((q, k, v), junk)), mask)
    torch.testing.assert_close(out[:, :n], ref)


def test_linear_attention_forms_no_n_by_n_matrix():
    # 200,000 nodes: an N x N float32 matrix would need 160 GB, so finishing at all shows it is never formed
    n, d = 200_000, 16
    q, k, v = (torch.randn(1, n, d) for _ in range(3))
    out = linear_global_attention(q, k, v, torch.ones(1, n, dtype=torch.bool))
    assert out.shape == (1, n, d) and torch.isfinite(out).all()


def test_gcn_propagate_equals_dense_symmetric_normalised_adjacency():
    rng = np.random.default_rng(2)
    obs = stack_observations([synthetic_observation(rng, 30, 40), synthetic_observation(rng, 12, 40)])
    t = ph.obs_to_tensors(obs)
    h = torch.randn(2, 40, 5, dtype=torch.float64)
    out = ph.gcn_propagate(h, ph.gcn_operator(t["edge_index"], t["edge_mask"], 40))
    for b in range(2):
        a_hat = dense_a_hat(t["edge_index"][b][:, t["edge_mask"][b].bool()], 40)
        torch.testing.assert_close(out[b], a_hat @ h[b])


def test_gcn_propagate_backpropagates_through_the_transposed_operator():
    """The custom backward (A_hat g, using A_hat's symmetry) equals autograd through the dense A_hat h."""
    rng = np.random.default_rng(3)
    obs = stack_observations([synthetic_observation(rng, 25, 32), synthetic_observation(rng, 9, 32)])
    t = ph.obs_to_tensors(obs)
    h = torch.randn(2, 32, 4, dtype=torch.float64, requires_grad=True)
    w = torch.randn(2, 32, 4, dtype=torch.float64)
    (ph.gcn_propagate(h, ph.gcn_operator(t["edge_index"], t["edge_mask"], 32)) * w).sum().backward()
    for b in range(2):
        a_hat = dense_a_hat(t["edge_index"][b][:, t["edge_mask"][b].bool()], 32)
        torch.testing.assert_close(h.grad[b], a_hat.T @ w[b])


def test_decoder_equals_standard_multi_head_attention_with_the_robot_as_query():
    g = torch.Generator().manual_seed(12)
    torch.manual_seed(0)
    dec = ph.Decoder(16, 4)
    h_o = torch.randn(2, 30, 16, generator=g)
    mask = torch.ones(2, 30, dtype=torch.bool)
    mask[1, 11:] = False
    h_c = h_o[:, 3]
    out = dec(h_c, h_o, mask)
    for b, n in enumerate((30, 11)):  # naive: project every node to keys and values, softmax, per head
        q = dec.q(h_c[b]).view(4, 4)
        k, v = dec.k(h_o[b, :n]).view(n, 4, 4), dec.v(h_o[b, :n]).view(n, 4, 4)
        att = torch.softmax(torch.einsum("he,nhe->hn", q, k) / 2.0, -1)
        ref = dec.out(torch.einsum("hn,nhe->he", att, v).reshape(16))
        torch.testing.assert_close(out[b], ref, rtol=1e-5, atol=1e-5)


def test_node_input_features_are_local_and_min_max_normalised():
    rng = np.random.default_rng(3)
    obs = stack_observations([synthetic_observation(rng, 50, 64), synthetic_observation(rng, 20, 64)])
    t = ph.obs_to_tensors(obs)
    x = ph.node_input_features(t["node_features"], t["node_type"], t["node_mask"], t["node_dist"], t["robot_index"])
    assert x.shape == (2, 64, 6)
    for b, n in enumerate((50, 20)):
        xy = obs["node_features"][b, :n, :2].astype(np.float64)
        extent = max((xy.max(0) - xy.min(0)).max(), 1.0)
        r = obs["robot_index"][b]
        np.testing.assert_allclose(x[b, :n, 0:2].numpy(), (xy - xy[r]) / extent, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(x[b, :n, 2:4].numpy(), (xy - xy.min(0)) / extent, rtol=1e-5, atol=1e-6)
        assert np.all(np.abs(x[b, :n, 0:2].numpy()) <= 1 + 1e-6)
        assert x[b, :n, 2:4].min() >= 0 and np.isclose(x[b, :n, 2:4].max(), 1.0)
        np.testing.assert_allclose(x[b, r, 0:2].numpy(), 0.0)
        ty, f = obs["node_type"][b, :n], obs["node_features"][b, :n]
        attr = np.where(ty == 2, np.clip(f[:, 2] / 5.0, 0, 2), 0.0) + np.where(ty == 3, f[:, 3] / f[:, 3].max(), 0)
        np.testing.assert_allclose(x[b, :n, 4].numpy(), attr, rtol=1e-5, atol=1e-6)
        d = obs["node_dist"][b, :n]
        np.testing.assert_allclose(x[b, :n, 5].numpy(), np.where(d >= 0, np.minimum(d / extent, 2.0), 2.0),
                                   rtol=1e-5, atol=1e-6)
        assert torch.all(x[b, n:] == 0)


def test_the_papers_six_inputs_do_not_change_when_the_graph_is_drawn_at_twice_the_scale():
    rng = np.random.default_rng(4)
    obs = stack_observations([synthetic_observation(rng, 40, 64), synthetic_observation(rng, 12, 64)])
    t = ph.obs_to_tensors(obs)
    x6 = ph.node_input_features(t["node_features"], t["node_type"], t["node_mask"], t["node_dist"], t["robot_index"])
    big = {k: v.clone() for k, v in t.items()}
    big["node_features"][..., :2] *= 2
    big["node_dist"] = torch.where(t["node_dist"] >= 0, 2 * t["node_dist"], t["node_dist"])
    y6 = ph.node_input_features(big["node_features"], t["node_type"], t["node_mask"], big["node_dist"],
                                t["robot_index"])
    torch.testing.assert_close(y6, x6)


def test_type_encoder_sends_each_node_through_its_own_types_mlp():
    enc = ph.TypeEncoder(6, 8)
    x = torch.randn(1, 20, 6)
    types = torch.arange(20).remainder(5).view(1, 20)
    mask = torch.ones(1, 20, dtype=torch.bool)
    for t in range(5):
        sel = types[0] == t
        torch.testing.assert_close(enc(x, types, mask)[0, sel], enc.mlps[t](x[0, sel]))


def make_agent(encoder, **kw):
    torch.manual_seed(0)
    return ph.Agent(ph.Args(encoder=encoder, **kw)).eval()


@pytest.mark.parametrize("encoder", ["hybrid", "gcn", "mha"])
def test_agent_real_outputs_unchanged_by_more_padding_and_junk_in_padded_slots(encoder):
    rng = np.random.default_rng(4)
    agent = make_agent(encoder)
    small = stack_observations([synthetic_observation(np.random.default_rng(s), n, 48) for s, n in ((5, 40), (6, 9))])
    big = {k: v.copy() for k, v in stack_observations([synthetic_observation(np.random.default_rng(s), n, 96)
                                          for s, n in ((5, 40), (6, 9))]).items()}
    for b, n in enumerate((40, 9)):  # junk where node_mask / edge_mask are 0
        big["node_features"][b, n:] = rng.normal(0, 100, big["node_features"][b, n:].shape)
        big["node_type"][b, n:] = rng.integers(0, 5, 96 - n)
        big["node_dist"][b, n:] = rng.uniform(0, 50, 96 - n)
        real_edges = int(big["edge_mask"][b].sum())
        big["edge_index"][b, :, real_edges:] = rng.integers(0, 96, (2, 3 * 96 - real_edges))
    with torch.no_grad():
        l1, _, e1, v1 = agent.policy(ph.obs_to_tensors(small))
        l2, _, e2, v2 = agent.policy(ph.obs_to_tensors(big))
    torch.testing.assert_close(l1, l2[:, :48], rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(v1, v2, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(e1, e2, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("encoder", ["hybrid", "gcn", "mha"])
def test_masked_actions_get_probability_zero(encoder):
    rng = np.random.default_rng(7)
    agent = make_agent(encoder)
    obs = stack_observations([synthetic_observation(rng, n, 64, n_valid=v) for n, v in ((50, 5), (30, 1), (64, 20))])
    t = ph.obs_to_tensors(obs)
    with torch.no_grad():
        logits, logp, entropy, value = agent.policy(t)
    mask = t["action_mask"].bool()
    assert torch.all(logp.exp()[~mask] == 0)
    torch.testing.assert_close(logp.exp().sum(1), torch.ones(3))
    torch.manual_seed(0)
    for _ in range(50):
        a, _, _, _ = agent.get_action_and_value(t)
        assert mask.gather(1, a.view(-1, 1)).all()
    greedy = agent.act(obs)
    assert greedy.shape == (3,) and all(obs["action_mask"][b, greedy[b]] for b in range(3))
    single = agent.act({k: v[1] for k, v in obs.items()})
    assert single.shape == () and obs["action_mask"][1, single]


def test_entropy_counts_only_valid_actions_and_is_finite():
    g = torch.Generator().manual_seed(8)
    logits = torch.randn(4, 30, generator=g) * 3
    mask = torch.rand(4, 30, generator=g) < 0.3
    mask[0] = False
    mask[0, 3] = True  # a single valid action: entropy 0
    logits.requires_grad_(True)
    _, logp, entropy = ph.masked_categorical(logits, mask)
    assert torch.isfinite(entropy).all() and torch.isfinite(logp[mask]).all()
    for b in range(4):
        p = torch.softmax(logits[b][mask[b]], 0)
        torch.testing.assert_close(entropy[b], -(p * p.log()).sum())
    assert entropy[0] == 0
    (entropy.sum() + logp[mask].sum()).backward()
    assert torch.isfinite(logits.grad).all()


def test_mha_attention_mask_allows_exactly_edges_self_and_real_nodes():
    rng = np.random.default_rng(9)
    obs = stack_observations([synthetic_observation(rng, 20, 28), synthetic_observation(rng, 8, 28)])
    t = ph.obs_to_tensors(obs)
    for mode in ("edges", "nodes"):
        allowed = ph.graph_attention_mask(t["edge_index"], t["edge_mask"], t["node_mask"], mode)
        for b in range(2):
            real = obs["node_mask"][b].astype(bool)
            expect = np.eye(28, dtype=bool)
            if mode == "nodes":
                expect |= real[:, None] & real[None, :]
            else:
                e = obs["edge_index"][b][:, obs["edge_mask"][b].astype(bool)]
                expect[e[0], e[1]] = expect[e[1], e[0]] = True
            np.testing.assert_array_equal(allowed[b].numpy(), expect)


def test_mha_never_attends_across_a_masked_pair():
    rng = np.random.default_rng(10)
    obs = stack_observations([synthetic_observation(rng, 25, 32)])
    t = ph.obs_to_tensors(obs)
    torch.manual_seed(0)
    enc = ph.MHAEncoder(16, 4, 1, "edges").eval()
    h = torch.randn(1, 32, 16)
    allowed = ph.graph_attention_mask(t["edge_index"], t["edge_mask"], t["node_mask"], "edges")[0]
    ref = enc(h, t["edge_index"], t["edge_mask"], t["node_mask"])
    for j in (0, 7, 19, 24, 28):  # perturbing node j changes only the nodes allowed to attend to it
        h2 = h.clone()
        h2[0, j] += 10 * torch.randn(16)
        out = enc(h2, t["edge_index"], t["edge_mask"], t["node_mask"])
        changed = (out - ref).abs().amax(-1)[0] > 1e-6
        for i in range(25):
            if i != j and not allowed[i, j]:
                assert not changed[i], f"node {i} attended to non-neighbour {j}"


def test_homogeneous_graph_uses_only_the_first_type_mlp():
    rng = np.random.default_rng(11)
    agent = make_agent("hybrid")
    obs = stack_observations([synthetic_observation(rng, 30, 32, homo=True)])
    with torch.no_grad():
        ref = agent.policy(ph.obs_to_tensors(obs))[0]
        for t in range(1, 5):
            for p in agent.embed.mlps[t].parameters():
                p.add_(1.0)
        torch.testing.assert_close(agent.policy(ph.obs_to_tensors(obs))[0], ref)


def test_guarded_step_leaves_weights_untouched_on_nan_loss_or_gradient():
    torch.manual_seed(0)
    net = torch.nn.Linear(3, 1)
    opt = torch.optim.Adam(net.parameters(), lr=0.1)
    before = [p.detach().clone() for p in net.parameters()]
    assert not guarded_step(net, opt, net(torch.randn(2, 3)).sum() * float("nan"), 0.5)
    finite_loss_nan_grad = torch.sqrt((net.bias * 0.0).abs()).sum()  # loss 0, d/db = 0 * inf = nan
    assert torch.isfinite(finite_loss_nan_grad)
    assert not guarded_step(net, opt, finite_loss_nan_grad, 0.5)
    for p, b in zip(net.parameters(), before):
        assert torch.equal(p, b)
    assert not opt.state  # Adam never stepped
    assert guarded_step(net, opt, net(torch.randn(2, 3)).sum(), 0.5)
    assert not torch.equal(net.bias, before[1])


def test_exploration_rate_is_percent_of_map_per_metre():
    assert math.isclose(exploration_rate(0.5, 100.0), 0.5)
    assert exploration_rate(0.5, 0.0) == 0.0


def test_a_nodes_embedding_and_a_distant_change_through_the_global_branch():
    """A chain of 80 nodes: nodes 50-79 are more than two GCN hops from node 5, so only the global branch can
    carry a change there to node 5's embedding. The paper's branch (Frobenius-normalised, 1/N) carries it, but
    only a small fraction (issue 17's cause 1; a kernel branch that carried more was tried and removed)."""
    n = 80
    rng = np.random.default_rng(0)
    xy = np.stack([np.arange(n) * 1.0, np.zeros(n)], 1).astype(np.float32)
    obs = dict(node_features=np.concatenate([xy, rng.uniform(0, 1, (n, 2)).astype(np.float32)], 1),
               node_type=rng.integers(0, 4, n), node_mask=np.ones(n, np.int8),
               node_dist=np.arange(n, dtype=np.float32), edge_index=np.stack([np.arange(n - 1), np.arange(1, n)]),
               edge_mask=np.ones(n - 1, np.int8), action_mask=np.ones(n, np.int8), robot_index=np.int64(0))
    obs["node_type"][50:] = 2  # skeleton nodes far away: their clearance d changes below, nothing global does
    obs["node_features"][:, 3] = 0.0
    far = dict(obs, node_features=obs["node_features"].copy())
    far["node_features"][50:, 2] = rng.uniform(2.0, 8.0, n - 50)
    torch.manual_seed(0)
    agent = ph.Agent(ph.Args())
    with torch.no_grad():
        a, b = agent.encode(ph.obs_to_tensors(obs))[0][0, 5], agent.encode(ph.obs_to_tensors(far))[0][0, 5]
        x = [ph.node_input_features(*(ph.obs_to_tensors(o)[k] for k in
                                      ("node_features", "node_type", "node_mask", "node_dist", "robot_index")))
             for o in (obs, far)]
    assert torch.equal(x[0][0, :50], x[1][0, :50])  # the near nodes' inputs are the same in both graphs
    change = float((a - b).norm() / a.norm())
    assert 0.0 < change < 0.01, change  # something reaches node 5, at most ~1/N of the values


def test_size_chunks_partition_the_batch_and_cost_no_more_than_one_padded_batch():
    rng = np.random.default_rng(0)
    sizes = rng.integers(5, 400, 37)
    mask = torch.zeros(37, 512, dtype=torch.int8)
    for i, s in enumerate(sizes):
        mask[i, :s] = 1
    chunks = size_chunks(mask)
    assert sorted(torch.cat(chunks).tolist()) == list(range(37))
    cost = sum(len(c) * int(sizes[c.numpy()].max()) + 256 for c in chunks)
    assert 1 < len(chunks) < 37 and cost < 37 * int(sizes.max()) + 256
    for a, b in zip(chunks[:-1], chunks[1:]):  # chunks of sorted sizes: no graph of a chunk above the next's
        assert sizes[a.numpy()].max() <= sizes[b.numpy()].min()
    same = torch.zeros(8, 512, dtype=torch.int8)
    same[:, :100] = 1
    assert len(size_chunks(same)) == 1  # equal sizes: nothing to gain from splitting


@pytest.mark.parametrize("encoder", ["hybrid", "gcn", "mha"])
def test_chunked_policy_equals_the_padded_batch(encoder):
    rng = np.random.default_rng(1)
    obs = stack_observations([synthetic_observation(rng, int(n), 256) for n in rng.integers(6, 200, 24)])
    torch.manual_seed(0)
    agent = ph.Agent(ph.Args(encoder=encoder, embed_dim=32))
    t = ph.obs_to_tensors(obs)
    assert len(size_chunks(t["node_mask"])) > 1
    ref, got = agent.policy(t), agent.policy(t, chunked=True)
    valid = t["action_mask"].bool()
    torch.testing.assert_close(got[1][valid], ref[1][valid], rtol=1e-5, atol=1e-5)  # log-probabilities
    torch.testing.assert_close(got[2], ref[2], rtol=1e-5, atol=1e-5)  # entropy
    torch.testing.assert_close(got[3], ref[3], rtol=1e-5, atol=1e-5)  # value
    # and the gradient through it
    for out in (ref, got):
        agent.zero_grad()
        (out[1][valid].sum() + out[3].sum()).backward()
        out_grad = [p.grad.clone() for p in agent.parameters() if p.grad is not None]
        if out is ref:
            ref_grad = out_grad
    for a, b in zip(ref_grad, out_grad):
        torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-5)
