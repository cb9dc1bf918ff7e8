"""A trained checkpoint as a planner, and the default policy shipped inside the package.

``PolicyPlanner`` runs ``ppo_hetgraph``'s network greedily behind the classical planners' interface
(``explore_env.planners.classical.Planner``): ``explore.py``, Table I, the online explorer
(``explore_env.robot.online``) and the
ROS node all use it. ``DEFAULT_CHECKPOINT`` is the shipped policy (``checkpoints/proposed.pt`` in the checkout
points at the same file), installed with the package so that ``pip install`` alone finds it.

Threads: one graph is a few hundred nodes, too small for torch's intra-op threads to pay for themselves, and on
a robot's computer (SLAM, drivers) the threads must share busy cores: ``threads=1`` (the default) measured
faster than torch's default on an idle 2-core machine and much faster on a busy one (README, "Threads").
"""

from __future__ import annotations

from pathlib import Path

from .classical import Planner

#: The policy used when no checkpoint is given (trained with ppo_hetgraph.py; see checkpoints/README.md).
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent.parent / "checkpoints" / "proposed.pt"

#: torch's intra-op threads for inference unless told otherwise (see the module docstring).
INFERENCE_THREADS = 1


class PolicyPlanner(Planner):
    """A checkpoint as a planner (greedy actions) for explore_env.episode.run_episode, table1 and explore.py.
    Build the env with its `env_kwargs` (the graph kind and action mask it was trained on). With loop_breaker
    (explore.py's default) a decision from a state seen before keeps that state's goal, as every classical
    planner does (explore_env.planners.classical.Planner); without it (Table I's default) the network acts alone.
    ``threads``: torch's intra-op threads (process-wide); None leaves torch's setting alone.

    ``commit`` (None: off): commitment to the goal being driven to, a rule over the network's own choice. While the
    robot is still on its way (the observation's ``prev_goal`` marks that goal's node), it keeps that goal unless
    the network's favourite is more than ``commit`` times as probable; 1 keeps it only on a tie, and a very large
    value drives every goal to its end (as the curriculum's first stage does)."""

    name = "policy"

    def __init__(self, checkpoint: str | Path | None = None, device: str = "cpu", loop_breaker: bool = False,
                 threads: int | None = INFERENCE_THREADS, commit: float | None = None, loop_tol_m: float = 0.0):
        super().__init__(loop_tol_m=loop_tol_m)
        self.loop_breaker = loop_breaker
        if commit is not None and not (isinstance(commit, (int, float)) and commit >= 1):
            raise ValueError(f"commit must be None or a number of at least 1, got {commit!r}")
        self.commit = None if commit is None else float(commit)
        import torch

        from ppo_hetgraph import load_policy  # torch and the network: only when a policy is asked for

        if threads is not None:
            if int(threads) < 1:
                raise ValueError(f"threads must be at least 1, got {threads!r}")
            torch.set_num_threads(int(threads))
        checkpoint = str(DEFAULT_CHECKPOINT if checkpoint is None else checkpoint)
        self.agent, self.args = load_policy(checkpoint, device=device)
        self.label = {"hybrid": "Proposed", "mha": "DRLE-like", "gcn": "GCN-only"}[self.args.encoder]
        self.env_kwargs = dict(graph=self.args.graph, action_mask=self.args.action_mask)
        if self.args.fael_hint:  # a network that reads FAEL-like's view (issue 33's arm)
            self.env_kwargs["fael_hint"] = True
        self.trained_max_nodes = int(self.args.max_nodes)
        self.checkpoint = checkpoint

    def __call__(self, env, obs) -> int:
        return super().__call__(env, obs) if self.loop_breaker else self.choose(env, obs, None)

    def choose(self, env, obs, cand) -> int:
        obs = self.with_hint(env, obs)
        if self.commit is None:
            return int(self.agent.act(obs, greedy=True))
        return committed_choice(self.logits(obs), obs, self.commit)

    def with_hint(self, env, obs) -> dict:
        """``obs`` with ``fael_hint`` for a network that reads it, computed from ``env.graph`` when the env was built
        without ``fael_hint=True`` (the same function the env uses: the same values)."""
        if not self.args.fael_hint or "fael_hint" in obs:
            return obs
        from ..decision import fael_hint

        return {**obs, "fael_hint": fael_hint(env.graph, obs["action_mask"], len(obs["node_mask"]))}

    def logits(self, obs) -> "np.ndarray":
        """The network's masked logits for one env's observation, (max_nodes,) (invalid nodes: a large negative)."""
        import torch

        from ppo_hetgraph import obs_to_tensors

        with torch.no_grad():
            logits, _, _, _ = self.agent.policy(obs_to_tensors(obs, next(self.agent.parameters()).device))
        return logits[0].cpu().numpy()


def committed_choice(logits, obs, commit: float) -> int:
    """The argmax of the masked ``logits`` (max_nodes,), unless the valid node marked ``prev_goal`` (the goal being
    driven to) is within a factor ``commit`` of its probability: then that node."""
    import math

    import numpy as np

    logits = np.asarray(logits, np.float64)
    best = int(np.argmax(logits))
    prev = np.flatnonzero((np.asarray(obs["prev_goal"]) > 0) & (np.asarray(obs["action_mask"]) > 0))
    if len(prev) and logits[prev[0]] >= logits[best] - math.log(commit):
        return int(prev[0])
    return best
