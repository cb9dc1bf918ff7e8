"""Maps unlike the training scenes, for the unseen-maps rows of Table I.

    python benchmarks/make_generalisation_maps.py --out benchmarks/maps

Writes PNG maps in the DungeonMaps convention (127 occupied, 195 free, 208 start block)
from the package's scene generators with seeds no training run uses (1000, 1001, ...):
``cave_*`` (cellular-automaton caves: organic walls, no straight lines, 60 x 60 m),
``office_*`` (furnished rooms with 0.8-1.2 m doors off a corridor network, 80 x 60 m) and
``warehouse_*`` (halls of long shelf aisles with pallets, 80 x 60 m). The shipped policies
trained on the paper's scenes only (pillars, partitions, maze). Run with
``benchmarks/table1.py --map-dir benchmarks/maps``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import tyro

from explore_env.world.mapio import save_png
from explore_env.world.scenes import make_scene
from explore_env.world.specs import GRID


@dataclass
class Args:
    out: str = "benchmarks/maps"
    """folder to write the PNGs into"""
    n: int = 2
    """maps of each kind"""
    res_m: float = GRID.res_m
    """resolution the maps are drawn at (metres per pixel)"""
    kinds: list[str] = field(default_factory=lambda: ["cave", "office", "warehouse"])
    """scene families to write (make_scene names), each at its default size"""
    first_seed: int = 1000
    """seed of map 0 of each kind"""


def main(args: Args) -> None:
    os.makedirs(args.out, exist_ok=True)
    for kind in args.kinds:
        for i in range(args.n):
            gm = make_scene(kind, args.first_seed + i, res_m=args.res_m)
            path = os.path.join(args.out, f"{kind}_{i}.png")
            save_png(gm, path)
            print(f"wrote {path}: {gm.shape}, free {100 * gm.free.mean():.0f}%")


if __name__ == "__main__":
    main(tyro.cli(Args))
