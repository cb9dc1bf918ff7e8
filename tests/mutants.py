"""Plant each of issue 18's six bugs in a copy of the committed code (git archive HEAD) and run the tests that must
catch it; each line should end in "failed". Not collected by pytest (the file name does not start with test_).

    python tests/mutants.py [OUT]       # OUT: a scratch folder (default: a temporary one)
"""
import os
import shutil
import subprocess
import sys
import tempfile

SRC = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="mutants-")
BUGS = [
 ("gae-no-reset", "ppo_hetgraph.py", "advantages[t] = lastgaelam = delta + gamma * gae_lambda * (1.0 - ends[t]) * lastgaelam",
  "advantages[t] = lastgaelam = delta + gamma * gae_lambda * lastgaelam", ["tests/test_ppo_core.py::test_gae_on_a_four_step_rollout_with_one_termination_and_one_truncation", "tests/test_ppo_core.py::test_a_short_fixed_seed_run_trains_the_pinned_weights"]),
 ("no-adv-norm", "ppo_hetgraph.py", "    if args.norm_adv:\n        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)\n", "",
  ["tests/test_ppo_core.py::test_advantages_are_normalised_per_minibatch", "tests/test_ppo_core.py::test_a_short_fixed_seed_run_trains_the_pinned_weights"]),
 ("query-node-0", "ppo_hetgraph.py", "h_c = h_o.gather(1, robot.view(-1, 1, 1).expand(-1, 1, h_o.shape[-1])).squeeze(1)", "h_c = h_o[:, 0]",
  ["tests/test_ppo_core.py::test_a_trained_policys_logits_follow_the_robot_when_its_index_moves"]),
 ("lidar-short", "explore_env/world/lidar.py", "            if t > range_cells:\n", "            if t > range_cells - 1.0:\n",
  ["tests/test_ppo_core.py::test_a_cell_exactly_at_the_lidar_range_is_seen_and_the_next_one_is_not"]),
 ("goal-strict", "explore_env/env.py", "completed = coverage >= self.coverage_goal", "completed = coverage > self.coverage_goal",
  ["tests/test_ppo_core.py::test_coverage_exactly_at_the_goal_completes_the_episode"]),
 ("mean-completed", "benchmarks/table1.py", "            if not eps:\n                continue\n", "            eps = [e for e in eps if e[\"completed\"]]\n            if not eps:\n                continue\n",
  ["tests/test_ppo_core.py::test_table1_means_count_every_episode_completed_or_not"]),
]
for name, f, old, new, tests in BUGS:
    d = os.path.join(OUT, name)
    shutil.rmtree(d, ignore_errors=True)
    subprocess.run(f"git -C {SRC} archive HEAD | (mkdir -p {d} && tar x -C {d})", shell=True, check=True)
    p = os.path.join(d, f); s = open(p).read()
    assert s.count(old) >= 1, (name, "pattern missing")
    open(p, "w").write(s.replace(old, new))
    env = dict(os.environ, PYTHONPATH=d)
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-o", "addopts=", "-p", "no:cacheprovider", *tests], cwd=d, env=env, capture_output=True, text=True)
    failed = [l for l in r.stdout.splitlines() if l.startswith("FAILED")]
    print(name, "rc", r.returncode, "| failed:", [l.split("::")[-1].split(" ")[0] for l in failed], r.stdout.strip().splitlines()[-1][:80])
