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
- ``tare``: TARE-like. Frontier points (the belief's frontier cells thinned to
  ``frontier_spacing_m``) are covered greedily by viewpoints (a viewpoint covers a
  frontier point within ``cover_range_m`` whose segment crosses only FREE cells); the
  chosen viewpoints are ordered into the shortest open tour from the robot over graph
  path lengths (nearest neighbour, then 2-opt and Or-opt); the first leg is taken.
- ``policy``: a trained network from a ``ppo_hetgraph.py`` checkpoint (imported lazily).

Replanning: every planner re-plans at every decision from scratch; goals are never
committed to. Two guards common to all of them (``Planner.candidates``): viewpoints
closer than ``min_goal_m`` to the robot are not offered (driving there takes no time and
changes nothing), and a viewpoint the robot already stood on (within ``visited_m``) is
not offered again, since its gain is an optimistic estimate that staying did not reveal.
Either guard gives way when it would leave no goal.

Tours (``tour_2opt`` and ``route_discounted``) are our own 2-opt + Or-opt local search in
numba rather than OR-tools: tours have at most a few dozen stops, so a local search
converges in well under a millisecond, is deterministic (OR-tools' guided local search is
bounded by wall time, so its answer depends on the machine's load), and needs no extra
dependency.

``oracle_tour``: with the true map, a greedy set cover of the reachable free cells by a
lattice of candidate viewpoints (a full LiDAR scan on the true map from each), until the
coverage goal is met, then the shortest open tour from the start over the chosen ones on
geodesic (8-connected grid, shortcut by line of sight) distances: the reference row.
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
    """The graph's undirected edges as a symmetric sparse matrix of Euclidean lengths (m)."""
    e = g.edges
    n = g.n
    if len(e) == 0:
        return csr_matrix((n, n))
    w = np.maximum(np.linalg.norm(g.pos[e[:, 0]] - g.pos[e[:, 1]], axis=1), 1e-9)
    return csr_matrix((np.concatenate([w, w]), (np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]]))),
                      shape=(n, n))


def pairwise_path_lengths(g, nodes: np.ndarray) -> np.ndarray:
    """(K, K) graph path lengths between ``nodes`` (one Dijkstra per node, from that set only)."""
    nodes = np.asarray(nodes, np.int64)
    d = dijkstra(graph_csr(g), directed=False, indices=nodes)
    D = d[:, nodes]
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
                     goal: float = 1.0) -> list[int]:
    """Greedy weighted set cover: rows of ``cover`` (V, F) bool are sets, columns elements
    of ``weight`` (F,). Picks the row covering the most uncovered weight (ties: smallest
    ``tie``, then lowest index) until ``goal`` of the coverable weight is covered."""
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
        if gbest <= 0:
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
    constructor arguments the planner needs (the learned policy's graph settings)."""

    name = "planner"
    label = "Planner"
    env_kwargs: dict = {}

    def __init__(self, min_goal_m: float = 0.5, visited_m: float = 0.75):
        self.min_goal_m = float(min_goal_m)
        self.visited_m = float(visited_m)
        self._stood: list[np.ndarray] = []

    def reset(self, env) -> None:
        self._stood = []

    def candidates(self, env, obs) -> np.ndarray:
        """Valid viewpoints, less those at the robot and those the robot stood on (each
        guard dropped if it would leave none). Empty when only staying put is valid."""
        g = env.graph
        m = np.asarray(obs["action_mask"][: g.n]).astype(bool)
        m[g.robot] = False
        c = np.flatnonzero(m)
        if len(c) == 0:
            return c
        far = c[g.dist[c] >= self.min_goal_m]
        if len(far):
            c = far
        if self._stood:
            s = np.asarray(self._stood)
            d = np.min(np.linalg.norm(g.pos[c][:, None] - s[None], axis=2), axis=1)
            fresh = c[d > self.visited_m]
            if len(fresh):
                c = fresh
        return c

    def note_position(self, env) -> None:
        """Remember where the robot stands if it stopped on a viewpoint (called each decision)."""
        g = env.graph
        vp = g.viewpoints
        if env.speed < 1e-6 and len(vp) and np.min(np.linalg.norm(g.pos[vp] - env.pos, axis=1)) <= self.visited_m:
            self._stood.append(np.asarray(env.pos, float).copy())

    def __call__(self, env, obs) -> int:
        self.note_position(env)
        c = self.candidates(env, obs)
        if len(c) == 0:
            return int(np.flatnonzero(obs["action_mask"])[0])
        return int(self.choose(env, obs, c))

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
    """

    name = "fael"
    label = LABELS[name]

    def __init__(self, lam: float = 0.15, local_radius_m: float = 15.0, max_local: int = 12, **kw):
        super().__init__(**kw)
        self.lam, self.local_radius_m, self.max_local = float(lam), float(local_radius_m), int(max_local)
        self.last_route: np.ndarray = np.zeros(0, np.int64)

    def choose(self, env, obs, cand):
        g = env.graph
        gain = g.attr[:, 1]
        util = gain[cand] * np.exp(-self.lam * g.dist[cand])
        local = cand[g.dist[cand] <= self.local_radius_m]
        if len(local) == 0:  # nothing near: the best global viewpoint by the same utility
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
    """TARE-like: greedy set cover of the frontier by viewpoints, then the shortest tour.

    frontier_spacing_m: frontier cells are thinned to one point per block of this side.
    cover_range_m: a viewpoint covers frontier points up to this far (in line of sight).
    max_stops: at most this many chosen viewpoints enter the tour (cover order).
    """

    name = "tare"
    label = LABELS[name]

    def __init__(self, frontier_spacing_m: float = 1.0, cover_range_m: float = 15.0, max_stops: int = 40, **kw):
        super().__init__(**kw)
        self.frontier_spacing_m = float(frontier_spacing_m)
        self.cover_range_m = float(cover_range_m)
        self.max_stops = int(max_stops)
        self.last_tour: np.ndarray = np.zeros(0, np.int64)

    def choose(self, env, obs, cand):
        g = env.graph
        res = env.res_m
        fc, fw = thin_cells(frontier_cells(env.belief), max(1, int(round(self.frontier_spacing_m / res))))
        vc = np.stack([g.pos[cand, 1] / res, g.pos[cand, 0] / res], 1).astype(np.int64)
        if len(fc):
            cover = _coverage_pairs(env.belief, vc, fc, self.cover_range_m / res)
            chosen = greedy_set_cover(cover, fw, tie=g.dist[cand])
        else:
            chosen = []
        if not chosen:  # nothing coverable in sight: fall back on the nearest viewpoint
            self.last_tour = np.zeros(0, np.int64)
            return cand[np.lexsort((cand, g.dist[cand]))[0]]
        stops = cand[np.asarray(chosen[: self.max_stops])]
        nodes = np.concatenate([[g.robot], stops])
        D = pairwise_path_lengths(g, nodes)
        order = tour_2opt(D)
        self.last_tour = nodes[order]
        return nodes[order[1]]


class Policy(Planner):
    """A trained policy from a ``ppo_hetgraph.py`` checkpoint (greedy actions).

    The env must be built with the checkpoint's graph settings: see ``env_kwargs``. The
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
        self.env_kwargs = {k: getattr(self.args, k) for k in ("max_nodes", "graph", "action_mask")
                           if hasattr(self.args, k)}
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


def run_episode(env, planner: Planner, seed: int, keep_trajectory: bool = False) -> dict:
    """One episode from ``env.reset(seed=seed)`` to its end. Returns the Table I record:
    ``completed``, ``coverage``, ``exploration_time_s``, ``distance_m``, ``decisions``,
    ``runtime_s`` (mean wall-clock seconds per decision: the env's sensing and graph
    update, ``info["compute_time_s"]``, plus the planner's own time), ``plan_time_s``
    and ``graph_time_s`` (its two parts), ``start_xy``, ``map``; and ``trajectory``
    (M, 2) when asked. Raises ``ValueError`` if the planner picks a masked action."""
    obs, info = env.reset(seed=seed)
    u = env.unwrapped
    start = [float(v) for v in u.pos]
    planner.reset(u)
    plan_s = graph_s = 0.0
    n = 0
    done = False
    while not done:
        t0 = time.perf_counter()
        a = planner(u, obs)
        plan_s += time.perf_counter() - t0
        if not (0 <= a < len(obs["action_mask"]) and obs["action_mask"][a]):
            raise ValueError(f"{planner.name} picked the masked action {a} at decision {n}")
        obs, _, term, trunc, info = env.step(a)
        graph_s += info["compute_time_s"]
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


def _grid_graph(free: np.ndarray):
    """8-connected graph over ``free`` cells (no corner cutting), lengths in cells."""
    h, w = free.shape
    index = np.full((h, w), -1, np.int64)
    cells = np.argwhere(free)
    index[free] = np.arange(len(cells))
    rows, cols, wts = [], [], []
    for dr, dc, cost in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2)), (1, -1, math.sqrt(2))):
        c_lo, c_hi = max(0, -dc), w - max(0, dc)
        ok = free[: h - dr, c_lo:c_hi] & free[dr:, c_lo + dc:c_hi + dc]
        if dr and dc:
            ok &= free[: h - dr, c_lo + dc:c_hi + dc] & free[dr:, c_lo:c_hi]
        r, c = np.nonzero(ok)
        c = c + c_lo
        rows.append(index[r, c])
        cols.append(index[r + dr, c + dc])
        wts.append(np.full(len(r), cost))
    n = len(cells)
    m = coo_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    return m, index, cells


def _shortcut(cells: np.ndarray, known: np.ndarray) -> np.ndarray:
    """String-pull a grid path (K, 2) (row, col): keep a vertex only where line of sight
    (FREE cells only, ``known`` a FREE/OCCUPIED grid) to the next kept one breaks."""
    if len(cells) <= 2:
        return cells
    out = [0]
    i = 0
    while i < len(cells) - 1:
        j = len(cells) - 1
        while j > i + 1:
            a, b = cells[i], cells[j]
            if segment_is_free(known, a[1] + 0.5, a[0] + 0.5, b[1] + 0.5, b[0] + 0.5):
                break
            j -= 1
        out.append(j)
        i = j
    return cells[out]


def oracle_tour(truth: np.ndarray, start_xy, res_m: float, sensor_range_m: float, coverage_goal: float = 0.95,
                spacing_m: float = 2.0, min_clearance_m: float = 0.4) -> OracleTour:
    """The oracle reference (see module docstring) on the true map ``truth`` (H, W) bool.

    Candidates: a ``spacing_m`` lattice of reachable free cells with clearance at least
    ``min_clearance_m``. Coverage is counted, as in the env, over the free cells
    reachable from the start; the start's own scan counts as seen.
    """
    t0 = time.perf_counter()
    truth = np.ascontiguousarray(truth, bool)
    H, W = truth.shape
    sr, sc = int(start_xy[1] // res_m), int(start_xy[0] // res_m)
    labels, _ = ndi.label(~truth)
    reach = labels == labels[sr, sc]
    flat = np.flatnonzero(reach.ravel())
    n_reach = len(flat)
    edt = ndi.distance_transform_edt(np.pad(~truth, 1, constant_values=False))[1:-1, 1:-1]
    clear = np.where(edt > 0, (edt - 0.5) * res_m, 0.0)
    step = max(1, int(round(spacing_m / res_m)))
    lattice = np.zeros_like(reach)
    lattice[step // 2::step, step // 2::step] = True
    cand = np.argwhere(lattice & reach & (clear >= min_clearance_m))

    def seen(rc) -> np.ndarray:
        b = np.zeros(truth.shape, np.int8)
        scan(truth, b, ((rc[1] + 0.5) * res_m, (rc[0] + 0.5) * res_m), sensor_range_m, res_m)
        return b.ravel()[flat] != UNKNOWN

    covered = np.zeros(n_reach, bool)
    sb = np.zeros(truth.shape, np.int8)
    scan(truth, sb, (float(start_xy[0]), float(start_xy[1])), sensor_range_m, res_m)
    covered |= sb.ravel()[flat] != UNKNOWN
    vis = np.stack([np.packbits(seen(rc)) for rc in cand]) if len(cand) else np.zeros((0, (n_reach + 7) // 8), np.uint8)
    cov_bits = np.packbits(covered)
    # lazy greedy: gains only shrink as cover grows
    gains = np.bitwise_count(vis & ~cov_bits).sum(1).astype(np.int64) if len(cand) else np.zeros(0, np.int64)
    chosen: list[int] = []
    need = int(math.ceil(coverage_goal * n_reach))
    n_cov = int(covered.sum())
    stale = np.zeros(len(cand), bool)
    while n_cov < need and len(cand):
        k = int(np.argmax(gains))
        if gains[k] <= 0:
            break
        if stale[k]:
            gains[k] = int(np.bitwise_count(vis[k] & ~cov_bits).sum())
            stale[k] = False
            continue
        chosen.append(k)
        cov_bits |= vis[k]
        n_cov = int(np.bitwise_count(cov_bits).sum())
        gains[k] = 0
        stale[:] = True
        stale[k] = False
    # geodesic distances between the start and the chosen viewpoints
    gm, index, cells = _grid_graph(reach)
    stops = np.concatenate([[[sr, sc]], cand[chosen]]).astype(np.int64) if chosen else np.array([[sr, sc]])
    src = index[stops[:, 0], stops[:, 1]]
    dist, pred = dijkstra(gm, directed=False, indices=src, return_predecessors=True)
    D = dist[:, src] * res_m
    D = np.minimum(D, D.T)
    order = tour_2opt(D)
    known = np.where(truth, 2, FREE).astype(np.int8)
    pts = [np.asarray([[sr, sc]])]
    for a, b in zip(order[:-1], order[1:]):
        seq = [src[b]]
        while seq[-1] != src[a]:
            seq.append(pred[a, seq[-1]])
        pts.append(_shortcut(cells[np.asarray(seq[::-1])], known)[1:])
    path_rc = np.concatenate(pts)
    path_xy = np.stack([(path_rc[:, 1] + 0.5) * res_m, (path_rc[:, 0] + 0.5) * res_m], 1).astype(np.float64)
    path_xy[0] = start_xy
    length = float(np.sum(np.linalg.norm(np.diff(path_xy, axis=0), axis=1)))
    stops_xy = np.stack([(stops[order, 1] + 0.5) * res_m, (stops[order, 0] + 0.5) * res_m], 1)
    return OracleTour(stops_xy, path_xy, length, n_cov / n_reach, len(cand), time.perf_counter() - t0)
