"""numba kernels of the lattice multigrid set-up (no checks; see multigrid.lattice_hierarchy).

The aggregates of a full lattice without a coordinate array, and the smoothed prolongator
``P = (I - omega D^-1 A) T`` of an aggregation ``agg`` (fine row -> coarse column) straight
from ``A``'s CSR arrays (int32 indices where they fit), so that neither ``T`` nor ``A T`` is
ever formed.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_OPTS = dict(cache=True, nogil=True)


@njit(**_OPTS)
def _sort_row(cols, vals, lo, hi):
    """Insertion sort of ``cols[lo:hi]`` with ``vals`` alongside (rows are short)."""
    for a in range(lo + 1, hi):
        c = cols[a]
        v = vals[a]
        b = a - 1
        while b >= lo and cols[b] > c:
            cols[b + 1] = cols[b]
            vals[b + 1] = vals[b]
            b -= 1
        cols[b + 1] = c
        vals[b + 1] = v


@njit(**_OPTS)
def prolongator(indptr, indices, data, agg, n_coarse, omega, smooth, out_indptr):
    """Fill ``out_indptr`` (n + 1) and return (indices, data) of ``P = (I - omega D^-1 A) T``
    (``smooth``) or ``T`` (the 0/1 aggregation matrix)."""
    n = indptr.shape[0] - 1
    mark = np.full(n_coarse, -1, np.int64)
    out_indptr[0] = 0
    for i in range(n):
        cnt = 1
        mark[agg[i]] = i
        if smooth:
            for p in range(indptr[i], indptr[i + 1]):
                c = agg[indices[p]]
                if mark[c] != i:
                    mark[c] = i
                    cnt += 1
        out_indptr[i + 1] = out_indptr[i] + cnt
    mark[:] = -1
    pos = np.full(n_coarse, -1, np.int64)
    cols = np.empty(out_indptr[n], indices.dtype)
    vals = np.empty(out_indptr[n])
    for i in range(n):
        s = out_indptr[i]
        cols[s] = agg[i]
        vals[s] = 1.0
        mark[agg[i]] = i
        pos[agg[i]] = s
        cnt = 1
        if smooth:
            d = 0.0
            for p in range(indptr[i], indptr[i + 1]):
                if indices[p] == i:
                    d = data[p]
            scale = -omega / d
            for p in range(indptr[i], indptr[i + 1]):
                c = agg[indices[p]]
                if mark[c] != i:
                    mark[c] = i
                    pos[c] = s + cnt
                    cols[s + cnt] = c
                    vals[s + cnt] = 0.0
                    cnt += 1
                vals[pos[c]] += scale * data[p]
        _sort_row(cols, vals, s, s + cnt)
    return cols, vals


@njit(**_OPTS)
def lattice_aggregates(n0, n1, n2):
    """Block (2x2x2) of every particle of a full ``n0 x n1 x n2`` lattice, flat C order, and
    the block lattice's shape: ``coords // 2`` without the (N, 3) coordinate array."""
    m0, m1, m2 = (n0 + 1) // 2, (n1 + 1) // 2, (n2 + 1) // 2
    agg = np.empty(n0 * n1 * n2, np.int64)
    r = 0
    for i in range(n0):
        for j in range(n1):
            for k in range(n2):
                agg[r] = ((i // 2) * m1 + j // 2) * m2 + k // 2
                r += 1
    return agg, m0, m1, m2
