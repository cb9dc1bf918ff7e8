"""The checkpoint and resume rules of ``ppo_hetgraph.py``, kept off its reading path.

What a checkpoint holds (``POLICY_KEYS`` for a policy, ``RUN_KEYS`` besides for a run to resume), which settings a
``--resume`` takes from the command line and which from the checkpoint, which saved fields older versions had, and
the two halves of a resumed run: ``save_run`` writes everything a run needs to go on as if it had never stopped
(weights, optimiser, RNGs, the envs mid-episode, the episode bookkeeping), ``restore_run`` and ``restore_env`` put it
back. The network and its Args stay in the script; the file format itself is ``explore_env.training.checkpoint``'s.
"""

from __future__ import annotations

import io
import pickle
import random
import sys
from dataclasses import asdict, dataclass, fields

import numpy as np
import torch

from ..graph.axis import AxisCache
from ..graph.boundaries import BoundaryCache
from ..graph.edges import edge_lengths
from ..graph.skeleton import ESDFCache
from ..graph.viewpoints import GainCache
from .checkpoint import (
    CheckpointError,
    dataclass_from_dict,
    load_checkpoint,
    merge_resumed,
    read_resume_state,
    save_checkpoint,
)
from .run import check_run_args, weights_are_finite

CHECKPOINT_FORMAT = "ppo_hetgraph/1"
# On --resume: per-invocation fields come from the command line; run-control fields from it when given there;
# every other field is the checkpoint's and must not be contradicted.
INVOCATION_FIELDS = {"resume", "exit_after_iterations", "progress_bar", "torch_threads", "update_threads",
                     "async_envs", "cuda", "backend", "rank_checksum_dir", "chunk_minibatches"}
RUN_CONTROL_FIELDS = {"total_timesteps", "save_model", "save_every", "max_skipped_updates", "track",
                      "wandb_project_name", "wandb_entity", "wandb_mode", "batch_size", "minibatch_size",
                      "num_iterations", "world_size", "local_batch_size", "local_minibatch_size"}
NETWORK_FIELDS = ("encoder", "embed_dim", "alpha", "beta", "gcn_layers", "n_heads", "mha_layers", "mha_mask",
                  "fael_hint")
# network fields that --init-from may turn on over a checkpoint without them (widen_inputs pads their inputs)
WIDENING_FIELDS = ("fael_hint",)
# network options this version removed, each with its value in runs that did not use it: a checkpoint trained with
# another value is refused by name (its network read something this one cannot)
REMOVED_NETWORK_OPTIONS = {"metric_features": False, "goal_memory": False, "global_attention": "paper"}
# training signals this version removed (issue 26's arms 0, 2, 3 and 5), each with its value in runs that did not use
# it: a checkpoint trained with them still acts, but its run does not resume
REMOVED_RUN_OPTIONS = {"critic_inputs": "none", "shaping_coef": 0.0, "lr_schedule": "run", "stage_shares": None,
                       "stage_ent_coefs": None}
# fields of older checkpoints that no longer exist: ignored (the removed options once checked)
DROPPED_FIELDS = {"eval_checkpoint", "eval_episodes", "eval_map_side_m", "eval_decision_hz", "imitate",
                  "imitate_episodes", "imitate_epochs", "imitate_learning_rate", "imitate_hz", "imitate_dagger_rounds",
                  "imitate_dagger_episodes", "anchor", "anchor_coef", "anchor_anneal",
                  "gamma_per_s"} | set(REMOVED_NETWORK_OPTIONS) | set(REMOVED_RUN_OPTIONS)
# fields whose default changed, each with the value that checkpoints saved before the field existed ran with
CHANGED_DEFAULTS = {"teacher_coef": 0.0}  # issue 26: DAgger from the teacher became the default
REMOVED_CRITIC_WEIGHTS = "critic_map."  # arm 2's extra critic input: the actor never read it
POLICY_KEYS = ("model_state_dict", "args", "global_step", "iteration")
RUN_KEYS = ("optimizer_state_dict", "episodes_started", "episodes_finished", "skipped_updates", "torch_rng_state",
            "resume_state")
RANK_SEED_OFFSET = 1_000_003  # rank r's episodes are seeded from seed + r * this (rank 0: the single-process seeds)
# Module paths before issue 34 put the package's modules in stage folders: envs pickled by older versions name
# the old ones, and the unpickler below reads them at the new ones
MOVED_MODULES = {
    "explore_env.grid": "explore_env.world.grid", "explore_env.occupancy": "explore_env.world.occupancy",
    "explore_env.maps": "explore_env.world.maps", "explore_env.scenes": "explore_env.world.scenes",
    "explore_env.floorplans": "explore_env.world.floorplans", "explore_env.office": "explore_env.world.office",
    "explore_env.warehouse": "explore_env.world.warehouse", "explore_env.caves": "explore_env.world.caves",
    "explore_env.mapio": "explore_env.world.mapio", "explore_env.lidar": "explore_env.world.lidar",
    "explore_env.motion": "explore_env.world.motion", "explore_env.boundaries": "explore_env.graph.boundaries",
    "explore_env.axis": "explore_env.graph.axis", "explore_env.skeleton": "explore_env.graph.skeleton",
    "explore_env.viewpoints": "explore_env.graph.viewpoints", "explore_env.reach": "explore_env.graph.reach",
    "explore_env.edges": "explore_env.graph.edges", "explore_env.bridges": "explore_env.graph.bridges",
    "explore_env.dijkstra": "explore_env.graph.dijkstra", "explore_env.graph": "explore_env.graph.hetgraph",
    "explore_env.planners": "explore_env.planners.classical", "explore_env.tours": "explore_env.planners.tours",
    "explore_env.oracle": "explore_env.planners.oracle", "explore_env.policy": "explore_env.planners.policy",
    "explore_env.online": "explore_env.robot.online", "explore_env.ros_node": "explore_env.robot.ros_node",
    "explore_env.resume": "explore_env.training.resume", "explore_env.checkpoint": "explore_env.training.checkpoint",
    "explore_env.training": "explore_env.training.run",
}


class _Unpickler(pickle.Unpickler):
    """Reads a pickle written before the modules moved (``MOVED_MODULES``) as one written today."""

    def find_class(self, module, name):
        return super().find_class(MOVED_MODULES.get(module, module), name)


def load_env_pickle(state: bytes):
    """An env (or any object) pickled by this or an older version, older module paths included."""
    return _Unpickler(io.BytesIO(state)).load()


@dataclass
class RunCounters:
    """A run's counters, saved in its checkpoint by these names and restored by them."""

    global_step: int = 0
    """env decisions so far, all envs (and ranks) together"""
    iteration: int = 0
    """PPO iterations done"""
    episodes_started: int = 0
    """episodes this rank has started (each one's index seeds its map)"""
    episodes_finished: int = 0
    """episodes this rank has finished"""
    skipped_updates: int = 0
    """minibatches skipped for a non-finite loss or gradient"""


def args_from_dict(cls, d: dict):
    """The script's Args (``cls``) from a checkpoint's saved dict; a CheckpointError names a removed network
    option the checkpoint was trained with."""
    for name, unused in REMOVED_NETWORK_OPTIONS.items():
        value = d.get(name, unused)
        if value and value != unused:
            flag = f"--{name.replace('_', '-')}" + ("" if value is True else f" {value}")
            raise CheckpointError(f"this checkpoint was trained with {flag}, which this version removed")
    return dataclass_from_dict(cls, {**CHANGED_DEFAULTS, **d}, DROPPED_FIELDS)


def widen_inputs(src: dict, dst: dict) -> dict:
    """``src``'s weights for a network whose state dict is ``dst``: the same, except first layers that read more
    inputs in ``dst`` (a 2-d weight with the same rows and more columns), whose new columns are zero, so the wider
    network computes exactly what ``src`` did until it learns to read them. Any other difference is passed on as it is,
for ``load_state_dict`` to refuse (``prepare_run`` has already refused another network by name)."""
    out = {}
    for k, v in src.items():
        want = dst.get(k)
        if want is not None and v.dim() == 2 and want.dim() == 2 and v.shape[0] == want.shape[0] \
                and v.shape[1] < want.shape[1]:
            wide = v.new_zeros(want.shape)
            wide[:, : v.shape[1]] = v
            v = wide
        out[k] = v
    return out


def policy_weights(state_dict: dict) -> dict:
    """A checkpoint's weights without those of removed training-only inputs (arm 2's critic map), which acting never
    read: what the network of this version loads."""
    return {k: v for k, v in state_dict.items() if not k.startswith(REMOVED_CRITIC_WEIGHTS)}


def check_resumable(d: dict) -> None:
    """A CheckpointError when a run to be resumed used a training option this version removed (resuming without it
    would silently train something else; --init-from its weights starts a new run)."""
    for name, unused in REMOVED_RUN_OPTIONS.items():
        if d.get(name, unused) != unused:
            raise CheckpointError(f"this run was trained with --{name.replace('_', '-')} {d[name]}, which this "
                                  "version removed; start a new run from its weights with --init-from")


def resumed_args(cli, saved):
    """A resumed run's Args: the checkpoint's, with the command line's per-invocation and given run-control fields."""
    return merge_resumed(cli, saved, INVOCATION_FIELDS, RUN_CONTROL_FIELDS)


def save_policy(path: str, agent, args, global_step: int = 0, iteration: int = 0) -> None:
    """A policy-only checkpoint: weights and args (the Args, or their dict), what ``load_policy`` and
    ``--init-from`` read."""
    save_checkpoint(path, dict(format=CHECKPOINT_FORMAT, model_state_dict=agent.state_dict(),
                               args=args if isinstance(args, dict) else asdict(args), global_step=global_step,
                               iteration=iteration))


def save_run(path: str, agent, optimizer, args, counters: RunCounters, envs, envs_picklable: bool, next_obs,
             ep: dict) -> None:
    """Everything a resumed run needs to go on as if it had never stopped: the ``counters`` (by name), the
    envs pickled mid-episode (when they pickle), their last observation, the episode bookkeeping ``ep`` and every
    RNG. Non-finite weights are never written: the last good checkpoint stays."""
    if not weights_are_finite(agent):
        print(f"ppo_hetgraph: iteration {counters.iteration}: the weights are not finite; {path} is not "
              "overwritten", file=sys.stderr)
        return
    env_states = [pickle.dumps(e, protocol=pickle.HIGHEST_PROTOCOL) for e in envs.get_attr("unwrapped")] \
        if envs_picklable else None
    blob = pickle.dumps(dict(env_states=env_states, next_obs=next_obs, episode=ep, python_rng=random.getstate(),
                             numpy_rng=np.random.get_state()), protocol=pickle.HIGHEST_PROTOCOL)
    save_checkpoint(path, dict(format=CHECKPOINT_FORMAT, model_state_dict=agent.state_dict(),
                               optimizer_state_dict=optimizer.state_dict(), args=asdict(args),
                               torch_rng_state=torch.get_rng_state(), resume_state=blob,
                               **asdict(counters)))


def restore_env(env, state: bytes):
    """A freshly made env put back mid-episode from its pickled unwrapped env (``save_run``'s), brought up to this
    version (``load_env_pickle``: older module paths; ``upgrade_env_state``: older fields)."""
    env.reset(seed=0)  # satisfies the order-enforcing wrapper; the state below replaces it all
    space = env.unwrapped.observation_space  # this version's (an older pickle may lack a key)
    env.unwrapped.__dict__.update(load_env_pickle(state).__dict__)
    env.unwrapped.observation_space = space
    upgrade_env_state(env.unwrapped)
    return env


def upgrade_env_state(env) -> None:
    """What envs pickled by older versions lack, filled in place (the one place that knows them): the incremental
    caches (rebuilt from scratch at the next decision, to the same graph), the route being driven (none), the
    teacher (none), and, in the graph, the bridges' polylines (none) and the edge lengths (straight)."""
    d = env.__dict__
    if d.get("_esdf") is None or d["_esdf"].res_m != env.res_m:
        env._esdf = ESDFCache(env.res_m)
    for name, make in (("_gains", GainCache), ("_axis", AxisCache), ("_boundaries", BoundaryCache)):
        if d.get(name) is None:
            d[name] = make()
    d.setdefault("_route", None)
    d.setdefault("teacher", None)
    g = d.get("graph")
    if g is not None:
        g.__dict__.setdefault("via", {})
        if g.__dict__.get("weights") is None:
            g.weights = edge_lengths(g.pos, g.edges)


def restore_run(resume: dict, state: dict, agent, optimizer, ep: dict, obs_space):
    """Put a --resume checkpoint back: weights, optimiser, RNGs and the episode bookkeeping `ep` (in place).
    Returns its ``RunCounters`` and the envs' last observation, or None when the checkpoint holds no
    env states (its envs start fresh episodes)."""
    try:
        agent.load_state_dict(resume["model_state_dict"])
        optimizer.load_state_dict(resume["optimizer_state_dict"])
    except (RuntimeError, ValueError, KeyError) as e:
        raise CheckpointError(f"does not fit this network and optimiser: {e}") from e
    torch.set_rng_state(resume["torch_rng_state"])
    random.setstate(state["python_rng"])
    np.random.set_state(state["numpy_rng"])
    ep.update({k: state["episode"][k] for k in ep if k in state["episode"]})  # (an older one's extra keys: ignored)
    counters = RunCounters(**{f.name: resume[f.name] for f in fields(RunCounters)})
    if not state["env_states"]:
        return counters, None
    next_obs = state["next_obs"]  # the envs were rebuilt mid-episode from their pickled states
    for k, sp in obs_space.items():  # a key older checkpoints lack: none of it yet
        if k not in next_obs:
            next_obs[k] = np.zeros((len(ep["ret"]),) + sp.shape, sp.dtype)
    return counters, next_obs


def prepare_run(args, world_size: int, args_cls, load_policy, check_env, n_stages: int, name: str = "ppo_hetgraph"):
    """Check a training script's command line, read its --resume / --init-from, fill the runtime fields; exit with
    one line naming the problem. ``args_cls``, ``load_policy`` (path -> (agent, args)) and ``check_env`` (args ->
    None, ValueError on a bad env argument) are the script's, so that nothing here imports it.
    Returns (args, resume checkpoint or None, its resume state or None, initial weights or None)."""
    def fail(msg):
        sys.exit(f"{name}: {msg}")

    if world_size > 1 and args.resume:
        fail("--resume is single-process only (a checkpoint holds rank 0's envs alone); run it without torchrun")
    if args.resume and args.init_from:
        fail("give --resume (continue a run) or --init-from (a new run from its weights), not both")
    resume = state = init_weights = None
    try:
        if args.init_from:
            init_agent, saved = load_policy(args.init_from)  # also checks that its weights fit its own network
            clash = [f"--{f.replace('_', '-')}: checkpoint {getattr(saved, f)!r}, command line {getattr(args, f)!r}"
                     for f in NETWORK_FIELDS if getattr(saved, f) != getattr(args, f)
                     and not (f in WIDENING_FIELDS and not getattr(saved, f))]
            if clash:
                fail(f"--init-from {args.init_from!r} holds another network:\n  " + "\n  ".join(clash))
            init_weights = init_agent.state_dict()
        if args.resume:
            resume = load_checkpoint(args.resume, CHECKPOINT_FORMAT, POLICY_KEYS)
            state = read_resume_state(resume, args.resume, RUN_KEYS)
            check_resumable(resume["args"])
            args = resumed_args(args, args_from_dict(args_cls, resume["args"]))
    except CheckpointError as e:
        fail(str(e))
    try:
        check_run_args(args, world_size, n_stages)
    except ValueError as e:
        fail(str(e))
    try:  # the env checks its own arguments: a bad one fails here, with the env's message, not in a worker
        check_env(args)
    except ValueError as e:
        fail(f"bad environment argument: {e}")
    return args, resume, state, init_weights
