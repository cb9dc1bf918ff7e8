# Behaviour cloning (with optional DAgger) of a classical planner: a warm start for ppo_hetgraph.py (not in the
# paper; see checkpoints/README.md). The planner drives --episodes episodes of the training distribution, the
# network is fitted to its choices (cross-entropy) and to its episodes' discounted returns (value head), and the
# weights are written as a checkpoint that `ppo_hetgraph.py --init-from` starts PPO from.
#
#   python ppo_hetgraph_imitate.py --planner fael --episodes 80 --epochs 3
#   python ppo_hetgraph.py --init-from runs/<run>/imitation.pt --curriculum
#
# Every network and environment flag of ppo_hetgraph.py applies (the same Args, plus the ones below).
import multiprocessing
import os
import random
import sys
import time
from dataclasses import dataclass, fields
from typing import Literal, Optional

import gymnasium as gym
import numpy as np
import torch
import tyro
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

import ppo_hetgraph as ph
from explore_env.planners.classical import make_planner
from explore_env.training.resume import args_from_dict, save_policy
from explore_env.training.run import default_update_threads, guarded_step, run_name
from explore_env.world.specs import ROBOT, check_decision_hz


@dataclass
class Args(ph.Args):
    planner: Literal["fael", "tare", "nearest_frontier"] = "fael"
    """the classical planner to clone"""
    episodes: int = 80
    """expert episodes (on 50-100 m maps at 2 Hz: ~500 decisions, ~2 s each)"""
    epochs: int = 3
    """passes over the expert's decisions (minibatches of `minibatch_size`)"""
    bc_learning_rate: float = 1e-3
    """Adam learning rate of the cloning, annealed linearly to 0 over its passes"""
    decision_hz: Optional[float] = ROBOT.decision_hz
    """decision frequency of the expert episodes (Hz); None: full traversal"""
    dagger_rounds: int = 0
    """DAgger rounds after the first fit: the network drives, the planner labels, one more pass"""
    dagger_episodes: int = 40
    """episodes of each DAgger round"""


def policy_args(args: Args) -> dict:
    """The ppo_hetgraph.Args part of these Args (what a checkpoint stores)."""
    return {f.name: getattr(args, f.name) for f in fields(ph.Args)}


IMITATION_KEYS = ("node_features", "node_type", "node_dist", "action_mask", "prev_goal")


def imitation_seed(seed: int, k: int) -> int:
    """The k-th expert episode's seed: a stream apart from the PPO episodes' (episode_seed)."""
    return int(np.random.SeedSequence([seed, k, 0x1317]).generate_state(1)[0])


def expert_episode(job: tuple) -> tuple[list, float, bool]:
    """One episode labelled by a classical planner (a worker process). `job` is (env_id, env kwargs, planner
    name, seed, driver): driver None lets the planner drive; (args dict, state dict) lets that network drive
    (greedy), the planner still labelling every decision (DAgger). Returns the decisions, each the observation
    cut to its real nodes and edges plus the planner's `action`, the `reward` and `end` (the episode terminated
    there), and the episode's distance and completion."""
    env_id, kw, name, seed, driver = job
    agent = None
    if driver is not None:
        torch.set_num_threads(1)
        agent = ph.Agent(args_from_dict(ph.Args, driver[0]))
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
             action_mask=np.zeros((B, n), np.int8), prev_goal=np.zeros((B, n), np.int8),
             robot_index=np.zeros(B, np.int64))
    for i, s in enumerate(samples):
        k, m = len(s["node_type"]), s["edge_index"].shape[1]
        for key in IMITATION_KEYS:
            o[key][i, :k] = s[key]
        o["node_mask"][i, :k] = 1
        o["edge_index"][i, :, :m] = s["edge_index"]
        o["edge_mask"][i, :m] = 1
        o["robot_index"][i] = s["robot_index"]
    return {k: torch.as_tensor(v, device=device) for k, v in o.items()}


def imitate(args: "Args", agent: torch.nn.Module, kw: dict, device, writer, threads: int, progress: bool) -> dict:
    """Behaviour cloning of a classical planner before PPO (in place on `agent`).

    The expert drives `imitate_episodes` episodes (seeds imitation_seed(seed, k), the training envs' settings at
    `imitate_hz`) in `local_num_envs` worker processes; then `imitate_epochs` shuffled passes of Adam minimise
    cross-entropy of the expert's action (over the action mask) + vf_coef * (V(s) - G)^2, G the discounted return
    (gamma) to the episode's end (a truncated episode's return is cut at the horizon). Each DAgger round then lets
    the network drive new episodes, the expert labels them, and one pass runs over everything collected. Returns a summary."""
    t0 = time.time()
    torch.set_num_threads(threads)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.bc_learning_rate, eps=1e-5)
    rng = np.random.default_rng(args.seed)
    samples, log = [], dict(step=0, episode=0)

    def collect(first: int, count: int, driver, desc: str) -> list:
        jobs = [(args.env_id, {**kw, "decision_hz": args.decision_hz}, args.planner, imitation_seed(args.seed, k),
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
            optimizer.param_groups[0]["lr"] = args.bc_learning_rate * (1.0 - k / total)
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

    episodes = collect(0, args.episodes, None, f"{args.planner} episodes")
    collect_s = time.time() - t0
    fit(args.epochs, "imitation")
    student = []
    for r in range(args.dagger_rounds):
        driver = (policy_args(args), {k: v.detach().cpu() for k, v in agent.state_dict().items()})
        first = args.episodes + r * args.dagger_episodes
        student += collect(first, args.dagger_episodes, driver, f"DAgger round {r + 1} episodes")
        fit(1, f"DAgger round {r + 1}")
    torch.set_num_threads(args.torch_threads)
    summary = dict(decisions=len(samples), episodes=len(episodes), completed=sum(c for _, _, c in episodes),
                   expert_mean_distance_m=float(np.mean([d for _, d, _ in episodes])),
                   student_episodes=len(student), student_completed=sum(c for _, _, c in student),
                   student_mean_distance_m=float(np.mean([d for _, d, _ in student])) if student else None,
                   collect_s=collect_s, wall_s=time.time() - t0)
    print(f"ppo_hetgraph_imitate: imitated {args.planner}: {summary['decisions']} decisions; expert {len(episodes)} episodes "
          f"({summary['completed']} completed, mean {summary['expert_mean_distance_m']:.0f} m, {collect_s:.0f} s), "
          f"{args.epochs} passes"
          + (f", {args.dagger_rounds} DAgger rounds (network-driven: {len(student)} episodes, "
             f"{summary['student_completed']} completed, mean {summary['student_mean_distance_m']:.0f} m)"
             if student else "")
          + f"; {summary['wall_s']:.0f} s in all", file=sys.stderr)
    return summary


def main(args: Args) -> str:
    if args.init_from or args.resume:
        sys.exit("ppo_hetgraph_imitate: --init-from and --resume are ppo_hetgraph.py's: cloning starts from fresh "
                 "weights (give its checkpoint to ppo_hetgraph.py --init-from)")
    for name in ("episodes", "epochs", "dagger_episodes", "num_envs", "num_minibatches"):
        if getattr(args, name) < 1:
            sys.exit(f"ppo_hetgraph_imitate: --{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.dagger_rounds < 0:
        sys.exit(f"ppo_hetgraph_imitate: --dagger-rounds must be at least 0, got {args.dagger_rounds}")
    try:
        check_decision_hz(args.decision_hz)
    except ValueError:
        sys.exit(f"ppo_hetgraph_imitate: --decision-hz must be a positive frequency or None, got {args.decision_hz}")
    if not args.bc_learning_rate > 0:
        sys.exit(f"ppo_hetgraph_imitate: --bc-learning-rate must be positive, got {args.bc_learning_rate}")
    args.local_num_envs = args.num_envs
    args.local_minibatch_size = max(1, args.num_envs * args.num_steps // args.num_minibatches)
    side = args.map_side_m[0] if args.map_side_m[0] == args.map_side_m[1] else tuple(args.map_side_m)
    kw = ph.env_kwargs(args, side)
    try:
        gym.make(args.env_id, **kw).close()
    except ValueError as e:
        sys.exit(f"ppo_hetgraph_imitate: bad environment argument: {e}")
    run_dir = os.path.join("runs", run_name(args))
    writer = SummaryWriter(run_dir)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    agent = ph.Agent(args)
    imitate(args, agent, kw, "cpu", writer, default_update_threads(), args.progress_bar)
    path = os.path.join(run_dir, "imitation.pt")
    save_policy(path, agent, policy_args(args))
    writer.close()
    print(f"imitation checkpoint saved to {path} (train on with: python ppo_hetgraph.py --init-from {path})")
    return path


if __name__ == "__main__":
    main(tyro.cli(Args))
