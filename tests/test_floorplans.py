"""Tests for explore_env.world.office, warehouse and floorplans: the "office" and "warehouse"
scenes, checked on the grid by independent code (clearances, connected regions, free
runs), not only on the generators' own layout records."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from explore_env.world import floorplans, office, scenes, warehouse
from explore_env.world.maps import GridMap, clearance_map, validate_map
from explore_env.world.occupancy import two_cells_thick
from explore_env.world.scenes import DEFAULT_EXTENT_M, SCENES, make_scene

FLOORPLANS = ("office", "warehouse")
RADIUS = 0.25  # the robot


def plan(kind: str, seed: int, width_m: float, height_m: float, res: float = 0.2):
    h, w = int(round(height_m / res)), int(round(width_m / res))
    make = {"office": office.office_plan, "warehouse": warehouse.warehouse_plan}[kind]
    return make(np.random.default_rng(seed), h, w, res)


def n_regions(mask: np.ndarray) -> int:
    return ndimage.label(mask)[1]  # 4-connected


def assert_reachable_everywhere(gm: GridMap) -> None:
    """One free region; every cell where the robot fits is reachable with that clearance;
    closed by a wall; obstacles two cells thick; a start with 0.5 m clearance."""
    occ = gm.occupied
    assert occ[:2].all() and occ[-2:].all() and occ[:, :2].all() and occ[:, -2:].all()
    assert n_regions(gm.free) == 1
    clear = clearance_map(gm)
    assert n_regions(clear >= RADIUS - 1e-9) == 1
    assert np.array_equal(two_cells_thick(occ), occ)
    r, c = gm.xy_to_cell(gm.start_xy)
    assert clear[r, c] >= 0.5 - 1e-9
    validate_map(gm)


def bottlenecks(gm: GridMap, pairs) -> list[float]:
    """For each pair of cells, the widest path's narrowest clearance between them (the
    most clearance c at which both lie in one region of clearance >= c); 0 if none."""
    clear = clearance_map(gm)
    levels = np.unique(clear[(clear > 0) & (clear <= 1.0)])
    best = [0.0] * len(pairs)
    for level in levels:
        labels = ndimage.label(clear >= level)[0]
        for k, (a, b) in enumerate(pairs):
            if labels[a] and labels[a] == labels[b]:
                best[k] = float(level)
    return best


def door_sides(door, res: float, depth_m: float = 0.8):
    """The cells `depth_m` beyond the two faces of a door's wall, on its centre line."""
    r0, r1, c0, c1 = door.rect
    k = int(np.ceil(depth_m / res))
    if door.axis == 0:
        c = (c0 + c1) // 2
        return (r0 - k, c), (r1 - 1 + k, c)
    r = (r0 + r1) // 2
    return (r, c0 - k), (r, c1 - 1 + k)


def longest_flanked_run(occ: np.ndarray, res: float, flank_m: float = 3.0) -> float:
    """The longest straight run (along x or y) of free cells that all have an obstacle
    within `flank_m` on both sides across the run: an aisle between shelves, in metres."""
    k = int(round(flank_m / res))
    best = 0
    for grid in (occ, occ.T):
        o = grid.astype(np.int32)
        cum = np.vstack([np.zeros((1, o.shape[1]), np.int32), np.cumsum(o, axis=0)])
        rows = np.arange(o.shape[0])
        lo, hi = np.clip(rows - k, 0, None), np.clip(rows + k + 1, None, o.shape[0])
        above = (cum[rows] - cum[lo]) > 0  # an obstacle in the k cells before
        below = (cum[hi] - cum[rows + 1]) > 0  # ... and in the k cells after
        ok = ~grid & above & below
        for line in ok:
            padded = np.concatenate([[0], line.astype(np.int8), [0]])
            d = np.flatnonzero(np.diff(padded))
            if len(d):
                best = max(best, int((d[1::2] - d[::2]).max()))
    return best * res


# ----------------------------------------------------------------- scenes

def test_floor_plans_are_scenes():
    assert set(FLOORPLANS) <= set(SCENES) and set(FLOORPLANS).isdisjoint(scenes.PAPER_SCENES)
    assert set(FLOORPLANS).isdisjoint(scenes.PAPER_TARGETS)
    assert all(DEFAULT_EXTENT_M[k] == (80.0, 60.0) for k in FLOORPLANS)


@pytest.mark.parametrize("scene", FLOORPLANS)
def test_same_seed_same_map_and_seeds_differ(scene):
    a, b = make_scene(scene, 11, 30.0, 24.0), make_scene(scene, 11, 30.0, 24.0)
    assert np.array_equal(a.occupied, b.occupied) and a.start_xy == b.start_xy
    others = [make_scene(scene, s, 30.0, 24.0).occupied for s in (12, 13)]
    assert not np.array_equal(a.occupied, others[0])
    assert not np.array_equal(others[0], others[1])


@pytest.mark.parametrize("scene", FLOORPLANS)
def test_default_scene_validates_and_has_a_start(scene):
    gm = make_scene(scene, 0)
    assert gm.shape == (300, 400) and gm.meta["scene"] == scene
    assert_reachable_everywhere(gm)
    area = gm.free.sum() * gm.res_m ** 2
    assert 0.5 * 80 * 60 < area < 0.9 * 80 * 60


@pytest.mark.parametrize("scene", FLOORPLANS)
@pytest.mark.parametrize("seed, width_m, height_m",
                         [(0, 40.0, 30.0), (1, 25.0, 55.0), (2, 12.0, 9.0), (3, 60.0, 8.0),
                          (4, 33.3, 33.3)])
def test_every_spot_the_robot_fits_is_reachable_at_02(scene, seed, width_m, height_m):
    assert_reachable_everywhere(make_scene(scene, seed, width_m, height_m, res_m=0.2))


@settings(max_examples=30, deadline=None)
@given(
    scene=st.sampled_from(FLOORPLANS),
    seed=st.integers(0, 2**31 - 1),
    width_m=st.floats(8.0, 40.0),
    height_m=st.floats(8.0, 40.0),
    res_m=st.sampled_from([0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5]),
)
def test_any_floor_plan_is_reachable_everywhere(scene, seed, width_m, height_m, res_m):
    gm = make_scene(scene, seed, width_m, height_m, res_m)
    assert gm.shape == (round(height_m / res_m), round(width_m / res_m))
    assert_reachable_everywhere(gm)


@pytest.mark.parametrize("scene", FLOORPLANS)
@pytest.mark.parametrize("width_m, height_m, res_m", [(8.0, 150.0, 0.5), (150.0, 8.0, 0.25),
                                                      (8.0, 8.0, 0.1), (150.0, 150.0, 0.5)])
def test_extreme_sizes_do_not_break(scene, width_m, height_m, res_m):
    assert_reachable_everywhere(make_scene(scene, 5, width_m, height_m, res_m))


# ----------------------------------------------------------------- office

@pytest.mark.parametrize("seed", [0, 1])
def test_office_doors_are_08_to_12_m_and_the_only_way_between_rooms(seed):
    res = 0.2
    p = plan("office", seed, 80.0, 60.0, res)
    gm = GridMap(p.occupied, res)
    doors = [d for d in p.doors if d.kind == "door"]
    assert len(doors) >= len(p.rooms) > 50
    pairs = [door_sides(d, res) for d in doors]
    for a, b in pairs:
        assert gm.free[a] and gm.free[b]
    for door, b in zip(doors, bottlenecks(gm, pairs)):
        width = door.width_cells * res
        assert 0.8 - 1e-9 <= width <= 1.2 + 1e-9
        # Measured on the grid: the clearance along the best path from one side of the
        # door to the other drops to about half a door width (0.4-0.6 m, less half a
        # cell for an even number of cells): the robot passes (furniture never blocks a
        # door), and no opening wider than 1.2 m joins the two sides.
        assert b >= max(RADIUS, floorplans._gap_clearance(door.width_cells, res)) - 1e-9
        assert 0.8 - 1e-9 <= 2 * b + res and 2 * b <= 1.2 + 1e-9


def test_office_rooms_are_2_to_6_m_with_doors_and_reachable():
    res = 0.2
    for seed in (2, 3):
        p = plan("office", seed, 80.0, 60.0, res)
        gm = GridMap(p.occupied, res)
        clear = clearance_map(gm)
        labels = ndimage.label(clear >= 0.3 - 1e-9)[0]  # a path with 0.3 m clearance
        main = np.bincount(labels[labels > 0]).argmax()
        for room in p.rooms:
            r0, r1, c0, c1 = room.rect
            assert 2.0 - 1e-9 <= (r1 - r0) * res <= 6.0 + 1e-9
            assert 2.0 - 1e-9 <= (c1 - c0) * res <= 6.0 + 1e-9
            assert room.doors
            floor = gm.free[r0:r1, c0:c1]
            assert floor.mean() >= 0.65  # furnished, not filled
            assert ((labels[r0:r1, c0:c1] == main) & floor).mean() >= 0.3 * floor.mean()
        furnished = np.mean([bool(room.boxes) for room in p.rooms])
        assert furnished > 0.7


def test_office_has_cross_corridors_1_5_to_3_m():
    res = 0.2
    p = plan("office", 4, 80.0, 60.0, res)
    widths = {0: [], 1: []}  # corridors along y (axis 0), along x (axis 1)
    for r0, r1, c0, c1 in p.corridors:
        along_x = (c1 - c0) > (r1 - r0)
        widths[int(along_x)].append(((r1 - r0) if along_x else (c1 - c0)) * res)
    assert len(widths[0]) >= 2 and len(widths[1]) >= 2  # not a single line
    assert all(1.5 - 1e-9 <= w <= 3.0 + 1e-9 for ws in widths.values() for w in ws)


# ----------------------------------------------------------------- warehouse

@pytest.mark.parametrize("seed", [0, 1, 2])
def test_warehouse_has_long_aisles_between_shelves(seed):
    res = 0.2
    p = plan("warehouse", seed, 80.0, 60.0, res)
    assert longest_flanked_run(p.occupied, res) >= 15.0
    assert len(p.shelves) >= 10
    for r0, r1, c0, c1 in p.shelves:
        depth = min(r1 - r0, c1 - c0) * res
        assert 0.8 - 1e-9 <= depth <= 1.2 + 1e-9 or 1.6 - 1e-9 <= depth <= 2.4 + 1e-9
    # Aisles: the gaps between neighbouring parallel shelves of the same run.
    runs = {}
    for r0, r1, c0, c1 in p.shelves:
        key = (c0, c1, "x") if (c1 - c0) > (r1 - r0) else (r0, r1, "y")
        runs.setdefault(key, []).append((r0, r1) if key[2] == "x" else (c0, c1))
    gaps = [b[0] - a[1] for spans in map(sorted, runs.values()) for a, b in zip(spans, spans[1:])]
    # (3.8 m or more: a run left out, two aisles and a shelf.)
    assert gaps and all(1.5 - 1e-9 <= g * res <= 3.0 + 1e-9 or g * res >= 3.8 - 1e-9 for g in gaps)


def test_warehouse_halls_openings_and_office_doors():
    res = 0.2
    seen_halls = seen_block = False
    for seed in range(6):
        p = plan("warehouse", seed, 80.0, 60.0, res)
        gm = GridMap(p.occupied, res)
        openings = [d for d in p.doors if d.kind == "opening"]
        doors = [d for d in p.doors if d.kind == "door"]
        assert len(openings) >= len(p.halls) - 1
        assert all(1.0 - 1e-9 <= d.width_cells * res <= 2.0 + 1e-9 for d in openings)
        assert all(0.8 - 1e-9 <= d.width_cells * res <= 1.2 + 1e-9 for d in doors)
        pairs = [door_sides(d, res) for d in openings + doors]
        for d, b in zip(openings + doors, bottlenecks(gm, pairs)):
            assert b >= floorplans._gap_clearance(d.width_cells, res) - 1e-9  # open, not blocked
        seen_halls |= len(p.halls) > 1
        seen_block |= bool(p.rooms)
        assert all(room.doors for room in p.rooms)
        for r0, r1, c0, c1 in p.pallets:
            assert 0.8 - 1e-9 <= min(r1 - r0, c1 - c0) * res <= 1.2 + 1e-9
    assert seen_halls and seen_block


# ----------------------------------------------------------------- pockets

def test_fill_unreachable_fills_a_closet_behind_a_slit_and_nothing_else():
    res = 0.2
    occ = np.zeros((60, 80), bool)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
    occ[30:32, 2:30] = True  # a closet at the bottom left ...
    occ[2:32, 28:30] = True
    occ[10:12, 28:30] = False  # ... open through a 0.4 m slit: too narrow for the robot
    occ[45:47, 40:42] = True  # a post in the open
    filled = floorplans.fill_unreachable(occ, res)
    assert filled[2:30, 2:28].all()  # the closet is gone
    assert not (filled & ~occ)[32:].any() and not (filled & ~occ)[:, 30:].any()
    gm = GridMap(filled, res)
    assert n_regions(gm.free) == 1 and n_regions(clearance_map(gm) >= RADIUS - 1e-9) == 1
    occ[10:15, 28:30] = False  # a 1 m door instead: nothing to fill
    assert np.array_equal(floorplans.fill_unreachable(occ, res), occ)
