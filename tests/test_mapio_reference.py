"""Map files (explore_env.world.mapio) against references written by hand: the same grey levels stored in every
image mode PIL writes read back as those levels; map_server's occupancy rule at each threshold's exact boundary
(trinary, negate, raw); every YAML field's accepted and refused values; the written files read back with PIL and
PyYAML alone; and each refusal's message naming the file."""

import math

import numpy as np
import pytest
import yaml
from PIL import Image

from explore_env.world import mapio
from explore_env.world.maps import GridMap

GREY = np.array([[0, 40, 127], [150, 151, 195], [208, 254, 255]], np.uint8)  # row 0 at the top


def saved(tmp_path, mode, name="img.png"):
    """GREY stored as an image of PIL mode `mode` whose grey (channel mean) is GREY."""
    p = tmp_path / name
    g = GREY
    if mode == "L":
        im = Image.fromarray(g, "L")
    elif mode == "LA":  # the alpha differs from the grey: a reader taking channel 1 would see 99
        im = Image.fromarray(np.stack([g, np.full_like(g, 99)], -1), "LA")
    elif mode in ("RGB", "RGBA"):
        rgb = np.stack([g, g, g], -1)
        im = Image.fromarray(rgb if mode == "RGB" else np.concatenate([rgb, np.full_like(g, 7)[..., None]], -1),
                            mode)
    elif mode in ("P", "PA"):  # a palette that is not the identity: index i is grey 255 - i
        im = Image.frombytes("P", (g.shape[1], g.shape[0]), (255 - g).tobytes())  # the indices
        im.putpalette([c for i in range(256) for c in (255 - i,) * 3])
        if mode == "PA":
            im = im.convert("PA")
    elif mode in ("YCbCr", "LAB"):
        im = Image.fromarray(np.stack([g, g, g], -1), "RGB").convert(mode)
    elif mode == "I;16":  # 16 bits: v * 257 is v on 8 bits
        im = Image.fromarray(g.astype(np.uint16) * 257)  # PIL stores it as I;16
    elif mode == "CMYK":
        im = Image.fromarray(np.stack([g, g, g], -1), "RGB").convert("CMYK")
    im.save(p)
    return p


@pytest.mark.parametrize("mode, name", [("L", "a.png"), ("LA", "a.png"), ("RGB", "a.png"), ("RGBA", "a.png"),
                                        ("P", "a.png"), ("PA", "a.tif"), ("I;16", "a.png"), ("I;16", "a.pgm"),
                                        ("CMYK", "a.tif"), ("YCbCr", "a.tif"), ("LAB", "a.tif")])
def test_every_image_mode_reads_back_as_its_grey_levels(tmp_path, mode, name):
    p = saved(tmp_path, mode, name)
    with Image.open(p) as im:
        stored = im.mode
    got = mapio._read_grey(p)
    assert got.dtype == np.float64 and got.shape == GREY.shape, stored
    assert stored == mode or (mode, stored) == ("I;16", "I")  # a 16-bit PGM opens as mode I
    np.testing.assert_allclose(got, GREY, atol={"CMYK": 0.51, "YCbCr": 1.5, "LAB": 1.5}.get(mode, 1e-9),
                               err_msg=stored)


@pytest.mark.parametrize("top", [255, 256, 1000])
def test_a_32_bit_image_is_scaled_only_when_it_holds_more_than_8_bits(tmp_path, top):
    p = tmp_path / "i.tif"
    Image.fromarray(np.array([[0, 100, top]], np.int32), "I").save(p)
    want = np.array([0, 100, top], np.float64) / (257.0 if top > 255 else 1.0)
    np.testing.assert_allclose(mapio._read_grey(p)[0], want)


def test_a_colour_image_is_averaged_by_default_and_weighted_by_luminance_when_asked(tmp_path):
    rgb = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 216, 0]]], np.uint8)
    p = tmp_path / "c.png"
    Image.fromarray(rgb, "RGB").save(p)
    np.testing.assert_allclose(mapio._read_grey(p), [[85, 85, 85, (255 + 216) / 3]])
    np.testing.assert_allclose(mapio._read_grey(p, colour="luminance"),
                               [[math.floor(255 * 0.2125), math.floor(255 * 0.7154), math.floor(255 * 0.0721),
                                 math.floor(255 * 0.2125 + 216 * 0.7154 + 1e-6)]])


def test_a_one_bit_image_reads_as_0_and_255(tmp_path):
    p = tmp_path / "b.png"
    Image.fromarray(np.array([[0, 255], [255, 0]], np.uint8)).convert("1").save(p)
    np.testing.assert_array_equal(mapio._read_grey(p), [[0, 255], [255, 0]])


def test_a_one_pixel_image_is_an_image_and_an_empty_one_is_refused_by_name(tmp_path):
    p = tmp_path / "one.png"
    Image.fromarray(np.array([[200]], np.uint8)).save(p)
    np.testing.assert_array_equal(mapio._read_grey(p), [[200]])
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    with pytest.raises(ValueError, match=r"bad.png: cannot read the image"):
        mapio._read_grey(bad)


def test_dungeon_free_is_above_150(tmp_path):
    p = tmp_path / "d.png"
    Image.fromarray(GREY).save(p)
    occupied, start = mapio._read_dungeon_image(p)
    # row 0 of the array is the image's bottom row
    np.testing.assert_array_equal(occupied, (GREY <= 150)[::-1])
    assert tuple(start) == (0, 0)  # the one 208 pixel: image row 2, column 0


def ros(tmp_path, pixels, **fields):
    """A ROS map: `pixels` (top row first) as a PGM, and a YAML with `fields` over the defaults."""
    Image.fromarray(np.asarray(pixels, np.uint8)).save(tmp_path / "m.pgm")
    data = dict(image="m.pgm", resolution=0.5, origin=[1.0, -2.0, 0.0])
    data.update(fields)
    data = {k: v for k, v in data.items() if v is not None}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(data))
    return tmp_path / "m.yaml"


F = 50 / 255  # a free threshold that a pixel can sit on exactly: (255 - 205) / 255


def free_of(path):
    occupied, *_ = mapio._read_ros(path, None)
    return ~occupied[::-1]  # top row first, as the pixels


def test_trinary_free_is_strictly_below_free_thresh_at_its_exact_boundary(tmp_path):
    # (255 - v) / 255 below F: v = 206 is free; v = 205 sits on F and is not
    path = ros(tmp_path, [[205, 206, 0, 255]], free_thresh=F, occupied_thresh=0.65)
    np.testing.assert_array_equal(free_of(path), [[False, True, False, True]])
    meta = mapio._read_ros(path, None)[4]
    # unknown: F <= p <= occupied_thresh: only 205 (p = F); 0 is occupied (p = 1), 206 and 255 free
    assert meta["unknown_cells"] == 1


def test_negate_reads_the_pixel_as_the_occupancy_at_its_exact_boundary(tmp_path):
    path = ros(tmp_path, [[50, 49, 255, 0]], free_thresh=F, negate=1)
    np.testing.assert_array_equal(free_of(path), [[False, True, False, True]])
    for ok in (0, 1, True, False):
        mapio._read_ros(ros(tmp_path, [[0]], negate=ok), None)
    with pytest.raises(ValueError, match=r"m.yaml: negate must be 0 or 1, got 2"):
        mapio._read_ros(ros(tmp_path, [[0]], negate=2), None)


def test_raw_mode_reads_percentages_and_above_100_as_between_the_thresholds(tmp_path):
    # p = v / 100: v = 20 sits on free_thresh 0.2 (not free), 19 is free; above 100: (0.4 + 0.65) / 2 = 0.525, not free
    path = ros(tmp_path, [[20, 19, 101, 0]], mode="raw", free_thresh=0.2)
    np.testing.assert_array_equal(free_of(path), [[False, True, False, True]])
    path = ros(tmp_path, [[200]], mode="raw", free_thresh=0.4, occupied_thresh=0.65)
    assert not free_of(path).any()
    assert mapio._read_ros(path, None)[4]["unknown_cells"] == 1
    path = ros(tmp_path, [[200]], mode="raw", free_thresh=0.3, occupied_thresh=0.4)  # 0.35: unknown
    assert mapio._read_ros(path, None)[4]["unknown_cells"] == 1


def test_the_yaml_fields_land_in_the_map_and_its_meta(tmp_path):
    img = np.full((6, 8), 254, np.uint8)
    img[0] = 0
    path = ros(tmp_path, img, resolution="0.25", origin=[1.5, -2.0], occupied_thresh=0.7, free_thresh=0.1)
    gm = mapio.load_map(path)
    assert gm.res_m == 0.25  # the resolution given as text is read as a number
    assert gm.origin_m == (1.5, -2.0)
    assert gm.meta == dict(image=str(tmp_path / "m.pgm"), negate=0, occupied_thresh=0.7, free_thresh=0.1,
                           mode="trinary", origin_yaw=0.0, unknown_cells=0, format="ros")
    yawed = mapio.load_map(ros(tmp_path, img, origin=[0, 0, 0.75]))
    assert yawed.meta["origin_yaw"] == 0.75 and yawed.meta["occupied_thresh"] == 0.65
    assert yawed.meta["free_thresh"] == 0.196
    assert mapio.load_map(path, res_m="0.5").res_m == 0.5  # res_m as text, as the command lines give it
    png = tmp_path / "d.png"
    Image.fromarray(np.full((5, 5), 195, np.uint8)).save(png)
    d = mapio.load_map(png)
    assert d.meta == {"format": "dungeon"} and d.origin_m == (0.0, 0.0)


@pytest.mark.parametrize("field, value, match", [
    ("origin", [1.0], r"origin must be a list \[x, y, yaw\] of numbers, got \[1.0\]"),
    ("origin", [1.0, 2.0, 3.0, 4.0], r"origin must be a list"),
    ("origin", [1.0, float("nan"), 0.0], r"origin must be a list"),
    ("origin", [1.0, "a", 0.0], r"origin must be a list"),
    ("origin", "1 2 0", r"origin must be a list"),
    ("occupied_thresh", 1.01, r"occupied_thresh must be a number in \[0, 1\], got 1.01"),
    ("occupied_thresh", True, r"occupied_thresh must be a number in \[0, 1\], got True"),
    ("occupied_thresh", "0.5", r"occupied_thresh must be a number"),
    ("free_thresh", -0.01, r"free_thresh must be a number in \[0, 1\], got -0.01"),
    ("image", "", r"image must be a file name, got ''"),
    ("image", 5, r"image must be a file name, got 5"),
    ("start_xy", [1.0], r"start_xy must be a list \[x, y\] of numbers, got \[1.0\]"),
    ("start_xy", [1.0, "y"], r"start_xy must be a list"),
    ("start_xy", "1 2", r"start_xy must be a list"),
    ("mode", "fancy", r"mode must be trinary, scale or raw, got 'fancy'"),
])
def test_each_bad_yaml_field_is_refused_naming_the_file_and_the_value(tmp_path, field, value, match):
    path = ros(tmp_path, np.full((6, 6), 254, np.uint8), **{field: value})
    with pytest.raises(ValueError, match=r"m.yaml: " + match):
        mapio.load_map(path)


@pytest.mark.parametrize("fields", [dict(occupied_thresh=0.0, free_thresh=0.0), dict(occupied_thresh=1.0),
                                    dict(free_thresh=0.5, occupied_thresh=0.5), dict(origin=[0, 0])])
def test_the_thresholds_boundaries_and_a_two_number_origin_are_accepted(tmp_path, fields):
    mapio._read_ros(ros(tmp_path, [[254, 254]], **fields), None)


def test_free_thresh_above_occupied_thresh_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"m.yaml: free_thresh 0.6 is above occupied_thresh 0.5"):
        mapio._read_ros(ros(tmp_path, [[254]], free_thresh=0.6, occupied_thresh=0.5), None)


def test_refusals_name_the_file(tmp_path):
    with pytest.raises(ValueError, match=rf"{tmp_path}: not a file"):
        mapio.load_map(tmp_path)
    with pytest.raises(ValueError, match=r"m.txt: unsupported map file extension '.txt'; use one of .png, .pgm"):
        (tmp_path / "m.txt").write_text("x")
        mapio.load_map(tmp_path / "m.txt")
    gm = GridMap(np.zeros((5, 5), bool), 0.2)
    with pytest.raises(ValueError, match=r"x.jpg: save_png writes .png files"):
        mapio.save_png(gm, tmp_path / "x.jpg")
    with pytest.raises(ValueError, match=r"x.json: save_ros writes .yaml or .yml files"):
        mapio.save_ros(gm, tmp_path / "x.json")


def test_the_robot_radius_reaches_the_maps_validation(tmp_path):
    occ = np.ones((12, 12), bool)
    occ[1:11, 1:11] = False  # a 2 m room
    p = tmp_path / "room.png"
    mapio.save_png(GridMap(occ, 0.2, (1.1, 1.1)), p)
    mapio.load_map(p)
    with pytest.raises(ValueError, match="room.png"):
        mapio.load_map(p, robot_radius_m=1.5)  # no place in a 2 m room for a 3 m robot


def pixels(path):
    with Image.open(path) as im:
        return np.asarray(im)[::-1]  # row 0 at the bottom, as the grid


@pytest.mark.parametrize("start, block", [((1.1, 1.1), 9), ((0.1, 1.1), 1), ((1.1, 0.1), 1), ((2.1, 1.9), 9),
                                          ((0.5, 1.9), 1)])
def test_the_start_is_a_3x3_block_inside_the_map_and_a_pixel_at_its_edge_or_beside_a_wall(tmp_path, start, block):
    occ = np.zeros((12, 14), bool)
    occ[10, 1] = True  # a wall cell in the 3 x 3 around (0.5, 1.9) (cell 9, 2); (2.1, 1.9)'s block is clear of it
    gm = GridMap(occ, 0.2, start)
    p = tmp_path / "s.png"
    mapio.save_png(gm, p)
    img = pixels(p)
    r, c = gm.xy_to_cell(start)
    assert int((img == mapio.PNG_START).sum()) == block and img[r, c] == mapio.PNG_START
    assert set(np.unique(img)) <= {mapio.PNG_OCCUPIED, mapio.PNG_FREE, mapio.PNG_START}
    assert img[10, 1] == mapio.PNG_OCCUPIED
    if block == 9:
        assert (img[r - 1:r + 2, c - 1:c + 2] == mapio.PNG_START).all()


def test_a_start_on_an_obstacle_or_off_the_map_draws_no_block():
    occ = np.zeros((6, 6), bool)
    occ[2, 2] = True
    gm = GridMap(occ, 0.2, None)
    gm.start_xy = (0.5, 0.5)  # on the obstacle (set after the map's own checks)
    assert not mapio._start_block(gm).any()
    gm.start_xy = (5.0, 0.5)  # off the map
    assert not mapio._start_block(gm).any()


def test_save_ros_writes_what_map_server_reads(tmp_path):
    occ = np.zeros((6, 8), bool)
    occ[0, :] = True
    gm = GridMap(occ, 0.25, (1.0, 1.0), origin_m=(2.0, -1.5), meta=dict(origin_yaw=0.5))
    mapio.save_ros(gm, tmp_path / "w.yaml")
    data = yaml.safe_load((tmp_path / "w.yaml").read_text())
    assert data == dict(image="w.pgm", mode="trinary", resolution=0.25, origin=[2.0, -1.5, 0.5], negate=0,
                        occupied_thresh=0.65, free_thresh=0.196, start_xy=[1.0, 1.0])
    img = pixels(tmp_path / "w.pgm")
    assert img.dtype == np.uint8
    np.testing.assert_array_equal(img, np.where(occ, 0, 254))
    plain = GridMap(occ, 0.25, None)
    mapio.save_ros(plain, tmp_path / "p.yml")
    data = yaml.safe_load((tmp_path / "p.yml").read_text())
    assert data["origin"] == [0.0, 0.0, 0.0] and "start_xy" not in data


@pytest.mark.parametrize("rc, block", [((1, 5), 9), ((5, 1), 9), ((10, 5), 9), ((5, 12), 9), ((11, 5), 1),
                                       ((5, 13), 1), ((0, 5), 1), ((5, 0), 1)])
def test_the_start_block_reaches_the_first_and_last_rows_and_columns_inside(tmp_path, rc, block):
    occ = np.zeros((12, 14), bool)  # rows 0..11, columns 0..13, all free
    r, c = rc
    gm = GridMap(occ, 0.2, ((c + 0.5) * 0.2, (r + 0.5) * 0.2))
    got = mapio._start_block(gm)
    assert got.sum() == block and got[r, c]


@pytest.mark.parametrize("wall", [(-2, 0), (2, 0), (0, -2), (0, 2)])
def test_an_obstacle_just_outside_the_3x3_leaves_the_block_whole(wall):
    occ = np.zeros((12, 14), bool)
    r, c = 6, 7
    occ[r + wall[0], c + wall[1]] = True
    gm = GridMap(occ, 0.2, ((c + 0.5) * 0.2, (r + 0.5) * 0.2))
    assert mapio._start_block(gm).sum() == 9


def test_a_start_one_cell_past_the_last_row_or_column_draws_no_block():
    gm = GridMap(np.zeros((6, 6), bool), 0.2, None)
    for xy in ((0.5, 6 * 0.2 + 0.01), (6 * 0.2 + 0.01, 0.5)):  # row 6 or column 6 of a 6 x 6 map
        gm.start_xy = xy
        assert not mapio._start_block(gm).any()
