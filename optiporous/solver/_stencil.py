"""numba kernels: the 6-neighbour lattice operator without a matrix (no checks; see conduction.py).

With the default smoothing length (support below sqrt(2) dx) the SPH pair form couples each
particle to its six face neighbours only, so the operator is held as three face conductances
per particle, ``g[a, i]`` between ``i`` and ``i + e_a`` (W/K; zero on the last layer of axis
``a``), and the plate ghosts ``hot[i]``, ``cold[i]``: the mirror ghost of a particle next to a
plate is its own image, so it adds ``2 hot[i]`` to the diagonal and ``2 hot[i]`` to the
right-hand side; a side face's symmetric ghost adds nothing.  That is the matrix of
:func:`optiporous.solver._sph.fill` entry for entry (the same :func:`._sph.pair_g`), in
32 B per particle against 88 B of CSR:

    (A x)_i = sum_faces g (x_i - x_j) + 2 (hot_i + cold_i) x_i.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from optiporous.solver._sph import pair_g

_OPTS = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_OPTS)
def faces(k, kd, nrm, aniso, w, dx, g, hot, cold, diag):
    """Fill ``g`` (3, n0, n1, n2), ``hot``, ``cold`` and ``diag`` (N,) from the particles."""
    n0, n1, n2 = k.shape
    r = 0
    for i0 in range(n0):
        for i1 in range(n1):
            for i2 in range(n2):
                d = 0.0
                hot[r] = 0.0
                cold[r] = 0.0
                if k[i0, i1, i2] > 0.0:
                    if i0 == 0:
                        hot[r] = (
                            w
                            * dx
                            * pair_g(
                                k, kd, nrm, aniso, i0, i1, i2, i0, i1, i2, -1, 0, 0, -1.0, 0.0, 0.0
                            )
                        )
                    if i0 == n0 - 1:
                        cold[r] = (
                            w
                            * dx
                            * pair_g(
                                k, kd, nrm, aniso, i0, i1, i2, i0, i1, i2, 1, 0, 0, 1.0, 0.0, 0.0
                            )
                        )
                    d += 2.0 * (hot[r] + cold[r])
                for a in range(3):
                    e0 = 1.0 if a == 0 else 0.0
                    e1 = 1.0 if a == 1 else 0.0
                    e2 = 1.0 if a == 2 else 0.0
                    j0 = i0 + int(e0)
                    j1 = i1 + int(e1)
                    j2 = i2 + int(e2)
                    ga = 0.0
                    if (
                        j0 < n0
                        and j1 < n1
                        and j2 < n2
                        and k[i0, i1, i2] > 0.0
                        and k[j0, j1, j2] > 0.0
                    ):
                        ga = (
                            w
                            * dx
                            * pair_g(k, kd, nrm, aniso, i0, i1, i2, j0, j1, j2, 0, 0, 0, e0, e1, e2)
                        )
                    g[a, i0, i1, i2] = ga
                    d += ga
                diag[r] += d
                r += 1


@njit(**_OPTS)
def add_lower_faces(g, diag):
    """``diag[i] += g[a, i - e_a]``: each face's conductance on its upper particle too."""
    _, n0, n1, n2 = g.shape
    r = 0
    for i0 in range(n0):
        for i1 in range(n1):
            for i2 in range(n2):
                if i0 > 0:
                    diag[r] += g[0, i0 - 1, i1, i2]
                if i1 > 0:
                    diag[r] += g[1, i0, i1 - 1, i2]
                if i2 > 0:
                    diag[r] += g[2, i0, i1, i2 - 1]
                r += 1


@njit(**_OPTS)
def matvec(g, diag, x, y):
    """``y = A x``."""
    _, n0, n1, n2 = g.shape
    s0 = n1 * n2
    n = n0 * s0
    gx = g[0].reshape(n)
    gy = g[1].reshape(n)
    gz = g[2].reshape(n)
    for i0 in range(n0):
        for i1 in range(n1):
            base = (i0 * n1 + i1) * n2
            xm, xp = i0 > 0, i0 < n0 - 1
            ym, yp = i1 > 0, i1 < n1 - 1
            for i2 in range(n2):
                r = base + i2
                acc = diag[r] * x[r]
                if xm:
                    acc -= gx[r - s0] * x[r - s0]
                if xp:
                    acc -= gx[r] * x[r + s0]
                if ym:
                    acc -= gy[r - n2] * x[r - n2]
                if yp:
                    acc -= gy[r] * x[r + n2]
                if i2 > 0:
                    acc -= gz[r - 1] * x[r - 1]
                if i2 < n2 - 1:
                    acc -= gz[r] * x[r + 1]
                y[r] = acc


@njit(**_OPTS)
def gauss_seidel(g, diag, x, b, forward):
    """One Gauss-Seidel sweep of ``A x = b`` in place, in flat order or (not ``forward``)
    in reverse: pyamg's sweeps on the same matrix.  Flat indexing, the x and y boundary
    tests hoisted out of the innermost loop (a 4-D indexed version took 2.5x pyamg's)."""
    _, n0, n1, n2 = g.shape
    s0 = n1 * n2
    n = n0 * s0
    gx = g[0].reshape(n)
    gy = g[1].reshape(n)
    gz = g[2].reshape(n)
    for t0 in range(n0):
        i0 = t0 if forward else n0 - 1 - t0
        for t1 in range(n1):
            i1 = t1 if forward else n1 - 1 - t1
            base = (i0 * n1 + i1) * n2
            xm, xp = i0 > 0, i0 < n0 - 1
            ym, yp = i1 > 0, i1 < n1 - 1
            for t2 in range(n2):
                i2 = t2 if forward else n2 - 1 - t2
                r = base + i2
                acc = b[r]
                if xm:
                    acc += gx[r - s0] * x[r - s0]
                if xp:
                    acc += gx[r] * x[r + s0]
                if ym:
                    acc += gy[r - n2] * x[r - n2]
                if yp:
                    acc += gy[r] * x[r + n2]
                if i2 > 0:
                    acc += gz[r - 1] * x[r - 1]
                if i2 < n2 - 1:
                    acc += gz[r] * x[r + 1]
                x[r] = acc / diag[r]


@njit(**_OPTS)
def csr_rows(g, diag, lo, hi, indptr, indices, data):
    """Rows ``lo <= r < hi`` of the operator as CSR (``indptr`` (hi - lo + 1) filled here;
    ``indices``/``data`` of at least 7 (hi - lo)); returns the number of entries.  Columns
    sorted; zero conductances left out."""
    _, n0, n1, n2 = g.shape
    s0 = n1 * n2
    p = 0
    indptr[0] = 0
    for r in range(lo, hi):
        i0 = r // s0
        i1 = (r // n2) % n1
        i2 = r % n2
        # columns in increasing order: -x, -y, -z, self, +z, +y, +x
        if i0 > 0 and g[0, i0 - 1, i1, i2] != 0.0:
            indices[p] = r - s0
            data[p] = -g[0, i0 - 1, i1, i2]
            p += 1
        if i1 > 0 and g[1, i0, i1 - 1, i2] != 0.0:
            indices[p] = r - n2
            data[p] = -g[1, i0, i1 - 1, i2]
            p += 1
        if i2 > 0 and g[2, i0, i1, i2 - 1] != 0.0:
            indices[p] = r - 1
            data[p] = -g[2, i0, i1, i2 - 1]
            p += 1
        indices[p] = r
        data[p] = diag[r]
        p += 1
        if i2 < n2 - 1 and g[2, i0, i1, i2] != 0.0:
            indices[p] = r + 1
            data[p] = -g[2, i0, i1, i2]
            p += 1
        if i1 < n1 - 1 and g[1, i0, i1, i2] != 0.0:
            indices[p] = r + n2
            data[p] = -g[1, i0, i1, i2]
            p += 1
        if i0 < n0 - 1 and g[0, i0, i1, i2] != 0.0:
            indices[p] = r + s0
            data[p] = -g[0, i0, i1, i2]
            p += 1
        indptr[r - lo + 1] = p
    return p


@njit(**_OPTS)
def _p_row(g, diag, agg, omega, i0, i1, i2, r, n0, n1, n2, cols, vals):
    """Row ``r`` of the smoothed prolongator into ``cols``/``vals`` (sorted); its length."""
    s0 = n1 * n2
    cols[0] = agg[r]
    vals[0] = 1.0 - omega
    m = 1
    scale = omega / diag[r]
    for e in range(6):
        if e == 0:
            ok, j, ge = i0 > 0, r - s0, g[0, i0 - 1, i1, i2] if i0 > 0 else 0.0
        elif e == 1:
            ok, j, ge = i0 < n0 - 1, r + s0, g[0, i0, i1, i2]
        elif e == 2:
            ok, j, ge = i1 > 0, r - n2, g[1, i0, i1 - 1, i2] if i1 > 0 else 0.0
        elif e == 3:
            ok, j, ge = i1 < n1 - 1, r + n2, g[1, i0, i1, i2]
        elif e == 4:
            ok, j, ge = i2 > 0, r - 1, g[2, i0, i1, i2 - 1] if i2 > 0 else 0.0
        else:
            ok, j, ge = i2 < n2 - 1, r + 1, g[2, i0, i1, i2]
        if not ok or ge == 0.0:
            continue
        c = agg[j]
        q = 0
        while q < m and cols[q] != c:
            q += 1
        if q == m:
            cols[m] = c
            vals[m] = 0.0
            m += 1
        vals[q] += scale * ge
    for a in range(1, m):  # insertion sort, at most 7 entries
        c = cols[a]
        v = vals[a]
        b = a - 1
        while b >= 0 and cols[b] > c:
            cols[b + 1] = cols[b]
            vals[b + 1] = vals[b]
            b -= 1
        cols[b + 1] = c
        vals[b + 1] = v
    return m


@njit(**_OPTS)
def prolongator(g, diag, agg, omega, out_indptr, cols, vals, fill):
    """Rows of the smoothed prolongator ``P = (I - omega D^-1 A) T`` of the stencil's
    operator (``T``: particle -> aggregate ``agg``): row ``i`` holds ``1 - omega`` at
    ``agg[i]`` and ``omega g_ij / d_i`` at ``agg[j]`` for each face neighbour ``j``,
    duplicates summed, columns sorted.  Two calls: ``fill`` False counts into ``out_indptr``
    (N + 1), ``fill`` True writes ``cols``/``vals`` of the size it gave."""
    _, n0, n1, n2 = g.shape
    rc = np.empty(7, np.int64)
    rv = np.empty(7)
    out_indptr[0] = 0
    r = 0
    for i0 in range(n0):
        for i1 in range(n1):
            for i2 in range(n2):
                m = _p_row(g, diag, agg, omega, i0, i1, i2, r, n0, n1, n2, rc, rv)
                if fill:
                    s = out_indptr[r]
                    for q in range(m):
                        cols[s + q] = rc[q]
                        vals[s + q] = rv[q]
                else:
                    out_indptr[r + 1] = out_indptr[r] + m
                r += 1


@njit(inline="always")
def _agg(i0, i1, i2, m1, m2):
    return ((i0 // 2) * m1 + i1 // 2) * m2 + i2 // 2


@njit(**_OPTS)
def transfer(g, diag, omega, m1, m2, src, dst, restrict):
    """``dst = P src`` (prolongation, ``restrict`` False) or ``dst = P^T src`` (restriction)
    with the smoothed prolongator of :func:`prolongator` applied from the face conductances
    and the 2x2x2 aggregates computed on the fly (``m1``, ``m2``: aggregates along y, z), so
    that neither P nor the aggregate map is stored during the solve."""
    _, n0, n1, n2 = g.shape
    s0 = n1 * n2
    n = n0 * s0
    gx = g[0].reshape(n)
    gy = g[1].reshape(n)
    gz = g[2].reshape(n)
    if restrict:
        dst[:] = 0.0
    for i0 in range(n0):
        for i1 in range(n1):
            base = (i0 * n1 + i1) * n2
            for i2 in range(n2):
                r = base + i2
                a = _agg(i0, i1, i2, m1, m2)
                s = omega / diag[r]
                if restrict:
                    v = src[r]
                    dst[a] += (1.0 - omega) * v
                    sv = s * v
                    if i0 > 0:
                        dst[_agg(i0 - 1, i1, i2, m1, m2)] += sv * gx[r - s0]
                    if i0 < n0 - 1:
                        dst[_agg(i0 + 1, i1, i2, m1, m2)] += sv * gx[r]
                    if i1 > 0:
                        dst[_agg(i0, i1 - 1, i2, m1, m2)] += sv * gy[r - n2]
                    if i1 < n1 - 1:
                        dst[_agg(i0, i1 + 1, i2, m1, m2)] += sv * gy[r]
                    if i2 > 0:
                        dst[_agg(i0, i1, i2 - 1, m1, m2)] += sv * gz[r - 1]
                    if i2 < n2 - 1:
                        dst[_agg(i0, i1, i2 + 1, m1, m2)] += sv * gz[r]
                else:
                    acc = 0.0
                    if i0 > 0:
                        acc += gx[r - s0] * src[_agg(i0 - 1, i1, i2, m1, m2)]
                    if i0 < n0 - 1:
                        acc += gx[r] * src[_agg(i0 + 1, i1, i2, m1, m2)]
                    if i1 > 0:
                        acc += gy[r - n2] * src[_agg(i0, i1 - 1, i2, m1, m2)]
                    if i1 < n1 - 1:
                        acc += gy[r] * src[_agg(i0, i1 + 1, i2, m1, m2)]
                    if i2 > 0:
                        acc += gz[r - 1] * src[_agg(i0, i1, i2 - 1, m1, m2)]
                    if i2 < n2 - 1:
                        acc += gz[r] * src[_agg(i0, i1, i2 + 1, m1, m2)]
                    dst[r] = (1.0 - omega) * src[a] + s * acc
