"""Run plumbing for the training scripts (``ppo_hetgraph.py``, ``ppo_hetgraph_imitate.py``), kept off the PPO file's
reading path: the checks of a run's command line and its runtime sizes, its name and folder, the optimiser step that
skips a non-finite loss or gradient, torchrun's all-reduces (gradients, counts, the KL stop) and rank-0-only
logging with the episode charts, weight checksums, and the minibatch chunking by graph size. It knows torch and
the Args field names used below, not the network.

Under torchrun (WORLD_SIZE > 1) each rank steps its own envs, starts from rank 0's weights and averages gradients with
one all-reduce per minibatch; a non-finite loss on any rank skips the step on all. Only rank 0 logs, tracks and saves.
"""
import hashlib
import math
import os
import random
import sys
import time

import numpy as np
import torch
import torch.distributed as dist
import torch.nn as nn
from torch.utils.tensorboard import SummaryWriter

POSITIVE_FIELDS = ("total_timesteps", "num_steps", "num_minibatches", "update_epochs", "save_every",
                   "max_skipped_updates", "torch_threads", "update_threads")


def check_run_args(args, world_size: int, n_stages: int) -> None:
    """Check a run's Args and split its envs over the ranks (world_size, num_envs, local_num_envs); ValueError naming
    the flag on a bad value. The batch sizes are the script's to compute."""
    if args.stage is not None and args.stage not in range(1, n_stages + 1):
        raise ValueError(f"--stage must be 1, 2, 3 or 4, got {args.stage}")
    lo, hi = args.map_side_m
    if not 0 < lo <= hi < math.inf:
        raise ValueError(f"--map-side-m takes LO HI with 0 < LO <= HI, got {lo} {hi}")
    for name in POSITIVE_FIELDS:
        if getattr(args, name) is not None and getattr(args, name) < 1:  # update_threads None: the default
            raise ValueError(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if not (0 < args.gamma <= 1 and 0 <= args.gae_lambda <= 1):
        raise ValueError(f"--gamma must be in (0, 1] and --gae-lambda in [0, 1], got {args.gamma} and "
                         f"{args.gae_lambda}")
    if getattr(args, "teacher_coef", 0.0) < 0 or not 0 < getattr(args, "teacher_decay", 1.0) <= 1:
        raise ValueError(f"--teacher-coef must be at least 0 and --teacher-decay in (0, 1], got {args.teacher_coef} "
                         f"and {args.teacher_decay}")
    if getattr(args, "teacher_topk", 0) < 0:
        raise ValueError(f"--teacher-topk must be at least 0, got {args.teacher_topk}")
    if getattr(args, "teacher_every", 1) < 1:
        raise ValueError(f"--teacher-every must be at least 1, got {args.teacher_every}")
    if not getattr(args, "teacher_margin_m", 0.0) >= 0.0:
        raise ValueError(f"--teacher-margin-m must be 0 or more metres, got {args.teacher_margin_m}")
    args.world_size = world_size
    if args.local_num_envs is not None:
        args.num_envs = args.local_num_envs * world_size
    elif args.num_envs % world_size:
        raise ValueError(f"--num-envs {args.num_envs} does not split over {world_size} ranks; give --local-num-envs")
    args.local_num_envs = args.num_envs // world_size
    if args.local_num_envs < 1:
        raise ValueError(f"--num-envs / --local-num-envs must be at least 1, got {args.local_num_envs}")
    if args.num_minibatches > args.local_num_envs * args.num_steps:
        raise ValueError(f"--num-minibatches {args.num_minibatches} is more than the "
                         f"{args.local_num_envs * args.num_steps} transitions of a rank's rollout")


def init_distributed(backend, rank: int, local_rank: int, use_cuda: bool, world_size: int, local_num_envs: int,
                     name: str = "ppo_hetgraph") -> None:
    dist.init_process_group(backend=backend or ("nccl" if use_cuda else "gloo"))
    if use_cuda:
        torch.cuda.set_device(local_rank)
    print(f"{name}: rank {rank} of {world_size}, {local_num_envs} envs, {dist.get_backend()}", file=sys.stderr)


def start_ranks_together(agent: nn.Module, rank_seed: int) -> None:
    """Under torchrun: rank 0's initial weights on every rank, then each rank its own sampling and shuffling
    streams (seeded from ``rank_seed``)."""
    flat = nn.utils.parameters_to_vector(agent.parameters())
    dist.broadcast(flat, src=0)
    nn.utils.vector_to_parameters(flat, agent.parameters())
    random.seed(rank_seed)
    np.random.seed(rank_seed % 2**32)
    torch.manual_seed(rank_seed)


def default_update_threads() -> int:
    """This process's share of its cores: all of them over the processes torchrun started here."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, cores // max(1, int(os.environ.get("LOCAL_WORLD_SIZE", "1"))))


def all_reduce_gradients(agent: nn.Module, world_size: int, finite: bool) -> bool:
    """Average the ranks' gradients in one flat buffer (a None gradient on every rank stays None); a rank with a
    non-finite loss sends NaN, so all ranks skip the same step. Returns whether the sum is finite."""
    params = list(agent.parameters())
    has = torch.tensor([float(p.grad is not None) for p in params], device=params[0].device)
    flat = torch.cat([p.grad.reshape(-1) if p.grad is not None else torch.zeros(p.numel(), device=p.device)
                      for p in params] + [has])
    if not finite:
        flat.fill_(float("nan"))
    dist.all_reduce(flat, op=dist.ReduceOp.SUM)
    if not bool(torch.isfinite(flat).all()):
        return False
    grads = flat[: -len(params)].split([p.numel() for p in params])
    for p, g, h in zip(params, grads, flat[-len(params):]):
        p.grad = (g.view_as(p) / world_size).clone() if h > 0 else None
    return True


def guarded_step(agent: nn.Module, optimizer, loss, max_grad_norm: float, world_size: int = 1) -> bool:
    """Backward, clip and step, unless the loss or the gradient is not finite (then nothing changes)."""
    optimizer.zero_grad(set_to_none=True)
    finite = bool(torch.isfinite(loss))
    if world_size == 1 and not finite:
        return False
    if finite:
        loss.backward()
    if world_size > 1 and not all_reduce_gradients(agent, world_size, finite):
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


def size_chunks(node_mask, overhead_nodes: int = 256) -> list:
    """Split a batch of graphs into chunks of similar size: a batch is padded to its largest graph, so a chunk
    costs about len(chunk) x its largest graph's node count, plus a fixed overhead per forward pass (measured:
    about as much as 256 node rows). Returns index tensors covering the batch, the partition of the
    size-sorted batch of least total cost (an exact dynamic programme over the split points)."""
    B, N = node_mask.shape
    sizes = (node_mask.bool() * torch.arange(1, N + 1, device=node_mask.device)).amax(1).clamp_min(1)
    order = torch.argsort(sizes, stable=True)
    s = sizes[order].cpu().numpy().astype(np.float64)
    cost, split = np.zeros(B + 1), np.zeros(B + 1, np.int64)
    for j in range(1, B + 1):  # cost[j]: the cheapest partition of the j smallest graphs
        cand = cost[:j] + (j - np.arange(j)) * s[j - 1] + overhead_nodes
        split[j] = int(np.argmin(cand))
        cost[j] = cand[split[j]]
    bounds, j = [], B
    while j > 0:
        bounds.append((int(split[j]), j))
        j = int(split[j])
    return [order[a:b] for a, b in reversed(bounds)]


def make_writer(args, run_name: str, run_dir: str, is_main_process: bool):
    """TensorBoard (mirrored to wandb with --track) on rank 0; a writer that drops everything elsewhere."""
    if args.track and is_main_process:
        import wandb

        wandb.init(project=args.wandb_project_name, entity=args.wandb_entity, sync_tensorboard=True, config=vars(args),
                   name=run_name, monitor_gym=False, save_code=True, mode=args.wandb_mode)
    writer = SummaryWriter(run_dir) if is_main_process else NullWriter()
    writer.add_text(
        "hyperparameters",
        "|param|value|\n|-|-|\n%s" % ("\n".join([f"|{key}|{value}|" for key, value in vars(args).items()])),
    )
    return writer


class NullWriter:
    """The SummaryWriter of the ranks other than 0: only rank 0 logs."""

    def add_scalar(self, *args, **kwargs):
        pass

    add_text = close = add_scalar


def run_name(args) -> str:
    """A new run's name, CleanRL's: ``{env}__{exp_name}__{seed}__{unix time}`` (its folder is ``runs/{name}``)."""
    return f"{args.env_id.split('/')[-1]}__{args.exp_name}__{args.seed}__{int(time.time())}"


def run_paths(args):
    """(run name, run folder, checkpoint path): a resumed run writes back to its own checkpoint."""
    if args.resume:
        run_dir = os.path.dirname(os.path.abspath(args.resume))
        return os.path.basename(run_dir), run_dir, args.resume
    name = run_name(args)
    return name, os.path.join("runs", name), os.path.join("runs", name, "checkpoint.pt")


def all_ranks_sum(value: int, world_size: int, device) -> int:
    """``value`` summed over the ranks (itself in one process): the ranks agree on, say, when the run has seen
    ``--total-episodes``."""
    if world_size == 1:
        return value
    t = torch.tensor([value], dtype=torch.float64, device=device)
    dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return int(t.item())


def kl_says_stop(approx_kl, target_kl: float, world_size: int) -> bool:
    """The target_kl early stop; under torchrun on the ranks' mean KL, so all ranks stop together."""
    if world_size > 1:
        dist.all_reduce(approx_kl, op=dist.ReduceOp.SUM)
        approx_kl /= world_size
    return bool(approx_kl > target_kl)


def write_rank_checksum(folder: str, rank: int, agent: nn.Module) -> None:
    """``{folder}/rank{rank}.sha256``: this rank's final weights (ranks that agree wrote the same line)."""
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, f"rank{rank}.sha256"), "w") as f:
        f.write(weights_checksum(agent) + "\n")


def say_stopped(name: str, iteration: int, skips: int, ckpt_path: str) -> None:
    """The one line a run stopped by non-finite updates ends with."""
    last = ckpt_path if os.path.exists(ckpt_path) else "(none was written)"
    print(f"{name}: stopping at iteration {iteration}: {skips} consecutive updates had a non-finite loss or gradient "
          f"and were skipped; the last good checkpoint is {last}", file=sys.stderr)


# ------------------------------------------------------------------------------------------------ episode logs
EPISODE_INFO = ("coverage", "distance_m", "exploration_time_s", "completed", "decision_hz")  # what log_episode reads


def exploration_rate(coverage_gain: float, distance_m: float) -> float:
    """charts/exploration_rate: coverage gained per metre driven, x100 (percent of the map per metre)."""
    return 100.0 * coverage_gain / distance_m if distance_m > 0 else 0.0


def log_episode(writer, global_step: int, ret: float, length: int, start_coverage: float, info: dict) -> None:
    """One finished episode's charts (CleanRL's ``charts/episodic_*`` and ours beside them)."""
    writer.add_scalar("charts/episodic_return", ret, global_step)
    writer.add_scalar("charts/episodic_length", length, global_step)
    writer.add_scalar("charts/coverage", info["coverage"], global_step)
    writer.add_scalar("charts/travel_distance", info["distance_m"], global_step)
    writer.add_scalar("charts/exploration_time", info["exploration_time_s"], global_step)
    writer.add_scalar("charts/exploration_rate", exploration_rate(info["coverage"] - start_coverage,
                                                                  info["distance_m"]), global_step)
    writer.add_scalar("charts/completed", float(info["completed"]), global_step)
    writer.add_scalar("charts/decision_hz", info["decision_hz"], global_step)
