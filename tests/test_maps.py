"""Tests for explore_env.world.maps: the scenes of sec. V-B, the complexity measure, map files."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from explore_env.world.maps import GridMap, clearance_map, complexity, random_start, validate_map
from explore_env.world.scenes import PAPER_SCENES, PAPER_TARGETS, SCENES, make_scene

# ----------------------------------------------------------------- independent checks

def n_free_regions(free: np.ndarray) -> int:
    return ndimage.label(free)[1]  # 4-connected


def every_obstacle_cell_in_a_2x2_block(occ: np.ndarray) -> bool:
    h, w = occ.shape
    for r, c in np.argwhere(occ):
        if not any(
            occ[r0:r0 + 2, c0:c0 + 2].shape == (2, 2) and occ[r0:r0 + 2, c0:c0 + 2].all()
            for r0 in (r - 1, r) for c0 in (c - 1, c) if r0 >= 0 and c0 >= 0
        ):
            return False
    return True


def has_diagonal_leak(occ: np.ndarray) -> bool:
    """Two obstacle cells touching only at a corner, with free cells across it."""
    a, b, c, d = occ[:-1, :-1], occ[:-1, 1:], occ[1:, :-1], occ[1:, 1:]
    return bool(((a & d & ~b & ~c) | (b & c & ~a & ~d)).any())


def assert_well_formed(gm: GridMap) -> None:
    occ = gm.occupied
    assert occ.dtype == bool and occ.ndim == 2
    assert occ[:2].all() and occ[-2:].all() and occ[:, :2].all() and occ[:, -2:].all()
    assert n_free_regions(gm.free) == 1
    assert not has_diagonal_leak(occ)
    # A robot with 0.5 m clearance can reach every place where it fits: no gap < ~1.5 m.
    assert n_free_regions(clearance_map(gm) >= 0.5 - 1e-9) == 1
    r, c = gm.xy_to_cell(gm.start_xy)
    assert not occ[r, c]
    assert clearance_map(gm)[r, c] >= 0.5 - 1e-9
    validate_map(gm)


def room(h: int, w: int, res: float = 0.2) -> GridMap:
    occ = np.zeros((h, w), dtype=bool)
    occ[0], occ[-1], occ[:, 0], occ[:, -1] = True, True, True, True
    return GridMap(occ, res, name="room")


# ----------------------------------------------------------------- scenes

@pytest.mark.parametrize("scene", SCENES)
def test_same_seed_gives_the_same_map(scene):
    a = make_scene(scene, 7, 24.0, 18.0)
    b = make_scene(scene, 7, 24.0, 18.0)
    assert np.array_equal(a.occupied, b.occupied)
    assert a.start_xy == b.start_xy


@pytest.mark.parametrize("scene", SCENES)
def test_different_seeds_give_different_maps(scene):
    maps = [make_scene(scene, seed, 30.0, 30.0).occupied for seed in range(3)]
    assert not np.array_equal(maps[0], maps[1])
    assert not np.array_equal(maps[1], maps[2])


@pytest.mark.parametrize("scene", PAPER_SCENES)
def test_default_scene_matches_the_papers_area_and_complexity(scene):
    gm = make_scene(scene, 0)
    assert_well_formed(gm)
    area_ref, complexity_ref = PAPER_TARGETS[scene]
    area = gm.free.sum() * gm.res_m ** 2
    assert abs(area - area_ref) < 0.03 * area_ref
    # Seeds spread by about +-0.05 and a small estimate by as much again.
    assert abs(complexity(gm, n_pairs=400, max_sources=16) - complexity_ref) < 0.2


@pytest.mark.parametrize("scene", SCENES)
def test_obstacles_are_two_cells_thick_at_a_coarse_and_a_fine_resolution(scene):
    for res in (0.1, 0.5):
        gm = make_scene(scene, 3, 16.0, 14.0, res_m=res)
        assert every_obstacle_cell_in_a_2x2_block(gm.occupied)


def test_scenes_rank_by_complexity_as_in_the_paper():
    values = {s: complexity(make_scene(s, 1), n_pairs=400, max_sources=16) for s in PAPER_SCENES}
    assert values["pillars"] < values["maze"] and values["pillars"] < values["partitions"]
    assert values["pillars"] > 1.05


@settings(max_examples=25, deadline=None)
@given(
    scene=st.sampled_from(PAPER_SCENES),  # passages >= 1.5 m; the floor plans: test_floorplans.py
    seed=st.integers(0, 2**31 - 1),
    width_m=st.floats(8.0, 30.0),
    height_m=st.floats(8.0, 30.0),
    res_m=st.sampled_from([0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5]),
)
def test_any_small_scene_validates_and_has_a_clear_start(scene, seed, width_m, height_m, res_m):
    gm = make_scene(scene, seed, width_m, height_m, res_m)
    assert gm.shape == (round(height_m / res_m), round(width_m / res_m))
    assert_well_formed(gm)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(scene="forest"), r"unknown scene 'forest'; valid scenes: pillars, partitions, maze"),
        (dict(width_m=-5.0), r"width_m must be a positive number"),
        (dict(height_m=float("nan")), r"height_m must be a positive number, got nan"),
        (dict(res_m=0.0), r"res_m must be a positive number"),
        (dict(res_m=0.8), r"res_m must be at most 0.5"),
        (dict(width_m=5.0), r"at least 8.0 m"),
        (dict(seed=1.5), r"seed must be an integer"),
        (dict(width_m=5000.0, res_m=0.01), r"cells"),
    ],
)
def test_bad_scene_arguments_are_rejected(kwargs, match):
    args = dict(scene="maze", seed=0) | kwargs
    with pytest.raises(ValueError, match=match):
        make_scene(**args)


# ----------------------------------------------------------------- complexity

def test_empty_room_has_complexity_one():
    gm = room(120, 160)
    assert complexity(gm, n_pairs=400) == pytest.approx(1.0, abs=1e-9)
    # Without the octile correction an 8-connected path is up to 8% long.
    assert 1.02 < complexity(gm, n_pairs=400, octile=False) < 1.08


def test_u_shaped_wall_makes_paths_detour():
    gm = room(150, 150)  # 30 x 30 m
    u = gm.occupied.copy()
    u[20:130, 40:44] = True  # a U opening to the right: two arms and a back
    u[20:24, 40:110] = True
    u[126:130, 40:110] = True
    walled = GridMap(u, 0.2, name="u")
    assert complexity(walled, n_pairs=1000, max_sources=32) > 1.1


def test_complexity_of_a_wall_with_a_gap_matches_exact_shortest_paths():
    # Two 10 m rooms side by side at 0.1 m cells; between them a 0.8 m wall that leaves a
    # 2 m gap at the bottom.
    res, k = 0.1, 4
    occ = np.zeros((27 * k, 52 * k), dtype=bool)
    occ[:k], occ[-k:], occ[:, :k], occ[:, -k:] = True, True, True, True
    c0, c1, top = 25 * k, 27 * k - 1, 6 * k  # wall columns c0..c1, rows top and up
    occ[top:, c0:c1 + 1] = True
    value = complexity(GridMap(occ, res, name="gap"), n_pairs=3000, min_dist_m=4.0, max_sources=48)
    # Exact shortest paths in the plane, in cell units (cell centres at integer indices):
    # straight when the segment meets the wall's faces below its end (y < top - 0.5),
    # else around the two corners of the wall's end.
    y_end, x_left, x_right = top - 0.5, c0 - 0.5, c1 + 0.5
    left_corner, right_corner = np.array([y_end, x_left]), np.array([y_end, x_right])
    free = np.argwhere(~occ)
    free = free[(free[:, 1] < c0) | (free[:, 1] > c1)]  # leave out the gap's own cells
    rng = np.random.default_rng(1)
    ratios = []
    while len(ratios) < 20000:
        a, b = free[rng.integers(len(free), size=2)].astype(float)
        straight = math.dist(a, b)
        if straight * res < 4.0:
            continue
        if a[1] > b[1]:
            a, b = b, a
        blocked = any(
            a[0] + (b[0] - a[0]) * (x - a[1]) / (b[1] - a[1]) > y_end
            for x in (x_left, x_right) if a[1] < x < b[1]
        )
        path = straight
        if blocked:
            path = math.dist(a, left_corner) + (x_right - x_left) + math.dist(right_corner, b)
        ratios.append(path / straight)
    assert np.mean(ratios) > 1.1
    assert value == pytest.approx(np.mean(ratios), abs=0.015)


def test_complexity_of_a_map_without_far_apart_pairs_is_an_error():
    gm = room(8, 8)
    with pytest.raises(ValueError, match="no pair of connected free points"):
        complexity(gm, min_dist_m=50.0)


# ----------------------------------------------------------------- random_start / validate

def test_random_start_has_clearance_and_lies_in_the_largest_region():
    occ = room(40, 60).occupied
    occ[:, 20:22] = True  # a small room on the left, a large one on the right
    gm = GridMap(occ, 0.2, name="two rooms")
    for seed in range(20):
        x, y = random_start(gm, np.random.default_rng(seed), clearance_m=0.6)
        r, c = gm.xy_to_cell((x, y))
        assert c > 22 and clearance_map(gm)[r, c] >= 0.6 - 1e-9


def test_random_start_without_room_is_an_error():
    with pytest.raises(ValueError, match="no free cell with clearance >= 0.5 m"):
        random_start(room(4, 40), 0, clearance_m=0.5)


@pytest.mark.parametrize(
    "start, match",
    [
        ((-1.0, 2.0), "outside the map"),
        ((3.0, 90.0), "outside the map"),
        ((0.1, 0.1), "inside an obstacle"),
        ((0.3, 2.0), "start region too small for the robot"),
    ],
)
def test_validate_map_rejects_bad_starts(start, match):
    gm = room(20, 20)
    gm.start_xy = start
    with pytest.raises(ValueError, match=match):
        validate_map(gm, robot_radius_m=0.25)


def test_validate_map_rejects_maps_without_room_for_the_robot():
    with pytest.raises(ValueError, match="has no free cell"):
        validate_map(GridMap(np.ones((5, 5), bool), 0.2, name="full"))
    with pytest.raises(ValueError, match="too small for the robot"):
        validate_map(room(3, 30), robot_radius_m=0.25)
    with pytest.raises(ValueError, match="resolution res_m must be a positive number"):
        validate_map(GridMap(np.zeros((5, 5), bool), -0.2))


def test_validate_map_rejects_a_sealed_off_start():
    occ = np.zeros((30, 200), bool)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
    occ[:, 183:185] = True
    occ[14:15, 183:185] = False  # a 0.2 m slit: the closet on the right is sealed off for the robot
    with pytest.raises(ValueError, match=r"closet: start \(38.30, 3.00\) m is sealed off"):
        validate_map(GridMap(occ, 0.2, (38.3, 3.0), name="closet"))
    validate_map(GridMap(occ, 0.2, (3.0, 3.0), name="hall"))  # the hall is fine
    occ[10:20, 183:185] = False  # a 2 m door: the closet is part of the map
    validate_map(GridMap(occ, 0.2, (38.3, 3.0), name="closet"))


def test_a_small_cave_without_room_for_a_start_becomes_one_chamber():
    """cave seed 35090 at 8 m and 0.3 m/cell: the automaton's widest spot passed the generator's own check (0.6 m
    from a cell centre to the nearest rock centre) but no cell had the 0.5 m clearance a start needs; the start's
    own rule now decides, and the map gets its chamber."""
    from explore_env.world.maps import START_CLEARANCE_M

    gm = make_scene("cave", seed=35090, width_m=8.0, height_m=8.0, res_m=0.3)
    assert clearance_map(gm).max() >= START_CLEARANCE_M
    validate_map(gm)
