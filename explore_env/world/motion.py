"""Motion along a graph path: a trapezoidal speed profile with slow-down at turns.

In:  a path (M, 2) of map-frame metres starting at the robot, its current speed (m/s) and
     heading (rad), limits ``v_max`` (m/s) and ``a_max`` (m/s^2), and a time budget in
     seconds (None = drive to the end of the path).
Out: a :class:`Drive` with the end pose, end speed, distance (m), time (s), whether the
     end was reached, and the positions where the LiDAR scanned on the way.

Speed profile: at each interior vertex the speed is capped by the turn angle theta,
``v_turn = v_max * max(0.1, (1 + cos theta) / 2)`` (full speed straight on, half speed at
90 degrees, a tenth for a U-turn); the cap at the start comes from the angle between the
current heading and the first segment (the speed is cut to it at once: the robot is
assumed to brake within its footprint), and the end of the path is a stop. A backward
pass makes every cap reachable with deceleration ``a_max``; the robot then accelerates at
``a_max`` whenever it is below the allowed speed; the profile is integrated exactly.
Sensing happens every ``sense_every_m`` metres of travel and at the end of the drive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .specs import ROBOT


def turn_cap(theta: float, v_max: float) -> float:
    return v_max * max(0.1, 0.5 * (1.0 + math.cos(theta)))


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-9 or nb < 1e-9:
        return 0.0
    c = float(np.dot(a, b) / (na * nb))
    return math.acos(max(-1.0, min(1.0, c)))


@dataclass
class Drive:
    pos: np.ndarray
    speed: float
    heading: float
    distance_m: float
    time_s: float
    reached: bool
    scans: list = field(default_factory=list)  # positions (2,) where the LiDAR fired
    trace: list = field(default_factory=list)  # positions every step, for drawing


def drive(
    path: np.ndarray,
    speed: float,
    heading: float,
    v_max: float = ROBOT.v_max_mps,
    a_max: float = ROBOT.a_max_mps2,
    duration_s: float | None = None,
    sense_every_m: float = ROBOT.sense_every_m,
    ds_m: float = 0.05,
) -> Drive:
    """Drive along ``path`` from its first point (see module docstring)."""
    path = np.asarray(path, np.float64)
    if len(path) > 1:  # drop zero-length segments
        keep = np.ones(len(path), bool)
        keep[1:] = np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9
        path = path[keep]
    start = path[0].copy()
    if len(path) < 2:
        return Drive(start, 0.0, heading, 0.0, 0.0, True, [start.copy()], [start.copy()])
    seg = np.diff(path, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    total = float(cum[-1])
    m = len(path)
    cap = np.full(m, float(v_max))
    hvec = np.array([math.cos(heading), math.sin(heading)])
    if speed > 0:
        cap[0] = turn_cap(_angle(hvec, seg[0]), v_max)
    for i in range(1, m - 1):
        cap[i] = turn_cap(_angle(seg[i - 1], seg[i]), v_max)
    cap[-1] = 0.0
    v0 = min(max(float(speed), 0.0), cap[0])
    # forward pass (accelerate from v0) and backward pass (brake into every cap)
    vf = np.empty(m)
    vf[0] = v0
    for i in range(1, m):
        vf[i] = min(cap[i], math.sqrt(vf[i - 1] ** 2 + 2.0 * a_max * seg_len[i - 1]))
    vb = cap.copy()
    for i in range(m - 2, -1, -1):
        vb[i] = min(vb[i], math.sqrt(vb[i + 1] ** 2 + 2.0 * a_max * seg_len[i]))
    # samples along the path: every ds_m plus every vertex; v^2 is piecewise linear in s,
    # so between samples the motion has constant acceleration and dt = 2 ds / (va + vb).
    s = np.unique(np.concatenate([np.arange(0.0, total, ds_m), cum]))
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, m - 2)
    v_fwd = np.sqrt(vf[k] ** 2 + 2.0 * a_max * (s - cum[k]))
    v_bwd = np.sqrt(vb[k + 1] ** 2 + 2.0 * a_max * (cum[k + 1] - s))
    v = np.minimum(np.minimum(v_fwd, v_bwd), v_max)
    v[0] = v0
    v[-1] = 0.0
    dsv = np.diff(s)
    vs = np.maximum(v[:-1] + v[1:], 1e-9)
    t = np.concatenate([[0.0], np.cumsum(2.0 * dsv / vs)])
    if duration_s is None or duration_s >= t[-1]:
        s_end, v_end, t_end, reached = total, 0.0, float(t[-1]), True
    else:
        j = int(np.searchsorted(t, duration_s, side="right")) - 1
        j = min(max(j, 0), len(s) - 2)
        # constant acceleration inside [s_j, s_j+1]
        acc = (v[j + 1] - v[j]) / max(t[j + 1] - t[j], 1e-12)
        tau = duration_s - t[j]
        s_end = float(s[j] + v[j] * tau + 0.5 * acc * tau * tau)
        s_end = min(max(s_end, s[j]), s[j + 1])
        v_end = float(max(0.0, v[j] + acc * tau))
        t_end, reached = float(duration_s), False
    marks = np.arange(sense_every_m, s_end, sense_every_m) if sense_every_m > 0 else np.zeros(0)
    scans = list(points_at(path, cum, marks))
    pos = points_at(path, cum, np.array([s_end]))[0]
    scans.append(pos.copy())
    tr = s[s < s_end]
    trace = list(points_at(path, cum, tr[:: max(1, int(0.25 / ds_m))])) + [pos.copy()]
    kk = min(max(int(np.searchsorted(cum, s_end, side="left")) - 1, 0), m - 2)
    new_heading = math.atan2(seg[kk, 1], seg[kk, 0])
    return Drive(pos, v_end, new_heading, float(s_end), t_end, reached, scans, trace)


def points_at(path: np.ndarray, cum: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The points (K, 2) at arc lengths ``s`` (K,) along the polyline ``path`` (M, 2), whose
    cumulative lengths are ``cum`` (M,): the one path sampler of the project (the env's scan
    spots and the oracle's)."""
    s = np.asarray(s, np.float64)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(path) - 2)
    L = cum[k + 1] - cum[k]
    f = np.where(L > 0, (s - cum[k]) / np.where(L > 0, L, 1.0), 0.0)
    return path[k] + f[:, None] * (path[k + 1] - path[k])


def polyline_cum(path: np.ndarray) -> np.ndarray:
    """Cumulative segment lengths (M,) of a polyline (M, 2), from 0."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
