"""ESDF and medial-axis skeleton."""

import numpy as np
from scipy import ndimage as ndi
from skimage.morphology import medial_axis as sk_medial_axis

from explore_env.graph.axis import medial_axis
from explore_env.graph.skeleton import esdf, skeleton_nodes
from explore_env.world.maps import FREE, OCCUPIED, UNKNOWN


def corridor_belief():
    b = np.full((40, 60), OCCUPIED, np.int8)
    b[10:30, 5:55] = FREE
    b[10:30, 50:55] = UNKNOWN
    return b


def test_esdf_is_the_exact_distance_to_non_free():
    rng = np.random.default_rng(0)
    b = np.where(rng.random((50, 70)) < 0.97, FREE, OCCUPIED).astype(np.int8)
    ref = ndi.distance_transform_edt(np.pad(b == FREE, 1))[1:-1, 1:-1] * 0.2
    assert np.allclose(esdf(b, 0.2), ref, atol=1e-5)


def test_medial_axis_matches_scikit_image_up_to_tie_breaking():
    free = np.zeros((40, 40), bool)
    free[5:35, 5:25] = True
    ours, theirs = medial_axis(free), sk_medial_axis(free, rng=0)
    assert ours.sum() > 0
    # both are thin sets on the same axis: every cell of ours is within one cell of theirs
    near = ndi.binary_dilation(theirs, np.ones((3, 3), bool))
    assert near[ours].all()


def test_skeleton_nodes_lie_in_free_space_with_their_clearance():
    b = corridor_belief()
    e = esdf(b, 0.2)
    cells, d = skeleton_nodes(b, e, 0.2, spacing_cells=5, min_clearance_m=0.3)
    assert len(cells) >= 5
    assert (b[cells[:, 0], cells[:, 1]] == FREE).all()
    assert np.allclose(d, e[cells[:, 0], cells[:, 1]])
    assert (d >= 0.3).all()
    # the corridor's axis runs along its middle rows: all of it is covered by nodes
    # (the medial axis also sends spurs into the corners, which are allowed)
    mid = cells[np.abs(cells[:, 0] - 19.5) <= 2]
    assert len(mid) >= 6
    assert np.ptp(mid[:, 1]) >= 25


def test_axis_inputs_are_the_block_centres_clearance_bit_for_bit():
    from explore_env.graph.skeleton import axis_inputs
    from explore_env.world.grid import coarse_belief

    rng = np.random.default_rng(5)
    b = np.where(rng.random((41, 57)) < 0.9, FREE, np.where(rng.random((41, 57)) < 0.5, OCCUPIED, UNKNOWN))
    b = b.astype(np.int8)
    for e in (esdf(b, 0.2), esdf(b, 0.2).astype(np.float64)):
        for k, scale in ((2, 0.4), (3, 0.6)):
            free, dist = axis_inputs(b, k, e, scale)
            coarse_free = coarse_belief(b, k) == FREE
            H, W = b.shape
            rr = np.minimum(np.arange(coarse_free.shape[0]) * k + k // 2, H - 1)
            cc = np.minimum(np.arange(coarse_free.shape[1]) * k + k // 2, W - 1)
            want = np.where(coarse_free, e[np.ix_(rr, cc)] / scale, 0.0)
            assert np.array_equal(free, coarse_free) and dist.dtype == want.dtype and np.array_equal(dist, want)
