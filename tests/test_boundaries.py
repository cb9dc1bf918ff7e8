"""Frontier and border cells on hand-made grids, and their thinning into nodes."""

import numpy as np

from explore_env.graph.boundaries import border_cells, frontier_cells, thin_cells
from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN

U, F, O = UNKNOWN, FREE, OCCUPIED


def test_frontier_and_border_on_a_hand_made_grid():
    g = np.array(
        [
            [O, O, O, O, O],
            [O, F, F, F, U],
            [O, F, F, F, U],
            [O, F, F, F, U],
            [O, O, O, O, O],
        ],
        np.int8,
    )
    fr = frontier_cells(g)
    bo = border_cells(g)
    expect_fr = np.zeros_like(fr)
    expect_fr[1:4, 3] = True
    assert (fr == expect_fr).all()
    expect_bo = np.zeros_like(bo)
    expect_bo[1, 1:4] = True
    expect_bo[3, 1:4] = True
    expect_bo[1:4, 1] = True
    assert (bo == expect_bo).all()


def test_diagonal_neighbours_do_not_count():
    g = np.array([[F, O], [U, F]], np.int8)
    g[1, 0] = O
    g[0, 1] = F
    g2 = np.array([[F, F], [F, U]], np.int8)
    # (0,0) touches the unknown cell only diagonally
    assert not frontier_cells(g2)[0, 0]
    assert frontier_cells(g2)[0, 1] and frontier_cells(g2)[1, 0]


def test_thinning_keeps_one_node_per_block_on_the_mask():
    m = np.zeros((40, 40), bool)
    m[10, :] = True
    cells, w = thin_cells(m, 5)
    assert len(cells) == 8
    assert m[cells[:, 0], cells[:, 1]].all()
    assert w.sum() == m.sum()
    assert len(thin_cells(np.zeros((5, 5), bool), 3)[0]) == 0


def test_thinning_a_cell_list_equals_thinning_its_mask():
    from explore_env.graph.boundaries import thin_cell_list

    rng = np.random.default_rng(3)
    for shape, p, s in [((37, 51), 0.3, 5), ((20, 20), 0.02, 3), ((9, 64), 0.9, 4), ((5, 5), 0.0, 2)]:
        mask = rng.random(shape) < p
        want = thin_cells(mask, s)
        got = thin_cell_list(np.argwhere(mask), shape, s)
        assert all(np.array_equal(a, b) for a, b in zip(want, got)), shape
