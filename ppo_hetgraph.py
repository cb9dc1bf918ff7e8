# Curriculum PPO with the global-local graph encoder (paper sections IV and V-A), CleanRL style.
#
#   python ppo_hetgraph.py --curriculum                  # the paper's method, a 2-core-sized run
#   python ppo_hetgraph.py --no-curriculum               # 2 Hz throughout
#   python ppo_hetgraph.py --stage 2                     # only stage 2's period (ablation)
#   python ppo_hetgraph.py --encoder gcn|mha             # the global-attention ablation
#   python ppo_hetgraph.py --curriculum --imitate fael   # warm start: clone a classical planner, then PPO
#   python ppo_hetgraph.py --save-model ; --resume runs/<run>/checkpoint.pt
#   python ppo_hetgraph.py --eval-checkpoint runs/<run>/checkpoint.pt --eval-episodes 10
#   torchrun --standalone --nproc_per_node=2 ppo_hetgraph.py --local-num-envs 1   # data-parallel, K ranks
import ctypes
import hashlib
import math
import os
import pickle
import random
import sys
import tempfile
import time
import warnings
from dataclasses import asdict, dataclass, fields
from typing import Literal, Optional

import gymnasium as gym
import numpy as np
import torch
import torch.distributed as dist
import torch.nn as nn
import torch.nn.functional as F
import tyro
from torch.utils.tensorboard import SummaryWriter

import explore_env  # noqa: F401  (registers explore_env/HetGraphExplore-v0)

warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta")


@dataclass
class Args:
    exp_name: str = os.path.basename(__file__)[: -len(".py")]
    """the name of this experiment"""
    seed: int = 1
    """seed of the experiment (torch, numpy, python and every episode's map and start)"""
    torch_deterministic: bool = True
    """if toggled, `torch.backends.cudnn.deterministic=True`"""
    torch_threads: int = 1
    """torch intra-op threads of the learner process while it collects a rollout; 1 leaves the other cores to
    the env workers"""
    update_threads: Optional[int] = None
    """torch intra-op threads during the PPO update, while the env workers wait; None: this process's share of
    the cores it may run on (cores / processes on this machine under torchrun)"""
    cuda: bool = True
    """if toggled, cuda will be used when available"""
    track: bool = False
    """if toggled, the TensorBoard logs are mirrored to Weights and Biases"""
    wandb_project_name: str = "hetgraph-explore"
    """the wandb's project name"""
    wandb_entity: Optional[str] = None
    """the entity (team) of wandb's project"""
    wandb_mode: str = "offline"
    """wandb mode: offline (default, needs no network or key), online or disabled"""
    progress_bar: bool = True
    """show a progress bar (steps, curriculum stage, last return) on the terminal"""
    backend: Optional[str] = None
    """torch.distributed backend under torchrun; None: nccl when CUDA is used, else gloo"""
    rank_checksum_dir: Optional[str] = None
    """at the end, each rank writes rank{r}.sha256 here: the SHA-256 of its final weights (ranks must agree)"""

    # Checkpoints and evaluation
    save_model: bool = False
    """write runs/{run_name}/checkpoint.pt every `save_every` iterations and at the end"""
    save_every: int = 10
    """iterations between periodic checkpoints (with --save-model)"""
    resume: Optional[str] = None
    """continue the run stored in this checkpoint (weights, optimiser, curriculum position, RNGs, envs)"""
    init_from: Optional[str] = None
    """start a new run from this checkpoint's network weights (fine-tuning: fresh optimiser, curriculum, episodes
    and env settings from this command line); the network options (--encoder, --embed-dim, ...) must match it"""
    exit_after_iterations: Optional[int] = None
    """stop after this many iterations of this invocation, as a preemption would (checkpointing first)"""
    max_skipped_updates: int = 10
    """stop the run after this many consecutive minibatches with a non-finite loss or gradient"""
    eval_checkpoint: Optional[str] = None
    """evaluate this checkpoint with the greedy policy and print the paper's metrics (no training)"""
    eval_episodes: int = 10
    """episodes per scene for --eval-checkpoint"""
    eval_map_side_m: Optional[float] = None
    """map side for evaluation in metres; None is the paper's scene size"""
    eval_decision_hz: Optional[float] = 2.0
    """decision frequency for evaluation (Hz); None is full traversal"""

    # Environment (explore_env/HetGraphExplore-v0)
    env_id: str = "explore_env/HetGraphExplore-v0"
    """the id of the environment"""
    scenes: tuple[str, ...] = ("pillars", "partitions", "maze")
    """scenes drawn from at each reset"""
    map_side_m: tuple[float, float] = (24.0, 40.0)
    """training map side range (lo, hi) in metres, drawn per episode (the paper's maps are ~60-75 m: these are
    reduced so a 2-core run finishes; give the same value twice for a fixed size)"""
    res_m: float = 0.2
    """grid resolution in metres"""
    sensor_range_m: float = 40.0
    """LiDAR range in metres"""
    max_nodes: int = 512
    """graph nodes kept in an observation (the action space is Discrete(max_nodes))"""
    graph: Literal["hetero", "homo"] = "hetero"
    """heterogeneous graph (the paper's) or the homogeneous ablation"""
    action_mask: Literal["viewpoint", "none"] = "viewpoint"
    """viewpoint-based action mask (the paper's) or every reachable node"""
    coverage_goal: float = 0.95
    """an episode is complete at this coverage"""
    lam: Optional[float] = None
    """path cost weight per metre in eq. (1); None is the env's default"""
    r_f: Optional[float] = None
    """completion reward in eq. (1); None is the env's default"""
    max_decisions: Optional[int] = None
    """truncation horizon in decisions; None is the env's default (400 full traversal, 1500 s of decisions)"""
    num_envs: int = 2
    """the number of parallel game environments (under torchrun: of all ranks together, split evenly over them)"""
    local_num_envs: Optional[int] = None
    """envs of each rank under torchrun; when given, num_envs = local_num_envs * world size (None: num_envs / ranks)"""
    async_envs: bool = True
    """run the envs in worker processes (AsyncVectorEnv); --no-async-envs steps them in this process"""

    # Curriculum (Algorithm 1)
    curriculum: bool = True
    """the paper's curriculum: episodes split 0.625/0.125/0.125/0.125 over full traversal, 0.125, 0.5, 2 Hz;
    --no-curriculum trains at 2 Hz (stage 4) throughout"""
    stage: Optional[int] = None
    """train only at this stage's decision period (1: full traversal, 2: 0.125 Hz, 3: 0.5 Hz, 4: 2 Hz)"""
    total_episodes: Optional[int] = None
    """Algorithm 1's N. When given, an episode's stage is set by its index e: stage k holds
    e / N in [c_{k-1}, c_k) with c = (0.625, 0.75, 0.875, 1); the run stops after N episodes end (or at
    total_timesteps). When None (default), N is not known up front, and the index is estimated by the fraction
    of total_timesteps consumed when the episode starts: the same cumulative split, over timesteps"""

    # Imitation warm start (not in the paper: an addition, see checkpoints/README.md)
    imitate: Optional[Literal["fael", "tare", "nearest_frontier"]] = None
    """before PPO, clone this classical planner (explore_env.planners): it drives `imitate_episodes` episodes of
    the training distribution, the network is fitted to its choices (cross-entropy) and to its episodes'
    discounted returns (value head), and PPO starts from those weights; None (default): PPO from scratch"""
    imitate_episodes: int = 80
    """expert episodes of --imitate (on 50-100 m maps at 2 Hz: ~500 decisions each, ~2 s per episode)"""
    imitate_epochs: int = 3
    """passes of --imitate over the expert's decisions (minibatches of `minibatch_size`)"""
    imitate_learning_rate: float = 1e-3
    """Adam learning rate of --imitate, annealed linearly to 0 over its passes"""
    imitate_hz: Optional[float] = 2.0
    """decision frequency of the expert episodes (Hz); None is full traversal"""
    imitate_dagger_rounds: int = 0
    """DAgger rounds after the first fit: the cloned network drives `imitate_dagger_episodes` new episodes
    (greedy), the planner labels every decision, and one more pass runs over all decisions so far"""
    imitate_dagger_episodes: int = 40
    """episodes of each DAgger round"""
    anchor: Optional[Literal["fael", "tare", "nearest_frontier"]] = None
    """during PPO, this classical planner labels every decision the policy meets (in the env workers) and the
    loss adds `anchor_coef` x the cross-entropy of its choice: DAgger inside PPO, holding a cloned policy
    (--imitate, or --init-from a clone) near the planner while PPO improves on it; None (default): plain PPO"""
    anchor_coef: float = 0.5
    """weight of the --anchor cross-entropy in the PPO loss"""
    anchor_anneal: bool = False
    """anneal `anchor_coef` linearly to 0 over the run (as --anneal-lr does the learning rate)"""

    # Network (paper section IV)
    encoder: Literal["hybrid", "gcn", "mha"] = "hybrid"
    """hybrid: linear global attention + GCN (the paper's); gcn: GCN only; mha: graph-masked multi-head attention"""
    embed_dim: int = 64
    """latent size d of every node embedding"""
    alpha: float = 0.5
    """eq. (5): weight of the local GCN against the global attention"""
    beta: float = 0.5
    """eq. (4): weight of the global attention against the residual h0"""
    gcn_layers: int = 2
    """layers of the symmetric-normalised GCN in eq. (5)"""
    n_heads: int = 4
    """attention heads of the decoder, eq. (6), and of the mha encoder"""
    mha_layers: int = 2
    """transformer layers of the mha encoder"""
    mha_mask: Literal["edges", "nodes"] = "edges"
    """mha: attend along graph edges (and to self), as DRLE does, or between all real nodes"""
    metric_features: bool = False
    """two more node inputs (not in the paper) that keep the metre scale its normalised features drop: the
    graph path distance from the robot / 20 m (capped at 5) and log(1 + viewpoint gain in m^2) / 8, so a
    trade-off such as gain x exp(-lam x metres) is a linear function of the inputs"""

    # PPO
    total_timesteps: int = 100_000
    """total env decisions of the experiment (the default takes roughly 30-60 min on 2 cores)"""
    learning_rate: float = 2.5e-4
    """the learning rate of the optimizer"""
    num_steps: int = 128
    """the number of steps to run in each environment per policy rollout"""
    anneal_lr: bool = True
    """toggle learning rate annealing"""
    gamma: float = 0.99
    """the discount factor gamma (per decision)"""
    gae_lambda: float = 0.95
    """the lambda for the general advantage estimation"""
    num_minibatches: int = 4
    """the number of mini-batches"""
    update_epochs: int = 4
    """the K epochs to update the policy"""
    norm_adv: bool = True
    """toggles advantages normalization"""
    clip_coef: float = 0.2
    """the surrogate clipping coefficient"""
    clip_vloss: bool = True
    """toggles whether or not to use a clipped loss for the value function, as per the paper"""
    ent_coef: float = 0.01
    """coefficient of the entropy"""
    vf_coef: float = 0.5
    """coefficient of the value function"""
    max_grad_norm: float = 0.5
    """the maximum norm for the gradient clipping"""
    target_kl: Optional[float] = None
    """the target KL divergence threshold"""

    # to be filled in runtime
    batch_size: int = 0
    """the batch size (computed in runtime)"""
    minibatch_size: int = 0
    """the mini-batch size (computed in runtime)"""
    num_iterations: int = 0
    """the number of iterations (computed in runtime)"""
    world_size: int = 1
    """the number of ranks (computed in runtime: torchrun's WORLD_SIZE, else 1)"""
    local_batch_size: int = 0
    """the batch size of each rank (computed in runtime)"""
    local_minibatch_size: int = 0
    """the mini-batch size of each rank (computed in runtime)"""


# Curriculum, Algorithm 1: stage k's share of the episodes and its decision frequency (None = full traversal).
STAGE_SHARES = (0.625, 0.125, 0.125, 0.125)
STAGE_HZ = (None, 0.125, 0.5, 2.0)
NUM_NODE_TYPES = 5  # 0 frontier, 1 border, 2 skeleton, 3 viewpoint, 4 robot
CLEARANCE_SCALE_M = 5.0  # skeleton clearance d is divided by this (d is rarely above ~5 m indoors)
CHECKPOINT_FORMAT = "ppo_hetgraph/1"
# On --resume: per-invocation fields always come from the command line; run-control fields from it when given
# there (a value other than the default); every other field is the checkpoint's and must not be contradicted.
INVOCATION_FIELDS = {
    "resume", "exit_after_iterations", "progress_bar", "torch_threads", "update_threads", "async_envs", "cuda",
    "eval_checkpoint", "eval_episodes", "eval_map_side_m", "eval_decision_hz", "backend", "rank_checksum_dir",
}
RUN_CONTROL_FIELDS = {
    "total_timesteps", "save_model", "save_every", "max_skipped_updates", "track", "wandb_project_name",
    "wandb_entity", "wandb_mode", "batch_size", "minibatch_size", "num_iterations", "world_size", "local_batch_size",
    "local_minibatch_size",
}
# the fields that shape the network: --init-from must agree with its checkpoint on all of them
NETWORK_FIELDS = ("encoder", "embed_dim", "alpha", "beta", "gcn_layers", "n_heads", "mha_layers", "mha_mask",
                  "metric_features")
METRIC_DIST_SCALE_M, METRIC_LOG_GAIN_SCALE = 20.0, 8.0  # --metric-features: metres, log(1 + m^2)
RANK_SEED_OFFSET = 1_000_003  # rank r's episodes are seeded from seed + r * this (rank 0: the single-process seeds)


def curriculum_stage(args: Args, episode_index: int, global_step: int) -> int:
    """The stage (1-4) of a new episode: Algorithm 1, line 5 ("determine stage s by index")."""
    if args.stage is not None:
        return args.stage
    if not args.curriculum:
        return 4
    if args.total_episodes:
        progress = episode_index / args.total_episodes
    else:
        progress = global_step / args.total_timesteps
    return 1 + int(np.searchsorted(np.cumsum(STAGE_SHARES), progress, side="right").clip(0, 3))


def episode_seed(seed: int, episode_index: int) -> int:
    """Each episode's map and start are a function of (seed, episode index) only."""
    return int(np.random.SeedSequence([seed, episode_index]).generate_state(1)[0])


def env_kwargs(args: Args, map_side_m=None) -> dict:
    """The env's constructor arguments; None-valued Args fall back to the env's own defaults."""
    kw = dict(
        scene=tuple(args.scenes), map_side_m=map_side_m, res_m=args.res_m, sensor_range_m=args.sensor_range_m,
        max_nodes=args.max_nodes, graph=args.graph, action_mask=args.action_mask,
        coverage_goal=args.coverage_goal, gamma=args.gamma,
    )
    for name in ("lam", "r_f", "max_decisions"):
        if getattr(args, name) is not None:
            kw[name] = getattr(args, name)
    return kw


class PlannerLabel(gym.Wrapper):
    """--anchor: info["planner_action"] is the named classical planner's choice at the new observation, on every
    reset and every step that does not end the episode (-1 there: that observation is never acted on). The
    planner is kept on the unwrapped env (`anchor_planner`), so a pickled env (--resume) carries its memory."""

    def __init__(self, env, planner: str):
        super().__init__(env)
        self.planner_name = planner

    def _planner(self):
        u = self.env.unwrapped
        if getattr(u, "anchor_planner", None) is None:
            from explore_env.planners import make_planner

            u.anchor_planner = make_planner(self.planner_name)
        return u.anchor_planner

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        planner = self._planner()
        planner.reset(self.env.unwrapped)
        info["planner_action"] = int(planner(self.env.unwrapped, obs))
        return obs, info

    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        info["planner_action"] = -1 if term or trunc else int(self._planner()(self.env.unwrapped, obs))
        return obs, reward, term, trunc, info


def make_env(env_id: str, kwargs: dict, state: Optional[bytes] = None, anchor: Optional[str] = None):
    """A thunk for the vector env. `state` (a pickled unwrapped env) restores an env mid-episode on --resume;
    `anchor` (a planner name) wraps it in PlannerLabel."""

    def thunk():
        env = gym.make(env_id, **kwargs)
        if anchor is not None:
            env = PlannerLabel(env, anchor)
        if state is not None:
            env.reset(seed=0)  # satisfies the order-enforcing wrapper; the state below replaces it all
            env.unwrapped.__dict__.update(pickle.loads(state).__dict__)
        return env

    return thunk


def layer_init(layer, std=np.sqrt(2), bias_const=0.0):
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


def node_input_features(node_features, node_type, node_mask, node_dist, robot_index, metric: bool = False):
    """The 6-d input feature of every node (paper V-A), (B, N, 6); zeros for padding.

    [0:2] x_local, y_local: node minus robot position, divided by the graph's extent (robot's local frame, in
          [-1, 1]; translation only, as the observation carries no heading);
    [2:4] x_norm, y_norm: min-max over the graph's real nodes, both axes divided by the same extent so the
          longer axis spans [0, 1] and angles are kept;
    [4]   the type's attribute: skeleton clearance d / 5 m, or viewpoint gain epsilon / the graph's max epsilon
          (the other types carry 0; in the homogeneous graph every node carries its epsilon);
    [5]   graph path distance from the robot / extent, capped at 2; unreachable nodes get 2.
    The extent is max(x_max - x_min, y_max - y_min) over real nodes, at least 1 m.
    With `metric` (--metric-features, not in the paper) two more, (B, N, 8):
    [6]   graph path distance from the robot / 20 m, capped at 5; unreachable nodes get 5;
    [7]   log(1 + viewpoint gain epsilon in m^2) / 8 (0 for the other types).
    """
    m = node_mask.bool()
    mf = m.unsqueeze(-1).to(node_features.dtype)
    xy = node_features[..., :2]
    big = torch.finfo(xy.dtype).max
    lo = torch.where(m.unsqueeze(-1), xy, big).amin(1, keepdim=True)  # (B, 1, 2)
    hi = torch.where(m.unsqueeze(-1), xy, -big).amax(1, keepdim=True)
    any_real = m.any(1).view(-1, 1, 1)
    lo, hi = torch.where(any_real, lo, 0.0), torch.where(any_real, hi, 0.0)
    extent = (hi - lo).amax(-1, keepdim=True).clamp_min(1.0)  # (B, 1, 1)
    robot_xy = xy.gather(1, robot_index.view(-1, 1, 1).expand(-1, 1, 2))
    local = (xy - robot_xy) / extent
    norm = (xy - lo) / extent
    eps = node_features[..., 3]
    eps_max = (eps * m).amax(1, keepdim=True).clamp_min(1e-6)
    attr = (node_features[..., 2] / CLEARANCE_SCALE_M).clamp(0.0, 2.0) + (eps / eps_max).clamp(0.0, 1.0)
    reach = node_dist >= 0
    dist = torch.where(reach, (node_dist / extent.squeeze(-1)).clamp(max=2.0), 2.0)
    cols = [local, norm, attr.unsqueeze(-1), dist.unsqueeze(-1)]
    if metric:
        metres = torch.where(reach, (node_dist / METRIC_DIST_SCALE_M).clamp(max=5.0), 5.0)
        cols += [metres.unsqueeze(-1), (torch.log1p(eps.clamp_min(0.0)) / METRIC_LOG_GAIN_SCALE).unsqueeze(-1)]
    return torch.cat(cols, -1) * mf


class TypeEncoder(nn.Module):
    """h0_v = f_t(u_v), t = T(v): one two-layer MLP per node type (paper IV-B, first line)."""

    def __init__(self, in_dim: int, d: int, n_types: int = NUM_NODE_TYPES):
        super().__init__()
        self.d = d
        self.mlps = nn.ModuleList(
            nn.Sequential(layer_init(nn.Linear(in_dim, d)), nn.ReLU(inplace=True), layer_init(nn.Linear(d, d)))
            for _ in range(n_types)
        )

    def forward(self, x, node_type, node_mask):
        B, N, _ = x.shape
        xf, tf, mf = x.reshape(B * N, -1), node_type.reshape(-1), node_mask.reshape(-1).bool()
        # every real node's row is written below; padded nodes keep h0 = 0
        out = x.new_empty(B * N, self.d) if bool(mf.all()) else x.new_zeros(B * N, self.d)
        for t, mlp in enumerate(self.mlps):
            idx = ((tf == t) & mf).nonzero().squeeze(1)
            if idx.numel():
                out.index_copy_(0, idx, mlp(xf.index_select(0, idx)))
        return out.view(B, N, self.d)


def linear_attention_terms(q, k, v, node_mask):
    """The two factors of eq. (4)'s D^-1 [V + Q~(K~^T V)/N]: the bracket (B, N, d) and D's diagonal (B, N, 1).

    q, k, v: (B, N, d); node_mask: (B, N). N is each graph's real node count; padded rows are zeroed first (when
    there are any) so they take no part in the Frobenius norms or the sums. The two norms and 1/N are folded
    into one scalar c per graph: Q~(K~^T V)/N = Q (c K^T V), c = 1/(||Q||_F ||K||_F N). O(N) time and memory.
    """
    if not bool(node_mask.all()):
        m = node_mask.unsqueeze(-1).to(q.dtype)
        q, k, v = q * m, k * m, v * m
    n = node_mask.sum(1).to(q.dtype).clamp_min(1.0)
    q_norm = torch.linalg.vector_norm(q, dim=(1, 2)).clamp_min(1e-12)  # eq. (2): ||Q||_F, one per graph
    k_norm = torch.linalg.vector_norm(k, dim=(1, 2)).clamp_min(1e-12)  # eq. (2): ||K||_F
    c = (1.0 / (q_norm * k_norm * n)).view(-1, 1, 1)
    kv = torch.einsum("bnd,bne->bde", k, v) * c  # K~^T V / N, (B, d, d): no N x N matrix anywhere
    k_sum = k.sum(1).unsqueeze(-1) * c  # K~^T 1 / N, (B, d, 1)
    diag = (1.0 + torch.bmm(q, k_sum)).clamp_min(1e-6)  # eq. (3): D = diag(1 + Q~(K~^T 1)/N)
    return torch.baddbmm(v, q, kv), diag  # V + Q~(K~^T V)/N, D


def linear_global_attention(q, k, v, node_mask):
    """Eqs. (2)-(4) without the beta residual: D^-1 [V + Q~(K~^T V)/N]; padded rows give 0."""
    bracket, diag = linear_attention_terms(q, k, v, node_mask)
    return bracket / diag


class GlobalAttention(nn.Module):
    """h_g = beta * D^-1 [V + Q~(K~^T V)/N] + (1 - beta) h0, eqs. (2)-(4)."""

    def __init__(self, d: int, beta: float):
        super().__init__()
        self.beta = beta
        # eq. (2): f_Q, f_K, f_V are linear maps (no bias, so padded rows, where h0 = 0, stay 0)
        self.f_q, self.f_k, self.f_v = (nn.Linear(d, d, bias=False) for _ in range(3))

    def forward(self, h0, node_mask):
        bracket, diag = linear_attention_terms(self.f_q(h0), self.f_k(h0), self.f_v(h0), node_mask)
        return torch.addcdiv(h0 * (1.0 - self.beta), bracket, diag, value=self.beta)  # eq. (4)


def gcn_operator(edge_index, edge_mask, n_nodes: int):
    """The off-diagonal part of A_hat = D^-1/2 (A + I) D^-1/2 as a sparse CSR matrix over the batch's B * n nodes,
    and A_hat's diagonal 1/deg (the self loops); deg counts the self loop. O(N + E): one sort of the edge list.

    edge_index: (B, 2, E), undirected edges listed once; edge_mask: (B, E).
    """
    B = edge_index.shape[0]
    total = B * n_nodes
    em = edge_mask.bool()
    offset = (torch.arange(B, device=edge_index.device) * n_nodes).view(B, 1)
    src, dst = (edge_index[:, 0] + offset)[em], (edge_index[:, 1] + offset)[em]
    row, col = torch.cat([src, dst]), torch.cat([dst, src])  # both directions
    counts = torch.bincount(row, minlength=total)
    dinv = (counts + 1).to(torch.float32).rsqrt()
    itype = torch.int32 if total < 2**31 - 1 else torch.int64
    row_sorted, order = torch.sort(row.to(itype))
    col = col.to(itype)[order]
    crow = torch.zeros(total + 1, dtype=itype, device=row.device)
    crow[1:] = torch.cumsum(counts, 0)
    values = dinv[row_sorted.long()] * dinv[col.long()]
    adj = torch.sparse_csr_tensor(crow, col, values, (total, total), check_invariants=False)
    return adj, dinv * dinv


def gcn_propagate(h, op):
    """A_hat h for h (B, N, d) and op = gcn_operator(...) over the same B * N nodes: sparse, no N x N matrix."""
    B, N, d = h.shape
    adj, self_w = op
    hf = h.reshape(B * N, d)
    return torch.addmm(hf * self_w.to(hf.dtype).unsqueeze(-1), adj.to(hf.dtype), hf).view(B, N, d)


class GCN(nn.Module):
    """GN(h0, A) of eq. (5): a Kipf-Welling GCN, H_{l+1} = relu(A_hat H_l W_l) (no relu on the last layer)."""

    def __init__(self, d: int, n_layers: int):
        super().__init__()
        self.layers = nn.ModuleList(layer_init(nn.Linear(d, d), std=1.0) for _ in range(n_layers))

    def forward(self, h, op, node_mask):
        for i, lin in enumerate(self.layers):
            h = lin(gcn_propagate(h, op))
            if i < len(self.layers) - 1:
                h = F.relu(h, inplace=True)
        return h if bool(node_mask.all()) else h * node_mask.unsqueeze(-1).to(h.dtype)  # padded nodes: 0


def graph_attention_mask(edge_index, edge_mask, node_mask, mode: str):
    """(B, N, N) bool: True where node i may attend to node j in the mha encoder.

    mode "edges": i == j or (i, j) an edge, both real (DRLE's graph-masked attention); "nodes": both real.
    Every padded node attends to itself only, so no row is empty (an empty row would make softmax NaN).
    """
    B, N = node_mask.shape
    m = node_mask.bool()
    eye = torch.eye(N, dtype=torch.bool, device=m.device).unsqueeze(0)
    if mode == "nodes":
        allowed = m.unsqueeze(2) & m.unsqueeze(1)
    else:
        allowed = torch.zeros(B, N, N, dtype=torch.bool, device=m.device)
        b = torch.arange(B, device=m.device).view(B, 1).expand_as(edge_mask)
        em = edge_mask.bool()
        i, j = edge_index[:, 0][em], edge_index[:, 1][em]
        allowed[b[em], i, j] = True
        allowed[b[em], j, i] = True
        allowed = allowed | (eye & m.unsqueeze(2))
    return allowed | eye


class MHAEncoder(nn.Module):
    """The MHA-only variant: pre-norm transformer layers whose attention is masked by the graph."""

    def __init__(self, d: int, n_heads: int, n_layers: int, mode: str):
        super().__init__()
        self.h, self.mode = n_heads, mode
        self.layers = nn.ModuleList(
            nn.ModuleDict(dict(
                ln1=nn.LayerNorm(d), qkv=nn.Linear(d, 3 * d), out=nn.Linear(d, d), ln2=nn.LayerNorm(d),
                ff=nn.Sequential(nn.Linear(d, 2 * d), nn.ReLU(), nn.Linear(2 * d, d)),
            ))
            for _ in range(n_layers)
        )

    def forward(self, h, edge_index, edge_mask, node_mask):
        B, N, d = h.shape
        allowed = graph_attention_mask(edge_index, edge_mask, node_mask, self.mode).unsqueeze(1)  # (B, 1, N, N)
        for layer in self.layers:
            q, k, v = layer["qkv"](layer["ln1"](h)).view(B, N, 3, self.h, d // self.h).permute(2, 0, 3, 1, 4)
            a = F.scaled_dot_product_attention(q, k, v, attn_mask=allowed)
            h = h + layer["out"](a.transpose(1, 2).reshape(B, N, d))
            h = h + layer["ff"](layer["ln2"](h))
        return h * node_mask.unsqueeze(-1).to(h.dtype)


class Decoder(nn.Module):
    """h_agg = Attn(h_c, h_o), eq. (6): multi-head attention with the robot's node as the only query.

    Standard MHA (q = W_q h_c, k = W_k h_o, v = W_v h_o, softmax(q.k / sqrt(d_h)) v per head, then W_o), computed
    with the projections folded into the single query: q_h.(W_k,h h) = (W_k,h^T q_h).h, and the weighted sum of
    values is W_v,h (sum_v a_v h_o[v]) + b_v,h since the weights sum to 1. O(N d H), no N x d x d work.
    """

    def __init__(self, d: int, n_heads: int):
        super().__init__()
        self.h = n_heads
        self.q, self.v, self.out = nn.Linear(d, d), nn.Linear(d, d), nn.Linear(d, d)
        self.k = nn.Linear(d, d, bias=False)  # a key bias shifts all of a head's scores equally: no effect

    def forward(self, h_c, h_o, node_mask):
        B, N, d = h_o.shape
        dh = d // self.h
        q = self.q(h_c).view(B, self.h, dh)
        u = torch.einsum("bhe,hed->bhd", q, self.k.weight.view(self.h, dh, d))  # W_k,h^T q_h
        scores = torch.bmm(u, h_o.transpose(1, 2)) / math.sqrt(dh)  # (B, H, N)
        scores = scores.masked_fill(~node_mask.bool().unsqueeze(1), float("-inf"))
        pooled = torch.bmm(scores.softmax(-1), h_o)  # (B, H, d): sum_v a_hv h_o[v]
        heads = torch.einsum("bhd,hed->bhe", pooled, self.v.weight.view(self.h, dh, d)) + self.v.bias.view(self.h, dh)
        return self.out(heads.reshape(B, d))


def masked_categorical(logits, action_mask):
    """Log-probabilities and entropy over valid actions only: masked logits get the dtype's minimum, so their
    probability is exactly 0 and they add nothing to the entropy."""
    logits = logits.masked_fill(~action_mask, torch.finfo(logits.dtype).min)
    logp = logits.log_softmax(-1)
    entropy = -torch.where(action_mask, logp.exp() * logp, 0.0).sum(-1)
    return logits, logp, entropy


def obs_to_tensors(obs: dict, device="cpu") -> dict:
    """A numpy observation dict (one env's, or batched) to a batched dict of tensors."""
    batched = np.ndim(obs["node_mask"]) == 2
    return {
        k: torch.as_tensor(np.asarray(v) if batched else np.asarray(v)[None], device=device)
        for k, v in obs.items()
    }


class Agent(nn.Module):
    """Policy and value over one shared encoder: f_t -> encoder (hybrid: eqs. 2-5) -> decoder (eq. 6) -> eq. (7)
    logits over the action-masked nodes, and a small MLP value head on h_agg."""

    def __init__(self, args: Args):
        super().__init__()
        d = args.embed_dim
        self.encoder, self.alpha = args.encoder, args.alpha
        self.metric_features = args.metric_features
        self.embed = TypeEncoder(8 if args.metric_features else 6, d)  # f_t
        if args.encoder == "hybrid":
            self.global_attn = GlobalAttention(d, args.beta)
        if args.encoder in ("hybrid", "gcn"):
            self.gcn = GCN(d, args.gcn_layers)
        if args.encoder == "mha":
            self.mha = MHAEncoder(d, args.n_heads, args.mha_layers, args.mha_mask)
        self.decoder = Decoder(d, args.n_heads)
        self.pointer = layer_init(nn.Linear(d, d), std=0.01)  # small: the first policy is near uniform
        self.critic = nn.Sequential(layer_init(nn.Linear(d, d)), nn.Tanh(), layer_init(nn.Linear(d, 1), std=1.0))

    def encode(self, obs: dict):
        """h_o (B, n, d) and h_agg (B, d) over the first n node slots, n = the batch's last real node + 1."""
        node_mask = obs["node_mask"].bool()
        n = int(node_mask.any(0).nonzero().max()) + 1 if node_mask.any() else 1
        em = obs["edge_mask"].bool()
        e = int(em.any(0).nonzero().max()) + 1 if em.any() else 1
        node_mask, edge_index, edge_mask = node_mask[:, :n], obs["edge_index"][:, :, :e], em[:, :e]
        robot = obs["robot_index"].long().view(-1)
        x = node_input_features(
            obs["node_features"][:, :n].float(), obs["node_type"][:, :n], node_mask, obs["node_dist"][:, :n].float(),
            robot, self.metric_features,
        )
        h0 = self.embed(x, obs["node_type"][:, :n], node_mask)
        if self.encoder == "hybrid":
            h_g = self.global_attn(h0, node_mask)  # eqs. (2)-(4)
            h_local = self.gcn(h0, gcn_operator(edge_index, edge_mask, n), node_mask)
            h_o = torch.lerp(h_g, h_local, self.alpha)  # eq. (5): (1 - alpha) h_g + alpha GN(h0, A)
        elif self.encoder == "gcn":
            h_o = self.gcn(h0, gcn_operator(edge_index, edge_mask, n), node_mask)  # eq. (5) with alpha = 1
        else:
            h_o = self.mha(h0, edge_index, edge_mask, node_mask)
        h_c = h_o.gather(1, robot.view(-1, 1, 1).expand(-1, 1, h_o.shape[-1])).squeeze(1)
        h_agg = self.decoder(h_c, h_o, node_mask)  # eq. (6)
        return h_o, h_agg

    def get_value(self, obs: dict):
        return self.critic(self.encode(obs)[1])

    def policy(self, obs: dict):
        """Masked logits (B, max_nodes), log-probabilities, entropy and value."""
        h_o, h_agg = self.encode(obs)
        B, n, d = h_o.shape
        # eq. (7): logits(v) = h_agg^T h_o[v], through a learned bilinear map (single-head attention scores)
        scores = torch.bmm(h_o, self.pointer(h_agg).unsqueeze(-1)).squeeze(-1) / math.sqrt(d)
        logits = torch.full((B, obs["action_mask"].shape[1]), torch.finfo(scores.dtype).min, dtype=scores.dtype,
                            device=scores.device)
        logits[:, :n] = scores
        action_mask = obs["action_mask"].bool()
        # an observation without a valid action (never produced by the env) falls back to its real nodes
        action_mask = torch.where(action_mask.any(1, keepdim=True), action_mask, obs["node_mask"].bool())
        logits, logp, entropy = masked_categorical(logits, action_mask)
        return logits, logp, entropy, self.critic(h_agg)

    def get_action_and_value(self, obs: dict, action=None):
        logits, logp, entropy, value = self.policy(obs)
        if action is None:
            action = torch.distributions.Categorical(logits=logits).sample()
        return action, logp.gather(1, action.long().view(-1, 1)).squeeze(1), entropy, value

    @torch.no_grad()
    def act(self, obs: dict, greedy: bool = True) -> np.ndarray:
        """Actions for a numpy observation (one env's: returns shape (), or batched: (B,))."""
        device = next(self.parameters()).device
        logits, _, _, _ = self.policy(obs_to_tensors(obs, device))
        if greedy:
            action = logits.argmax(-1)
        else:
            action = torch.distributions.Categorical(logits=logits).sample()
        action = action.cpu().numpy()
        return action if np.ndim(obs["node_mask"]) == 2 else action[0]


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read, is not ours, or does not fit the requested run."""


def save_checkpoint(path: str, payload: dict) -> None:
    """Atomic write: a temp file in the same directory, flushed to disk, then os.replace."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), prefix=".ckpt-", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a checkpoint is an ordinary file
        with os.fdopen(fd, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def load_checkpoint(path: str, device="cpu") -> dict:
    """Read and validate a checkpoint (weights_only: nothing in it is executed)."""
    if not os.path.isfile(path):
        raise CheckpointError(f"checkpoint {path!r} does not exist")
    try:
        ckpt = torch.load(path, map_location=device, weights_only=True)
    except Exception as e:  # truncated zip, garbage bytes, foreign pickle ...
        raise CheckpointError(f"checkpoint {path!r} is corrupt or not a ppo_hetgraph checkpoint: {e}") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"checkpoint {path!r} is not a {CHECKPOINT_FORMAT} checkpoint")
    missing = {"model_state_dict", "args", "global_step", "iteration"} - set(ckpt)
    if missing:
        raise CheckpointError(f"checkpoint {path!r} lacks {sorted(missing)}")
    return ckpt


def args_from_dict(d: dict) -> Args:
    known = {f.name for f in fields(Args)}
    unknown = set(d) - known
    if unknown:
        raise CheckpointError(f"checkpoint args have fields this script does not know: {sorted(unknown)}")
    d = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
    return Args(**d)


def default_update_threads() -> int:
    """This process's share of the cores it may run on: all of them, divided among the processes torchrun
    started on this machine (LOCAL_WORLD_SIZE)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, cores // max(1, int(os.environ.get("LOCAL_WORLD_SIZE", "1"))))


def keep_freed_memory() -> bool:
    """Ask glibc to keep freed large blocks for reuse instead of unmapping them.

    A forward over a large graph allocates many (N, 64) float tensors (25 MB each at N = 100,000); by default
    glibc maps every block over 128 KiB fresh and unmaps it on free, so each forward page-faults all of them
    again. Raising the mmap threshold to its maximum (32 MiB) and the trim threshold to 1 GiB lets freed blocks
    be reused: 262 -> 188 ms for the hybrid encoder at 100,000 nodes here (benchmarks/bench_encoder.py), at the
    cost of a resident set that does not shrink between forwards. No-op (False) off glibc.
    """
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    m_trim_threshold, m_top_pad, m_mmap_threshold = -1, -2, -3
    ok = libc.mallopt(m_mmap_threshold, 32 * 1024 * 1024) == 1
    ok = (libc.mallopt(m_trim_threshold, 1 << 30) == 1) and ok
    ok = (libc.mallopt(m_top_pad, 64 << 20) == 1) and ok
    return bool(ok)


def load_policy(path: str, device="cpu"):
    """(agent, args) from a checkpoint, agent in eval mode; CheckpointError on a corrupt or mismatched file.

    Also calls ``keep_freed_memory()`` (a process-wide allocator setting) so repeated forwards stay fast."""
    keep_freed_memory()
    ckpt = load_checkpoint(path, device)
    args = args_from_dict(ckpt["args"])
    agent = Agent(args).to(device)
    try:
        agent.load_state_dict(ckpt["model_state_dict"])
    except RuntimeError as e:
        raise CheckpointError(f"checkpoint {path!r} does not match the network its args describe: {e}") from e
    return agent.eval(), args


def resumed_args(cli: Args, saved: Args) -> Args:
    """The Args of a resumed run: the checkpoint's, with the command line's per-invocation fields, its explicitly
    given run-control fields, and a CheckpointError for any other field it gives a different value."""
    default, merged, clash = Args(), {}, []
    for f in fields(Args):
        c, s, given = getattr(cli, f.name), getattr(saved, f.name), getattr(cli, f.name) != getattr(default, f.name)
        if f.name in INVOCATION_FIELDS or (f.name in RUN_CONTROL_FIELDS and given):
            merged[f.name] = c
        else:
            merged[f.name] = s
            if given and c != s:
                clash.append(f"--{f.name.replace('_', '-')}: checkpoint {s!r}, command line {c!r}")
    if clash:
        raise CheckpointError("the command line does not match the checkpoint it resumes:\n  " + "\n  ".join(clash))
    return Args(**merged)


def all_reduce_gradients(agent: nn.Module, world_size: int, finite: bool) -> bool:
    """Average the ranks' gradients in one flattened buffer (one all-reduce per step). A parameter whose gradient
    is None on every rank stays None (as one process would leave it); a rank whose loss was not finite sends NaN,
    so every rank gets the same non-finite sum and skips the same step. Returns whether the sum is finite."""
    params = list(agent.parameters())
    flat = torch.cat([p.grad.reshape(-1) if p.grad is not None else torch.zeros(p.numel(), device=p.device)
                      for p in params] + [torch.tensor([float(p.grad is not None) for p in params],
                                                       device=params[0].device)])
    if not finite:
        flat.fill_(float("nan"))
    dist.all_reduce(flat, op=dist.ReduceOp.SUM)
    if not bool(torch.isfinite(flat).all()):
        return False
    has_grad = flat[-len(params):]
    offset = 0
    for i, p in enumerate(params):
        g = flat[offset:offset + p.numel()].view_as(p) / world_size
        p.grad = g.clone() if has_grad[i] > 0 else None
        offset += p.numel()
    return True


def guarded_step(agent: nn.Module, optimizer, loss, max_grad_norm: float, world_size: int = 1) -> bool:
    """Backward, clip and step, unless the loss or the gradient is not finite (then nothing changes). With several
    ranks the gradients are averaged first, and all ranks take (or skip) the step together."""
    optimizer.zero_grad(set_to_none=True)
    finite = bool(torch.isfinite(loss))
    if world_size == 1 and not finite:
        return False
    if finite:
        loss.backward()
    if world_size > 1:
        if not all_reduce_gradients(agent, world_size, finite):
            optimizer.zero_grad(set_to_none=True)
            return False
    grad_norm = nn.utils.clip_grad_norm_(agent.parameters(), max_grad_norm)
    if not torch.isfinite(grad_norm):
        optimizer.zero_grad(set_to_none=True)
        return False
    optimizer.step()
    return True


def weights_checksum(agent: nn.Module) -> str:
    """SHA-256 of every parameter's bytes, in state-dict order: equal on ranks that hold equal weights."""
    h = hashlib.sha256()
    for k, v in agent.state_dict().items():
        h.update(k.encode())
        h.update(v.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def weights_are_finite(agent: nn.Module) -> bool:
    return all(bool(torch.isfinite(p).all()) for p in agent.parameters())


IMITATION_KEYS = ("node_features", "node_type", "node_dist", "action_mask")


def imitation_seed(seed: int, k: int) -> int:
    """The k-th expert episode's seed: a stream apart from the PPO episodes' (episode_seed)."""
    return int(np.random.SeedSequence([seed, k, 0x1317]).generate_state(1)[0])


def expert_episode(job: tuple) -> tuple[list, float, bool]:
    """One episode labelled by a classical planner (a worker of --imitate). `job` is (env_id, env kwargs, planner
    name, seed, driver): driver None lets the planner drive; (args dict, state dict) lets that network drive
    (greedy), the planner still labelling every decision (DAgger). Returns the decisions, each the observation
    cut to its real nodes and edges plus the planner's `action`, the `reward` and `end` (the episode terminated
    there), and the episode's distance and completion."""
    from explore_env.planners import make_planner

    env_id, kw, name, seed, driver = job
    agent = None
    if driver is not None:
        torch.set_num_threads(1)
        agent = Agent(args_from_dict(driver[0]))
        agent.load_state_dict(driver[1])
        agent.eval()
    env = gym.make(env_id, **kw)
    planner = make_planner(name)
    obs, info = env.reset(seed=seed)
    planner.reset(env.unwrapped)
    steps, done = [], False
    while not done:
        action = int(planner(env.unwrapped, obs))
        n, e = int(obs["node_mask"].sum()), int(obs["edge_mask"].sum())
        s = {k: obs[k][:n].copy() for k in IMITATION_KEYS}
        s.update(edge_index=obs["edge_index"][:, :e].astype(np.int32), robot_index=int(obs["robot_index"]),
                 action=action)
        if agent is not None:
            action = int(agent.act(obs, greedy=True))
        obs, reward, term, trunc, info = env.step(action)
        s.update(reward=float(reward), end=bool(term))
        steps.append(s)
        done = term or trunc
    env.close()
    return steps, float(info["distance_m"]), bool(info["completed"])


def pad_observations(samples: list, device="cpu") -> dict:
    """Batch trimmed observations (expert_episode's) into the padded tensor dict the Agent reads."""
    B, n = len(samples), max(len(s["node_type"]) for s in samples)
    e = max(1, max(s["edge_index"].shape[1] for s in samples))
    o = dict(node_features=np.zeros((B, n, 4), np.float32), node_type=np.zeros((B, n), np.int64),
             node_mask=np.zeros((B, n), np.int8), node_dist=np.full((B, n), -1.0, np.float32),
             edge_index=np.zeros((B, 2, e), np.int64), edge_mask=np.zeros((B, e), np.int8),
             action_mask=np.zeros((B, n), np.int8), robot_index=np.zeros(B, np.int64))
    for i, s in enumerate(samples):
        k, m = len(s["node_type"]), s["edge_index"].shape[1]
        for key in IMITATION_KEYS:
            o[key][i, :k] = s[key]
        o["node_mask"][i, :k] = 1
        o["edge_index"][i, :, :m] = s["edge_index"]
        o["edge_mask"][i, :m] = 1
        o["robot_index"][i] = s["robot_index"]
    return {k: torch.as_tensor(v, device=device) for k, v in o.items()}


def imitate(args: Args, agent: nn.Module, kw: dict, device, writer, threads: int, progress: bool) -> dict:
    """--imitate: behaviour cloning of a classical planner before PPO (in place on `agent`).

    The expert drives `imitate_episodes` episodes (seeds imitation_seed(seed, k), the training envs' settings at
    `imitate_hz`) in `local_num_envs` worker processes; then `imitate_epochs` shuffled passes of Adam minimise
    cross-entropy of the expert's action (over the action mask) + vf_coef * (V(s) - G)^2, G the discounted return
    (gamma) to the episode's end (a truncated episode's return is cut at the horizon). Each DAgger round then lets
    the network drive new episodes, the expert labels them, and one pass runs over everything collected. Every
    rank under torchrun does the same work on the same data and ends with the same weights. Returns a summary."""
    import multiprocessing

    from tqdm import tqdm

    t0 = time.time()
    torch.set_num_threads(threads)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.imitate_learning_rate, eps=1e-5)
    rng = np.random.default_rng(args.seed)
    samples, log = [], dict(step=0, episode=0)

    def collect(first: int, count: int, driver, desc: str) -> list:
        jobs = [(args.env_id, {**kw, "decision_hz": args.imitate_hz}, args.imitate, imitation_seed(args.seed, k),
                 driver) for k in range(first, first + count)]
        with multiprocessing.get_context().Pool(args.local_num_envs) as pool:
            episodes = list(tqdm(pool.imap(expert_episode, jobs), total=len(jobs), desc=desc, unit="ep",
                                 disable=not progress, dynamic_ncols=True))
        for steps, distance, completed in episodes:
            tag = "expert" if driver is None else "student"
            writer.add_scalar(f"imitation/{tag}_travel_distance", distance, log["episode"])
            writer.add_scalar(f"imitation/{tag}_completed", float(completed), log["episode"])
            log["episode"] += 1
            g = 0.0
            for s in reversed(steps):
                g = s["reward"] + args.gamma * g * (not s["end"])
                s["return"] = g
            samples.extend(steps)
        return episodes

    def fit(epochs: int, desc: str) -> None:
        mb = min(args.local_minibatch_size, len(samples))
        per_epoch = len(samples) // mb
        total = epochs * per_epoch
        bar = tqdm(total=total, desc=desc, unit="mb", disable=not progress, dynamic_ncols=True)
        ce_sum, acc_sum, n_sum = 0.0, 0.0, 0
        for k in range(total):
            if k % per_epoch == 0:
                order = rng.permutation(len(samples))
            optimizer.param_groups[0]["lr"] = args.imitate_learning_rate * (1.0 - k / total)
            b = k % per_epoch
            batch = [samples[j] for j in order[b * mb:(b + 1) * mb]]
            obs = pad_observations(batch, device)
            expert = torch.as_tensor([s["action"] for s in batch], device=device)
            target = torch.as_tensor([s["return"] for s in batch], dtype=torch.float32, device=device)
            logits, logp, _, value = agent.policy(obs)
            ce = -logp.gather(1, expert.view(-1, 1)).mean()
            v_loss = ((value.view(-1) - target) ** 2).mean()
            guarded_step(agent, optimizer, ce + args.vf_coef * v_loss, args.max_grad_norm)
            ce_sum += ce.item()
            acc_sum += (logits.argmax(-1) == expert).float().mean().item()
            n_sum += 1
            log["step"] += 1
            if n_sum == 20 or k == total - 1:
                writer.add_scalar("imitation/cross_entropy", ce_sum / n_sum, log["step"])
                writer.add_scalar("imitation/accuracy", acc_sum / n_sum, log["step"])
                writer.add_scalar("imitation/value_loss", v_loss.item(), log["step"])
                bar.set_postfix(ce=f"{ce_sum / n_sum:.3f}", acc=f"{acc_sum / n_sum:.2f}", refresh=False)
                ce_sum, acc_sum, n_sum = 0.0, 0.0, 0
            bar.update(1)
        bar.close()

    episodes = collect(0, args.imitate_episodes, None, f"{args.imitate} episodes")
    collect_s = time.time() - t0
    fit(args.imitate_epochs, "imitation")
    student = []
    for r in range(args.imitate_dagger_rounds):
        driver = (asdict(args), {k: v.detach().cpu() for k, v in agent.state_dict().items()})
        first = args.imitate_episodes + r * args.imitate_dagger_episodes
        student += collect(first, args.imitate_dagger_episodes, driver, f"DAgger round {r + 1} episodes")
        fit(1, f"DAgger round {r + 1}")
    torch.set_num_threads(args.torch_threads)
    summary = dict(decisions=len(samples), episodes=len(episodes), completed=sum(c for _, _, c in episodes),
                   expert_mean_distance_m=float(np.mean([d for _, d, _ in episodes])),
                   student_episodes=len(student), student_completed=sum(c for _, _, c in student),
                   student_mean_distance_m=float(np.mean([d for _, d, _ in student])) if student else None,
                   collect_s=collect_s, wall_s=time.time() - t0)
    print(f"ppo_hetgraph: imitated {args.imitate}: {summary['decisions']} decisions; expert {len(episodes)} episodes "
          f"({summary['completed']} completed, mean {summary['expert_mean_distance_m']:.0f} m, {collect_s:.0f} s), "
          f"{args.imitate_epochs} passes"
          + (f", {args.imitate_dagger_rounds} DAgger rounds (network-driven: {len(student)} episodes, "
             f"{summary['student_completed']} completed, mean {summary['student_mean_distance_m']:.0f} m)"
             if student else "")
          + f"; {summary['wall_s']:.0f} s in all", file=sys.stderr)
    return summary


class NullWriter:
    """The SummaryWriter of the ranks other than 0: only rank 0 logs."""

    def add_scalar(self, *args, **kwargs):
        pass

    add_text = add_scalar
    close = add_scalar


def exploration_rate(coverage_gain: float, distance_m: float) -> float:
    """charts/exploration_rate: coverage gained in an episode (fraction of the reachable free area) per metre
    driven, x100: percent of the map per metre."""
    return 100.0 * coverage_gain / distance_m if distance_m > 0 else 0.0


def evaluate(args: Args) -> dict:
    """--eval-checkpoint: greedy episodes per scene; prints the paper's Table I metrics.

    The graph kind, action mask and node budget are the checkpoint's (they define what the policy saw); the world
    (scenes, resolution, sensor, goal, map size, decision frequency) is this command line's.
    """
    agent, train_args = load_policy(args.eval_checkpoint)
    hz = args.eval_decision_hz
    print(f"checkpoint {args.eval_checkpoint}: encoder={train_args.encoder} graph={train_args.graph}, "
          f"{train_args.total_timesteps} training steps; evaluating at {'full traversal' if hz is None else f'{hz} Hz'}, "
          f"map side {args.eval_map_side_m or 'paper default'} m, {args.eval_episodes} greedy episodes per scene")
    print(f"{'scene':<11} {'done':>5} {'coverage':>8} {'runtime_s':>9} {'expl_time_s':>15} {'distance_m':>15} "
          f"{'velocity':>8}")
    world = Args(**{**asdict(args), "graph": train_args.graph, "action_mask": train_args.action_mask,
                    "max_nodes": train_args.max_nodes})
    results = {}
    for scene in args.scenes:
        env = gym.make(args.env_id, **{**env_kwargs(world, args.eval_map_side_m), "scene": scene, "decision_hz": hz})
        rows = []
        for e in range(args.eval_episodes):
            obs, info = env.reset(seed=episode_seed(args.seed, e))
            runtime_s, done = 0.0, False
            while not done:
                t0 = time.perf_counter()
                action = agent.act(obs, greedy=True)
                policy_s = time.perf_counter() - t0
                obs, _, term, trunc, info = env.step(int(action))
                runtime_s += policy_s + env.unwrapped.last_compute_s  # one decision: graph update + network
                done = term or trunc
            rows.append((info["completed"], info["coverage"], runtime_s / max(info["decisions"], 1),
                         info["exploration_time_s"], info["distance_m"]))
        env.close()
        r = np.array(rows, dtype=np.float64)
        velocity = r[:, 4].mean() / max(r[:, 3].mean(), 1e-9)
        results[scene] = dict(
            completed=r[:, 0].mean(), coverage=r[:, 1].mean(), runtime_s=r[:, 2].mean(),
            exploration_time_s=(r[:, 3].mean(), r[:, 3].std()), distance_m=(r[:, 4].mean(), r[:, 4].std()),
            velocity_mps=velocity,
        )
        print(f"{scene:<11} {r[:, 0].mean():5.0%} {r[:, 1].mean():8.3f} {r[:, 2].mean():9.4f} "
              f"{r[:, 3].mean():8.1f}±{r[:, 3].std():6.1f} {r[:, 4].mean():8.1f}±{r[:, 4].std():6.1f} {velocity:8.3f}")
    return results


# Resuming exactly. Checkpoints are written at iteration boundaries and hold the weights, the optimiser, the step,
# iteration and episode counters, the per-env episode bookkeeping (index, stage, return so far), the last
# observation, the RNG states (python, numpy, torch) and each env's full state (its unwrapped object, pickled).
# A resumed run rebuilds its envs from those states, so it continues mid-episode with the same maps, poses and
# env RNGs, and on CPU with the same seed ends with the same weights as a run that was never stopped. Episodes
# are reset here (autoreset disabled), each with a seed derived from (seed, episode index) only. An env that
# cannot be pickled only costs exactness: the resumed run then starts fresh episodes.
#
# Scaling out. Under torchrun (WORLD_SIZE > 1) each rank steps local_num_envs envs, whose episodes are seeded from
# seed + rank * RANK_SEED_OFFSET, starts from rank 0's weights, computes its own rollout and GAE, and averages the
# gradients with one all-reduce of a flattened buffer per minibatch; the target_kl stop uses the ranks' mean KL and
# a non-finite loss on any rank skips the step on all, so the ranks never disagree (or deadlock). Only rank 0 logs,
# tracks and saves. --resume is single-process only: a torchrun run's checkpoint resumes in one process, with rank
# 0's envs (not exactly: the iteration count carries over, at the single process's batch size).
if __name__ == "__main__":
    args = tyro.cli(Args)
    keep_freed_memory()
    if args.eval_checkpoint:
        try:
            evaluate(args)
        except CheckpointError as e:
            sys.exit(f"ppo_hetgraph: {e}")
        sys.exit(0)

    # torchrun sets WORLD_SIZE, RANK and LOCAL_RANK; without them this is one process, as before
    world_size, rank = int(os.environ.get("WORLD_SIZE", "1")), int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    if world_size > 1 and args.resume:
        sys.exit("ppo_hetgraph: --resume is single-process only (a checkpoint holds rank 0's envs alone); "
                 "run it without torchrun")
    resume, state = None, None
    if args.resume and args.init_from:
        sys.exit("ppo_hetgraph: give --resume (continue a run) or --init-from (a new run from its weights), not both")
    if args.imitate and args.init_from:
        sys.exit("ppo_hetgraph: give --imitate (start from a planner's behaviour) or --init-from (from a "
                 "checkpoint's weights), not both")
    init_weights = None
    if args.init_from:
        try:
            init_agent, saved = load_policy(args.init_from)  # also checks that its weights fit its own network
        except CheckpointError as e:
            sys.exit(f"ppo_hetgraph: {e}")
        clash = [f"--{f.replace('_', '-')}: checkpoint {getattr(saved, f)!r}, command line {getattr(args, f)!r}"
                 for f in NETWORK_FIELDS if getattr(saved, f) != getattr(args, f)]
        if clash:
            sys.exit(f"ppo_hetgraph: --init-from {args.init_from!r} holds another network:\n  " + "\n  ".join(clash))
        init_weights = init_agent.state_dict()
    if args.resume:
        try:
            resume = load_checkpoint(args.resume)
            missing = {"optimizer_state_dict", "episodes_started", "episodes_finished", "skipped_updates",
                       "torch_rng_state", "resume_state"} - set(resume)
            if missing:
                raise CheckpointError(f"checkpoint {args.resume!r} holds a policy but not a run to resume: "
                                      f"it lacks {sorted(missing)}")
            try:
                state = pickle.loads(resume["resume_state"])
            except Exception as e:
                raise CheckpointError(f"checkpoint {args.resume!r} has a corrupt resume state: {e}") from e
            args = resumed_args(args, args_from_dict(resume["args"]))
        except CheckpointError as e:
            sys.exit(f"ppo_hetgraph: {e}")
    if args.stage is not None and args.stage not in (1, 2, 3, 4):
        sys.exit(f"ppo_hetgraph: --stage must be 1, 2, 3 or 4, got {args.stage}")
    lo, hi = args.map_side_m
    if not 0 < lo <= hi < math.inf:
        sys.exit(f"ppo_hetgraph: --map-side-m takes LO HI with 0 < LO <= HI, got {lo} {hi}")
    for name in ("total_timesteps", "num_steps", "num_minibatches", "update_epochs", "save_every",
                 "max_skipped_updates", "torch_threads", "update_threads", "imitate_episodes", "imitate_epochs",
                 "imitate_dagger_episodes"):
        if getattr(args, name) is not None and getattr(args, name) < 1:  # update_threads None: the default
            sys.exit(f"ppo_hetgraph: --{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.imitate_hz is not None and not 0 < args.imitate_hz < math.inf:
        sys.exit(f"ppo_hetgraph: --imitate-hz must be a positive frequency or None, got {args.imitate_hz}")
    if args.imitate_dagger_rounds < 0:
        sys.exit(f"ppo_hetgraph: --imitate-dagger-rounds must be at least 0, got {args.imitate_dagger_rounds}")
    if not 0 < args.anchor_coef < math.inf:
        sys.exit(f"ppo_hetgraph: --anchor-coef must be a positive finite weight, got {args.anchor_coef}")
    if not args.imitate_learning_rate > 0:
        sys.exit(f"ppo_hetgraph: --imitate-learning-rate must be positive, got {args.imitate_learning_rate}")
    if not (0 < args.gamma <= 1 and 0 <= args.gae_lambda <= 1):
        sys.exit(f"ppo_hetgraph: --gamma must be in (0, 1] and --gae-lambda in [0, 1], got {args.gamma} and "
                 f"{args.gae_lambda}")
    args.world_size = world_size
    if args.local_num_envs is not None:
        args.num_envs = args.local_num_envs * world_size
    elif args.num_envs % world_size:
        sys.exit(f"ppo_hetgraph: --num-envs {args.num_envs} does not split over {world_size} ranks; "
                 f"give --local-num-envs")
    args.local_num_envs = args.num_envs // world_size
    if args.local_num_envs < 1:
        sys.exit(f"ppo_hetgraph: --num-envs / --local-num-envs must be at least 1, got {args.local_num_envs}")
    args.batch_size = int(args.num_envs * args.num_steps)
    args.minibatch_size = int(args.batch_size // args.num_minibatches)
    args.local_batch_size = int(args.local_num_envs * args.num_steps)
    args.local_minibatch_size = int(args.local_batch_size // args.num_minibatches)
    if args.local_minibatch_size < 1:
        sys.exit(f"ppo_hetgraph: --num-minibatches {args.num_minibatches} is more than the {args.local_batch_size} "
                 f"transitions of a rank's rollout")
    side = args.map_side_m[0] if args.map_side_m[0] == args.map_side_m[1] else tuple(args.map_side_m)
    kw = env_kwargs(args, side)
    try:  # the env checks its own arguments: a bad one fails here, with the env's message, not in a worker
        gym.make(args.env_id, **kw).close()
    except ValueError as e:
        sys.exit(f"ppo_hetgraph: bad environment argument: {e}")
    args.num_iterations = max(1, args.total_timesteps // args.batch_size)
    if args.resume:
        ckpt_path = args.resume
        run_dir = os.path.dirname(os.path.abspath(args.resume))
        run_name = os.path.basename(run_dir)
    else:
        run_name = f"{args.env_id.split('/')[-1]}__{args.exp_name}__{args.seed}__{int(time.time())}"
        run_dir = os.path.join("runs", run_name)
        ckpt_path = os.path.join(run_dir, "checkpoint.pt")
    is_main_process = rank == 0  # only rank 0 logs, tracks and saves
    use_cuda = torch.cuda.is_available() and args.cuda
    if world_size > 1:
        dist.init_process_group(backend=args.backend or ("nccl" if use_cuda else "gloo"))
        if use_cuda:
            torch.cuda.set_device(local_rank)
        print(f"ppo_hetgraph: rank {rank} of {world_size}, {args.local_num_envs} envs, backend "
              f"{dist.get_backend()}", file=sys.stderr)

    if args.track and is_main_process:
        import wandb

        wandb.init(
            project=args.wandb_project_name, entity=args.wandb_entity, sync_tensorboard=True, config=vars(args),
            name=run_name, monitor_gym=False, save_code=True, mode=args.wandb_mode,
        )
    writer = SummaryWriter(run_dir) if is_main_process else NullWriter()
    writer.add_text(
        "hyperparameters",
        "|param|value|\n|-|-|\n%s" % ("\n".join([f"|{key}|{value}|" for key, value in vars(args).items()])),
    )

    # TRY NOT TO MODIFY: seeding
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = args.torch_deterministic
    torch.set_num_threads(args.torch_threads)
    update_threads = args.update_threads or default_update_threads()
    device = torch.device(f"cuda:{local_rank}" if world_size > 1 and use_cuda else "cuda" if use_cuda else "cpu")
    env_seed = args.seed + rank * RANK_SEED_OFFSET  # rank r's episodes; rank 0 (and one process): args.seed

    # env setup: autoreset is disabled and finished envs are reset below, so every stored step is a real
    # transition (gymnasium 1.x's NEXT_STEP autoreset step never enters the rollout)
    env_states = state["env_states"] if state is not None and state["env_states"] else [None] * args.local_num_envs
    envs_picklable = False
    if args.save_model:  # probe in this process: a worker asked to pickle an unpicklable env would die
        probe = gym.make(args.env_id, **kw)
        probe.reset(seed=args.seed)
        try:
            pickle.dumps(probe.unwrapped)
            envs_picklable = True
        except Exception as e:
            print(f"ppo_hetgraph: the env does not pickle ({e}); a resumed run will start fresh episodes")
        probe.close()
    vector_env = gym.vector.AsyncVectorEnv if args.async_envs else gym.vector.SyncVectorEnv
    envs = vector_env([make_env(args.env_id, kw, env_states[i], args.anchor) for i in range(args.local_num_envs)],
                      autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    assert isinstance(envs.single_action_space, gym.spaces.Discrete), "only discrete action space is supported"

    agent = Agent(args).to(device)
    if init_weights is not None:
        agent.load_state_dict(init_weights)  # the same network: NETWORK_FIELDS agree with the checkpoint's
    if args.imitate and resume is None:  # a resumed run already holds the weights it imitated its way to
        imitate(args, agent, kw, device, writer, update_threads, args.progress_bar and is_main_process)
        if args.save_model and is_main_process:  # the cloned policy before PPO, for comparison (policy only)
            save_checkpoint(os.path.join(run_dir, "imitation.pt"), dict(
                format=CHECKPOINT_FORMAT, model_state_dict=agent.state_dict(), args=asdict(args), global_step=0,
                iteration=0))
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    if world_size > 1:
        # every rank built the same weights from the same seed; broadcast rank 0's anyway, then give each rank
        # its own action-sampling and minibatch-shuffling streams
        flat = nn.utils.parameters_to_vector(agent.parameters())
        dist.broadcast(flat, src=0)
        nn.utils.vector_to_parameters(flat, agent.parameters())
        random.seed(env_seed)
        np.random.seed(env_seed % 2**32)
        torch.manual_seed(env_seed)

    # ALGO Logic: Storage setup (the action masks are part of the stored observations)
    obs_space = envs.single_observation_space
    obs_buf = {
        k: torch.zeros((args.num_steps, args.local_num_envs) + obs_space[k].shape,
                       dtype=torch.from_numpy(np.zeros(0, obs_space[k].dtype)).dtype, device=device)
        for k in obs_space.keys()
    }
    actions = torch.zeros((args.num_steps, args.local_num_envs), dtype=torch.long, device=device)
    logprobs = torch.zeros((args.num_steps, args.local_num_envs), device=device)
    rewards = torch.zeros((args.num_steps, args.local_num_envs), device=device)
    ends = torch.zeros((args.num_steps, args.local_num_envs), device=device)  # this transition ended its episode
    bootstrap = torch.zeros((args.num_steps, args.local_num_envs), device=device)  # V(s') at an end: 0, or V(final obs)
    values = torch.zeros((args.num_steps, args.local_num_envs), device=device)
    labels = torch.zeros((args.num_steps, args.local_num_envs), dtype=torch.long, device=device)  # --anchor's

    def start_episodes(mask, obs, global_step, episodes_started, ep):
        """Reset the envs in `mask` into the next episodes: each gets its index's seed and its curriculum stage's
        decision period (Algorithm 1, line 5). Returns the merged observation and the new episode count."""
        idx = np.flatnonzero(mask)
        for n, i in enumerate(idx):
            ep["index"][i] = episodes_started + n
            # rank r's k-th episode stands for episode k * world_size + r of the whole run
            ep["stage"][i] = curriculum_stage(args, (episodes_started + n) * world_size + rank, global_step)
        hz_of = {i: STAGE_HZ[ep["stage"][i] - 1] for i in idx}
        for hz in dict.fromkeys(hz_of.values()):  # one masked reset per decision period
            sub = np.zeros(args.local_num_envs, dtype=bool)
            sub[[i for i in idx if hz_of[i] == hz]] = True
            seeds = [episode_seed(env_seed, int(ep["index"][i])) if sub[i] else None
                     for i in range(args.local_num_envs)]
            o, info = envs.reset(seed=seeds, options={"reset_mask": sub, "decision_hz": hz})
            obs = o if obs is None else {k: np.where(sub.reshape((-1,) + (1,) * (v.ndim - 1)), o[k], v)
                                         for k, v in obs.items()}
            for i in np.flatnonzero(sub):
                if info["decision_hz"][i] != (-1.0 if hz is None else hz):
                    raise RuntimeError(f"env {i} reset at {info['decision_hz'][i]} Hz, asked for {hz}")
                ep["start_coverage"][i] = info["coverage"][i]
                if args.anchor:
                    ep["label"][i] = info["planner_action"][i]
        ep["ret"][idx], ep["len"][idx] = 0.0, 0
        return obs, episodes_started + len(idx)

    def checkpoint(iteration):
        """Everything a resumed run needs to go on as if it had never stopped (see "Resuming exactly"). Weights
        that are not finite are never written: the last good checkpoint stays."""
        if not weights_are_finite(agent):
            print(f"ppo_hetgraph: iteration {iteration}: the weights are not finite; {ckpt_path} is not overwritten",
                  file=sys.stderr)
            return
        env_states = [pickle.dumps(e, protocol=pickle.HIGHEST_PROTOCOL) for e in envs.get_attr("unwrapped")] \
            if envs_picklable else None
        blob = pickle.dumps(dict(env_states=env_states, next_obs=next_obs, episode=ep, python_rng=random.getstate(),
                                 numpy_rng=np.random.get_state()), protocol=pickle.HIGHEST_PROTOCOL)
        save_checkpoint(ckpt_path, dict(
            format=CHECKPOINT_FORMAT, model_state_dict=agent.state_dict(), optimizer_state_dict=optimizer.state_dict(),
            args=asdict(args), global_step=global_step, iteration=iteration, episodes_started=episodes_started,
            episodes_finished=episodes_finished, skipped_updates=skipped_updates,
            torch_rng_state=torch.get_rng_state(), resume_state=blob,
        ))

    # TRY NOT TO MODIFY: start the game
    n_local = args.local_num_envs
    ep = dict(ret=np.zeros(n_local), len=np.zeros(n_local, dtype=np.int64), index=np.zeros(n_local, dtype=np.int64),
              stage=np.ones(n_local, dtype=np.int64), start_coverage=np.zeros(n_local),
              label=np.full(n_local, -1, dtype=np.int64))  # label: --anchor's choice at next_obs
    global_step, iteration, episodes_started, episodes_finished = 0, 0, 0, 0
    skipped_updates, consecutive_skips, last_return = 0, 0, float("nan")
    if resume is not None:
        try:
            agent.load_state_dict(resume["model_state_dict"])
            optimizer.load_state_dict(resume["optimizer_state_dict"])
        except (RuntimeError, ValueError, KeyError) as e:
            envs.close()
            sys.exit(f"ppo_hetgraph: checkpoint {args.resume!r} does not fit this network and optimiser: {e}")
        global_step, iteration = resume["global_step"], resume["iteration"]
        episodes_started, episodes_finished = resume["episodes_started"], resume["episodes_finished"]
        skipped_updates = resume["skipped_updates"]
        torch.set_rng_state(resume["torch_rng_state"])
        random.setstate(state["python_rng"])
        np.random.set_state(state["numpy_rng"])
        ep = state["episode"]
    if resume is not None and state["env_states"]:
        next_obs = state["next_obs"]  # the envs were rebuilt mid-episode from their pickled states
    else:
        if resume is not None:
            print("ppo_hetgraph: the checkpoint holds no env states; resuming with fresh episodes (not exact)")
        next_obs, episodes_started = start_episodes(np.ones(args.local_num_envs, bool), None, global_step,
                                                    episodes_started, ep)

    pbar = None
    if args.progress_bar and is_main_process:
        from tqdm import tqdm

        pbar = tqdm(total=args.num_iterations * args.batch_size, initial=global_step, unit="step", dynamic_ncols=True)
    start_time, start_step, first_iteration, saved_iteration = time.time(), global_step, iteration + 1, iteration
    stopped_early = False
    while iteration < args.num_iterations:
        finished_all = episodes_finished  # episodes ended on all ranks: they must agree on when to stop
        if world_size > 1 and args.total_episodes:
            t = torch.tensor([episodes_finished], dtype=torch.float64, device=device)
            dist.all_reduce(t, op=dist.ReduceOp.SUM)
            finished_all = int(t.item())
        if args.total_episodes and finished_all >= args.total_episodes:
            break
        if args.exit_after_iterations and iteration - first_iteration + 1 >= args.exit_after_iterations:
            break
        iteration += 1
        # Annealing the rate (and --anchor's weight) if instructed to do so.
        frac = 1.0 - (iteration - 1.0) / args.num_iterations
        if args.total_episodes:
            frac = min(frac, 1.0 - finished_all / args.total_episodes)
        if args.anneal_lr:
            optimizer.param_groups[0]["lr"] = frac * args.learning_rate
        anchor_coef = 0.0 if not args.anchor else args.anchor_coef * (frac if args.anchor_anneal else 1.0)

        for step in range(0, args.num_steps):
            global_step += args.num_envs
            obs_t = obs_to_tensors(next_obs, device)
            for k in obs_buf:
                obs_buf[k][step] = obs_t[k]

            # ALGO LOGIC: action logic
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(obs_t)
                values[step] = value.flatten()
            actions[step] = action
            logprobs[step] = logprob
            if args.anchor:
                labels[step] = torch.as_tensor(ep["label"], device=device)

            # TRY NOT TO MODIFY: execute the game and log data.
            next_obs, reward, terminations, truncations, infos = envs.step(action.cpu().numpy())
            done = np.logical_or(terminations, truncations)
            rewards[step] = torch.as_tensor(reward, dtype=torch.float32, device=device)
            ends[step] = torch.as_tensor(done, dtype=torch.float32, device=device)
            bootstrap[step] = 0.0
            ep["ret"] += reward
            ep["len"] += 1
            if args.anchor:
                ep["label"] = np.where(done, -1, infos["planner_action"]).astype(np.int64)
            if done.any():
                time_limit = np.logical_and(truncations, ~terminations)
                if time_limit.any():  # a truncated episode bootstraps from the value of its final observation
                    with torch.no_grad():
                        v_final = agent.get_value(obs_to_tensors(next_obs, device)).flatten()
                    bootstrap[step] = torch.where(torch.as_tensor(time_limit, device=device), v_final, 0.0)
                for i in np.flatnonzero(done):
                    episodes_finished += 1
                    last_return = float(ep["ret"][i])
                    cov, dist_m = infos["coverage"][i], infos["distance_m"][i]
                    writer.add_scalar("charts/episodic_return", last_return, global_step)
                    writer.add_scalar("charts/episodic_length", ep["len"][i], global_step)
                    writer.add_scalar("charts/coverage", cov, global_step)
                    writer.add_scalar("charts/travel_distance", dist_m, global_step)
                    writer.add_scalar("charts/exploration_time", infos["exploration_time_s"][i], global_step)
                    writer.add_scalar("charts/exploration_rate",
                                      exploration_rate(cov - ep["start_coverage"][i], dist_m), global_step)
                    writer.add_scalar("charts/completed", float(infos["completed"][i]), global_step)
                    writer.add_scalar("charts/decision_hz", infos["decision_hz"][i], global_step)
                next_obs, episodes_started = start_episodes(done, next_obs, global_step, episodes_started, ep)
            if pbar is not None:
                pbar.update(args.num_envs)
                pbar.set_postfix(stage=int(ep["stage"].max()), episodes=episodes_finished, ret=f"{last_return:.2f}",
                                 refresh=False)

        # bootstrap value if not done; GAE over each transition's own end flag and bootstrap value
        with torch.no_grad():
            next_value = agent.get_value(obs_to_tensors(next_obs, device)).reshape(1, -1)
            advantages = torch.zeros_like(rewards).to(device)
            lastgaelam = 0
            for t in reversed(range(args.num_steps)):
                nextvalues = next_value if t == args.num_steps - 1 else values[t + 1]
                nextvalues = torch.where(ends[t].bool(), bootstrap[t], nextvalues)
                delta = rewards[t] + args.gamma * nextvalues - values[t]
                advantages[t] = lastgaelam = delta + args.gamma * args.gae_lambda * (1.0 - ends[t]) * lastgaelam
            returns = advantages + values

        # flatten the batch
        b_obs = {k: v.reshape((-1,) + v.shape[2:]) for k, v in obs_buf.items()}
        b_logprobs = logprobs.reshape(-1)
        b_actions = actions.reshape(-1)
        b_advantages = advantages.reshape(-1)
        b_returns = returns.reshape(-1)
        b_values = values.reshape(-1)
        b_labels = labels.reshape(-1)

        # Optimizing the policy and value network; the env workers are idle until the next rollout, so the
        # update may use their cores (same seed, same thread counts: the same curve)
        torch.set_num_threads(update_threads)
        b_inds = np.arange(args.local_batch_size)
        clipfracs, anchor_ce_sum, anchor_agree_sum, anchor_n = [], 0.0, 0.0, 0
        for epoch in range(args.update_epochs):
            np.random.shuffle(b_inds)
            for start in range(0, args.local_batch_size, args.local_minibatch_size):
                end = start + args.local_minibatch_size
                mb_inds = torch.as_tensor(b_inds[start:end], device=device)

                _, logp_all, entropy, newvalue = agent.policy({k: v[mb_inds] for k, v in b_obs.items()})
                newlogprob = logp_all.gather(1, b_actions[mb_inds].view(-1, 1)).squeeze(1)
                logratio = newlogprob - b_logprobs[mb_inds]
                ratio = logratio.exp()

                with torch.no_grad():
                    # calculate approx_kl http://joschu.net/blog/kl-approx.html
                    old_approx_kl = (-logratio).mean()
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs += [((ratio - 1.0).abs() > args.clip_coef).float().mean().item()]

                mb_advantages = b_advantages[mb_inds]
                if args.norm_adv:
                    mb_advantages = (mb_advantages - mb_advantages.mean()) / (mb_advantages.std() + 1e-8)

                # Policy loss
                pg_loss1 = -mb_advantages * ratio
                pg_loss2 = -mb_advantages * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)
                pg_loss = torch.max(pg_loss1, pg_loss2).mean()

                # Value loss
                newvalue = newvalue.view(-1)
                if args.clip_vloss:
                    v_loss_unclipped = (newvalue - b_returns[mb_inds]) ** 2
                    v_clipped = b_values[mb_inds] + torch.clamp(
                        newvalue - b_values[mb_inds],
                        -args.clip_coef,
                        args.clip_coef,
                    )
                    v_loss_clipped = (v_clipped - b_returns[mb_inds]) ** 2
                    v_loss_max = torch.max(v_loss_unclipped, v_loss_clipped)
                    v_loss = 0.5 * v_loss_max.mean()
                else:
                    v_loss = 0.5 * ((newvalue - b_returns[mb_inds]) ** 2).mean()

                entropy_loss = entropy.mean()
                loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef
                if args.anchor:  # cross-entropy of the planner's choice at the states the policy visited
                    mb_labels = b_labels[mb_inds]
                    anchor_ce = -logp_all.gather(1, mb_labels.view(-1, 1)).mean()
                    loss = loss + anchor_coef * anchor_ce
                    anchor_ce_sum += anchor_ce.item()
                    anchor_agree_sum += (logp_all.argmax(-1) == mb_labels).float().mean().item()
                    anchor_n += 1

                # a non-finite loss or gradient is counted and skipped, never applied to the weights
                if guarded_step(agent, optimizer, loss, args.max_grad_norm, world_size):
                    consecutive_skips = 0
                else:
                    skipped_updates += 1
                    consecutive_skips += 1
                    if consecutive_skips >= args.max_skipped_updates:
                        stopped_early = True
                        break
            if stopped_early:
                break
            if args.target_kl is not None:
                if world_size > 1:  # all ranks stop on the same, averaged KL: never one rank alone
                    dist.all_reduce(approx_kl, op=dist.ReduceOp.SUM)
                    approx_kl /= world_size
                if approx_kl > args.target_kl:
                    break

        torch.set_num_threads(args.torch_threads)
        if stopped_early:
            writer.add_scalar("charts/skipped_updates", skipped_updates, global_step)
            print(f"ppo_hetgraph: stopping at iteration {iteration}: {consecutive_skips} consecutive updates had a "
                  f"non-finite loss or gradient and were skipped; the last good checkpoint is "
                  f"{ckpt_path if os.path.exists(ckpt_path) else '(none was written)'}", file=sys.stderr)
            break

        y_pred, y_true = b_values.cpu().numpy(), b_returns.cpu().numpy()
        var_y = np.var(y_true)
        explained_var = np.nan if var_y == 0 else 1 - np.var(y_true - y_pred) / var_y

        # TRY NOT TO MODIFY: record rewards for plotting purposes
        writer.add_scalar("charts/learning_rate", optimizer.param_groups[0]["lr"], global_step)
        writer.add_scalar("losses/value_loss", v_loss.item(), global_step)
        writer.add_scalar("losses/policy_loss", pg_loss.item(), global_step)
        writer.add_scalar("losses/entropy", entropy_loss.item(), global_step)
        writer.add_scalar("losses/old_approx_kl", old_approx_kl.item(), global_step)
        writer.add_scalar("losses/approx_kl", approx_kl.item(), global_step)
        writer.add_scalar("losses/clipfrac", np.mean(clipfracs), global_step)
        writer.add_scalar("losses/explained_variance", explained_var, global_step)
        if args.anchor and anchor_n:
            writer.add_scalar("losses/anchor_cross_entropy", anchor_ce_sum / anchor_n, global_step)
            writer.add_scalar("charts/anchor_agreement", anchor_agree_sum / anchor_n, global_step)
            writer.add_scalar("charts/anchor_coef", anchor_coef, global_step)
        writer.add_scalar("charts/skipped_updates", skipped_updates, global_step)
        writer.add_scalar("charts/curriculum_stage", curriculum_stage(args, episodes_started, global_step),
                          global_step)
        writer.add_scalar("charts/SPS", int((global_step - start_step) / (time.time() - start_time)), global_step)

        if args.save_model and is_main_process and iteration % args.save_every == 0:
            checkpoint(iteration)
            saved_iteration = iteration

    if args.save_model and is_main_process and not stopped_early:
        if saved_iteration != iteration:
            checkpoint(iteration)
        print(f"model saved to {ckpt_path}")
    if pbar is not None:
        pbar.close()
    if args.rank_checksum_dir:
        os.makedirs(args.rank_checksum_dir, exist_ok=True)
        with open(os.path.join(args.rank_checksum_dir, f"rank{rank}.sha256"), "w") as f:
            f.write(weights_checksum(agent) + "\n")
    envs.close()
    writer.close()
    if world_size > 1:
        dist.destroy_process_group()
    if stopped_early:
        sys.exit(1)
