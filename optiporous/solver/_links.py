"""Numba kernel: products with the radiative links' Laplacian, without forming the matrix.

Private: no checks; :class:`optiporous.solver.conduction._LinkedOperator` calls it.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def links_matvec(x, p, q, g, diag, y):
    """``y += (L + diag(diag)) x``; ``L`` is the graph Laplacian of the links ``g[t]`` between
    ``p[t] != q[t]`` (``+g`` on both diagonals, ``-g`` off them)."""
    for t in range(p.shape[0]):
        a, b = p[t], q[t]
        d = g[t] * (x[a] - x[b])
        y[a] += d
        y[b] -= d
    for i in range(x.shape[0]):
        y[i] += diag[i] * x[i]
