"""The oracle reference of Table I: the true map known in advance.

``oracle_tour``: with the true map known in advance, a greedy, cost-aware set cover of
the reachable free cells by a lattice of candidate viewpoints (what a scan from each, and
scans along the tour's legs, see on the true map) until the coverage goal is met, the
shortest open tour from the start over the chosen ones on geodesic distances, driven and
cut where the goal is reached: the reference row (a short tour, not a proven optimum).

``TruthTeacher``: a planner that knows the true map, for imitation while the learner drives
(issue 26's arm 4): each decision, a cost-aware cover of the cells still to see by the
candidate viewpoints' true scans, and TARE-like's tour over it.

``ReplannedOracle``: the first stop of the oracle's tour over what is still unseen, planned from
where the robot is and kept until it is reached or seen (issue 33's teacher candidate).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage as ndi
from scipy.sparse.csgraph import dijkstra

from ..graph.bridges import string_pull
from ..graph.reach import true_reach
from ..world.grid import ROBOT_RADIUS_M, cell_index, cells_at_least, cells_nearest
from ..world.lidar import scan
from ..world.maps import FREE, UNKNOWN, grid_graph
from ..world.motion import points_at, polyline_cum
from ..world.specs import ROBOT
from .classical import LABELS, TARE, Planner
from .tours import graph_csr, tour_2opt


@dataclass
class OracleTour:
    """The oracle's reference: chosen viewpoints (in tour order, start first), the tour
    polyline (M, 2) and its length (m), the coverage reached, its compute time (s), and the
    stops' indices into ``OracleCover.cand`` (tour order, the start left out)."""

    stops_xy: np.ndarray
    path_xy: np.ndarray
    length_m: float
    coverage: float
    n_candidates: int
    time_s: float
    stop_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


def _along(path_xy: np.ndarray, every_m: float) -> np.ndarray:
    """Points every ``every_m`` along a polyline (M, 2), and its end (the env's scan spots)."""
    cum = polyline_cum(path_xy)
    if cum[-1] <= 0:
        return path_xy[:1]
    return points_at(path_xy, cum, np.append(np.arange(every_m, cum[-1], every_m), cum[-1]))


class _TrueMap:
    """The oracle's view of the true map: reachable cells, an 8-connected grid graph
    (no corner cutting), scans as bit sets over the reachable cells."""

    def __init__(self, truth: np.ndarray, start_xy, res_m: float, range_m: float, radius_m: float = ROBOT_RADIUS_M):
        self.truth = np.ascontiguousarray(truth, bool)
        self.res_m, self.range_m = float(res_m), float(range_m)
        self.start_rc = (cell_index(start_xy[1], res_m), cell_index(start_xy[0], res_m))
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
        graph, self.cells = grid_graph(self.move)  # edge lengths in cells
        self.grid = graph * self.res_m
        self.index = np.full(self.reach.shape, -1, np.int64)
        self.index[self.move] = np.arange(len(self.cells))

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


class OracleCover:
    """The oracle's cover of one true map, built once: the candidate lattice and each candidate's true scan as
    bits over the reachable cells (the costly part: a scan per candidate), Dijkstra runs and leg scans kept
    between calls. ``tour(start_xy, known)`` plans the oracle's tour from any reachable point over what the cells
    already ``known`` leave unseen (``oracle_tour`` is its first call, from the episode's start with nothing
    known; ``ReplannedOracle`` calls it again from where the robot is).

    Candidates: a ``spacing_m`` lattice of reachable free cells with clearance at least ``min_clearance_m``;
    each one's set is what a full scan from it sees on the true map. Coverage is counted, as in the env, over
    the free cells a robot of radius 0.25 m covers from ``start_xy`` (``reach.true_reach``); tours run over the
    free cells connected to it, as the env's robot may (its edges need FREE cells only).
    """

    def __init__(self, truth: np.ndarray, start_xy, res_m: float, sensor_range_m: float,
                 coverage_goal: float = 0.95, spacing_m: float = 2.0, min_clearance_m: float = 0.4,
                 sense_every_m: float = ROBOT.sense_every_m, cost_offset_m: float = 2.0):
        self.tm = tm = _TrueMap(truth, start_xy, res_m, sensor_range_m)
        self.res_m, self.sensor_range_m = float(res_m), float(sensor_range_m)
        self.coverage_goal, self.sense_every_m = float(coverage_goal), float(sense_every_m)
        self.cost_offset_m = float(cost_offset_m)
        self.need = int(math.ceil(coverage_goal * tm.n_reach))
        edt = ndi.distance_transform_edt(np.pad(~tm.truth, 1, constant_values=False))[1:-1, 1:-1]
        clear = np.where(edt > 0, (edt - 0.5) * res_m, 0.0)
        step = max(1, cells_nearest(spacing_m, res_m))
        lattice = np.zeros_like(tm.reach)
        lattice[step // 2::step, step // 2::step] = True
        self.cand = cand = np.argwhere(lattice & tm.move & (clear >= min_clearance_m))
        n_bytes = len(np.packbits(np.zeros(tm.n_reach, bool)))
        self.vis = (np.stack([tm.seen(tm.xy(rc)[None]) for rc in cand]) if len(cand)
                    else np.zeros((0, n_bytes), np.uint8))
        self.cand_nodes = np.array([int(tm.index[r, c]) for r, c in cand], np.int64)
        self._dijkstra: dict = {}  # grid node -> (metres to every grid node, predecessors)
        self._legs: dict = {}  # (grid node, grid node) -> bits its leg's scans see

    def bits(self, known: np.ndarray) -> np.ndarray:
        """The packed bits of the reachable cells that ``known`` (H, W) bool marks."""
        return np.packbits(np.asarray(known, bool).ravel()[self.tm.flat])

    def node_of(self, xy) -> int:
        """The grid node of the cell under ``xy`` (m); -1 where that cell is not one the robot may drive on."""
        return int(self.nodes_of(np.asarray(xy, np.float64)[None])[0])

    def nodes_of(self, xy: np.ndarray) -> np.ndarray:
        """``node_of`` for each point of ``xy`` (N, 2)."""
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        r, c = np.floor(xy[:, 1] / self.res_m).astype(np.int64), np.floor(xy[:, 0] / self.res_m).astype(np.int64)
        h, w = self.tm.index.shape
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        out = np.full(len(xy), -1, np.int64)
        out[inside] = self.tm.index[r[inside], c[inside]]
        return out

    def metres_from(self, grid_node: int) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra from a grid node over the true map: (metres to every grid node, predecessors), kept."""
        if grid_node not in self._dijkstra:
            self._dijkstra[grid_node] = dijkstra(self.tm.grid, directed=False, indices=grid_node,
                                                 return_predecessors=True)
        return self._dijkstra[grid_node]

    def tour(self, start_xy, known: np.ndarray | None = None, banned=()) -> OracleTour:
        """The oracle's tour from ``start_xy`` over what ``known`` (H, W bool, the cells already seen; None:
        nothing) leaves unseen, as ``oracle_tour`` describes; candidates in ``banned`` (indices into ``cand``)
        are never stops. Raises ``ValueError`` if ``start_xy`` is not on a cell the robot may drive on."""
        t0 = time.perf_counter()
        tm, cand, vis = self.tm, self.cand, self.vis
        start_xy = np.asarray(start_xy, np.float64)
        sensor_range_m, res_m, sense_every_m = self.sensor_range_m, self.res_m, self.sense_every_m
        need, coverage_goal = self.need, self.coverage_goal
        start_node = self.node_of(start_xy)
        if start_node < 0:
            raise ValueError(f"the tour's start {start_xy.tolist()} is not on a cell the robot may drive on")
        start_bits = tm.seen([start_xy])
        if known is not None:
            start_bits |= self.bits(known)
        node = {-1: start_node}  # tour stop -> grid node; -1 is the start
        node.update({k: int(n) for k, n in enumerate(self.cand_nodes)})
        cand_nodes = self.cand_nodes
        allowed = np.ones(len(cand), bool)
        allowed[np.asarray(list(banned), np.int64)] = False
        dist, pred = {}, {}

        def settle(k: int) -> None:  # Dijkstra from stop k: metres to every candidate, predecessors
            d, p = self.metres_from(node[k])
            dist[k], pred[k] = d[cand_nodes], p
            dist[k] = np.append(dist[k], d[node[-1]])  # index -1 is the start

        def leg_bits(a: int, b: int) -> np.ndarray:
            key = (node[a], node[b])
            if key not in self._legs:
                self._legs[key] = tm.seen(_along(tm.leg(pred[a], node[a], node[b]), sense_every_m))
            return self._legs[key]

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
            gain = np.where(allowed, np.bitwise_count(vis & ~cov).sum(1), 0).astype(np.float64)
            if gain.max() <= 0:
                break
            ins, at = cheapest_insertion(dist, tour)
            with np.errstate(divide="ignore", invalid="ignore"):  # 0 / 0 at no cost offset: masked out here
                score = np.where(gain > 0, gain / (ins + self.cost_offset_m), -np.inf)
            k = int(np.argmax(score))
            tour.insert(int(at[k]), k)
            settle(k)
            cov = seen_by(tour)
        tour = prune_stops(tour, dist, lambda trial: tm.count(seen_by(trial)) >= need)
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
            if known is not None:
                tm.scratch[np.asarray(known, bool)] = FREE
            scan(tm.truth, tm.scratch, start_xy, sensor_range_m, res_m)
            cut, length, c = _drive_until_covered(tm.truth, tm.reach, tm.scratch.copy(), path_xy, res_m,
                                                  sensor_range_m, coverage_goal, sense_every_m)
            key = (c < coverage_goal, length)
            if best is None or key < best[0]:
                stops_xy = (np.concatenate([start_xy[None], tm.xy(cand[stops[1:]])]) if len(stops) > 1
                            else start_xy[None])
                best = (key, stops_xy, cut, length, c, stops[1:])
        _, stops_xy, path_xy, length, c, stop_ids = best
        return OracleTour(stops_xy, path_xy, length, c, len(cand), time.perf_counter() - t0,
                          np.asarray(stop_ids, np.int64))


def cheapest_insertion(dist: dict, tour: list) -> tuple[np.ndarray, np.ndarray]:
    """Where each candidate is cheapest to insert into an open tour, and what it adds.

    ``tour`` lists stop ids, the start (-1) first; ``dist[s]`` holds the metres from stop ``s`` to every
    candidate, then to the start (its last entry). A candidate ``k`` appended at the end adds ``dist[last][k]``;
    put between consecutive stops ``a`` and ``b`` it adds ``dist[a][k] + dist[b][k] - dist[a][b]``. Returns
    (metres added, the index it takes in ``tour``) per candidate; ties keep the end, then the earliest place.
    """
    ins = dist[tour[-1]][:-1].copy()  # appended at the end
    at = np.full(len(ins), len(tour))
    for q in range(len(tour) - 1):
        a, b = tour[q], tour[q + 1]
        c = dist[a][:-1] + dist[b][:-1] - dist[a][b]
        better = c < ins
        ins[better], at[better] = c[better], q + 1
    return ins, at


def prune_stops(tour: list, dist: dict, enough) -> list:
    """Drop stops from an open tour (stop ids, the start first; ``dist`` as ``cheapest_insertion`` reads it) one at
    a time while ``enough(trial)`` still holds of what is left: each round tries the stops by their detour, the
    largest first (the metres the tour saves without it: its two legs less the leg that replaces them, or its one
    leg for the last stop; ties in tour order), drops the first that may go, and starts again; it stops when no
    stop may go."""
    changed = True
    while changed and len(tour) > 1:
        changed = False

        def detour(q):
            a, s_ = tour[q - 1], tour[q]
            return dist[a][s_] + (dist[s_][tour[q + 1]] - dist[a][tour[q + 1]] if q + 1 < len(tour) else 0.0)

        for q in sorted(range(1, len(tour)), key=detour, reverse=True):
            trial = tour[:q] + tour[q + 1:]
            if enough(trial):
                tour = trial
                changed = True
                break
    return tour


def oracle_tour(truth: np.ndarray, start_xy, res_m: float, sensor_range_m: float, coverage_goal: float = 0.95,
                spacing_m: float = 2.0, min_clearance_m: float = 0.4, sense_every_m: float = ROBOT.sense_every_m,
                cost_offset_m: float = 2.0) -> OracleTour:
    """The oracle reference (see module docstring) on the true map ``truth`` (H, W) bool.

    Candidates and coverage as ``OracleCover`` builds them.
    The cover is greedy by cost: each round inserts, at its cheapest place in the tour so
    far, the candidate with the most newly seen cells per metre of that insertion (plus
    ``cost_offset_m``, so a near stop must also see something); what is seen counts the
    scans at the stops and those every ``sense_every_m`` along the tour's legs (the env's
    robot scans on the move), until ``coverage_goal`` is met. Stops the goal does not need
    are then pruned, the order polished by 2-opt and Or-opt, and the tour driven (scans
    every ``sense_every_m``) and cut where the coverage goal is reached.
    """
    t0 = time.perf_counter()
    cover = OracleCover(truth, start_xy, res_m, sensor_range_m, coverage_goal, spacing_m, min_clearance_m,
                        sense_every_m, cost_offset_m)
    out = cover.tour(start_xy)
    out.time_s = time.perf_counter() - t0
    return out


def _drive_until_covered(truth, reach, belief, path_xy, res_m, range_m, goal, every_m):
    """Cut a polyline where scans every ``every_m`` along it (into ``belief``, in place)
    first bring the coverage of ``reach`` to ``goal``: (cut path, its length, coverage)."""
    n_reach = int(reach.sum())
    cum = polyline_cum(path_xy)
    total = float(cum[-1])
    cov = np.count_nonzero(belief[reach] != UNKNOWN) / n_reach
    if cov >= goal or total == 0:
        return path_xy[:1], 0.0, cov
    for s in np.append(np.arange(every_m, total, every_m), total):
        k = min(int(np.searchsorted(cum, s, side="right")) - 1, len(path_xy) - 2)
        p = points_at(path_xy, cum, np.array([s]))[0]
        scan(truth, belief, p, range_m, res_m)
        cov = np.count_nonzero(belief[reach] != UNKNOWN) / n_reach
        if cov >= goal:
            return np.concatenate([path_xy[: k + 1], p[None]]), float(s), cov
    return path_xy, total, cov


# --------------------------------------------------------------------------- the teacher (issue 26, arm 4)

def true_gain_sets(truth: np.ndarray, target: np.ndarray, points_xy: np.ndarray, range_m: float,
                   res_m: float) -> list[np.ndarray]:
    """For each point (P, 2) in metres, the flat indices of the ``target`` cells (H, W) bool
    that one full scan from there sees on the true map ``truth``. Each scan runs in a window
    of the sensor's range around its point (a ray never leaves it), so a point costs its
    window, not the map."""
    H, W = truth.shape
    R = cells_at_least(range_m, res_m) + 1
    out = []
    for x, y in np.asarray(points_xy, np.float64).reshape(-1, 2):
        r, c = cell_index(y, res_m), cell_index(x, res_m)
        r0, r1, c0, c1 = max(r - R, 0), min(r + R + 1, H), max(c - R, 0), min(c + R + 1, W)
        seen = np.zeros((r1 - r0, c1 - c0), np.int8)  # UNKNOWN
        scan(np.ascontiguousarray(truth[r0:r1, c0:c1]), seen, (x - c0 * res_m, y - r0 * res_m), range_m, res_m)
        rr, cc = np.nonzero((seen != UNKNOWN) & target[r0:r1, c0:c1])
        out.append((rr + r0) * W + (cc + c0))
    return out


class TruthTeacher(TARE):
    """Arm 4's teacher: TARE-like's tour, but over stops chosen on the true map.

    Each decision, the candidate viewpoints' true gain sets (the reachable free cells not yet
    known that a scan from each sees on the true map, ``true_gain_sets``) are covered by a
    greedy, cost-aware insertion, as ``oracle_tour`` does: each round inserts, at its cheapest
    place in the tour so far (graph path lengths), the candidate with the most new cells per
    metre of that insertion plus ``cost_offset_m``, until the cells the episode still needs
    to reach its coverage goal are covered (a stop must add ``min_new_cells``). The shortest
    open tour from the robot over those stops (TARE-like's, with its hysteresis) gives the
    goal. Only candidates whose belief gain is positive are scored (a viewpoint that sees no
    frontier sees no unseen cell), unless none has any.

    It needs the env itself (``truth``, the reachable cells, the coverage goal): it labels the
    learner's decisions in training (``HetGraphExploreEnv(teacher=True)`` puts its choice in
    ``info["teacher_action"]``) and runs as a planner of its own to show what imitating it
    could reach (``benchmarks/table1.py --methods teacher``: a reference row, like the oracle's).
    """

    name = "teacher"
    label = LABELS[name]

    def __init__(self, cost_offset_m: float = 2.0, **kw):
        super().__init__(**kw)
        self.cost_offset_m = float(cost_offset_m)

    def stops(self, env, cand: np.ndarray) -> np.ndarray:
        g = env.graph
        scored = cand[g.attr[cand, 1] > 0]
        if len(scored) == 0:
            scored = cand
        target = (env.belief == UNKNOWN) & env._reach
        need = int(math.ceil(env.coverage_goal * env._n_reach)) - (env._n_reach - int(target.sum()))  # still to see
        if need <= 0:
            return np.zeros(0, np.int64)
        sets = true_gain_sets(env.truth, target, g.pos[scored], env.sensor_range_m, env.res_m)
        if not any(len(s) for s in sets):
            return np.zeros(0, np.int64)
        cells, col = np.unique(np.concatenate(sets), return_inverse=True)
        cover = np.zeros((len(scored), len(cells)), bool)
        cover[np.repeat(np.arange(len(scored)), [len(s) for s in sets]), col] = True
        csr = graph_csr(g)
        nodes = np.append(scored, g.robot)  # index -1: the robot
        dist = {-1: g.dist[nodes]}  # the graph's own path lengths from the robot
        tour, left, seen = [-1], np.ones(len(cells), bool), 0
        need = min(need, len(cells))
        while seen < need:
            gain = cover[:, left].sum(1).astype(np.float64)
            ins, at = cheapest_insertion(dist, tour)
            with np.errstate(divide="ignore", invalid="ignore"):  # 0 / 0 at no cost offset: masked out here
                score = np.where((gain >= max(self.min_new_cells, 1.0)) & np.isfinite(ins),
                                 gain / (ins + self.cost_offset_m), -np.inf)
            k = int(np.argmax(score))
            if not np.isfinite(score[k]):
                break
            tour.insert(int(at[k]), k)
            dist[k] = dijkstra(csr, directed=False, indices=int(scored[k]))[nodes]
            seen += int(gain[k])
            left &= ~cover[k]
        return scored[np.asarray(tour[1:], np.int64)]


# --------------------------------------------------------------------------- issue 33's teacher candidate

class ReplannedOracle(Planner):
    """The first stop of the oracle's tour over what is still unseen, kept until it is reached or seen (issue 33:
    a teacher that must beat FAEL-like by itself before anything imitates it).

    At the episode's start the oracle's cover of the true map is built once (``OracleCover``). At a decision with
    no stop held, the oracle's tour from the robot over what the belief leaves unseen is planned, and its first
    stop held. The goal is then a candidate viewpoint on the way there: of the candidates whose graph path from
    the robot plus true geodesic on to the stop is within ``slack_m`` of the shortest such sum, the one nearest
    the stop (ties: the shorter graph path, then the lower index). In unknown space the stop itself is no graph
    node; the goal moves toward it as the map grows. The stop is let go, and a new tour planned, when it is

    - reached: the robot is within ``reach_m`` of it on the true map, or no candidate is nearer to it than the
      robot (as close as the graph lets it get); a reached stop is never a stop again in the episode;
    - seen: what a scan from it would add (reachable cells not yet known) has fallen below ``keep_frac`` of what
      it would add when it was chosen (a stop chosen for what its legs see, adding nothing itself, is kept until
      reached).

    When no tour is left (nothing the cover can add), the goal is the candidate with the shortest graph path.
    ``replans`` counts the tours planned in the episode. Like ``TruthTeacher`` it reads the env's true map: a
    reference and a teacher (``HetGraphExploreEnv(teacher="oracle")``), never a classical row.
    """

    name = "oracle_replan"
    label = LABELS[name]

    def __init__(self, reach_m: float = 1.5, keep_frac: float = 0.25, slack_m: float = 3.0, **kw):
        super().__init__(**kw)
        if not reach_m > 0 or not 0 <= keep_frac <= 1 or not slack_m >= 0:
            raise ValueError(f"ReplannedOracle needs reach_m > 0, 0 <= keep_frac <= 1 and slack_m >= 0, got "
                             f"{reach_m}, {keep_frac}, {slack_m}")
        self.reach_m, self.keep_frac, self.slack_m = float(reach_m), float(keep_frac), float(slack_m)
        self.cover: OracleCover | None = None
        self.stop: int | None = None
        self.banned: set = set()
        self.replans = 0

    def reset(self, env) -> None:
        super().reset(env)
        self.cover = OracleCover(env.truth, env.pos, env.res_m, env.sensor_range_m, env.coverage_goal)
        self.stop, self.banned, self.replans = None, set(), 0
        self._gain0, self._stop_d = 0, None

    def _left(self, known_bits: np.ndarray) -> int:
        return int(np.bitwise_count(self.cover.vis[self.stop] & ~known_bits).sum())

    def choose(self, env, obs, cand):
        if self.cover is None:
            raise RuntimeError("ReplannedOracle.choose before reset(env)")
        cover, g = self.cover, env.graph
        known = env.belief != UNKNOWN
        known_bits = cover.bits(known)
        robot = cover.node_of(env.pos)
        nodes = cover.nodes_of(g.pos[cand])
        d_cand = None
        for _ in range(len(cover.cand) + 1):  # each round bans a reached stop or ends
            fresh = self.stop is None
            if fresh:
                t = cover.tour(env.pos, known, self.banned)
                self.replans += 1
                if len(t.stop_ids) == 0:
                    return cand[np.lexsort((cand, g.dist[cand]))[0]]
                self.stop = int(t.stop_ids[0])
                self._gain0 = self._left(known_bits)
                self._stop_d = cover.metres_from(int(cover.cand_nodes[self.stop]))[0]
            d = self._stop_d
            d_cand = np.where(nodes >= 0, d[np.maximum(nodes, 0)], np.inf)
            d_robot = d[robot] if robot >= 0 else np.inf
            if d_robot <= self.reach_m or d_cand.min() >= d_robot:  # reached
                self.banned.add(self.stop)
                self.stop = None
            elif not fresh and self._gain0 > 0 and self._left(known_bits) < self.keep_frac * self._gain0:  # seen
                self.stop = None
            else:
                break
        via = g.dist[cand] + d_cand  # the robot's graph path to a candidate, then the true map's to the stop
        on_way = via <= via.min() + self.slack_m
        return cand[np.lexsort((cand, g.dist[cand], np.where(on_way, d_cand, np.inf)))[0]]
