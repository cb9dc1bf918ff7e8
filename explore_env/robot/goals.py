"""What the ROS node decides around the online explorer, without ROS: the goals it gives up on
(:class:`Blacklist`), when the next goal goes out and when a goal makes no progress (:class:`GoalKeeper`), and a
map update pasted into the map it updates (:func:`apply_map_update`).

In:  the explorer's map (``OnlineExplorer``), goal positions and the robot's position (map frame, m), times (s).
Out: blacklist discs for ``OnlineExplorer.update(..., blacklist=...)``, send / keep / give-up decisions, grids.

Pure Python and numpy, so every rule is tested without ROS (``tests/test_goals.py``); ``ros_node`` wires them to
move_base's action, the topics and the clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..world.maps import UNKNOWN
from ..world.specs import positive

# --------------------------------------------------------------------------- the blacklist

@dataclass
class Entry:
    """A goal given up on: its disc (map frame), why, and the map's classes around it when it was given up."""

    x: float
    y: float
    radius_m: float
    why: str
    classes: np.ndarray


class Blacklist:
    """Goals given up on, as discs of ``radius_m`` around them in the map frame (so a regrown canvas or a moved
    map origin leaves them where they are). An entry is forgotten when the map around it (a disc of
    ``check_factor`` times its radius) changed enough to matter: at least ``forget_fraction`` of those cells
    changed between unknown, free and occupied since it was added (a door opened, the place became known)."""

    def __init__(self, radius_m: float = 1.0, forget_fraction: float = 0.25, check_factor: float = 2.0):
        radius_m = positive(radius_m, "the blacklist radius")
        if not (isinstance(forget_fraction, (int, float)) and 0 < forget_fraction <= 1):
            raise ValueError(f"the blacklist's forget fraction must be in (0, 1], got {forget_fraction!r}")
        self.radius_m, self.forget_fraction, self.check_factor = float(radius_m), float(forget_fraction), float(
            check_factor)
        self.entries: list[Entry] = []

    def __len__(self) -> int:
        return len(self.entries)

    def clear(self) -> None:
        self.entries = []

    def discs(self) -> list[tuple[float, float, float]]:
        """(x, y, radius) of every entry: ``OnlineExplorer.update``'s ``blacklist``."""
        return [(e.x, e.y, e.radius_m) for e in self.entries]

    def contains(self, x: float, y: float) -> bool:
        return any(math.hypot(x - e.x, y - e.y) <= e.radius_m for e in self.entries)

    def add(self, x: float, y: float, why: str, explorer) -> Entry:
        """Give up on the goal (x, y) (map frame) for ``why``; ``explorer``: the online explorer whose map it
        remembers around the goal (None before its first map: then it is never forgotten by a map change)."""
        e = Entry(float(x), float(y), self.radius_m, str(why), self._classes(explorer, x, y))
        self.entries.append(e)
        return e

    def refresh(self, explorer) -> list[Entry]:
        """Forget the entries whose surroundings changed enough (see the class); returns the forgotten ones."""
        keep, gone = [], []
        for e in self.entries:
            now = self._classes(explorer, e.x, e.y)
            if len(e.classes) and len(now) == len(e.classes) and \
                    np.count_nonzero(now != e.classes) >= self.forget_fraction * len(now):
                gone.append(e)
            else:
                keep.append(e)
        self.entries = keep
        return gone

    def _classes(self, explorer, x, y) -> np.ndarray:
        """The explorer's cell classes (unknown, free, occupied) at points every cell within the check disc of
        (x, y), laid out in the map frame (outside its canvas: unknown)."""
        if explorer is None or explorer.belief is None:
            return np.zeros(0, np.int8)
        res = explorer.res_m
        r = self.check_factor * self.radius_m
        k = int(math.ceil(r / res))
        off = np.arange(-k, k + 1) * res
        dx, dy = np.meshgrid(off, off)
        inside = np.hypot(dx, dy) <= r
        pts = explorer.to_canvas(np.stack([x + dx[inside], y + dy[inside]], 1))
        rows, cols = np.floor(pts[:, 1] / res).astype(np.int64), np.floor(pts[:, 0] / res).astype(np.int64)
        H, W = explorer.belief.shape
        ok = (rows >= 0) & (rows < H) & (cols >= 0) & (cols < W)
        out = np.full(len(pts), UNKNOWN, np.int8)
        out[ok] = explorer.belief[rows[ok], cols[ok]]
        return out


# --------------------------------------------------------------------------- when goals go out

class GoalKeeper:
    """One goal at a time, sent only when it is worth sending.

    ``decide(now, xy)`` says why the planner's choice ``xy`` should go out ("first goal", "new goal": it moved
    more than ``tolerance_m`` from the goal being driven to, "resend": ``resend_period_s`` passed, 0 never) or
    None (keep driving). ``stalled(now, robot_xy)``: True when the robot came no closer than its best by
    ``min_progress_m`` for ``progress_timeout_s`` (0: never). ``finish(goal_id)``: a result came for goal
    ``goal_id``; False when that is not the goal being tracked (a late result for a replaced goal)."""

    def __init__(self, tolerance_m: float = 1.0, progress_timeout_s: float = 30.0, min_progress_m: float = 0.2,
                 resend_period_s: float = 0.0):
        for name, v in (("goal tolerance", tolerance_m), ("progress timeout", progress_timeout_s),
                        ("minimum progress", min_progress_m), ("resend period", resend_period_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"the {name} must be a non-negative number, got {v!r}")
        self.tolerance_m, self.progress_timeout_s = float(tolerance_m), float(progress_timeout_s)
        self.min_progress_m, self.resend_period_s = float(min_progress_m), float(resend_period_s)
        self.goal_id = 0
        self.clear()

    def clear(self) -> None:
        """No goal is tracked (reached, failed, cancelled, or a new start)."""
        self.active: tuple[float, float] | None = None
        self.sent_at = self.best_at = 0.0
        self.best_m = math.inf

    def decide(self, now: float, xy) -> str | None:
        if self.active is None:
            return "first goal"
        if math.hypot(xy[0] - self.active[0], xy[1] - self.active[1]) > self.tolerance_m:
            return "new goal"
        if self.resend_period_s > 0 and now - self.sent_at >= self.resend_period_s:
            return "resend"
        return None

    def sent(self, now: float, xy, robot_xy, same: bool = False) -> int:
        """Record a goal sent at ``now``; ``same``: a resend of the tracked goal (its progress clock runs on).
        Returns its id."""
        if not same or self.active is None:
            self.goal_id += 1
            self.best_m = math.hypot(xy[0] - robot_xy[0], xy[1] - robot_xy[1])
            self.best_at = now
        self.active = (float(xy[0]), float(xy[1]))
        self.sent_at = now
        return self.goal_id

    def stalled(self, now: float, robot_xy) -> bool:
        if self.active is None:
            return False
        d = math.hypot(self.active[0] - robot_xy[0], self.active[1] - robot_xy[1])
        if d < self.best_m - self.min_progress_m:
            self.best_m, self.best_at = d, now
        return self.progress_timeout_s > 0 and now - self.best_at > self.progress_timeout_s

    def stalled_for(self, now: float) -> float:
        return 0.0 if self.active is None else now - self.best_at

    def finish(self, goal_id: int) -> bool:
        if self.active is None or goal_id != self.goal_id:
            return False
        self.clear()
        return True


# --------------------------------------------------------------------------- map updates

def apply_map_update(grid: np.ndarray, x: int, y: int, width: int, height: int, data) -> np.ndarray:
    """A copy of ``grid`` (height, width int8, row 0 at the origin) with the block of ``width`` x ``height`` cells
    at column ``x``, row ``y`` replaced by ``data`` (row-major, as ``map_msgs/OccupancyGridUpdate`` holds it).
    ValueError when the block does not lie inside the map or its data has the wrong size."""
    x, y, width, height = int(x), int(y), int(width), int(height)
    H, W = grid.shape
    if width < 0 or height < 0 or x < 0 or y < 0 or x + width > W or y + height > H:
        raise ValueError(f"a map update of {width} x {height} cells at column {x}, row {y} does not fit the "
                         f"{W} x {H} map")
    block = np.asarray(data)
    if block.size != width * height:
        raise ValueError(f"a map update of {width} x {height} cells carries {block.size} values")
    if block.size and (int(block.min()) < -1 or int(block.max()) > 100):
        raise ValueError(f"map update cells must be -1 (unknown) or 0-100, got values in "
                         f"[{int(block.min())}, {int(block.max())}]")
    out = grid.copy()
    out[y:y + height, x:x + width] = block.reshape(height, width)
    return out
