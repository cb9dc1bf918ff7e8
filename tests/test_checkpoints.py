"""Checkpoints of ppo_hetgraph.py: a policy's round trip, corrupt, foreign and mismatched files refused with a clear
error, --resume's rules for the command line, and checkpoints of network options this version removed refused by
name. (Every bad checkpoint the scripts meet, end to end: tests/test_bad_inputs.py.)"""

import os
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import pytest
import torch

import ppo_hetgraph as ph
from explore_env.training.checkpoint import save_checkpoint
from explore_env.training.resume import resumed_args

ROOT = Path(__file__).resolve().parent.parent

PROPOSED = str(Path(__file__).resolve().parent.parent / "checkpoints" / "proposed.pt")


def test_checkpoint_round_trip_and_clear_errors(tmp_path):
    args = ph.Args(encoder="gcn", embed_dim=32)
    agent = ph.Agent(args)
    payload = dict(format=ph.CHECKPOINT_FORMAT, model_state_dict=agent.state_dict(), args=asdict(args),
                   global_step=10, iteration=1)
    path = str(tmp_path / "run" / "checkpoint.pt")
    save_checkpoint(path, payload)
    assert os.listdir(tmp_path / "run") == ["checkpoint.pt"]  # no temp file left behind
    loaded, loaded_args = ph.load_policy(path)
    assert loaded_args == args
    for (k, a), (_, b) in zip(agent.state_dict().items(), loaded.state_dict().items()):
        assert torch.equal(a, b), k

    raw = open(path, "rb").read()
    (tmp_path / "truncated.pt").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "garbage.pt").write_bytes(b"not a checkpoint at all")
    for name in ("truncated.pt", "garbage.pt", "missing.pt"):
        with pytest.raises(ph.CheckpointError, match="corrupt|does not exist"):
            ph.load_policy(str(tmp_path / name))
    torch.save({"weights": 1}, tmp_path / "foreign.pt")
    with pytest.raises(ph.CheckpointError, match="not a ppo_hetgraph"):
        ph.load_policy(str(tmp_path / "foreign.pt"))
    wrong = dict(payload, args=asdict(ph.Args(encoder="hybrid", embed_dim=32)))
    save_checkpoint(str(tmp_path / "wrong.pt"), wrong)
    with pytest.raises(ph.CheckpointError, match="does not match"):
        ph.load_policy(str(tmp_path / "wrong.pt"))


def test_resume_rejects_a_command_line_that_contradicts_the_checkpoint():
    saved = ph.Args(encoder="gcn", seed=3, total_timesteps=1000)
    with pytest.raises(ph.CheckpointError, match="--encoder"):
        resumed_args(ph.Args(encoder="mha", resume="x"), saved)
    merged = resumed_args(ph.Args(resume="x", total_timesteps=5000, exit_after_iterations=2), saved)
    assert (merged.encoder, merged.seed, merged.total_timesteps, merged.exit_after_iterations) == ("gcn", 3, 5000, 2)
    interrupted = ph.Args(encoder="gcn", seed=3, total_timesteps=1000, exit_after_iterations=1, save_model=True)
    merged = resumed_args(ph.Args(resume="x"), interrupted)  # defaults on the command line: the run's own
    assert (merged.total_timesteps, merged.save_model, merged.exit_after_iterations) == (1000, True, None)


@pytest.mark.parametrize("field, used, unused, flag", [
    ("goal_memory", True, False, "--goal-memory"),
    ("global_attention", "kernel", "paper", "--global-attention kernel"),
])
def test_a_checkpoint_trained_with_a_removed_network_option_is_refused_by_name(tmp_path, field, used, unused, flag):
    from explore_env.training.checkpoint import CheckpointError

    ckpt = torch.load(PROPOSED, weights_only=True)
    ckpt["args"] = dict(ckpt["args"], **{field: used})
    path = tmp_path / "removed.pt"
    torch.save(ckpt, path)
    with pytest.raises(CheckpointError, match=flag):
        ph.load_policy(str(path))
    ckpt["args"][field] = unused  # the field of runs before its removal: ignored
    torch.save(ckpt, path)
    ph.load_policy(str(path))


def test_an_env_pickled_by_an_older_version_resumes_to_the_same_episode():
    """An env state without what later versions added (the incremental caches, the route being driven, the
    teacher; the graph's bridges and edge lengths), restored by resume.restore_env, steps on exactly as the env
    that was pickled: the caches rebuild the same graph from scratch."""
    import pickle

    import gymnasium as gym
    import numpy as np

    from explore_env.training.resume import restore_env

    def make():
        return gym.make("explore_env/HetGraphExplore-v0", scene="partitions", map_side_m=20, res_m=0.4)

    env = make()
    obs, _ = env.reset(seed=2)
    for _ in range(4):
        obs, *_ = env.step(int(np.flatnonzero(obs["action_mask"])[-1]))
    old = pickle.loads(pickle.dumps(env.unwrapped))
    for name in ("_esdf", "_gains", "_axis", "_boundaries", "_route", "teacher"):
        del old.__dict__[name]
    del old.graph.__dict__["via"], old.graph.__dict__["weights"]
    restored = restore_env(make(), pickle.dumps(old))
    for _ in range(6):
        a = int(np.flatnonzero(obs["action_mask"])[-1])
        obs, r, *_ = env.step(a)
        obs2, r2, *_ = restored.step(a)
        assert r == r2
        for k in obs:
            assert np.array_equal(obs[k], obs2[k]), k


def test_envs_pickled_under_the_old_flat_module_paths_resume_and_step():
    """The shipped checkpoints were saved before the package's modules moved into stage folders (issue 34): their
    pickled envs name ``explore_env.graph``, ``explore_env.skeleton`` and the like. Each loads through
    resume.MOVED_MODULES as today's classes, and the restored env steps from where it was saved."""
    import numpy as np

    from explore_env.env import HetGraphExploreEnv
    from explore_env.graph.hetgraph import HetGraph
    from explore_env.graph.skeleton import ESDFCache
    from explore_env.training.checkpoint import load_checkpoint, read_resume_state
    from explore_env.training.resume import CHECKPOINT_FORMAT, MOVED_MODULES, load_env_pickle, restore_env

    path = ROOT / "checkpoints" / "proposed.pt"
    ckpt = load_checkpoint(str(path), CHECKPOINT_FORMAT)
    blob = read_resume_state(ckpt, str(path))["env_states"][0]
    assert b"explore_env.skeleton" in blob and b"explore_env.world" not in blob  # written under the old paths
    env = load_env_pickle(blob)
    assert type(env) is HetGraphExploreEnv and type(env.graph) is HetGraph and type(env._esdf) is ESDFCache
    assert all(v.startswith("explore_env.") and v.count(".") == 2 for v in MOVED_MODULES.values())
    kw = {k: ckpt["args"][k] for k in ("res_m", "sensor_range_m", "max_nodes")}
    restored = restore_env(gym.make("explore_env/HetGraphExplore-v0", scene=tuple(ckpt["args"]["scenes"]), **kw), blob)
    obs = restored.unwrapped._obs()
    assert obs["action_mask"].any()
    _, _, terminated, truncated, info = restored.step(int(np.flatnonzero(obs["action_mask"])[0]))
    assert info["decisions"] == env.decisions + 1
