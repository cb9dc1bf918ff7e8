"""Map files (explore_env.world.mapio): PNG maps read with row 0 at the bottom and their start block, colour images by
luminance, PNG and ROS round trips, map_server's thresholds, and bad files named with their problem."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from explore_env.world import mapio
from explore_env.world.mapio import load_map, save_png, save_ros
from explore_env.world.maps import clearance_map
from explore_env.world.scenes import make_scene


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
    """The pixels of tests/data/dungeon_rgba.png (``python tests/test_mapio.py`` writes it):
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
         r"res.yaml: resolution must be a positive number"),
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
    with pytest.raises(ValueError, match=r"map.png: res_m must be a positive number"):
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


def test_ros_raw_mode_reads_pixels_as_occupancy_percent_and_above_100_as_unknown(tmp_path):
    """map_server's raw mode against the rule restated cell by cell: a pixel v <= 100 is occupancy v %, free below
    free_thresh; above 100 unknown; unknown and occupied are both obstacles; the unknown count is reported."""
    values = np.array([0, 10, 19, 20, 50, 65, 66, 100, 101, 200, 255], np.uint8)
    path = write_ros(tmp_path, values, 0, mode="raw", occupied_thresh=0.65, free_thresh=0.196)
    gm = load_map(path)
    row = 12 - 1 - 5
    expected = [not (v <= 100 and v / 100 < 0.196) for v in values.tolist()]
    assert gm.occupied[row, 6:6 + len(values)].tolist() == expected
    assert gm.occupied.sum() == sum(expected)  # the pad (0: free) stays free
    unknown = [v > 100 or 0.196 <= v / 100 <= 0.65 for v in values.tolist()]
    assert gm.meta["unknown_cells"] == sum(unknown) and gm.meta["mode"] == "raw"


def test_ros_scale_mode_marks_the_same_obstacles_as_trinary(tmp_path):
    """Scale differs from trinary only in the occupancy values of the cells in between, which are obstacles here
    either way."""
    values = np.array([0, 60, 100, 150, 205, 230, 254, 255], np.uint8)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = load_map(write_ros(tmp_path / "a", values, 254, mode="scale")).occupied
    b = load_map(write_ros(tmp_path / "b", values, 254, mode="trinary")).occupied
    assert np.array_equal(a, b) and a.sum() > 0
