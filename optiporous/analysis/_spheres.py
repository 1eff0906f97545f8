"""Numba kernels of the sphere fit (no validation; see :mod:`optiporous.analysis.spheres`).

All arrays are C-contiguous ``(nx, ny, nz)``; distances are in voxel units.  Kernels are
serial (numba's parallel layer does not survive the study runner's forks; see
docs/architecture.md).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_INF = np.inf


@njit(cache=True)
def _envelope(f, n, d, v, z):
    """1-D squared distance transform of a sampled function (Felzenszwalb & Huttenlocher).

    ``d[q] = min_p ((q - p)^2 + f[p])`` over the ``p`` with finite ``f[p]`` (``inf`` where
    there is none).  ``v`` (int64, n) and ``z`` (float64, n + 1) are scratch buffers.
    """
    k = -1
    for q in range(n):
        fq = f[q]
        if fq == _INF:
            continue
        if k < 0:
            k = 0
            v[0] = q
            z[0] = -_INF
            z[1] = _INF
            continue
        while True:
            p = v[k]
            s = ((fq + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
            if s <= z[k]:
                k -= 1  # z[0] = -inf: never below 0
            else:
                break
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = _INF
    if k < 0:
        for q in range(n):
            d[q] = _INF
        return
    j = 0
    for q in range(n):
        while z[j + 1] < q:
            j += 1
        p = v[j]
        d[q] = (q - p) * (q - p) + f[p]


@njit(cache=True)
def squared_edt(pore):
    """Squared Euclidean distance (voxel units) of each voxel to the nearest solid voxel centre.

    Solid voxels get 0; the image border is not a wall (voxels outside the image count as
    unknown, not solid); ``inf`` only when there is no solid voxel at all.  Exact separable
    algorithm: 1-D sweeps along z, then the lower envelope of parabolas along y and along x
    (P. Felzenszwalb & D. Huttenlocher, Theory of Computing 8 (2012) 415).

    Returns
    -------
    float32 (nx, ny, nz)
        Exact integers below 2**24.
    """
    nx, ny, nz = pore.shape
    out = np.empty((nx, ny, nz), np.float32)
    big = nx + ny + nz + 1.0
    # pass 1: along z (contiguous), two sweeps
    for i in range(nx):
        for j in range(ny):
            last = -1.0e18
            for k in range(nz):
                if not pore[i, j, k]:
                    last = k
                out[i, j, k] = k - last if k - last < big else big
            last = 1.0e18
            for k in range(nz - 1, -1, -1):
                if not pore[i, j, k]:
                    last = k
                g = out[i, j, k]
                if last - k < g:
                    g = last - k
                out[i, j, k] = g * g if g < big else _INF
    m = max(nx, ny)
    f = np.empty(m, np.float64)
    d = np.empty(m, np.float64)
    v = np.empty(m, np.int64)
    z = np.empty(m + 1, np.float64)
    # pass 2: along y, within each contiguous x-slab
    for i in range(nx):
        for k in range(nz):
            for j in range(ny):
                f[j] = out[i, j, k]
            _envelope(f, ny, d, v, z)
            for j in range(ny):
                out[i, j, k] = d[j]
    # pass 3: along x, over a copy of each y-plane (rows stay contiguous)
    buf = np.empty((nx, nz), np.float32)
    for j in range(ny):
        for i in range(nx):
            for k in range(nz):
                buf[i, k] = out[i, j, k]
        for k in range(nz):
            for i in range(nx):
                f[i] = buf[i, k]
            _envelope(f, nx, d, v, z)
            for i in range(nx):
                buf[i, k] = d[i]
        for i in range(nx):
            for k in range(nz):
                out[i, j, k] = buf[i, k]
    return out


def _offsets() -> tuple[np.ndarray, np.ndarray]:
    """The 26 neighbour offsets (faces first) and whether each precedes the centre in C order."""
    offs = [
        (a, b, c)
        for a in (-1, 0, 1)
        for b in (-1, 0, 1)
        for c in (-1, 0, 1)
        if (a, b, c) != (0, 0, 0)
    ]
    offs.sort(key=lambda o: (abs(o[0]) + abs(o[1]) + abs(o[2]), o))
    before = np.array([o < (0, 0, 0) for o in offs], dtype=np.bool_)
    return np.array(offs, dtype=np.int64), before


NEIGHBOURS, BEFORE = _offsets()


@njit(cache=True)
def local_maxima(sq, r2min, offs, before):
    """Flat indices of the local maxima of ``sq`` with ``sq >= r2min``.

    A voxel is a maximum if every in-image 26-neighbour is smaller, or equal and later in C
    order: a plateau of equal values yields (usually) one maximum, its first voxel.
    """
    nx, ny, nz = sq.shape
    cap = 4096
    out = np.empty(cap, np.int64)
    n = 0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                c = sq[i, j, k]
                if c < r2min:
                    continue
                ok = True
                for t in range(offs.shape[0]):
                    ii = i + offs[t, 0]
                    jj = j + offs[t, 1]
                    kk = k + offs[t, 2]
                    if ii < 0 or jj < 0 or kk < 0 or ii >= nx or jj >= ny or kk >= nz:
                        continue
                    w = sq[ii, jj, kk]
                    if w > c or (w == c and before[t]):
                        ok = False
                        break
                if ok:
                    if n == cap:
                        cap *= 2
                        grown = np.empty(cap, np.int64)
                        grown[:n] = out[:n]
                        out = grown
                    out[n] = (i * ny + j) * nz + k
                    n += 1
    return out[:n]


@njit(cache=True)
def _ball_rows(c, r, n):
    """Index range of the voxels (centres at integer indices) within ``r`` of ``c`` on an axis."""
    lo = int(math.ceil(c - r))
    hi = int(math.floor(c + r))
    return max(lo, 0), min(hi, n - 1)


@njit(cache=True)
def greedy_cover(reach, pore, centres, radii, skip, target, min_gain, max_accept, shell):
    """Greedy coverage of the pore space by candidate spheres, in the order given.

    Parameters
    ----------
    reach : float32 (nx, ny, nz), ``< -shell`` everywhere on entry
        Filled with ``max_j (r_j - |v - c_j|)`` over the accepted spheres on the pore voxels
        with ``|v - c_j| < r_j + shell``: ``> 0`` exactly on the covered pore voxels,
        ``> -shell`` within ``shell`` of an accepted sphere.
    pore : bool (nx, ny, nz)
    centres : float64 (M, 3)
        Candidate centres in voxel-index coordinates (voxel ``[i, j, k]`` at ``(i, j, k)``).
    radii : float64 (M,)
        Candidate radii (voxel units); the sphere holds the voxels with ``|v - c| < r``.
    skip : float64 (M,)
        A candidate is skipped uncounted when ``reach`` at its nearest voxel is ``>= skip``
        (``r + |c - v|``: the sphere lies inside an accepted one).
    target : int
        Stop once this many pore voxels are covered.
    min_gain : float
        Accept a sphere only if at least this fraction of its in-image pore voxels is new:
        farther than ``shell`` from every accepted sphere.
    max_accept : int
        Stop after this many accepted spheres.
    shell : float
        Width (voxels) of the zone around an accepted sphere whose voxels count as taken for
        the gain of later candidates (not for the coverage).

    Returns
    -------
    accepted : int64 (A,)
        Candidate positions of the accepted spheres, in acceptance order.
    covered : int
        Covered pore voxels.
    n_evaluated : int
        Candidates whose sphere was counted.
    stop : int
        0 candidates exhausted, 1 coverage reached, 2 ``max_accept`` reached.
    """
    nx, ny, nz = reach.shape
    m_all = centres.shape[0]
    accepted = np.empty(min(m_all, max_accept), np.int64)
    n_acc = 0
    covered = 0
    n_eval = 0
    stop = 0
    for c in range(m_all):
        if covered >= target:
            stop = 1
            break
        if n_acc >= max_accept:
            stop = 2
            break
        cx, cy, cz = centres[c, 0], centres[c, 1], centres[c, 2]
        r = radii[c]
        r2 = r * r
        vi = min(max(int(math.floor(cx + 0.5)), 0), nx - 1)
        vj = min(max(int(math.floor(cy + 0.5)), 0), ny - 1)
        vk = min(max(int(math.floor(cz + 0.5)), 0), nz - 1)
        if reach[vi, vj, vk] >= skip[c]:
            continue
        n_eval += 1
        total = 0
        new = 0
        i0, i1 = _ball_rows(cx, r, nx)
        for i in range(i0, i1 + 1):
            dx = i - cx
            rem = r2 - dx * dx
            if rem <= 0.0:
                continue
            h = math.sqrt(rem)
            j0, j1 = _ball_rows(cy, h, ny)
            for j in range(j0, j1 + 1):
                dy = j - cy
                rem2 = rem - dy * dy
                if rem2 <= 0.0:
                    continue
                k0, k1 = _ball_rows(cz, math.sqrt(rem2), nz)
                for k in range(k0, k1 + 1):
                    dz = k - cz
                    if dz * dz < rem2 and pore[i, j, k]:
                        total += 1
                        if reach[i, j, k] <= -shell:
                            new += 1
        if new == 0 or new < min_gain * total:
            continue
        rs = r + shell
        rs2 = rs * rs
        i0, i1 = _ball_rows(cx, rs, nx)
        gained = 0
        for i in range(i0, i1 + 1):
            dx = i - cx
            rem = rs2 - dx * dx
            if rem <= 0.0:
                continue
            h = math.sqrt(rem)
            j0, j1 = _ball_rows(cy, h, ny)
            for j in range(j0, j1 + 1):
                dy = j - cy
                rem2 = rem - dy * dy
                if rem2 <= 0.0:
                    continue
                k0, k1 = _ball_rows(cz, math.sqrt(rem2), nz)
                for k in range(k0, k1 + 1):
                    dz = k - cz
                    d2 = dx * dx + dy * dy + dz * dz
                    if d2 < rs2 and pore[i, j, k]:
                        old = reach[i, j, k]
                        val = np.float32(r - math.sqrt(d2))
                        if d2 < r2 and val <= 0.0:
                            val = np.float32(1e-6)  # inside: covered, however close to r
                        if val > old:
                            reach[i, j, k] = val
                            if old <= 0.0 and val > 0.0:
                                gained += 1
        covered += gained
        accepted[n_acc] = c
        n_acc += 1
    if stop == 0 and covered >= target:
        stop = 1
    elif stop == 0 and n_acc >= max_accept:
        stop = 2
    return accepted[:n_acc], covered, n_eval, stop


@njit(cache=True)
def paint_balls(shape, centres, radii):
    """Boolean (nx, ny, nz) union of balls ``|v - c|^2 < r^2`` (voxel units, centres at voxel
    centres ``i + 1/2``; used to make synthetic images)."""
    nx, ny, nz = shape[0], shape[1], shape[2]
    out = np.zeros((nx, ny, nz), np.bool_)
    for s in range(centres.shape[0]):
        cx, cy, cz, r = centres[s, 0], centres[s, 1], centres[s, 2], radii[s]
        r2 = r * r
        i0, i1 = max(0, int(math.floor(cx - r))), min(nx - 1, int(math.ceil(cx + r)))
        for i in range(i0, i1 + 1):
            dx = i + 0.5 - cx
            rem = r2 - dx * dx
            if rem <= 0.0:
                continue
            h = math.sqrt(rem)
            j0, j1 = max(0, int(math.floor(cy - h))), min(ny - 1, int(math.ceil(cy + h)))
            for j in range(j0, j1 + 1):
                dy = j + 0.5 - cy
                rem2 = rem - dy * dy
                if rem2 <= 0.0:
                    continue
                w = math.sqrt(rem2)
                k0, k1 = max(0, int(math.floor(cz - w))), min(nz - 1, int(math.ceil(cz + w)))
                for k in range(k0, k1 + 1):
                    dz = k + 0.5 - cz
                    if dx * dx + dy * dy + dz * dz < r2:
                        out[i, j, k] = True
    return out
