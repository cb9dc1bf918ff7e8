"""The heterogeneous graph (paper III-B): nodes, edges, shortest paths, and the fixed-shape
observation made from it. The edges' geometry (Delaunay triangulation, collision check,
lengths) is in ``explore_env.graph.edges``, the bridges in ``explore_env.graph.bridges``.

In:  ``belief`` (H, W) int8, the robot position (map-frame metres), resolution, sensor range.
Out: a :class:`HetGraph` (node positions in metres, types, attributes, collision-free
     edges, shortest-path distances from the robot) and, from it, the padded observation
     dict of fixed-shape arrays.

Node types: 0 frontier, 1 border, 2 skeleton, 3 viewpoint, 4 robot.
Attributes (paper III-B-3): frontier and border ``[x, y]``; skeleton ``[x, y, d]`` with the
ESDF clearance ``d`` (m); viewpoint ``[x, y, epsilon]`` with the gain ``epsilon`` (m^2);
robot ``[x, y]``. They are packed in one row ``[x, y, d, epsilon]`` with zeros where a type
has no such attribute.

Edges: a Delaunay triangulation over all nodes but the robot (``scipy.spatial.Delaunay``,
or Shewchuk's Triangle when installed: the same triangulation, ~6x faster at 2,700 nodes,
see ``edges.delaunay_edges`` and ``benchmarks/bench_env.py``); an edge is kept only when every
cell the straight segment between its two nodes crosses is FREE in the belief (4-connected
walk, see ``lidar.segment_is_free``). The robot node joins by edges to the corners of the
triangle it stands in and to its ``robot_knn`` nearest nodes (kept under the same check).
It stays out of the triangulation (unless
``robot_in_delaunay``): a robot inside it re-cuts the triangles around itself at every
step, and where two routes to a goal are of nearly equal length they swapped back and
forth with it, a robot dancing on the spot for thousands of decisions. Then bridges
(``explore_env.graph.bridges``): wherever the straight edges leave a node the robot can stand on
unreachable, or more than 1.2 x its grid shortest path + 1 m away, a polyline edge along
the grid's shortest path joins it. Viewpoints that are not reachable from the robot along
kept edges are never offered as actions; when no viewpoint is reachable, fallback
viewpoints are placed where the robot can still look at a frontier.

Overflow of ``max_nodes``: the robot, then the viewpoints (highest gain first), then the
skeleton, frontier and border nodes nearest to the robot are kept, in that order, and the
graph is built over the kept nodes only.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..world.grid import ROBOT_RADIUS_M, cells_nearest, coarse_belief, unique_rows
from .axis import AxisCache
from .boundaries import BoundaryCache, boundary_masks, thin_cells
from .bridges import bridge
from .dijkstra import graph_dijkstra
from .edges import containing_triangles, delaunay_edges, edge_lengths, free_edges, unique_edges
from .reach import grid_distance, reachable_frontier, standing_mask
from .skeleton import ESDFCache, esdf, skeleton_nodes
from .viewpoints import GainCache, extract_viewpoints, gain_m2, nms

FRONTIER, BORDER, SKELETON, VIEWPOINT, ROBOT = 0, 1, 2, 3, 4
NODE_TYPES = ("frontier", "border", "skeleton", "viewpoint", "robot")
NUM_FEATURES = 4  # x, y, d, epsilon


@dataclass
class GraphParams:
    """Settings of graph construction (metres unless named otherwise)."""

    frontier_spacing_m: float = 2.0
    border_spacing_m: float = 3.0
    skeleton_spacing_m: float = 2.4
    skeleton_min_clearance_m: float = 0.3
    skeleton_coarsen: int = 2
    vp_search_m: float = 1.5
    vp_min_clearance_m: float = 0.4
    vp_min_gain_m2: float = 2.0
    vp_nms_m: float = 2.5
    vp_rays: int = 60
    vp_coarsen: int = 2
    robot_knn: int = 8
    robot_in_delaunay: bool = False
    visited_m: float = 0.5
    delaunay_backend: str = "auto"
    robot_radius_m: float = ROBOT_RADIUS_M
    bridges: bool = True
    bridge_stretch: float = 1.2
    bridge_slack_m: float = 1.0
    bridge_window_m: float = 1.0
    bridge_near_m: float = 6.0
    bridge_near_stretch: float = 1.05
    bridge_near_slack_m: float = 0.3
    fallback_viewpoints: bool = True


@dataclass
class HetGraph:
    """One decision's heterogeneous graph. Positions are map-frame metres."""

    pos: np.ndarray  # (N, 2) float64 (x, y)
    node_type: np.ndarray  # (N,) int64
    attr: np.ndarray  # (N, 2) float64: d (skeleton), epsilon (viewpoint)
    edges: np.ndarray  # (E, 2) int64, i < j
    robot: int
    dist: np.ndarray  # (N,) float64 path length from the robot, inf if unreachable
    pred: np.ndarray  # (N,) int64 predecessor on the shortest path, -9999 at roots
    timings: dict = field(default_factory=dict)
    dropped: int = 0  # nodes dropped by the max_nodes rule
    weights: np.ndarray | None = None  # (E,) float64 edge lengths (m); None: straight
    via: dict = field(default_factory=dict)  # (i, j), i < j -> (K, 2) polyline i..j (m), bridges
    n_fallback: int = 0  # viewpoints placed by the fallback rule (no classical one reachable)

    def __post_init__(self):
        if self.weights is None:
            e = self.edges
            self.weights = edge_lengths(self.pos, e)

    @property
    def n(self) -> int:
        return len(self.pos)

    @property
    def viewpoints(self) -> np.ndarray:
        """Indices of viewpoint nodes."""
        return np.nonzero(self.node_type == VIEWPOINT)[0]

    @property
    def reachable_viewpoints(self) -> np.ndarray:
        vp = self.viewpoints
        return vp[np.isfinite(self.dist[vp])]

    def counts(self) -> dict:
        return {f"n_{name}": int(np.sum(self.node_type == t)) for t, name in enumerate(NODE_TYPES[:4])}

    def path_to(self, target: int) -> np.ndarray:
        """Node indices of the shortest path robot -> target (inclusive)."""
        if not np.isfinite(self.dist[target]):
            raise ValueError(f"node {target} is not reachable from the robot")
        out = [int(target)]
        while out[-1] != self.robot:
            out.append(int(self.pred[out[-1]]))
        return np.asarray(out[::-1], np.int64)

    def path_xy(self, target: int) -> np.ndarray:
        """The robot's polyline to ``target`` (M, 2) metres: node positions, and a bridge's
        own legs where the path takes one."""
        nodes = self.path_to(target)
        if not self.via:
            return self.pos[nodes]
        out = [self.pos[nodes[:1]]]
        for a, b in zip(nodes[:-1], nodes[1:]):
            leg = self.via.get((min(a, b), max(a, b)))
            if leg is None:
                out.append(self.pos[[b]])
            else:
                out.append((leg if a < b else leg[::-1])[1:])
        return np.concatenate(out)


def lattice_cells(params: GraphParams, res_m: float) -> int:
    """The period, in cells, of the block grids the graph is built on (the boundaries' thinning blocks, the skeleton's
    spacing and the coarse grids of the skeleton and the gains, all aligned to the belief's cell (0, 0)): a belief
    padded on its low sides by a multiple of it gives the same nodes, moved with it."""
    return math.lcm(cells_nearest(params.frontier_spacing_m, res_m), cells_nearest(params.border_spacing_m, res_m),
                    cells_nearest(params.skeleton_spacing_m, res_m), int(params.skeleton_coarsen),
                    int(params.vp_coarsen))


def shortest_paths(pos: np.ndarray, edges: np.ndarray, source: int, weights: np.ndarray | None = None):
    """Dijkstra from ``source`` over the edge lengths (Euclidean unless ``weights``):
    (dist (N,), pred (N,))."""
    n = len(pos)
    if len(edges) == 0:
        dist = np.full(n, np.inf)
        dist[source] = 0.0
        return dist, np.full(n, -9999, np.int64)
    w = edge_lengths(pos, edges) if weights is None else np.maximum(np.asarray(weights, np.float64), 1e-9)
    return graph_dijkstra(n, edges, w, source)


def build_graph(
    belief: np.ndarray,
    robot_xy,
    res_m: float,
    sensor_range_m: float,
    max_nodes: int = 2048,
    params: GraphParams | None = None,
    scanned_from: np.ndarray | None = None,
    esdf_cache: ESDFCache | None = None,
    gain_cache: GainCache | None = None,
    axis_cache: AxisCache | None = None,
    boundary_cache: BoundaryCache | None = None,
) -> HetGraph:
    """Build the heterogeneous graph of the current belief (see module docstring).

    ``scanned_from`` (H, W) bool marks cells near past scan positions, where no viewpoint
    is placed (see ``explore_env.graph.viewpoints``). ``esdf_cache`` (the env's, kept between
    decisions) recomputes the clearance only where the free space changed, ``gain_cache``
    (the env's too) the viewpoint gains' rays only where the belief changed, ``axis_cache``
    the skeleton's thinning only around the coarse cells that changed, and ``boundary_cache``
    the frontier and border cells only around the cells that changed; the result is the same
    as without them."""
    p = params or GraphParams()
    tm: dict[str, float] = {}
    t0 = time.perf_counter()
    f_spacing, b_spacing = cells_nearest(p.frontier_spacing_m, res_m), cells_nearest(p.border_spacing_m, res_m)
    if boundary_cache is None:
        fmask, bmask = boundary_masks(belief)
        fcells, _ = thin_cells(fmask, f_spacing)
        bcells, _ = thin_cells(bmask & ~fmask, b_spacing)
    else:
        fmask, bmask, fcells, bcells = boundary_cache.update(belief, f_spacing, b_spacing)
    t1 = time.perf_counter()
    tm["boundaries"] = t1 - t0
    clearance = esdf(belief, res_m) if esdf_cache is None else esdf_cache.update(belief)
    coarse = coarse_belief(belief, p.vp_coarsen)  # shared by the skeleton (at the same factor) and the gains
    scells, sd = skeleton_nodes(
        belief, clearance, res_m, cells_nearest(p.skeleton_spacing_m, res_m),
        p.skeleton_min_clearance_m, p.skeleton_coarsen, coarse if p.skeleton_coarsen == p.vp_coarsen else None,
        axis_cache,
    )
    t2 = time.perf_counter()
    tm["skeleton"] = t2 - t1
    vcells, vgain = extract_viewpoints(
        belief, clearance, fcells, res_m, sensor_range_m,
        p.vp_search_m, p.vp_min_clearance_m, p.vp_min_gain_m2, p.vp_nms_m, p.vp_rays, p.vp_coarsen,
        scanned_from, coarse, gain_cache,
    )
    t3 = time.perf_counter()
    tm["viewpoints"] = t3 - t2

    robot_xy = np.asarray(robot_xy, np.float64)
    H, W = belief.shape
    robot_rc = (min(max(int(robot_xy[1] / res_m), 0), H - 1), min(max(int(robot_xy[0] / res_m), 0), W - 1))
    stand = standing_mask(belief, clearance, robot_xy, res_m, p.robot_radius_m) \
        if (p.bridges or p.fallback_viewpoints) else None
    nodes = _nodes(robot_xy, res_m, max_nodes, vcells, vgain, scells, sd, fcells, bcells)
    conn = _connect(belief, nodes[0], res_m, robot_rc, stand, p, tm)
    n_fallback = 0
    if p.fallback_viewpoints and not np.isfinite(conn[2][nodes[1] == VIEWPOINT]).any():
        # no viewpoint the robot can reach: look at the frontier it can still reach
        t8 = time.perf_counter()
        D, _ = grid_distance(stand, robot_rc)
        _, stands = reachable_frontier(belief, fmask, D, scanned_from, res_m, p.vp_search_m)
        if len(stands):
            stands = unique_rows(stands)[0]  # np.unique(stands, axis=0), by one lexsort
            g_ = gain_m2(belief, stands, sensor_range_m, res_m, p.vp_rays, p.vp_coarsen, coarse)
            keep = nms(stands, g_, p.vp_nms_m / res_m)
            vcells = np.concatenate([vcells.reshape(-1, 2), stands[keep]]).astype(np.int64)
            vgain = np.concatenate([np.asarray(vgain, np.float64).reshape(-1), g_[keep]])
            n_fallback = len(keep)
            tm["reach"] += time.perf_counter() - t8
            nodes = _nodes(robot_xy, res_m, max_nodes, vcells, vgain, scells, sd, fcells, bcells)
            conn = _connect(belief, nodes[0], res_m, robot_rc, stand, p, tm)
        else:
            tm["reach"] += time.perf_counter() - t8
    pos, node_type, attr, dropped = nodes
    edges, weights, dist, pred, via = conn
    return HetGraph(pos, node_type, attr, edges, 0, dist, pred, tm, dropped, weights, via, n_fallback)


def _nodes(robot_xy, res_m, max_nodes, vcells, vgain, scells, sd, fcells, bcells):
    """Node positions (m), types and attributes, robot first; the ``max_nodes`` rule."""
    groups = [(vcells, VIEWPOINT), (scells, SKELETON), (fcells, FRONTIER), (bcells, BORDER)]
    pos = [robot_xy[None]]
    types = [np.array([ROBOT])]
    attr = [np.zeros((1, 2))]
    for cells, t in groups:
        xy = np.stack([(cells[:, 1] + 0.5) * res_m, (cells[:, 0] + 0.5) * res_m], 1) if len(cells) else np.zeros((0, 2))
        a = np.zeros((len(cells), 2))
        if t == SKELETON:
            a[:, 0] = sd
        elif t == VIEWPOINT:
            a[:, 1] = vgain
        pos.append(xy)
        types.append(np.full(len(cells), t))
        attr.append(a)
    pos = np.concatenate(pos)
    node_type = np.concatenate(types).astype(np.int64)
    attr = np.concatenate(attr)

    dropped = 0
    if len(pos) > max_nodes:
        # keep: robot, viewpoints by gain, then the rest by distance to the robot
        d = np.linalg.norm(pos - robot_xy, axis=1)
        prio = np.where(node_type == ROBOT, 0, np.where(node_type == VIEWPOINT, 1, np.where(node_type == SKELETON, 2, 3)))
        key2 = np.where(node_type == VIEWPOINT, -attr[:, 1], d)
        order = np.lexsort((np.arange(len(pos)), key2, prio))[:max_nodes]
        order.sort()
        dropped = len(pos) - max_nodes
        pos, node_type, attr = pos[order], node_type[order], attr[order]
    return pos, node_type, attr, dropped


class _KeySet:
    """A set of integer keys: a sorted array of many (the edges') plus a Python set of the few added later;
    membership as ``in`` a set of all of them (built without a Python set of thousands of ints)."""

    def __init__(self, keys: np.ndarray):
        self.sorted = np.sort(np.asarray(keys, np.int64))
        self.added: set[int] = set()

    def __contains__(self, key: int) -> bool:
        i = int(np.searchsorted(self.sorted, key))
        return (i < len(self.sorted) and int(self.sorted[i]) == key) or key in self.added

    def add(self, key: int) -> None:
        self.added.add(int(key))

    def update(self, keys) -> None:
        self.added.update(int(k) for k in keys)


def _leg_under(poly: np.ndarray, xy: np.ndarray, tol_m: float = 0.02) -> int:
    """The index k of the leg poly[k] -> poly[k + 1] that passes within ``tol_m`` of ``xy``
    (not at its first vertex: a robot standing there is joined to it anyway), or -1."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18), 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * ab - xy, axis=1)
    k = int(np.argmin(d)) if len(d) else -1
    return k if k >= 0 and d[k] <= tol_m else -1


def _connect(belief, pos, res_m, robot_rc, stand, p, tm):
    """Edges (straight Delaunay edges that cross only FREE cells, the robot's k nearest,
    and bridges), their lengths, the shortest paths from the robot and the bridges'
    polylines (see ``explore_env.graph.bridges``). Adds its stage times to ``tm``."""
    t4 = time.perf_counter()
    if p.robot_in_delaunay:
        cand = delaunay_edges(pos, p.delaunay_backend)
    else:  # the triangulation of the other nodes does not move with the robot, which
        # joins the corners of the triangle it stands in (on an edge: both ends, so a robot
        # halfway along an edge keeps the edge's far end)
        cand, tri = delaunay_edges(pos[1:], p.delaunay_backend, return_triangles=True)
        cand, tri = cand + 1, tri + 1
        inside = np.unique(tri[containing_triangles(pos, tri, pos[0])])
        cand = np.concatenate([cand, np.stack([np.zeros(len(inside), np.int64), inside], 1)])
    if len(pos) > 1 and p.robot_knn > 0:
        d2 = np.sum((pos[1:] - pos[0]) ** 2, axis=1)
        k = min(p.robot_knn, len(d2))
        nn = 1 + np.argpartition(d2, k - 1)[:k] if k < len(d2) else 1 + np.arange(len(d2))
        extra = np.stack([np.zeros(len(nn), np.int64), nn.astype(np.int64)], 1)
        cand = np.concatenate([cand, extra])
    cand = unique_edges(cand, len(pos))
    t5 = time.perf_counter()
    tm["delaunay"] = tm.get("delaunay", 0.0) + t5 - t4
    edges = free_edges(belief, pos / res_m, cand)
    t6 = time.perf_counter()
    tm["edge_checks"] = tm.get("edge_checks", 0.0) + t6 - t5
    weights = edge_lengths(pos, edges)
    dist, pred = shortest_paths(pos, edges, 0, weights)
    t7 = time.perf_counter()
    tm["paths"] = tm.get("paths", 0.0) + t7 - t6
    via = {}
    tm.setdefault("reach", 0.0)
    if p.bridges and len(pos) > 1:
        H, W = belief.shape
        cells = np.stack([np.clip((pos[:, 1] / res_m).astype(np.int64), 0, H - 1),
                          np.clip((pos[:, 0] / res_m).astype(np.int64), 0, W - 1)], 1)
        cells[0] = robot_rc
        # the straight-line distance bounds the grid one from below: a node within the
        # bound of it needs no grid search
        euclid = np.linalg.norm(pos - pos[0], axis=1)
        # a tighter bound near the robot: two goals close by must compare by their true
        # distances, or a goal bridged from here and not from a step further swaps with
        # another at every step
        near = euclid <= p.bridge_near_m
        stretch = np.where(near, p.bridge_near_stretch, p.bridge_stretch)
        slack = np.where(near, p.bridge_near_slack_m, p.bridge_slack_m)
        suspect = stand[cells[:, 0], cells[:, 1]] & (dist > stretch * euclid + slack)
        if suspect.any():
            D, pred_grid = grid_distance(stand, robot_rc, cells[suspect])
            t8 = time.perf_counter()
            tm["reach"] += t8 - t7
            pairs, lengths, polys = bridge(belief, pos, cells, edges, weights, dist.copy(), D, pred_grid, res_m,
                                           stretch, slack, p.bridge_window_m)
            if len(pairs):
                have = _KeySet(edges[:, 0] * len(pos) + edges[:, 1])  # the straight edges' keys, a * n + b
                new_e, new_w = [], []
                for (a, b), w_, poly in zip(pairs.tolist(), lengths, polys):
                    key = (min(a, b), max(a, b))
                    if key[0] * len(pos) + key[1] in have or key in via:
                        continue
                    via[key] = poly if a < b else poly[::-1]
                    new_e.append(key)
                    new_w.append(w_)
                # a robot halfway along a bridge's leg keeps both of its ends
                have.update(k[0] * len(pos) + k[1] for k in via)
                for (a, b), poly in list(via.items()):
                    k = _leg_under(poly, pos[0])
                    if k < 0:
                        continue
                    for end, legs in ((a, poly[k::-1]), (b, poly[k + 1:])):
                        if end == 0 or int(end) in have:  # (0, end) has the key 0 * n + end
                            continue
                        leg = np.concatenate([pos[:1], legs])
                        via[(0, int(end))] = leg
                        have.add(int(end))
                        new_e.append((0, int(end)))
                        new_w.append(max(float(np.linalg.norm(np.diff(leg, axis=0), axis=1).sum()), 1e-9))
                if new_e:  # bridges first: an observation that runs out of edge slots keeps them
                    edges = np.concatenate([np.asarray(new_e, np.int64), edges])
                    weights = np.concatenate([np.asarray(new_w), weights])
                    dist, pred = shortest_paths(pos, edges, 0, weights)
            t7 = t8
    tm["bridges"] = tm.get("bridges", 0.0) + time.perf_counter() - t7
    return edges, weights, dist, pred, via


def homogeneous(g: HetGraph) -> HetGraph:
    """The ablation's homogeneous graph: one node type, every node ``[x, y, epsilon]``."""
    attr = np.zeros_like(g.attr)
    attr[:, 1] = np.where(g.node_type == VIEWPOINT, g.attr[:, 1], 0.0)
    return HetGraph(g.pos, np.zeros_like(g.node_type), attr, g.edges, g.robot, g.dist, g.pred, g.timings, g.dropped,
                    g.weights, g.via, g.n_fallback)


def max_edges(max_nodes: int) -> int:
    """Edge slots of an observation: 3 * max_nodes (a planar graph on N nodes has at most 3N - 6 edges)."""
    return 3 * max_nodes


def dropped_edges(g: HetGraph, max_nodes: int) -> int:
    """Edges of ``g`` beyond the observation's ``max_edges(max_nodes)`` slots (the last ones are left out)."""
    return max(0, len(g.edges) - max_edges(max_nodes))


def observation(g: HetGraph, max_nodes: int, action_mask: np.ndarray, homo: bool = False) -> dict:
    """Pack a graph into the fixed-shape observation dict (see env docstring); edges beyond
    ``max_edges(max_nodes)`` are left out (counted by ``dropped_edges``)."""
    n = g.n
    if n > max_nodes:
        raise ValueError(f"graph has {n} nodes but max_nodes is {max_nodes}")
    n_edges = max_edges(max_nodes)
    feat = np.zeros((max_nodes, NUM_FEATURES), np.float32)
    feat[:n, 0:2] = g.pos
    if homo:  # [x, y, epsilon] only (epsilon is non-zero for viewpoints alone)
        feat[:n, 3] = g.attr[:, 1]
    else:
        feat[:n, 2:4] = g.attr
    ntype = np.zeros(max_nodes, np.int64)
    ntype[:n] = 0 if homo else g.node_type
    nmask = np.zeros(max_nodes, np.int8)
    nmask[:n] = 1
    ndist = np.full(max_nodes, -1.0, np.float32)
    ndist[:n] = np.where(np.isfinite(g.dist), g.dist, -1.0)
    e = g.edges[:n_edges]
    eidx = np.zeros((2, n_edges), np.int64)
    eidx[:, : len(e)] = e.T
    emask = np.zeros(n_edges, np.int8)
    emask[: len(e)] = 1
    amask = np.zeros(max_nodes, np.int8)
    amask[:n] = action_mask[:n]
    return {
        "node_features": feat,
        "node_type": ntype,
        "node_mask": nmask,
        "node_dist": ndist,
        "edge_index": eidx,
        "edge_mask": emask,
        "action_mask": amask,
        "robot_index": np.int64(g.robot),
    }
