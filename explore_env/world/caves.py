"""Cave scene: ``cave`` (registered in ``scenes.make_scene``), an unseen family for testing.

``cave(rng, h, w, res)`` has the signature of the other generators: a cellular automaton on
a 1 m lattice (45 % rock, five smoothing rounds: a cell is rock when 5 of its 3 x 3 block
are), upsampled to the grid, one-cell specks opened away, and the largest free region
kept (the rest filled); where nothing is wide enough for a start (a few small maps) one
chamber in the middle instead. Organic walls, no straight lines, passages from about 1 m up.
Pockets a robot of radius 0.25 m cannot reach are filled as in ``floorplans``.
Output depends only on ``rng``.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage as ndi

from .floorplans import fill_unreachable
from .grid import cells_nearest
from .maps import GridMap, start_cells

ROCK_P = 0.45
SMOOTHING_ROUNDS = 5
LATTICE_M = 1.0
MIN_CHAMBER_M = 0.6  # a cave whose widest spot is narrower (half-width) becomes one chamber: room for a start


def cave(rng: np.random.Generator, h: int, w: int, res: float) -> np.ndarray:
    """Cellular-automaton cave on a 1 m lattice, upsampled, largest free region kept."""
    k = max(1, cells_nearest(LATTICE_M, res))
    hc, wc = max(3, -(-h // k)), max(3, -(-w // k))
    occ = rng.random((hc, wc)) < ROCK_P
    for _ in range(SMOOTHING_ROUNDS):
        n = ndi.convolve(occ.astype(int), np.ones((3, 3), int), mode="constant", cval=1)
        occ = n >= 5
    occ[:1], occ[-1:], occ[:, :1], occ[:, -1:] = True, True, True, True
    occ = np.kron(occ, np.ones((k, k), bool))[:h, :w]
    occ = ndi.binary_opening(occ, np.ones((3, 3), bool))  # no one-cell specks
    t = max(2, cells_nearest(0.4, res))
    occ[:t], occ[-t:], occ[:, :t], occ[:, -t:] = True, True, True, True
    lab, n = ndi.label(~occ)
    if n > 1:
        sizes = ndi.sum(np.ones_like(lab), lab, index=np.arange(1, n + 1))
        occ = lab != (1 + int(np.argmax(sizes)))
    if n == 0 or ndi.distance_transform_edt(~occ).max() * res < MIN_CHAMBER_M:
        occ = _chamber(h, w, t)  # all rock, or no spot wide enough for a start (small maps)
    occ = fill_unreachable(occ, res)
    if not start_cells(GridMap(occ, res)).any():
        occ = fill_unreachable(_chamber(h, w, t), res)  # no cell a start could be drawn on (the maps' own rule)
    return occ


def _chamber(h: int, w: int, t: int) -> np.ndarray:
    """One chamber in the middle of the map, walls ``t`` cells thick round the edge."""
    occ = np.ones((h, w), bool)
    occ[h // 4: 3 * h // 4, w // 4: 3 * w // 4] = False
    occ[:t], occ[-t:], occ[:, :t], occ[:, -t:] = True, True, True, True
    return occ
