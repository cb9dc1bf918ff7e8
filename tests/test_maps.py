"""Tests for explore_env.maps: the scenes of sec. V-B, the complexity measure, map files."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image
from scipy import ndimage

from explore_env import mapio
from explore_env.mapio import load_map, save_png, save_ros
from explore_env.maps import GridMap, clearance_map, complexity, random_start, validate_map
from explore_env.scenes import PAPER_SCENES, PAPER_TARGETS, SCENES, make_scene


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
        (dict(width_m=-5.0), r"width_m must be positive"),
        (dict(height_m=float("nan")), r"height_m must be positive and finite"),
        (dict(res_m=0.0), r"res_m must be positive"),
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
    with pytest.raises(ValueError, match="resolution res_m must be positive"):
        validate_map(GridMap(np.zeros((5, 5), bool), -0.2))


# ----------------------------------------------------------------- files

def dungeon_image(tmp_path, name="map.png"):
    """A 30 x 40 px DungeonMaps image: 127 walls, 195 floor, a 208 start block, a wall
    stub at the top-left corner of the image."""
    img = np.full((30, 40), 195, np.uint8)
    img[0], img[-1], img[:, 0], img[:, -1] = 127, 127, 127, 127
    img[1:6, 1:4] = 127  # top-left in the image
    img[20:23, 30:33] = 208  # a start block centred on image row 21, col 31
    img[10, 10] = 160  # above 150: free
    img[12, 12] = 140  # 150 or below: occupied
    path = tmp_path / name
    Image.fromarray(img).save(path)
    return path, img


def test_png_is_read_with_row_0_at_the_bottom_and_the_208_block_as_start(tmp_path):
    path, img = dungeon_image(tmp_path)
    gm = load_map(path, res_m=0.5)
    assert gm.shape == (30, 40) and gm.res_m == 0.5
    assert np.array_equal(gm.occupied, (img <= 150)[::-1])
    assert gm.occupied[-3, 2] and not gm.occupied[2, 2]  # the stub is at the top of y
    # Image row 21 is grid row 30 - 1 - 21 = 8.
    assert gm.start_xy == pytest.approx(((31 + 0.5) * 0.5, (8 + 0.5) * 0.5))
    assert load_map(path).res_m == 0.2


def test_png_without_start_block_draws_a_seeded_start_or_none(tmp_path):
    img = np.full((30, 30), 195, np.uint8)
    img[0], img[-1], img[:, 0], img[:, -1] = 127, 127, 127, 127
    path = tmp_path / "plain.png"
    Image.fromarray(img).save(path)
    assert load_map(path).start_xy is None
    a, b = load_map(path, seed=3), load_map(path, seed=3)
    assert a.start_xy == b.start_xy
    r, c = a.xy_to_cell(a.start_xy)
    assert clearance_map(a)[r, c] >= 0.5 - 1e-9


def test_colour_png_is_converted_to_grey(tmp_path):
    path, img = dungeon_image(tmp_path)
    Image.fromarray(np.stack([img] * 3 + [np.full_like(img, 255)], -1)).save(tmp_path / "rgba.png")
    grey, colour = load_map(path), load_map(tmp_path / "rgba.png")
    assert np.array_equal(grey.occupied, colour.occupied)
    assert grey.start_xy == colour.start_xy


DUNGEON_RGBA = Path(__file__).parent / "data" / "dungeon_rgba.png"


def dungeon_rgba_pixels() -> np.ndarray:
    """The pixels of tests/data/dungeon_rgba.png (``python tests/test_maps.py`` writes it):
    a 40 x 30 RGBA image in the DungeonMaps dataset's colours, occupied (127, 127, 127),
    free (195, 195, 194), an 8 x 8 start block (255, 216, 0) at image rows 18-25, columns
    28-35, a wall hanging from the top edge at columns 15-16."""
    wall = (127, 127, 127, 255)
    img = np.empty((30, 40, 4), np.uint8)
    img[...] = (195, 195, 194, 255)
    img[0], img[-1], img[:, 0], img[:, -1] = wall, wall, wall, wall
    img[:20, 15:17] = wall
    img[18:26, 28:36] = (255, 216, 0, 255)
    return img


def test_dungeon_rgba_file_is_what_its_helper_draws():
    with Image.open(DUNGEON_RGBA) as im:
        assert im.mode == "RGBA"
        assert np.array_equal(np.asarray(im), dungeon_rgba_pixels())


def test_dungeon_rgba_png_is_read_by_luminance_with_its_start_block():
    """The dataset's own colours: grey by luminance is 127 / 194 / 208, so the yellow block
    is the start (a plain R, G, B mean would make it 157: free, and no start)."""
    img = dungeon_rgba_pixels()
    gm = load_map(DUNGEON_RGBA, res_m=0.5)
    assert gm.shape == (30, 40) and gm.meta["format"] == "dungeon"
    wall = (img[..., :3] == 127).all(axis=2)[::-1]
    assert np.array_equal(gm.occupied, wall)
    assert gm.free.sum() == 30 * 40 - wall.sum()
    assert gm.occupied[-5, 15] and not gm.occupied[5, 15]  # the wall hangs from the top
    r, c = gm.xy_to_cell(gm.start_xy)
    # Image rows 18-25 are grid rows 30 - 1 - 25 = 4 to 11.
    assert 4 <= r <= 11 and 28 <= c <= 35
    assert 6 <= r <= 8 and 30 <= c <= 32  # at the block's centre
    assert mapio._read_grey(DUNGEON_RGBA, colour="luminance")[20, 30] == 208
    assert mapio._read_grey(DUNGEON_RGBA, colour="luminance")[5, 5] == 194


def test_colour_png_whose_mean_is_not_its_luminance_is_read_by_luminance(tmp_path):
    """Green floor (mean 85, luminance 182) is free and magenta walls (mean 170, luminance
    72) occupied: the image path reads colour by luminance; the ROS path, reading the same
    image, averages it as map_server does."""
    img = np.empty((30, 40, 3), np.uint8)
    img[...] = (0, 255, 0)
    magenta = (255, 0, 255)
    img[0], img[-1], img[:, 0], img[:, -1] = magenta, magenta, magenta, magenta
    img[10:20, 10:13] = magenta
    img[20:24, 30:34] = (255, 216, 0)
    path = tmp_path / "colour.png"
    Image.fromarray(img).save(path)
    walls = (img == magenta).all(axis=2)[::-1]
    gm = load_map(path)
    assert np.array_equal(gm.occupied, walls)
    r, c = gm.xy_to_cell(gm.start_xy)
    assert 30 - 1 - 23 <= r <= 30 - 1 - 20 and 30 <= c <= 33
    grey = mapio._read_grey(path)  # the default, the ROS path's: the mean
    assert grey[5, 5] == 85 and grey[0, 0] == 170
    (tmp_path / "colour.yaml").write_text("image: colour.png\nresolution: 0.2\norigin: [0, 0, 0]\n"
                                          "free_thresh: 0.5\noccupied_thresh: 0.6\n")
    ros = load_map(tmp_path / "colour.yaml")
    # map_server's p = (255 - mean) / 255: magenta 0.33 < 0.5 free, green 0.67 occupied.
    assert not ros.occupied[10:20, 10:13].any() and ros.occupied[15, 25]


def test_png_round_trip_keeps_the_map_and_the_start(tmp_path):
    gm = make_scene("partitions", 5, 30.0, 24.0)
    save_png(gm, tmp_path / "p.png")
    pixels = np.asarray(Image.open(tmp_path / "p.png"))
    assert set(np.unique(pixels)) == {127, 195, 208}
    back = load_map(tmp_path / "p.png", res_m=gm.res_m)
    assert np.array_equal(back.occupied, gm.occupied)
    assert back.start_xy == pytest.approx(gm.start_xy)


def test_ros_round_trip_keeps_map_origin_resolution_and_start(tmp_path):
    gm = make_scene("maze", 2, 20.0, 16.0, res_m=0.25)
    gm.origin_m = (-12.5, 3.0)
    save_ros(gm, tmp_path / "m.yaml")
    back = load_map(tmp_path / "m.yaml")
    assert np.array_equal(back.occupied, gm.occupied)
    assert back.res_m == 0.25 and back.origin_m == (-12.5, 3.0)
    assert back.start_xy == pytest.approx(gm.start_xy)
    assert np.asarray(Image.open(tmp_path / "m.pgm"))[0, 0] == 0  # occupied is black


def write_ros(tmp_path, values, pad, **keys):
    """A PGM with a row of test `values` in a field of `pad`, and its YAML."""
    h, w = 12, 12 + len(values)
    img = np.full((h, w), pad, np.uint8)
    img[5, 6:6 + len(values)] = values
    (tmp_path / "maps").mkdir(exist_ok=True)
    Image.fromarray(img).save(tmp_path / "maps" / "grid.pgm")
    lines = {"image": "maps/grid.pgm", "resolution": 0.1, "origin": "[1.5, -2.0, 0.3]"} | keys
    text = "".join(f"{k}: {v}\n" for k, v in lines.items())
    (tmp_path / "grid.yaml").write_text(text)
    return tmp_path / "grid.yaml"


@pytest.mark.parametrize("negate", [0, 1])
def test_ros_thresholds_and_negate_follow_map_server(tmp_path, negate):
    values = np.array([0, 60, 100, 150, 205, 230, 254, 255], np.uint8)
    pad = 0 if negate else 254  # free either way
    path = write_ros(tmp_path, values, pad, negate=negate, occupied_thresh=0.7, free_thresh=0.3)
    gm = load_map(path)
    p = values / 255 if negate else (255 - values.astype(float)) / 255
    expected = ~(p < 0.3)  # occupied (p > 0.7) and unknown (in between) are obstacles
    row = 12 - 1 - 5  # image row 5, flipped
    assert np.array_equal(gm.occupied[row, 6:6 + len(values)], expected)
    assert gm.occupied.sum() == expected.sum()
    assert gm.origin_m == (1.5, -2.0) and gm.res_m == 0.1
    assert gm.meta["origin_yaw"] == 0.3


def test_ros_yaml_may_name_a_png_and_res_m_overrides(tmp_path):
    img = np.full((20, 20), 254, np.uint8)
    img[5:8, 5:8] = 0
    Image.fromarray(img).save(tmp_path / "floor.png")
    (tmp_path / "f.yaml").write_text("image: floor.png\nresolution: 0.05\norigin: [0, 0, 0]\n")
    gm = load_map(tmp_path / "f.yaml", res_m=0.1)
    assert gm.res_m == 0.1 and gm.occupied.sum() == 9 and gm.occupied[13, 6]


# ----------------------------------------------------------------- bad files

def test_missing_file_is_a_file_not_found_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.png"):
        load_map(tmp_path / "nope.png")


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("notes.txt", b"hello", r"unsupported map file extension '.txt'"),
        ("broken.png", b"\x89PNG not really", r"broken.png: cannot read the image"),
        ("empty.pgm", b"", r"empty.pgm: cannot read the image"),
        ("bad.yaml", b"image: [unclosed\n", r"bad.yaml: not valid YAML"),
        ("list.yaml", b"- 1\n- 2\n", r"list.yaml: expected a YAML mapping"),
        ("keys.yaml", b"image: a.pgm\n", r"keys.yaml: missing YAML key\(s\): resolution, origin"),
        ("res.yaml", b"image: a.pgm\nresolution: -0.1\norigin: [0, 0, 0]\n",
         r"res.yaml: resolution must be positive"),
        ("origin.yaml", b"image: a.pgm\nresolution: 0.1\norigin: 3\n",
         r"origin.yaml: origin must be"),
        ("mode.yaml", b"image: a.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fancy\n",
         r"mode.yaml: mode must be trinary, scale or raw"),
        ("th.yaml", b"image: a.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.9\n",
         r"th.yaml: free_thresh 0.9 is above occupied_thresh"),
    ],
)
def test_bad_map_files_are_value_errors_naming_file_and_problem(tmp_path, name, content, match):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(ValueError, match=match):
        load_map(tmp_path / name)


def test_yaml_naming_a_missing_image_is_a_file_not_found_error(tmp_path):
    (tmp_path / "m.yaml").write_text("image: gone.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(FileNotFoundError, match=r"m.yaml: image file not found: .*gone.pgm"):
        load_map(tmp_path / "m.yaml")


def test_corrupt_image_named_in_yaml_is_a_value_error(tmp_path):
    (tmp_path / "a.pgm").write_bytes(b"P5\n10 10\n255\n\x00")  # truncated pixel data
    (tmp_path / "m.yaml").write_text("image: a.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(ValueError, match=r"a.pgm \(named in .*m.yaml\): cannot read the image"):
        load_map(tmp_path / "m.yaml")


def test_bad_starts_and_resolutions_in_load_map_are_value_errors(tmp_path):
    path, img = dungeon_image(tmp_path)
    with pytest.raises(ValueError, match=r"map.png: res_m must be positive"):
        load_map(path, res_m=0)
    with pytest.raises(ValueError, match=r"map.png: start \(0.10, 0.10\) m is inside an obstacle"):
        load_map(path, start_xy=(0.1, 0.1))
    with pytest.raises(ValueError, match=r"map.png: start .* is outside the map"):
        load_map(path, start_xy=(50.0, 1.0))
    walls = np.full((30, 30), 127, np.uint8)
    Image.fromarray(walls).save(tmp_path / "walls.png")
    with pytest.raises(ValueError, match=r"walls.png: the map has no free cell"):
        load_map(tmp_path / "walls.png")
    walls[10, 10] = 208  # a start pocket of a single cell
    walls[10:13, 20:23] = 195
    Image.fromarray(walls).save(tmp_path / "pocket.png")
    with pytest.raises(ValueError, match=r"pocket.png: start .* too small for the robot"):
        load_map(tmp_path / "pocket.png")


if __name__ == "__main__":  # rewrite tests/data/dungeon_rgba.png from its helper
    DUNGEON_RGBA.parent.mkdir(exist_ok=True)
    Image.fromarray(dungeon_rgba_pixels(), "RGBA").save(DUNGEON_RGBA, optimize=True)
    print(f"wrote {DUNGEON_RGBA}")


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
