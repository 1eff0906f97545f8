"""Numba kernels of the mesh-free tracer (:mod:`optiporous.solver.rays.implicit`): the emission
on the union's surface and the tracing of each ray to where it is absorbed (the union's
geometry: :mod:`._union`).

Private: no validation; plain float64/int64 arrays as :mod:`.implicit` allocates them.  The
kernels release the GIL (``nogil``), so the fixed ranges of ellipsoids are traced by threads.
Each range seeds numba's generator of the thread that runs it (numba keeps one per thread),
so a range's rays do not depend on the thread.

The ellipsoids' arrays: centres ``cen`` (M, 3), rotations ``rot`` (M, 3, 3), inverse
semi-axes ``inv`` and semi-axes ``semi`` (M, 3), squared bounding radii ``rb2`` (M,); the grid
``start``, ``items`` (CSR), cell size ``h`` and cells ``ng`` per axis.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from optiporous.solver.rays._kernels import exit_of_box
from optiporous.solver.rays._shape import field, rough_normal, scaled, with_work
from optiporous.solver.rays._union import Scratch, cell_of, exit_of_union, first_hit, inside_other

#: Counters of :func:`trace_range`: [segments, lost, mirrors, reflections, emitted,
#: proposals].
N_STATS = 6


@njit(cache=True, nogil=True, inline="always")
def _frame(n, t1, t2):
    """Unit tangents ``t1``, ``t2`` with ``(t1, t2, n)`` right-handed (Frisvad-style, stable
    branch on the sign of n_z)."""
    sgn = 1.0 if n[2] >= 0.0 else -1.0
    a = -1.0 / (sgn + n[2])
    b = n[0] * n[1] * a
    t1[0] = 1.0 + sgn * n[0] * n[0] * a
    t1[1] = sgn * b
    t1[2] = -sgn * n[0]
    t2[0] = b
    t2[1] = sgn + n[1] * n[1] * a
    t2[2] = -n[1]


@njit(cache=True, nogil=True, inline="always")
def _disk():
    """A point uniform in the unit disk (rejection from the square) and its squared radius."""
    while True:
        u = 2.0 * np.random.random() - 1.0
        v = 2.0 * np.random.random() - 1.0
        s = u * u + v * v
        if s < 1.0:
            return u, v, s


@njit(cache=True, nogil=True, inline="always")
def _lambert(n, t1, t2, out):
    """A direction cosine-distributed about the unit normal ``n`` (Lambert): a point uniform
    in the unit disk lifted onto the hemisphere, ``z = sqrt(1 - r^2)`` (Malley's method)."""
    _frame(n, t1, t2)
    x, y, s = _disk()
    z = math.sqrt(1.0 - s)
    for k in range(3):
        out[k] = x * t1[k] + y * t2[k] + z * n[k]


@njit(cache=True, nogil=True, inline="always")
def _latticecell_of(x, nv, half, dx, lat):
    """Flat index of the lattice cell of the point ``x - half nv`` (clamped to the lattice)."""
    i0 = cell_of(x[0] - half * nv[0], dx, lat[0])
    i1 = cell_of(x[1] - half * nv[1], dx, lat[1])
    i2 = cell_of(x[2] - half * nv[2], dx, lat[2])
    return (i0 * lat[1] + i1) * lat[2] + i2


@njit(cache=True, nogil=True, inline="always")
def _void_normal(m, x, void, cen, rot, inv, tx, out):
    """Unit normal of ellipsoid ``m`` at ``x``, pointing into the gas: ``-grad |s|^2`` in a
    foam (the gas is inside), ``+grad`` around solid pores (textured: of
    :func:`._shape.rough_normal`); returns the ratio of the area element to the smooth
    ellipsoid's (1 where smooth)."""
    if tx.amp > 0.0:
        w = rough_normal(m, x, cen, rot, inv, tx, out)
        if void:
            for k in range(3):
                out[k] = -out[k]
        return w
    s0, s1, s2 = scaled(m, x[0] - cen[m, 0], x[1] - cen[m, 1], x[2] - cen[m, 2], cen, rot, inv)
    s0 *= inv[m, 0]
    s1 *= inv[m, 1]
    s2 *= inv[m, 2]
    nrm = 0.0
    for k in range(3):
        out[k] = rot[m, k, 0] * s0 + rot[m, k, 1] * s1 + rot[m, k, 2] * s2
        nrm += out[k] * out[k]
    f = -1.0 / math.sqrt(nrm) if void else 1.0 / math.sqrt(nrm)
    for k in range(3):
        out[k] *= f
    return 1.0


@njit(cache=True, nogil=True)
def _follow(
    o, d, cur, seg, void, hops, cen, rot, inv, rb2, start, items, h, ng, box, axis, dx, lat, gray,
    emissivity, max_bounces, max_mirrors, eps, mail, mt, buf_t, buf_m, w, x, nv, t1, t2, stats, tx,
):  # fmt: skip
    """Follow one ray from ``o`` along ``d`` (in a foam: inside the pore ``cur``) until it is
    absorbed; returns (its ``dst`` code, the last segment id).  Side faces mirror, plates
    absorb; a surface absorbs (``paper``, or ``gray`` with probability ``emissivity`` or
    after ``max_bounces`` reflections) or re-emits diffusely from the hit point."""
    ncell = lat[0] * lat[1] * lat[2]
    nmirror = 0
    nbounce = 0
    while True:
        texit, face = exit_of_box(o, d, box, axis)
        seg += 1
        stats[0] += 1
        if void and hops:
            t, j, cur = exit_of_union(o, d, texit, cur, cen, rot, inv, rb2, start, items, h, ng, tx)
        else:
            t, j = first_hit(
                o, d, texit, seg, void, cen, rot, inv, rb2, start, items, h, ng, mail, mt,
                buf_t, buf_m, w, tx,
            )  # fmt: skip
        if j >= 0:
            cur = j
            for k in range(3):
                x[k] = o[k] + t * d[k]
            _void_normal(j, x, void, cen, rot, inv, tx, nv)
            if gray and nbounce < max_bounces and np.random.random() >= emissivity:
                for k in range(3):
                    o[k] = min(max(x[k] + eps * nv[k], 0.0), box[k])
                _lambert(nv, t1, t2, d)
                nbounce += 1
                nmirror = 0
                stats[3] += 1
                continue
            return _latticecell_of(x, nv, 0.5 * dx, dx, lat), seg
        k = face // 2
        if k == axis:
            return ncell + (face % 2), seg
        if nmirror >= max_mirrors:
            stats[1] += 1
            return ncell + 2, seg
        for q in range(3):
            o[q] = min(max(o[q] + texit * d[q], 0.0), box[q])
        o[k] = 0.0 if face % 2 == 0 else box[k]
        d[k] = -d[k]
        nmirror += 1
        stats[2] += 1


@njit(cache=True, nogil=True)
def trace_range(
    lo,
    hi,
    seed,
    lam,
    cen,
    rot,
    inv,
    semi,
    rb2,
    start,
    items,
    h,
    ng,
    box,
    axis,
    void,
    hops,
    dx,
    lat,
    gray,
    emissivity,
    max_bounces,
    max_mirrors,
    eps,
    cap,
    tx,
):
    """Emit and trace the rays of the ellipsoids ``lo:hi``; returns (keys, counters).

    Ellipsoid ``m`` gets ``floor(lam[m] + u)`` proposals uniform on the unit sphere
    (Marsaglia, Ann. Math. Stat. 43 (1972) 645), each mapped to the surface
    ``x = C + R diag(a, b, c) s`` and kept with probability
    ``J(s) / J_max`` (``J = a b c |s / (a, b, c)|``, the area the map gives the sphere's
    element; ``J_max = a b c / min(a, b, c)``): points uniform in area, ``lam / (4 pi J_max)``
    per m^2 of surface.  A point counts where it lies inside the box and inside no other
    ellipsoid (the union's surface); it emits one Lambert ray into the gas.  Each ray's key
    is ``src * (ncell + 3) + dst`` with ``src`` the lattice cell half a spacing behind the
    emission point and ``dst`` that of the absorption point, or ``ncell`` (hot plate),
    ``ncell + 1`` (cold plate), ``ncell + 2`` (lost).

    Textured ellipsoids (``tx``, :mod:`._shape`): the point is moved along its direction
    ``u`` from the centre onto the textured surface, ``q -> q (1 + A n(u))``, and emits
    ``floor(w + U)`` rays (``U`` uniform in [0, 1)), ``w`` the ratio of the textured surface's
    area element to the smooth one's (:func:`._shape.rough_normal`): in expectation ``w`` rays
    per proposal, so the rays are uniform in the textured area at the same density, without
    a bound on ``w``."""
    stats = np.zeros(N_STATS, np.int64)
    mail = np.full(cen.shape[0], -1, np.int64)
    most = 1
    for g in range(start.shape[0] - 1):
        most = max(most, start[g + 1] - start[g])
    cells = (np.empty(most), np.empty(most, np.int64), np.empty(cen.shape[0]))
    w = Scratch(np.empty(3, np.int64), np.empty(3, np.int64), np.empty(3), np.empty(3), np.empty(3))
    tx = with_work(tx)
    keys = np.empty(cap, np.int64)
    while True:  # once, unless the rays outnumber cap (textured copies): then again, larger
        np.random.seed(seed)
        stats[:] = 0
        mail[:] = -1
        nk = _trace(
            lo, hi, lam, cen, rot, inv, semi, rb2, start, items, h, ng, box, axis, void, hops,
            dx, lat, gray, emissivity, max_bounces, max_mirrors, eps, tx, keys, stats, mail,
            cells, w, np.empty((8, 3)),
        )  # fmt: skip
        if nk <= keys.shape[0]:
            return keys[:nk].copy(), stats
        keys = np.empty(nk, np.int64)


@njit(cache=True, nogil=True, _nrt=False)
def _trace(
    lo, hi, lam, cen, rot, inv, semi, rb2, start, items, h, ng, box, axis, void, hops, dx, lat,
    gray, emissivity, max_bounces, max_mirrors, eps, tx, keys, stats, mail, cells, w, vec,
):  # fmt: skip
    """The loop of :func:`trace_range` over the ellipsoids ``lo:hi``, on arrays it allocated:
    the keys of the rays written into ``keys`` while they fit, their number returned.

    Compiled without numba's runtime (``_nrt=False``): with it, every array handed to an
    inlined helper is reference-counted by atomic operations, which took about half of the
    tracing time (and contended between the threads on the shared arrays)."""
    ncell = lat[0] * lat[1] * lat[2]
    stride = ncell + 3
    nk = 0
    buf_t, buf_m, mt = cells
    x, o, d, nv, xf, nf, t1, t2 = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5], vec[6], vec[7]
    seg = 0
    for m in range(lo, hi):
        cmin = min(semi[m, 0], semi[m, 1], semi[m, 2])
        sphere = cmin == max(semi[m, 0], semi[m, 1], semi[m, 2])  # J = J_max: keep every point
        n = int(math.floor(lam[m] + np.random.random()))
        stats[5] += n
        for _ in range(n):
            # uniform on the unit sphere (Marsaglia 1972)
            u, v, q = _disk()
            f = 2.0 * math.sqrt(1.0 - q)
            s0, s1, s2 = u * f, v * f, 1.0 - 2.0 * q
            g0, g1, g2 = s0 * inv[m, 0], s1 * inv[m, 1], s2 * inv[m, 2]
            if not sphere and np.random.random() >= math.sqrt(g0 * g0 + g1 * g1 + g2 * g2) * cmin:
                continue
            if tx.amp > 0.0:
                s0, s1, s2 = _onto_texture(m, s0, s1, s2, semi, tx)
            inside = True
            for k in range(3):
                x[k] = cen[m, k] + (
                    rot[m, k, 0] * semi[m, 0] * s0
                    + rot[m, k, 1] * semi[m, 1] * s1
                    + rot[m, k, 2] * semi[m, 2] * s2
                )
                inside = inside and 0.0 < x[k] < box[k]
            if not inside or inside_other(x, m, cen, rot, inv, rb2, start, items, h, ng, tx):
                continue
            area = _void_normal(m, x, void, cen, rot, inv, tx, nv)
            copies = int(math.floor(area + np.random.random())) if tx.amp > 0.0 else 1
            src = _latticecell_of(x, nv, 0.5 * dx, dx, lat)
            for _copy in range(copies):
                for k in range(3):
                    o[k] = min(max(x[k] + eps * nv[k], 0.0), box[k])
                _lambert(nv, t1, t2, d)
                stats[4] += 1
                dst, seg = _follow(
                    o, d, m, seg, void, hops, cen, rot, inv, rb2, start, items, h, ng, box, axis,
                    dx, lat, gray, emissivity, max_bounces, max_mirrors, eps, mail, mt, buf_t,
                    buf_m, w, xf, nf, t1, t2, stats, tx,
                )  # fmt: skip
                if nk < keys.shape[0]:
                    keys[nk] = src * stride + dst
                nk += 1
    return nk


@njit(cache=True, nogil=True, inline="always")
def _onto_texture(m, s0, s1, s2, semi, tx):
    """The point ``s`` of the unit sphere whose ellipsoid point ``q = (a, b, c) s`` is moved
    along its direction onto the textured surface: ``s (1 + A n(q / |q|))``."""
    f = 1.0 + tx.amp * field(m, semi[m, 0] * s0, semi[m, 1] * s1, semi[m, 2] * s2, tx)
    return s0 * f, s1 * f, s2 * f
