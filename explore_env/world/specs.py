"""The numbers the robot and the grid are described by, with their defaults and their one check.

In:  nothing (the bottom of the package: every stage, script and benchmark imports from here).
Out: ``RobotSpec`` (radius, LiDAR range, speed and acceleration limits, sensing spacing, decision frequency) and
     ``GridSpec`` (resolution), frozen dataclasses that check themselves when made; ``ROBOT`` and ``GRID``, the
     defaults (the paper's robot and the paper's 0.2 m cells); ``positive`` and ``check_decision_hz``, the checks
     they and every other argument of the same kind go through.

The env, the online explorer, the ROS node, Table I, ``explore.py``, the training scripts and the benchmarks take
their defaults from ``ROBOT`` and ``GRID``, and check a user's values by making a ``RobotSpec`` / ``GridSpec``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def positive(value, what: str, where: str = "", text: bool = False) -> float:
    """``value`` as a float, or a ValueError naming ``what`` (and ``where``, a file say) unless it is a positive
    finite number: a Python or numpy int or float, not a bool. ``text``: a number written as text is read too (the
    fields of a map file, and the map and scene arguments that always took them)."""
    prefix = f"{where}: " if where else ""
    number = math.nan
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
        number = float(value)
    elif text and isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            pass
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"{prefix}{what} must be a positive number, got {value!r}")
    return number


def check_decision_hz(hz) -> float | None:
    """``hz`` as a float, or None (full traversal: drive to each goal); a ValueError unless one of the two."""
    if hz is None:
        return None
    try:
        return positive(hz, "decision_hz")
    except ValueError:
        raise ValueError(f"decision_hz must be None (full traversal) or a positive frequency, got {hz!r}") from None


def hz_label(hz) -> str:
    """How tables and plots name a decision frequency: "full traversal" or "N Hz"."""
    return "full traversal" if hz is None else f"{hz:g} Hz"


@dataclass(frozen=True)
class RobotSpec:
    """The robot: its size, its LiDAR, its motion limits and how often it decides (paper sec. V-A)."""

    robot_radius_m: float = 0.25
    """where it fits: doors, the cells it may stand on"""
    sensor_range_m: float = 40.0
    """the 2D LiDAR's range"""
    v_max_mps: float = 2.0
    """top speed"""
    a_max_mps2: float = 2.5
    """acceleration and braking limit"""
    sense_every_m: float = 0.5
    """the LiDAR scans every this many metres driven"""
    decision_hz: float | None = 2.0
    """decisions per second of motion (the paper's evaluation frequency); None: drive to each goal"""

    def __post_init__(self):
        for name in ("robot_radius_m", "sensor_range_m", "v_max_mps", "a_max_mps2", "sense_every_m"):
            object.__setattr__(self, name, positive(getattr(self, name), name))
        object.__setattr__(self, "decision_hz", check_decision_hz(self.decision_hz))


@dataclass(frozen=True)
class GridSpec:
    """The occupancy grid the world is drawn on."""

    res_m: float = 0.2
    """cell size (the paper's maps)"""

    def __post_init__(self):
        object.__setattr__(self, "res_m", positive(self.res_m, "res_m"))


ROBOT = RobotSpec()
GRID = GridSpec()
