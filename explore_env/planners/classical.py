"""The classical exploration planners of Table I behind one interface.

In:  the (unwrapped) ``HetGraphExploreEnv`` after ``reset``/``step`` (its ``belief``,
     ``graph``, ``pos``, ``sensor_range_m``, ``res_m``) and the observation dict.
Out: the index of the graph node to drive to next: always a valid action (mask 1).

Every planner is a :class:`Planner`: ``reset(env)`` at the start of an episode, then
``planner(env, obs) -> int`` at every decision. They all run in the same env (same
sensor, motion model and decision frequency); only ``explore_env.planners.oracle`` sees the true map.

- ``nearest_frontier``: the classical frontier method: the reachable viewpoint with the
  shortest graph path (Yamauchi's nearest frontier, with viewpoints as the goals).
- ``fael``: FAEL-like. The viewpoints within a local horizon (graph path length) are
  ordered into a route that maximises ``sum_i gain_i * exp(-lam * cost_i)`` (``cost_i``
  the route length up to viewpoint ``i``), by greedy insertion then 2-opt and Or-opt
  moves; the first viewpoint of the route is the goal. When the horizon is empty the
  best global viewpoint by the same utility is the goal.
- ``tare``: TARE-like, dual resolution. Inside a local horizon, frontier points (the
  belief's frontier cells thinned to ``frontier_spacing_m``) are covered greedily by
  viewpoints (a viewpoint covers a frontier point within ``cover_range_m`` whose segment
  crosses only FREE cells); beyond it, each ``subspace_m`` square holding viewpoints is
  represented by its nearest one. The shortest open tour from the robot over all of these
  (graph path lengths; nearest neighbour, then 2-opt and Or-opt) gives the goal: its first
  leg. The previous goal is kept while a tour through it is nearly as short (hysteresis).

The learned policy is a planner too: ``explore_env.planners.policy.PolicyPlanner`` (the network lives in
``ppo_hetgraph``). ``explore_env.episode.run_episode`` runs any planner for one episode.

Replanning: every planner re-plans at every decision from the current belief and graph
(only TARE's hysteresis remembers the previous goal). Viewpoints closer than
``min_goal_m`` to the robot are not offered as goals unless nothing else is left
(``Planner.candidates``).
"""

from __future__ import annotations

import numpy as np

from ..graph.boundaries import frontier_cells, thin_cells
from ..world.grid import cells_nearest
from ..world.maps import UNKNOWN
from .tours import coverage_pairs, greedy_set_cover, pairwise_path_lengths, route_discounted, tour_2opt, tour_length

METHODS = ("nearest_frontier", "fael", "tare")
LABELS = {"nearest_frontier": "Nearest frontier", "fael": "FAEL-like", "tare": "TARE-like", "oracle": "Oracle",
          "teacher": "Teacher (true map)", "oracle_replan": "Oracle replanned (true map)",
          "fael_rollout": "FAEL-like with rollouts (true map)"}


# --------------------------------------------------------------------------- planners

class Planner:
    """Base: ``reset(env)`` at an episode's start, ``planner(env, obs) -> node`` each decision.

    ``name`` keys results; ``label`` is the table's row name; ``env_kwargs`` are env
    constructor arguments the planner needs (the learned policy's graph settings).
    Subclasses implement ``choose(env, obs, cand)`` over the candidate viewpoints.

    Loop breaking: env and planner are deterministic, so a decision taken from the same
    robot position, with the same belief and the same previous goal as an earlier one, starts
    a loop that repeats forever (two goals swapping at each decision, the robot dancing on the
    spot). When that state recurs, the goal chosen there is kept until it is reached or is no
    longer a candidate. An episode without such a loop is untouched. ``loop_tol_m`` (0: to the
    bit) counts a state as recurring when position and previous goal are within that many metres
    of an earlier one's: a cycle can creep (issue 33 found one moving 0.16 mm a turn), and a real
    robot's pose never repeats exactly.
    """

    name = "planner"
    label = "Planner"
    env_kwargs: dict = {}

    def __init__(self, min_goal_m: float = 0.5, match_m: float = 1.0, loop_tol_m: float = 0.0):
        if not float(loop_tol_m) >= 0.0:
            raise ValueError(f"loop_tol_m must be 0 or more metres, got {loop_tol_m!r}")
        self.min_goal_m = float(min_goal_m)
        self.match_m = float(match_m)
        self.loop_tol_m = float(loop_tol_m)
        self._forget_states()
        self._goal_xy: np.ndarray | None = None
        self._commit_xy: np.ndarray | None = None
        self.loops_broken = 0

    def reset(self, env) -> None:
        self._forget_states()
        self._goal_xy = self._commit_xy = None
        self.loops_broken = 0

    def candidates(self, env, obs) -> np.ndarray:
        """Valid viewpoints, less those within ``min_goal_m`` of the robot (unless that
        leaves none). Empty when only staying put is valid."""
        g = env.graph
        m = np.asarray(obs["action_mask"][: g.n]).astype(bool)
        m[g.robot] = False
        c = np.flatnonzero(m)
        far = c[g.dist[c] >= self.min_goal_m]
        return far if len(far) else c

    def __call__(self, env, obs) -> int:
        c = self.candidates(env, obs)
        if len(c) == 0:
            return int(np.flatnonzero(obs["action_mask"])[0])
        g = env.graph
        if self._commit_xy is not None:  # a loop was broken: drive to its goal while it stands
            d = np.linalg.norm(g.pos[c] - self._commit_xy, axis=1)
            k = int(np.argmin(d))
            if d[k] <= self.match_m:
                return self._remember(g, int(c[k]))
            self._commit_xy = None
        known = int(np.count_nonzero(env.belief != UNKNOWN))
        if known != self._known:  # new information: no earlier state can recur
            self._forget_states(known)
        goal = int(self.choose(env, obs, c))
        if self._recurs(np.asarray(env.pos, np.float64)):
            self._commit_xy = g.pos[goal].astype(np.float64)
            self.loops_broken += 1
        return self._remember(g, goal)

    def _recurs(self, pos: np.ndarray) -> bool:
        """Whether this state (position, previous goal; the belief is unchanged since ``_states`` was cleared) was
        seen before, and remember it. With ``loop_tol_m`` 0, to the bit; else within that many metres in position
        and in the previous goal, so that a cycle that creeps (a fraction of a millimetre a turn, or a real robot's
        pose) is seen too."""
        tol = getattr(self, "loop_tol_m", 0.0)  # planners pickled before the tolerance existed: exact
        if tol == 0.0:
            prev = b"" if self._goal_xy is None else self._goal_xy.tobytes()
            key = (pos.tobytes(), prev)
            seen = key in self._states
            self._states.add(key)
            return seen
        near = self.__dict__.setdefault("_near", [])  # (planners pickled before the tolerance existed)
        prev = np.full(2, np.nan) if self._goal_xy is None else self._goal_xy
        seen = False
        if near:
            s = np.asarray(near)  # (k, 4): position, previous goal (NaN: none)
            same_prev = np.isnan(s[:, 2]) if np.isnan(prev[0]) else np.all(np.abs(s[:, 2:] - prev) <= tol, axis=1)
            seen = bool(np.any(same_prev & np.all(np.abs(s[:, :2] - pos) <= tol, axis=1)))
        near.append(np.concatenate([pos, prev]))
        return seen

    def shift(self, dxy) -> None:
        """The map frame moved by ``dxy`` metres (explore_env.robot.online's canvas grew): every remembered goal moves
        with it; remembered states (keyed by exact positions) are forgotten."""
        dxy = np.asarray(dxy, np.float64)
        for name in ("_goal_xy", "_commit_xy"):
            if getattr(self, name, None) is not None:
                setattr(self, name, getattr(self, name) + dxy)
        self._forget_states()

    def _forget_states(self, known: int = -1) -> None:
        """Forget every remembered state (exact keys and tolerance rows); ``known``: the belief's count they hold for."""
        self._states: set = set()
        self._near: list = []
        self._known = known

    def _remember(self, g, goal: int) -> int:
        self._goal_xy = g.pos[goal].astype(np.float64)
        return goal

    def choose(self, env, obs, cand: np.ndarray) -> int:
        raise NotImplementedError


class NearestFrontier(Planner):
    """The classical frontier method: the candidate viewpoint with the shortest graph path."""

    name = "nearest_frontier"
    label = LABELS[name]

    def choose(self, env, obs, cand):
        g = env.graph
        return cand[np.lexsort((cand, g.dist[cand]))[0]]


class FAEL(Planner):
    """FAEL-like: a gain-discounted route over the viewpoints within a local horizon.

    lam: discount per metre of route (utility ``gain * exp(-lam * cost)``).
    local_radius_m: the horizon, as graph path length from the robot.
    max_local: at most this many local viewpoints (highest utility first) enter the route.
    route: False drops the route: the goal is the candidate of highest utility (a diagnostic of how much the
        route adds; ``benchmarks/agreement.py``).
    """

    name = "fael"
    label = LABELS[name]

    def __init__(self, lam: float = 0.15, local_radius_m: float = 15.0, max_local: int = 12, route: bool = True,
                 **kw):
        super().__init__(**kw)
        self.lam, self.local_radius_m, self.max_local = float(lam), float(local_radius_m), int(max_local)
        self.route = bool(route)
        self.last_route: np.ndarray = np.zeros(0, np.int64)

    def utility(self, g, nodes) -> np.ndarray:
        """Each node's ``gain * exp(-lam * path)`` from the robot (``explore_env.decision.fael_hint`` shows it)."""
        return g.attr[nodes, 1] * np.exp(-self.lam * g.dist[nodes])

    def choose(self, env, obs, cand):
        g = env.graph
        gain = g.attr[:, 1]
        util = self.utility(g, cand)
        local = cand[g.dist[cand] <= self.local_radius_m]
        if len(local) == 0 or not self.route:  # nothing near (or no route): the best viewpoint by the same utility
            self.last_route = np.zeros(0, np.int64)
            return cand[np.lexsort((cand, -util))[0]]
        lu = self.utility(g, local)
        local = local[np.lexsort((local, -lu))[: self.max_local]]
        nodes = np.concatenate([[g.robot], local])
        D = pairwise_path_lengths(g, nodes)
        gv = gain[nodes].copy()
        gv[0] = 0.0
        order, _ = route_discounted(D, gv, self.lam)
        self.last_route = nodes[order]
        return nodes[order[1]]


class TARE(Planner):
    """TARE-like: dual resolution. Inside a local horizon, a greedy set cover of the
    frontier by viewpoints; beyond it, one viewpoint per ``subspace_m`` square that holds
    any (the nearest by path); then the shortest open tour over both; the first leg is
    taken.

    frontier_spacing_m: frontier cells are thinned to one point per block of this side.
    cover_range_m: a viewpoint covers frontier points up to this far (in line of sight).
    local_radius_m: the local horizon, as graph path length from the robot.
    min_new_cells: a viewpoint joins the cover only if it covers at least this many
        uncovered frontier cells (TARE's minimum of newly covered points per viewpoint).
    subspace_m: side of the global subspaces (squares of the map).
    commit_ratio, commit_m: the previous goal (matched within ``match_m``) is kept while
    a tour through it first is at most this much longer than the best tour (replanning
    at 2 Hz otherwise flips between near-equal tours and the robot dithers in place).
    """

    name = "tare"
    label = LABELS[name]

    def __init__(self, frontier_spacing_m: float = 1.0, cover_range_m: float = 15.0, local_radius_m: float = 20.0,
                 min_new_cells: float = 5.0, subspace_m: float = 15.0, commit_ratio: float = 0.1,
                 commit_m: float = 2.0, match_m: float = 1.0, **kw):
        super().__init__(**kw)
        self.frontier_spacing_m = float(frontier_spacing_m)
        self.cover_range_m = float(cover_range_m)
        self.local_radius_m = float(local_radius_m)
        self.min_new_cells = float(min_new_cells)
        self.subspace_m = float(subspace_m)
        self.commit_ratio, self.commit_m, self.match_m = float(commit_ratio), float(commit_m), float(match_m)
        self.last_tour: np.ndarray = np.zeros(0, np.int64)
        self._goal_xy: np.ndarray | None = None

    def reset(self, env) -> None:
        super().reset(env)
        self._goal_xy = None
        self.last_tour = np.zeros(0, np.int64)

    def stops(self, env, cand: np.ndarray) -> np.ndarray:
        """The tour's stops: the local cover, then one viewpoint per global subspace."""
        g, res = env.graph, env.res_m
        d = g.dist[cand]
        local, far = cand[d <= self.local_radius_m], cand[d > self.local_radius_m]
        out = []
        if len(local):
            fc, fw = thin_cells(frontier_cells(env.belief), max(1, cells_nearest(self.frontier_spacing_m, res)))
            if len(fc):
                vc = np.stack([g.pos[local, 1] / res, g.pos[local, 0] / res], 1).astype(np.int64)
                cover = coverage_pairs(env.belief, vc, fc, self.cover_range_m / res)
                out += [int(local[k]) for k in greedy_set_cover(cover, fw, tie=g.dist[local],
                                                                        min_gain=self.min_new_cells)]
        if len(far):
            key = np.floor(g.pos[far] / self.subspace_m).astype(np.int64)
            order = np.lexsort((far, g.dist[far], key[:, 1], key[:, 0]))
            k2 = key[order]
            first = np.ones(len(order), bool)
            first[1:] = np.any(k2[1:] != k2[:-1], axis=1)
            out += [int(v) for v in far[order[first]]]
        return np.asarray(out, np.int64)

    def choose(self, env, obs, cand):
        g = env.graph
        stops = self.stops(env, cand)
        prev = -1
        if self._goal_xy is not None:
            dp = np.linalg.norm(g.pos[cand] - self._goal_xy, axis=1)
            if dp.min() <= self.match_m:
                prev = int(cand[np.argmin(dp)])
                if prev not in stops:
                    stops = np.append(stops, prev)
        if len(stops) == 0:  # nothing coverable in sight: fall back on the nearest viewpoint
            goal = int(cand[np.lexsort((cand, g.dist[cand]))[0]])
            self.last_tour = np.array([g.robot, goal])
            self._goal_xy = g.pos[goal].copy()
            return goal
        nodes = np.concatenate([[g.robot], stops])
        D = pairwise_path_lengths(g, nodes)
        order = tour_2opt(D)
        if prev >= 0 and nodes[order[1]] != prev:
            j = int(np.flatnonzero(nodes == prev)[0])
            sub = np.concatenate([[j], np.setdiff1d(np.arange(1, len(nodes)), [j])])
            Ds = D[np.ix_(sub, sub)]
            o2 = tour_2opt(Ds)
            if D[0, j] + tour_length(Ds, o2) <= tour_length(D, order) * (1 + self.commit_ratio) + self.commit_m:
                order = np.concatenate([[0], sub[o2]])
        self.last_tour = nodes[order]
        goal = int(nodes[order[1]])
        self._goal_xy = g.pos[goal].copy()
        return goal


def make_planner(name: str, **kw) -> Planner:
    """A classical planner by name: "nearest_frontier", "fael" or "tare" (keyword arguments go
    to its constructor). The learned policy is ``explore_env.planners.policy.PolicyPlanner(checkpoint)``."""
    if name == "nearest_frontier":
        return NearestFrontier(**kw)
    if name == "fael":
        return FAEL(**kw)
    if name == "tare":
        return TARE(**kw)
    raise ValueError(f"unknown planner {name!r}; choose from {', '.join(METHODS)}")
