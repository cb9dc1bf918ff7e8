"""End-to-end runs of ppo_hetgraph.py in a subprocess, as CleanRL's own tests do, on tiny maps.

Each run trains for a few iterations on 16 m maps at 0.4 m resolution, in a temporary working directory, and the
test reads what it left behind: TensorBoard events, checkpoints, the evaluation table (benchmarks/table1.py).
"""

import glob
import os
import subprocess
import sys

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import ppo_hetgraph as ph

pytestmark = pytest.mark.slow  # end to end: left out of the inner loop (-m "not slow")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "ppo_hetgraph.py")
TABLE1 = os.path.join(ROOT, "benchmarks", "table1.py")
TINY = ["--map-side-m", "16", "16", "--res-m", "0.4", "--num-envs", "2", "--num-steps", "16", "--num-minibatches",
        "2", "--update-epochs", "2", "--no-progress-bar", "--seed", "3"]
METRICS = [
    "charts/episodic_return", "charts/SPS", "losses/value_loss", "losses/policy_loss", "losses/entropy",
    "losses/approx_kl", "losses/clipfrac", "losses/explained_variance", "charts/learning_rate",
    "charts/exploration_rate", "charts/coverage", "charts/travel_distance", "charts/exploration_time",
    "charts/curriculum_stage", "charts/decision_hz", "charts/skipped_updates",
]


def run(args, cwd, timeout=120, script=SCRIPT):
    env = dict(os.environ)
    env.pop("WANDB_API_KEY", None)
    proc = subprocess.run([sys.executable, script, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    return proc


def ok(proc):
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def scalars(run_dir):
    out = {}
    for f in sorted(glob.glob(os.path.join(run_dir, "events.out.tfevents.*"))):
        ea = EventAccumulator(f)
        ea.Reload()
        for tag in ea.Tags()["scalars"]:
            out.setdefault(tag, []).extend(e.value for e in ea.Scalars(tag))
    return out


def only_run_dir(cwd, exp_name):
    dirs = glob.glob(os.path.join(cwd, "runs", f"*__{exp_name}__*"))
    assert len(dirs) == 1, dirs
    return dirs[0]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """A 3-iteration curriculum run with --save-model: the reference for the resume test."""
    cwd = tmp_path_factory.mktemp("full")
    ok(run(["--curriculum", "--total-timesteps", "96", "--save-model", "--exp-name", "full", *TINY], cwd))
    return only_run_dir(cwd, "full")


def test_curriculum_run_writes_cleanrl_and_paper_metrics(uninterrupted):
    tags = scalars(uninterrupted)
    for name in METRICS:
        assert name in tags, f"{name} missing from TensorBoard events"
    assert {1.0, 4.0} <= set(tags["charts/curriculum_stage"])  # the run passed from stage 1 to stage 4
    assert 0.0 in tags["charts/decision_hz"]  # full-traversal episodes happened
    assert all(0.0 <= c <= 1.0 for c in tags["charts/coverage"])


@pytest.mark.parametrize("encoder", ["gcn", "mha"])
def test_ablation_encoders_train(encoder, tmp_path):
    extra = ["--track", "--wandb-mode", "offline"] if encoder == "gcn" else []  # wandb, with no network or key
    ok(run(["--curriculum", "--total-timesteps", "64", "--encoder", encoder, "--exp-name", encoder, *extra, *TINY],
           tmp_path))
    tags = scalars(only_run_dir(tmp_path, encoder))
    for name in METRICS:
        assert name in tags, f"{name} missing from TensorBoard events"
    if extra:
        assert glob.glob(os.path.join(tmp_path, "wandb", "offline-run-*"))


def test_checkpoint_holds_weights_optimiser_counters_args_and_rng_states(uninterrupted):
    path = os.path.join(uninterrupted, "checkpoint.pt")
    assert [f for f in os.listdir(uninterrupted) if f.endswith(".tmp")] == []  # atomic write left no temp file
    ckpt = torch.load(path, weights_only=True)
    for key in ("model_state_dict", "optimizer_state_dict", "args", "global_step", "iteration", "episodes_started",
                "episodes_finished", "torch_rng_state", "resume_state"):
        assert key in ckpt, key
    assert ckpt["global_step"] == 96 and ckpt["iteration"] == 3 and ckpt["args"]["encoder"] == "hybrid"


def test_interrupted_and_resumed_run_ends_with_the_same_weights(uninterrupted, tmp_path):
    ok(run(["--curriculum", "--total-timesteps", "96", "--save-model", "--exp-name", "full", "--exit-after-iterations",
            "1", *TINY], tmp_path))
    part = os.path.join(only_run_dir(tmp_path, "full"), "checkpoint.pt")
    assert torch.load(part, weights_only=True)["iteration"] == 1
    ok(run(["--resume", part, "--no-progress-bar"], tmp_path))
    a = torch.load(os.path.join(uninterrupted, "checkpoint.pt"), weights_only=True)
    b = torch.load(part, weights_only=True)
    assert (b["iteration"], b["global_step"], b["episodes_finished"]) == \
        (a["iteration"], a["global_step"], a["episodes_finished"])
    for k, v in a["model_state_dict"].items():
        assert torch.equal(v, b["model_state_dict"][k]), k


def test_update_threads_change_only_the_float_rounding(uninterrupted, tmp_path):
    """The PPO update on 1 thread (uninterrupted: on every core of this machine) trains the same run: same
    episodes, weights equal up to the order of float sums."""
    ok(run(["--curriculum", "--total-timesteps", "96", "--save-model", "--exp-name", "one", "--update-threads", "1",
            *TINY], tmp_path))
    a = torch.load(os.path.join(uninterrupted, "checkpoint.pt"), weights_only=True)
    b = torch.load(os.path.join(only_run_dir(tmp_path, "one"), "checkpoint.pt"), weights_only=True)
    assert b["args"]["update_threads"] == 1 and a["args"]["update_threads"] is None
    assert (b["global_step"], b["episodes_finished"]) == (a["global_step"], a["episodes_finished"])
    for k, v in a["model_state_dict"].items():
        torch.testing.assert_close(b["model_state_dict"][k], v, rtol=1e-4, atol=1e-5, msg=k)


def test_resume_with_a_contradicting_command_line_fails_clearly(uninterrupted, tmp_path):
    proc = run(["--resume", os.path.join(uninterrupted, "checkpoint.pt"), "--encoder", "mha"], tmp_path)
    assert proc.returncode != 0 and "--encoder" in proc.stderr and "does not match" in proc.stderr


def test_init_from_starts_a_new_run_from_the_checkpoints_weights(uninterrupted, tmp_path):
    src = os.path.join(uninterrupted, "checkpoint.pt")
    # learning rate 0: the new run's final weights are its initial weights, so they must be the checkpoint's
    ok(run(["--init-from", src, "--no-curriculum", "--learning-rate", "0", "--total-timesteps", "32",
            "--save-model", "--exp-name", "ft", *TINY], tmp_path))
    a = torch.load(src, weights_only=True)
    b = torch.load(os.path.join(only_run_dir(tmp_path, "ft"), "checkpoint.pt"), weights_only=True)
    assert b["global_step"] == 32 and b["iteration"] == 1 and b["args"]["init_from"] == src  # a fresh run
    assert a["global_step"] != b["global_step"]
    for k, v in a["model_state_dict"].items():
        assert torch.equal(v, b["model_state_dict"][k]), k
    # the fine-tune resumes like any run: from its own checkpoint, not from the one it was started from
    ft_ckpt = os.path.join(only_run_dir(tmp_path, "ft"), "checkpoint.pt")
    ok(run(["--resume", ft_ckpt, "--total-timesteps", "64", "--no-progress-bar"], tmp_path))
    c = torch.load(ft_ckpt, weights_only=True)
    assert c["global_step"] == 64 and c["iteration"] == 2 and c["args"]["init_from"] == src


def test_init_from_with_the_fael_hint_widens_the_network_and_the_reverse_is_refused(uninterrupted, tmp_path):
    src = os.path.join(uninterrupted, "checkpoint.pt")
    ok(run(["--init-from", src, "--fael-hint", "--no-curriculum", "--learning-rate", "0", "--total-timesteps", "32",
            "--save-model", "--exp-name", "hint", *TINY], tmp_path))
    a = torch.load(src, weights_only=True)["model_state_dict"]
    wide = os.path.join(only_run_dir(tmp_path, "hint"), "checkpoint.pt")
    b = torch.load(wide, weights_only=True)
    assert b["args"]["fael_hint"] is True
    for k, v in a.items():  # learning rate 0: the source's weights, the first layers padded with zero columns
        w = b["model_state_dict"][k]
        if w.shape == v.shape:
            assert torch.equal(w, v), k
        else:
            assert k.startswith("embed.mlps.") and torch.equal(w[:, :-2], v) and not w[:, -2:].any(), k
    # a network that reads the hint cannot drop it (checked in this process: the same check the script runs first)
    from explore_env.training.resume import prepare_run

    with pytest.raises(SystemExit, match=r"holds another network:\n  --fael-hint: checkpoint True, command line False"):
        prepare_run(ph.Args(init_from=wide), 1, ph.Args, ph.load_policy, lambda a: None, len(ph.CURRICULUM))


def test_init_from_another_network_or_with_resume_fails_clearly(uninterrupted, tmp_path):
    src = os.path.join(uninterrupted, "checkpoint.pt")
    proc = run(["--init-from", src, "--encoder", "mha", *TINY], tmp_path)
    assert proc.returncode != 0 and "holds another network" in proc.stderr and "--encoder" in proc.stderr
    proc = run(["--init-from", src, "--resume", src], tmp_path)
    assert proc.returncode != 0 and "not both" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_corrupt_checkpoint_fails_clearly(tmp_path):
    bad = tmp_path / "checkpoint.pt"
    bad.write_bytes(b"\x00garbage, not a checkpoint")
    for flag in ("--resume", "--init-from"):
        proc = run([flag, str(bad)], tmp_path)
        assert proc.returncode != 0 and "corrupt" in proc.stderr, proc.stderr[-2000:]
        assert "Traceback" not in proc.stderr
    proc = run(["--checkpoint", str(bad), "--methods", "--quick", "--no-oracle", "--workers", "1", "--out",
                str(tmp_path / "t1")], tmp_path, script=TABLE1)
    assert proc.returncode != 0 and "corrupt" in proc.stderr, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr


def test_resuming_a_policy_only_checkpoint_fails_clearly(uninterrupted, tmp_path):
    ckpt = torch.load(os.path.join(uninterrupted, "checkpoint.pt"), weights_only=True)
    policy_only = {k: ckpt[k] for k in ("format", "model_state_dict", "args", "global_step", "iteration")}
    torch.save(policy_only, tmp_path / "policy.pt")
    proc = run(["--resume", str(tmp_path / "policy.pt")], tmp_path)
    assert proc.returncode != 0 and "not a run to resume" in proc.stderr and "Traceback" not in proc.stderr


def test_table1_evaluates_a_trained_checkpoint_with_the_papers_metrics(uninterrupted, tmp_path):
    out = tmp_path / "t1"
    ok(run(["--checkpoint", os.path.join(uninterrupted, "checkpoint.pt"), "--methods", "--trials", "1",
            "--scenes", "pillars", "maze", "--map-side-m", "16", "--decision-hz", "None", "--no-oracle",
            "--workers", "1", "--out", str(out)], tmp_path, script=TABLE1))
    table = (out / "table1.md").read_text()
    for word in ("Runtime (s)", "Expl. time avg (s)", "Distance avg (m)", "Velocity (m/s)", "Pillars", "Maze",
                 "Proposed"):
        assert word in table, table


def test_non_finite_updates_stop_the_run_with_a_clear_message(tmp_path):
    proc = run(["--total-timesteps", "320", "--learning-rate", "1e30", "--max-skipped-updates", "3", "--save-model",
                "--save-every", "1", "--exp-name", "nan", *TINY], tmp_path)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "non-finite loss or gradient" in proc.stderr
    assert max(scalars(only_run_dir(tmp_path, "nan"))["charts/skipped_updates"]) >= 3
    assert not glob.glob(os.path.join(tmp_path, "runs", "*", "checkpoint.pt"))  # nothing saved from a failing run


def test_sigkill_at_a_random_moment_then_resume_ends_with_the_same_weights(uninterrupted, tmp_path):
    """Kill -9 the trainer at a random moment after its first periodic checkpoint, resume, and
    compare with the uninterrupted run: checkpoints are atomic and hold everything."""
    import random
    import signal
    import time

    proc = subprocess.Popen([sys.executable, SCRIPT, "--curriculum", "--total-timesteps", "96", "--save-model",
                             "--save-every", "1", "--exp-name", "full", *TINY], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not glob.glob(os.path.join(tmp_path, "runs", "*", "checkpoint.pt")) and time.time() < deadline:
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    time.sleep(random.Random(os.getpid()).uniform(0.0, 1.5))
    if proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    part = os.path.join(only_run_dir(tmp_path, "full"), "checkpoint.pt")
    left = os.listdir(os.path.dirname(part))  # no stray copy beside the checkpoint and the stage-start policies
    assert [f for f in left if f.endswith(".pt") and f != "checkpoint.pt" and not f.startswith("stage")] == []
    ok(run(["--resume", part, "--no-progress-bar"], tmp_path))
    a = torch.load(os.path.join(uninterrupted, "checkpoint.pt"), weights_only=True)
    b = torch.load(part, weights_only=True)
    assert (b["iteration"], b["global_step"]) == (a["iteration"], a["global_step"])
    for k, v in a["model_state_dict"].items():
        assert torch.equal(v, b["model_state_dict"][k]), k


def test_trains_on_the_floor_plan_scenes(tmp_path):
    """--scenes office warehouse: the new families train like the paper's (0.4 m/cell: doors 2-3 cells)."""
    ok(run(["--scenes", "office", "warehouse", "--map-side-m", "16", "16", "--res-m", "0.4", "--num-envs", "1",
            "--num-steps", "16", "--total-timesteps", "32", "--no-async-envs", "--no-progress-bar",
            "--exp-name", "floor"], str(tmp_path)))
    tags = scalars(only_run_dir(str(tmp_path), "floor"))
    assert "losses/value_loss" in tags and "charts/SPS" in tags
