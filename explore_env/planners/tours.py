"""Tour search and set cover for the planners and the oracle: open tours (2-opt + Or-opt),
gain-discounted routes, greedy weighted set cover, and graph path lengths.

Tours (``tour_2opt`` and ``route_discounted``) are our own 2-opt + Or-opt local search in
numba rather than OR-tools: tours have at most a few dozen stops, so a local search
converges in well under a millisecond, is deterministic (OR-tools' guided local search is
bounded by wall time, so its answer depends on the machine's load), and needs no extra
dependency.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..world.grid import segment_is_free

# --------------------------------------------------------------------------- tours

@njit(cache=True)
def _open_length(D, order):
    s = 0.0
    for k in range(1, order.size):
        s += D[order[k - 1], order[k]]
    return s


@njit(cache=True)
def _two_opt_open(D, order):
    """2-opt on an open path with order[0] fixed. In place; True if it improved."""
    n = order.size
    improved = False
    again = True
    while again:
        again = False
        for i in range(1, n - 1):
            a, b = order[i - 1], order[i]
            for j in range(i + 1, n):
                c = order[j]
                delta = D[a, c] - D[a, b]
                if j + 1 < n:
                    d = order[j + 1]
                    delta += D[b, d] - D[c, d]
                if delta < -1e-9:
                    order[i:j + 1] = order[i:j + 1][::-1].copy()
                    again = improved = True
                    b = order[i]
    return improved


@njit(cache=True)
def _or_opt_open(D, order):
    """Or-opt on an open path with order[0] fixed: move a run of 1-3 stops (either way
    round) to another place. In place; True if it improved."""
    n = order.size
    improved = False
    again = True
    while again:
        again = False
        for seg in range(1, 4):
            for i in range(1, n - seg + 1):
                j = i + seg - 1  # the run is order[i..j]
                p, s0, s1 = order[i - 1], order[i], order[j]
                # removal gain
                if j + 1 < n:
                    q = order[j + 1]
                    rem = D[p, s0] + D[s1, q] - D[p, q]
                else:
                    rem = D[p, s0]
                best, bk, brev = 1e-9, -1, False  # the saving of the best move found
                for k in range(0, n):  # insert between order[k] and order[k+1] (or at the end)
                    if k >= i - 1 and k <= j:
                        continue
                    u = order[k]
                    if k + 1 < n:
                        v = order[k + 1]
                        fwd = D[u, s0] + D[s1, v] - D[u, v]
                        rev = D[u, s1] + D[s0, v] - D[u, v]
                    else:
                        fwd = D[u, s0]
                        rev = D[u, s1]
                    if rem - fwd > best:
                        best, bk, brev = rem - fwd, k, False
                    if rem - rev > best:
                        best, bk, brev = rem - rev, k, True
                if bk >= 0:
                    run = order[i:j + 1].copy()
                    if brev:
                        run = run[::-1].copy()
                    rest = np.concatenate((order[:i], order[j + 1:]))
                    kk = bk if bk < i else bk - seg  # position of order[bk] in rest
                    order[:] = np.concatenate((rest[:kk + 1], run, rest[kk + 1:]))
                    again = improved = True
                    break
            if again:
                break
    return improved


@njit(cache=True)
def _nearest_neighbour(D):
    n = D.shape[0]
    order = np.zeros(n, np.int64)
    used = np.zeros(n, np.bool_)
    used[0] = True
    for k in range(1, n):
        prev = order[k - 1]
        best, bj = np.inf, -1
        for j in range(n):
            if not used[j] and (bj < 0 or D[prev, j] < best):
                best, bj = D[prev, j], j
        order[k] = bj
        used[bj] = True
    return order


def tour_2opt(D: np.ndarray) -> np.ndarray:
    """Short open tour from stop 0 over all stops of the symmetric distance matrix ``D``
    (K, K): nearest neighbour, then 2-opt and Or-opt until neither improves. (K,) order."""
    D = np.ascontiguousarray(D, np.float64)
    if len(D) <= 2:
        return np.arange(len(D))
    order = _nearest_neighbour(D)
    for _ in range(100):
        a = _two_opt_open(D, order)
        b = _or_opt_open(D, order)
        if not (a or b):
            break
    return order


def tour_length(D: np.ndarray, order: np.ndarray) -> float:
    return float(_open_length(np.ascontiguousarray(D, np.float64), np.asarray(order, np.int64)))


@njit(cache=True)
def _discounted(D, gain, lam, order):
    """sum_k gain[o_k] * exp(-lam * C_k) along the open route order (order[0] the start)."""
    c = 0.0
    v = 0.0
    for k in range(1, order.size):
        c += D[order[k - 1], order[k]]
        v += gain[order[k]] * math.exp(-lam * c)
    return v


@njit(cache=True)
def _improve_discounted(D, gain, lam, order):
    """2-opt reversals and Or-opt moves (runs of 1-3) accepted when they raise the
    discounted value; first improvement, until none does. In place."""
    n = order.size
    best = _discounted(D, gain, lam, order)
    for _ in range(200):
        found = False
        for i in range(1, n - 1):
            for j in range(i + 1, n):
                cand = order.copy()
                cand[i:j + 1] = order[i:j + 1][::-1]
                v = _discounted(D, gain, lam, cand)
                if v > best * (1 + 1e-12) + 1e-12:
                    order[:] = cand
                    best = v
                    found = True
        for seg in range(1, 4):
            for i in range(1, n - seg + 1):
                run = order[i:i + seg].copy()
                rest = np.concatenate((order[:i], order[i + seg:]))
                for k in range(1, rest.size + 1):
                    if k == i:
                        continue
                    for rv in range(2):
                        r = run[::-1].copy() if rv else run
                        cand = np.concatenate((rest[:k], r, rest[k:]))
                        v = _discounted(D, gain, lam, cand)
                        if v > best * (1 + 1e-12) + 1e-12:
                            order[:] = cand
                            best = v
                            found = True
                            break
                    if found:
                        break
                if found:
                    break
            if found:
                break
        if not found:
            break
    return best


def route_discounted(D: np.ndarray, gain: np.ndarray, lam: float) -> tuple[np.ndarray, float]:
    """Open route from stop 0 over every stop of ``D`` (K, K) maximising
    ``sum gain_i * exp(-lam * cost_i)`` (``gain[0]`` is ignored): greedy construction by
    that utility, then 2-opt and Or-opt. Returns (order (K,), value)."""
    D = np.ascontiguousarray(D, np.float64)
    gain = np.ascontiguousarray(gain, np.float64)
    n = len(D)
    order = [0]
    left = set(range(1, n))
    c = 0.0
    while left:
        prev = order[-1]
        j = max(sorted(left), key=lambda q: gain[q] * math.exp(-lam * (c + D[prev, q])))
        c += D[prev, j]
        order.append(j)
        left.remove(j)
    order = np.asarray(order, np.int64)
    if n <= 2:
        return order, float(_discounted(D, gain, lam, order))
    return order, float(_improve_discounted(D, gain, float(lam), order))


# --------------------------------------------------------------------------- helpers

def graph_csr(g) -> csr_matrix:
    """The graph's undirected edges as a symmetric sparse matrix of their lengths (m):
    straight edges their Euclidean length, bridges the length of their polyline."""
    e = g.edges
    n = g.n
    if len(e) == 0:
        return csr_matrix((n, n))
    w = np.maximum(np.asarray(g.weights, np.float64), 1e-9)
    rows, cols = np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])
    return csr_matrix((np.concatenate([w, w]), (rows, cols)), shape=(n, n))


def pairwise_path_lengths(g, nodes: np.ndarray) -> np.ndarray:
    """(K, K) graph path lengths (m) between ``nodes``: one Dijkstra per node of the set
    (scipy), inf where apart."""
    nodes = np.asarray(nodes, np.int64)
    D = dijkstra(graph_csr(g), directed=False, indices=nodes)[:, nodes]
    return np.minimum(D, D.T)


@njit(cache=True)
def coverage_pairs(belief, vp, fp, range_cells):
    """(V, F) bool: frontier point f is within range of viewpoint v and the segment
    between the cell centres crosses only FREE cells."""
    V, F = vp.shape[0], fp.shape[0]
    out = np.zeros((V, F), np.bool_)
    r2 = range_cells * range_cells
    for a in range(V):
        y0, x0 = vp[a, 0] + 0.5, vp[a, 1] + 0.5
        for b in range(F):
            y1, x1 = fp[b, 0] + 0.5, fp[b, 1] + 0.5
            if (x1 - x0) ** 2 + (y1 - y0) ** 2 > r2:
                continue
            out[a, b] = segment_is_free(belief, x0, y0, x1, y1)
    return out


def greedy_set_cover(cover: np.ndarray, weight: np.ndarray, tie: np.ndarray | None = None,
                     goal: float = 1.0, min_gain: float = 0.0) -> list[int]:
    """Greedy weighted set cover: rows of ``cover`` (V, F) bool are sets, columns elements
    of ``weight`` (F,). Picks the row covering the most uncovered weight (ties: smallest
    ``tie``, then lowest index) until ``goal`` of the coverable weight is covered or no
    row adds more than ``min_gain``."""
    V = cover.shape[0]
    if V == 0:
        return []
    tie = np.zeros(V) if tie is None else np.asarray(tie, np.float64)
    w = np.asarray(weight, np.float64)
    coverable = w[cover.any(0)].sum()
    left = np.ones(cover.shape[1], bool)
    chosen: list[int] = []
    done = 0.0
    while done < goal * coverable - 1e-9:
        gains = cover[:, left] @ w[left]
        gbest = gains.max()
        if gbest <= max(min_gain, 0.0):
            break
        cands = np.flatnonzero(gains >= gbest - 1e-9)
        k = int(cands[np.lexsort((cands, tie[cands]))[0]])
        chosen.append(k)
        done += gbest
        left &= ~cover[k]
    return chosen
