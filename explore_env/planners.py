"""Exploration planners of Table I behind one interface, and the oracle reference.

In:  the (unwrapped) ``HetGraphExploreEnv`` after ``reset``/``step`` (its ``belief``,
     ``graph``, ``pos``, ``sensor_range_m``, ``res_m``) and the observation dict.
Out: the index of the graph node to drive to next: always a valid action (mask 1).

Every planner is a :class:`Planner`: ``reset(env)`` at the start of an episode, then
``planner(env, obs) -> int`` at every decision. They all run in the same env (same
sensor, motion model and decision frequency); only ``oracle_tour`` sees the true map.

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
- ``policy``: a trained network from a ``ppo_hetgraph.py`` checkpoint (imported lazily).

Replanning: every planner re-plans at every decision from the current belief and graph
(only TARE's hysteresis remembers the previous goal). Viewpoints closer than
``min_goal_m`` to the robot are not offered as goals unless nothing else is left
(``Planner.candidates``).

Tours (``tour_2opt`` and ``route_discounted``) are our own 2-opt + Or-opt local search in
numba rather than OR-tools: tours have at most a few dozen stops, so a local search
converges in well under a millisecond, is deterministic (OR-tools' guided local search is
bounded by wall time, so its answer depends on the machine's load), and needs no extra
dependency.

``oracle_tour``: with the true map known in advance, a greedy, cost-aware set cover of
the reachable free cells by a lattice of candidate viewpoints (what a scan from each, and
scans along the tour's legs, see on the true map) until the coverage goal is met, the
shortest open tour from the start over the chosen ones on geodesic distances, driven and
cut where the goal is reached: the reference row (a short tour, not a proven optimum).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import ndimage as ndi
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from .boundaries import frontier_cells, thin_cells
from .lidar import scan, segment_is_free
from .maps import FREE, UNKNOWN
from .reach import string_pull, true_reach

METHODS = ("nearest_frontier", "fael", "tare", "policy")
LABELS = {"nearest_frontier": "Nearest frontier", "fael": "FAEL-like", "tare": "TARE-like", "oracle": "Oracle"}


# --------------------------------------------------------------------------- tours

@njit(cache=True)
def _open_length(D, order):
    s = 0.0
    for k in range(1, order.size):
        s += D[order[k - 1], order[k]]
    return s


@njit(cache=True)
def _two_opt_open(D, order):
    """2-opt on an open path with order[0] fixed. In place; True if it improved."""
    n = order.size
    improved = False
    again = True
    while again:
        again = False
        for i in range(1, n - 1):
            a, b = order[i - 1], order[i]
            for j in range(i + 1, n):
                c = order[j]
                delta = D[a, c] - D[a, b]
                if j + 1 < n:
                    d = order[j + 1]
                    delta += D[b, d] - D[c, d]
                if delta < -1e-9:
                    order[i:j + 1] = order[i:j + 1][::-1].copy()
                    again = improved = True
                    b = order[i]
    return improved


@njit(cache=True)
def _or_opt_open(D, order):
    """Or-opt on an open path with order[0] fixed: move a run of 1-3 stops (either way
    round) to another place. In place; True if it improved."""
    n = order.size
    improved = False
    again = True
    while again:
        again = False
        for seg in range(1, 4):
            for i in range(1, n - seg + 1):
                j = i + seg - 1  # the run is order[i..j]
                p, s0, s1 = order[i - 1], order[i], order[j]
                # removal gain
                if j + 1 < n:
                    q = order[j + 1]
                    rem = D[p, s0] + D[s1, q] - D[p, q]
                else:
                    rem = D[p, s0]
                best, bk, brev = 1e-9, -1, False  # the saving of the best move found
                for k in range(0, n):  # insert between order[k] and order[k+1] (or at the end)
                    if k >= i - 1 and k <= j:
                        continue
                    u = order[k]
                    if k + 1 < n:
                        v = order[k + 1]
                        fwd = D[u, s0] + D[s1, v] - D[u, v]
                        rev = D[u, s1] + D[s0, v] - D[u, v]
                    else:
                        fwd = D[u, s0]
                        rev = D[u, s1]
                    if rem - fwd > best:
                        best, bk, brev = rem - fwd, k, False
                    if rem - rev > best:
                        best, bk, brev = rem - rev, k, True
                if bk >= 0:
                    run = order[i:j + 1].copy()
                    if brev:
                        run = run[::-1].copy()
                    rest = np.concatenate((order[:i], order[j + 1:]))
                    kk = bk if bk < i else bk - seg  # position of order[bk] in rest
                    order[:] = np.concatenate((rest[:kk + 1], run, rest[kk + 1:]))
                    again = improved = True
                    break
            if again:
                break
    return improved


@njit(cache=True)
def _nearest_neighbour(D):
    n = D.shape[0]
    order = np.zeros(n, np.int64)
    used = np.zeros(n, np.bool_)
    used[0] = True
    for k in range(1, n):
        prev = order[k - 1]
        best, bj = np.inf, -1
        for j in range(n):
            if not used[j] and (bj < 0 or D[prev, j] < best):
                best, bj = D[prev, j], j
        order[k] = bj
        used[bj] = True
    return order


def tour_2opt(D: np.ndarray) -> np.ndarray:
    """Short open tour from stop 0 over all stops of the symmetric distance matrix ``D``
    (K, K): nearest neighbour, then 2-opt and Or-opt until neither improves. (K,) order."""
    D = np.ascontiguousarray(D, np.float64)
    if len(D) <= 2:
        return np.arange(len(D))
    order = _nearest_neighbour(D)
    for _ in range(100):
        a = _two_opt_open(D, order)
        b = _or_opt_open(D, order)
        if not (a or b):
            break
    return order


def tour_length(D: np.ndarray, order: np.ndarray) -> float:
    return float(_open_length(np.ascontiguousarray(D, np.float64), np.asarray(order, np.int64)))


@njit(cache=True)
def _discounted(D, gain, lam, order):
    """sum_k gain[o_k] * exp(-lam * C_k) along the open route order (order[0] the start)."""
    c = 0.0
    v = 0.0
    for k in range(1, order.size):
        c += D[order[k - 1], order[k]]
        v += gain[order[k]] * math.exp(-lam * c)
    return v


@njit(cache=True)
def _improve_discounted(D, gain, lam, order):
    """2-opt reversals and Or-opt moves (runs of 1-3) accepted when they raise the
    discounted value; first improvement, until none does. In place."""
    n = order.size
    best = _discounted(D, gain, lam, order)
    for _ in range(200):
        found = False
        for i in range(1, n - 1):
            for j in range(i + 1, n):
                cand = order.copy()
                cand[i:j + 1] = order[i:j + 1][::-1]
                v = _discounted(D, gain, lam, cand)
                if v > best * (1 + 1e-12) + 1e-12:
                    order[:] = cand
                    best = v
                    found = True
        for seg in range(1, 4):
            for i in range(1, n - seg + 1):
                run = order[i:i + seg].copy()
                rest = np.concatenate((order[:i], order[i + seg:]))
                for k in range(1, rest.size + 1):
                    if k == i:
                        continue
                    for rv in range(2):
                        r = run[::-1].copy() if rv else run
                        cand = np.concatenate((rest[:k], r, rest[k:]))
                        v = _discounted(D, gain, lam, cand)
                        if v > best * (1 + 1e-12) + 1e-12:
                            order[:] = cand
                            best = v
                            found = True
                            break
                    if found:
                        break
                if found:
                    break
            if found:
                break
        if not found:
            break
    return best


def route_discounted(D: np.ndarray, gain: np.ndarray, lam: float) -> tuple[np.ndarray, float]:
    """Open route from stop 0 over every stop of ``D`` (K, K) maximising
    ``sum gain_i * exp(-lam * cost_i)`` (``gain[0]`` is ignored): greedy construction by
    that utility, then 2-opt and Or-opt. Returns (order (K,), value)."""
    D = np.ascontiguousarray(D, np.float64)
    gain = np.ascontiguousarray(gain, np.float64)
    n = len(D)
    order = [0]
    left = set(range(1, n))
    c = 0.0
    while left:
        prev = order[-1]
        j = max(sorted(left), key=lambda q: gain[q] * math.exp(-lam * (c + D[prev, q])))
        c += D[prev, j]
        order.append(j)
        left.remove(j)
    order = np.asarray(order, np.int64)
    if n <= 2:
        return order, float(_discounted(D, gain, lam, order))
    return order, float(_improve_discounted(D, gain, float(lam), order))


# --------------------------------------------------------------------------- helpers

def graph_csr(g) -> csr_matrix:
    """The graph's undirected edges as a symmetric sparse matrix of their lengths (m):
    straight edges their Euclidean length, bridges the length of their polyline."""
    e = g.edges
    n = g.n
    if len(e) == 0:
        return csr_matrix((n, n))
    w = np.maximum(np.asarray(g.weights, np.float64), 1e-9)
    rows, cols = np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])
    return csr_matrix((np.concatenate([w, w]), (rows, cols)), shape=(n, n))


def pairwise_path_lengths(g, nodes: np.ndarray) -> np.ndarray:
    """(K, K) graph path lengths (m) between ``nodes``: one Dijkstra per node of the set
    (scipy), inf where apart."""
    nodes = np.asarray(nodes, np.int64)
    D = dijkstra(graph_csr(g), directed=False, indices=nodes)[:, nodes]
    return np.minimum(D, D.T)


@njit(cache=True)
def _coverage_pairs(belief, vp, fp, range_cells):
    """(V, F) bool: frontier point f is within range of viewpoint v and the segment
    between the cell centres crosses only FREE cells."""
    V, F = vp.shape[0], fp.shape[0]
    out = np.zeros((V, F), np.bool_)
    r2 = range_cells * range_cells
    for a in range(V):
        y0, x0 = vp[a, 0] + 0.5, vp[a, 1] + 0.5
        for b in range(F):
            y1, x1 = fp[b, 0] + 0.5, fp[b, 1] + 0.5
            if (x1 - x0) ** 2 + (y1 - y0) ** 2 > r2:
                continue
            out[a, b] = segment_is_free(belief, x0, y0, x1, y1)
    return out


def greedy_set_cover(cover: np.ndarray, weight: np.ndarray, tie: np.ndarray | None = None,
                     goal: float = 1.0, min_gain: float = 0.0) -> list[int]:
    """Greedy weighted set cover: rows of ``cover`` (V, F) bool are sets, columns elements
    of ``weight`` (F,). Picks the row covering the most uncovered weight (ties: smallest
    ``tie``, then lowest index) until ``goal`` of the coverable weight is covered or no
    row adds more than ``min_gain``."""
    V = cover.shape[0]
    if V == 0:
        return []
    tie = np.zeros(V) if tie is None else np.asarray(tie, np.float64)
    w = np.asarray(weight, np.float64)
    coverable = w[cover.any(0)].sum()
    left = np.ones(cover.shape[1], bool)
    chosen: list[int] = []
    done = 0.0
    while done < goal * coverable - 1e-9:
        gains = cover[:, left] @ w[left]
        gbest = gains.max()
        if gbest <= max(min_gain, 0.0):
            break
        cands = np.flatnonzero(gains >= gbest - 1e-9)
        k = int(cands[np.lexsort((cands, tie[cands]))[0]])
        chosen.append(k)
        done += gbest
        left &= ~cover[k]
    return chosen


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
    longer a candidate. An episode without such a loop is untouched.
    """

    name = "planner"
    label = "Planner"
    env_kwargs: dict = {}

    def __init__(self, min_goal_m: float = 0.5, match_m: float = 1.0):
        self.min_goal_m = float(min_goal_m)
        self.match_m = float(match_m)
        self._states: set = set()
        self._known = -1
        self._goal_xy: np.ndarray | None = None
        self._commit_xy: np.ndarray | None = None
        self.loops_broken = 0

    def reset(self, env) -> None:
        self._states, self._known = set(), -1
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
            self._states.clear()
            self._known = known
        prev = b"" if self._goal_xy is None else self._goal_xy.tobytes()
        key = (np.asarray(env.pos, np.float64).tobytes(), prev)
        goal = int(self.choose(env, obs, c))
        if key in self._states:
            self._commit_xy = g.pos[goal].astype(np.float64)
            self.loops_broken += 1
        self._states.add(key)
        return self._remember(g, goal)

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

    def choose(self, env, obs, cand):
        g = env.graph
        gain = g.attr[:, 1]
        util = gain[cand] * np.exp(-self.lam * g.dist[cand])
        local = cand[g.dist[cand] <= self.local_radius_m]
        if len(local) == 0 or not self.route:  # nothing near (or no route): the best viewpoint by the same utility
            self.last_route = np.zeros(0, np.int64)
            return cand[np.lexsort((cand, -util))[0]]
        lu = gain[local] * np.exp(-self.lam * g.dist[local])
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
            fc, fw = thin_cells(frontier_cells(env.belief), max(1, int(round(self.frontier_spacing_m / res))))
            if len(fc):
                vc = np.stack([g.pos[local, 1] / res, g.pos[local, 0] / res], 1).astype(np.int64)
                cover = _coverage_pairs(env.belief, vc, fc, self.cover_range_m / res)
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


class Policy(Planner):
    """A trained policy from a ``ppo_hetgraph.py`` checkpoint (greedy actions).

    The env must be built with the checkpoint's graph settings: see ``env_kwargs`` (graph
    kind and action mask; not ``max_nodes``: the network is size-agnostic, so the policy
    runs on the same graph size as every other planner; ``trained_max_nodes`` is the
    checkpoint's). The
    label is "Proposed" for the hybrid encoder, "DRLE-like" for MHA-only, "GCN-only" else.
    """

    name = "policy"

    def __init__(self, checkpoint: str, device: str = "cpu"):
        super().__init__()
        import os
        import sys

        try:
            import ppo_hetgraph
        except ImportError:  # the script lives at the repository root, beside this package
            sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
            import ppo_hetgraph
        self.agent, self.args = ppo_hetgraph.load_policy(checkpoint, device=device)
        enc = getattr(self.args, "encoder", "hybrid")
        self.label = {"hybrid": "Proposed", "mha": "DRLE-like", "gcn": "GCN-only"}.get(enc, f"policy ({enc})")
        self.env_kwargs = {k: getattr(self.args, k) for k in ("graph", "action_mask") if hasattr(self.args, k)}
        self.trained_max_nodes = int(self.args.max_nodes)
        self.checkpoint = checkpoint

    def __call__(self, env, obs) -> int:
        return int(self.agent.act(obs, greedy=True))


def make_planner(name: str, checkpoint: str | None = None, **kw) -> Planner:
    """A planner by name: "nearest_frontier", "fael", "tare", or "policy" (needs ``checkpoint``)."""
    if name == "nearest_frontier":
        return NearestFrontier(**kw)
    if name == "fael":
        return FAEL(**kw)
    if name == "tare":
        return TARE(**kw)
    if name == "policy":
        if checkpoint is None:
            raise ValueError("the policy planner needs a checkpoint")
        return Policy(checkpoint, **kw)
    raise ValueError(f"unknown planner {name!r}; choose from {', '.join(METHODS)}")


COVERAGE_LEVELS = tuple(round(0.05 * k, 2) for k in range(1, 20))  # 5 %, 10 %, ... 95 %


def run_episode(env, planner: Planner, seed: int, keep_trajectory: bool = False) -> dict:
    """One episode from ``env.reset(seed=seed)`` to its end. Returns the Table I record:
    ``completed``, ``coverage``, ``exploration_time_s``, ``distance_m``, ``decisions``,
    ``runtime_s`` (mean wall-clock seconds per decision: the env's sensing and graph
    update, ``env.last_compute_s``, plus the planner's own time), ``plan_time_s``
    and ``graph_time_s`` (its two parts), ``start_xy``, ``map``; ``distance_at_coverage``
    (the distance driven when coverage first reached 5 %, 10 %, ... 95 %; None for a level
    never reached), ``goal_switches`` (decisions whose goal lies more than 1 m from the
    previous decision's goal while that goal was still more than 1 m away: a change of
    mind, not an arrival); and ``trajectory`` (M, 2) when asked. Raises ``ValueError`` if
    the planner picks a masked action."""
    obs, info = env.reset(seed=seed)
    u = env.unwrapped
    start = [float(v) for v in u.pos]
    planner.reset(u)
    plan_s = graph_s = 0.0
    n = switches = 0
    reached = [0.0 if info["coverage"] >= level - 1e-9 else None for level in COVERAGE_LEVELS]  # seen at the start
    goal = None
    done = False
    while not done:
        t0 = time.perf_counter()
        a = planner(u, obs)
        plan_s += time.perf_counter() - t0
        if not (0 <= a < len(obs["action_mask"]) and obs["action_mask"][a]):
            raise ValueError(f"{planner.name} picked the masked action {a} at decision {n}")
        new_goal = np.array(u.graph.pos[a], np.float64)
        if goal is not None and np.hypot(*(new_goal - goal)) > 1.0 and np.hypot(*(np.asarray(u.pos) - goal)) > 1.0:
            switches += 1
        goal = new_goal
        obs, _, term, trunc, info = env.step(a)
        graph_s += u.last_compute_s
        for q, level in enumerate(COVERAGE_LEVELS):
            if reached[q] is None and info["coverage"] >= level - 1e-9:
                reached[q] = float(info["distance_m"])
        n += 1
        done = term or trunc
    rec = {
        "completed": bool(info["completed"]),
        "coverage": float(info["coverage"]),
        "exploration_time_s": float(info["exploration_time_s"]),
        "distance_m": float(info["distance_m"]),
        "decisions": int(info["decisions"]),
        "truncated": bool(trunc and not term),
        "runtime_s": (plan_s + graph_s) / max(n, 1),
        "plan_time_s": plan_s / max(n, 1),
        "graph_time_s": graph_s / max(n, 1),
        "start_xy": start,
        "map": u.gm.name,
        "distance_at_coverage": reached,
        "goal_switches": switches,
    }
    if keep_trajectory:
        rec["trajectory"] = np.asarray(u.trajectory, np.float64)
    return rec


# --------------------------------------------------------------------------- oracle

@dataclass
class OracleTour:
    """The oracle's reference: chosen viewpoints (in tour order, start first), the tour
    polyline (M, 2) and its length (m), the coverage reached, its compute time (s)."""

    stops_xy: np.ndarray
    path_xy: np.ndarray
    length_m: float
    coverage: float
    n_candidates: int
    time_s: float


def _along(path_xy: np.ndarray, every_m: float) -> np.ndarray:
    """Points every ``every_m`` along a polyline (M, 2), and its end (the env's scan spots)."""
    seg = np.linalg.norm(np.diff(path_xy, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= 0:
        return path_xy[:1]
    s = np.append(np.arange(every_m, cum[-1], every_m), cum[-1])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    f = np.where(seg[k] > 0, (s - cum[k]) / np.maximum(seg[k], 1e-12), 0.0)
    return path_xy[k] + f[:, None] * (path_xy[k + 1] - path_xy[k])


class _TrueMap:
    """The oracle's view of the true map: reachable cells, an 8-connected grid graph
    (no corner cutting), scans as bit sets over the reachable cells."""

    def __init__(self, truth: np.ndarray, start_xy, res_m: float, range_m: float, radius_m: float = 0.25):
        self.truth = np.ascontiguousarray(truth, bool)
        self.res_m, self.range_m = float(res_m), float(range_m)
        self.start_rc = (int(start_xy[1] // res_m), int(start_xy[0] // res_m))
        # coverage over what the env counts (the space a robot of the radius reaches);
        # motion over the free cells connected to the start, as the env's robot, whose
        # edges need FREE cells only, may drive
        self.reach = true_reach(self.truth, self.start_rc, res_m, radius_m)
        labels, _ = ndi.label(~self.truth)
        self.move = labels == labels[self.start_rc]
        self.flat = np.flatnonzero(self.reach.ravel())
        self.n_reach = len(self.flat)
        self.known = np.where(self.truth, 2, FREE).astype(np.int8)
        self.scratch = np.zeros(self.truth.shape, np.int8)
        h, w = self.reach.shape
        self.index = np.full((h, w), -1, np.int64)
        self.cells = np.argwhere(self.move)
        self.index[self.move] = np.arange(len(self.cells))
        rows, cols, wts = [], [], []
        for dr, dc, cost in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2)), (1, -1, math.sqrt(2))):
            c_lo, c_hi = max(0, -dc), w - max(0, dc)
            ok = self.move[: h - dr, c_lo:c_hi] & self.move[dr:, c_lo + dc:c_hi + dc]
            if dr and dc:
                ok &= self.move[: h - dr, c_lo + dc:c_hi + dc] & self.move[dr:, c_lo:c_hi]
            r, c = np.nonzero(ok)
            c = c + c_lo
            rows.append(self.index[r, c])
            cols.append(self.index[r + dr, c + dc])
            wts.append(np.full(len(r), cost * res_m))
        n = len(self.cells)
        ij = (np.concatenate(rows), np.concatenate(cols))
        self.grid = coo_matrix((np.concatenate(wts), ij), shape=(n, n)).tocsr()

    def xy(self, rc) -> np.ndarray:
        rc = np.asarray(rc, np.float64)
        return np.stack([(rc[..., 1] + 0.5) * self.res_m, (rc[..., 0] + 0.5) * self.res_m], -1)

    def seen(self, points_xy) -> np.ndarray:
        """Bits (packed) of the reachable cells scans from ``points_xy`` (P, 2) see."""
        self.scratch[:] = UNKNOWN
        for p in points_xy:
            scan(self.truth, self.scratch, p, self.range_m, self.res_m)
        return np.packbits(self.scratch.ravel()[self.flat] != UNKNOWN)

    def count(self, bits: np.ndarray) -> int:
        return int(np.bitwise_count(bits).sum())

    def leg(self, pred_row: np.ndarray, a: int, b: int) -> np.ndarray:
        """The shortest path from grid node ``a`` to ``b`` (xy, shortcut by line of sight),
        ``pred_row`` the predecessors of a Dijkstra from ``a``."""
        seq = [b]
        while seq[-1] != a:
            seq.append(int(pred_row[seq[-1]]))
        cells = self.cells[np.asarray(seq[::-1])]
        pts = np.ascontiguousarray(cells[:, ::-1] + 0.5, np.float64)  # (x, y) cell units
        return string_pull(self.known, pts) * self.res_m


def oracle_tour(truth: np.ndarray, start_xy, res_m: float, sensor_range_m: float, coverage_goal: float = 0.95,
                spacing_m: float = 2.0, min_clearance_m: float = 0.4, sense_every_m: float = 0.5,
                cost_offset_m: float = 2.0) -> OracleTour:
    """The oracle reference (see module docstring) on the true map ``truth`` (H, W) bool.

    Candidates: a ``spacing_m`` lattice of reachable free cells with clearance at least
    ``min_clearance_m``; each one's set is what a full scan from it sees on the true map.
    Coverage is counted, as in the env, over the free cells a robot of radius 0.25 m covers
    (``reach.true_reach``); the tour runs over the free cells connected to the start, as the
    env's robot may (its edges need FREE cells only).
    The cover is greedy by cost: each round inserts, at its cheapest place in the tour so
    far, the candidate with the most newly seen cells per metre of that insertion (plus
    ``cost_offset_m``, so a near stop must also see something); what is seen counts the
    scans at the stops and those every ``sense_every_m`` along the tour's legs (the env's
    robot scans on the move), until ``coverage_goal`` is met. Stops the goal does not need
    are then pruned, the order polished by 2-opt and Or-opt, and the tour driven (scans
    every ``sense_every_m``) and cut where the coverage goal is reached.
    """
    t0 = time.perf_counter()
    tm = _TrueMap(truth, start_xy, res_m, sensor_range_m)
    start_xy = np.asarray(start_xy, np.float64)
    need = int(math.ceil(coverage_goal * tm.n_reach))
    edt = ndi.distance_transform_edt(np.pad(~tm.truth, 1, constant_values=False))[1:-1, 1:-1]
    clear = np.where(edt > 0, (edt - 0.5) * res_m, 0.0)
    step = max(1, int(round(spacing_m / res_m)))
    lattice = np.zeros_like(tm.reach)
    lattice[step // 2::step, step // 2::step] = True
    cand = np.argwhere(lattice & tm.move & (clear >= min_clearance_m))
    start_bits = tm.seen([start_xy])
    vis = np.stack([tm.seen(tm.xy(rc)[None]) for rc in cand]) if len(cand) else np.zeros((0, len(start_bits)), np.uint8)
    node = {-1: int(tm.index[tm.start_rc])}  # tour stop -> grid node; -1 is the start
    node.update({k: int(tm.index[r, c]) for k, (r, c) in enumerate(cand)})
    cand_nodes = np.array([node[k] for k in range(len(cand))], np.int64)
    dist, pred = {}, {}

    def settle(k: int) -> None:  # Dijkstra from stop k: metres to every candidate, predecessors
        d, p = dijkstra(tm.grid, directed=False, indices=node[k], return_predecessors=True)
        dist[k], pred[k] = d[cand_nodes], p
        dist[k] = np.append(dist[k], d[node[-1]])  # index -1 is the start

    legs: dict = {}

    def leg_bits(a: int, b: int) -> np.ndarray:
        if (a, b) not in legs:
            legs[(a, b)] = tm.seen(_along(tm.leg(pred[a], node[a], node[b]), sense_every_m))
        return legs[(a, b)]

    def seen_by(tour: list) -> np.ndarray:
        bits = start_bits.copy()
        for k in tour[1:]:
            bits |= vis[k]
        for a, b in zip(tour[:-1], tour[1:]):
            bits |= leg_bits(a, b)
        return bits

    settle(-1)
    tour = [-1]
    cov = start_bits.copy()
    while tm.count(cov) < need and len(cand):
        gain = np.bitwise_count(vis & ~cov).sum(1).astype(np.float64)
        if gain.max() <= 0:
            break
        ins = dist[tour[-1]][:-1].copy()  # appended at the end
        at = np.full(len(cand), len(tour))
        for q in range(len(tour) - 1):
            a, b = tour[q], tour[q + 1]
            c = dist[a][:-1] + dist[b][:-1] - dist[a][b]
            better = c < ins
            ins[better], at[better] = c[better], q + 1
        score = np.where(gain > 0, gain / (ins + cost_offset_m), -np.inf)
        k = int(np.argmax(score))
        tour.insert(int(at[k]), k)
        settle(k)
        cov = seen_by(tour)
    # prune: drop a stop (largest detour first) while the tour still sees the goal
    changed = True
    while changed and len(tour) > 1:
        changed = False
        def detour(q):
            a, s_ = tour[q - 1], tour[q]
            return dist[a][s_] + (dist[s_][tour[q + 1]] - dist[a][tour[q + 1]] if q + 1 < len(tour) else 0.0)
        for q in sorted(range(1, len(tour)), key=detour, reverse=True):
            trial = tour[:q] + tour[q + 1:]
            if tm.count(seen_by(trial)) >= need:
                tour = trial
                changed = True
                break
    # polish the order (2-opt, Or-opt) and keep whichever drive reaches the goal sooner
    ids = tour
    D = np.array([[dist[a][b] for b in ids] for a in ids])
    D = np.minimum(D, D.T)
    order = tour_2opt(D)
    best = None
    for o in (np.arange(len(ids)), order):
        stops = [ids[q] for q in o]
        path = [start_xy[None]] + [tm.leg(pred[a], node[a], node[b])[1:] for a, b in zip(stops[:-1], stops[1:])]
        path_xy = np.concatenate(path)
        tm.scratch[:] = UNKNOWN
        scan(tm.truth, tm.scratch, start_xy, sensor_range_m, res_m)
        cut, length, c = _drive_until_covered(tm.truth, tm.reach, tm.scratch.copy(), path_xy, res_m,
                                              sensor_range_m, coverage_goal, sense_every_m)
        key = (c < coverage_goal, length)
        if best is None or key < best[0]:
            stops_xy = np.concatenate([start_xy[None], tm.xy(cand[stops[1:]])]) if len(stops) > 1 else start_xy[None]
            best = (key, stops_xy, cut, length, c)
    _, stops_xy, path_xy, length, c = best
    return OracleTour(stops_xy, path_xy, length, c, len(cand), time.perf_counter() - t0)


def _drive_until_covered(truth, reach, belief, path_xy, res_m, range_m, goal, every_m):
    """Cut a polyline where scans every ``every_m`` along it (into ``belief``, in place)
    first bring the coverage of ``reach`` to ``goal``: (cut path, its length, coverage)."""
    n_reach = int(reach.sum())
    seg = np.linalg.norm(np.diff(path_xy, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(cum[-1])
    cov = np.count_nonzero(belief[reach] != UNKNOWN) / n_reach
    if cov >= goal or total == 0:
        return path_xy[:1], 0.0, cov
    for s in np.append(np.arange(every_m, total, every_m), total):
        k = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
        f = 0.0 if seg[k] <= 0 else (s - cum[k]) / seg[k]
        p = path_xy[k] + f * (path_xy[k + 1] - path_xy[k])
        scan(truth, belief, p, range_m, res_m)
        cov = np.count_nonzero(belief[reach] != UNKNOWN) / n_reach
        if cov >= goal:
            return np.concatenate([path_xy[: k + 1], p[None]]), float(s), cov
    return path_xy, total, cov
