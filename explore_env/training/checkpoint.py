"""Checkpoint files of a training script: atomic writes, validated reads, and the rules for merging a resumed
run's saved settings with a new command line. The network and the format's name live in the script
(``ppo_hetgraph.py``); this module knows only files and dataclasses."""

from __future__ import annotations

import os
import pickle
import tempfile
from dataclasses import fields

import torch


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read, is not ours, or does not fit the requested run."""


def save_checkpoint(path: str, payload: dict) -> None:
    """Atomic write: a temp file in the same directory, flushed to disk, then os.replace."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".ckpt-", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a checkpoint is an ordinary file
        with os.fdopen(fd, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def load_checkpoint(path: str, fmt: str, required=(), device="cpu") -> dict:
    """Read and validate a checkpoint of format ``fmt`` holding the keys ``required`` (weights_only: nothing
    in it is executed)."""
    if not os.path.isfile(path):
        raise CheckpointError(f"checkpoint {path!r} does not exist")
    try:
        ckpt = torch.load(path, map_location=device, weights_only=True)
    except Exception as e:  # truncated zip, garbage bytes, foreign pickle ...
        raise CheckpointError(f"checkpoint {path!r} is corrupt or not a {fmt.split('/')[0]} checkpoint: {e}") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != fmt:
        raise CheckpointError(f"checkpoint {path!r} is not a {fmt} checkpoint")
    missing = set(required) - set(ckpt)
    if missing:
        raise CheckpointError(f"checkpoint {path!r} lacks {sorted(missing)}")
    return ckpt


def dataclass_from_dict(cls, d: dict, dropped=frozenset()):
    """``cls(**d)`` for saved settings: fields in ``dropped`` (removed since) are ignored, lists become tuples,
    a field ``cls`` does not know is a CheckpointError."""
    d = {k: v for k, v in d.items() if k not in dropped}
    unknown = set(d) - {f.name for f in fields(cls)}
    if unknown:
        raise CheckpointError(f"checkpoint args have fields this script does not know: {sorted(unknown)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def merge_resumed(cli, saved, invocation=frozenset(), run_control=frozenset()):
    """The settings of a resumed run: ``saved``'s, with ``cli``'s ``invocation`` fields, its ``run_control``
    fields where given (not the default), and a CheckpointError for any other field ``cli`` contradicts."""
    cls = type(cli)
    default, merged, clash = cls(), {}, []
    for f in fields(cls):
        c, s = getattr(cli, f.name), getattr(saved, f.name)
        given = c != getattr(default, f.name)
        if f.name in invocation or (f.name in run_control and given):
            merged[f.name] = c
        else:
            merged[f.name] = s
            if given and c != s:
                clash.append(f"--{f.name.replace('_', '-')}: checkpoint {s!r}, command line {c!r}")
    if clash:
        raise CheckpointError("the command line does not match the checkpoint it resumes:\n  " + "\n  ".join(clash))
    return cls(**merged)


def read_resume_state(ckpt: dict, path: str, required=()) -> dict:
    """The pickled run state of a checkpoint written for --resume (RNGs, env states, episode bookkeeping)."""
    missing = set(required) - set(ckpt)
    if missing:
        raise CheckpointError(f"checkpoint {path!r} holds a policy but not a run to resume: it lacks {sorted(missing)}")
    try:
        return pickle.loads(ckpt["resume_state"])
    except Exception as e:
        raise CheckpointError(f"checkpoint {path!r} has a corrupt resume state: {e}") from e


def env_pickles(make, seed: int) -> bool:
    """Whether the env ``make()`` builds pickles after a reset (probed in this process: a vector-env worker
    asked to pickle an unpicklable env would die)."""
    probe = make()
    probe.reset(seed=seed)
    try:
        pickle.dumps(probe.unwrapped)
        return True
    except Exception as e:
        print(f"the env does not pickle ({e}); a resumed run will start fresh episodes")
        return False
    finally:
        probe.close()
