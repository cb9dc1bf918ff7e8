"""ppo_hetgraph.py under torchrun (gloo on CPU), and the single-process checkpoint format it must keep reading.

The distributed runs launch `python -m torch.distributed.run` (the venv's torchrun) on tiny 16 m maps; each rank
writes the SHA-256 of its final weights with --rank-checksum-dir, and the ranks must agree.
"""

import os
import subprocess
import sys

import pytest
import torch

pytestmark = pytest.mark.slow  # end to end: left out of the inner loop (-m "not slow")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "ppo_hetgraph.py")
FORMAT1 = os.path.join(ROOT, "tests", "data", "checkpoint_format1.pt")  # written by the pre-torchrun script
TINY = ["--map-side-m", "16", "16", "--res-m", "0.4", "--num-steps", "16", "--num-minibatches", "2",
        "--update-epochs", "2", "--no-progress-bar", "--no-async-envs", "--seed", "3"]


def run(cmd, cwd, timeout=180):
    env = dict(os.environ)
    for k in ("WANDB_API_KEY", "WORLD_SIZE", "RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"):
        env.pop(k, None)
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def torchrun(nproc, args, cwd):
    return run([sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={nproc}", SCRIPT,
                *args], cwd)


def checksums(d):
    return {f: open(os.path.join(d, f)).read().strip() for f in sorted(os.listdir(d))}


def test_two_ranks_finish_with_identical_weights(tmp_path):
    proc = torchrun(2, ["--total-timesteps", "64", "--local-num-envs", "1", "--target-kl", "0.5", "--save-model",
                        "--rank-checksum-dir", "sums", "--exp-name", "dist", *TINY], tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    sums = checksums(tmp_path / "sums")
    assert list(sums) == ["rank0.sha256", "rank1.sha256"]
    assert sums["rank0.sha256"] == sums["rank1.sha256"]
    runs = os.listdir(tmp_path / "runs")  # rank 0 alone logged and saved: one run directory
    assert len(runs) == 1 and os.path.isfile(tmp_path / "runs" / runs[0] / "checkpoint.pt")
    ckpt = torch.load(tmp_path / "runs" / runs[0] / "checkpoint.pt", weights_only=True)
    assert ckpt["global_step"] == 64 and ckpt["args"]["num_envs"] == 2 and ckpt["args"]["world_size"] == 2


def test_resume_under_torchrun_is_refused_clearly(tmp_path):
    proc = torchrun(2, ["--resume", FORMAT1, *TINY], tmp_path)
    assert proc.returncode != 0 and "--resume is single-process only" in proc.stderr


def test_single_process_still_writes_a_checksum(tmp_path):
    proc = run([sys.executable, SCRIPT, "--total-timesteps", "16", "--num-envs", "1", "--rank-checksum-dir", "sums",
                "--exp-name", "one", *TINY], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert list(checksums(tmp_path / "sums")) == ["rank0.sha256"]


def test_a_format_1_checkpoint_still_loads_and_resumes(tmp_path):
    from ppo_hetgraph import load_policy

    agent, args = load_policy(FORMAT1)
    assert args.embed_dim == 16 and args.max_nodes == 128 and args.local_num_envs is None
    ckpt = torch.load(FORMAT1, weights_only=True)
    for k, v in agent.state_dict().items():
        assert torch.equal(v, ckpt["model_state_dict"][k]), k
    resumed = tmp_path / "checkpoint.pt"
    resumed.write_bytes(open(FORMAT1, "rb").read())
    proc = run([sys.executable, SCRIPT, "--resume", str(resumed), "--total-timesteps", "192", "--no-progress-bar"],
               tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    after = torch.load(resumed, weights_only=True)
    assert (after["iteration"], after["global_step"]) == (ckpt["iteration"] + 1, 192)


def test_num_envs_that_do_not_split_over_the_ranks_are_refused_clearly(tmp_path):
    proc = torchrun(2, ["--total-timesteps", "16", "--num-envs", "3", *TINY], tmp_path)
    assert proc.returncode != 0 and "--num-envs 3 does not split over 2 ranks; give --local-num-envs" in proc.stderr


def test_non_finite_updates_stop_every_rank_together(tmp_path):
    proc = torchrun(2, ["--total-timesteps", "320", "--local-num-envs", "1", "--learning-rate", "1e30",
                        "--max-skipped-updates", "3", "--exp-name", "nan", *TINY], tmp_path)
    assert proc.returncode != 0  # no deadlock: the run ends (within the timeout) on both ranks
    assert proc.stderr.count("non-finite loss or gradient") == 2, proc.stderr[-3000:]
