"""Every bad input the project rejects, and the error it gets: the table of docs/bad_inputs.md, row by row.

Maps and env arguments are checked in-process (their own tests in test_maps.py, test_mapio.py and test_env.py cover
them too, and are named in the table); ppo_hetgraph.py's command line and checkpoints through the script, which must
exit non-zero with its one-line message and no traceback: all the cases in one subprocess (tests/script_cases.py
reports each as a process of its own would end; one test checks that against two cases in processes of their
own). `python tests/test_bad_inputs.py` prints the table's
rows with the messages as they are now.
"""

import os
import re
import subprocess
import sys

import numpy as np
import pytest
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "ppo_hetgraph.py")
IMITATE = os.path.join(ROOT, "ppo_hetgraph_imitate.py")
FORMAT1 = os.path.join(ROOT, "tests", "data", "checkpoint_format1.pt")

from explore_env.env import HetGraphExploreEnv
from explore_env.world.mapio import load_map
from explore_env.world.maps import GridMap, random_start, validate_map
from explore_env.world.scenes import make_scene


def room(h, w, res=0.2, start=None):
    occ = np.zeros((h, w), bool)
    occ[0], occ[-1], occ[:, 0], occ[:, -1] = True, True, True, True
    return GridMap(occ, res, start, name="room")


def sealed(tmp=None):
    """A 36 x 5 m hall and a 2.6 m closet beside it, joined by a 0.2 m slit; the start in the closet."""
    occ = np.zeros((30, 200), bool)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
    occ[:, 183:185] = True
    occ[14:15, 183:185] = False  # the slit: no robot passes
    gm = GridMap(occ, 0.2, (38.3, 3.0), name="sealed")
    if tmp is None:
        return gm
    from explore_env.world.mapio import save_png

    path = os.path.join(tmp, "sealed.png")
    save_png(gm, path)
    return path


def narrow_png(tmp):
    """Corridors 0.2 m wide (one cell) and nothing wider."""
    occ = np.ones((20, 20), bool)
    occ[2:18:3, 1:19] = False
    from explore_env.world.mapio import save_png

    path = os.path.join(tmp, "narrow.png")
    save_png(GridMap(occ, 0.2, name="narrow"), path)
    return path


def write(tmp, name, data):
    path = os.path.join(tmp, name)
    with open(path, "wb") as f:
        f.write(data)
    return path


def stepped_env():
    env = HetGraphExploreEnv(scene="pillars", map_side_m=12.0, res_m=0.4, sensor_range_m=6.0, max_nodes=256)
    obs, _ = env.reset(seed=0)
    return env, obs


# (id, what, call(tmp), exception, message regex, existing test that also covers it)
MAP_CASES = [
    ("no-free-cell", "a map with no free cell", lambda t: validate_map(GridMap(np.ones((5, 5), bool), 0.2, name="full")),
     ValueError, r"full: the map has no free cell", "test_maps.py::test_validate_map_rejects_maps_without_room_for_the_robot"),
    ("no-room", "free space narrower than the robot", lambda t: validate_map(room(3, 30)), ValueError,
     r"room: no free cell has clearance >= the robot radius 0.25 m .* too small for the robot",
     "test_maps.py::test_validate_map_rejects_maps_without_room_for_the_robot"),
    ("start-in-obstacle", "start inside an obstacle", lambda t: validate_map(room(20, 20, start=(0.1, 0.1))),
     ValueError, r"room: start \(0.10, 0.10\) m is inside an obstacle", "test_maps.py::test_validate_map_rejects_bad_starts"),
    ("start-outside", "start outside the map", lambda t: validate_map(room(20, 20, start=(-1.0, 2.0))), ValueError,
     r"room: start \(-1.00, 2.00\) m is outside the map", "test_maps.py::test_validate_map_rejects_bad_starts"),
    ("start-too-tight", "start region too small for the robot", lambda t: validate_map(room(20, 20, start=(0.3, 2.0))),
     ValueError, r"start region too small for the robot", "test_maps.py::test_validate_map_rejects_bad_starts"),
    ("start-sealed", "start region sealed off from the rest of the map", lambda t: validate_map(sealed()),
     ValueError, r"sealed: start \(38.30, 3.00\) m is sealed off: a robot of radius 0.25 m can reach .* m\^2 from it",
     "test_maps.py::test_validate_map_rejects_a_sealed_off_start"),
    ("no-start-room", "no cell with room for a random start", lambda t: random_start(room(4, 40), 0), ValueError,
     r"no free cell with clearance >= 0.5 m", "test_maps.py::test_random_start_without_room_is_an_error"),
    ("bad-resolution", "map resolution <= 0", lambda t: validate_map(GridMap(np.zeros((5, 5), bool), -0.2)), ValueError,
     r"resolution res_m must be a positive number", "test_maps.py::test_validate_map_rejects_maps_without_room_for_the_robot"),
    ("scene-res-too-coarse", "scene resolution above 0.5 m", lambda t: make_scene("maze", 0, res_m=0.8), ValueError,
     r"res_m must be at most 0.5", "test_maps.py::test_bad_scene_arguments_are_rejected"),
    ("unknown-scene", "unknown scene name", lambda t: make_scene("forest", 0), ValueError,
     r"unknown scene 'forest'; valid scenes: pillars, partitions, maze", "test_maps.py::test_bad_scene_arguments_are_rejected"),
    ("missing-file", "map file that does not exist", lambda t: load_map(os.path.join(t, "nope.png")),
     FileNotFoundError, r"nope.png", "test_mapio.py::test_missing_file_is_a_file_not_found_error"),
    ("unreadable-image", "unreadable image file", lambda t: load_map(write(t, "broken.png", b"\x89PNG not really")),
     ValueError, r"broken.png: cannot read the image", "test_mapio.py::test_bad_map_files_are_value_errors_naming_file_and_problem"),
    ("bad-extension", "unsupported file type", lambda t: load_map(write(t, "notes.txt", b"hello")), ValueError,
     r"unsupported map file extension '.txt'", "test_mapio.py::test_bad_map_files_are_value_errors_naming_file_and_problem"),
    ("bad-yaml", "ROS yaml that does not parse", lambda t: load_map(write(t, "bad.yaml", b"image: [unclosed\n")),
     ValueError, r"bad.yaml: not valid YAML", "test_mapio.py::test_bad_map_files_are_value_errors_naming_file_and_problem"),
    ("yaml-bad-resolution", "ROS yaml with resolution <= 0",
     lambda t: load_map(write(t, "res.yaml", b"image: a.pgm\nresolution: -0.1\norigin: [0, 0, 0]\n")), ValueError,
     r"res.yaml: resolution must be a positive number", "test_mapio.py::test_bad_map_files_are_value_errors_naming_file_and_problem"),
]

ENV_CASES = [
    ("env-sealed-start", "map_path= a PNG whose start block is sealed off",
     lambda t: HetGraphExploreEnv(map_path=sealed(t)), ValueError, r"sealed\.png: start .* is sealed off", None),
    ("env-no-room", "map_path= a PNG whose free space is all narrower than the robot",
     lambda t: HetGraphExploreEnv(map_path=narrow_png(t)), ValueError,
     r"narrow\.png: no free cell has clearance >= the robot radius 0.25 m", None),
    ("env-unknown-scene", "scene='forest'", lambda t: HetGraphExploreEnv(scene="forest"), ValueError,
     r"scene 'forest' is unknown; choose from pillars, partitions, maze", "test_env.py::test_bad_actions_and_arguments_get_clear_errors"),
    ("env-res", "res_m=0", lambda t: HetGraphExploreEnv(res_m=0), ValueError, r"res_m must be a positive number, got 0",
     "test_env.py::test_bad_actions_and_arguments_get_clear_errors"),
    ("env-sensor", "sensor_range_m=-1", lambda t: HetGraphExploreEnv(sensor_range_m=-1), ValueError,
     r"sensor_range_m must be a positive number, got -1", None),
    ("env-map-side", "map_side_m=(40, 24) (reversed range)", lambda t: HetGraphExploreEnv(map_side_m=(40, 24)),
     ValueError, r"map_side_m must be positive \(or a \(lo, hi\) range\), got \(40, 24\)", None),
    ("env-max-nodes", "max_nodes=1", lambda t: HetGraphExploreEnv(max_nodes=1), ValueError,
     r"max_nodes must be at least 2, got 1", None),
    ("env-hz", "decision_hz=-1", lambda t: HetGraphExploreEnv(decision_hz=-1), ValueError, r"decision_hz",
     "test_env.py::test_bad_actions_and_arguments_get_clear_errors"),
    ("env-graph", "graph='dense'", lambda t: HetGraphExploreEnv(graph="dense"), ValueError,
     r"graph must be 'hetero' or 'homo', got 'dense'", "test_env.py::test_bad_actions_and_arguments_get_clear_errors"),
    ("env-mask", "action_mask='all'", lambda t: HetGraphExploreEnv(action_mask="all"), ValueError,
     r"action_mask must be 'viewpoint' or 'none', got 'all'", "test_env.py::test_bad_actions_and_arguments_get_clear_errors"),
    ("env-goal", "coverage_goal=1.5", lambda t: HetGraphExploreEnv(coverage_goal=1.5), ValueError, r"coverage_goal",
     "test_env.py::test_bad_actions_and_arguments_get_clear_errors"),
    ("step-before-reset", "step() before reset()", lambda t: HetGraphExploreEnv().step(0), RuntimeError, r"reset",
     "test_env.py::test_bad_actions_and_arguments_get_clear_errors"),
    ("masked-action", "a masked action", lambda t: (lambda e, o: e.step(int(np.flatnonzero(o["action_mask"] == 0)[0])))(
        *stepped_env()), ValueError, r"masked", "test_env.py::test_bad_actions_and_arguments_get_clear_errors"),
    ("action-out-of-range", "action 10000", lambda t: stepped_env()[0].step(10_000), ValueError, r"out of range",
     "test_env.py::test_bad_actions_and_arguments_get_clear_errors"),
]

TINY = ["--map-side-m", "12", "12", "--res-m", "0.4", "--num-envs", "1", "--num-steps", "8", "--total-timesteps",
        "8", "--no-async-envs", "--no-progress-bar"]
# (id, what, argv (tmp -> list), message regex, existing test)
CLI_CASES = [
    ("cli-encoder", "--encoder transformer", lambda t: ["--encoder", "transformer"],
     r"invalid choice 'transformer' for argument '--encoder'", None),
    ("cli-graph", "--graph dense", lambda t: ["--graph", "dense"], r"invalid choice 'dense' for argument '--graph'", None),
    ("cli-type", "--num-envs two", lambda t: ["--num-envs", "two"], r"--num-envs", None),
    ("cli-stage", "--stage 7", lambda t: ["--stage", "7"], r"ppo_hetgraph: --stage must be 1, 2, 3 or 4, got 7", None),
    ("cli-map-side", "--map-side-m 40 24 (reversed)", lambda t: ["--map-side-m", "40", "24"],
     r"ppo_hetgraph: --map-side-m takes LO HI with 0 < LO <= HI, got 40.0 24.0", None),
    ("cli-num-envs", "--num-envs 0", lambda t: ["--num-envs", "0"],
     r"ppo_hetgraph: --num-envs / --local-num-envs must be at least 1, got 0", None),
    ("cli-num-steps", "--num-steps 0", lambda t: ["--num-steps", "0"],
     r"ppo_hetgraph: --num-steps must be at least 1, got 0", None),
    ("cli-minibatches", "--num-minibatches 100 with 4 transitions a rollout",
     lambda t: ["--num-minibatches", "100", "--num-steps", "4", "--num-envs", "1"],
     r"ppo_hetgraph: --num-minibatches 100 is more than the 4 transitions of a rank's rollout", None),
    ("cli-update-threads", "--update-threads 0", lambda t: ["--update-threads", "0"],
     r"ppo_hetgraph: --update-threads must be at least 1, got 0", None),
    ("cli-imitate-init", "ppo_hetgraph_imitate.py --init-from x.pt", lambda t: [IMITATE, "--init-from", "x.pt"],
     r"ppo_hetgraph_imitate: --init-from and --resume are ppo_hetgraph.py's", None),
    ("cli-imitate-episodes", "ppo_hetgraph_imitate.py --episodes 0", lambda t: [IMITATE, "--episodes", "0"],
     r"ppo_hetgraph_imitate: --episodes must be at least 1, got 0", None),
    ("cli-imitate-hz", "ppo_hetgraph_imitate.py --decision-hz 0", lambda t: [IMITATE, "--decision-hz", "0"],
     r"ppo_hetgraph_imitate: --decision-hz must be a positive frequency or None, got 0.0", None),
    ("cli-imitate-dagger", "ppo_hetgraph_imitate.py --dagger-rounds -1",
     lambda t: [IMITATE, "--dagger-rounds", "-1"],
     r"ppo_hetgraph_imitate: --dagger-rounds must be at least 0, got -1", None),
    ("cli-gamma", "--gamma 1.5", lambda t: ["--gamma", "1.5"],
     r"ppo_hetgraph: --gamma must be in \(0, 1\] and --gae-lambda in \[0, 1\], got 1.5 and 0.95", None),
    ("cli-res", "--res-m 0 (any argument the env rejects)", lambda t: ["--res-m", "0"],
     r"ppo_hetgraph: bad environment argument: res_m must be a positive number, got 0.0", None),
    ("cli-scene", "--scenes forest", lambda t: ["--scenes", "forest"],
     r"ppo_hetgraph: bad environment argument: scene 'forest' is unknown", None),
    # every option the envs would refuse only at a reset, in a worker, is refused here first, in one line
    ("cli-side-small", "--map-side-m 3 3 (below a scene's smallest)", lambda t: ["--map-side-m", "3", "3"],
     r"ppo_hetgraph: bad environment argument: scene 'pillars', map_side_m 3.0, res_m [0-9.]+: width_m and height_m "
     r"must be at least 8.0 m, got 3.0 x 3.0", None),
    ("cli-side-cells", "--map-side-m 30 5000 (too many cells at its far end)",
     lambda t: ["--map-side-m", "30", "5000"], r"ppo_hetgraph: bad environment argument: .*5000.0 x 5000.0 m map "
     r"at [0-9.]+ m has [0-9]+ cells \(more than 25000000\); use a coarser res_m", None),
    ("cli-res-coarse", "--res-m 0.9 (coarser than a generated scene allows)", lambda t: ["--res-m", "0.9"],
     r"ppo_hetgraph: bad environment argument: .*res_m must be at most 0.5 m for a generated scene, got 0.9", None),
    ("cli-max-nodes", "--max-nodes 1", lambda t: ["--max-nodes", "1"],
     r"ppo_hetgraph: bad environment argument: max_nodes must be at least 2, got 1", None),
    ("cli-coverage", "--coverage-goal 1.5", lambda t: ["--coverage-goal", "1.5"],
     r"ppo_hetgraph: bad environment argument: coverage_goal must be in \(0, 1\], got 1.5", None),
    ("cli-sensor", "--sensor-range-m -1", lambda t: ["--sensor-range-m", "-1"],
     r"ppo_hetgraph: bad environment argument: sensor_range_m must be a positive number, got -1.0", None),
    ("cli-max-decisions", "--max-decisions 0", lambda t: ["--max-decisions", "0"],
     r"ppo_hetgraph: bad environment argument: max_decisions must be None or a positive integer, got 0", None),
    ("cli-teacher", "--teacher-coef -1", lambda t: ["--teacher-coef", "-1"],
     r"ppo_hetgraph: --teacher-coef must be at least 0 and --teacher-decay in \(0, 1\], got -1.0 and 0.5",
     "test_teacher.py::test_bad_teacher_settings_are_refused_by_name"),
]


def bad_checkpoint(t, kind):
    ckpt = torch.load(FORMAT1, weights_only=True)
    if kind == "garbage":
        return write(t, "checkpoint.pt", b"\x00garbage, not a checkpoint")
    if kind == "truncated":
        return write(t, "checkpoint.pt", open(FORMAT1, "rb").read()[:5000])
    if kind == "foreign":
        torch.save({"state_dict": ckpt["model_state_dict"]}, os.path.join(t, "checkpoint.pt"))
    elif kind == "lacks-args":
        torch.save({k: v for k, v in ckpt.items() if k != "args"}, os.path.join(t, "checkpoint.pt"))
    elif kind == "unknown-args":
        torch.save({**ckpt, "args": {**ckpt["args"], "warp_drive": True}}, os.path.join(t, "checkpoint.pt"))
    elif kind == "wrong-network":
        torch.save({**ckpt, "args": {**ckpt["args"], "embed_dim": 32}}, os.path.join(t, "checkpoint.pt"))
    elif kind == "policy-only":
        torch.save({k: ckpt[k] for k in ("format", "model_state_dict", "args", "global_step", "iteration")},
                   os.path.join(t, "checkpoint.pt"))
    elif kind == "metric":
        torch.save({**ckpt, "args": {**ckpt["args"], "metric_features": True}}, os.path.join(t, "checkpoint.pt"))
    elif kind == "removed-arm":
        torch.save({**ckpt, "args": {**ckpt["args"], "lr_schedule": "stage"}}, os.path.join(t, "checkpoint.pt"))
    elif kind == "wrong-optimiser":
        torch.save({**ckpt, "optimizer_state_dict": {"state": {}, "param_groups": []}}, os.path.join(t, "checkpoint.pt"))
    return os.path.join(t, "checkpoint.pt")


# (id, what, flag, kind or None for a missing file, message regex, existing test)
CKPT_CASES = [
    ("ckpt-missing", "a path that does not exist", "--init-from", None, r"checkpoint '.*' does not exist", None),
    ("ckpt-garbage", "garbage bytes", "--resume", "garbage", r"is corrupt or not a ppo_hetgraph checkpoint",
     "test_ppo_e2e.py::test_corrupt_checkpoint_fails_clearly"),
    ("ckpt-truncated", "a truncated file (killed mid-copy)", "--init-from", "truncated",
     r"is corrupt or not a ppo_hetgraph checkpoint", None),
    ("ckpt-foreign", "another program's torch file", "--init-from", "foreign",
     r"is not a ppo_hetgraph/1 checkpoint", None),
    ("ckpt-lacks-keys", "a ppo_hetgraph checkpoint without its args", "--init-from", "lacks-args",
     r"lacks \['args'\]", None),
    ("ckpt-unknown-args", "args this script does not know", "--init-from", "unknown-args",
     r"checkpoint args have fields this script does not know: \['warp_drive'\]", None),
    ("ckpt-wrong-network", "weights that do not fit the args' network", "--init-from", "wrong-network",
     r"does not match the network its args describe", None),
    ("ckpt-policy-only", "--resume of a policy-only checkpoint", "--resume", "policy-only",
     r"holds a policy but not a run to resume", "test_ppo_e2e.py::test_resuming_a_policy_only_checkpoint_fails_clearly"),
    ("ckpt-wrong-optimiser", "--resume with an optimiser state that does not fit", "--resume", "wrong-optimiser",
     r"does not fit this network and optimiser", None),
    ("ckpt-removed-arm", "--resume of a run trained with a removed training option (--lr-schedule stage)", "--resume",
     "removed-arm", r"this run was trained with --lr-schedule stage, which this version removed; start a new run "
     r"from its weights with --init-from",
     "test_teacher.py::test_a_checkpoint_of_the_removed_map_reading_critic_acts_with_its_own_actor"),
    ("ckpt-contradicted", "--resume with a contradicting command line (--encoder mha)", "--resume --encoder mha",
     "as-is", r"the command line does not match the checkpoint it resumes:\n  --encoder: checkpoint 'hybrid', "
     r"command line 'mha'", "test_ppo_e2e.py::test_resume_with_a_contradicting_command_line_fails_clearly"),
    ("ckpt-init-other-network", "--init-from a checkpoint of another network (--encoder mha)",
     "--init-from --encoder mha", "as-is", r"holds another network:\n  --encoder: checkpoint 'hybrid', command line "
     r"'mha'", "test_ppo_e2e.py::test_init_from_another_network_or_with_resume_fails_clearly"),
    ("ckpt-init-metric", "--init-from a checkpoint trained with --metric-features (since removed)", "--init-from",
     "metric", r"this checkpoint was trained with --metric-features, which this version removed", None),
    ("ckpt-init-and-resume", "--init-from together with --resume", "--init-from --resume x.pt", "as-is",
     r"give --resume \(continue a run\) or --init-from \(a new run from its weights\), not both",
     "test_ppo_e2e.py::test_init_from_another_network_or_with_resume_fails_clearly"),
]


def script_env() -> dict:
    """This process's environment without wandb's key and torchrun's rank variables."""
    env = dict(os.environ)
    for k in ("WANDB_API_KEY", "WORLD_SIZE", "RANK", "LOCAL_RANK"):
        env.pop(k, None)
    return env


def run_script(argv, cwd):
    """ppo_hetgraph.py with argv, or the script argv names first (ppo_hetgraph_imitate.py) with the rest."""
    script, argv = (argv[0], argv[1:]) if argv and argv[0].endswith(".py") else (SCRIPT, argv)
    return subprocess.run([sys.executable, script, *argv], cwd=cwd, env=script_env(), capture_output=True, text=True,
                          timeout=120)


def cli_argv(a):
    """TINY settings, then the case's flags (after the script's path when the case names one)."""
    return [a[0], *TINY, *a[1:]] if a and a[0].endswith(".py") else [*TINY, *a]


def ckpt_argv(t, flag, kind):
    path = os.path.join(t, "missing.pt") if kind is None else \
        write(t, "checkpoint.pt", open(FORMAT1, "rb").read()) if kind == "as-is" else bad_checkpoint(t, kind)
    return [*flag.split()[:1], path, *flag.split()[1:], "--no-progress-bar"]


@pytest.mark.parametrize("case", MAP_CASES + ENV_CASES, ids=[c[0] for c in MAP_CASES + ENV_CASES])
def test_bad_map_or_env_argument_gets_its_error(case, tmp_path):
    _, _, call, exc, match, _ = case
    with pytest.raises(exc, match=match):
        call(str(tmp_path))


def run_cases(tmp, cases):
    """{case id: the finished process}: every case's command line run in one Python process by
    tests/script_cases.py, each in a folder of its own, as its own process would end (status, stderr)."""
    import json
    from types import SimpleNamespace

    todo = []
    for cid, argv in cases:
        cwd = os.path.join(tmp, cid)
        os.makedirs(cwd)
        a = argv(cwd)
        script, rest = (a[0], a[1:]) if a and a[0].endswith(".py") else (SCRIPT, a)
        todo.append(dict(script=os.path.join(ROOT, script) if not os.path.isabs(script) else script, argv=rest,
                         cwd=cwd))
    with open(os.path.join(tmp, "cases.json"), "w") as f:
        json.dump(todo, f)
    out = os.path.join(tmp, "results.json")
    p = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "script_cases.py"), f.name, out], cwd=tmp,
                       env=script_env(),
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    with open(out) as f:
        return {cid: SimpleNamespace(**r, cwd=c["cwd"]) for (cid, _), r, c in zip(cases, json.load(f), todo)}


@pytest.fixture(scope="module")
def cli_results(tmp_path_factory):
    return run_cases(str(tmp_path_factory.mktemp("cli")), [(c[0], lambda t, c=c: cli_argv(c[2](t))) for c in CLI_CASES])


@pytest.fixture(scope="module")
def ckpt_results(tmp_path_factory):
    return run_cases(str(tmp_path_factory.mktemp("ckpt")),
                     [(c[0], lambda t, c=c: ckpt_argv(t, c[2], c[3])) for c in CKPT_CASES])


@pytest.mark.slow  # the script, for every case (one process for all of them: tests/script_cases.py)
@pytest.mark.parametrize("case", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_bad_command_line_gets_its_error(case, cli_results):
    proc = cli_results[case[0]]
    match = case[3]
    assert proc.returncode != 0, proc.stdout[-2000:]
    assert re.search(match, re.sub(r"[│╭╮╰╯─\s]+", " ", proc.stderr)) if "invalid choice" in match or "two" in \
        case[1] else re.search(match, proc.stderr), proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    runs = os.path.join(proc.cwd, "runs")
    assert not os.path.exists(runs) or not os.listdir(runs)  # rejected before any run


@pytest.mark.slow  # the script, for every case (one process for all of them: tests/script_cases.py)
@pytest.mark.parametrize("case", CKPT_CASES, ids=[c[0] for c in CKPT_CASES])
def test_bad_checkpoint_gets_its_error(case, ckpt_results):
    proc = ckpt_results[case[0]]
    assert proc.returncode != 0, proc.stdout[-2000:]
    assert re.search(case[4], proc.stderr), proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr


@pytest.mark.slow  # one process of its own: what the shared one stands in for
def test_a_rejected_command_line_in_a_process_of_its_own_ends_as_in_the_shared_one(tmp_path, cli_results):
    for cid in ("cli-coverage", "cli-teacher"):
        argv = dict((c[0], c[2]) for c in CLI_CASES)[cid]
        cwd = tmp_path / cid
        cwd.mkdir()
        own = run_script(cli_argv(argv(str(cwd))), cwd)
        assert own.returncode == cli_results[cid].returncode == 1
        assert own.stderr.strip().splitlines()[-1] == cli_results[cid].stderr.strip().splitlines()[-1]


def test_load_policy_raises_checkpoint_error_for_each_bad_checkpoint(tmp_path):
    from ppo_hetgraph import CheckpointError, load_policy

    for _, _, _, kind, match, _ in CKPT_CASES:
        if kind in ("policy-only", "wrong-optimiser", "as-is", "removed-arm"):  # fine as policies: only --resume rejects them
            continue
        path = ckpt_argv(str(tmp_path), "--init-from", kind)[1]
        with pytest.raises(CheckpointError, match=match):
            load_policy(path)


if __name__ == "__main__":  # print the table's rows with today's messages
    import tempfile

    def cell(s):
        return s.replace("|", "\\|").replace("\n", " ")

    for group, cases in (("map", MAP_CASES), ("env", ENV_CASES)):
        for cid, what, call, exc, _, also in cases:
            with tempfile.TemporaryDirectory() as t:
                try:
                    call(t)
                    msg = "NOT REJECTED"
                except exc as e:
                    msg = f"{type(e).__name__}: {e}"
            cover = f"`test_bad_map_or_env_argument_gets_its_error[{cid}]`" + (f", `{also}`" if also else "")
            print(f"| {group} | {cell(what)} | `{cell(msg)}` | {cover} |")
    for cid, what, argv, _, also in CLI_CASES:
        with tempfile.TemporaryDirectory() as t:
            err = run_script(cli_argv(argv(t)), t).stderr.strip()
        err = re.sub(r"[│╭╮╰╯─]+", " ", err)
        err = " ".join(err.split())
        print(f"| CLI | `{cell(what)}` | `{cell(err)}` | `test_bad_command_line_gets_its_error[{cid}]` |")
    for cid, what, flag, kind, _, also in CKPT_CASES:
        with tempfile.TemporaryDirectory() as t:
            err = run_script(ckpt_argv(t, flag, kind), t).stderr.strip().splitlines()
        err = " ".join(line.strip() for line in err if not line.lstrip().startswith(("/", "gym.logger")))
        cover = f"`test_bad_checkpoint_gets_its_error[{cid}]`" + (f", `{also}`" if also else "")
        print(f"| checkpoint | {cell(what)} (`{flag}`) | `{cell(err)}` | {cover} |")
