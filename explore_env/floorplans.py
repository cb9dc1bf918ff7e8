"""Floor-plan scenes: ``office`` and ``warehouse`` (registered in ``maps.make_scene``).

Both generators have the signature of the paper's scenes in ``maps.py``:
``gen(rng, h, w, res) -> occupied`` ((h, w) bool, row = y, col = x, outer wall included).
Walls are 0.4 m thick (at least two cells), boxes and shelves at least two cells across.

* ``office``: rooms off a corridor network. A main corridor (2.2-3 m wide) runs along the
  building's long axis; the blocks on either side are split again and again by branch
  corridors (1.5-2.2 m) until each block is at most ~13 m deep and ~18-32 m long; every
  branch meets an earlier corridor, so the network is one tree of corridors (cross
  corridors and dead ends, no single line). Each block holds rows of rooms (2-6 m on a
  side, 0.4 m walls): the row on a corridor has doors (0.8-1.2 m) onto it; a row behind
  it opens onto the room in front (or onto a corridor at its far side or its ends), and
  some neighbouring rooms share a door. Rooms get furniture (boxes 0.4-1.2 m, most of
  them against a wall), none within 1.5 m in front of a door, and a room keeps only the
  boxes that leave all of it reachable: every spot of the room where a 0.25 m robot fits
  is connected to the doors with that clearance, and with 0.3 m clearance (or the
  door's, if less) wherever there is that much room. A few boxes stand against corridor
  walls (at most 0.6 m deep, the corridor kept >= 1 m wide, never in front of a door).
* ``warehouse``: one hall, or two or three halls in a row along the long axis joined by
  1-2 m openings in the walls between them. Each hall has a perimeter aisle (2-3 m),
  a staging area at one end, and a field of long parallel shelf rows (single or back-to-
  back racks, 0.8-1.2 m deep per rack) with 1.5-3 m aisles, cut by 2-3 m cross aisles
  into runs of 15 m or more where the hall allows. Pallets (0.8-1.2 m, alone or in rows
  of two or three) stand on the open floor >= 1 m from anything but walls. Most
  warehouses have an office block (one row of rooms, doors 0.8-1.2 m onto the hall)
  against an outer wall.

After drawing, ``fill_unreachable`` fills every free pocket that a robot of radius
0.25 m cannot reach from the main free region (with clearance >= 0.25 m, 4-connected);
the generators are built to leave none, so this is a safety net. Everything is drawn in
whole cells from metre ranges, so maps work at 0.1-0.5 m per cell and from 8 m to 150 m
a side (small maps just hold fewer rooms or shelves). A door is always wide enough that
the middle of its gap has 0.25 m clearance on the grid: with cells over 0.4 and under
0.5 m no width of 0.8-1.2 m does, and doors are 3 cells (1.2-1.5 m). Output depends only on ``rng``.

``office_plan`` / ``warehouse_plan`` return the same map with its layout (rooms, doors,
corridors, openings) for tests and plots. This module does not import ``maps`` (``maps`` imports it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from .occupancy import largest_region, two_cells_thick

WALL_M = 0.4
ROBOT_RADIUS_M = 0.25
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

# Office corridors
MAIN_CORRIDOR_M = (2.2, 3.0)
CORRIDOR_M = (1.5, 2.2)
CORRIDOR_MAX_M = 3.0
BLOCK_LONG_M = (18.0, 32.0)  # a block longer than this (drawn per block) gets a cross corridor
BLOCK_DEEP_M = 13.0  # ... and one deeper than this a parallel corridor
BLOCK_MIN_M = 4.4  # the least length of a block beside a branch corridor
P_SIDE_DOOR = 0.2  # a door between neighbouring rooms of a row
P_END_DOOR = 0.5  # a door from a row's end room onto a corridor at the block's end
P_MERGE = 0.2  # two rooms of a back row merged into one (if at most 6 m)
CORRIDOR_CLUTTER_PER_M = 1 / 12.0
CORRIDOR_CLUTTER_M = (0.4, 0.6)  # depth of a box against a corridor wall
CORRIDOR_MIN_PASSAGE_M = 1.0

# Warehouse
HALL_MIN_M = 18.0
HALL_OPENING_M = (1.0, 2.0)
PERIMETER_AISLE_M = (2.0, 3.0)
STAGING_M = (4.0, 9.0)
SHELF_M = (0.8, 1.2)
AISLE_M = (1.5, 3.0)
CROSS_AISLE_M = (2.0, 3.0)
SHELF_RUN_M = (16.0, 26.0)  # target length of a shelf run between cross aisles
SHELF_RUN_MIN_M = 15.0
P_DOUBLE_RACK = 0.5
P_SKIP_RUN = 0.05
PALLET_M = (0.8, 1.2)
PALLET_GAP_M = 1.0
PALLET_PER_M2 = 1 / 40.0
P_OFFICE_BLOCK = 0.65
OFFICE_BLOCK_DEPTH_M = (4.4, 6.4)
OFFICE_BLOCK_APRON_M = 2.5
OFFICE_BLOCK_END_GAP_M = 4.0


def _ceil(m: float, res: float) -> int:
    return int(math.ceil(m / res - 1e-9))


def _floor(m: float, res: float) -> int:
    return int(math.floor(m / res + 1e-9))


def _cells_in(rng: np.random.Generator, span_m: tuple[float, float], res: float,
             at_least: int = 2) -> int:
    """A random length drawn uniformly from span_m, in whole cells within the span (at
    least `at_least`; the span's nearest cell count if no whole number fits)."""
    lo, hi = max(at_least, _ceil(span_m[0], res)), max(at_least, _floor(span_m[1], res))
    hi = max(lo, hi)
    return int(np.clip(round(rng.uniform(*span_m) / res), lo, hi))


def _gap_clearance(n: int, res: float) -> float:
    """The clearance (as ``maps.clearance_map``) at the middle of an n-cell gap."""
    return ((n + 1) // 2 - 0.5) * res


def _door_cells(rng: np.random.Generator, span_m: tuple[float, float], res: float) -> int:
    """A random door width in whole cells within span_m that a robot of ROBOT_RADIUS_M
    passes on the grid (the middle of the gap has that clearance); where no width of the
    span does (0.4-0.5 m cells), the narrowest one that does."""
    ok = [n for n in range(max(2, _ceil(span_m[0], res)), max(2, _floor(span_m[1], res)) + 1)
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
        self.t = max(2, _ceil(WALL_M, res))
        self.occ = np.ones((h, w), dtype=bool)
        self.keep = np.zeros((h, w), dtype=bool)  # no clutter here
        self.plan = Plan(self.occ, res)
        self.room_lo, self.room_hi = max(2, _ceil(ROOM_M[0], res)), max(2, _floor(ROOM_M[1], res))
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
        margin = min(_ceil(0.2, res), (b - a - n) // 2)
        s = int(rng.integers(a + margin, b - n - margin + 1))
        ap, side = _ceil(DOOR_APRON_M, res), _ceil(DOOR_APRON_SIDE_M, res)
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
        target = max(lo, int(round(rng.uniform(*ROOM_TARGET_M) / self.res)))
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
        passage = _ceil(FURNITURE_MIN_PASSAGE_M, res)
        cover = FURNITURE_MAX_COVER * rh * rw
        snap = _ceil(FURNITURE_SNAP_M, res)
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

    def corridor_clutter(self, rng, rect: Rect, axis: int) -> None:
        """A few shallow boxes against the walls of a corridor running along `axis`
        (0: along rows/y, 1: along cols/x), never in front of a door, the passage kept."""
        res, t = self.res, self.t
        r0, r1, c0, c1 = rect
        width = (r1 - r0) if axis == 1 else (c1 - c0)
        length = (c1 - c0) if axis == 1 else (r1 - r0)
        depth_hi = min(CORRIDOR_CLUTTER_M[1], width * res - CORRIDOR_MIN_PASSAGE_M)
        if depth_hi < CORRIDOR_CLUTTER_M[0]:
            return
        n = int(rng.poisson(length * res * CORRIDOR_CLUTTER_PER_M))
        gap = _ceil(1.0, res)
        for _ in range(n):
            d = _cells_in(rng, (CORRIDOR_CLUTTER_M[0], depth_hi), res)
            if d > width - _ceil(CORRIDOR_MIN_PASSAGE_M, res):
                continue
            ln = _cells_in(rng, FURNITURE_M, res)
            if length < ln + 2 * gap:
                continue
            pos = int(rng.integers(gap, length - ln - gap + 1))
            far = rng.random() < 0.5
            if axis == 1:
                br = (r1 - d) if far else r0
                box = (br, br + d, c0 + pos, c0 + pos + ln)
                back = (r1, r1 + t, box[2], box[3]) if far else (r0 - t, r0, box[2], box[3])
                zone = (r0, r1, box[2] - gap, box[3] + gap)
            else:
                bc = (c1 - d) if far else c0
                box = (r0 + pos, r0 + pos + ln, bc, bc + d)
                back = (box[0], box[1], c1, c1 + t) if far else (box[0], box[1], c0 - t, c0)
                zone = (box[0] - gap, box[1] + gap, c0, c1)
            sb, sback, sz = self.sl(box), self.sl(back), self.sl(zone)
            if (self.keep[sz].any() or self.occ[sb].any() or self.occ[sback].size == 0
                    or not self.occ[sback].all()):
                continue
            self.occ[sb] = True
            self.keep[sz] = True


# --------------------------------------------------------------------------- office


def _corridor_cells(rng, span_m, res, room_for: int) -> int:
    lo = _ceil(CORRIDOR_M[0], res)
    return max(lo, min(_cells_in(rng, span_m, res), _floor(CORRIDOR_MAX_M, res), room_for))


def office_plan(rng: np.random.Generator, h: int, w: int, res: float) -> Plan:
    """An office floor (see the module docstring) with its rooms, doors and corridors."""
    p = _Painter(h, w, res)
    t = p.t
    blocks = []  # (rect, open sides)

    def carve(rect: Rect, axis: int) -> None:
        p.set(rect, False)
        p.plan.corridors.append((rect, axis))

    def split(rect: Rect, open_sides: set) -> None:
        r0, r1, c0, c1 = rect
        hh, ww = (r1 - r0) * res, (c1 - c0) * res
        long_limit = rng.uniform(*BLOCK_LONG_M)
        if max(hh, ww) <= long_limit and min(hh, ww) <= BLOCK_DEEP_M:
            blocks.append((rect, open_sides))
            return
        # A vertical corridor (splitting the width) must meet a corridor at r0 or r1, a
        # horizontal one at c0 or c1; split the longer side first.
        options = []
        if open_sides & {"r0", "r1"}:
            options.append(("v", ww))
        if open_sides & {"c0", "c1"}:
            options.append(("h", hh))
        options.sort(key=lambda o: -o[1])
        part = _ceil(BLOCK_MIN_M, res)
        for kind, _ in options:
            n = (c1 - c0) if kind == "v" else (r1 - r0)
            cw = _corridor_cells(rng, CORRIDOR_M, res, n - 2 * part)
            free_span = n - cw - 2 * part
            if free_span < 0:
                continue
            at = part + int(round(free_span * rng.beta(3.0, 3.0)))
            if kind == "v":
                a, b = c0 + at, c0 + at + cw
                carve((r0, r1, a, b), 0)
                split((r0, r1, c0, a), open_sides | {"c1"})
                split((r0, r1, b, c1), open_sides | {"c0"})
            else:
                a, b = r0 + at, r0 + at + cw
                carve((a, b, c0, c1), 1)
                split((r0, a, c0, c1), open_sides | {"r1"})
                split((b, r1, c0, c1), open_sides | {"r0"})
            return
        blocks.append((rect, open_sides))

    R0, R1, C0, C1 = t, h - t, t, w - t
    along_x = (C1 - C0) >= (R1 - R0)
    across = (R1 - R0) if along_x else (C1 - C0)
    part = p.room_lo + t
    cw = _corridor_cells(rng, MAIN_CORRIDOR_M, res, across - 2 * part)
    if across - cw - 2 * part >= 0:
        lo = part
        span = across - cw - 2 * part
        at = lo + int(round(span * rng.uniform(0.3, 0.7)))
    else:  # too narrow for rooms on both sides: the corridor runs along an outer wall
        cw = max(_ceil(CORRIDOR_M[0], res), min(cw, across - part))
        at = 0 if rng.random() < 0.5 else across - cw
    if along_x:
        a, b = R0 + at, R0 + at + cw
        carve((a, b, C0, C1), 1)
        sides = [((R0, a, C0, C1), {"r1"}), ((b, R1, C0, C1), {"r0"})]
    else:
        a, b = C0 + at, C0 + at + cw
        carve((R0, R1, a, b), 0)
        sides = [((R0, R1, C0, a), {"c1"}), ((R0, R1, b, C1), {"c0"})]
    for rect, open_sides in sides:
        if rect[1] > rect[0] and rect[3] > rect[2]:
            split(rect, open_sides)
    for rect, open_sides in blocks:
        p.fill_block(rng, rect, open_sides)
    # Clutter: furniture in rooms, a few boxes along corridors (corridors are drawn
    # free again first: a room's wall never reaches into one).
    for rect, _axis in p.plan.corridors:
        p.set(rect, False)
    for room in p.plan.rooms:
        p.furnish(rng, room)
    for rect, axis in p.plan.corridors:
        p.corridor_clutter(rng, rect, axis)
    p.plan.occupied = fill_unreachable(p.occ, res)
    p.plan.corridors = [rect for rect, _ in p.plan.corridors]
    return p.plan


def office(rng: np.random.Generator, h: int, w: int, res: float) -> np.ndarray:
    """An office floor: rooms (2-6 m, furnished) with 0.8-1.2 m doors off a network of
    1.5-3 m corridors. (h, w) bool, True = occupied."""
    return office_plan(rng, h, w, res).occupied


# --------------------------------------------------------------------------- warehouse


def warehouse_plan(rng: np.random.Generator, h: int, w: int, res: float) -> Plan:
    """A warehouse (see the module docstring) with its halls, shelves and pallets."""
    p = _Painter(h, w, res)
    t = p.t
    R0, R1, C0, C1 = t, h - t, t, w - t
    p.set((R0, R1, C0, C1), False)
    walls = p.occ.copy()  # structural walls (pallets may stand against them)
    along_x = (C1 - C0) >= (R1 - R0)
    n_long = (C1 - C0) if along_x else (R1 - R0)
    # Halls in a row along the long axis.
    max_halls = max(1, int((n_long * res + WALL_M) // (HALL_MIN_M + WALL_M)))
    n_halls = min(max_halls, int(rng.choice([1, 2, 2, 3])))
    lengths = _split_sizes(rng, n_long, n_halls, t, _ceil(HALL_MIN_M, res), n_long)
    halls, pos = [], (C0 if along_x else R0)
    for k, ln in enumerate(lengths):
        halls.append((R0, R1, pos, pos + ln) if along_x else (pos, pos + ln, C0, C1))
        if k + 1 < len(lengths):  # the wall to the next hall, with 1-2 openings
            wall = (R0, R1, pos + ln, pos + ln + t) if along_x else (pos + ln, pos + ln + t, C0, C1)
            p.set(wall, True)
            p.set(wall, True, walls)
            f = _Frame(*wall, "c0" if along_x else "r0")
            n_open = int(rng.integers(1, 3))
            slots = np.linspace(0, f.L, n_open + 1).round().astype(int)
            margin = _ceil(1.0, res)
            made = [p.door(rng, f, 0, (0, t), (s0 + margin, s1 - margin), (),
                           width=_door_cells(rng, HALL_OPENING_M, res), kind="opening")
                    for s0, s1 in zip(slots[:-1], slots[1:])]
            if not any(made):  # a short wall: one opening anywhere along it
                p.door(rng, f, 0, (0, t), (0, f.L), (),
                       width=min(f.L, _door_cells(rng, HALL_OPENING_M, res)), kind="opening")
        pos += ln + t
    p.plan.halls = halls
    # An office block against an outer wall of an end hall.
    block = None
    if rng.random() < P_OFFICE_BLOCK:
        hall = halls[0] if rng.random() < 0.5 else halls[-1]
        hr0, hr1, hc0, hc1 = hall
        depth = _cells_in(rng, OFFICE_BLOCK_DEPTH_M, res)
        # Sides of the hall on an outer wall, with the block's depth across them.
        cands = []
        for side in ("r0", "r1", "c0", "c1"):
            on_outer = {"r0": hr0 == R0, "r1": hr1 == R1, "c0": hc0 == C0, "c1": hc1 == C1}[side]
            across = (hr1 - hr0) if side in ("r0", "r1") else (hc1 - hc0)
            if on_outer and across * res >= depth * res + 12.0:
                cands.append(side)
        if cands:
            side = cands[int(rng.integers(len(cands)))]
            f = _Frame(hr0, hr1, hc0, hc1, side)
            length = int(round(f.L * rng.uniform(0.4, 1.0)))
            end_gap = _ceil(OFFICE_BLOCK_END_GAP_M, res)  # a block in a corner, or this far from it
            if f.L - length < end_gap:
                length = f.L
            elif f.L - length < 2 * end_gap:
                length = f.L - end_gap
            if length * res >= 6.0:
                if f.L - length < 2 * end_gap or rng.random() < 0.6:
                    at = 0 if rng.random() < 0.5 else f.L - length
                else:
                    at = int(rng.integers(end_gap, f.L - length - end_gap + 1))
                rect = f.rect(0, depth, at, at + length)
                if not p.keep[p.sl(rect)].any():
                    block = (rect, hall, side)
                    p.set(rect, True)
                    p.set(rect, True, walls)
                    # Open towards the hall: the far side of the frame, and its ends
                    # unless they meet the hall's walls.
                    bf = _Frame(*rect, side)
                    open_sides = {bf.far}
                    if at > 0:
                        open_sides.add(bf.left)
                    if at + length < f.L:
                        open_sides.add(bf.right)
                    # No pallets or shelves within the apron around it.
                    apron = _ceil(OFFICE_BLOCK_APRON_M, res)
                    p.set(bf.rect(0, depth + apron, -apron, length + apron), True, p.keep)
                    p.set(rect, False, p.keep)
                    n_rooms = len(p.plan.rooms)
                    p.fill_block(rng, rect, open_sides)
                    for room in p.plan.rooms[n_rooms:]:
                        walls[p.sl(room.rect)] = False
    # Shelves, hall by hall.
    for hall in halls:
        hr0, hr1, hc0, hc1 = hall
        m = _cells_in(rng, PERIMETER_AISLE_M, res)
        z = [hr0 + m, hr1 - m, hc0 + m, hc1 - m]
        if block is not None and block[1] == hall:  # clear of the office block's doors
            (br0, br1, bc0, bc1), _, side = block
            ap = _ceil(OFFICE_BLOCK_APRON_M, res)
            if side == "r0":
                z[0] = max(z[0], br1 + ap)
            elif side == "r1":
                z[1] = min(z[1], br0 - ap)
            elif side == "c0":
                z[2] = max(z[2], bc1 + ap)
            else:
                z[3] = min(z[3], bc0 - ap)
        hall_long_x = (hc1 - hc0) >= (hr1 - hr0)
        rows_x = hall_long_x if rng.random() < 0.7 else not hall_long_x
        # Staging area at one end of the rows.
        a0, a1 = (z[2], z[3]) if rows_x else (z[0], z[1])
        b0, b1 = (z[0], z[1]) if rows_x else (z[2], z[3])
        stage = _cells_in(rng, STAGING_M, res)
        if (a1 - a0 - stage) * res >= 0.6 * SHELF_RUN_MIN_M:
            if rng.random() < 0.5:
                a0 += stage
            else:
                a1 -= stage
        if a1 - a0 < 2 or b1 - b0 < 2:
            continue
        d = _cells_in(rng, SHELF_M, res)
        rack = 2 * d if rng.random() < P_DOUBLE_RACK else d
        aisle = _cells_in(rng, AISLE_M, res)
        n_racks = (b1 - b0 + aisle) // (rack + aisle)
        if n_racks < 1:
            continue
        used = n_racks * rack + (n_racks - 1) * aisle
        b = b0 + (b1 - b0 - used) // 2
        cross = _cells_in(rng, CROSS_AISLE_M, res)
        length = a1 - a0
        run_min = _ceil(SHELF_RUN_MIN_M, res)
        n_runs = max(1, int(round(length * res / rng.uniform(*SHELF_RUN_M))))
        if length >= run_min:
            n_runs = min(n_runs, max(1, (length + cross) // (run_min + cross)))
        cuts = np.linspace(a0, a1 + cross, n_runs + 1).round().astype(int)
        for _k in range(n_racks):
            for s0, s1 in zip(cuts[:-1], cuts[1:] - cross):
                if s1 - s0 < 2 or rng.random() < P_SKIP_RUN:
                    continue
                rect = (b, b + rack, s0, s1) if rows_x else (s0, s1, b, b + rack)
                p.set(rect, True)
                p.plan.shelves.append(rect)
            b += rack + aisle
    # Pallets on the open floor, >= 1 m from anything but walls.
    gap = _ceil(PALLET_GAP_M, res)
    floor_m2 = sum((r1 - r0) * (c1 - c0) for r0, r1, c0, c1 in halls) * res * res
    n_pallets = int(rng.poisson(floor_m2 * PALLET_PER_M2))
    inside = np.zeros((h, w), dtype=bool)
    for hall in halls:
        p.set(hall, True, inside)
    if block is not None:
        p.set(block[0], False, inside)
    for _ in range(n_pallets):
        for _try in range(6):
            a = _cells_in(rng, PALLET_M, res)
            k = int(rng.choice([1, 1, 1, 2, 3]))
            ph, pw = (a, k * a) if rng.random() < 0.5 else (k * a, a)
            hall = halls[int(rng.integers(len(halls)))]
            hr0, hr1, hc0, hc1 = hall
            if hr1 - hr0 <= ph or hc1 - hc0 <= pw:
                continue
            r = int(rng.integers(hr0, hr1 - ph + 1))
            c = int(rng.integers(hc0, hc1 - pw + 1))
            if rng.random() < 0.35:  # against the nearest hall wall
                dists = [r - hr0, hr1 - ph - r, c - hc0, hc1 - pw - c]
                nearest = int(np.argmin(dists))
                r, c = [(hr0, c), (hr1 - ph, c), (r, hc0), (r, hc1 - pw)][nearest]
            # Against a hall wall, or at least `gap` from it (no slits behind pallets).
            r = hr0 if r - hr0 < gap else (hr1 - ph if hr1 - ph - r < gap else r)
            c = hc0 if c - hc0 < gap else (hc1 - pw if hc1 - pw - c < gap else c)
            rect = (r, r + ph, c, c + pw)
            s = p.sl(rect)
            grown = p.sl((r - gap, r + ph + gap, c - gap, c + pw + gap))
            if (not inside[s].all() or p.occ[s].any() or p.keep[s].any()
                    or (p.occ[grown] & ~walls[grown]).any()):
                continue
            p.occ[s] = True
            p.plan.pallets.append(rect)
            break
    for room in p.plan.rooms:
        p.furnish(rng, room)
    p.plan.occupied = fill_unreachable(p.occ, res)
    return p.plan


def warehouse(rng: np.random.Generator, h: int, w: int, res: float) -> np.ndarray:
    """A warehouse: halls of long shelf rows (0.8-1.2 m racks, 1.5-3 m aisles, cross
    aisles), pallets on the open floor, often an office block. (h, w) bool, True =
    occupied."""
    return warehouse_plan(rng, h, w, res).occupied
