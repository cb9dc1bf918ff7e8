"""The network's mixing weights (eqs. 4 and 5) away from their defaults, against a dense reference encoder."""


import numpy as np
import pytest
import torch

import explore_env  # noqa: F401
import ppo_hetgraph as ph
from tests.dense import dense_a_hat

torch.set_num_threads(1)


# --------------------------------------------------------------------------- the network's mixing weights

def one_graph_obs(rng, n=9, max_nodes=12):
    obs = {k: np.zeros(s, d) for k, s, d in (
        ("node_features", (1, max_nodes, 4), np.float32), ("node_type", (1, max_nodes), np.int64),
        ("node_mask", (1, max_nodes), np.int8), ("node_dist", (1, max_nodes), np.float32),
        ("action_mask", (1, max_nodes), np.int8), ("robot_index", (1,), np.int64))}
    obs["node_features"][0, :n] = rng.normal(size=(n, 4))
    obs["node_type"][0, :n] = rng.integers(0, 5, n)
    obs["node_type"][0, 0] = 4
    obs["node_mask"][0, :n] = 1
    obs["node_dist"][0, :n] = rng.uniform(0, 10, n)
    obs["node_dist"][0, 0] = 0.0
    obs["action_mask"][0, 1:n] = 1
    edges = np.array([[0, i] for i in range(1, n)] + [[i, i + 1] for i in range(1, n - 1)]).T
    obs["edge_index"] = np.zeros((1, 2, 3 * max_nodes), np.int64)
    obs["edge_mask"] = np.zeros((1, 3 * max_nodes), np.int8)
    obs["edge_index"][0, :, :edges.shape[1]] = edges
    obs["edge_mask"][0, :edges.shape[1]] = 1
    return {k: torch.as_tensor(v) for k, v in obs.items()}, edges, n


@pytest.mark.parametrize("alpha, beta", [(0.2, 0.7), (0.9, 0.1), (0.0, 1.0), (1.0, 0.0)])
def test_encoder_mixes_eqs_4_and_5_with_alpha_and_beta_as_written(alpha, beta):
    """h_g = beta D^-1 [V + Q~K~^T V / N] + (1 - beta) h0 (eq. 4); h_o = (1 - alpha) h_g + alpha GN(h0, A)
    (eq. 5): every matrix formed densely, from the module's own weights, at weights away from the default 0.5
    (where swapping alpha with 1 - alpha, or the two terms of eq. 4, would go unseen)."""
    torch.manual_seed(0)
    agent = ph.Agent(ph.Args(alpha=alpha, beta=beta, embed_dim=16))
    obs, edges, n = one_graph_obs(np.random.default_rng(3))
    with torch.no_grad():
        h_o, _ = agent.encode(obs)
        node_mask = obs["node_mask"].bool()[:, :n]
        x = ph.node_input_features(obs["node_features"][:, :n].float(), obs["node_type"][:, :n], node_mask,
                                   obs["node_dist"][:, :n].float(), obs["robot_index"])
        h0 = agent.embed(x, obs["node_type"][:, :n], node_mask)[0].double()  # the reference in float64
        ga = agent.global_attn
        W = lambda lin: lin.weight.double().T  # noqa: E731
        q, k, v = h0 @ W(ga.f_q), h0 @ W(ga.f_k), h0 @ W(ga.f_v)
        qt, kt = q / torch.linalg.norm(q), k / torch.linalg.norm(k)
        a = qt @ kt.T
        d = 1.0 + a.sum(1, keepdim=True) / n
        h_g = beta * (v + a @ v / n) / d + (1 - beta) * h0
        a_hat = dense_a_hat(edges, n)
        h = h0
        for i, lin in enumerate(agent.gcn.layers):
            h = a_hat @ h @ W(lin) + lin.bias.double()
            if i < len(agent.gcn.layers) - 1:
                h = torch.relu(h)
        ref = (1 - alpha) * h_g + alpha * h
    torch.testing.assert_close(h_o[0, :n].double(), ref, rtol=1e-4, atol=1e-5)
