# Curriculum PPO with the global-local graph encoder (paper sections IV and V-A), CleanRL style.
#
#   python ppo_hetgraph.py --curriculum                  # the paper's method, a 2-core-sized run
#   python ppo_hetgraph.py --no-curriculum               # 2 Hz throughout
#   python ppo_hetgraph.py --stage 2                     # only stage 2's decision period (ablation)
#   python ppo_hetgraph.py --encoder gcn|mha             # the global-attention ablation
#   python ppo_hetgraph.py --save-model ; --resume runs/<run>/checkpoint.pt ; --init-from <checkpoint>
#   torchrun --standalone --nproc_per_node=2 ppo_hetgraph.py --local-num-envs 1   # data-parallel, K ranks
# Evaluate a checkpoint with benchmarks/table1.py --checkpoint; warm-start from a planner with ppo_hetgraph_imitate.py.
# Read top to bottom: Args, the curriculum, main (the rollout and the PPO update), the network (eqs. 2-7), the loss,
# the network's kernels, the policy loader. Run checks, the NaN-guarded step, torchrun and the episode logs live in
# explore_env/training/run.py; what a checkpoint holds, --resume and --init-from in explore_env/training/resume.py.
import math
import os
import random
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Literal, Optional

import gymnasium as gym
import numpy as np
import torch
import torch.distributed as dist
import torch.nn as nn
import torch.nn.functional as F
import tyro

import explore_env  # noqa: F401  (registers explore_env/HetGraphExplore-v0)
from explore_env.training.checkpoint import CheckpointError, env_pickles, load_checkpoint
from explore_env.training.resume import (CHECKPOINT_FORMAT, POLICY_KEYS, RANK_SEED_OFFSET, RunCounters, args_from_dict,
                                         policy_weights, prepare_run, restore_env, restore_run, save_policy, save_run,
                                         widen_inputs)
from explore_env.training.run import (EPISODE_INFO, all_ranks_sum, default_update_threads, guarded_step,
                                      init_distributed, kl_says_stop, log_episode, make_writer, run_paths, say_stopped,
                                      size_chunks, start_ranks_together, weights_are_finite, write_rank_checksum)
from explore_env.world.specs import GRID, ROBOT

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
    """torch threads while collecting a rollout (1 leaves the other cores to the env workers)"""
    update_threads: Optional[int] = None
    """torch threads during the PPO update; None: this process's share of its cores"""
    cuda: bool = True
    """if toggled, cuda will be used when available"""
    track: bool = False
    """if toggled, the TensorBoard logs are mirrored to Weights and Biases"""
    wandb_project_name: str = "hetgraph-explore"
    """the wandb's project name"""
    wandb_entity: Optional[str] = None
    """the entity (team) of wandb's project"""
    wandb_mode: str = "offline"
    """wandb mode: offline (needs no network or key), online or disabled"""
    progress_bar: bool = True
    """show a progress bar (steps, curriculum stage, last return)"""
    backend: Optional[str] = None
    """torch.distributed backend under torchrun; None: nccl with CUDA, else gloo"""
    rank_checksum_dir: Optional[str] = None
    """at the end each rank writes rank{r}.sha256 (its final weights' SHA-256) here"""
    save_model: bool = False
    """write runs/{run_name}/checkpoint.pt every `save_every` iterations and at the end (and stage<k>_start.pt)"""
    save_every: int = 10
    """iterations between checkpoints (with --save-model)"""
    resume: Optional[str] = None
    """continue the run in this checkpoint exactly (weights, optimiser, curriculum, RNGs, envs)"""
    init_from: Optional[str] = None
    """start a new run from this checkpoint's weights (the network options must match it)"""
    exit_after_iterations: Optional[int] = None
    """stop after this many iterations of this invocation (checkpointing first), as a preemption would"""
    max_skipped_updates: int = 10
    """stop after this many consecutive minibatches with a non-finite loss or gradient"""

    # Environment (explore_env/HetGraphExplore-v0)
    env_id: str = "explore_env/HetGraphExplore-v0"
    """the id of the environment"""
    scenes: tuple[str, ...] = ("pillars", "partitions", "maze")
    """scenes drawn from at each reset"""
    map_side_m: tuple[float, float] = (24.0, 40.0)
    """training map side range (lo, hi) in metres, drawn per episode (equal values: a fixed size)"""
    res_m: float = GRID.res_m
    """grid resolution in metres"""
    sensor_range_m: float = ROBOT.sensor_range_m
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
    """path cost weight per metre in eq. (1); None: the env's default"""
    r_f: Optional[float] = None
    """completion reward in eq. (1); None: the env's default"""
    max_decisions: Optional[int] = None
    """truncation horizon in decisions; None: the env's default"""
    num_envs: int = 2
    """the number of parallel game environments (under torchrun: all ranks together)"""
    local_num_envs: Optional[int] = None
    """envs per rank under torchrun (then num_envs = local_num_envs x ranks)"""
    async_envs: bool = True
    """run the envs in worker processes (AsyncVectorEnv); --no-async-envs steps them here"""

    # Curriculum (Algorithm 1)
    curriculum: bool = True
    """the paper's curriculum (CURRICULUM below); --no-curriculum: its last stage (2 Hz) throughout"""
    stage: Optional[int] = None
    """train only at this stage's decision frequency (1-4)"""
    total_episodes: Optional[int] = None
    """Algorithm 1's N: stages by episode index e / N and stop after N episodes; None: by timesteps"""

    # Network (paper section IV)
    encoder: Literal["hybrid", "gcn", "mha"] = "hybrid"
    """hybrid: linear global attention + GCN (the paper's); gcn: GCN only; mha: graph-masked attention"""
    embed_dim: int = 64
    """latent size d of every node embedding"""
    alpha: float = 0.5
    """eq. (5): weight of the local GCN against the global attention"""
    beta: float = 0.5
    """eq. (4): weight of the global attention against the residual h0"""
    gcn_layers: int = 2
    """layers of the GCN in eq. (5)"""
    n_heads: int = 4
    """attention heads of the decoder (eq. 6) and of the mha encoder"""
    fael_hint: bool = False
    """(issue 33's arm, not the paper's) every node also reads FAEL-like's view: its utility and its choice
    (the env's fael_hint); --init-from a network without it starts with those inputs' weights at zero"""
    mha_layers: int = 2
    """transformer layers of the mha encoder"""
    mha_mask: Literal["edges", "nodes"] = "edges"
    """mha: attend along graph edges (DRLE's) or between all real nodes"""

    # PPO
    total_timesteps: int = 100_000
    """total env decisions of the experiment (the default: roughly 40-75 min on 2 cores, 30-60 without the teacher)"""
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
    teacher_coef: float = 0.5
    """DAgger: the learner drives, a teacher that knows the true map labels each decision, and this weight times the
    policy's cross-entropy to the label joins the loss (the policy never reads the map); 0: the paper's PPO alone"""
    teacher_decay: float = 0.5
    """with --teacher-coef: its weight falls linearly to zero over this fraction of the run"""
    teacher: Literal["truth", "fael", "oracle", "rollout"] = "truth"
    """with --teacher-coef: the labels' teacher: truth (knows the true map), fael (FAEL-like on the belief), oracle
    (the first stop of the oracle's tour over what is still unseen, on the true map) or rollout (FAEL-like improved
    by rollouts on a copy of the world, one label every --teacher-every decisions)"""
    teacher_every: int = 8
    """with --teacher rollout: label one decision in this many (a label is 3 rollouts of FAEL-like to the episode's
    end, about a second on the 40-60 m training maps)"""
    teacher_phase: Literal["episode", "run"] = "episode"
    """with --teacher rollout: count the decisions to label from each episode's start (its first labelled), or from
    the run's (run: every env labels at the same steps, so they wait for each other's rollouts once, not in turn)"""
    teacher_margin_m: float = 0.0
    """with --teacher rollout: a label leaves FAEL-like's choice only where that option completes more than this many
    metres shorter (0: any shorter one)"""
    teacher_topk: int = 0
    """with --teacher-coef: imitate only the labels among the policy's own K likeliest choices (0: every label)"""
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
    chunk_minibatches: bool = True
    """run each minibatch as chunks of graphs of similar size (less padding; equal up to float rounding)"""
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
    """the number of ranks (computed in runtime)"""
    local_batch_size: int = 0
    """the batch size of each rank (computed in runtime)"""
    local_minibatch_size: int = 0
    """the mini-batch size of each rank (computed in runtime)"""


# ------------------------------------------------------------------------------------------------ curriculum
# Algorithm 1: stage k's share of the episodes and its decision frequency in Hz (None: full traversal).
CURRICULUM = ((0.625, None), (0.125, 0.125), (0.125, 0.5), (0.125, 2.0))
STAGE_SHARES = tuple(share for share, _ in CURRICULUM)
STAGE_HZ = tuple(hz for _, hz in CURRICULUM)


def curriculum_stage(args: Args, episode_index: int, global_step: int, rank: int = 0, world_size: int = 1) -> int:
    """The stage (1-4) of a rank's new episode `episode_index` (under torchrun, episode index * world_size + rank of
    the whole run): Algorithm 1, line 5 ("determine stage s by index"). The decision, the logs and the snapshots all
    ask here."""
    if args.stage is not None:
        return args.stage
    if not args.curriculum:
        return len(CURRICULUM)
    run_index = episode_index * world_size + rank
    progress = run_index / args.total_episodes if args.total_episodes else global_step / args.total_timesteps
    return 1 + int(np.searchsorted(np.cumsum(STAGE_SHARES), progress, side="right").clip(0, len(CURRICULUM) - 1))


def lr_fraction(args: Args, progress: float) -> float:
    """The learning rate's fraction of --learning-rate when a fraction `progress` (0-1) of the run is done."""
    return float(np.clip(1.0 - progress, 0.0, 1.0)) if args.anneal_lr else 1.0


def episode_seed(seed: int, episode_index: int) -> int:
    """Each episode's map and start are a function of (seed, episode index) only."""
    return int(np.random.SeedSequence([seed, episode_index]).generate_state(1)[0])


def env_kwargs(args: Args, map_side_m=None) -> dict:
    """The env's constructor arguments; None-valued Args fall back to the env's own defaults."""
    kw = dict(scene=tuple(args.scenes), map_side_m=map_side_m, res_m=args.res_m, sensor_range_m=args.sensor_range_m,
              max_nodes=args.max_nodes, graph=args.graph, action_mask=args.action_mask,
              coverage_goal=args.coverage_goal, gamma=args.gamma)
    if args.fael_hint:
        kw["fael_hint"] = True
    kw.update({k: getattr(args, k) for k in ("lam", "r_f", "max_decisions") if getattr(args, k) is not None})
    return kw


def run_map_side(args: Args):
    """The training envs' map_side_m: one side, or the (lo, hi) range each episode draws from."""
    lo, hi = args.map_side_m
    return lo if lo == hi else (lo, hi)


def make_env(env_id: str, kwargs: dict, state: Optional[bytes] = None):
    """A thunk for the vector env; `state` (a pickled unwrapped env) restores it mid-episode on --resume."""

    def thunk():
        env = gym.make(env_id, **kwargs)
        return env if state is None else restore_env(env, state)

    return thunk


# ------------------------------------------------------------------------------------------------ training
def main(args: Args) -> None:
    # torchrun sets WORLD_SIZE, RANK and LOCAL_RANK; without them this is one process
    world_size, rank = int(os.environ.get("WORLD_SIZE", "1")), int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    args, resume, state, init_weights = prepare_run(  # checked, envs split over the ranks
        args, world_size, Args, load_policy, lambda a: gym.make(a.env_id, **env_kwargs(a, run_map_side(a))).close(),
        len(CURRICULUM))
    args.batch_size = int(args.num_envs * args.num_steps)
    args.minibatch_size = int(args.batch_size // args.num_minibatches)
    args.local_batch_size = int(args.local_num_envs * args.num_steps)
    args.local_minibatch_size = int(args.local_batch_size // args.num_minibatches)
    args.num_iterations = max(1, args.total_timesteps // args.batch_size)
    kw = env_kwargs(args, run_map_side(args))
    if args.teacher_coef:  # the training envs label each decision (evaluation envs never do)
        kw["teacher"] = args.teacher
        if args.teacher == "rollout":
            from explore_env.planners.rollout import RolloutTeacher

            kw["teacher"] = RolloutTeacher(every=args.teacher_every, phase=args.teacher_phase,
                                           margin_m=args.teacher_margin_m)
    run_name, run_dir, ckpt_path = run_paths(args)
    is_main_process = rank == 0  # only rank 0 logs, tracks and saves
    use_cuda = torch.cuda.is_available() and args.cuda
    if world_size > 1:
        init_distributed(args.backend, rank, local_rank, use_cuda, world_size, args.local_num_envs)
    writer = make_writer(args, run_name, run_dir, is_main_process)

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
    envs_picklable = args.save_model and env_pickles(lambda: gym.make(args.env_id, **kw), args.seed)
    vector_env = gym.vector.AsyncVectorEnv if args.async_envs else gym.vector.SyncVectorEnv
    envs = vector_env([make_env(args.env_id, kw, env_states[i]) for i in range(args.local_num_envs)],
                      autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    assert isinstance(envs.single_action_space, gym.spaces.Discrete), "only discrete action space is supported"

    agent = Agent(args).to(device)
    if init_weights is not None:
        # the same network (NETWORK_FIELDS agree with the checkpoint's), or one with the hint's inputs added
        agent.load_state_dict(widen_inputs(init_weights, agent.state_dict()))
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    if world_size > 1:  # the same weights on every rank, then each rank its own sampling and shuffling streams
        start_ranks_together(agent, env_seed)

    # ALGO Logic: Storage setup (obs include the masks; ends: the episode ended; bootstrap: V(s'), 0 on termination)
    obs_buf, (actions, logprobs, rewards, ends, bootstrap, values) = rollout_storage(args, envs, device)
    teacher_labels = torch.full((args.num_steps, args.local_num_envs), -1, dtype=torch.long, device=device)
    labelling = bool(args.teacher_coef)  # the envs label each decision, until the teacher's weight reaches 0
    n_local = args.local_num_envs
    ep = dict(ret=np.zeros(n_local), len=np.zeros(n_local, dtype=np.int64), index=np.zeros(n_local, dtype=np.int64),
              stage=np.ones(n_local, dtype=np.int64), start_coverage=np.zeros(n_local),
              teacher=np.full(n_local, -1, dtype=np.int64))
    c = RunCounters()  # global_step, iteration, episodes started and finished, skipped updates: saved by name

    def start_episodes(mask, obs, labelling):
        """Reset the envs in `mask` into their next episodes, each with its index's seed and its curriculum
        stage's decision frequency (Algorithm 1, line 5); returns the merged observation."""
        idx = np.flatnonzero(mask)
        for n, i in enumerate(idx):
            ep["index"][i] = c.episodes_started + n
            ep["stage"][i] = curriculum_stage(args, c.episodes_started + n, c.global_step, rank, world_size)
        hz_of = {i: STAGE_HZ[ep["stage"][i] - 1] for i in idx}
        for hz in dict.fromkeys(hz_of.values()):  # one masked reset per decision frequency
            sub = np.zeros(n_local, dtype=bool)
            sub[[i for i in idx if hz_of[i] == hz]] = True
            seeds = [episode_seed(env_seed, int(ep["index"][i])) if sub[i] else None for i in range(n_local)]
            o, info = envs.reset(seed=seeds, options={"reset_mask": sub, "decision_hz": hz})
            obs = o if obs is None else {k: np.where(sub.reshape((-1,) + (1,) * (v.ndim - 1)), o[k], v)
                                         for k, v in obs.items()}
            ep["start_coverage"][sub] = info["coverage"][sub]
            if labelling:
                ep["teacher"][sub] = info["teacher_action"][sub]
        ep["ret"][idx], ep["len"][idx] = 0.0, 0
        c.episodes_started += len(idx)
        return obs

    # TRY NOT TO MODIFY: start the game
    consecutive_skips, last_return, next_obs = 0, float("nan"), None
    if resume is not None:
        try:
            c, next_obs = restore_run(resume, state, agent, optimizer, ep, envs.single_observation_space)
        except CheckpointError as e:
            envs.close()
            sys.exit(f"ppo_hetgraph: checkpoint {args.resume!r} {e}")
        if next_obs is None:
            print("ppo_hetgraph: the checkpoint holds no env states; resuming with fresh episodes (not exact)")
    if next_obs is None:
        next_obs = start_episodes(np.ones(n_local, bool), None, labelling)

    pbar = None
    if args.progress_bar and is_main_process:
        from tqdm import tqdm

        pbar = tqdm(total=args.num_iterations * args.batch_size, initial=c.global_step, unit="step", dynamic_ncols=True)
    start_time, start_step, first_iteration, saved_iteration = time.time(), c.global_step, c.iteration + 1, c.iteration
    stopped_early = False
    while c.iteration < args.num_iterations:
        # episodes ended on all ranks: they must agree on when to stop
        finished_all = all_ranks_sum(c.episodes_finished, world_size, device) if args.total_episodes else 0
        if args.total_episodes and finished_all >= args.total_episodes:
            break
        if args.exit_after_iterations and c.iteration - first_iteration + 1 >= args.exit_after_iterations:
            break
        c.iteration += 1
        # Annealing the rate if instructed to do so.
        progress = (c.iteration - 1.0) / args.num_iterations
        if args.total_episodes:
            progress = max(progress, finished_all / args.total_episodes)
        optimizer.param_groups[0]["lr"] = lr_fraction(args, progress) * args.learning_rate
        teacher_coef = args.teacher_coef * max(0.0, 1.0 - progress / args.teacher_decay)
        if labelling and teacher_coef == 0:  # its weight never rises again: the envs stop labelling (their true
            envs.set_attr("teacher", None)   # scans are most of the teacher's cost); the weights are the same
            labelling = False

        for step in range(0, args.num_steps):
            c.global_step += args.num_envs
            obs_t = obs_to_tensors(next_obs, device)
            for k in obs_buf:
                obs_buf[k][step] = obs_t[k]
            teacher_labels[step] = torch.as_tensor(ep["teacher"], device=device)

            # ALGO LOGIC: action logic
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(obs_t)
                values[step] = value.flatten()
            actions[step] = action
            logprobs[step] = logprob

            # TRY NOT TO MODIFY: execute the game and log data.
            next_obs, reward, terminations, truncations, infos = envs.step(action.cpu().numpy())
            done = np.logical_or(terminations, truncations)
            ends[step] = torch.as_tensor(done, dtype=torch.float32, device=device)
            rewards[step] = torch.as_tensor(reward, dtype=torch.float32, device=device)
            bootstrap[step] = 0.0
            ep["ret"] += reward
            ep["len"] += 1
            if labelling:
                ep["teacher"] = np.asarray(infos["teacher_action"], np.int64)
            if done.any():
                time_limit = np.logical_and(truncations, ~terminations)
                if time_limit.any():  # a truncated episode bootstraps from the value of its final observation
                    with torch.no_grad():
                        v_final = agent.get_value(obs_to_tensors(next_obs, device)).flatten()
                    bootstrap[step] = torch.where(torch.as_tensor(time_limit, device=device), v_final, 0.0)
                for i in np.flatnonzero(done):
                    c.episodes_finished += 1
                    last_return = float(ep["ret"][i])
                    log_episode(writer, c.global_step, last_return, ep["len"][i], ep["start_coverage"][i],
                                {k: infos[k][i] for k in EPISODE_INFO})
                next_obs = start_episodes(done, next_obs, labelling)
            if pbar is not None:
                pbar.update(args.num_envs)
                pbar.set_postfix(stage=int(ep["stage"].max()), episodes=c.episodes_finished, ret=f"{last_return:.2f}",
                                 refresh=False)

        # bootstrap value if not done
        with torch.no_grad():
            next_value = agent.get_value(obs_to_tensors(next_obs, device)).reshape(1, -1)
            advantages = compute_gae(rewards, values, ends, bootstrap, next_value, args.gamma, args.gae_lambda)
            returns = advantages + values

        # flatten the batch
        b_obs = {k: v.reshape((-1,) + v.shape[2:]) for k, v in obs_buf.items()}
        b_logprobs, b_actions, b_advantages, b_returns, b_values, b_teacher = (
            x.reshape(-1) for x in (logprobs, actions, advantages, returns, values, teacher_labels))

        # Optimizing the policy and value network; the env workers idle until the next rollout, so the update
        # may use their cores (same seed, same thread counts: the same curve)
        torch.set_num_threads(update_threads)
        b_inds = np.arange(args.local_batch_size)
        clipfracs = []
        for epoch in range(args.update_epochs):
            np.random.shuffle(b_inds)
            for start in range(0, args.local_batch_size, args.local_minibatch_size):
                end = start + args.local_minibatch_size
                mb_inds = torch.as_tensor(b_inds[start:end], device=device)

                mb_obs = {k: v[mb_inds] for k, v in b_obs.items()}
                _, logp_all, entropy, newvalue = agent.policy(mb_obs, chunked=args.chunk_minibatches)
                newlogprob = logp_all.gather(1, b_actions[mb_inds].view(-1, 1)).squeeze(1)
                loss, stats = ppo_loss(args, newlogprob, b_logprobs[mb_inds], b_advantages[mb_inds],
                                       newvalue.view(-1), b_values[mb_inds], b_returns[mb_inds], entropy)
                if teacher_coef > 0:  # DAgger: the teacher's label for the learner's own state
                    stats["teacher_ce"], stats["teacher_agree"] = teacher_loss(logp_all, b_teacher[mb_inds],
                                                                               args.teacher_topk)
                    loss = loss + teacher_coef * stats["teacher_ce"]
                clipfracs += [stats["clipfrac"]]

                # a non-finite loss or gradient is counted and skipped, never applied to the weights
                ok = guarded_step(agent, optimizer, loss, args.max_grad_norm, world_size)
                c.skipped_updates += not ok
                consecutive_skips = 0 if ok else consecutive_skips + 1
                stopped_early = consecutive_skips >= args.max_skipped_updates
                if stopped_early:
                    break
            if stopped_early or (args.target_kl is not None and
                                 kl_says_stop(stats["approx_kl"], args.target_kl, world_size)):
                break
        torch.set_num_threads(args.torch_threads)
        if stopped_early:
            writer.add_scalar("charts/skipped_updates", c.skipped_updates, c.global_step)
            say_stopped("ppo_hetgraph", c.iteration, consecutive_skips, ckpt_path)
            break

        y_pred, y_true = b_values.cpu().numpy(), b_returns.cpu().numpy()
        var_y = np.var(y_true)
        explained_var = np.nan if var_y == 0 else 1 - np.var(y_true - y_pred) / var_y

        # TRY NOT TO MODIFY: record rewards for plotting purposes
        stage_now = curriculum_stage(args, c.episodes_started, c.global_step, rank, world_size)
        writer.add_scalar("charts/learning_rate", optimizer.param_groups[0]["lr"], c.global_step)
        for k in ("value_loss", "policy_loss", "entropy", "old_approx_kl", "approx_kl"):
            writer.add_scalar(f"losses/{k}", stats[k].item(), c.global_step)
        if teacher_coef > 0:
            writer.add_scalar("losses/teacher_ce", stats["teacher_ce"].item(), c.global_step)
            writer.add_scalar("charts/teacher_agreement", stats["teacher_agree"].item(), c.global_step)
            writer.add_scalar("charts/teacher_coef", teacher_coef, c.global_step)
        writer.add_scalar("losses/clipfrac", np.mean(clipfracs), c.global_step)
        writer.add_scalar("losses/explained_variance", explained_var, c.global_step)
        writer.add_scalar("charts/skipped_updates", c.skipped_updates, c.global_step)
        writer.add_scalar("charts/curriculum_stage", stage_now, c.global_step)
        writer.add_scalar("charts/SPS", int((c.global_step - start_step) / (time.time() - start_time)), c.global_step)

        if args.save_model and is_main_process and args.curriculum and args.stage is None and stage_now > 1:
            stage_file = os.path.join(run_dir, f"stage{stage_now}_start.pt")  # the weights as the stage began
            if not os.path.exists(stage_file) and weights_are_finite(agent):
                save_policy(stage_file, agent, args, c.global_step, c.iteration)
        if args.save_model and is_main_process and c.iteration % args.save_every == 0:
            save_run(ckpt_path, agent, optimizer, args, c, envs, envs_picklable, next_obs, ep)
            saved_iteration = c.iteration

    if args.save_model and is_main_process and not stopped_early:
        if saved_iteration != c.iteration:
            save_run(ckpt_path, agent, optimizer, args, c, envs, envs_picklable, next_obs, ep)
        print(f"model saved to {ckpt_path}")
    if pbar is not None:
        pbar.close()
    if args.rank_checksum_dir:
        write_rank_checksum(args.rank_checksum_dir, rank, agent)
    envs.close()
    writer.close()
    if world_size > 1:
        dist.destroy_process_group()
    if stopped_early:
        sys.exit(1)


NUM_NODE_TYPES = 5  # 0 frontier, 1 border, 2 skeleton, 3 viewpoint, 4 robot
CLEARANCE_SCALE_M = 5.0  # skeleton clearance d is divided by this (d is rarely above ~5 m indoors)


# ------------------------------------------------------------------------------------------------ network
def layer_init(layer, std=np.sqrt(2), bias_const=0.0):
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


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


class GlobalAttention(nn.Module):
    """h_g = beta * D^-1 [V + Q~(K~^T V)/N] + (1 - beta) h0, eqs. (2)-(4) (linear_attention_terms)."""

    def __init__(self, d: int, beta: float):
        super().__init__()
        self.beta = beta
        # eq. (2): f_Q, f_K, f_V are linear maps (no bias, so padded rows, where h0 = 0, stay 0)
        self.f_q, self.f_k, self.f_v = (nn.Linear(d, d, bias=False) for _ in range(3))

    def forward(self, h0, node_mask):
        bracket, diag = linear_attention_terms(self.f_q(h0), self.f_k(h0), self.f_v(h0), node_mask)
        return torch.addcdiv(h0 * (1.0 - self.beta), bracket, diag, value=self.beta)  # eq. (4)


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


class MHAEncoder(nn.Module):
    """The MHA-only variant (DRLE-like): pre-norm transformer layers whose attention is masked by the graph."""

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

    Standard MHA with the projections folded into the single query: q_h.(W_k,h h) = (W_k,h^T q_h).h, and the
    weighted sum of values is W_v,h (sum_v a_v h_o[v]) + b_v,h since the weights sum to 1. O(N d H).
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


class Agent(nn.Module):
    """Policy and value over one shared encoder: f_t -> encoder (hybrid: eqs. 2-5) -> decoder (eq. 6) -> eq. (7)
    logits over the action-masked nodes, and a small MLP value head on h_agg."""

    def __init__(self, args: Args):
        super().__init__()
        d = args.embed_dim
        self.encoder, self.alpha = args.encoder, args.alpha
        self.fael_hint = bool(args.fael_hint)
        self.embed = TypeEncoder(6 + 2 * self.fael_hint, d)  # f_t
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
        x = node_input_features(obs["node_features"][:, :n].float(), obs["node_type"][:, :n], node_mask,
                                obs["node_dist"][:, :n].float(), robot)
        if self.fael_hint:
            x = torch.cat([x, obs["fael_hint"][:, :n].float()], -1)
        h0 = self.embed(x, obs["node_type"][:, :n], node_mask)
        if self.encoder == "hybrid":
            h_g = self.global_attn(h0, node_mask)  # eqs. (2)-(4)
            h_local = self.gcn(h0, gcn_operator(edge_index, edge_mask, n), node_mask)
            h_o = torch.lerp(h_g, h_local, self.alpha)  # eq. (5): (1 - alpha) h_g + alpha GN(h0, A)
        elif self.encoder == "gcn":
            h_o = self.gcn(h0, gcn_operator(edge_index, edge_mask, n), node_mask)  # eq. (5) with alpha = 1
        else:
            h_o = self.mha(h0, edge_index, edge_mask, node_mask)
        h_c = h_o.gather(1, robot.view(-1, 1, 1).expand(-1, 1, h_o.shape[-1])).squeeze(1)  # the robot's node
        h_agg = self.decoder(h_c, h_o, node_mask)  # eq. (6)
        return h_o, h_agg

    def get_value(self, obs: dict):
        return self.critic(self.encode(obs)[1])

    def policy(self, obs: dict, chunked: bool = False):
        """Masked logits (B, max_nodes), log-probabilities, entropy and value. chunked: run the batch as chunks
        of graphs of similar size (size_chunks), so that small graphs are not padded to the largest one's size;
        the same outputs up to float rounding."""
        if chunked:
            chunks = size_chunks(obs["node_mask"])
            if len(chunks) > 1:
                parts = [self.policy({k: v[idx] for k, v in obs.items()}) for idx in chunks]
                inverse = torch.argsort(torch.cat(chunks))
                return tuple(torch.cat(p)[inverse] for p in zip(*parts))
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
        action = logits.argmax(-1) if greedy else torch.distributions.Categorical(logits=logits).sample()
        action = action.cpu().numpy()
        return action if np.ndim(obs["node_mask"]) == 2 else action[0]


def rollout_storage(args: Args, envs, device):
    """The rollout buffers: observations (a dict of (T, E, ...) tensors), then actions, log-probabilities,
    rewards, ends, bootstrap values and values (T, E)."""
    space, shape = envs.single_observation_space, (args.num_steps, args.local_num_envs)
    obs = {k: torch.zeros(shape + space[k].shape, dtype=torch.from_numpy(np.zeros(0, space[k].dtype)).dtype,
                          device=device) for k in space.keys()}
    return obs, [torch.zeros(shape, dtype=torch.long, device=device)] + [torch.zeros(shape, device=device)
                                                                         for _ in range(5)]


# ------------------------------------------------------------------------------------------------ PPO update
def compute_gae(rewards, values, ends, bootstrap, next_value, gamma: float, gae_lambda: float):
    """Advantages (T, E) by GAE. ends[t] = 1 where transition t ended its episode; its successor's value is then
    bootstrap[t] (0 on termination, V(final observation) on truncation), and the recursion restarts there."""
    advantages = torch.zeros_like(rewards)
    lastgaelam = 0
    for t in reversed(range(rewards.shape[0])):
        nextvalues = next_value if t == rewards.shape[0] - 1 else values[t + 1]
        nextvalues = torch.where(ends[t].bool(), bootstrap[t], nextvalues)
        delta = rewards[t] + gamma * nextvalues - values[t]
        advantages[t] = lastgaelam = delta + gamma * gae_lambda * (1.0 - ends[t]) * lastgaelam
    return advantages


def ppo_loss(args: Args, newlogprob, oldlogprob, advantages, newvalue, oldvalue, returns, entropy):
    """The clipped PPO loss of one minibatch, and its parts (tensors; clipfrac a float)."""
    logratio = newlogprob - oldlogprob
    ratio = logratio.exp()
    with torch.no_grad():
        # calculate approx_kl http://joschu.net/blog/kl-approx.html
        old_approx_kl = (-logratio).mean()
        approx_kl = ((ratio - 1) - logratio).mean()
        clipfrac = ((ratio - 1.0).abs() > args.clip_coef).float().mean().item()
    if args.norm_adv:
        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    # Policy loss
    pg_loss1 = -advantages * ratio
    pg_loss2 = -advantages * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)
    pg_loss = torch.max(pg_loss1, pg_loss2).mean()
    # Value loss
    if args.clip_vloss:
        v_loss_unclipped = (newvalue - returns) ** 2
        v_clipped = oldvalue + torch.clamp(newvalue - oldvalue, -args.clip_coef, args.clip_coef)
        v_loss_clipped = (v_clipped - returns) ** 2
        v_loss = 0.5 * torch.max(v_loss_unclipped, v_loss_clipped).mean()
    else:
        v_loss = 0.5 * ((newvalue - returns) ** 2).mean()
    entropy_loss = entropy.mean()
    loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef
    return loss, dict(policy_loss=pg_loss, value_loss=v_loss, entropy=entropy_loss, old_approx_kl=old_approx_kl,
                      approx_kl=approx_kl, clipfrac=clipfrac)


def teacher_loss(logp_all, labels, topk: int = 0):
    """The policy's mean cross-entropy to the teacher's labels and how often its greedy choice is the label, over
    the decisions that have one (label >= 0); zeros when none has. ``topk`` > 0: the cross-entropy counts only the
    labels the policy already ranks among its ``topk`` likeliest choices (ties ranked in the label's favour), the
    agreement still every label."""
    has = labels >= 0
    if not bool(has.any()):
        zero = logp_all.new_zeros(())
        return zero, zero
    lp, lab = logp_all[has], labels[has]
    lp_lab = lp.gather(1, lab.view(-1, 1)).squeeze(1)
    agree = (lp.argmax(1) == lab).float().mean()
    if topk > 0:
        keep = (lp.detach() > lp_lab.detach().unsqueeze(1)).sum(1) < topk
        return (-lp_lab[keep].mean() if bool(keep.any()) else logp_all.new_zeros(())), agree
    return -lp_lab.mean(), agree


# ------------------------------------------------------------------------------------------------ network ops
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
    return {k: torch.as_tensor(np.asarray(v) if batched else np.asarray(v)[None], device=device)
            for k, v in obs.items()}


def node_input_features(node_features, node_type, node_mask, node_dist, robot_index):
    """The 6-d input of every node (paper V-A), (B, N, 6); zeros for padding. The extent is
    max(x_max - x_min, y_max - y_min) over real nodes (at least 1 m).
    [0:2] node minus robot position / extent;  [2:4] min-max position / extent (angles kept);
    [4]   skeleton clearance d / 5 m, or viewpoint gain / the graph's max gain (0 for the other types);
    [5]   graph path distance from the robot / extent, capped at 2 (unreachable: 2)."""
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
    dist_ = torch.where(node_dist >= 0, (node_dist / extent.squeeze(-1)).clamp(max=2.0), 2.0)
    return torch.cat([local, norm, attr.unsqueeze(-1), dist_.unsqueeze(-1)], -1) * mf


def linear_attention_terms(q, k, v, node_mask):
    """The two factors of eq. (4)'s D^-1 [V + Q~(K~^T V)/N]: the bracket (B, N, d) and D's diagonal (B, N, 1).
    Padded rows are zeroed first; the two Frobenius norms and 1/N fold into one scalar per graph,
    c = 1/(||Q||_F ||K||_F N), so Q~(K~^T V)/N = Q (c K^T V). O(N) time and memory."""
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


def gcn_operator(edge_index, edge_mask, n_nodes: int):
    """A_hat = D^-1/2 (A + I) D^-1/2 over the batch's B * n nodes: its off-diagonal part as a sparse CSR matrix
    and its diagonal 1/deg (deg counts the self loop). edge_index (B, 2, E) lists undirected edges once."""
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
    """A_hat h for h (B, N, d) and op = gcn_operator(...) over the same B * N nodes."""
    B, N, d = h.shape
    adj, self_w = op
    return _SymmetricPropagate.apply(h.reshape(B * N, d), adj.to(h.dtype), self_w.to(h.dtype)).view(B, N, d)


class _SymmetricPropagate(torch.autograd.Function):
    """y = A_hat x with the sparse part of A_hat symmetric: the gradient is A_hat g, so the backward needs no
    transposed copy of the sparse matrix (autograd's default sorts one on every backward)."""

    @staticmethod
    def forward(ctx, x, adj, self_w):
        ctx.save_for_backward(adj, self_w)
        return torch.addmm(x * self_w.unsqueeze(-1), adj, x)

    @staticmethod
    def backward(ctx, g):
        adj, self_w = ctx.saved_tensors
        return torch.addmm(g * self_w.unsqueeze(-1), adj, g), None, None


def graph_attention_mask(edge_index, edge_mask, node_mask, mode: str):
    """(B, N, N) bool: where node i may attend to node j in the mha encoder. "edges": i == j or (i, j) an edge,
    both real (DRLE's); "nodes": both real. A padded node attends to itself only (no empty softmax row)."""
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


# ------------------------------------------------------------------------------------------------ checkpoint
# What a checkpoint holds, what --resume takes from where, saving and restoring a run: explore_env/training/resume.py.
def load_policy(path: str, device="cpu"):
    """(agent, args) from a checkpoint, agent in eval mode; CheckpointError on a corrupt or mismatched file."""
    ckpt = load_checkpoint(path, CHECKPOINT_FORMAT, POLICY_KEYS, device)
    args = args_from_dict(Args, ckpt["args"])
    agent = Agent(args).to(device)
    try:
        agent.load_state_dict(policy_weights(ckpt["model_state_dict"]))
    except RuntimeError as e:
        raise CheckpointError(f"checkpoint {path!r} does not match the network its args describe: {e}") from e
    return agent.eval(), args


if __name__ == "__main__":
    main(tyro.cli(Args))
