"""The covers and tours behind FAEL-like, TARE-like, the teacher and the oracle (explore_env.planners.tours) against
references that share none of their code: exhaustive search on instances small enough to enumerate, the greedy
rule restated step by step, and local optimality checked move by move."""

import itertools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from explore_env.planners.tours import greedy_set_cover, route_discounted, tour_2opt, tour_length


def points(seed, k):
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 20, (k, 2))
    return np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1))


def open_length(D, order):
    return sum(D[a, b] for a, b in zip(order, order[1:]))


def discounted(D, gain, lam, order):
    c = v = 0.0
    for a, b in zip(order, order[1:]):
        c += D[a, b]
        v += gain[b] * math.exp(-lam * c)
    return v


# --------------------------------------------------------------------------- open tours

@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10**6), st.integers(1, 8))
def test_the_open_tour_is_a_tour_from_the_start_no_reversal_or_move_shortens_and_it_is_near_the_optimum(seed, k):
    D = points(seed, k)
    order = list(tour_2opt(D))
    assert order[0] == 0 and sorted(order) == list(range(k))
    L = open_length(D, order)
    assert math.isclose(tour_length(D, np.array(order)), L, rel_tol=1e-12, abs_tol=1e-12)
    for i in range(1, k - 1):  # 2-opt: no reversal of order[i..j] is shorter
        for j in range(i + 1, k):
            assert open_length(D, order[:i] + order[i:j + 1][::-1] + order[j + 1:]) >= L - 1e-9
    for i in range(1, k):  # Or-opt of one stop: no other place for it is shorter
        rest = order[:i] + order[i + 1:]
        for at in range(1, k):
            assert open_length(D, rest[:at] + [order[i]] + rest[at:]) >= L - 1e-9
    best = min(open_length(D, [0, *p]) for p in itertools.permutations(range(1, k)))
    assert L <= 1.25 * best + 1e-9  # a local optimum, within a quarter of the exhaustive one on these sizes


def test_the_open_tour_of_points_on_a_line_sweeps_them_in_order_and_is_optimal():
    x = np.array([0.0, 5.0, 1.0, 3.0, 2.0, 4.0])
    D = np.abs(x[:, None] - x[None])
    order = tour_2opt(D)
    assert list(x[order]) == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]


# --------------------------------------------------------------------------- gain-discounted routes

@settings(max_examples=50, deadline=None)
@given(st.integers(0, 10**6), st.integers(2, 7), st.sampled_from([0.01, 0.15, 0.5]))
def test_the_discounted_route_reports_its_own_value_no_move_raises_it_and_it_is_near_the_optimum(seed, k, lam):
    D = points(seed, k)
    gain = np.random.default_rng(seed + 1).uniform(0, 50, k)
    order, value = route_discounted(D, gain, lam)
    order = list(order)
    assert order[0] == 0 and sorted(order) == list(range(k))
    v = discounted(D, gain, lam, order)
    assert math.isclose(value, v, rel_tol=1e-9, abs_tol=1e-9)  # gain[0] (the start) never counts
    for i in range(1, k - 1):
        for j in range(i + 1, k):
            assert discounted(D, gain, lam, order[:i] + order[i:j + 1][::-1] + order[j + 1:]) <= v * (1 + 1e-9) + 1e-9
    best = max(discounted(D, gain, lam, [0, *p]) for p in itertools.permutations(range(1, k)))
    assert v >= 0.9 * best - 1e-9


def test_a_zero_discount_values_every_order_alike_and_a_steep_one_takes_the_nearest_first():
    D = points(7, 5)
    gain = np.array([0.0, 1.0, 1.0, 1.0, 1.0])
    _, v = route_discounted(D, gain, 0.0)
    assert math.isclose(v, 4.0)
    order, _ = route_discounted(D, gain, 50.0)
    assert order[1] == int(np.argmin(np.where(np.arange(5) == 0, np.inf, D[0])))


# --------------------------------------------------------------------------- the greedy cover

def greedy_reference(cover, weight, tie, goal, min_gain):
    """The rule of the docstring, restated: repeatedly take the set that adds the most uncovered weight (ties: the
    smallest tie value, then the lowest index) until goal x the coverable weight is covered or no set adds more
    than min_gain."""
    V, F = cover.shape
    coverable = sum(weight[f] for f in range(F) if any(cover[v, f] for v in range(V)))
    covered, chosen = set(), []
    while sum(weight[f] for f in covered) < goal * coverable - 1e-9:
        adds = [sum(weight[f] for f in range(F) if cover[v, f] and f not in covered) for v in range(V)]
        top = max(adds)
        if top <= max(min_gain, 0.0):
            break
        k = min((v for v in range(V) if adds[v] >= top - 1e-9), key=lambda v: (tie[v], v))
        chosen.append(k)
        covered |= {f for f in range(F) if cover[k, f]}
    return chosen


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 10**6), st.integers(0, 6), st.integers(0, 9), st.sampled_from([1.0, 0.8, 0.5]),
       st.sampled_from([0.0, 1.0, 3.0]), st.booleans())
def test_the_greedy_cover_is_the_greedy_rule_step_by_step(seed, v, f, goal, min_gain, integer_weights):
    rng = np.random.default_rng(seed)
    cover = rng.random((v, f)) < 0.35
    weight = rng.integers(1, 4, f).astype(float) if integer_weights else rng.uniform(0.1, 3.0, f)
    tie = rng.integers(0, 3, v).astype(float)  # many ties: the tie rule matters
    assert greedy_set_cover(cover, weight, tie, goal, min_gain) == greedy_reference(cover, weight, tie, goal,
                                                                                    min_gain)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10**6), st.integers(1, 6), st.integers(1, 8))
def test_the_full_greedy_cover_covers_everything_coverable_and_is_within_the_greedy_bound_of_the_optimum(seed, v, f):
    rng = np.random.default_rng(seed)
    cover = rng.random((v, f)) < 0.4
    weight = np.ones(f)
    chosen = greedy_set_cover(cover, weight)
    coverable = cover.any(0)
    assert (cover[chosen].any(0) == coverable).all() if chosen else not coverable.any()
    assert len(set(chosen)) == len(chosen)
    best = next(r for r in range(v + 1) for s in itertools.combinations(range(v), r)
                if (cover[list(s)].any(0) if s else np.zeros(f, bool)).sum() == coverable.sum())
    harmonic = sum(1.0 / i for i in range(1, f + 1))
    assert len(chosen) <= best * harmonic + 1e-9  # greedy's H(max set size) guarantee, loosened to H(F)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10**6), st.integers(9, 16))
def test_larger_open_tours_are_two_opt_and_or_opt_local_optima(seed, k):
    """Beyond exhaustive search: no reversal and no single-stop move shortens the tour (the local search ran to
    its end, both of its moves)."""
    D = points(seed, k)
    order = list(tour_2opt(D))
    assert order[0] == 0 and sorted(order) == list(range(k))
    L = open_length(D, order)
    for i in range(1, k - 1):
        for j in range(i + 1, k):
            assert open_length(D, order[:i] + order[i:j + 1][::-1] + order[j + 1:]) >= L - 1e-9
    for i in range(1, k):
        rest = order[:i] + order[i + 1:]
        for at in range(1, k):
            assert open_length(D, rest[:at] + [order[i]] + rest[at:]) >= L - 1e-9


# --------------------------------------------------------------------------- graph path lengths

@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10**6), st.integers(2, 9))
def test_pairwise_path_lengths_are_floyd_warshalls_over_the_graphs_edges(seed, n):
    from explore_env.planners.tours import graph_csr, pairwise_path_lengths

    rng = np.random.default_rng(seed)
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n) if rng.random() < 0.4]

    class G:  # the fields a graph's path lengths read: its node count, edges and their lengths
        pass

    g = G()
    g.n = n
    g.edges = np.asarray(pairs, np.int64).reshape(-1, 2)
    g.weights = rng.uniform(0.0, 5.0, len(pairs))
    g.weights[: len(pairs) // 4] = 0.0  # zero-length edges count as (almost) zero, never as missing
    W = np.full((n, n), np.inf)
    np.fill_diagonal(W, 0.0)
    for (a, b), w in zip(pairs, g.weights):
        W[a, b] = W[b, a] = min(W[a, b], max(w, 1e-9))
    for m in range(n):  # Floyd-Warshall
        W = np.minimum(W, W[:, m:m + 1] + W[m:m + 1, :])
    nodes = rng.permutation(n)[: max(1, n // 2)]
    D = pairwise_path_lengths(g, nodes)
    np.testing.assert_allclose(D, W[np.ix_(nodes, nodes)], rtol=1e-12, atol=1e-9)
    assert graph_csr(g).shape == (n, n) and (graph_csr(g) != graph_csr(g).T).nnz == 0  # undirected


def test_a_partial_cover_stops_exactly_at_its_goal():
    cover = np.array([[1, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], bool)  # the first set covers exactly half
    assert greedy_set_cover(cover, np.ones(4), goal=0.5) == [0]
    assert greedy_set_cover(cover, np.ones(4), goal=0.51) == [0, 1]
