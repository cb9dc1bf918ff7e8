"""Floor-plan machinery shared by the ``office`` (``explore_env.world.office``) and ``warehouse``
(``explore_env.world.warehouse``) scenes: the painter (walls, doors, rows of rooms, furniture),
the layout records (``Plan``, ``Room``, ``Door``) and ``fill_unreachable``.

Both generators have the signature of the paper's scenes in ``scenes.py``:
``gen(rng, h, w, res) -> occupied`` ((h, w) bool, row = y, col = x, outer wall included).
Walls are 0.4 m thick (at least two cells), boxes and shelves at least two cells across.

After drawing, ``fill_unreachable`` fills every free pocket that a robot of radius
0.25 m cannot reach from the main free region (with clearance >= 0.25 m, 4-connected);
the generators are built to leave none, so this is a safety net. Everything is drawn in
whole cells from metre ranges, so maps work at 0.1-0.5 m per cell and from 8 m to 150 m
a side (small maps just hold fewer rooms or shelves). A door is always wide enough that
the middle of its gap has 0.25 m clearance on the grid: with cells over 0.4 and under
0.5 m no width of 0.8-1.2 m does, and doors are 3 cells (1.2-1.5 m). Output depends only on ``rng``.

``office.office_plan`` and ``warehouse.warehouse_plan`` return the same map with its
layout (rooms, doors, corridors, openings) for tests and plots. This module does not
import ``maps``, ``scenes``, ``office`` or ``warehouse`` (they import it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from .grid import ROBOT_RADIUS_M, WALL_M, cells_at_least, cells_at_most, cells_nearest
from .occupancy import largest_region, two_cells_thick

REACH_CLEARANCE_M = 0.3  # clearance of the path from a door into its room (or the door's)
DOOR_M = (0.8, 1.2)
DOOR_APRON_M = 1.5  # no clutter this deep in front of a door, on both sides
DOOR_APRON_SIDE_M = 0.4  # ... nor this far beside it
ROOM_M = (2.0, 6.0)  # room sides
ROOM_TARGET_M = (2.8, 5.5)  # typical room width along a row
FURNITURE_M = (0.4, 1.2)
FURNITURE_PER_M2 = 1 / 6.0
FURNITURE_P_WALL = 0.75  # share of boxes pushed against a wall
FURNITURE_MIN_PASSAGE_M = 0.8
FURNITURE_MAX_COVER = 0.3  # of a room's floor
FURNITURE_SNAP_M = 0.5  # a box nearer than this to a wall stands against it

# Rows of rooms
P_SIDE_DOOR = 0.2  # a door between neighbouring rooms of a row
P_END_DOOR = 0.5  # a door from a row's end room onto a corridor at the block's end
P_MERGE = 0.2  # two rooms of a back row merged into one (if at most 6 m)

def _cells_in(rng: np.random.Generator, span_m: tuple[float, float], res: float,
             at_least: int = 2) -> int:
    """A random length drawn uniformly from span_m, in whole cells within the span (at
    least `at_least`; the span's nearest cell count if no whole number fits)."""
    lo, hi = max(at_least, cells_at_least(span_m[0], res)), max(at_least, cells_at_most(span_m[1], res))
    hi = max(lo, hi)
    return int(np.clip(cells_nearest(rng.uniform(*span_m), res), lo, hi))


def _gap_clearance(n: int, res: float) -> float:
    """The clearance (as ``maps.clearance_map``) at the middle of an n-cell gap."""
    return ((n + 1) // 2 - 0.5) * res


def _door_cells(rng: np.random.Generator, span_m: tuple[float, float], res: float) -> int:
    """A random door width in whole cells within span_m that a robot of ROBOT_RADIUS_M
    passes on the grid (the middle of the gap has that clearance); where no width of the
    span does (0.4-0.5 m cells), the narrowest one that does."""
    ok = [n for n in range(max(2, cells_at_least(span_m[0], res)), max(2, cells_at_most(span_m[1], res)) + 1)
          if _gap_clearance(n, res) >= ROBOT_RADIUS_M - 1e-9]
    if not ok:
        n = 2
        while _gap_clearance(n, res) < ROBOT_RADIUS_M - 1e-9:
            n += 1
        return n
    want = rng.uniform(*span_m) / res
    return min(ok, key=lambda n: (abs(n - want), n))


def _split_sizes(rng: np.random.Generator, total: int, n: int, wall: int, lo: int,
                 hi: int) -> list[int]:
    """n sizes (cells) with sum + wall * (n - 1) == total, each in [lo, hi] where the
    total allows it, drawn at random."""
    extra = total - wall * (n - 1) - n * lo
    if extra < 0:  # too little room for n parts of lo: equal parts
        base = (total - wall * (n - 1)) // n
        sizes = [base] * n
        sizes[-1] += total - wall * (n - 1) - base * n
        return sizes
    cap = max(0, hi - lo)
    weights = rng.random(n) + 0.3
    add = np.minimum(np.floor(extra * weights / weights.sum()).astype(int), cap)
    left = extra - int(add.sum())
    order = list(rng.permutation(n))
    while left > 0:  # hand out the rest a cell at a time, to those below the cap first
        under = [i for i in order if add[i] < cap] or order
        add[under[0]] += 1
        order = order[1:] + order[:1]
        left -= 1
    return [lo + int(a) for a in add]


def _partition(rng: np.random.Generator, total: int, lo: int, hi: int, wall: int,
               target: int) -> list[int]:
    """Sizes of parts about `target` cells (each in [lo, hi] where possible) with walls
    between them, filling `total` cells."""
    if total <= 0:
        return []
    if total < lo:
        return [total]
    n_min = max(1, math.ceil((total + wall) / (hi + wall)))
    n_max = max(n_min, (total + wall) // (lo + wall))
    n = int(np.clip(round((total + wall) / (target + wall)), n_min, n_max))
    return _split_sizes(rng, total, n, wall, lo, hi)


def _clearance(free: np.ndarray, res: float) -> np.ndarray:
    """Metres from each free cell's centre to the nearest obstacle cell's edge (as
    ``maps.clearance_map``; the array's edge is not an obstacle here)."""
    edt = ndimage.distance_transform_edt(free)
    return np.where(free, (edt - 0.5) * res, 0.0)


def fill_unreachable(occ: np.ndarray, res: float, radius_m: float = ROBOT_RADIUS_M) -> np.ndarray:
    """Fill (as occupied) every free pocket a robot of `radius_m` cannot reach from the
    main free region: the places where it could stand (clearance >= radius_m) form one
    4-connected region afterwards, and the free space one 4-connected region. A pocket
    is filled with all the free cells its robot positions cover that no position of the
    main region covers; obstacles stay two cells thick."""
    occ = occ.copy()
    reach = radius_m + 0.5 * res + 1e-9
    for _ in range(12):
        occ = two_cells_thick(occ)
        occ |= ~largest_region(~occ)
        free = ~occ
        stand = free & (_clearance(free, res) >= radius_m - 1e-9)
        labels, n = ndimage.label(stand)
        if n <= 1:
            return occ
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        main = labels == int(np.argmax(sizes))
        pocket = stand & ~main
        near_main = ndimage.distance_transform_edt(~main) * res <= reach
        near_pocket = ndimage.distance_transform_edt(~pocket) * res <= reach
        fill = pocket | (free & near_pocket & ~near_main)
        # Fill whole 2x2 blocks, so that the filled cells stay two cells thick.
        grown = ndimage.binary_dilation(fill, np.ones((2, 2), bool)) & free & ~main
        occ |= grown
    # Not settled (never seen): drop every standing spot outside the main region.
    occ = two_cells_thick(occ)
    free = ~occ
    stand = free & (_clearance(free, res) >= radius_m - 1e-9)
    occ |= ndimage.binary_dilation(stand & ~largest_region(stand), np.ones((3, 3), bool)) & free
    occ = two_cells_thick(occ)
    occ |= ~largest_region(~occ)
    return occ


# --------------------------------------------------------------------------- layout

Rect = tuple[int, int, int, int]  # r0, r1, c0, c1 (half-open)


@dataclass
class Door:
    rect: Rect  # the opening's cells, through the whole wall
    axis: int  # 0: the opening is passed along rows (a wall running along x), 1: along cols
    kind: str = "door"  # "door" (0.8-1.2 m) or "opening" (between warehouse halls, 1-2 m)

    @property
    def width_cells(self) -> int:
        r0, r1, c0, c1 = self.rect
        return (c1 - c0) if self.axis == 0 else (r1 - r0)


@dataclass
class Room:
    rect: Rect  # the floor inside the walls
    doors: list = field(default_factory=list)  # Door
    boxes: list = field(default_factory=list)  # Rect


@dataclass
class Plan:
    """A generated floor plan: the map and what it is made of (for tests and plots)."""

    occupied: np.ndarray
    res: float
    rooms: list = field(default_factory=list)  # Room
    doors: list = field(default_factory=list)  # Door (and warehouse hall openings)
    corridors: list = field(default_factory=list)  # Rect (office)
    halls: list = field(default_factory=list)  # Rect (warehouse)
    shelves: list = field(default_factory=list)  # Rect (warehouse)
    pallets: list = field(default_factory=list)  # Rect (warehouse)


class _Frame:
    """A block of the grid seen so that one of its sides (`side`: "r0", "r1", "c0" or
    "c1") is its near side, at view row 0. View rect (i0, i1, j0, j1) -> grid rect."""

    def __init__(self, r0: int, r1: int, c0: int, c1: int, side: str):
        self.r0, self.r1, self.c0, self.c1, self.side = r0, r1, c0, c1, side
        if side in ("r0", "r1"):
            self.D, self.L = r1 - r0, c1 - c0
        else:
            self.D, self.L = c1 - c0, r1 - r0
        self.far = {"r0": "r1", "r1": "r0", "c0": "c1", "c1": "c0"}[side]
        self.left, self.right = ("c0", "c1") if side in ("r0", "r1") else ("r0", "r1")

    def rect(self, i0: int, i1: int, j0: int, j1: int) -> Rect:
        r0, r1, c0, c1 = self.r0, self.r1, self.c0, self.c1
        if self.side == "r0":
            return (r0 + i0, r0 + i1, c0 + j0, c0 + j1)
        if self.side == "r1":
            return (r1 - i1, r1 - i0, c0 + j0, c0 + j1)
        if self.side == "c0":
            return (r0 + j0, r0 + j1, c0 + i0, c0 + i1)
        return (r0 + j0, r0 + j1, c1 - i1, c1 - i0)

    def axis(self, view_axis: int) -> int:
        """The grid axis of view axis 0 (i) or 1 (j)."""
        return view_axis if self.side in ("r0", "r1") else 1 - view_axis


class _Painter:
    def __init__(self, h: int, w: int, res: float):
        self.h, self.w, self.res = h, w, res
        self.t = max(2, cells_at_least(WALL_M, res))
        self.occ = np.ones((h, w), dtype=bool)
        self.keep = np.zeros((h, w), dtype=bool)  # no clutter here
        self.plan = Plan(self.occ, res)
        self.room_lo, self.room_hi = max(2, cells_at_least(ROOM_M[0], res)), max(2, cells_at_most(ROOM_M[1], res))
        self.door_lo = min(n for n in range(2, 64)  # the narrowest door
                           if _gap_clearance(n, res) >= ROBOT_RADIUS_M - 1e-9
                           and n * res >= DOOR_M[0] - 1e-9)

    def sl(self, rect: Rect):
        r0, r1, c0, c1 = rect
        return (slice(max(0, r0), max(0, min(self.h, r1))),
                slice(max(0, c0), max(0, min(self.w, c1))))

    def set(self, rect: Rect, value: bool, mask: np.ndarray | None = None) -> None:
        (self.occ if mask is None else mask)[self.sl(rect)] = value

    # ----------------------------------------------------------------- doors

    def door(self, rng, frame: _Frame, view_axis: int, band: tuple[int, int], span: tuple[int, int],
             rooms=(), width: int | None = None, kind: str = "door"):
        """Cut a door through the wall band `band` (view rows if view_axis == 0, else view
        cols) somewhere in `span` (the other view axis); add it to `rooms`. None if the
        span is too short for a door."""
        res = self.res
        n = _door_cells(rng, DOOR_M, res) if width is None else width
        a, b = span
        if b - a < n:
            if b - a < (self.door_lo if kind == "door" else n):
                return None
            n = b - a
        margin = min(cells_at_least(0.2, res), (b - a - n) // 2)
        s = int(rng.integers(a + margin, b - n - margin + 1))
        ap, side = cells_at_least(DOOR_APRON_M, res), cells_at_least(DOOR_APRON_SIDE_M, res)
        if view_axis == 0:
            cut = frame.rect(band[0], band[1], s, s + n)
            apron = frame.rect(band[0] - ap, band[1] + ap, s - side, s + n + side)
        else:
            cut = frame.rect(s, s + n, band[0], band[1])
            apron = frame.rect(s - side, s + n + side, band[0] - ap, band[1] + ap)
        self.set(cut, False)
        self.set(apron, True, self.keep)
        d = Door(cut, frame.axis(view_axis), kind)
        self.plan.doors.append(d)
        for room in rooms:
            room.doors.append(d)
        return d

    # ----------------------------------------------------------------- blocks of rooms

    def fill_block(self, rng, rect: Rect, open_sides: set) -> None:
        """Rooms in a solid block whose `open_sides` face a corridor (or a hall): rows
        of rooms along the open side that makes the rows longest."""
        r0, r1, c0, c1 = rect
        if r1 <= r0 or c1 <= c0 or not open_sides:
            return
        # Near side: the open side with the least depth behind it.
        side = min(sorted(open_sides), key=lambda s: (r1 - r0) if s in ("r0", "r1") else (c1 - c0))
        f = _Frame(r0, r1, c0, c1, side)
        t, lo, hi = self.t, self.room_lo, self.room_hi
        far, left, right = f.far in open_sides, f.left in open_sides, f.right in open_sides
        i0, i1 = t, f.D - (t if far else 0)
        j0, j1 = (t if left else 0), f.L - (t if right else 0)
        du, lu = i1 - i0, j1 - j0
        if du < lo or lu < lo:
            return  # too small for a room: stays solid
        k = max(1, math.ceil((du + t) / (hi + t)))
        if k > 1 and (du - (k - 1) * t) / k < lo:
            k -= 1
        depths = _split_sizes(rng, du, k, t, lo, hi)
        target = max(lo, cells_nearest(rng.uniform(*ROOM_TARGET_M), self.res))
        widths = _partition(rng, lu, lo, hi, t, target)
        base = []  # (j0, j1) of the first row's rooms
        j = j0
        for wd in widths:
            base.append((j, j + wd))
            j += wd + t
        rows = []  # per row: list of (i0, i1, j0, j1, Room)
        i = i0
        for ri, dep in enumerate(depths):
            spans = list(base)
            if ri > 0:  # merge some neighbours of a back row
                merged = [spans[0]]
                for sp in spans[1:]:
                    if rng.random() < P_MERGE and sp[1] - merged[-1][0] <= hi:
                        merged[-1] = (merged[-1][0], sp[1])
                    else:
                        merged.append(sp)
                spans = merged
            row = []
            for a, b in spans:
                room = Room(f.rect(i, i + dep, a, b))
                self.set(room.rect, False)
                self.plan.rooms.append(room)
                row.append((i, i + dep, a, b, room))
            rows.append(row)
            i += dep + t
        last = len(rows) - 1
        for ri, row in enumerate(rows):
            for ci, (a0, a1, b0, b1, room) in enumerate(row):
                if ri == 0:
                    self.door(rng, f, 0, (a0 - t, a0), (b0, b1), [room])
                    if far and last == 0 and rng.random() < 0.3:
                        self.door(rng, f, 0, (a1, a1 + t), (b0, b1), [room])
                elif far and ri == last:
                    self.door(rng, f, 0, (a1, a1 + t), (b0, b1), [room])
                else:  # onto the room in front with the widest overlap
                    best = max(rows[ri - 1], key=lambda o: min(o[3], b1) - max(o[2], b0))
                    span = (max(best[2], b0), min(best[3], b1))
                    self.door(rng, f, 0, (a0 - t, a0), span, [room, best[4]])
                if ci == 0 and left and rng.random() < P_END_DOOR:
                    self.door(rng, f, 1, (b0 - t, b0), (a0, a1), [room])
                if ci == len(row) - 1 and right and rng.random() < P_END_DOOR:
                    self.door(rng, f, 1, (b1, b1 + t), (a0, a1), [room])
                if ci > 0 and rng.random() < P_SIDE_DOOR:
                    prev = row[ci - 1]
                    self.door(rng, f, 1, (prev[3], b0), (a0, a1), [room, prev[4]])

    # ----------------------------------------------------------------- furniture

    def room_ok(self, room: Room) -> bool:
        """The room's free floor is one piece, and every spot of it where the robot fits
        is connected to every door with that clearance (0.25 m), and with the reach
        clearance (0.3 m, or the narrowest door's) where the room gives it."""
        t, res = self.t, self.res
        r0, r1, c0, c1 = room.rect
        R0, C0 = max(0, r0 - t), max(0, c0 - t)
        sub = self.occ[R0:min(self.h, r1 + t), C0:min(self.w, c1 + t)]
        free = ~sub
        clear = _clearance(free, res)
        region = np.zeros_like(free)
        region[r0 - R0:r1 - R0, c0 - C0:c1 - C0] = True
        doors = []
        for d in room.doors:
            dr0, dr1, dc0, dc1 = d.rect
            m = np.zeros_like(free)
            m[max(0, dr0 - R0):max(0, dr1 - R0), max(0, dc0 - C0):max(0, dc1 - C0)] = True
            region |= m
            doors.append(m)
        door_clear = [_gap_clearance(d.width_cells, res) for d in room.doors]
        if ndimage.label(free & region)[1] != 1:  # no free cell shut in
            return False
        levels = {ROBOT_RADIUS_M, min([REACH_CLEARANCE_M] + door_clear)}
        for c in sorted(levels):
            s = free & region & (clear >= c - 1e-9)
            labels, n = ndimage.label(s)
            if n != 1 or not all((s & m).any() for m in doors):
                return False
        return True

    def furnish(self, rng, room: Room) -> None:
        res = self.res
        r0, r1, c0, c1 = room.rect
        rh, rw = r1 - r0, c1 - c0
        n = min(10, int(rng.poisson(rh * rw * res * res * FURNITURE_PER_M2)))
        passage = cells_at_least(FURNITURE_MIN_PASSAGE_M, res)
        cover = FURNITURE_MAX_COVER * rh * rw
        snap = cells_at_least(FURNITURE_SNAP_M, res)
        for _ in range(n):
            for _try in range(4):
                bh, bw = _cells_in(rng, FURNITURE_M, res), _cells_in(rng, FURNITURE_M, res)
                if bh > rh - passage or bw > rw - passage or bh * bw > cover:
                    continue
                if rng.random() < FURNITURE_P_WALL:
                    side = int(rng.integers(4))
                    if side == 0:
                        br, bc = r0, int(rng.integers(c0, c1 - bw + 1))
                    elif side == 1:
                        br, bc = r1 - bh, int(rng.integers(c0, c1 - bw + 1))
                    elif side == 2:
                        br, bc = int(rng.integers(r0, r1 - bh + 1)), c0
                    else:
                        br, bc = int(rng.integers(r0, r1 - bh + 1)), c1 - bw
                else:
                    br, bc = int(rng.integers(r0, r1 - bh + 1)), int(rng.integers(c0, c1 - bw + 1))
                # Less than `snap` from a wall: against it (no slits behind furniture).
                br = r0 if br - r0 < snap else (r1 - bh if r1 - bh - br < snap else br)
                bc = c0 if bc - c0 < snap else (c1 - bw if c1 - bw - bc < snap else bc)
                box = (br, br + bh, bc, bc + bw)
                s = self.sl(box)
                if self.keep[s].any() or self.occ[s].any():
                    continue
                # Boxes touch or stand at least `snap` apart.
                if any(0 < max(o[0] - box[1], box[0] - o[1], o[2] - box[3], box[2] - o[3]) < snap
                       for o in room.boxes):
                    continue
                self.occ[s] = True
                room.boxes.append(box)
                cover -= bh * bw
                break
        while room.boxes and not self.room_ok(room):
            self.set(room.boxes.pop(), False)
