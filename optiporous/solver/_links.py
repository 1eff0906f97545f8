"""Numba kernel: a CSR matrix plus symmetric pair conductances and a diagonal, in one pass.

Private: no checks; :func:`optiporous.solver.conduction._with_links` calls it.  scipy's route
(a COO matrix of the 4 entries per link, ``tocsr`` and two sparse additions) took ~2 s for the
~4 M radiative links of a 10^6-particle foam; this kernel writes each row once.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def add_links(indptr, indices, data, p, q, g, diag):
    """CSR (indptr, indices, data) of ``A + L + diag(diag)``: ``A`` the CSR input (n rows), ``L``
    the graph Laplacian of the links ``g[t]`` between ``p[t] != q[t]`` (``+g`` on both
    diagonals, ``-g`` off them).  Rows sorted by column, duplicates summed."""
    n = indptr.shape[0] - 1
    d = diag.copy()
    extra = np.zeros(n, np.int64)
    for t in range(p.shape[0]):
        d[p[t]] += g[t]
        d[q[t]] += g[t]
        extra[p[t]] += 1
        extra[q[t]] += 1
    start = np.zeros(n + 1, np.int64)
    for r in range(n):
        start[r + 1] = start[r] + (indptr[r + 1] - indptr[r]) + extra[r] + 1
    cols = np.empty(start[n], np.int64)
    vals = np.empty(start[n])
    fill = start[:-1].copy()
    for r in range(n):
        for e in range(indptr[r], indptr[r + 1]):
            cols[fill[r]] = indices[e]
            vals[fill[r]] = data[e]
            fill[r] += 1
        cols[fill[r]] = r
        vals[fill[r]] = d[r]
        fill[r] += 1
    for t in range(p.shape[0]):
        a, b = p[t], q[t]
        cols[fill[a]] = b
        vals[fill[a]] = -g[t]
        fill[a] += 1
        cols[fill[b]] = a
        vals[fill[b]] = -g[t]
        fill[b] += 1
    # sort every row by column and sum duplicates, compacting in place
    out_ptr = np.zeros(n + 1, np.int64)
    w = 0
    for r in range(n):
        lo, hi = start[r], start[r + 1]
        order = np.argsort(cols[lo:hi], kind="mergesort")
        c_row = cols[lo:hi][order]
        v_row = vals[lo:hi][order]
        last = -1
        for k in range(hi - lo):
            c = c_row[k]
            if c == last:
                vals[w - 1] += v_row[k]
            else:
                cols[w] = c
                vals[w] = v_row[k]
                w += 1
                last = c
        out_ptr[r + 1] = w
    return out_ptr, cols[:w].copy(), vals[:w].copy()
