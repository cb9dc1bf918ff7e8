"""The online explorer: a live SLAM map and the robot's pose in, the next exploration goal out.

    from explore_env.robot.online import OnlineExplorer
    explorer = OnlineExplorer()                       # the shipped policy; or planner="fael", checkpoint=...
    goal = explorer.update(grid, resolution, origin, pose)   # a nav_msgs/OccupancyGrid's parts, (x, y, yaw)
    if goal.done: ...                                 # no reachable frontier is left
    else: send(goal.x, goal.y); show(goal.route)      # map-frame metres; route: the polyline to drive

In: the map as ROS's ``nav_msgs/OccupancyGrid`` holds it: int8 cells, -1 unknown, 0-100 occupancy (at most
``free_thresh`` free, at least ``occupied_thresh`` occupied, as ``map_saver`` reads them; in between unknown),
row 0 at ``origin``, x along the columns; ``origin`` (x, y) or (x, y, yaw) of cell (0, 0)'s outer corner; the
pose (x, y) or (x, y, yaw) in the map frame. No ground truth anywhere: what the explorer knows is the map.

Out: a :class:`Goal`: the next viewpoint (x, y), the route to it along the graph (a polyline from the robot,
map frame), or ``done`` with the reason when no reachable frontier is left, or ``blocked`` when every reachable
viewpoint lies in the ``blacklist`` (goals given up on: ``update(..., blacklist=[(x, y, radius), ...])``, map
frame; the same action mask for the policy and the planners, ``explore_env.decision.mask_blacklisted``).

The decision is the simulator's: the same graph (``explore_env.graph.hetgraph.build_graph`` with the env's incremental
caches), the same action mask, network and loop breaker (``explore_env.decision`` and
``explore_env.planners.classical``), so on
the same belief, pose and scan positions it picks the same goals as ``HetGraphExploreEnv`` with the same
planner. Viewpoints are not placed where the LiDAR already scanned from: every pose given is such a place, and
so is the straight path from the previous pose (every ``sense_every_m``), unless ``scan_points`` names them.

A growing map, or one whose origin moves (SLAM maps do both): the explorer keeps its own canvas, placed in the
first map's frame, and pastes each map into it at its origin (to the nearest cell). The caches are kept while
the map fits the canvas; when it outgrows it the canvas grows by ``canvas_margin_m`` on that side, rounded up on
the low sides to whole periods of the graph's block grids (``lattice_cells``: so the graph is the one a canvas as
large from the start would give; the caches start over, the remembered goals move with the frame). The
resolution and the origin's yaw must not change mid-run: ``reset()`` starts over.

Bad input raises ``ValueError`` naming the problem, and leaves the explorer's state as it was.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..decision import action_mask, decision_observation, mark_scanned, mask_blacklisted, route_to
from ..graph.axis import AxisCache
from ..graph.boundaries import BoundaryCache
from ..graph.hetgraph import GraphParams, build_graph, lattice_cells
from ..graph.skeleton import ESDFCache
from ..graph.viewpoints import GainCache
from ..planners.classical import METHODS, make_planner
from ..world.grid import cell_index, cells_at_least, cells_nearest
from ..world.maps import FREE, OCCUPIED, UNKNOWN
from ..world.motion import polyline_cum
from ..world.specs import ROBOT, RobotSpec, positive

FREE_THRESH = 25  # map_saver's: a cell at most this is free
OCCUPIED_THRESH = 65  # and at least this occupied; in between (and -1) unknown


@dataclass(frozen=True)
class Goal:
    """One decision. ``done``: no reachable frontier is left (``reason`` says so; x, y are None, the route
    empty). ``blocked``: reachable viewpoints are left, but every one lies in the blacklist (x, y None; ``reason``
    says so). Else ``x``, ``y``: the goal in the map frame (m); ``route`` (K, 2): the polyline to drive there,
    from the robot's position; ``node``: the goal's index in ``explorer.graph``; ``pose_snapped``: the robot's
    position was moved onto the nearest free cell (it stood on an unknown or occupied one)."""

    done: bool
    x: float | None = None
    y: float | None = None
    route: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    reason: str = ""
    node: int = -1
    pose_snapped: bool = False
    decision_s: float = 0.0
    blocked: bool = False
    blacklisted: int = 0

    @property
    def state(self) -> str:
        """"goal", "done" (nothing reachable is left to explore) or "blocked" (only blacklisted viewpoints are)."""
        return "done" if self.done else "blocked" if self.blocked else "goal"


class OnlineExplorer:
    """Next exploration goals from a live occupancy grid and pose (see the module docstring).

    planner: "policy" (a checkpoint: ``checkpoint``, default the shipped one) or a classical planner
    ("nearest_frontier", "fael", "tare"). robot_radius_m: the robot's radius (where it fits: doors, standing
    cells); sensor_range_m: its LiDAR's range; decision_hz: how often ``update`` is meant to be called (the
    ROS node's rate; None: when the last goal is reached; the choice itself does not read it). loop_breaker: a
    decision from a state seen before keeps that state's goal (as in ``explore.py``). threads: torch's intra-op
    threads for the network.

    Attributes a planner reads, in the explorer's own canvas frame (metres from the canvas's corner):
    ``belief``, ``graph``, ``pos``, ``res_m``, ``sensor_range_m``; ``to_world`` / ``to_canvas`` convert."""

    def __init__(self, planner: str = "policy", checkpoint: str | None = None,
                 robot_radius_m: float = ROBOT.robot_radius_m, sensor_range_m: float = ROBOT.sensor_range_m,
                 decision_hz: float | None = ROBOT.decision_hz, max_nodes: int = 2048, loop_breaker: bool = True,
                 free_thresh: int = FREE_THRESH, occupied_thresh: int = OCCUPIED_THRESH,
                 sense_every_m: float = ROBOT.sense_every_m, canvas_margin_m: float = 20.0, threads: int | None = 1,
                 device: str = "cpu"):
        robot = RobotSpec(robot_radius_m=robot_radius_m, sensor_range_m=sensor_range_m, decision_hz=decision_hz,
                          sense_every_m=sense_every_m)
        if not (isinstance(canvas_margin_m, (int, float)) and math.isfinite(canvas_margin_m) and canvas_margin_m >= 0):
            raise ValueError(f"canvas_margin_m must be a non-negative number, got {canvas_margin_m!r}")
        if not (0 <= int(free_thresh) < int(occupied_thresh) <= 100):
            raise ValueError(f"need 0 <= free_thresh < occupied_thresh <= 100, got {free_thresh} and {occupied_thresh}")
        if int(max_nodes) < 2:
            raise ValueError(f"max_nodes must be at least 2, got {max_nodes!r}")
        if planner == "policy":
            from ..planners.policy import PolicyPlanner

            self.planner = PolicyPlanner(checkpoint, device=device, loop_breaker=loop_breaker, threads=threads)
            self.graph_kind = self.planner.args.graph
            self.mask_kind = self.planner.args.action_mask
            self.hint = bool(self.planner.args.fael_hint)
        elif planner in METHODS:
            if checkpoint is not None:
                raise ValueError(f"checkpoint is for planner='policy', not {planner!r}")
            self.planner = make_planner(planner)
            self.graph_kind, self.mask_kind, self.hint = "hetero", "viewpoint", False
        else:
            raise ValueError(f"planner must be 'policy' or one of {', '.join(METHODS)}, got {planner!r}")
        self.planner_name = planner
        self.robot_radius_m = robot.robot_radius_m
        self.sensor_range_m = robot.sensor_range_m
        self.decision_hz = robot.decision_hz
        self.max_nodes = int(max_nodes)
        self.free_thresh, self.occupied_thresh = int(free_thresh), int(occupied_thresh)
        self.sense_every_m = robot.sense_every_m
        self.canvas_margin_m = float(canvas_margin_m)
        self.graph_params = GraphParams(robot_radius_m=self.robot_radius_m)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the map, the caches and the planner's memory: the next ``update`` starts a new run."""
        self.res_m: float | None = None
        self.yaw = 0.0  # the maps' origin yaw (fixed for a run)
        self.corner = np.zeros(2)  # the canvas's corner in the map frame rotated by -yaw
        self.belief: np.ndarray | None = None
        self.scanned_from: np.ndarray | None = None
        self.pos: np.ndarray | None = None
        self.graph = None
        self.mask: np.ndarray | None = None  # the last decision's valid actions, blacklist applied
        self.decisions = 0
        self.canvas_regrowths = 0
        self._route = None  # (goal xy, the route to it), canvas frame
        self._new_caches()
        self.planner.reset(self)

    def _new_caches(self) -> None:
        self._esdf, self._gains = None, GainCache()
        self._axis, self._boundaries = AxisCache(), BoundaryCache()

    def to_canvas(self, xy) -> np.ndarray:
        """Map-frame (x, y) -> the explorer's canvas frame."""
        xy = np.asarray(xy, np.float64)
        return np.stack(_unrotate(xy[..., 0], xy[..., 1], self.yaw), -1) - self.corner

    def to_world(self, xy) -> np.ndarray:
        """The explorer's canvas frame -> map-frame (x, y)."""
        q = np.asarray(xy, np.float64) + self.corner
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.stack([c * q[..., 0] - s * q[..., 1], s * q[..., 0] + c * q[..., 1]], -1)

    # ------------------------------------------------------------------ the decision
    def update(self, occupancy, resolution: float, origin, pose, *, width: int | None = None,
               height: int | None = None, scan_points=None, blacklist=None) -> Goal:
        """The next goal from the current map and pose (see the module docstring). ``occupancy``: (height, width)
        int8 cells, or the message's flat ``data`` with ``width`` and ``height``. ``scan_points`` (K, 2): map-frame
        positions the LiDAR scanned from since the last call (default: the straight path from the last pose).
        ``blacklist``: (x, y, radius) discs, map frame, m: no goal is chosen inside one."""
        t0 = time.perf_counter()
        grid = self._check_grid(occupancy, width, height)
        res = positive(resolution, "resolution")
        if self.res_m is not None and not math.isclose(res, self.res_m, rel_tol=1e-9):
            raise ValueError(f"the map's resolution changed from {self.res_m} to {res} m/cell mid-run; "
                             "call reset() to start over at the new resolution")
        ox, oy, oyaw = _origin(origin)
        if self.res_m is not None and abs(math.remainder(oyaw - self.yaw, 2 * math.pi)) > 1e-6:
            raise ValueError(f"the map origin's yaw changed from {self.yaw} to {oyaw} rad mid-run; call reset()")
        px, py = _pose(pose)
        given = None if scan_points is None else _scan_array(scan_points)
        discs = _blacklist_array(blacklist)
        belief = np.full(grid.shape, UNKNOWN, np.int8)
        belief[(grid >= 0) & (grid <= self.free_thresh)] = FREE
        belief[grid >= self.occupied_thresh] = OCCUPIED
        if not (belief == FREE).any():
            raise ValueError(f"the map has no free cell (all {grid.size} cells unknown or occupied, free means "
                             f"0..{self.free_thresh}): nothing to explore from yet")
        h, w = grid.shape
        # the robot in the map's own grid: is it on it?
        lx, ly = _unrotate(px - ox, py - oy, oyaw)
        if not (0 <= lx < w * res and 0 <= ly < h * res):
            raise ValueError(f"pose ({px:.3f}, {py:.3f}) is outside the map ({w} x {h} cells of {res} m from origin "
                             f"({ox:.3f}, {oy:.3f}))")
        first = self.res_m is None
        if first:
            corner = np.array(_unrotate(ox, oy, oyaw))
            canvas, scanned, off, shift = belief, np.zeros(belief.shape, bool), (0, 0), None
        else:
            corner, canvas, scanned, off, shift = self._place(belief, ox, oy, res)
        rr, cc = cell_index(ly, res) + off[0], cell_index(lx, res) + off[1]
        pos = np.array([lx + off[1] * res, ly + off[0] * res])
        pos, snapped = self._stand(canvas, pos, (rr, cc), res)
        # ---- every check passed: commit
        if first:
            self.res_m, self.yaw = res, oyaw
            self.corner = corner
        elif shift is not None:
            self._shift(corner, shift, res)
        self.belief, self.scanned_from = canvas, scanned
        points = self._scan_points(pos, given)
        self.pos = pos
        for p in points:
            mark_scanned(self.scanned_from, p, self.graph_params.visited_m, res)
        if len(discs):
            discs[:, :2] = self.to_canvas(discs[:, :2])
        return self._decide(t0, snapped, discs)

    def _decide(self, t0: float, snapped: bool, discs=()) -> Goal:
        if self._esdf is None:
            self._esdf = ESDFCache(self.res_m)
        g = build_graph(self.belief, self.pos, self.res_m, self.sensor_range_m, self.max_nodes, self.graph_params,
                        self.scanned_from, self._esdf, self._gains, self._axis, self._boundaries)
        self.graph = g
        mask, no_viewpoints = action_mask(g, self.mask_kind)
        self.mask = mask
        self.decisions += 1
        if no_viewpoints:
            self._route = None
            return Goal(done=True, reason="no reachable frontier is left: exploration is complete",
                        pose_snapped=snapped, decision_s=time.perf_counter() - t0)
        n_valid = int(mask.sum())
        cleared = mask_blacklisted(g, mask, discs)
        if cleared == n_valid:
            self._route = None
            return Goal(done=False, blocked=True, blacklisted=cleared, pose_snapped=snapped,
                        reason=f"all {cleared} reachable viewpoints are blacklisted",
                        decision_s=time.perf_counter() - t0)
        kept = self._kept_route()
        obs = decision_observation(g, self.max_nodes, mask, self.graph_kind, None if kept is None else kept[0],
                                   self.hint)
        a = int(self.planner(self, obs))
        if not (0 <= a < g.n and mask[a]):
            raise RuntimeError(f"{self.planner_name} picked the masked node {a}")  # a planner bug, not bad input
        route = route_to(g, a, kept)
        self._route = (g.pos[a].astype(np.float64), np.asarray(route, np.float64))
        x, y = self.to_world(g.pos[a].astype(np.float64))
        return Goal(done=False, x=float(x), y=float(y), route=self.to_world(route), node=a, pose_snapped=snapped,
                    decision_s=time.perf_counter() - t0, blacklisted=cleared)

    def candidates_world(self) -> np.ndarray:
        """(K, 2) map-frame positions of the last decision's valid goals (the blacklist applied; empty before the
        first decision or when nothing is valid)."""
        if self.graph is None or self.mask is None:
            return np.zeros((0, 2))
        idx = np.flatnonzero(self.mask)
        idx = idx[idx != self.graph.robot]
        return self.to_world(self.graph.pos[idx].astype(np.float64)).reshape(-1, 2)

    # ------------------------------------------------------------------ helpers
    def _check_grid(self, occupancy, width, height) -> np.ndarray:
        try:
            a = np.asarray(occupancy)
        except (TypeError, ValueError) as e:
            raise ValueError(f"occupancy must be an array of int8 cells: {e}") from None
        if a.dtype.kind not in "iu":
            raise ValueError(f"occupancy must hold integer cells (-1, 0-100), got dtype {a.dtype}")
        if a.ndim == 1:
            if width is None or height is None:
                raise ValueError("a flat occupancy array (a message's data) needs width and height")
            if int(width) < 1 or int(height) < 1 or int(width) * int(height) != a.size:
                raise ValueError(f"the map message's size does not match its data: width {width} x height {height} "
                                 f"= {int(width) * int(height)} cells, data has {a.size}")
            a = a.reshape(int(height), int(width))
        elif a.ndim == 2:
            if (width is not None and int(width) != a.shape[1]) or (height is not None and int(height) != a.shape[0]):
                raise ValueError(f"width {width} and height {height} do not match the {a.shape[1]} x {a.shape[0]} grid")
        else:
            raise ValueError(f"occupancy must be (height, width) or flat with width and height, got shape {a.shape}")
        if a.size == 0:
            raise ValueError("the map is empty (0 cells)")
        lo, hi = int(a.min()), int(a.max())
        if lo < -1 or hi > 100:
            raise ValueError(f"occupancy cells must be -1 (unknown) or 0-100, got values in [{lo}, {hi}]")
        return a.astype(np.int16)

    def _place(self, belief, ox, oy, res):
        """(canvas corner, canvas belief, scanned mask, the map's (row, col) offset in it, the canvas's shift in
        cells or None): the map pasted into the canvas, grown where it does not fit. Nothing is committed."""
        o = np.array(_unrotate(ox, oy, self.yaw)) - self.corner
        r0, c0 = cells_nearest(o[1], res), cells_nearest(o[0], res)
        h, w = belief.shape
        H, W = self.belief.shape
        lo_r, lo_c, hi_r, hi_c = min(0, r0), min(0, c0), max(H, r0 + h), max(W, c0 + w)
        shift, corner = None, self.corner
        if (lo_r, lo_c, hi_r, hi_c) != (0, 0, H, W):
            m = cells_at_least(self.canvas_margin_m, res)
            lo_r, lo_c = lo_r - (m if lo_r < 0 else 0), lo_c - (m if lo_c < 0 else 0)
            # the low sides grow by whole periods of the graph's block grids, so the blocks stay where they were in
            # the world and the graph does not jump when the canvas grows
            P = lattice_cells(self.graph_params, res)
            lo_r, lo_c = (lo_r // P) * P, (lo_c // P) * P  # floor: at least the margin, to whole periods
            hi_r, hi_c = hi_r + (m if hi_r > H else 0), hi_c + (m if hi_c > W else 0)
            shift = (-lo_r, -lo_c)
            H, W = hi_r - lo_r, hi_c - lo_c
            corner = self.corner - np.array([shift[1], shift[0]]) * res
            r0, c0 = r0 + shift[0], c0 + shift[1]
            scanned = np.zeros((H, W), bool)
            scanned[shift[0]:shift[0] + self.belief.shape[0], shift[1]:shift[1] + self.belief.shape[1]] = \
                self.scanned_from
        else:
            scanned = self.scanned_from.copy()
        canvas = np.full((H, W), UNKNOWN, np.int8)
        canvas[r0:r0 + h, c0:c0 + w] = belief
        return corner, canvas, scanned, (r0, c0), shift

    def _shift(self, corner, shift, res) -> None:
        """The canvas grew: its frame moved by ``shift`` cells; positions, the route and the planner's memory
        move with it and the caches start over."""
        dxy = np.array([shift[1], shift[0]], np.float64) * res
        self.corner = corner
        if self.pos is not None:
            self.pos = self.pos + dxy
        if self._route is not None:
            self._route = (self._route[0] + dxy, self._route[1] + dxy)
        self.planner.shift(dxy)
        self._new_caches()
        self.canvas_regrowths += 1

    def _stand(self, canvas, pos, rc, res):
        """The robot's position, snapped onto the nearest free cell within its radius when it stands on an
        unknown or occupied one; ValueError when there is none."""
        r, c = rc
        if canvas[r, c] == FREE:
            return pos, False
        k = cells_at_least(self.robot_radius_m, res)
        ra, rb, ca, cb = max(0, r - k), min(canvas.shape[0], r + k + 1), max(0, c - k), min(canvas.shape[1], c + k + 1)
        rr, cc = np.nonzero(canvas[ra:rb, ca:cb] == FREE)
        centres = np.stack([(cc + ca + 0.5) * res, (rr + ra + 0.5) * res], 1)
        d = np.hypot(*(centres - pos).T) if len(centres) else np.zeros(0)
        if len(d) == 0 or d.min() > self.robot_radius_m:
            what = "unknown" if canvas[r, c] == UNKNOWN else "occupied"
            raise ValueError(f"the robot stands on an {what} cell with no free cell within its radius "
                             f"({self.robot_radius_m} m): is the pose in the map's frame, and the map current?")
        return centres[int(np.argmin(d))], True

    def _scan_points(self, pos, scan_points) -> list:
        """Canvas-frame positions to mark as scanned from: the given ones, or the straight path from the last
        pose every sense_every_m (a jump longer than the sensor range marks the new pose alone)."""
        if scan_points is not None:  # checked before anything was committed (_scan_array)
            return list(self.to_canvas(scan_points))
        prev = self.pos
        if prev is None:
            return [pos]
        d = float(np.hypot(*(pos - prev)))
        if d > self.sensor_range_m or d < 1e-9:
            return [pos]
        marks = np.arange(self.sense_every_m, d, self.sense_every_m) / d
        return [prev + t * (pos - prev) for t in marks] + [pos]

    def _kept_route(self):
        """(the previous goal, what is left of its route from the robot's position), or None."""
        if self._route is None:
            return None
        goal, route = self._route
        if len(route) < 2:
            return None
        seg_a, seg_b = route[:-1], route[1:]
        ab = seg_b - seg_a
        t = np.clip(np.einsum("ij,ij->i", self.pos - seg_a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18),
                    0, 1)
        near = seg_a + t[:, None] * ab
        k = int(np.argmin(np.hypot(*(near - self.pos).T)))
        if np.hypot(*(near[k] - self.pos)) > 1.0:  # the robot left the route: plan afresh
            return None
        rest = np.concatenate([self.pos[None], route[k + 1:]])
        return (goal, rest) if polyline_cum(rest)[-1] > 1e-9 else None


def _unrotate(x, y, yaw):
    """(x, y) in the map frame -> the frame of a grid whose origin has this yaw (a rotation by -yaw)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * x + s * y, -s * x + c * y


def _scan_array(scan_points) -> np.ndarray:
    try:
        pts = np.asarray(scan_points, np.float64).reshape(-1, 2)
    except (TypeError, ValueError):
        raise ValueError(f"scan_points must be (x, y) positions, got {scan_points!r}") from None
    if not np.isfinite(pts).all():
        raise ValueError("scan_points must be finite (x, y) positions")
    return pts


def _blacklist_array(blacklist) -> np.ndarray:
    """(K, 3) float64 discs (x, y, radius) from ``update``'s blacklist argument, checked."""
    if blacklist is None:
        return np.zeros((0, 3))
    try:
        a = np.asarray(blacklist, np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"blacklist must be (x, y, radius) triples: {e}") from None
    if a.size == 0:
        return np.zeros((0, 3))
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"blacklist must be (x, y, radius) triples, got shape {a.shape}")
    if not np.isfinite(a).all() or (a[:, 2] <= 0).any():
        raise ValueError("blacklist entries must be finite with a positive radius")
    return a.copy()


def _numbers(v, name, n_ok) -> tuple:
    try:
        t = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (x, y) or (x, y, yaw) numbers, got {v!r}") from None
    if len(t) not in n_ok or not all(math.isfinite(x) for x in t):
        raise ValueError(f"{name} must be (x, y) or (x, y, yaw) finite numbers, got {v!r}")
    return t


def _origin(origin) -> tuple:
    t = _numbers(origin, "origin", (2, 3))
    return t[0], t[1], t[2] if len(t) == 3 else 0.0


def _pose(pose) -> tuple:
    t = _numbers(pose, "pose", (2, 3))
    return t[0], t[1]
