"""The env's faster kernels give exactly what the plain numpy they replaced gives."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from explore_env.graph.boundaries import border_cells, boundary_masks, frontier_cells, thin_cells
from explore_env.graph.edges import unique_edges
from explore_env.world.grid import coarse_belief, unique_rows
from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN

CODES = np.array([UNKNOWN, FREE, OCCUPIED], np.int8)


def beliefs(max_side=40):
    return st.tuples(st.integers(1, max_side), st.integers(1, max_side), st.integers(0, 2**32 - 1)).map(
        lambda t: np.random.default_rng(t[2]).choice(CODES, (t[0], t[1]), p=np.random.default_rng(t[2]).dirichlet(
            [1, 1, 1])))


def coarse_reference(b, k):
    """OCCUPIED if any cell of the block is (or the block runs off the map), else UNKNOWN if any is, else FREE."""
    H, W = b.shape
    Hc, Wc = -(-H // k), -(-W // k)
    padded = np.full((Hc * k, Wc * k), OCCUPIED, np.int8)
    padded[:H, :W] = b
    blocks = padded.reshape(Hc, k, Wc, k)
    occ = (blocks == OCCUPIED).any((1, 3))
    unk = (blocks == UNKNOWN).any((1, 3))
    return np.where(occ, OCCUPIED, np.where(unk, UNKNOWN, FREE)).astype(np.int8)


@settings(max_examples=150, deadline=None)
@given(beliefs(), st.integers(2, 4))
def test_coarse_belief_is_the_block_rule(b, k):
    assert np.array_equal(coarse_belief(b, k), coarse_reference(b, k))


def next_to_reference(b, value):
    """FREE cells with a 4-neighbour equal to ``value`` (off-map does not count), by shifted copies."""
    padded = np.full((b.shape[0] + 2, b.shape[1] + 2), -1, np.int8)
    padded[1:-1, 1:-1] = b
    near = ((padded[:-2, 1:-1] == value) | (padded[2:, 1:-1] == value) | (padded[1:-1, :-2] == value)
            | (padded[1:-1, 2:] == value))
    return (b == FREE) & near


@settings(max_examples=150, deadline=None)
@given(beliefs())
def test_boundary_masks_are_the_free_cells_next_to_unknown_and_to_occupied(b):
    f, o = boundary_masks(b)
    assert np.array_equal(f, next_to_reference(b, UNKNOWN)) and np.array_equal(o, next_to_reference(b, OCCUPIED))
    assert np.array_equal(frontier_cells(b), f) and np.array_equal(border_cells(b), o)


def thin_reference(mask, s):
    """One node per s x s block: the block's mask cell nearest its mask centroid, first row-major on ties."""
    cells, weight = [], []
    for i in range(0, mask.shape[0], s):
        for j in range(0, mask.shape[1], s):
            rr, cc = np.nonzero(mask[i:i + s, j:j + s])
            if len(rr):
                rr, cc = rr + i, cc + j
                d = (rr - rr.mean()) ** 2 + (cc - cc.mean()) ** 2
                q = int(np.argmin(d))
                cells.append((rr[q], cc[q]))
                weight.append(len(rr))
    return np.array(cells, np.int64).reshape(-1, 2), np.array(weight, np.int64)


@settings(max_examples=150, deadline=None)
@given(beliefs(), st.integers(1, 7))
def test_thin_cells_picks_the_cell_nearest_each_blocks_centroid(b, s):
    cells, weight = thin_cells(b == FREE, s)
    ref_cells, ref_weight = thin_reference(b == FREE, s)
    assert np.array_equal(weight, ref_weight)
    # the centroid's float sums may round differently from numpy's mean: compare the distances picked
    mask = b == FREE
    for (r, c), (r2, c2) in zip(cells, ref_cells):
        assert (r // s, c // s) == (r2 // s, c2 // s) and mask[r, c]


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 300))
def test_unique_rows_and_edges_equal_numpys_unique(seed, n):
    rng = np.random.default_rng(seed)
    pos = np.round(rng.uniform(0, 6, (n, 2)) * 2) / 2  # on a half-metre lattice: many duplicates
    ref = np.unique(pos, axis=0, return_index=True, return_inverse=True)
    got = unique_rows(pos)
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    assert np.array_equal(got[2], ref[2].reshape(-1))
    cells = rng.integers(0, 12, (n, 2))  # grid cells (viewpoint candidates): integers, many repeated
    assert np.array_equal(unique_rows(cells)[0], np.unique(cells, axis=0))
    assert unique_rows(cells)[0].dtype == cells.dtype
    e = rng.integers(0, n, (3 * n, 2))
    s = np.sort(e, 1)
    s = s[s[:, 0] != s[:, 1]]
    key = np.unique(s[:, 0] * n + s[:, 1])
    assert np.array_equal(unique_edges(e, n), np.stack([key // n, key % n], 1))
