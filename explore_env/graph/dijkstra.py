"""Shortest paths over the graph's weighted undirected edges: one binary-heap Dijkstra, used whole
(``graph_dijkstra``, every node's distance and predecessor from the robot) and as a relaxation outwards from a node
whose distance just dropped, over the edges and some extra ones (``relax_from``: the bridges' repair).

Ties go to the first relaxation (edges in their given order), so equal inputs give equal trees.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _heap_push(hk, hv, n, key, val):
    i = n
    hk[i] = key
    hv[i] = val
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= hk[i]:
            break
        hk[p], hk[i] = hk[i], hk[p]
        hv[p], hv[i] = hv[i], hv[p]
        i = p
    return n + 1


@njit(cache=True, nogil=True)
def _heap_pop(hk, hv, n):
    key = hk[0]
    val = hv[0]
    n -= 1
    hk[0] = hk[n]
    hv[0] = hv[n]
    i = 0
    while True:
        a = 2 * i + 1
        if a >= n:
            break
        b = a + 1
        m = b if (b < n and hk[b] < hk[a]) else a
        if hk[i] <= hk[m]:
            break
        hk[m], hk[i] = hk[i], hk[m]
        hv[m], hv[i] = hv[i], hv[m]
        i = m
    return key, val, n


@njit(cache=True, nogil=True)
def csr(n, ea, eb, w):
    """Undirected edges (ea, eb, w) as CSR arrays (indptr, neighbours, weights)."""
    deg = np.zeros(n + 1, np.int64)
    for k in range(ea.size):
        deg[ea[k] + 1] += 1
        deg[eb[k] + 1] += 1
    for i in range(n):
        deg[i + 1] += deg[i]
    fill = deg[:-1].copy()
    nbr = np.empty(2 * ea.size, np.int64)
    wt = np.empty(2 * ea.size)
    for k in range(ea.size):
        a = ea[k]
        b = eb[k]
        nbr[fill[a]] = b
        wt[fill[a]] = w[k]
        fill[a] += 1
        nbr[fill[b]] = a
        wt[fill[b]] = w[k]
        fill[b] += 1
    return deg, nbr, wt


@njit(cache=True, nogil=True)
def relax_from(src, dist, pred, indptr, nbr, wt, ba, bb, bw, nb):
    """Dijkstra relaxation outwards from ``src`` (its ``dist`` just set or lowered), over the CSR edges and the first
    ``nb`` extra edges (ba, bb, bw); ``pred`` (the predecessors) is kept when it has a slot for every node (an
    empty one: not kept)."""
    track = pred.size == dist.size
    cap = 4 * (len(nbr) + 2 * nb) + 16
    hk = np.empty(cap)
    hv = np.empty(cap, np.int64)
    n = _heap_push(hk, hv, 0, dist[src], src)
    while n > 0:
        d, u, n = _heap_pop(hk, hv, n)
        if d > dist[u]:
            continue
        # the graph's edges, then the extra (bridge) edges, as one list: edge k < k_graph is the CSR's, the rest are
        # the extras that touch u; one relaxation step serves both (a numba helper called per edge was 40 % slower)
        k_graph = indptr[u + 1] - indptr[u]
        for k in range(k_graph + nb):
            if k < k_graph:
                v, w = nbr[indptr[u] + k], wt[indptr[u] + k]
            else:
                e = k - k_graph
                if ba[e] == u:
                    v = bb[e]
                elif bb[e] == u:
                    v = ba[e]
                else:
                    continue
                w = bw[e]
            nd = d + w
            if nd < dist[v] and n < cap:
                dist[v] = nd
                if track:
                    pred[v] = u
                n = _heap_push(hk, hv, n, nd, v)


@njit(cache=True, nogil=True)
def _dijkstra(n, ea, eb, w, source):
    indptr, nbr, wt = csr(n, ea, eb, w)
    dist = np.full(n, np.inf)
    pred = np.full(n, -9999, np.int64)
    dist[source] = 0.0
    none = np.zeros(0, np.int64)
    relax_from(source, dist, pred, indptr, nbr, wt, none, none, np.zeros(0), 0)
    return dist, pred


def graph_dijkstra(n: int, edges: np.ndarray, weights: np.ndarray, source: int):
    """Shortest paths from ``source`` over undirected weighted edges: (dist (N,), inf where
    unreachable; pred (N,), -9999 at the source and where unreachable). Ties go to the
    first relaxation (edges in their given order)."""
    e = np.ascontiguousarray(edges, np.int64).reshape(-1, 2)
    return _dijkstra(int(n), np.ascontiguousarray(e[:, 0]), np.ascontiguousarray(e[:, 1]),
                     np.ascontiguousarray(weights, np.float64), int(source))
