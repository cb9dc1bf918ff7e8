"""The benchmarks' shared plumbing: the machine a figure was measured on, and JSON output. The benchmarks run as
scripts (`python benchmarks/<name>.py`) and import it as their sibling, `from report import ...`."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path


def machine_info(**extra) -> dict:
    """CPU, core count, Python and platform of this machine (plus ``extra`` fields)."""
    return dict(cpu=platform.processor() or platform.machine(), cores=os.cpu_count(),
                python=platform.python_version(), platform=platform.platform(), **extra)


def write_json(path, obj, indent: int = 1) -> Path:
    """``obj`` as JSON at ``path`` (parent folders made; numpy values written as numbers)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=indent, default=_plain))
    return path


def _plain(v):
    """numpy numbers and arrays as plain floats and lists; anything else as its text."""
    if hasattr(v, "tolist"):
        return v.tolist()
    try:
        return float(v)
    except (TypeError, ValueError):
        return str(v)
