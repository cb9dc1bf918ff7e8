"""Run a script's command lines one after another in one Python process and report, for each, what a process of its
own would have shown: the exit status and stderr as the interpreter writes them (``sys.exit("text")`` prints the
text and exits 1; an uncaught exception prints its traceback and exits 1). The imports (torch, gymnasium, tyro) are
paid once instead of once a case: tests/test_bad_inputs.py runs its 30 rejected command lines and checkpoints this
way.

    python tests/script_cases.py cases.json results.json

``cases.json``: a list of {"script": path, "argv": [...], "cwd": folder}; ``results.json``: a list of
{"returncode": int, "stdout": str, "stderr": str} in the same order.
"""

import contextlib
import io
import json
import os
import runpy
import sys
import traceback


def run_case(script: str, argv: list, cwd: str) -> dict:
    out, err = io.StringIO(), io.StringIO()
    here, old_argv = os.getcwd(), sys.argv
    code = 0
    os.chdir(cwd)
    sys.argv = [script, *argv]
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                runpy.run_path(script, run_name="__main__")
            except SystemExit as e:
                if e.code is None:
                    code = 0
                elif isinstance(e.code, int):
                    code = e.code
                else:  # as the interpreter does at exit: the text to stderr, status 1
                    print(e.code, file=sys.stderr)
                    code = 1
            except BaseException:  # noqa: BLE001 - reported as the interpreter would
                traceback.print_exc(file=sys.stderr)
                code = 1
    finally:
        os.chdir(here)
        sys.argv = old_argv
    return dict(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


def main(cases_path: str, out_path: str) -> None:
    with open(cases_path) as f:
        cases = json.load(f)
    results = [run_case(c["script"], c["argv"], c["cwd"]) for c in cases]
    with open(out_path, "w") as f:
        json.dump(results, f)


if __name__ == "__main__":
    main(*sys.argv[1:3])
