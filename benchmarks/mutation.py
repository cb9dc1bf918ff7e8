"""Mutation testing, a developer's command (not CI): mutmut over each module below with its targeted tests, and the
kill rate per module.

    pip install mutmut==3.10.0
    python benchmarks/mutation.py                       # every module; or --modules explore_env/robot/goals.py
    python benchmarks/mutation.py --out docs/mutation.json

For each module a scratch copy of the checkout (under --work) gets a pyproject.toml that points mutmut at that
module alone and pytest at its targeted tests (fast ones: ``-m "not slow"``); ``mutmut run`` mutates it and runs,
for each mutant, the tests that execute the mutated function. Killed: a test failed (or timed out); survived: every
test passed. Each survivor is listed with its diff (``mutmut show``) so it can be killed by a new test or explained
as equivalent in docs/mutation.md.

To check new tests against chosen survivors without mutating the module again (while its source is unchanged),
copy the new tests into the module's scratch folder and run ``python -m mutmut run <mutant name> ...`` there
(names as ``results/mutation.json`` lists them); a changed source needs a whole new run, since mutmut names its
mutants by their order in each function.

(Earlier mutmut wheels, 3.2.3 among them, install a top-level ``tests`` package into site-packages and fail on
today's pytest; this project's ``tests`` is a regular package, so ``tests.<helper>`` imports resolve here anyway.)
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import tyro

ROOT = Path(__file__).resolve().parent.parent

#: module -> its targeted tests (fast tests that check it against independent references)
MODULES = {
    "explore_env/robot/goals.py": ["tests/test_goals.py"],
    "explore_env/planners/tours.py": ["tests/test_tours_reference.py"],
    "explore_env/decision.py": ["tests/test_decision_reference.py", "tests/test_goals.py", "tests/test_prev_goal.py"],
    "explore_env/world/specs.py": ["tests/test_specs.py"],
    # the message conversions, the parameters, and the node class in the test's own process (a stand-in rospy;
    # tests/test_ros_node.py's runs under a real rosmaster are subprocesses, which mutmut's trampolines do not reach)
    "explore_env/robot/ros_node.py": ["tests/test_ros_conversions.py", "tests/test_goals.py",
                                      "tests/test_ros_node_inprocess.py"],
    "explore_env/robot/online.py": ["tests/test_online_frames.py", "tests/test_online.py", "tests/test_goals.py",
                                    "tests/test_online_canvas.py", "tests/test_online_boundaries.py"],
    "explore_env/world/mapio.py": ["tests/test_mapio.py", "tests/test_mapio_reference.py"],
    "explore_env/training/run.py": ["tests/test_run_plumbing.py", "tests/test_ppo_core.py"],
    "explore_env/planners/oracle.py": ["tests/test_oracle_reference.py", "tests/test_teacher.py",
                                       "tests/test_replanned_oracle.py", "tests/test_oracle_rules.py"],
    "benchmarks/table1.py": ["tests/test_table1_columns.py", "tests/test_boundaries_of_units.py"],
    "benchmarks/paired.py": ["tests/test_paired_agreement.py", "tests/test_commit.py"],
}
#: modules whose kill rate counts only these functions (the rest runs whole episodes, which no fast test does)
ONLY = {"benchmarks/table1.py": ("_stats", "relabel_shared_labels", "_progress", "summarise", "markdown",
                                 "markdown_progress")}
COPY = ["explore_env", "tests", "benchmarks", "checkpoints", "ppo_hetgraph.py", "launch", "docs/table1"]


@dataclass
class Args:
    modules: list[str] = field(default_factory=lambda: list(MODULES))
    """modules to mutate (each needs an entry in MODULES: its targeted tests)"""
    work: str = "results/mutation"
    """scratch folder: one copy of the checkout per module"""
    max_children: int = 2
    """mutants tested at the same time"""
    out: str = "results/mutation.json"
    """where to write the kill rates and the survivors"""


def scratch(module: str, tests: list[str], work: Path) -> Path:
    d = work / module.replace("/", "_").removesuffix(".py")
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, d / name, symlinks=True, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(src, d / name)
    testpaths = ", ".join(f'"{t}"' for t in tests)
    also = ", ".join(f'"{p}"' for p in also_copy(d, module))
    (d / "pyproject.toml").write_text(f"""[tool.pytest.ini_options]
testpaths = [{testpaths}]
pythonpath = [".", "benchmarks"]
addopts = "-q -m 'not slow' -p no:cacheprovider"
markers = ["slow: end-to-end"]

[tool.mutmut]
source_paths = ["{module}"]
also_copy = [{also}]
""")
    return d


def also_copy(d: Path, module: str) -> list[str]:
    """What mutmut must copy beside the mutated module: every entry of COPY, and of the folders on the way to the
    module every sibling, but never the module itself (mutmut copies these after writing its mutants, so the
    module's own folder copied whole would overwrite them)."""
    parts = Path(module).parts
    out = [n for n in COPY if n != parts[0]]
    for depth in range(1, len(parts)):
        folder = Path(*parts[:depth])
        out += [str(p.relative_to(d)) for p in sorted((d / folder).iterdir())
                if p.name != parts[depth] and p.name != "__pycache__"]
    return out


def results(d: Path, module: str) -> dict:
    here = os.getcwd()
    os.chdir(d)  # mutmut reads its configuration from the working folder's pyproject.toml
    try:
        from mutmut.__main__ import status_by_exit_code
    finally:
        os.chdir(here)
    meta = json.loads((d / "mutants" / (module + ".meta")).read_text())
    counted = {f"x_{f}" for f in ONLY.get(module, ())}  # mutant keys end in x_<function>__mutmut_<n>
    status = {k: status_by_exit_code[v] for k, v in meta["exit_code_by_key"].items()
              if not counted or k.rsplit(".", 1)[-1].split("__mutmut_")[0] in counted}
    killed = sum(s in ("killed", "timeout") for s in status.values())
    survived = sorted(k for k, s in status.items() if s == "survived")
    other = {k: s for k, s in status.items() if s not in ("killed", "timeout", "survived")}
    diffs = {}
    for k in survived:
        r = subprocess.run([sys.executable, "-m", "mutmut", "show", k], cwd=d, capture_output=True, text=True)
        diffs[k] = r.stdout.strip()
    return dict(mutants=len(status), killed=killed, survived=len(survived), other=other,
                kill_rate=killed / max(1, killed + len(survived)), survivors=diffs)


def main(args: Args) -> dict:
    work = (ROOT / args.work).resolve()
    out = {}
    for module in args.modules:
        if module not in MODULES:
            raise SystemExit(f"mutation: no targeted tests are named for {module!r} (MODULES in this file)")
        d = scratch(module, MODULES[module], work)
        t0 = time.time()
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
        r = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(args.max_children)], cwd=d,
                           env=env, capture_output=True, text=True)
        if not (d / "mutants" / (module + ".meta")).exists():
            raise SystemExit(f"mutation: mutmut failed on {module}:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
        out[module] = dict(results(d, module), tests=MODULES[module], wall_s=round(time.time() - t0, 1))
        m = out[module]
        print(f"{module}: {m['killed']} of {m['killed'] + m['survived']} killed ({100 * m['kill_rate']:.0f} %), "
              f"{m['survived']} survived, {len(m['other'])} other, {m['wall_s']:.0f} s")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")
    return out


if __name__ == "__main__":
    main(tyro.cli(Args))
