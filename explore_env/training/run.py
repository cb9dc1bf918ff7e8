"""Run plumbing for the training scripts (``ppo_hetgraph.py``, ``ppo_hetgraph_imitate.py``), kept off the PPO file's
reading path: the checks of a run's command line and its runtime sizes, the optimiser step that skips a non-finite
loss or gradient, torchrun's gradient all-reduce and rank-0-only logging, weight checksums, and the minibatch
chunking by graph size. It knows torch and the Args field names used below, not the network.

Under torchrun (WORLD_SIZE > 1) each rank steps its own envs, starts from rank 0's weights and averages gradients with
one all-reduce per minibatch; a non-finite loss on any rank skips the step on all. Only rank 0 logs, tracks and saves.
"""
import hashlib
import math
import os
import sys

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
