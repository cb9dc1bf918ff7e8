"""The gymnasium environment: one decision = choose a node of the heterogeneous graph.

In:  a scene name (or a map file), sensor and motion settings.
Out: ``HetGraphExploreEnv``, registered as ``explore_env/HetGraphExplore-v0``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import gymnasium as gym
import numpy as np

from .decision import action_mask, decision_observation, mark_scanned, route_to
from .graph.axis import AxisCache
from .graph.boundaries import BoundaryCache
from .graph.hetgraph import (
    NUM_FEATURES,
    GraphParams,
    HetGraph,
    build_graph,
    dropped_edges,
    max_edges,
)
from .graph.reach import true_reach
from .graph.skeleton import ESDFCache
from .graph.viewpoints import GainCache
from .planners.classical import FAEL
from .planners.oracle import ReplannedOracle, TruthTeacher
from .spaces import MaskedDiscrete, observation_space
from .world import mapio as mapio_mod
from .world import maps as maps_mod
from .world import scenes as scenes_mod
from .world.grid import cell_index
from .world.lidar import scan
from .world.maps import FREE, UNKNOWN, GridMap
from .world.motion import drive, polyline_cum
from .world.specs import GRID, ROBOT, GridSpec, RobotSpec, check_decision_hz


def reward_scale_ok(lam: float, r_f: float, gamma: float, horizon: int, step_cost_m: float) -> bool:
    """The paper's condition under eq. (1): ``lam * R_c < gamma**T * R_f``.

    ``R_c`` is the largest path cost of one decision (``step_cost_m``) and ``T`` the
    truncation horizon in decisions: finishing must be worth more than any one step's
    saving in motion, however far away the finish is.
    """
    return lam * step_cost_m < (gamma ** horizon) * r_f


TEACHERS = ("truth", "fael", "oracle", "rollout")


def make_teacher(teacher: bool | str | None):
    """The env's labelling teacher from its ``teacher`` argument: False / None for none, True or "truth" for the
    teacher that knows the true map, "fael" for FAEL-like on the belief, "oracle" for the first stop of the oracle's
    tour over what is still unseen (``ReplannedOracle``, which also knows the true map), "rollout" for FAEL-like
    improved by rollouts on a copy of the world, labelling one decision in eight
    (``explore_env.planners.rollout.RolloutTeacher``; it knows the map too); or a teacher object itself (anything with
    ``reset(env)`` and ``teacher(env, obs) -> node or -1``, e.g. ``RolloutTeacher(every=4)``)."""
    if teacher is None or teacher is False:
        return None
    if not isinstance(teacher, (bool, str)):
        if callable(teacher) and callable(getattr(teacher, "reset", None)):
            return teacher
        raise ValueError(f"teacher must be one of False, True, {', '.join(map(repr, TEACHERS))} or a teacher "
                         f"object with reset(env) and teacher(env, obs), got {teacher!r}")
    if teacher is True or teacher == "truth":
        return TruthTeacher()
    if teacher == "fael":
        return FAEL()
    if teacher == "oracle":
        return ReplannedOracle()
    if teacher == "rollout":
        from .planners.rollout import RolloutTeacher

        return RolloutTeacher()
    raise ValueError(f"teacher must be one of False, True, {', '.join(map(repr, TEACHERS))}, got {teacher!r}")


class HetGraphExploreEnv(gym.Env):
    """Exploration of an unknown 2D map by choosing nodes of a heterogeneous graph.

    ## Description
    A robot with a 360-degree 2D LiDAR explores an unknown occupancy-grid map (one of the
    paper's random scenes, or a map file). At every decision the belief map (unknown /
    free / occupied) is turned into a heterogeneous graph (paper III-B) of frontier,
    border, skeleton and viewpoint nodes plus the robot's own node, joined by Delaunay
    edges that cross no occupied or unknown cell, and by bridges (polylines along the
    grid's shortest path) wherever those leave a place the robot can stand unreachable or
    too far round: through a door it fits, every such node is reachable (see
    ``explore_env.graph.bridges``). The agent picks a node; the robot
    drives the shortest graph path towards it (max 2 m/s, 2.5 m/s^2, slowing for turns),
    sensing every 0.5 m, for one decision period: until it arrives (``decision_hz=None``,
    full traversal) or for ``1 / decision_hz`` seconds of motion (speed carries over).
    Picking again the goal it is driving to, the robot keeps the rest of its route when the
    rebuilt graph's path there is longer. No viewpoint is placed within ``graph_params.visited_m`` (0.5 m) of a place the LiDAR
    already scanned from: in a static world it would reveal nothing new.

    ## Action Space
    ``Discrete(max_nodes)``: the index of a node of the current graph. With
    ``action_mask="viewpoint"`` only viewpoints reachable from the robot are valid; with
    ``"none"`` every reachable node is (choosing the robot's own node means staying put for
    one period). When no viewpoint is offered the robot's own node is the one valid action.
    A masked or out-of-range action raises ``ValueError``. The action space is a
    ``MaskedDiscrete``: its ``sample()`` draws among the currently valid actions.

    ## Observation Space
    A ``Dict`` of fixed-shape arrays (so it batches in vector envs), padded to
    ``max_nodes`` nodes and ``max_edges = 3 * max_nodes`` edges:

    | key | shape | dtype | meaning |
    |---|---|---|---|
    | node_features | (max_nodes, 4) | float32 | ``[x, y, d, epsilon]``: map-frame metres, skeleton clearance d (m), viewpoint gain epsilon (m^2); 0 where a type has no such attribute |
    | node_type | (max_nodes,) | int64 | 0 frontier, 1 border, 2 skeleton, 3 viewpoint, 4 robot (homogeneous graph: all 0) |
    | node_mask | (max_nodes,) | int8 | 1 for real nodes |
    | node_dist | (max_nodes,) | float32 | shortest graph path length from the robot (m), -1 if unreachable or padding |
    | edge_index | (2, max_edges) | int64 | undirected edges ``(i, j)``, each once |
    | edge_mask | (max_edges,) | int8 | 1 for real edges |
    | action_mask | (max_nodes,) | int8 | 1 for valid actions |
    | robot_index | () | int64 | the robot's node |
    | prev_goal | (max_nodes,) | int8 | 1 on the valid node within ``PREV_GOAL_M`` (1 m) of the goal the robot is still driving to (none after it arrived or stayed put) |
    | fael_hint | (max_nodes, 2) | float32 | only with ``fael_hint=True``: FAEL-like's utility of each candidate over the best one's, and a 1 at FAEL-like's choice (``explore_env.decision.fael_hint``) |

    Nodes beyond ``max_nodes`` are dropped by the rule in ``explore_env.graph.hetgraph`` (robot,
    viewpoints, then the nodes nearest the robot are kept); ``info["dropped_nodes"]``.

    ## Rewards
    Eq. (1): ``-lam * R_c + R_f``: ``R_c`` the metres driven in this decision, ``R_f``
    (``r_f``) once, when coverage reaches ``coverage_goal``. The paper's condition
    ``lam * R_c < gamma**T * R_f`` (``R_c`` the largest cost of one decision, ``T`` the
    horizon) is evaluated at every reset into ``self.reward_scale_ok``; with
    ``check_reward_scale=True`` a violation raises ``ValueError``. (With gamma = 0.99 it
    cannot hold at 2 Hz over a 3,000-decision horizon, hence off by default.)

    ## Starting State
    A new map each reset (a random scene drawn from ``self.np_random``, or the map file),
    the start from the file or a seeded random free cell with 0.5 m clearance, zero speed,
    an empty belief followed by one scan.

    ## Episode End
    Terminated when coverage reaches ``coverage_goal``, or when no reachable viewpoint is
    left. Coverage is the known share of the free space the robot can reach in the true
    map, its radius counted (``graph_params.robot_radius_m``, 0.25 m): the free cells
    within the radius of a place with that clearance connected to the start
    (``explore_env.graph.reach.true_reach``), so the goal is always attainable. When classical
    extraction offers no viewpoint the robot can stand on, fallback viewpoints are placed
    where it can still look at a frontier (within ``vp_search_m``, in line of sight, not
    yet scanned from), so "no viewpoint left" means no frontier is within reach.
    Truncated after ``max_decisions`` decisions. ``info`` holds ``coverage``,
    ``exploration_time_s`` (simulated seconds, motion and waiting), ``distance_m``,
    ``decisions``, ``completed`` (coverage goal reached), ``no_viewpoints``,
    ``n_frontier``/``n_border``/``n_skeleton``/``n_viewpoint``, ``path_cost_m`` (this
    decision), ``duration_s`` (this decision's simulated seconds; 0 at reset),
    ``decision_hz`` (0 for full traversal: no decision period), ``dropped_nodes`` and
    ``dropped_edges`` (edges beyond ``max_edges``, left out of the observation; in
    practice 0), ``n_bridges`` and ``n_fallback_viewpoints``. Wall-clock timings stay out
    of ``info`` (it is deterministic, as gymnasium's checker wants): the last decision's
    sensing and graph update take ``env.last_compute_s`` seconds, by stage in
    ``env.timings``.

    ## Arguments
    - ``scene``: "pillars", "partitions", "maze", or a sequence of them to draw from.
    - ``map_path``: a PNG or ROS YAML map (overrides ``scene``).
    - ``map_side_m``: None (the paper's sizes), a side length in metres, or a ``(lo, hi)``
      range drawn at each reset.
    - ``res_m`` (0.2), ``sensor_range_m`` (40), ``v_max_mps`` (2), ``a_max_mps2`` (2.5).
    - ``decision_hz``: None for full traversal, or a frequency in Hz (default 2).
      ``reset(options={"decision_hz": ...})`` changes it from that episode on (the
      curriculum's hook).
    - ``max_nodes`` (2048), ``graph`` ("hetero" / "homo"), ``action_mask`` ("viewpoint" /
      "none"), ``coverage_goal`` (0.95).
    - ``lam`` (0.01 per metre), ``r_f`` (10), ``gamma`` (0.99, only for the reward check),
      ``max_decisions`` (None: 400 for full traversal, else 1,500 s of decisions).
    - ``graph_params``: a ``GraphParams`` to tune node spacing and viewpoint extraction.
    - ``teacher``: label every decision with a teacher's choice in ``info["teacher_action"]``, for imitation
      while the learner drives (DAgger): ``True`` or "truth", the teacher that knows the true map
      (``explore_env.planners.oracle.TruthTeacher``; training only: the label reads the ground truth); "fael",
      FAEL-like on the belief the learner sees (``explore_env.planners.classical.FAEL``, issue 33's clone arm);
      "oracle", the first stop of the oracle's tour over what is still unseen (``ReplannedOracle``; it reads the
      ground truth too); "rollout", FAEL-like improved by rollouts on a copy of the world, one label every eight
      decisions (-1 for none between; ``explore_env.planners.rollout.RolloutTeacher``), or a teacher object.
    - ``fael_hint``: add the observation's ``fael_hint`` (FAEL-like's utilities and choice on the belief, a network
      input of issue 33's arm; ``ppo_hetgraph.py --fael-hint``).
    - ``render_mode``: None or "rgb_array".
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        scene: str | Sequence[str] = "pillars",
        map_path: str | None = None,
        map_side_m: float | tuple[float, float] | None = None,
        res_m: float = GRID.res_m,
        sensor_range_m: float = ROBOT.sensor_range_m,
        decision_hz: float | None = ROBOT.decision_hz,
        max_nodes: int = 2048,
        graph: str = "hetero",
        action_mask: str = "viewpoint",
        coverage_goal: float = 0.95,
        lam: float = 0.01,
        r_f: float = 10.0,
        gamma: float = 0.99,
        max_decisions: int | None = None,
        v_max_mps: float = ROBOT.v_max_mps,
        a_max_mps2: float = ROBOT.a_max_mps2,
        sense_every_m: float = ROBOT.sense_every_m,
        graph_params: GraphParams | None = None,
        check_reward_scale: bool = False,
        teacher: bool | str = False,
        fael_hint: bool = False,
        render_mode: str | None = None,
    ):
        scenes = (scene,) if isinstance(scene, str) else tuple(scene)
        if map_path is None:
            if not scenes:
                raise ValueError("scene: give at least one scene name")
            for s in scenes:
                if s not in scenes_mod.SCENES:
                    raise ValueError(f"scene {s!r} is unknown; choose from {', '.join(scenes_mod.SCENES)}")
        if graph not in ("hetero", "homo"):
            raise ValueError(f"graph must be 'hetero' or 'homo', got {graph!r}")
        if action_mask not in ("viewpoint", "none"):
            raise ValueError(f"action_mask must be 'viewpoint' or 'none', got {action_mask!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        res_m = GridSpec(res_m).res_m
        robot = RobotSpec(sensor_range_m=sensor_range_m, v_max_mps=v_max_mps, a_max_mps2=a_max_mps2,
                          sense_every_m=sense_every_m, decision_hz=decision_hz)
        if not (0.0 < coverage_goal <= 1.0):
            raise ValueError(f"coverage_goal must be in (0, 1], got {coverage_goal!r}")
        if int(max_nodes) < 2:
            raise ValueError(f"max_nodes must be at least 2, got {max_nodes!r}")
        if not (isinstance(gamma, (int, float)) and 0.0 <= gamma <= 1.0):
            raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")
        if not (isinstance(lam, (int, float)) and math.isfinite(lam) and lam >= 0):
            raise ValueError(f"lam (path cost per metre) must be a non-negative number, got {lam!r}")
        if not (isinstance(r_f, (int, float)) and math.isfinite(r_f)):
            raise ValueError(f"r_f (completion reward) must be a finite number, got {r_f!r}")
        if max_decisions is not None and not (isinstance(max_decisions, (int, np.integer)) and max_decisions >= 1):
            raise ValueError(f"max_decisions must be None or a positive integer, got {max_decisions!r}")
        if map_side_m is not None:
            lo, hi = (map_side_m, map_side_m) if np.isscalar(map_side_m) else tuple(map_side_m)
            if not (lo > 0 and hi >= lo):
                raise ValueError(f"map_side_m must be positive (or a (lo, hi) range), got {map_side_m!r}")
        if map_path is None:  # every scene at both ends of the size range: refused here, not at a later reset
            sides = (None,) if map_side_m is None else \
                ((map_side_m,) if np.isscalar(map_side_m) else tuple(map_side_m))
            for sc in scenes:
                for side in sides:
                    try:
                        scenes_mod.check_scene_args(sc, side, side, res_m)
                    except ValueError as e:
                        raise ValueError(f"scene {sc!r}, map_side_m {map_side_m!r}, res_m {res_m!r}: {e}") from None
        self.scenes = scenes
        self.map_path = map_path
        self.map_side_m = map_side_m
        self.res_m = float(res_m)
        self.sensor_range_m = robot.sensor_range_m
        self.decision_hz = decision_hz
        self.max_nodes = int(max_nodes)
        self.max_edges = max_edges(self.max_nodes)
        self.graph_kind = graph
        self.mask_kind = action_mask
        self.coverage_goal = float(coverage_goal)
        self.lam = float(lam)
        self.r_f = float(r_f)
        self.gamma = float(gamma)
        self._max_decisions_arg = max_decisions
        self.v_max = robot.v_max_mps
        self.a_max = robot.a_max_mps2
        self.sense_every_m = robot.sense_every_m
        self.graph_params = graph_params or GraphParams()
        self.check_reward_scale = bool(check_reward_scale)
        self.teacher = make_teacher(teacher)
        self.fael_hint = bool(fael_hint)
        self.render_mode = render_mode
        self._file_map = mapio_mod.load_map(map_path, res_m=res_m) if map_path is not None else None

        self.observation_space = observation_space(self.max_nodes, self.max_edges, NUM_FEATURES, self.fael_hint)
        self.action_space = MaskedDiscrete(self.max_nodes)
        self.gm: GridMap | None = None
        self.graph: HetGraph | None = None

    # ------------------------------------------------------------------ helpers

    @property
    def max_decisions(self) -> int:
        if self._max_decisions_arg is not None:
            return int(self._max_decisions_arg)
        return 400 if self.decision_hz is None else max(400, int(math.ceil(1500.0 * self.decision_hz)))

    def _step_cost_bound_m(self) -> float:
        if self.decision_hz is not None:
            return self.v_max / self.decision_hz
        h, w = self.truth.shape
        return 2.0 * (h + w) * self.res_m  # a generous bound on one traversal

    def _new_map(self) -> GridMap:
        if self._file_map is not None:
            gm = self._file_map
            if gm.start_xy is None:
                gm = GridMap(gm.occupied, gm.res_m, None, gm.origin_m, gm.name, dict(gm.meta))
            return gm
        scene = self.scenes[int(self.np_random.integers(len(self.scenes)))]
        seed = int(self.np_random.integers(2**31 - 1))
        if self.map_side_m is None:
            side = None
        elif np.isscalar(self.map_side_m):
            side = float(self.map_side_m)
        else:
            lo, hi = self.map_side_m
            side = float(self.np_random.uniform(lo, hi))
        return scenes_mod.make_scene(scene, seed=seed, width_m=side, height_m=side, res_m=self.res_m)

    def _sense(self, xy) -> None:
        scan(self.truth, self.belief, xy, self.sensor_range_m, self.res_m)
        mark_scanned(self.scanned_from, xy, self.graph_params.visited_m, self.res_m)

    def _coverage(self) -> float:
        return float(np.count_nonzero((self.belief != UNKNOWN) & self._reach)) / self._n_reach  # no gather: 10x

    def _rebuild(self) -> None:
        g = build_graph(self.belief, self.pos, self.res_m, self.sensor_range_m, self.max_nodes, self.graph_params,
                        self.scanned_from, self._esdf, self._gains, self._axis, self._boundaries)
        self.graph = g
        self._mask, self._no_viewpoints = action_mask(g, self.mask_kind)
        valid = np.zeros(self.max_nodes, np.int8)
        valid[: g.n] = self._mask
        self.action_space.valid = valid

    def _obs(self) -> dict:
        return decision_observation(self.graph, self.max_nodes, self._mask, self.graph_kind,
                                    None if self._route is None else self._route[0], self.fael_hint)

    def _info(self, coverage: float, path_cost: float, compute_s: float) -> dict:
        g = self.graph
        info = {
            "coverage": coverage,
            "exploration_time_s": self.clock_s,
            "distance_m": self.odometer_m,
            "decisions": self.decisions,
            "completed": coverage >= self.coverage_goal,
            "no_viewpoints": bool(self._no_viewpoints),
            "path_cost_m": float(path_cost),
            "decision_hz": 0.0 if self.decision_hz is None else float(self.decision_hz),
            "dropped_nodes": int(g.dropped),
            "dropped_edges": dropped_edges(g, self.max_nodes),
            "n_bridges": len(g.via),
            "n_fallback_viewpoints": int(g.n_fallback),
        }
        self.last_compute_s = float(compute_s)
        info.update(g.counts())
        return info

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options and "decision_hz" in options:
            check_decision_hz(options["decision_hz"])
            self.decision_hz = options["decision_hz"]
        self.gm = self._new_map()
        self.truth = np.ascontiguousarray(self.gm.occupied, dtype=bool)
        if self.gm.start_xy is not None:
            start = np.asarray(self.gm.start_xy, np.float64)
        else:
            start = np.asarray(maps_mod.random_start(self.gm, self.np_random), np.float64)
        r, c = cell_index(start[1], self.res_m), cell_index(start[0], self.res_m)
        self._reach = true_reach(self.truth, (r, c), self.res_m, self.graph_params.robot_radius_m)
        self._n_reach = int(self._reach.sum())
        self.belief = np.zeros(self.truth.shape, np.int8)
        self._esdf = ESDFCache(self.res_m)  # a new map: the first decision computes it all
        self._gains = GainCache()
        self._axis, self._boundaries = AxisCache(), BoundaryCache()
        self.scanned_from = np.zeros(self.truth.shape, bool)
        self.pos = start
        self.speed = 0.0
        self.heading = 0.0
        self.clock_s = 0.0
        self.odometer_m = 0.0
        self.decisions = 0
        self.trajectory = [start.copy()]
        self._route = None  # (goal xy, what is left of the polyline being driven to it)
        self._done_reward_given = False
        t0 = time.perf_counter()
        self._sense(self.pos)
        self.belief[r, c] = FREE
        self._rebuild()
        compute = time.perf_counter() - t0
        self.reward_scale_ok = reward_scale_ok(self.lam, self.r_f, self.gamma, self.max_decisions,
                                               self._step_cost_bound_m())
        if self.check_reward_scale and not self.reward_scale_ok:
            raise ValueError(
                f"reward scale: lam * R_c = {self.lam * self._step_cost_bound_m():.4g} is not below "
                f"gamma^T * R_f = {self.gamma ** self.max_decisions * self.r_f:.4g} (T = {self.max_decisions} "
                "decisions): completion would not dominate path cost (paper, eq. 1); raise r_f or gamma, "
                "or lower lam or max_decisions"
            )
        info = self._info(self._coverage(), 0.0, compute)
        info["duration_s"] = 0.0
        obs = self._obs()
        if self.teacher is not None:
            self.teacher.reset(self)
            info["teacher_action"] = int(self.teacher(self, obs))
        return obs, info

    def step(self, action):
        if self.graph is None:
            raise RuntimeError("call reset() before step()")
        try:
            a = int(action)
        except (TypeError, ValueError):
            raise ValueError(f"action must be a node index, got {action!r}") from None
        if not (0 <= a < self.max_nodes):
            raise ValueError(f"action {a} is out of range: valid node indices are 0..{self.max_nodes - 1}")
        if a >= self.graph.n or not self._mask[a]:
            valid = np.flatnonzero(self._mask).tolist()
            raise ValueError(
                f"action {a} is masked: it is not a valid node this decision "
                f"(valid: {valid[:20]}{' ...' if len(valid) > 20 else ''})"
            )
        period = None if self.decision_hz is None else 1.0 / float(self.decision_hz)
        clock_before = self.clock_s
        if a == self.graph.robot or self.graph.dist[a] < 1e-6:
            # staying put (or a goal where the robot stands): time passes for one
            # period, nothing is driven
            cost = 0.0
            self.speed = 0.0
            self._route = None
            self.clock_s += period or 0.0
            sense_s = 0.0
        else:
            path = self._route_to(a)
            d = drive(path, self.speed, self.heading, self.v_max, self.a_max, period, self.sense_every_m)
            self._keep_route(a, path, d)
            ts = time.perf_counter()
            for p in d.scans:
                self._sense(p)
            sense_s = time.perf_counter() - ts
            self.pos, self.speed, self.heading = d.pos, d.speed, d.heading
            self.clock_s += d.time_s
            self.odometer_m += d.distance_m
            self.trajectory.extend(d.trace[1:])
            cost = d.distance_m
        t1 = time.perf_counter()
        self.decisions += 1
        self._rebuild()
        compute = sense_s + (time.perf_counter() - t1)
        self.timings = dict(self.graph.timings, sensing=sense_s, decision=compute)
        coverage = self._coverage()
        completed = coverage >= self.coverage_goal
        terminated = bool(completed or self._no_viewpoints)
        truncated = bool(not terminated and self.decisions >= self.max_decisions)
        reward = -self.lam * cost
        if completed and not self._done_reward_given:
            reward += self.r_f
            self._done_reward_given = True
        info = self._info(coverage, cost, compute)
        info["duration_s"] = self.clock_s - clock_before  # this decision's simulated seconds
        obs = self._obs()
        if self.teacher is not None:
            info["teacher_action"] = int(self.teacher(self, obs))
        return obs, float(reward), terminated, truncated, info

    def _route_to(self, a: int) -> np.ndarray:
        """The polyline to drive to node ``a``: the graph's shortest path, or, when ``a`` is the goal the robot
        was already driving to and what is left of that route is shorter, the rest of the route. The graph is
        rebuilt at every decision and its path to the same goal can swap between two near-equal routes as the
        robot moves (a bridge built from one spot but not from the next), which sent the robot back and forth
        for ever; a robot keeps the shorter of the two. The kept route stays drivable: cells it crosses were
        FREE and FREE cells stay FREE."""
        return route_to(self.graph, a, self._route)

    def _keep_route(self, a: int, path: np.ndarray, d) -> None:
        if d.reached:
            self._route = None
            return
        cum = polyline_cum(path)
        k = min(max(int(np.searchsorted(cum, d.distance_m, side="right")) - 1, 0), len(path) - 2)
        self._route = (self.graph.pos[a].astype(np.float64), np.concatenate([d.pos[None], path[k + 1:]]))

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from .render import draw_frame

        return draw_frame(self.truth, self.belief, self.graph, np.asarray(self.trajectory), self.res_m)
