"""Maps unlike the training scenes, for the generalisation rows of Table I.

    python benchmarks/make_generalisation_maps.py --out benchmarks/maps

Writes PNG maps in the DungeonMaps convention (127 occupied, 195 free, 208 start block),
seeded: ``cave_*`` (cellular-automaton caves: organic walls, no straight lines) and
``office_*`` (a floor plan: a central corridor with rooms of random widths on both
sides, one door each). Nothing of this kind is in the training scenes (pillars,
partitions, maze). Run with ``benchmarks/table1.py --map-dir benchmarks/maps``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import tyro
from scipy import ndimage as ndi

from explore_env.maps import GridMap, random_start, save_png, validate_map


@dataclass
class Args:
    out: str = "benchmarks/maps"
    """folder to write the PNGs into"""
    n: int = 2
    """maps of each kind"""
    res_m: float = 0.2
    """resolution the maps are drawn at (metres per pixel)"""
    side_m: float = 60.0
    """map side in metres"""


def cave(rng: np.random.Generator, h: int, w: int, res_m: float) -> np.ndarray:
    """Cellular-automaton cave on a 1 m lattice, upsampled, largest free region kept."""
    k = max(1, int(round(1.0 / res_m)))
    hc, wc = h // k, w // k
    occ = rng.random((hc, wc)) < 0.45
    for _ in range(5):
        n = ndi.convolve(occ.astype(int), np.ones((3, 3), int), mode="constant", cval=1)
        occ = n >= 5
    occ[:1], occ[-1:], occ[:, :1], occ[:, -1:] = True, True, True, True
    occ = np.kron(occ, np.ones((k, k), bool))[:h, :w]
    occ = ndi.binary_opening(occ, np.ones((3, 3), bool))  # no one-cell specks
    lab, n = ndi.label(~occ)
    if n > 1:
        sizes = ndi.sum(np.ones_like(lab), lab, index=np.arange(1, n + 1))
        occ = lab != (1 + int(np.argmax(sizes)))
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
    return occ


def office(rng: np.random.Generator, h: int, w: int, res_m: float) -> np.ndarray:
    """A corridor along the middle, rooms of 4-9 m width on both sides, one door each."""
    c = lambda m: max(2, int(round(m / res_m)))  # noqa: E731
    occ = np.zeros((h, w), bool)
    t = c(0.4)
    occ[:t], occ[-t:], occ[:, :t], occ[:, -t:] = True, True, True, True
    mid = h // 2
    half = c(1.5)
    for y in (mid - half - t, mid + half):  # corridor walls
        occ[y : y + t, :] = True
    for lo, hi in ((0, mid - half - t), (mid + half + t, h)):
        x = t
        while x < w - t:
            x2 = min(w - t, x + c(rng.uniform(4.0, 9.0)))
            occ[lo:hi, x2 : x2 + t] = True  # partition wall between rooms
            door = int(rng.integers(x + c(0.5), max(x + c(0.6), x2 - c(1.5))))
            wall_y = mid - half - t if lo == 0 else mid + half
            occ[wall_y : wall_y + t, door : door + c(1.2)] = False  # the room's door
            x = x2 + t
    occ[:t], occ[-t:], occ[:, :t], occ[:, -t:] = True, True, True, True
    return occ


def main(args: Args) -> None:
    os.makedirs(args.out, exist_ok=True)
    n = int(round(args.side_m / args.res_m))
    for kind, fn in (("cave", cave), ("office", office)):
        for i in range(args.n):
            rng = np.random.default_rng(1000 + i)
            occ = fn(rng, n, n, args.res_m)
            gm = GridMap(occ, args.res_m, None, name=f"{kind}_{i}")
            gm.start_xy = random_start(gm, rng, 0.5)
            validate_map(gm)
            path = os.path.join(args.out, f"{kind}_{i}.png")
            save_png(gm, path)
            print(f"wrote {path}: {occ.shape}, free {100 * (~occ).mean():.0f}%")


if __name__ == "__main__":
    main(tyro.cli(Args))
