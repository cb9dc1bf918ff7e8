"""Scenes: the randomized maps ``make_scene`` draws (in: a scene name and a seed; out: a
``GridMap``, in the grid convention of ``explore_env.world.maps``).

* The paper's three randomized scenes (sec. V-B, Table I; ``PAPER_SCENES``),
  ``"pillars"``, ``"partitions"`` and ``"maze"``, drawn so that at the default size their
  free area and scene complexity match the paper's (5491 m^2 / 1.100, 5462 m^2 / 1.643,
  3888 m^2 / 1.500).
* Two floor-plan scenes that are not in the paper: ``"office"`` (furnished rooms with
  0.8-1.2 m doors off a network of corridors; ``explore_env.world.office``) and
  ``"warehouse"`` (halls of long shelf aisles, pallets, an office block;
  ``explore_env.world.warehouse``).
* ``"cave"``: a cellular-automaton cave (``explore_env.world.caves``).

``SCENES`` lists all six. ``python -m explore_env.world.scenes`` prints the measured values.
Every bad argument (unknown scene, bad seed or size) raises ``ValueError`` whose message
names the problem.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from . import caves, office, warehouse
from .grid import WALL_M, cells_at_least, cells_nearest
from .maps import GridMap, complexity, random_start, validate_map
from .occupancy import two_cells_thick
from .specs import GRID, positive

PAPER_SCENES = ("pillars", "partitions", "maze")
"""The paper's three scenes (sec. V-B, Table I)."""

SCENES = PAPER_SCENES + ("office", "warehouse", "cave")
"""Every scene ``make_scene`` draws: the paper's, the floor plans of ``office`` and
``warehouse`` and the caves of ``caves``."""

DEFAULT_EXTENT_M = {"pillars": (104.2, 104.2), "partitions": (77.0, 77.0), "maze": (68.0, 64.5),
                    "office": (80.0, 60.0), "warehouse": (80.0, 60.0), "cave": (60.0, 60.0)}
"""Default (width, height) in metres, outer wall included, per scene."""

PAPER_TARGETS = {"pillars": (5491.0, 1.100), "partitions": (5462.0, 1.643), "maze": (3888.0, 1.500)}
"""Table I of the paper: (explored area m^2, complexity) per scene."""

MIN_EXTENT_M = 8.0  # smallest scene side that still holds a room and a start
MAX_RES_M = 0.5  # coarser grids cannot draw 1.5 m gaps and 2-cell walls faithfully
MAX_CELLS = 25_000_000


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
    return max(at_least, cells_at_least(length_m, res_m))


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
               "office": office.office, "warehouse": warehouse.warehouse, "cave": caves.cave}


def check_scene_args(scene: str, width_m: float | None, height_m: float | None, res_m: float):
    """``make_scene``'s checks of everything but the seed (the env runs them at construction, so that a scene it
    could never draw is refused before any reset): ValueError naming the argument. Returns (width_m, height_m,
    res_m, rows, cols)."""
    if scene not in SCENES:
        raise ValueError(f"unknown scene {scene!r}; valid scenes: {', '.join(SCENES)}")
    default_w, default_h = DEFAULT_EXTENT_M[scene]
    width_m = positive(default_w if width_m is None else width_m, "width_m", text=True)
    height_m = positive(default_h if height_m is None else height_m, "height_m", text=True)
    res_m = positive(res_m, "res_m", text=True)
    if res_m > MAX_RES_M:
        raise ValueError(f"res_m must be at most {MAX_RES_M} m for a generated scene, got {res_m}")
    if min(width_m, height_m) < MIN_EXTENT_M:
        raise ValueError(
            f"width_m and height_m must be at least {MIN_EXTENT_M} m, got {width_m} x {height_m}"
        )
    h, w = cells_nearest(height_m, res_m), cells_nearest(width_m, res_m)
    if h * w > MAX_CELLS:
        raise ValueError(f"a {width_m} x {height_m} m map at {res_m} m has {h * w} cells "
                         f"(more than {MAX_CELLS}); use a coarser res_m")
    return width_m, height_m, res_m, h, w


def make_scene(
    scene: str,
    seed: int,
    width_m: float | None = None,
    height_m: float | None = None,
    res_m: float = GRID.res_m,
) -> GridMap:
    """Draw one of the paper's randomized scenes (sec. V-B) or a floor-plan scene.

    scene: one of ``SCENES``: the paper's ``"pillars"`` (a forest of 5 m boxes and
        cylinders with 1.5-2 m lanes between them), ``"partitions"`` (rows of rooms, walls
        with 1.5-3 m doorways) or ``"maze"`` (5 m corridors between walls, with loops);
        or ``"office"`` (rooms 2-6 m across, with furniture and 0.8-1.2 m doors, off
        1.5-3 m corridors) or ``"warehouse"`` (one to three halls joined by 1-2 m
        openings: shelf rows 0.8-1.2 m deep along 1.5-3 m aisles, pallets, an office
        block); see ``explore_env.world.office`` and ``explore_env.world.warehouse``; or
        ``"cave"`` (a cellular-automaton cave, organic walls; ``explore_env.world.caves``).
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
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    width_m, height_m, res_m, h, w = check_scene_args(scene, width_m, height_m, res_m)
    rng = np.random.default_rng(seed)
    occ = _fill_pockets(two_cells_thick(_GENERATORS[scene](rng, h, w, res_m)))
    gm = GridMap(occ, res_m, name=f"{scene}-{seed}",
                 meta={"scene": scene, "seed": int(seed), "extent_m": (width_m, height_m)})
    gm.start_xy = random_start(gm, rng)
    validate_map(gm)
    return gm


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
