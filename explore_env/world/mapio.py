"""Map files: read a map file into a ``GridMap`` (``load_map``) and write one back
(``save_png``, ``save_ros``), in the grid convention of ``explore_env.world.maps``.

* A DungeonMaps-style image (PNG, ...; colour read by luminance, as that dataset's code
  does).
* A ROS map_server YAML (+ PGM/PNG; colour averaged, as map_server does), read with PyYAML.

Every bad file (missing, unreadable or malformed, a start in an obstacle, ...) raises
``ValueError`` (``FileNotFoundError`` for a missing file) whose message names the problem
and the file.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from .grid import ROBOT_RADIUS_M
from .maps import GridMap, random_start, validate_map
from .specs import GRID, positive

IMAGE_EXTS = (".png", ".pgm", ".ppm", ".bmp", ".gif", ".jpg", ".jpeg", ".tif", ".tiff")
YAML_EXTS = (".yaml", ".yml")

# DungeonMaps grey levels (as in the ARiADNE / DungeonMaps datasets).
PNG_OCCUPIED, PNG_FREE, PNG_START = 127, 195, 208
PNG_FREE_ABOVE = 150
# skimage.color.rgb2gray's weights for R, G, B: how the DungeonMaps code reads colour.
LUMINANCE_WEIGHTS = np.array([0.2125, 0.7154, 0.0721])


def _read_grey(path: Path, where: Path | None = None, colour: str = "mean") -> np.ndarray:
    """An image file as an (H, W) float array of grey levels in [0, 255], row 0 at the top.
    Colour becomes grey by ``colour``: ``"mean"`` averages R, G, B (as ROS map_server
    does); ``"luminance"`` reads it as the DungeonMaps code does,
    ``(skimage.io.imread(path, as_gray=True) * 255).astype(int)``: the weighted sum
    0.2125 R + 0.7154 G + 0.0721 B (``skimage.color.rgb2gray``) cut to a whole number
    (so (255, 216, 0) is 208 and (195, 195, 194) is 194; a hair of slack keeps a grey
    pixel (v, v, v) at v despite rounding error). Alpha is ignored; grey images are not
    converted; 16-bit images are scaled to 8 bits."""
    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode in ("P", "PA", "CMYK", "YCbCr", "LAB", "HSV"):
                im = im.convert("RGB")
                mode = "RGB"
            arr = np.asarray(im)
    except FileNotFoundError:
        raise
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError,
            Image.DecompressionBombError) as e:
        named = f"{path}" if where is None else f"{path} (named in {where})"
        raise ValueError(f"{named}: cannot read the image: {e}") from None
    arr = arr.astype(np.float64)
    if arr.ndim == 3 and arr.shape[2] == 2:  # LA: the grey channel
        arr = arr[..., 0]
    elif arr.ndim == 3 and colour == "luminance":  # RGB(A), as skimage's rgb2gray * 255
        arr = np.floor(arr[..., :3] @ LUMINANCE_WEIGHTS + 1e-6)
    elif arr.ndim == 3:  # RGB(A): the mean of R, G, B
        arr = arr[..., :3].mean(axis=2)
    elif mode == "1":
        arr = arr * 255.0
    elif mode.startswith("I;16") or (mode == "I" and arr.max(initial=0) > 255):
        arr = arr / 257.0  # 16-bit (a 16-bit PGM opens as mode I)
    if arr.ndim != 2 or min(arr.shape) < 1:
        raise ValueError(f"{path}: the image is empty or not 2-D (shape {arr.shape})")
    return arr


def _read_dungeon_image(path: Path):
    grey = np.rint(_read_grey(path, colour="luminance"))[::-1]  # row 0 = bottom of the image
    occupied = grey <= PNG_FREE_ABOVE
    start_block = np.argwhere(grey == PNG_START)
    start_rc = None
    if len(start_block):
        centroid = start_block.mean(axis=0)
        start_rc = start_block[np.argmin(((start_block - centroid) ** 2).sum(axis=1))]
    return occupied, start_rc


def _read_ros(path: Path, res_m: float | None):
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError, yaml.YAMLError) as e:
        raise ValueError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a YAML mapping with keys image, resolution, origin")
    missing = [k for k in ("image", "resolution", "origin") if k not in data]
    if missing:
        raise ValueError(f"{path}: missing YAML key(s): {', '.join(missing)}")
    resolution = positive(data["resolution"], "resolution", str(path), text=True)
    origin = data["origin"]
    if (not isinstance(origin, (list, tuple)) or len(origin) not in (2, 3)
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in origin)):
        raise ValueError(f"{path}: origin must be a list [x, y, yaw] of numbers, got {origin!r}")
    negate = data.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise ValueError(f"{path}: negate must be 0 or 1, got {negate!r}")
    thresholds = []
    for key, default in (("occupied_thresh", 0.65), ("free_thresh", 0.196)):
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 1:
            raise ValueError(f"{path}: {key} must be a number in [0, 1], got {value!r}")
        thresholds.append(float(value))
    occupied_thresh, free_thresh = thresholds
    if free_thresh > occupied_thresh:
        raise ValueError(
            f"{path}: free_thresh {free_thresh} is above occupied_thresh {occupied_thresh}"
        )
    mode = data.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise ValueError(f"{path}: mode must be trinary, scale or raw, got {mode!r}")
    if not isinstance(data["image"], str) or not data["image"]:
        raise ValueError(f"{path}: image must be a file name, got {data['image']!r}")
    image = Path(data["image"])
    if not image.is_absolute():
        image = path.parent / image
    if not image.is_file():
        raise FileNotFoundError(f"{path}: image file not found: {image}")
    grey = _read_grey(image, where=path)[::-1]
    if mode == "raw":  # pixel values are occupancy percentages; above 100 is unknown
        p = np.where(grey <= 100, grey / 100.0, (free_thresh + occupied_thresh) / 2)
    else:
        p = grey / 255.0 if negate else (255.0 - grey) / 255.0
    # map_server: p > occupied_thresh occupied, p < free_thresh free, otherwise unknown.
    # Unknown cells are not explorable, so they join the occupied ones.
    occupied = ~(p < free_thresh)
    start = data.get("start_xy")
    if start is not None:
        if (not isinstance(start, (list, tuple)) or len(start) != 2
                or not all(isinstance(v, (int, float)) for v in start)):
            raise ValueError(f"{path}: start_xy must be a list [x, y] of numbers, got {start!r}")
        start = (float(start[0]), float(start[1]))
    meta = {
        "image": str(image), "negate": int(negate), "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh, "mode": mode,
        "origin_yaw": float(origin[2]) if len(origin) == 3 else 0.0,
        "unknown_cells": int(((p >= free_thresh) & (p <= occupied_thresh)).sum()),
    }
    res = resolution if res_m is None else res_m
    return occupied, res, (float(origin[0]), float(origin[1])), start, meta


def load_map(
    path,
    res_m: float | None = None,
    seed: int | None = None,
    start_xy=None,
    *,
    robot_radius_m: float = ROBOT_RADIUS_M,
) -> GridMap:
    """Read a map file into a validated GridMap (rows flipped: row 0 = image bottom).

    * Grey images (``.png``, ``.pgm``, ``.bmp``, ``.jpg``, ``.tif``, ...) in the
      DungeonMaps convention: values above 150 are free (195 free, 208 a start block),
      the rest occupied (127). Colour images (the dataset's own files are RGBA: occupied
      (127, 127, 127), free (195, 195, 194), start (255, 216, 0)) are read by luminance as
      that dataset's code does (``rgb2gray`` * 255, cut to a whole number: 127, 194, 208;
      alpha ignored). The start is the cell of the 208 block nearest its centroid.
      ``res_m`` defaults to ``GRID.res_m`` (0.2 m); origin (0, 0).
    * ROS map_server ``.yaml``/``.yml``: keys ``image`` (relative to the YAML's folder),
      ``resolution``, ``origin`` [x, y, yaw] (required), ``negate``, ``occupied_thresh``,
      ``free_thresh``, ``mode`` (trinary, scale or raw; default trinary). A colour image
      is averaged over R, G, B (as map_server does). A cell is free
      when its occupancy p = (255 - v) / 255 (v / 255 with negate; v / 100 in raw mode)
      is below ``free_thresh``; occupied and unknown cells are both obstacles (unknown is
      not explorable). ``origin`` gives ``origin_m``; its yaw is kept in ``meta`` and not
      applied. ``res_m``, if given, overrides the YAML's resolution (it rescales the map).
      An optional ``start_xy: [x, y]`` key (map-frame metres, written by ``save_ros``)
      sets the start.

    start_xy: map-frame metres; overrides any start in the file. Otherwise, with no start
    in the file, a seeded random free cell with 0.5 m clearance when ``seed`` is given,
    else None (the environment draws one).

    Raises FileNotFoundError for a missing file and ValueError, naming the file and the
    problem, for anything else wrong (see ``validate_map``).
    """
    path = Path(os.fspath(path))
    if not path.exists():
        raise FileNotFoundError(f"map file not found: {path}")
    if not path.is_file():
        raise ValueError(f"{path}: not a file")
    if res_m is not None:
        res_m = positive(res_m, "res_m", str(path), text=True)
    ext = path.suffix.lower()
    file_start = None
    if ext in YAML_EXTS:
        occupied, res, origin, file_start, meta = _read_ros(path, res_m)
        meta["format"] = "ros"
    elif ext in IMAGE_EXTS:
        occupied, start_rc = _read_dungeon_image(path)
        res, origin, meta = (GRID.res_m if res_m is None else res_m), (0.0, 0.0), {"format": "dungeon"}
        if start_rc is not None:
            file_start = ((start_rc[1] + 0.5) * res, (start_rc[0] + 0.5) * res)
    else:
        raise ValueError(
            f"{path}: unsupported map file extension {path.suffix!r}; "
            f"use one of {', '.join(IMAGE_EXTS + YAML_EXTS)}"
        )
    gm = GridMap(np.ascontiguousarray(occupied), float(res), origin_m=origin, name=str(path),
                 meta=meta)
    if not gm.free.any():
        raise ValueError(f"{path}: the map has no free cell")
    if start_xy is not None:
        gm.start_xy = start_xy
    elif file_start is not None:
        gm.start_xy = file_start
    elif seed is not None:
        gm.start_xy = random_start(gm, seed)
    validate_map(gm, robot_radius_m)
    if gm.start_xy is not None:
        gm.start_xy = (float(gm.start_xy[0]), float(gm.start_xy[1]))
    return gm


def _start_block(gm: GridMap) -> np.ndarray:
    """(H, W) bool: a 3x3 block around the start cell if all free, else the start cell."""
    block = np.zeros(gm.shape, dtype=bool)
    if gm.start_xy is None:
        return block
    r, c = gm.xy_to_cell(gm.start_xy)
    h, w = gm.shape
    if 1 <= r < h - 1 and 1 <= c < w - 1 and gm.free[r - 1:r + 2, c - 1:c + 2].all():
        block[r - 1:r + 2, c - 1:c + 2] = True
    elif 0 <= r < h and 0 <= c < w and gm.free[r, c]:
        block[r, c] = True
    return block


def save_png(gm: GridMap, path) -> None:
    """Write `gm` as a DungeonMaps grey PNG (127 occupied, 195 free, a 208 start block),
    row 0 at the top. The resolution and origin are not stored."""
    path = Path(os.fspath(path))
    if path.suffix.lower() != ".png":
        raise ValueError(f"{path}: save_png writes .png files")
    img = np.where(gm.occupied, PNG_OCCUPIED, PNG_FREE).astype(np.uint8)
    img[_start_block(gm)] = PNG_START
    Image.fromarray(img[::-1]).save(path)


def save_ros(gm: GridMap, yaml_path) -> None:
    """Write `gm` as a ROS map_server map: ``<name>.yaml`` and ``<name>.pgm`` beside it
    (trinary: 0 occupied, 254 free). The start, if set, goes in a ``start_xy`` key."""
    yaml_path = Path(os.fspath(yaml_path))
    if yaml_path.suffix.lower() not in YAML_EXTS:
        raise ValueError(f"{yaml_path}: save_ros writes .yaml or .yml files")
    pgm = yaml_path.with_suffix(".pgm")
    Image.fromarray(np.where(gm.occupied, 0, 254).astype(np.uint8)[::-1]).save(pgm)
    lines = [
        f"image: {pgm.name}",
        "mode: trinary",
        f"resolution: {float(gm.res_m)!r}",
        f"origin: [{float(gm.origin_m[0])!r}, {float(gm.origin_m[1])!r}, "
        f"{float(gm.meta.get('origin_yaw', 0.0))!r}]",
        "negate: 0",
        "occupied_thresh: 0.65",
        "free_thresh: 0.196",
    ]
    if gm.start_xy is not None:
        lines.append(f"start_xy: [{float(gm.start_xy[0])!r}, {float(gm.start_xy[1])!r}]")
    yaml_path.write_text("\n".join(lines) + "\n")
