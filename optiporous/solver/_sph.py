"""numba kernels: assembly of the lattice SPH conduction operator (no checks; see conduction.py).

Grid layout: conductivities ``k[i0, i1, i2]`` (W/m/K) with the heat flowing along axis 0;
flat index ``(i0 * n1 + i1) * n2 + i2``.  Dimensionless temperature ``theta = (T - T_cold) /
(T_hot - T_cold)``: hot plate (``theta = 1``) at ``x0 = 0``, cold plate (``theta = 0``) at
``x0 = n0 dx``.

Boundaries by mirror ghosts of the particles (Cleary & Monaghan 1999 use fixed-temperature
particle layers; mirror ghosts make a homogeneous sample exact):

* plates: a neighbour beyond a plate is the mirror image ``j`` of a sample particle with the
  antisymmetric temperature ``theta_ghost = 2 theta_plate - theta_j`` (and the phase of ``j``);
  row ``i`` gets ``A_ii += g``, ``A_ij += g``, ``b_i += 2 g theta_plate``;
* side faces: symmetric ghosts ``theta_ghost = theta_j`` (zero normal flux): ``A_ii += g``,
  ``A_ij -= g`` like an interior pair (nothing when ``j == i``).

The matrix is symmetric positive semi-definite (a Laplacian plus the ghost terms
``1/2 sum g (theta_i + theta_j)^2``), definite where every particle connects to a plate.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_OPTS = dict(cache=True, nogil=True, error_model="numpy")


@njit(inline="always")
def _pair_k(ki, kj):
    """Harmonic mean ``2 k_i k_j / (k_i + k_j)`` (Cleary & Monaghan 1999)."""
    if ki == kj:
        return ki
    return 2.0 * ki * kj / (ki + kj)


@njit(inline="always")
def _along(k, kd, nrm, aniso, j0, j1, j2, e0, e1, e2):
    """Conductivity of particle ``j`` along the unit direction ``e``: ``e^T K e = k - kd (n.e)^2``
    for the laminate ``K = k (I - n n^T) + (k - kd) n n^T`` (``aniso`` False: ``k``)."""
    kj = k[j0, j1, j2]
    if aniso:
        c = nrm[j0, j1, j2, 0] * e0 + nrm[j0, j1, j2, 1] * e1 + nrm[j0, j1, j2, 2] * e2
        kj -= kd[j0, j1, j2] * c * c
    return kj


@njit(inline="always")
def _mirror(m, n):
    """Index of the mirror image of lattice index ``m`` in [0, n); sign -1 if mirrored."""
    if m < 0:
        return -1 - m, -1
    if m >= n:
        return 2 * n - 1 - m, 1
    return m, 0


@njit(**_OPTS)
def _row(k, kd, nrm, aniso, i0, i1, i2, offs, unit, w, dx, cols, vals):
    """Fill row (i0, i1, i2) into the buffers; return (count, hot_g, cold_g).

    ``cols``/``vals`` receive the merged, sorted entries (diagonal included); ``hot_g`` and
    ``cold_g`` are the summed ghost conductances of the plates (the right-hand side is
    ``2 hot_g``).
    """
    n0, n1, n2 = k.shape
    ki = k[i0, i1, i2]
    me = (i0 * n1 + i1) * n2 + i2
    cnt = 0
    diag = 0.0
    hot = 0.0
    cold = 0.0
    if ki > 0.0:
        for m in range(offs.shape[0]):
            j0, s0 = _mirror(i0 + offs[m, 0], n0)
            j1, s1 = _mirror(i1 + offs[m, 1], n1)
            j2, s2 = _mirror(i2 + offs[m, 2], n2)
            if k[j0, j1, j2] <= 0.0:
                continue
            g = (
                w[m]
                * dx
                * pair_g(
                    k,
                    kd,
                    nrm,
                    aniso,
                    i0,
                    i1,
                    i2,
                    j0,
                    j1,
                    j2,
                    s0,
                    s1,
                    s2,
                    unit[m, 0],
                    unit[m, 1],
                    unit[m, 2],
                )
            )
            if g <= 0.0:
                continue
            diag += g
            if s0 == 0:
                a = -g
            else:
                a = g  # antisymmetric plate ghost
                if s0 < 0:
                    hot += g
                else:
                    cold += g
            cnt = _merge(cols, vals, cnt, (j0 * n1 + j1) * n2 + j2, a)
    cnt = _merge(cols, vals, cnt, me, diag)
    return cnt, hot, cold


@njit(inline="always")
def pair_g(k, kd, nrm, aniso, i0, i1, i2, j0, j1, j2, s0, s1, s2, e0, e1, e2):
    """Pair conductivity of particle i and neighbour j (a mirror ghost where ``s != 0``) along
    ``e``: the harmonic mean of both particles' conductivities along ``e``.  A ghost is the
    mirror image of ``j``, so its normal is ``n_j`` with the mirrored axes' components negated:
    ``n_ghost . e = n_j . e'`` with ``e'`` = ``e`` negated on those axes."""
    ki = _along(k, kd, nrm, aniso, i0, i1, i2, e0, e1, e2)
    f0 = -e0 if s0 != 0 else e0
    f1 = -e1 if s1 != 0 else e1
    f2 = -e2 if s2 != 0 else e2
    kj = _along(k, kd, nrm, aniso, j0, j1, j2, f0, f1, f2)
    if ki <= 0.0 or kj <= 0.0:
        return 0.0
    return _pair_k(ki, kj)


@njit(inline="always")
def _merge(cols, vals, cnt, j, a):
    """Add ``a`` at column ``j`` of a sorted sparse row of length ``cnt``; return the length."""
    p = 0
    while p < cnt and cols[p] < j:
        p += 1
    if p < cnt and cols[p] == j:
        vals[p] += a
        return cnt
    for q in range(cnt, p, -1):
        cols[q] = cols[q - 1]
        vals[q] = vals[q - 1]
    cols[p] = j
    vals[p] = a
    return cnt + 1


@njit(**_OPTS)
def row_counts(k, kd, nrm, aniso, offs, unit, w, dx):
    n0, n1, n2 = k.shape
    counts = np.empty(n0 * n1 * n2, dtype=np.int64)
    cols = np.empty(offs.shape[0] + 1, dtype=np.int64)
    vals = np.empty(offs.shape[0] + 1, dtype=np.float64)
    r = 0
    for i0 in range(n0):
        for i1 in range(n1):
            for i2 in range(n2):
                cnt, _, _ = _row(k, kd, nrm, aniso, i0, i1, i2, offs, unit, w, dx, cols, vals)
                counts[r] = cnt
                r += 1
    return counts


@njit(**_OPTS)
def fill(k, kd, nrm, aniso, offs, unit, w, dx, indptr, indices, data, hot, cold):
    """Fill a CSR matrix (``indptr`` given) and the per-row plate ghost conductances."""
    n0, n1, n2 = k.shape
    cols = np.empty(offs.shape[0] + 1, dtype=np.int64)
    vals = np.empty(offs.shape[0] + 1, dtype=np.float64)
    r = 0
    for i0 in range(n0):
        for i1 in range(n1):
            for i2 in range(n2):
                cnt, h, c = _row(k, kd, nrm, aniso, i0, i1, i2, offs, unit, w, dx, cols, vals)
                s = indptr[r]
                for q in range(cnt):
                    indices[s + q] = cols[q]
                    data[s + q] = vals[q]
                hot[r] = h
                cold[r] = c
                r += 1


@njit(**_OPTS)
def plate_heat(k, kd, nrm, aniso, offs, unit, w, dx, theta, theta_plate, side):
    """Heat (W per unit temperature difference) from a plate into the sample.

    ``side`` -1: the plate at x0 = 0, +1: the plate at x0 = n0 dx.  Sum over the ghost pairs
    of ``g (theta_ghost - theta_i)`` with ``theta_ghost = 2 theta_plate - theta_j``.
    """
    n0, n1, n2 = k.shape
    reach = 0
    for m in range(offs.shape[0]):
        reach = max(reach, abs(offs[m, 0]))
    q = 0.0
    lo = 0 if side < 0 else max(0, n0 - reach)
    hi = min(n0, reach) if side < 0 else n0
    for i0 in range(lo, hi):
        for i1 in range(n1):
            for i2 in range(n2):
                ki = k[i0, i1, i2]
                if ki <= 0.0:
                    continue
                ti = theta[(i0 * n1 + i1) * n2 + i2]
                for m in range(offs.shape[0]):
                    j0, s0 = _mirror(i0 + offs[m, 0], n0)
                    if s0 != side:
                        continue
                    j1, s1 = _mirror(i1 + offs[m, 1], n1)
                    j2, s2 = _mirror(i2 + offs[m, 2], n2)
                    if k[j0, j1, j2] <= 0.0:
                        continue
                    g = (
                        w[m]
                        * dx
                        * pair_g(
                            k,
                            kd,
                            nrm,
                            aniso,
                            i0,
                            i1,
                            i2,
                            j0,
                            j1,
                            j2,
                            s0,
                            s1,
                            s2,
                            unit[m, 0],
                            unit[m, 1],
                            unit[m, 2],
                        )
                    )
                    q += g * (2.0 * theta_plate - theta[(j0 * n1 + j1) * n2 + j2] - ti)
    return q


@njit(**_OPTS)
def explicit(indptr, indices, data, b, theta, dt, steps):
    """``steps`` forward-Euler steps of ``C dtheta/dt = b - A theta`` (``dt`` = dt/C)."""
    n = theta.shape[0]
    new = np.empty(n)
    for _ in range(steps):
        for r in range(n):
            acc = b[r]
            for p in range(indptr[r], indptr[r + 1]):
                acc -= data[p] * theta[indices[p]]
            new[r] = theta[r] + dt * acc
        theta[:] = new
    return theta
