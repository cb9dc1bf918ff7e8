"""Warehouse scene: ``warehouse`` (registered in ``scenes.make_scene``), drawn with the
parts it shares with the office (``explore_env.world.floorplans``: the painter, doors, rooms,
furniture, ``fill_unreachable``), with the same signature and conventions.

``warehouse``: one hall, or two or three halls in a row along the long axis joined by
1-2 m openings in the walls between them. Each hall has a perimeter aisle (2-3 m),
a staging area at one end, and a field of long parallel shelf rows (single or back-to-
back racks, 0.8-1.2 m deep per rack) with 1.5-3 m aisles, cut by 2-3 m cross aisles
into runs of 15 m or more where the hall allows. Pallets (0.8-1.2 m, alone or in rows
of two or three) stand on the open floor >= 1 m from anything but walls. Most
warehouses have an office block (one row of rooms, doors 0.8-1.2 m onto the hall)
against an outer wall.

``warehouse_plan`` returns the same map with its layout (halls, openings, shelves,
pallets, office-block rooms and doors) for tests and plots. Output depends only on
``rng``.
"""

from __future__ import annotations

import numpy as np

from .floorplans import (
    WALL_M,
    Plan,
    _cells_in,
    _door_cells,
    _Frame,
    _Painter,
    _split_sizes,
    fill_unreachable,
)
from .grid import cells_at_least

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
    lengths = _split_sizes(rng, n_long, n_halls, t, cells_at_least(HALL_MIN_M, res), n_long)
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
            margin = cells_at_least(1.0, res)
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
            end_gap = cells_at_least(OFFICE_BLOCK_END_GAP_M, res)  # a block in a corner, or this far from it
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
                    apron = cells_at_least(OFFICE_BLOCK_APRON_M, res)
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
            ap = cells_at_least(OFFICE_BLOCK_APRON_M, res)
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
        run_min = cells_at_least(SHELF_RUN_MIN_M, res)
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
    gap = cells_at_least(PALLET_GAP_M, res)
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
