"""Numba kernels of the implicit (point-in-pore) representation of a PoreSet.

Private module: the kernels check nothing; :mod:`optiporous.geometry.implicit` validates the
inputs, chooses the hash grid and calls them.

Spatial hash (CSR)
------------------
The periodic cell ``[0, cell)`` is divided into a uniform grid of ``ngrid = (nx, ny, nz)``
hash cells of size ``h = cell / ngrid``. Every pore is inserted into *every* hash cell that its
bounding sphere (radius ``r_i``, slightly inflated against round-off) overlaps, with periodic
wrap: ``items[offsets[g]:offsets[g + 1]]`` are the pores of hash cell
``g = (ix * ny + iy) * nz + iz``, in increasing pore index. A point query therefore looks up the
single hash cell that contains the (wrapped) point and tests only its pores.

Point-in-pore test (pore i, point p, both in ``[0, cell)``)
-----------------------------------------------------------
``d`` = minimum image of ``p - c_i``, ``q = R_i^T d``,
``rho = |(q0 / a, q1 / b, q2 / c)|``; inside iff ``rho < 1 + A n(q / |q|)`` (textured, with
:func:`optiporous.texture.texture_value`) or ``rho < 1`` (smooth, ``A = 0``). The centre
itself is inside. Pores must be smaller than half the cell (checked by the caller), so the
minimum image is the only image that can contain the point.

The kernels are serial on purpose: numba's parallel (prange) kernels run on the GNU OpenMP
threading layer here, which aborts a process that forks after using it ("fork() called from a
process already using GNU OpenMP"), and studies run jobs in a forking process pool. The speed
target is met serially.

Why one module of ~870 lines: every kernel here (point labels, voxels, offset factors, the
material field and its exact roots) is a loop around the same hash query and pore test above,
which are the helpers they share; one module keeps the one definition of that test next to
all its uses.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from optiporous.texture import N_CLIP, texture_value


@njit(cache=True, nogil=True, inline="always")
def wrap(x, L):
    y = x - L * np.floor(x / L)
    if y >= L or y < 0.0:  # round-off at the boundary: L - tiny == 0 (periodic)
        y = 0.0
    return y


@njit(cache=True, nogil=True, inline="always")
def grid_index(x, h, n):
    i = int(x / h)
    if i >= n:
        i = n - 1
    elif i < 0:
        i = 0
    return i


@njit(cache=True, nogil=True, inline="always")
def _axis_range(c, r, h, n):
    """Unwrapped hash-cell indices [lo, hi] the interval [c - r, c + r] touches (no duplicate
    wrapped index: with 2 r < L at most one, the farther end, is dropped)."""
    lo = int(np.floor((c - r) / h))
    hi = int(np.floor((c + r) / h))
    if hi - lo >= n:
        # lo and hi are the same wrapped cell: keep the nearer end
        if c - (lo + 1) * h <= hi * h - c:
            hi = lo + n - 1
        else:
            lo = hi - n + 1
    return lo, hi


@njit(cache=True, nogil=True, inline="always")
def _axis_dist(c, j, h):
    """Distance from c to the interval [j h, (j + 1) h] (0 inside)."""
    a = j * h
    b = (j + 1) * h
    if c < a:
        return a - c
    if c > b:
        return c - b
    return 0.0


@njit(cache=True, nogil=True)
def _visit(i, centres, radii, h, ngrid, fill, counts, cursor, items):
    r = radii[i]
    r2 = r * r
    nx, ny, nz = ngrid[0], ngrid[1], ngrid[2]
    cx, cy, cz = centres[i, 0], centres[i, 1], centres[i, 2]
    lox, hix = _axis_range(cx, r, h[0], nx)
    loy, hiy = _axis_range(cy, r, h[1], ny)
    loz, hiz = _axis_range(cz, r, h[2], nz)
    for jx in range(lox, hix + 1):
        dx = _axis_dist(cx, jx, h[0])
        wx = jx % nx
        for jy in range(loy, hiy + 1):
            dy = _axis_dist(cy, jy, h[1])
            dxy = dx * dx + dy * dy
            if dxy > r2:
                continue
            wy = jy % ny
            for jz in range(loz, hiz + 1):
                dz = _axis_dist(cz, jz, h[2])
                if dxy + dz * dz > r2:
                    continue
                g = (wx * ny + wy) * nz + (jz % nz)
                if fill:
                    items[cursor[g]] = i
                    cursor[g] += 1
                else:
                    counts[g] += 1


@njit(cache=True, nogil=True)
def build_hash(centres, radii, h, ngrid):
    """CSR spatial hash of bounding spheres over the periodic cell.

    centres (N, 3) in [0, cell); radii (N,) bounding radii (already inflated); h (3,) hash-cell
    size; ngrid (3,) int64 hash cells per axis. Returns offsets (G + 1,) int64 and items (M,)
    int64 (pore indices, increasing within each hash cell). Two passes: count, then fill.
    """
    n = centres.shape[0]
    g_total = ngrid[0] * ngrid[1] * ngrid[2]
    counts = np.zeros(g_total, np.int64)
    dummy = np.empty(0, np.int64)
    for i in range(n):
        _visit(i, centres, radii, h, ngrid, False, counts, dummy, dummy)
    offsets = np.empty(g_total + 1, np.int64)
    offsets[0] = 0
    for g in range(g_total):
        offsets[g + 1] = offsets[g] + counts[g]
    items = np.empty(offsets[g_total], np.int64)
    cursor = offsets[:-1].copy()
    for i in range(n):
        _visit(i, centres, radii, h, ngrid, True, counts, cursor, items)
    return offsets, items


@njit(cache=True, nogil=True, inline="always")
def min_image(d, L):
    # both ends in [0, L): |d| < L
    if d > 0.5 * L:
        return d - L
    if d < -0.5 * L:
        return d + L
    return d


@njit(cache=True, nogil=True, inline="always")
def to_local(x, y, z, i, cell, centres, rot, semi):
    """Pore ``i`` seen from the wrapped point: squared minimum-image distance to its centre,
    the point in the pore frame ``q = R^T d`` and ``rho = |(q0 / a, q1 / b, q2 / c)|`` (only
    meaningful where the caller has not rejected the point by the distance)."""
    dx = min_image(x - centres[i, 0], cell[0])
    dy = min_image(y - centres[i, 1], cell[1])
    dz = min_image(z - centres[i, 2], cell[2])
    q0 = rot[i, 0, 0] * dx + rot[i, 1, 0] * dy + rot[i, 2, 0] * dz
    q1 = rot[i, 0, 1] * dx + rot[i, 1, 1] * dy + rot[i, 2, 1] * dz
    q2 = rot[i, 0, 2] * dx + rot[i, 1, 2] * dy + rot[i, 2, 2] * dz
    s0 = q0 / semi[i, 0]
    s1 = q1 / semi[i, 1]
    s2 = q2 / semi[i, 2]
    return dx * dx + dy * dy + dz * dz, q0, q1, q2, np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)


@njit(cache=True, nogil=True)
def _query(
    x,
    y,
    z,
    first,
    cell,
    h,
    ngrid,
    offsets,
    items,
    centres,
    semi,
    rot,
    rb2,
    amp,
    shifts,
    k,
    ph,
    buf_i,
    buf_f,
):
    """A pore containing the wrapped point (x, y, z), or -1: the lowest index if ``first``,
    else any (cheaper with texture). ``buf_i`` (M,) and ``buf_f`` (M, 4) are scratch space,
    M >= the largest hash-cell occupancy."""
    ix = grid_index(x, h[0], ngrid[0])
    iy = grid_index(y, h[1], ngrid[1])
    iz = grid_index(z, h[2], ngrid[2])
    g = (ix * ngrid[1] + iy) * ngrid[2] + iz
    # n is clipped to +-N_CLIP: rho < 1 - N_CLIP A is inside and rho >= 1 + N_CLIP A outside
    # whatever n; the field (64 cosines) is evaluated only in between, and only if no
    # lower-index pore (first) / no pore at all (not first) contains the point without it.
    # Smooth pores (A = 0): lo = hi = 1, the band is empty and the test is rho < 1.
    lo = 1.0 - N_CLIP * amp
    hi = 1.0 + N_CLIP * amp
    hit = -1
    nb = 0
    for t in range(offsets[g], offsets[g + 1]):
        i = items[t]
        d2, q0, q1, q2, rho = to_local(x, y, z, i, cell, centres, rot, semi)
        if d2 >= rb2[i]:
            continue
        if rho < lo:
            hit = i
            break
        if rho < hi:
            buf_i[nb] = i
            buf_f[nb, 0] = rho
            buf_f[nb, 1] = q0
            buf_f[nb, 2] = q1
            buf_f[nb, 3] = q2
            nb += 1
    if hit >= 0 and not first:
        return hit
    # the band candidates, all of lower index than hit, in increasing index
    for b in range(nb):
        i = buf_i[b]
        rho = buf_f[b, 0]
        q0 = buf_f[b, 1]
        q1 = buf_f[b, 2]
        q2 = buf_f[b, 3]
        qn = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        nval = texture_value(
            q0 / qn, q1 / qn, q2 / qn, shifts[i, 0], shifts[i, 1], shifts[i, 2], k, ph
        )
        if rho < 1.0 + amp * nval:
            return i
    return hit


@njit(cache=True, nogil=True)
def _scratch(offsets):
    m = 0
    for g in range(offsets.shape[0] - 1):
        c = offsets[g + 1] - offsets[g]
        if c > m:
            m = c
    return np.empty(m, np.int64), np.empty((m, 4))


@njit(cache=True, nogil=True)
def label_points(
    points, cell, h, ngrid, offsets, items, centres, semi, rot, rb2, amp, shifts, k, ph
):
    """Lowest index of a pore containing each point (P, 3) (any position: wrapped), else -1."""
    n = points.shape[0]
    buf_i, buf_f = _scratch(offsets)
    out = np.empty(n, np.int64)
    for p in range(n):
        x = wrap(points[p, 0], cell[0])
        y = wrap(points[p, 1], cell[1])
        z = wrap(points[p, 2], cell[2])
        out[p] = _query(
            x,
            y,
            z,
            True,
            cell,
            h,
            ngrid,
            offsets,
            items,
            centres,
            semi,
            rot,
            rb2,
            amp,
            shifts,
            k,
            ph,
            buf_i,
            buf_f,
        )
    return out


@njit(cache=True, nogil=True)
def inside_points(
    points, cell, h, ngrid, offsets, items, centres, semi, rot, rb2, amp, shifts, k, ph
):
    """True where a point (P, 3) (any position: wrapped) is inside any pore."""
    n = points.shape[0]
    buf_i, buf_f = _scratch(offsets)
    out = np.empty(n, np.bool_)
    for p in range(n):
        x = wrap(points[p, 0], cell[0])
        y = wrap(points[p, 1], cell[1])
        z = wrap(points[p, 2], cell[2])
        out[p] = (
            _query(
                x,
                y,
                z,
                False,
                cell,
                h,
                ngrid,
                offsets,
                items,
                centres,
                semi,
                rot,
                rb2,
                amp,
                shifts,
                k,
                ph,
                buf_i,
                buf_f,
            )
            >= 0
        )
    return out


@njit(cache=True, nogil=True)
def inside_voxels(
    nvox, vsize, cell, h, ngrid, offsets, items, centres, semi, rot, rb2, amp, shifts, k, ph
):
    """Boolean (nx, ny, nz) image: voxel [i, j, k] has centre ((i + 0.5) vsize, ...)."""
    nx, ny, nz = nvox[0], nvox[1], nvox[2]
    buf_i, buf_f = _scratch(offsets)
    out = np.empty((nx, ny, nz), np.bool_)
    for i in range(nx):
        x = wrap((i + 0.5) * vsize, cell[0])
        for j in range(ny):
            y = wrap((j + 0.5) * vsize, cell[1])
            for m in range(nz):
                z = wrap((m + 0.5) * vsize, cell[2])
                out[i, j, m] = (
                    _query(
                        x,
                        y,
                        z,
                        False,
                        cell,
                        h,
                        ngrid,
                        offsets,
                        items,
                        centres,
                        semi,
                        rot,
                        rb2,
                        amp,
                        shifts,
                        k,
                        ph,
                        buf_i,
                        buf_f,
                    )
                    >= 0
                )
    return out


@njit(cache=True, nogil=True, inline="always")
def _offset_at(
    x, y, z, scale, semi0, cell, h, ngrid, offsets, items, centres, rot, rb2, amp, shifts, k, ph
):
    """Offset factor ``min_i rho_i / (1 + A n_i)`` of the wrapped point, capped at ``scale``
    (see :func:`offset_grid`), and the pore ``i`` that attains it (-1 at the cap)."""
    lo_n = 1.0 + N_CLIP * amp  # largest 1 + A n (n clipped to +-N_CLIP)
    g = (grid_index(x, h[0], ngrid[0]) * ngrid[1] + grid_index(y, h[1], ngrid[1])) * ngrid[
        2
    ] + grid_index(z, h[2], ngrid[2])
    best = scale
    arg = -1
    for t in range(offsets[g], offsets[g + 1]):
        p = items[t]
        # the implicit test's own arithmetic, with the unscaled semi-axes
        d2, q0, q1, q2, f = to_local(x, y, z, p, cell, centres, rot, semi0)
        if d2 >= rb2[p]:
            continue
        if amp > 0.0:
            if f >= best * lo_n:  # cannot beat best whatever n
                continue
            qn = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
            if qn > 0.0:
                f /= 1.0 + amp * texture_value(
                    q0 / qn, q1 / qn, q2 / qn, shifts[p, 0], shifts[p, 1], shifts[p, 2], k, ph
                )
        if f < best:
            best = f
            arg = p
    return best, arg


@njit(cache=True, nogil=True)
def offset_grid(
    o,
    spacing,
    out,
    scale,
    semi0,
    cell,
    h,
    ngrid,
    offsets,
    items,
    centres,
    semi,
    rot,
    rb2,
    amp,
    shifts,
    k,
    ph,
):
    """Per grid point ``((i + o) spacing[0], (j + o) spacing[1], (m + o) spacing[2])`` (``o =
    0.5``: voxel centres; ``o = 0``: nodes), written into ``out`` (nx, ny, nz; any float type):
    the smallest factor ``f`` by which the pores' semi-axes ``semi0`` must be scaled (texture
    unchanged) for a pore to contain it, ``f = min_i rho_i / (1 + A n_i)`` with ``rho_i`` from
    ``semi0`` (:func:`to_local`, the arithmetic of :func:`_query`: ``f < 1`` is its test of the
    unscaled pores for smooth ones), capped at ``scale``; the index arrays are those of the
    pores scaled by ``scale`` (their bounding spheres are searched; their ``semi`` is not
    used). So the image of the pores scaled by ``f0`` is ``out < f0`` for every ``f0 <=
    scale``, and ``out - 1`` is a field whose zero level is the pore surface."""
    nx, ny, nz = out.shape
    for i in range(nx):
        x = wrap((i + o) * spacing[0], cell[0])
        for j in range(ny):
            y = wrap((j + o) * spacing[1], cell[1])
            for m in range(nz):
                z = wrap((m + o) * spacing[2], cell[2])
                out[i, j, m] = _offset_at(
                    x,
                    y,
                    z,
                    scale,
                    semi0,
                    cell,
                    h,
                    ngrid,
                    offsets,
                    items,
                    centres,
                    rot,
                    rb2,
                    amp,
                    shifts,
                    k,
                    ph,
                )[0]


@njit(cache=True, nogil=True, inline="always")
def _g(
    x,
    y,
    z,
    sign,
    scale,
    semi0,
    cell,
    h,
    ngrid,
    offsets,
    items,
    centres,
    rot,
    rb2,
    amp,
    shifts,
    k,
    ph,
):
    f, arg = _offset_at(
        x, y, z, scale, semi0, cell, h, ngrid, offsets, items, centres, rot, rb2, amp, shifts, k, ph
    )
    return sign * (f - 1.0), arg


@njit(cache=True, nogil=True, inline="always")
def _g_at(
    x,
    y,
    m,
    t,
    dz,
    sign,
    scale,
    semi0,
    cell,
    h,
    ngrid,
    offsets,
    items,
    centres,
    rot,
    rb2,
    amp,
    shifts,
    k,
    ph,
):
    """g at ``z = (m + t) dz`` on the grid line through (x, y)."""
    return _g(
        x,
        y,
        wrap((m + t) * dz, cell[2]),
        sign,
        scale,
        semi0,
        cell,
        h,
        ngrid,
        offsets,
        items,
        centres,
        rot,
        rb2,
        amp,
        shifts,
        k,
        ph,
    )[0]


@njit(cache=True, nogil=True, inline="always")
def _root(
    x,
    y,
    m,
    dz,
    t0,
    t1,
    g0,
    g1,
    sign,
    scale,
    semi0,
    cell,
    h,
    ngrid,
    offsets,
    items,
    centres,
    rot,
    rb2,
    amp,
    shifts,
    k,
    ph,
):
    """Root in (t0, t1) of g along the line at z = (m + t) dz, g(t0) = g0 and g(t1) = g1 of
    opposite signs: Illinois variant of regula falsi, at most 6 steps (the field is nearly
    linear across a spacing: |g| < 1e-9, ~1e-9 pore radii, is reached in 2-4)."""
    side = 0
    t = 0.5 * (t0 + t1)
    for _ in range(6):
        t = (t0 * g1 - t1 * g0) / (g1 - g0)
        g = _g_at(
            x,
            y,
            m,
            t,
            dz,
            sign,
            scale,
            semi0,
            cell,
            h,
            ngrid,
            offsets,
            items,
            centres,
            rot,
            rb2,
            amp,
            shifts,
            k,
            ph,
        )
        if abs(g) < 1e-9:
            break
        if (g > 0.0) == (g1 > 0.0):
            t1, g1 = t, g
            if side == 1:
                g0 *= 0.5
            side = 1
        else:
            t0, g0 = t, g
            if side == -1:
                g1 *= 0.5
            side = -1
    return t


@njit(cache=True, nogil=True)
def material_grid(
    spacing,
    out,
    sign,
    scale,
    semi0,
    cell,
    h,
    ngrid,
    offsets,
    items,
    centres,
    semi,
    rot,
    rb2,
    amp,
    shifts,
    k,
    ph,
):
    """The material field ``sign (f - 1)`` (``f`` of :func:`offset_grid`) on the nodes ``(i, j,
    m) * spacing`` into ``out`` (nx, ny, nz), and, in the same pass, the length of material
    along every grid line parallel to z through the nodes ``(i, j)``, returned (nx, ny).

    A segment whose ends differ in sign is cut at the root of the exact field (:func:`_root`).
    A segment whose ends both lie inside pores, but in different ones (the pores attaining
    ``f``), may hide a thin wall between them (a foam strut; for a packed bed the gap between
    two touching grains): the extremum of ``f`` between them is searched (golden section, two
    points and 10 steps) and, if it crosses 1, the two roots on either side are cut.  Features
    that contain no node and do not separate two pores (pores or walls thinner than a spacing)
    are not seen."""
    nx, ny, nz = out.shape
    lengths = np.zeros((nx, ny))
    dz = spacing[2]
    invphi = 0.6180339887498949
    for i in range(nx):
        x = wrap(i * spacing[0], cell[0])
        for j in range(ny):
            y = wrap(j * spacing[1], cell[1])
            total = 0.0
            gb, pb = _g(
                x,
                y,
                0.0,
                sign,
                scale,
                semi0,
                cell,
                h,
                ngrid,
                offsets,
                items,
                centres,
                rot,
                rb2,
                amp,
                shifts,
                k,
                ph,
            )
            out[i, j, 0] = gb
            for m in range(nz - 1):
                a, pa = gb, pb
                gb, pb = _g(
                    x,
                    y,
                    wrap((m + 1) * dz, cell[2]),
                    sign,
                    scale,
                    semi0,
                    cell,
                    h,
                    ngrid,
                    offsets,
                    items,
                    centres,
                    rot,
                    rb2,
                    amp,
                    shifts,
                    k,
                    ph,
                )
                out[i, j, m + 1] = gb
                b = gb
                if (a > 0.0) != (b > 0.0):
                    t = _root(
                        x,
                        y,
                        m,
                        dz,
                        0.0,
                        1.0,
                        a,
                        b,
                        sign,
                        scale,
                        semi0,
                        cell,
                        h,
                        ngrid,
                        offsets,
                        items,
                        centres,
                        rot,
                        rb2,
                        amp,
                        shifts,
                        k,
                        ph,
                    )
                    total += dz * (t if a > 0.0 else 1.0 - t)
                    continue
                inner = 1.0 if a > 0.0 else 0.0  # whole segment of the ends' phase
                # both ends inside pores (void: g <= 0; solid: g > 0), different pores
                if pa != pb and pa >= 0 and pb >= 0 and (a > 0.0) == (sign < 0.0):
                    sg = -1.0 if a > 0.0 else 1.0  # maximise sg g: the other phase
                    lo, hi = 0.0, 1.0
                    c = hi - invphi * (hi - lo)
                    d = lo + invphi * (hi - lo)
                    gc = sg * _g_at(
                        x,
                        y,
                        m,
                        c,
                        dz,
                        sign,
                        scale,
                        semi0,
                        cell,
                        h,
                        ngrid,
                        offsets,
                        items,
                        centres,
                        rot,
                        rb2,
                        amp,
                        shifts,
                        k,
                        ph,
                    )
                    gd = sg * _g_at(
                        x,
                        y,
                        m,
                        d,
                        dz,
                        sign,
                        scale,
                        semi0,
                        cell,
                        h,
                        ngrid,
                        offsets,
                        items,
                        centres,
                        rot,
                        rb2,
                        amp,
                        shifts,
                        k,
                        ph,
                    )
                    for _ in range(10):
                        if gc > 0.0 or gd > 0.0:
                            break
                        if gc > gd:
                            hi, d, gd = d, c, gc
                            c = hi - invphi * (hi - lo)
                            gc = sg * _g_at(
                                x,
                                y,
                                m,
                                c,
                                dz,
                                sign,
                                scale,
                                semi0,
                                cell,
                                h,
                                ngrid,
                                offsets,
                                items,
                                centres,
                                rot,
                                rb2,
                                amp,
                                shifts,
                                k,
                                ph,
                            )
                        else:
                            lo, c, gc = c, d, gd
                            d = lo + invphi * (hi - lo)
                            gd = sg * _g_at(
                                x,
                                y,
                                m,
                                d,
                                dz,
                                sign,
                                scale,
                                semi0,
                                cell,
                                h,
                                ngrid,
                                offsets,
                                items,
                                centres,
                                rot,
                                rb2,
                                amp,
                                shifts,
                                k,
                                ph,
                            )
                    if gc > 0.0 or gd > 0.0:
                        tm, gm = (c, gc) if gc > gd else (d, gd)
                        gm = sg * gm  # back to g
                        t1 = _root(
                            x,
                            y,
                            m,
                            dz,
                            0.0,
                            tm,
                            a,
                            gm,
                            sign,
                            scale,
                            semi0,
                            cell,
                            h,
                            ngrid,
                            offsets,
                            items,
                            centres,
                            rot,
                            rb2,
                            amp,
                            shifts,
                            k,
                            ph,
                        )
                        t2 = _root(
                            x,
                            y,
                            m,
                            dz,
                            tm,
                            1.0,
                            gm,
                            b,
                            sign,
                            scale,
                            semi0,
                            cell,
                            h,
                            ngrid,
                            offsets,
                            items,
                            centres,
                            rot,
                            rb2,
                            amp,
                            shifts,
                            k,
                            ph,
                        )
                        inner = (t1 + 1.0 - t2) if a > 0.0 else (t2 - t1)
                total += dz * inner
            lengths[i, j] = total
    return lengths
