"""Dense references the network's tests share: written from the paper's formulas with plain matrices, sharing no
code with the sparse kernels they check."""

import torch


def dense_a_hat(edges, n: int) -> torch.Tensor:
    """The GCN's operator A_hat = D^-1/2 (A + I) D^-1/2 (eq. 5) of an undirected graph of ``n`` nodes whose edges are
    the columns of ``edges`` (2, E), as an (n, n) float64 matrix."""
    a = torch.zeros(n, n, dtype=torch.float64)
    a[edges[0], edges[1]] = 1.0
    a[edges[1], edges[0]] = 1.0
    a = a + torch.eye(n, dtype=torch.float64)
    d = torch.diag(a.sum(1).rsqrt())
    return d @ a @ d
