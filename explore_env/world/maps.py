"""Maps: the ground-truth occupancy grids the robot explores, and the checks over them.

Grid convention, used by every module of the package:

* ``grid[row, col]``; ``row`` grows with ``y`` and ``col`` with ``x``.
* The map frame has its origin at the outer corner of cell ``(0, 0)``; the centre of cell
  ``(r, c)`` is at ``x = (c + 0.5) * res_m``, ``y = (r + 0.5) * res_m`` metres.
  ``GridMap.origin_m`` is where that corner lies in the user's world frame (a ROS map's
  ``origin``); it is only used to report positions back in world coordinates.
* Image files have row 0 at the top: they are flipped on load (as ROS map_server does)
  and flipped back when drawn.
* Belief grids are ``int8`` arrays with the values ``UNKNOWN``, ``FREE``, ``OCCUPIED``.

What this module holds (in: a ``GridMap``):

* ``GridMap``: an occupancy grid with its resolution, start and origin.
* ``validate_map(gm)``, ``random_start(gm, rng)``, ``clearance_map(gm)``,
  ``largest_free_component(gm)``: checks and helpers over a ``GridMap``.
* ``complexity(gm)``: the paper's scene complexity, the mean ratio of the shortest
  collision-free path to the straight-line distance between random free points.

Scenes are drawn by ``explore_env.world.scenes`` (``make_scene``); map files are read and
written by ``explore_env.world.mapio`` (``load_map``, ``save_png``, ``save_ros``).

Every bad map (no free cell, no room for the robot, a start in an obstacle, ...) raises
``ValueError`` whose message names the problem and the map.

Free regions here are 4-connected (``largest_free_component``, the sealed-off check of
``validate_map``); the path graph of ``complexity`` is 8-connected but steps diagonally
only where both side cells are free. Either way a robot cannot squeeze between two
obstacle cells that touch only at a corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .grid import FREE, OCCUPIED, ROBOT_RADIUS_M, UNKNOWN, cells_at_most  # noqa: F401  (the cell codes live in grid)
from .occupancy import largest_region
from .specs import GRID, positive


@dataclass
class GridMap:
    """A ground-truth map.

    occupied: (H, W) bool, True where a cell is an obstacle (or outside the mapped area).
    res_m: cell edge length in metres.
    start_xy: robot start in map-frame metres, or None to draw one at random.
    origin_m: world (x, y) of the map frame's origin, metres.
    name: a label for logs and tables.
    """

    occupied: np.ndarray
    res_m: float
    start_xy: tuple[float, float] | None = None
    origin_m: tuple[float, float] = (0.0, 0.0)
    name: str = "map"
    meta: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    @property
    def free(self) -> np.ndarray:
        return ~self.occupied

    def cell_to_xy(self, rc) -> np.ndarray:
        """(…, 2) integer (row, col) -> (…, 2) map-frame (x, y) metres of cell centres."""
        rc = np.asarray(rc, dtype=np.float64)
        return np.stack([(rc[..., 1] + 0.5) * self.res_m, (rc[..., 0] + 0.5) * self.res_m], -1)

    def xy_to_cell(self, xy) -> np.ndarray:
        """(…, 2) map-frame (x, y) metres -> (…, 2) integer (row, col) (not clipped)."""
        xy = np.asarray(xy, dtype=np.float64)
        return np.stack(
            [np.floor(xy[..., 1] / self.res_m), np.floor(xy[..., 0] / self.res_m)], -1
        ).astype(np.int64)


# --------------------------------------------------------------------------- checks

def clearance_map(gm: GridMap) -> np.ndarray:
    """(H, W) float metres: distance from each free cell's centre to the nearest obstacle
    cell's edge (cells beyond the map count as obstacles); 0 on obstacles."""
    padded = np.pad(~np.asarray(gm.occupied, dtype=bool), 1, constant_values=False)
    edt = ndimage.distance_transform_edt(padded)[1:-1, 1:-1]
    return np.where(edt > 0, (edt - 0.5) * gm.res_m, 0.0)


def largest_free_component(gm: GridMap) -> np.ndarray:
    """(H, W) bool: the largest 4-connected region of free cells."""
    return largest_region(gm.free)


START_CLEARANCE_M = 0.5  # a drawn start's least clearance (generated scenes, maps without a start)


def start_cells(gm: GridMap, clearance_m: float = START_CLEARANCE_M) -> np.ndarray:
    """(H, W) bool: the cells a start may be drawn on, those of the largest free region with at least
    `clearance_m` to the nearest obstacle."""
    return largest_free_component(gm) & (clearance_map(gm) >= clearance_m - 1e-9)


def random_start(gm: GridMap, rng, clearance_m: float = START_CLEARANCE_M) -> tuple[float, float]:
    """A random free cell centre (map-frame metres) among `start_cells`. rng: a Generator or a seed."""
    rng = np.random.default_rng(rng)
    cells = np.argwhere(start_cells(gm, clearance_m))
    if len(cells) == 0:
        raise ValueError(
            f"{gm.name}: no free cell with clearance >= {clearance_m} m in the largest free "
            "region; the map has no room for a start"
        )
    x, y = gm.cell_to_xy(cells[rng.integers(len(cells))])
    return (float(x), float(y))


SEALED_SHARE = 0.1  # a start whose region is under this share of the largest is sealed off


def validate_map(gm: GridMap, robot_radius_m: float = ROBOT_RADIUS_M) -> None:
    """Raise ValueError, naming `gm.name` and the problem, unless `gm` is explorable:
    a 2-D bool grid, a positive resolution, some free cell where a robot of
    `robot_radius_m` fits, and a start (if set) inside the map, in free space, with
    clearance >= `robot_radius_m`, and not sealed off: the places the robot can stand
    and reach from it (4-connected, clearance >= `robot_radius_m`) are at least
    ``SEALED_SHARE`` of the largest such region of the map."""
    name = gm.name
    occ = gm.occupied
    if not isinstance(occ, np.ndarray) or occ.dtype != bool or occ.ndim != 2:
        raise ValueError(f"{name}: occupied must be a 2-D bool array, got "
                         f"{getattr(occ, 'dtype', type(occ))} with shape {np.shape(occ)}")
    if min(occ.shape) < 1:
        raise ValueError(f"{name}: the map is empty (shape {occ.shape})")
    positive(gm.res_m, "resolution res_m", name, text=True)
    if robot_radius_m < 0:
        raise ValueError(f"{name}: robot_radius_m must be >= 0, got {robot_radius_m}")
    if not np.all(np.isfinite(np.asarray(gm.origin_m, dtype=float))) or len(gm.origin_m) != 2:
        raise ValueError(f"{name}: origin_m must be two finite numbers, got {gm.origin_m!r}")
    if not gm.free.any():
        raise ValueError(f"{name}: the map has no free cell")
    clearance = clearance_map(gm)
    if clearance.max() < robot_radius_m - 1e-9:
        raise ValueError(
            f"{name}: no free cell has clearance >= the robot radius {robot_radius_m} m "
            f"(widest free spot: {clearance.max():.2f} m); the free space is too small for "
            "the robot"
        )
    if gm.start_xy is None:
        return
    try:
        x, y = (float(v) for v in gm.start_xy)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: start_xy must be two numbers, got {gm.start_xy!r}") from None
    h, w = occ.shape
    if not (math.isfinite(x) and math.isfinite(y)
            and 0 <= x < w * gm.res_m and 0 <= y < h * gm.res_m):
        raise ValueError(
            f"{name}: start ({x:.2f}, {y:.2f}) m is outside the map "
            f"(x in [0, {w * gm.res_m:.2f}), y in [0, {h * gm.res_m:.2f}))"
        )
    r, c = gm.xy_to_cell((x, y))
    if occ[r, c]:
        raise ValueError(f"{name}: start ({x:.2f}, {y:.2f}) m is inside an obstacle")
    if clearance[r, c] < robot_radius_m - 1e-9:
        raise ValueError(
            f"{name}: start ({x:.2f}, {y:.2f}) m has clearance {clearance[r, c]:.2f} m, less "
            f"than the robot radius {robot_radius_m} m: start region too small for the robot"
        )
    # a start sealed off: the robot can stand in much more of the map than it can reach
    labels, n = ndimage.label(clearance >= robot_radius_m - 1e-9)
    if n > 1:
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        own, most = int(sizes[labels[r, c]]), int(sizes.max())
        if own < SEALED_SHARE * most:
            a = gm.res_m ** 2
            raise ValueError(
                f"{name}: start ({x:.2f}, {y:.2f}) m is sealed off: a robot of radius {robot_radius_m} m "
                f"can reach {own * a:.1f} m^2 from it, against {most * a:.1f} m^2 in the map's largest "
                "region; move the start or open a door to the rest of the map"
            )


# --------------------------------------------------------------------------- complexity

def grid_graph(free: np.ndarray):
    """The 8-connected graph of free cells (diagonal steps only where both side cells are
    free: no corner cutting), as a CSR matrix over the cells of np.argwhere(free)."""
    h, w = free.shape
    cells = np.argwhere(free)
    index = np.full((h, w), -1, dtype=np.int64)
    index[free] = np.arange(len(cells))
    rows, cols, weights = [], [], []
    for dr, dc, cost in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2)), (1, -1, math.sqrt(2))):
        c_lo, c_hi = max(0, -dc), w - max(0, dc)  # steps (r, c) -> (r + dr, c + dc)
        ok = free[: h - dr, c_lo:c_hi] & free[dr:, c_lo + dc:c_hi + dc]
        if dr and dc:
            ok &= free[: h - dr, c_lo + dc:c_hi + dc] & free[dr:, c_lo:c_hi]
        r, c = np.nonzero(ok)
        c = c + c_lo
        rows.append(index[r, c])
        cols.append(index[r + dr, c + dc])
        weights.append(np.full(len(r), cost))
    n = len(cells)
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(n, n)).tocsr()
    return graph, cells


def complexity(
    gm: GridMap,
    n_pairs: int = 2000,
    seed: int = 0,
    *,
    min_dist_m: float | None = None,
    grid_res_m: float = GRID.res_m,
    max_sources: int = 64,
    octile: bool = True,
) -> float:
    """The paper's scene complexity (sec. V-B): the mean, over random pairs of free
    points, of shortest collision-free path length / straight-line distance.

    Pairs: n_pairs pairs of free cells in the same connected region whose straight-line
    distance is at least `min_dist_m` (default: 10 m, or 20% of the map diagonal on maps
    smaller than 50 m across), so that short hops do not dominate: up to `max_sources`
    random sources (one Dijkstra each), each with an equal share of random targets. The
    estimate's spread over `seed` is about +-0.02 on the default scenes (+-0.04 with 200
    pairs); it takes about a second on a default-size map.

    Path: Dijkstra on the 8-connected free-cell graph (diagonal steps only where both side
    cells are free), on a copy coarsened to about `grid_res_m` when the map is finer (a
    coarse cell is free only if all its cells are). An 8-connected path overestimates a
    straight line by up to 8% (its octile metric), so each path length is divided by the
    octile distance between its ends rather than the Euclidean one: an empty room scores
    exactly 1.0, and paths that bend are measured within a few percent (against exact
    shortest paths around a wall: +0.02 at 0.2 m cells, +0.03 at 0.4 m, exact at 0.1 m;
    coarser grids also narrow passages, so the default keeps 0.2 m). ``octile=False``
    divides by the Euclidean distance instead (the raw ratio, ~1.05 in an empty room).
    """
    n_pairs = int(positive(n_pairs, "n_pairs", text=True))
    rng = np.random.default_rng(seed)
    f = max(1, cells_at_most(grid_res_m, gm.res_m))
    free = gm.free
    if f > 1:
        h, w = free.shape
        free = np.pad(free, ((0, -h % f), (0, -w % f)), constant_values=False)
        free = free.reshape(free.shape[0] // f, f, free.shape[1] // f, f).all(axis=(1, 3))
    res = gm.res_m * f
    if min_dist_m is None:
        min_dist_m = min(10.0, 0.2 * math.hypot(free.shape[0] * res, free.shape[1] * res))
    graph, cells = grid_graph(free)
    n = len(cells)
    if n < 2:
        raise ValueError(f"{gm.name}: too few free cells to measure complexity")
    n_src = min(n_pairs, max_sources)
    # Sources spread over the map (one random cell in each tile of a ~sqrt(n_src)^2
    # grid: far less spread than uniform draws), then uniform draws as spares.
    g = max(1, math.isqrt(n_src))
    shuffled = rng.permutation(n)
    tile = (cells[shuffled, 0] * g // free.shape[0]) * g + cells[shuffled, 1] * g // free.shape[1]
    spread = shuffled[np.unique(tile, return_index=True)[1]]
    sources = np.concatenate([rng.permutation(spread), shuffled[: 3 * n_src]])
    ratios, used = [], 0
    for s in sources:
        if used == n_src:
            break
        d = np.abs(cells - cells[s])
        euclid = np.hypot(d[:, 0], d[:, 1])
        cand = np.nonzero(euclid * res >= min_dist_m)[0]
        dist = dijkstra(graph, directed=False, indices=s)
        cand = cand[np.isfinite(dist[cand])]
        if len(cand) == 0:
            continue
        k = n_pairs // n_src + (used < n_pairs % n_src)
        t = cand[rng.integers(len(cand), size=k)]
        if octile:
            straight = d[t].max(axis=1) + (math.sqrt(2) - 1) * d[t].min(axis=1)
        else:
            straight = euclid[t]
        ratios.append(dist[t] / straight)
        used += 1
    if not ratios:
        raise ValueError(
            f"{gm.name}: no pair of connected free points is {min_dist_m:.1f} m apart"
        )
    return float(np.concatenate(ratios).mean())
