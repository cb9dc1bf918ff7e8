"""Maps: the ground-truth occupancy grids the robot explores.

Grid convention, used by every module of the package:

* ``grid[row, col]``; ``row`` grows with ``y`` and ``col`` with ``x``.
* The map frame has its origin at the outer corner of cell ``(0, 0)``; the centre of cell
  ``(r, c)`` is at ``x = (c + 0.5) * res_m``, ``y = (r + 0.5) * res_m`` metres.
  ``GridMap.origin_m`` is where that corner lies in the user's world frame (a ROS map's
  ``origin``); it is only used to report positions back in world coordinates.
* Image files have row 0 at the top: they are flipped on load (as ROS map_server does)
  and flipped back when drawn.
* Belief grids are ``int8`` arrays with the values ``UNKNOWN``, ``FREE``, ``OCCUPIED``.

What this module makes (in: a scene name and a seed, or a map file; out: a ``GridMap``):

* ``make_scene(scene, seed)``: the paper's three randomized scenes (sec. V-B, Table I;
  ``PAPER_SCENES``), ``"pillars"``, ``"partitions"`` and ``"maze"``, drawn so that at the
  default size their free area and scene complexity match the paper's (5491 m^2 / 1.100,
  5462 m^2 / 1.643, 3888 m^2 / 1.500); and two floor-plan scenes that are not in the
  paper (``explore_env.floorplans``): ``"office"`` (furnished rooms with 0.8-1.2 m doors
  off a network of corridors) and ``"warehouse"`` (halls of long shelf aisles, pallets,
  an office block). ``SCENES`` lists all five. ``python -m explore_env.maps`` prints the
  measured values.
* ``complexity(gm)``: the paper's scene complexity, the mean ratio of the shortest
  collision-free path to the straight-line distance between random free points.
* ``load_map(path)``: a DungeonMaps-style image (PNG, ...; colour read by luminance, as
  that dataset's code does) or a ROS map_server YAML (+ PGM/PNG; colour averaged, as
  map_server does); ``save_png`` / ``save_ros`` write them back.
* ``validate_map(gm)``, ``random_start(gm, rng)``, ``clearance_map(gm)``,
  ``largest_free_component(gm)``: checks and helpers over a ``GridMap``.

Every bad input (unknown scene, bad size, unreadable or malformed file, a start in an
obstacle, ...) raises ``ValueError`` (``FileNotFoundError`` for a missing file) whose
message names the problem and the map.

Connectivity is 4-connected everywhere in this module: a robot cannot squeeze between two
obstacle cells that touch only at a corner.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from . import caves, floorplans
from .occupancy import largest_region, two_cells_thick

try:
    import yaml
except ImportError:  # PyYAML is optional: map_server YAML files are flat enough to read by hand
    yaml = None

UNKNOWN, FREE, OCCUPIED = 0, 1, 2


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


# --------------------------------------------------------------------------- scenes

PAPER_SCENES = ("pillars", "partitions", "maze")
"""The paper's three scenes (sec. V-B, Table I)."""

SCENES = PAPER_SCENES + ("office", "warehouse", "cave")
"""Every scene ``make_scene`` draws: the paper's, the floor plans of ``floorplans`` and
the caves of ``caves``."""

DEFAULT_EXTENT_M = {"pillars": (104.2, 104.2), "partitions": (77.0, 77.0), "maze": (68.0, 64.5),
                    "office": (80.0, 60.0), "warehouse": (80.0, 60.0), "cave": (60.0, 60.0)}
"""Default (width, height) in metres, outer wall included, per scene."""

PAPER_TARGETS = {"pillars": (5491.0, 1.100), "partitions": (5462.0, 1.643), "maze": (3888.0, 1.500)}
"""Table I of the paper: (explored area m^2, complexity) per scene."""

MIN_EXTENT_M = 8.0  # smallest scene side that still holds a room and a start
MAX_RES_M = 0.5  # coarser grids cannot draw 1.5 m gaps and 2-cell walls faithfully
MAX_CELLS = 25_000_000

WALL_M = 0.4  # outer border and partition walls

# Pillars: a forest of square boxes and cylinders on a lattice of PILLAR_PITCH_M (sides in
# PILLAR_SIDE_M, centres jittered by up to PILLAR_JITTER of the pitch), each at least
# PILLAR_GAP_M from the others and the outer wall. Scattered, smaller pillars (even at 25%
# cover) give a complexity of only ~1.02-1.04; this dense forest of 1.5-2 m lanes gives 1.10.
PILLAR_PITCH_M = 7.0
PILLAR_SIDE_M = (5.0, 5.5)
PILLAR_P_ROUND = 0.1
PILLAR_JITTER = 0.03
PILLAR_GAP_M = 1.5
PILLAR_SITE_TRIES = 10

# Partitions: long walls cut the floor into bands PART_BAND_M deep; short walls split each
# band into rooms PART_ROOM_M wide, each short wall with a doorway (or, with PART_P_OPEN,
# no wall at all). Each long wall has a doorway; more are opened (at most one per stretch
# of PART_DOOR_SLOT_M, every wall its second before any its third, ...) until the room
# graph's path / straight-line ratio is PART_GRAPH_COMPLEXITY (a grid complexity of
# ~1.64). Half of the seeds run the bands along x, the others along y.
PART_BAND_M = 8.5
PART_ROOM_M = (8.0, 16.0)
PART_DOOR_M = (1.5, 3.0)
PART_DOOR_SLOT_M = 12.0
PART_P_OPEN = 0.05
PART_JITTER = 0.2
PART_GRAPH_COMPLEXITY = 1.79

# Maze: cells of MAZE_CORRIDOR_M corridors between MAZE_WALL_M walls; a perfect maze
# (randomized Kruskal), then walls opened until the cell graph's path / straight-line
# ratio is MAZE_GRAPH_COMPLEXITY (which gives a grid complexity of ~1.50 with little
# spread between seeds; opening walls at random instead spreads it by +-0.2).
MAZE_CORRIDOR_M = 5.0
MAZE_WALL_M = 0.6
MAZE_GRAPH_COMPLEXITY = 2.22


def _cells(length_m: float, res_m: float, at_least: int = 2) -> int:
    """A length in metres as a whole number of cells, at least `at_least`."""
    return max(at_least, int(math.ceil(length_m / res_m - 1e-9)))


def _check_number(value, what: str, where: str = "") -> float:
    prefix = f"{where}: " if where else ""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{prefix}{what} must be a number, got {value!r}") from None
    if not math.isfinite(number) or number <= 0:
        raise ValueError(f"{prefix}{what} must be positive and finite, got {value!r}")
    return number


def _border(h: int, w: int, t: int) -> np.ndarray:
    occ = np.zeros((h, w), dtype=bool)
    occ[:t], occ[-t:], occ[:, :t], occ[:, -t:] = True, True, True, True
    return occ


def _fill_pockets(occ: np.ndarray) -> np.ndarray:
    """Mark every free cell outside the largest 4-connected free region as occupied."""
    labels, n = ndimage.label(~occ)
    if n <= 1:
        return occ
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels != int(np.argmax(sizes))


def _pillars(rng: np.random.Generator, h: int, w: int, res: float) -> np.ndarray:
    tb = _cells(WALL_M, res)
    occ = _border(h, w, tb)
    # Cells a new pillar may not cover: within PILLAR_GAP_M of the border or a pillar.
    forbidden = _border(h, w, min(tb + _cells(PILLAR_GAP_M, res, 1), min(h, w) // 2))
    x_max, y_max = w * res, h * res
    nx = max(1, int(x_max // PILLAR_PITCH_M))
    ny = max(1, int(y_max // PILLAR_PITCH_M))
    x0, y0 = (x_max - nx * PILLAR_PITCH_M) / 2, (y_max - ny * PILLAR_PITCH_M) / 2
    sites = [(x0 + (i + 0.5) * PILLAR_PITCH_M, y0 + (j + 0.5) * PILLAR_PITCH_M)
             for j in range(ny) for i in range(nx)]
    for k in rng.permutation(len(sites)):
        for _ in range(PILLAR_SITE_TRIES):
            half = max(0.5 * rng.uniform(*PILLAR_SIDE_M), res)  # at least two cells across
            round_ = rng.random() < PILLAR_P_ROUND
            cx = sites[k][0] + rng.uniform(-PILLAR_JITTER, PILLAR_JITTER) * PILLAR_PITCH_M
            cy = sites[k][1] + rng.uniform(-PILLAR_JITTER, PILLAR_JITTER) * PILLAR_PITCH_M
            reach = 1.5 * half + PILLAR_GAP_M + res
            c0, c1 = max(0, int((cx - reach) / res)), min(w, int((cx + reach) / res) + 1)
            r0, r1 = max(0, int((cy - reach) / res)), min(h, int((cy + reach) / res) + 1)
            if c1 <= c0 or r1 <= r0:
                continue
            dx = np.abs((np.arange(c0, c1) + 0.5)[None, :] * res - cx)
            dy = np.abs((np.arange(r0, r1) + 0.5)[:, None] * res - cy)
            # Distance from each cell centre to the pillar.
            if round_:
                dist = np.hypot(dx, dy) - half
            else:
                dist = np.hypot(np.maximum(dx - half, 0), np.maximum(dy - half, 0))
            body = dist <= 0
            if body.any() and not (body & forbidden[r0:r1, c0:c1]).any():
                occ[r0:r1, c0:c1] |= body
                # Half a cell more, so that the gap holds between cell edges.
                forbidden[r0:r1, c0:c1] |= dist <= PILLAR_GAP_M + 0.5 * res
                break
    return occ


def _door(rng: np.random.Generator, res: float) -> int:
    return _cells(rng.uniform(*PART_DOOR_M), res)


def _mean_detour(points_m: np.ndarray, edges: list, n_ends: int | None = None,
                 weights: np.ndarray | None = None) -> float:
    """Mean graph-path / straight-line ratio over pairs of the first `n_ends` nodes (all
    by default) at least 10 m apart, each pair weighted by the product of its nodes'
    `weights` (areas; equal by default). points_m: (N, 2) node positions; edges: (a, b)
    index pairs, as long as the straight line between their nodes."""
    n = len(points_m)
    ends = points_m[: n if n_ends is None else n_ends]
    straight = np.hypot(*(ends[:, None, :] - ends[None, :, :]).transpose(2, 0, 1))
    far = straight >= 10.0
    if not far.any():
        return 1.0
    if not edges:
        return math.inf
    a, b = np.array(edges).T
    graph = coo_matrix((np.hypot(*(points_m[a] - points_m[b]).T), (a, b)), shape=(n, n)).tocsr()
    path = dijkstra(graph, directed=False, indices=np.arange(len(ends)))[:, : len(ends)]
    pair_w = np.ones_like(straight) if weights is None else np.outer(weights, weights)
    return float(np.average(path[far] / straight[far], weights=pair_w[far]))


def _fewest(n_candidates: int, detour_with, target: float) -> int:
    """The smallest k for which detour_with(k) <= target (detour_with never grows with
    k), by bisection; n_candidates if none reaches it."""
    lo, hi = 0, n_candidates
    while lo < hi:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if detour_with(mid) <= target else (mid + 1, hi)
    return lo


def _partitions(rng: np.random.Generator, h: int, w: int, res: float) -> np.ndarray:
    if rng.random() < 0.5:
        return _partitions(rng, w, h, res).T
    t = _cells(WALL_M, res)
    occ = _border(h, w, t)
    # Long wall k occupies rows [ys[k], ys[k] + t); band k lies between walls k and k + 1.
    n = max(1, int(round((h - t) * res / PART_BAND_M)))
    ys = np.linspace(0, h - t, n + 1)
    ys[1:-1] += rng.uniform(-PART_JITTER, PART_JITTER, n - 1) * (h - t) / n
    ys = np.round(ys).astype(int)
    for y in ys:
        occ[y:y + t] = True
    # Columns where a long wall may not open: where a short wall meets it.
    blocked = np.zeros((n + 1, w), dtype=bool)
    blocked[:, : 2 * t] = blocked[:, w - 2 * t:] = True
    room_lo, room_hi = (_cells(v, res) for v in PART_ROOM_M)
    rooms, edges = [], []  # rooms: (band, first free column, end column); edges: (a, b, door)
    for k in range(n):
        y0, y1 = ys[k], ys[k + 1] + t  # the band, its two long walls included
        start = t
        x = t + int(rng.integers(room_lo, room_hi + 1))
        while x + t + room_lo <= w - t:
            x0, x1 = x, x + t
            x += t + int(rng.integers(room_lo, room_hi + 1))
            if rng.random() < PART_P_OPEN:
                continue
            occ[y0:y1, x0:x1] = True
            blocked[k:k + 2, x0 - t:x1 + t] = True
            width = _door(rng, res)
            lo, hi = y0 + 2 * t, y1 - 2 * t - width
            a0 = int(rng.integers(lo, hi + 1)) if hi >= lo else y0 + t
            width = width if hi >= lo else y1 - y0 - 2 * t  # a shallow band: no wall
            occ[a0:a0 + width, x0:x1] = False
            rooms.append((k, start, x0))
            edges.append((len(rooms) - 1, len(rooms), (x0 + t / 2, a0 + width / 2)))
            start = x1
        rooms.append((k, start, w - t))
    # Candidate doorways in the long walls: one in each stretch of PART_DOOR_SLOT_M.
    rounds = []
    n_slots = max(1, int(round(w * res / PART_DOOR_SLOT_M)))
    for k in range(1, n):
        slots = []
        for d in range(n_slots):
            width = _door(rng, res)
            run = np.convolve(blocked[k].astype(int), np.ones(width, dtype=int), "valid")
            starts = np.flatnonzero(run == 0)  # spans [a, a + width) clear of short walls
            starts = starts[(starts >= d * w // n_slots) & (starts < (d + 1) * w // n_slots)]
            if len(starts):
                slots.append((k, int(starts[rng.integers(len(starts))]), width))
        if not slots:  # no clear span at all: open anywhere
            width = _door(rng, res)
            slots.append((k, int(rng.integers(t, w - t - width + 1)), width))
        rounds.append([slots[i] for i in rng.permutation(len(slots))])
    # Round robin: every wall gets its first doorway, then every wall its second, ...
    candidates = []
    for r in range(max(map(len, rounds), default=0)):
        this_round = [doors[r] for doors in rounds if len(doors) > r]
        candidates += [this_round[i] for i in rng.permutation(len(this_round))]

    def room_at(band, col):
        return next(i for i, (b, c0, c1) in enumerate(rooms) if b == band and c0 <= col < c1 + t)

    for k, a0, width in candidates:
        x = a0 + width / 2
        edges.append((room_at(k - 1, x), room_at(k, x), (x, ys[k] + t / 2)))
    # Rooms are rectangles, so shortest paths run straight between doorways: a graph of
    # four points per room (the quarters' centres: the ends) and the doorways, with
    # straight edges inside each room.
    ends, areas = [], []
    for b, c0, c1 in rooms:
        r0, r1 = ys[b] + t, ys[b + 1]
        for fx, fy in ((0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)):
            ends.append((c0 + fx * (c1 - c0), r0 + fy * (r1 - r0)))
            areas.append((c1 - c0) * (r1 - r0))
    points = np.array(ends + [door for _, _, door in edges]) * res
    n_fixed = len(edges) - len(candidates)

    def detour(m):  # with the short-wall doors and the first m long-wall doors
        members = [[4 * r, 4 * r + 1, 4 * r + 2, 4 * r + 3] for r in range(len(rooms))]
        for i, (a, b, _) in enumerate(edges[: n_fixed + m]):
            members[a].append(len(ends) + i)
            members[b].append(len(ends) + i)
        links = [(u, v) for nodes in members for j, u in enumerate(nodes) for v in nodes[j + 1:]]
        return _mean_detour(points, links, n_ends=len(ends), weights=np.array(areas, float))

    m = max(len(rounds), _fewest(len(candidates), detour, PART_GRAPH_COMPLEXITY))
    for k, a0, width in candidates[:m]:
        occ[ys[k]:ys[k] + t, a0:a0 + width] = False
    return occ


def _maze(rng: np.random.Generator, h: int, w: int, res: float) -> np.ndarray:
    t = _cells(MAZE_WALL_M, res)
    pitch_m = MAZE_CORRIDOR_M + MAZE_WALL_M
    nx = max(1, int(((w - t) * res) // pitch_m))
    ny = max(1, int(((h - t) * res) // pitch_m))
    xs = np.round(np.linspace(0, w - t, nx + 1)).astype(int)
    ys = np.round(np.linspace(0, h - t, ny + 1)).astype(int)
    # walls_v[j, i]: wall between cell (i-1, j) and (i, j); walls_h[j, i]: (i, j-1)-(i, j).
    walls_v = np.ones((ny, nx + 1), dtype=bool)
    walls_h = np.ones((ny + 1, nx), dtype=bool)
    parent = list(range(nx * ny))

    def root(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    edges = [(walls_v, j, i, j * nx + i - 1, j * nx + i) for j in range(ny) for i in range(1, nx)]
    edges += [(walls_h, j, i, (j - 1) * nx + i, j * nx + i)
              for j in range(1, ny) for i in range(nx)]
    for k in rng.permutation(len(edges)):  # randomized Kruskal: a perfect maze
        walls, j, i, a, b = edges[k]
        if root(a) != root(b):
            parent[root(a)] = root(b)
            walls[j, i] = False
    # Braid: open interior walls in a random order (one wall of each dead end first, then
    # the others) until the corridor graph's complexity falls to MAZE_GRAPH_COMPLEXITY.
    order = []
    for k in rng.permutation(nx * ny):
        j, i = divmod(int(k), nx)
        sides = [(walls_v, j, i), (walls_v, j, i + 1), (walls_h, j, i), (walls_h, j + 1, i)]
        closed = [(walls, a, b) for walls, a, b in sides if walls[a, b]]
        inner = [(walls, a, b) for walls, a, b in closed
                 if (walls is walls_v and 0 < b < nx) or (walls is walls_h and 0 < a < ny)]
        if len(closed) == 3 and inner:
            walls, a, b = inner[int(rng.integers(len(inner)))]
            walls[a, b] = False
            order.append((walls, a, b))
    rest = [(walls_v, j, i) for j, i in np.argwhere(walls_v[:, 1:-1]) + (0, 1)]
    rest += [(walls_h, j, i) for j, i in np.argwhere(walls_h[1:-1, :]) + (1, 0)]
    order += [rest[k] for k in rng.permutation(len(rest))]
    for walls, a, b in order:
        walls[a, b] = True
    ids = np.arange(nx * ny).reshape(ny, nx)
    centres = np.stack(np.meshgrid((xs[:-1] + xs[1:] + t) / 2, (ys[:-1] + ys[1:] + t) / 2), -1)

    def detour(m):  # with the first m walls of `order` open
        for walls, a, b in order[:m]:
            walls[a, b] = False
        open_v, open_h = ~walls_v[:, 1:-1], ~walls_h[1:-1, :]
        links = list(zip(ids[:, :-1][open_v], ids[:, 1:][open_v]))
        links += list(zip(ids[:-1, :][open_h], ids[1:, :][open_h]))
        for walls, a, b in order[:m]:
            walls[a, b] = True
        return _mean_detour(centres.reshape(-1, 2) * res, links)

    for walls, a, b in order[: _fewest(len(order), detour, MAZE_GRAPH_COMPLEXITY)]:
        walls[a, b] = False
    occ = np.zeros((h, w), dtype=bool)
    for j, i in np.argwhere(walls_v):
        occ[ys[j]:ys[j + 1] + t, xs[i]:xs[i] + t] = True
    for j, i in np.argwhere(walls_h):
        occ[ys[j]:ys[j] + t, xs[i]:xs[i + 1] + t] = True
    return occ


_GENERATORS = {"pillars": _pillars, "partitions": _partitions, "maze": _maze,
               "office": floorplans.office, "warehouse": floorplans.warehouse, "cave": caves.cave}


def make_scene(
    scene: str,
    seed: int,
    width_m: float | None = None,
    height_m: float | None = None,
    res_m: float = 0.2,
) -> GridMap:
    """Draw one of the paper's randomized scenes (sec. V-B) or a floor-plan scene.

    scene: one of ``SCENES``: the paper's ``"pillars"`` (a forest of 5 m boxes and
        cylinders with 1.5-2 m lanes between them), ``"partitions"`` (rows of rooms, walls
        with 1.5-3 m doorways) or ``"maze"`` (5 m corridors between walls, with loops);
        or ``"office"`` (rooms 2-6 m across, with furniture and 0.8-1.2 m doors, off
        1.5-3 m corridors) or ``"warehouse"`` (one to three halls joined by 1-2 m
        openings: shelf rows 0.8-1.2 m deep along 1.5-3 m aisles, pallets, an office
        block); see ``explore_env.floorplans``; or ``"cave"`` (a cellular-automaton cave,
        organic walls; ``explore_env.caves``).
    seed: the only source of randomness; equal arguments give an identical map.
    width_m, height_m: extent in metres, outer wall included (``DEFAULT_EXTENT_M`` when
        None; for the paper's scenes the defaults give the paper's free area).
    res_m: cell size in metres, in (0, 0.5].

    Walls and pillars are at least two cells thick, the map is closed by an outer wall
    and its free space is one 4-connected region. In the paper's scenes passages are at
    least 1.5 m wide; in ``"office"`` and ``"warehouse"`` doors are 0.8-1.2 m (up to 1.5 m
    on cells coarser than 0.4 m, so that the robot passes on the grid) and every
    place where a robot of radius 0.25 m fits is reachable with that clearance. The
    start is a random free cell with 0.5 m clearance.
    """
    if scene not in SCENES:
        raise ValueError(f"unknown scene {scene!r}; valid scenes: {', '.join(SCENES)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    default_w, default_h = DEFAULT_EXTENT_M[scene]
    width_m = _check_number(default_w if width_m is None else width_m, "width_m")
    height_m = _check_number(default_h if height_m is None else height_m, "height_m")
    res_m = _check_number(res_m, "res_m")
    if res_m > MAX_RES_M:
        raise ValueError(f"res_m must be at most {MAX_RES_M} m for a generated scene, got {res_m}")
    if min(width_m, height_m) < MIN_EXTENT_M:
        raise ValueError(
            f"width_m and height_m must be at least {MIN_EXTENT_M} m, got {width_m} x {height_m}"
        )
    h, w = int(round(height_m / res_m)), int(round(width_m / res_m))
    if h * w > MAX_CELLS:
        raise ValueError(f"a {width_m} x {height_m} m map at {res_m} m has {h * w} cells "
                         f"(more than {MAX_CELLS}); use a coarser res_m")
    rng = np.random.default_rng(seed)
    occ = _fill_pockets(two_cells_thick(_GENERATORS[scene](rng, h, w, res_m)))
    gm = GridMap(occ, res_m, name=f"{scene}-{seed}",
                 meta={"scene": scene, "seed": int(seed), "extent_m": (width_m, height_m)})
    gm.start_xy = random_start(gm, rng, clearance_m=0.5)
    validate_map(gm)
    return gm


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


def random_start(gm: GridMap, rng, clearance_m: float = 0.5) -> tuple[float, float]:
    """A random free cell centre (map-frame metres) with at least `clearance_m` to the
    nearest obstacle, in the largest free region. rng: a Generator or a seed."""
    rng = np.random.default_rng(rng)
    ok = largest_free_component(gm) & (clearance_map(gm) >= clearance_m - 1e-9)
    cells = np.argwhere(ok)
    if len(cells) == 0:
        raise ValueError(
            f"{gm.name}: no free cell with clearance >= {clearance_m} m in the largest free "
            "region; the map has no room for a start"
        )
    x, y = gm.cell_to_xy(cells[rng.integers(len(cells))])
    return (float(x), float(y))


SEALED_SHARE = 0.1  # a start whose region is under this share of the largest is sealed off


def validate_map(gm: GridMap, robot_radius_m: float = 0.25) -> None:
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
    _check_number(gm.res_m, "resolution res_m", name)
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

def _grid_graph(free: np.ndarray):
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
    grid_res_m: float = 0.2,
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
    n_pairs = int(_check_number(n_pairs, "n_pairs"))
    rng = np.random.default_rng(seed)
    f = max(1, int(grid_res_m / gm.res_m + 1e-9))
    free = gm.free
    if f > 1:
        h, w = free.shape
        free = np.pad(free, ((0, -h % f), (0, -w % f)), constant_values=False)
        free = free.reshape(free.shape[0] // f, f, free.shape[1] // f, f).all(axis=(1, 3))
    res = gm.res_m * f
    if min_dist_m is None:
        min_dist_m = min(10.0, 0.2 * math.hypot(free.shape[0] * res, free.shape[1] * res))
    graph, cells = _grid_graph(free)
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


# --------------------------------------------------------------------------- files

IMAGE_EXTS = (".png", ".pgm", ".ppm", ".bmp", ".gif", ".jpg", ".jpeg", ".tif", ".tiff")
YAML_EXTS = (".yaml", ".yml")

# DungeonMaps grey levels (as in the ARiADNE / DungeonMaps datasets).
PNG_OCCUPIED, PNG_FREE, PNG_START = 127, 195, 208
PNG_FREE_ABOVE = 150
# skimage.color.rgb2gray's weights for R, G, B: how the DungeonMaps code reads colour.
LUMINANCE_WEIGHTS = np.array([0.2125, 0.7154, 0.0721])


def _read_grey(path: Path, where: Path | None = None, colour: str = "mean") -> np.ndarray:
    """An image file as an (H, W) float array of grey levels in [0, 255], row 0 at the top.
    Colour becomes grey by ``colour``: ``"mean"`` averages R, G, B (as ROS map_server
    does); ``"luminance"`` reads it as the DungeonMaps code does,
    ``(skimage.io.imread(path, as_gray=True) * 255).astype(int)``: the weighted sum
    0.2125 R + 0.7154 G + 0.0721 B (``skimage.color.rgb2gray``) cut to a whole number
    (so (255, 216, 0) is 208 and (195, 195, 194) is 194; a hair of slack keeps a grey
    pixel (v, v, v) at v despite rounding error). Alpha is ignored; grey images are not
    converted; 16-bit images are scaled to 8 bits."""
    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode in ("P", "PA", "CMYK", "YCbCr", "LAB", "HSV"):
                im = im.convert("RGB")
                mode = "RGB"
            arr = np.asarray(im)
    except FileNotFoundError:
        raise
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError,
            Image.DecompressionBombError) as e:
        named = f"{path}" if where is None else f"{path} (named in {where})"
        raise ValueError(f"{named}: cannot read the image: {e}") from None
    arr = arr.astype(np.float64)
    if arr.ndim == 3 and arr.shape[2] == 2:  # LA: the grey channel
        arr = arr[..., 0]
    elif arr.ndim == 3 and colour == "luminance":  # RGB(A), as skimage's rgb2gray * 255
        arr = np.floor(arr[..., :3] @ LUMINANCE_WEIGHTS + 1e-6)
    elif arr.ndim == 3:  # RGB(A): the mean of R, G, B
        arr = arr[..., :3].mean(axis=2)
    elif mode == "1":
        arr = arr * 255.0
    elif mode.startswith("I;16") or (mode == "I" and arr.max(initial=0) > 255):
        arr = arr / 257.0  # 16-bit (a 16-bit PGM opens as mode I)
    if arr.ndim != 2 or min(arr.shape) < 1:
        raise ValueError(f"{path}: the image is empty or not 2-D (shape {arr.shape})")
    return arr


def _read_dungeon_image(path: Path):
    grey = np.rint(_read_grey(path, colour="luminance"))[::-1]  # row 0 = bottom of the image
    occupied = grey <= PNG_FREE_ABOVE
    start_block = np.argwhere(grey == PNG_START)
    start_rc = None
    if len(start_block):
        centroid = start_block.mean(axis=0)
        start_rc = start_block[np.argmin(((start_block - centroid) ** 2).sum(axis=1))]
    return occupied, start_rc


def _parse_flat_yaml(text: str) -> dict:
    """``key: value`` lines with numbers, strings and ``[a, b, c]`` lists (no PyYAML)."""

    def scalar(v: str):
        v = v.strip().strip("'\"")
        for kind in (int, float):
            try:
                return kind(v)
            except ValueError:
                pass
        return v

    data = {}
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, value = line.partition(":")
        if not sep or not key.strip():
            raise ValueError(f"line {n}: expected 'key: value', got {line!r}")
        value = value.strip()
        if value.startswith("[") and value.endswith("]"):
            data[key.strip()] = [scalar(v) for v in value[1:-1].split(",") if v.strip()]
        else:
            data[key.strip()] = scalar(value)
    return data


def _read_ros(path: Path, res_m: float | None):
    errors = (OSError, UnicodeDecodeError, ValueError) + ((yaml.YAMLError,) if yaml else ())
    try:
        text = path.read_text()
        data = yaml.safe_load(text) if yaml is not None else _parse_flat_yaml(text)
    except errors as e:
        raise ValueError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a YAML mapping with keys image, resolution, origin")
    missing = [k for k in ("image", "resolution", "origin") if k not in data]
    if missing:
        raise ValueError(f"{path}: missing YAML key(s): {', '.join(missing)}")
    resolution = _check_number(data["resolution"], "resolution", str(path))
    origin = data["origin"]
    if (not isinstance(origin, (list, tuple)) or len(origin) not in (2, 3)
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in origin)):
        raise ValueError(f"{path}: origin must be a list [x, y, yaw] of numbers, got {origin!r}")
    negate = data.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise ValueError(f"{path}: negate must be 0 or 1, got {negate!r}")
    thresholds = []
    for key, default in (("occupied_thresh", 0.65), ("free_thresh", 0.196)):
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 1:
            raise ValueError(f"{path}: {key} must be a number in [0, 1], got {value!r}")
        thresholds.append(float(value))
    occupied_thresh, free_thresh = thresholds
    if free_thresh > occupied_thresh:
        raise ValueError(
            f"{path}: free_thresh {free_thresh} is above occupied_thresh {occupied_thresh}"
        )
    mode = data.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise ValueError(f"{path}: mode must be trinary, scale or raw, got {mode!r}")
    if not isinstance(data["image"], str) or not data["image"]:
        raise ValueError(f"{path}: image must be a file name, got {data['image']!r}")
    image = Path(data["image"])
    if not image.is_absolute():
        image = path.parent / image
    if not image.is_file():
        raise FileNotFoundError(f"{path}: image file not found: {image}")
    grey = _read_grey(image, where=path)[::-1]
    if mode == "raw":  # pixel values are occupancy percentages; above 100 is unknown
        p = np.where(grey <= 100, grey / 100.0, (free_thresh + occupied_thresh) / 2)
    else:
        p = grey / 255.0 if negate else (255.0 - grey) / 255.0
    # map_server: p > occupied_thresh occupied, p < free_thresh free, otherwise unknown.
    # Unknown cells are not explorable, so they join the occupied ones.
    occupied = ~(p < free_thresh)
    start = data.get("start_xy")
    if start is not None:
        if (not isinstance(start, (list, tuple)) or len(start) != 2
                or not all(isinstance(v, (int, float)) for v in start)):
            raise ValueError(f"{path}: start_xy must be a list [x, y] of numbers, got {start!r}")
        start = (float(start[0]), float(start[1]))
    meta = {
        "image": str(image), "negate": int(negate), "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh, "mode": mode,
        "origin_yaw": float(origin[2]) if len(origin) == 3 else 0.0,
        "unknown_cells": int(((p >= free_thresh) & (p <= occupied_thresh)).sum()),
    }
    res = resolution if res_m is None else res_m
    return occupied, res, (float(origin[0]), float(origin[1])), start, meta


def load_map(
    path,
    res_m: float | None = None,
    seed: int | None = None,
    start_xy=None,
    *,
    robot_radius_m: float = 0.25,
) -> GridMap:
    """Read a map file into a validated GridMap (rows flipped: row 0 = image bottom).

    * Grey images (``.png``, ``.pgm``, ``.bmp``, ``.jpg``, ``.tif``, ...) in the
      DungeonMaps convention: values above 150 are free (195 free, 208 a start block),
      the rest occupied (127). Colour images (the dataset's own files are RGBA: occupied
      (127, 127, 127), free (195, 195, 194), start (255, 216, 0)) are read by luminance as
      that dataset's code does (``rgb2gray`` * 255, cut to a whole number: 127, 194, 208;
      alpha ignored). The start is the cell of the 208 block nearest its centroid.
      ``res_m`` defaults to 0.2 m; origin (0, 0).
    * ROS map_server ``.yaml``/``.yml``: keys ``image`` (relative to the YAML's folder),
      ``resolution``, ``origin`` [x, y, yaw] (required), ``negate``, ``occupied_thresh``,
      ``free_thresh``, ``mode`` (trinary, scale or raw; default trinary). A colour image
      is averaged over R, G, B (as map_server does). A cell is free
      when its occupancy p = (255 - v) / 255 (v / 255 with negate; v / 100 in raw mode)
      is below ``free_thresh``; occupied and unknown cells are both obstacles (unknown is
      not explorable). ``origin`` gives ``origin_m``; its yaw is kept in ``meta`` and not
      applied. ``res_m``, if given, overrides the YAML's resolution (it rescales the map).
      An optional ``start_xy: [x, y]`` key (map-frame metres, written by ``save_ros``)
      sets the start.

    start_xy: map-frame metres; overrides any start in the file. Otherwise, with no start
    in the file, a seeded random free cell with 0.5 m clearance when ``seed`` is given,
    else None (the environment draws one).

    Raises FileNotFoundError for a missing file and ValueError, naming the file and the
    problem, for anything else wrong (see ``validate_map``).
    """
    path = Path(os.fspath(path))
    if not path.exists():
        raise FileNotFoundError(f"map file not found: {path}")
    if not path.is_file():
        raise ValueError(f"{path}: not a file")
    if res_m is not None:
        res_m = _check_number(res_m, "res_m", str(path))
    ext = path.suffix.lower()
    file_start = None
    if ext in YAML_EXTS:
        occupied, res, origin, file_start, meta = _read_ros(path, res_m)
        meta["format"] = "ros"
    elif ext in IMAGE_EXTS:
        occupied, start_rc = _read_dungeon_image(path)
        res, origin, meta = (0.2 if res_m is None else res_m), (0.0, 0.0), {"format": "dungeon"}
        if start_rc is not None:
            file_start = ((start_rc[1] + 0.5) * res, (start_rc[0] + 0.5) * res)
    else:
        raise ValueError(
            f"{path}: unsupported map file extension {path.suffix!r}; "
            f"use one of {', '.join(IMAGE_EXTS + YAML_EXTS)}"
        )
    gm = GridMap(np.ascontiguousarray(occupied), float(res), origin_m=origin, name=str(path),
                 meta=meta)
    if not gm.free.any():
        raise ValueError(f"{path}: the map has no free cell")
    if start_xy is not None:
        gm.start_xy = start_xy
    elif file_start is not None:
        gm.start_xy = file_start
    elif seed is not None:
        gm.start_xy = random_start(gm, seed, clearance_m=0.5)
    validate_map(gm, robot_radius_m)
    if gm.start_xy is not None:
        gm.start_xy = (float(gm.start_xy[0]), float(gm.start_xy[1]))
    return gm


def _start_block(gm: GridMap) -> np.ndarray:
    """(H, W) bool: a 3x3 block around the start cell if all free, else the start cell."""
    block = np.zeros(gm.shape, dtype=bool)
    if gm.start_xy is None:
        return block
    r, c = gm.xy_to_cell(gm.start_xy)
    h, w = gm.shape
    if 1 <= r < h - 1 and 1 <= c < w - 1 and gm.free[r - 1:r + 2, c - 1:c + 2].all():
        block[r - 1:r + 2, c - 1:c + 2] = True
    elif 0 <= r < h and 0 <= c < w and gm.free[r, c]:
        block[r, c] = True
    return block


def save_png(gm: GridMap, path) -> None:
    """Write `gm` as a DungeonMaps grey PNG (127 occupied, 195 free, a 208 start block),
    row 0 at the top. The resolution and origin are not stored."""
    path = Path(os.fspath(path))
    if path.suffix.lower() != ".png":
        raise ValueError(f"{path}: save_png writes .png files")
    img = np.where(gm.occupied, PNG_OCCUPIED, PNG_FREE).astype(np.uint8)
    img[_start_block(gm)] = PNG_START
    Image.fromarray(img[::-1]).save(path)


def save_ros(gm: GridMap, yaml_path) -> None:
    """Write `gm` as a ROS map_server map: ``<name>.yaml`` and ``<name>.pgm`` beside it
    (trinary: 0 occupied, 254 free). The start, if set, goes in a ``start_xy`` key."""
    yaml_path = Path(os.fspath(yaml_path))
    if yaml_path.suffix.lower() not in YAML_EXTS:
        raise ValueError(f"{yaml_path}: save_ros writes .yaml or .yml files")
    pgm = yaml_path.with_suffix(".pgm")
    Image.fromarray(np.where(gm.occupied, 0, 254).astype(np.uint8)[::-1]).save(pgm)
    lines = [
        f"image: {pgm.name}",
        "mode: trinary",
        f"resolution: {float(gm.res_m)!r}",
        f"origin: [{float(gm.origin_m[0])!r}, {float(gm.origin_m[1])!r}, "
        f"{float(gm.meta.get('origin_yaw', 0.0))!r}]",
        "negate: 0",
        "occupied_thresh: 0.65",
        "free_thresh: 0.196",
    ]
    if gm.start_xy is not None:
        lines.append(f"start_xy: [{float(gm.start_xy[0])!r}, {float(gm.start_xy[1])!r}]")
    yaml_path.write_text("\n".join(lines) + "\n")


# --------------------------------------------------------------------------- table

if __name__ == "__main__":
    import time

    print("scene       seed  free_m2  complexity  make_scene_s  complexity_s")
    for scene in SCENES:
        areas, values = [], []
        for seed in range(5):
            t0 = time.perf_counter()
            gm = make_scene(scene, seed)
            t1 = time.perf_counter()
            value = complexity(gm)
            t2 = time.perf_counter()
            areas.append(gm.free.sum() * gm.res_m ** 2)
            values.append(value)
            print(f"{scene:<11} {seed:>4}  {areas[-1]:7.0f}  {value:10.3f}"
                  f"  {t1 - t0:12.2f}  {t2 - t1:12.2f}")
        paper = ""
        if scene in PAPER_TARGETS:
            area_ref, value_ref = PAPER_TARGETS[scene]
            paper = f"   (paper: {area_ref:.0f} m^2, {value_ref:.3f})"
        print(f"{scene:<11} mean  {np.mean(areas):7.0f}  {np.mean(values):10.3f}{paper}")
