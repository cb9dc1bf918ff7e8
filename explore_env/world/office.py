"""Office scene: ``office`` (registered in ``scenes.make_scene``), drawn with the parts it
shares with the warehouse (``explore_env.world.floorplans``: the painter, doors, rows of rooms,
furniture, ``fill_unreachable``), with the same signature and conventions.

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

``office_plan`` returns the same map with its layout (rooms, doors, corridors) for tests
and plots. Output depends only on ``rng``.
"""

from __future__ import annotations

import numpy as np

from .floorplans import (
    FURNITURE_M,
    Plan,
    Rect,
    _cells_in,
    _Painter,
    fill_unreachable,
)
from .grid import cells_at_least, cells_at_most

# Office corridors
MAIN_CORRIDOR_M = (2.2, 3.0)
CORRIDOR_M = (1.5, 2.2)
CORRIDOR_MAX_M = 3.0
BLOCK_LONG_M = (18.0, 32.0)  # a block longer than this (drawn per block) gets a cross corridor
BLOCK_DEEP_M = 13.0  # ... and one deeper than this a parallel corridor
BLOCK_MIN_M = 4.4  # the least length of a block beside a branch corridor
CORRIDOR_CLUTTER_PER_M = 1 / 12.0
CORRIDOR_CLUTTER_M = (0.4, 0.6)  # depth of a box against a corridor wall
CORRIDOR_MIN_PASSAGE_M = 1.0


class _OfficePainter(_Painter):
    """The shared painter, with the office's corridor clutter."""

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
        gap = cells_at_least(1.0, res)
        for _ in range(n):
            d = _cells_in(rng, (CORRIDOR_CLUTTER_M[0], depth_hi), res)
            if d > width - cells_at_least(CORRIDOR_MIN_PASSAGE_M, res):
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


def _corridor_cells(rng, span_m, res, room_for: int) -> int:
    lo = cells_at_least(CORRIDOR_M[0], res)
    return max(lo, min(_cells_in(rng, span_m, res), cells_at_most(CORRIDOR_MAX_M, res), room_for))


def office_plan(rng: np.random.Generator, h: int, w: int, res: float) -> Plan:
    """An office floor (see the module docstring) with its rooms, doors and corridors."""
    p = _OfficePainter(h, w, res)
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
        part = cells_at_least(BLOCK_MIN_M, res)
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
        cw = max(cells_at_least(CORRIDOR_M[0], res), min(cw, across - part))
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
