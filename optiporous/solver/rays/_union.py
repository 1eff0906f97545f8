"""Numba kernels of the union of ellipsoids the mesh-free tracer sees (:mod:`.implicit`): the
grid of the box, which ellipsoid contains a point, and the two searches for where a ray
meets the union's surface (one ellipsoid, smooth or textured: :mod:`._shape`).

Private: no validation, plain arrays (see :mod:`._implicit` for the ellipsoids' arrays).
Ellipsoid ``m``: centre ``C_m``, rotation ``R_m`` (columns = local axes), semi-axes
``(a, b, c)``; a point ``x`` has local scaled coordinates ``s = diag(1/a, 1/b, 1/c) R_m^T
(x - C_m)`` and is inside a smooth one iff ``|s| < 1``.  Along a ray ``x = o + t d`` the
smooth surface's crossings solve ``|s_o + t s_d|^2 = 1``.  ``tx`` is the
:class:`._shape.Texture` (``tx.amp == 0``: smooth).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from optiporous.solver.rays._shape import roots, rough_entry, rough_exit, rough_inside, scaled


class Scratch(NamedTuple):
    """Work arrays of :func:`first_hit`, allocated once per range (3 entries each)."""

    i: np.ndarray
    step: np.ndarray
    tmax: np.ndarray
    tdel: np.ndarray
    x: np.ndarray


@njit(cache=True, nogil=True, inline="always")
def _axis_cells(c, r, h, n):
    """The first and last of the ``n`` cells of size ``h`` that ``[c - r, c + r]`` touches."""
    lo = int(math.floor((c - r) / h))
    hi = int(math.floor((c + r) / h))
    return max(lo, 0), min(hi, n - 1)


@njit(cache=True, nogil=True, inline="always")
def _gap(c, j, h):
    # distance from c to the slab [j h, (j + 1) h]
    if c < j * h:
        return j * h - c
    if c > (j + 1) * h:
        return c - (j + 1) * h
    return 0.0


@njit(cache=True, nogil=True)
def build_grid(centres, radii, h, ng):
    """CSR lists of the ellipsoids whose bounding sphere overlaps each grid cell of the box
    (``ng`` cells of size ``h``): ``items[start[g]:start[g + 1]]`` for cell
    ``g = (i * ng1 + j) * ng2 + k``, in increasing ellipsoid index."""
    ncell = ng[0] * ng[1] * ng[2]
    count = np.zeros(ncell + 1, np.int64)
    for sweep in range(2):
        if sweep == 1:
            for g in range(ncell):
                count[g + 1] += count[g]
            items = np.empty(count[ncell], np.int64)
            fill = count[:ncell].copy()
        for m in range(centres.shape[0]):
            r = radii[m]
            i0, i1 = _axis_cells(centres[m, 0], r, h[0], ng[0])
            j0, j1 = _axis_cells(centres[m, 1], r, h[1], ng[1])
            k0, k1 = _axis_cells(centres[m, 2], r, h[2], ng[2])
            for i in range(i0, i1 + 1):
                gi = _gap(centres[m, 0], i, h[0])
                for j in range(j0, j1 + 1):
                    gj = _gap(centres[m, 1], j, h[1])
                    for k in range(k0, k1 + 1):
                        gk = _gap(centres[m, 2], k, h[2])
                        if gi * gi + gj * gj + gk * gk > r * r:
                            continue
                        g = (i * ng[1] + j) * ng[2] + k
                        if sweep == 0:
                            count[g + 1] += 1
                        else:
                            items[fill[g]] = m
                            fill[g] += 1
    return count, items


@njit(cache=True, nogil=True, inline="always")
def cell_of(x, h, n):
    """The cell of size ``h`` holding the coordinate ``x``, clamped to ``0 .. n - 1``."""
    i = int(math.floor(x / h))
    return min(max(i, 0), n - 1)


@njit(cache=True, nogil=True, inline="always")
def inside_other(x, m, cen, rot, inv, rb2, start, items, h, ng, tx):
    """Whether ``x`` lies inside an ellipsoid other than ``m`` (:func:`other_containing`)."""
    return other_containing(x, m, cen, rot, inv, rb2, start, items, h, ng, tx) >= 0


@njit(cache=True, nogil=True, inline="always")
def other_containing(x, m, cen, rot, inv, rb2, start, items, h, ng, tx):
    """An ellipsoid other than ``m`` that contains ``x`` (the first of its grid cell's list;
    the bounding sphere, radius^2 ``rb2``, rejects first; textured ones by
    :func:`._shape.rough_inside`), or -1."""
    return containing_xyz(x[0], x[1], x[2], m, cen, rot, inv, rb2, start, items, h, ng, tx)


#: Most pores a ray crosses in one segment before the walk gives up (it never has in the
#: tests; a ray then ends where it stands).
MAX_HOPS = 10000


@njit(cache=True, nogil=True, inline="always")
def exit_of_union(o, d, texit, cur, cen, rot, inv, rb2, start, items, h, ng, tx):
    """Where a ray in the gas of a foam (inside the pore ``cur``) leaves the union of the
    pores: ``(t, pore, cur)``; ``(inf, -1, cur)`` if it reaches the box (``texit``) first,
    ``cur`` then the pore it is in there.

    No grid walk is needed: the ray is in the gas up to where it leaves ``cur`` (the larger
    root ``t2``); if that point lies inside another pore, the ray goes on in that one, up to
    its own ``t2`` (further on: the point is strictly inside it), and so on through the
    windows; the first exit point inside no other pore is on the union's surface, and no
    point before it is (each was inside a pore).  A textured pore is not convex: the ray
    leaves it at its first exit after the point it entered it (:func:`._shape.rough_exit`),
    and may come back to it later."""
    t = 0.0
    for _ in range(MAX_HOPS):
        if tx.amp > 0.0:
            t = rough_exit(cur, o, d, t, cen, rot, inv, tx)
        else:
            t = roots(cur, o, d, cen, rot, inv)[1]
        if t >= texit:
            return np.inf, -1, cur
        x0 = o[0] + t * d[0]
        x1 = o[1] + t * d[1]
        x2 = o[2] + t * d[2]
        nxt = containing_xyz(x0, x1, x2, cur, cen, rot, inv, rb2, start, items, h, ng, tx)
        if nxt < 0:
            return t, cur, cur
        cur = nxt
    return t, cur, cur


@njit(cache=True, nogil=True, inline="always")
def containing_xyz(x0, x1, x2, m, cen, rot, inv, rb2, start, items, h, ng, tx):
    """:func:`other_containing` of the point ``(x0, x1, x2)``."""
    g = (cell_of(x0, h[0], ng[0]) * ng[1] + cell_of(x1, h[1], ng[1])) * ng[2] + cell_of(
        x2, h[2], ng[2]
    )
    for q in range(start[g], start[g + 1]):
        e = items[q]
        if e == m:
            continue
        p0 = x0 - cen[e, 0]
        p1 = x1 - cen[e, 1]
        p2 = x2 - cen[e, 2]
        if p0 * p0 + p1 * p1 + p2 * p2 >= rb2[e]:
            continue
        s0, s1, s2 = scaled(e, p0, p1, p2, cen, rot, inv)
        r2 = s0 * s0 + s1 * s1 + s2 * s2
        if tx.amp > 0.0:
            if rough_inside(e, p0, p1, p2, r2, rot, tx):
                return e
        elif r2 < 1.0:
            return e
    return -1


@njit(cache=True, nogil=True, inline="always")
def first_hit(
    o, d, texit, seg, void, cen, rot, inv, rb2, start, items, h, ng, mail, mt, buf_t, buf_m, w, tx
):
    """The first point before ``texit`` where the ray ``o + t d`` (``t > 0``) meets the union's
    surface: ``(t, ellipsoid)``, or ``(inf, -1)``.

    The ray walks the grid cells it crosses (Amanatides & Woo 1987).  In the gas of a foam
    (``void``: the union is the gas) it leaves the union where it leaves an ellipsoid (the
    larger root) at a point inside no other; in the gas around solid pores it meets the union
    where it enters an ellipsoid (the smaller root).  ``mail``/``mt`` keep each ellipsoid's
    root for the segment ``seg`` (tested once however many cells it spans; the bounding
    sphere, radius^2 ``rb2``, rejects first).  ``w`` is scratch: (4, 3) float64.  Textured
    ellipsoids: their first entry (:func:`._shape.rough_entry`; around solid pores only — a
    foam's textured pores leave by :func:`exit_of_union`)."""
    i = w.i
    step = w.step
    tmax = w.tmax
    tdel = w.tdel
    x = w.x
    for k in range(3):
        i[k] = cell_of(o[k], h[k], ng[k])
        if d[k] > 0.0:
            step[k] = 1
            tmax[k] = ((i[k] + 1) * h[k] - o[k]) / d[k]
            tdel[k] = h[k] / d[k]
        elif d[k] < 0.0:
            step[k] = -1
            tmax[k] = (i[k] * h[k] - o[k]) / d[k]
            tdel[k] = -h[k] / d[k]
        else:
            step[k] = 0
            tmax[k] = np.inf
            tdel[k] = np.inf
    t_in = 0.0
    while True:
        t_out = min(tmax[0], tmax[1], tmax[2], texit)
        g = (i[0] * ng[1] + i[1]) * ng[2] + i[2]
        nb = 0
        for q in range(start[g], start[g + 1]):
            m = items[q]
            if mail[m] != seg:
                mail[m] = seg
                # the line misses the bounding sphere: no root
                p0 = o[0] - cen[m, 0]
                p1 = o[1] - cen[m, 1]
                p2 = o[2] - cen[m, 2]
                pd = p0 * d[0] + p1 * d[1] + p2 * d[2]
                if p0 * p0 + p1 * p1 + p2 * p2 - pd * pd >= rb2[m]:
                    mt[m] = -1.0
                    continue
                if tx.amp > 0.0:
                    mt[m] = rough_entry(m, o, d, cen, rot, inv, tx)
                else:
                    r1, r2 = roots(m, o, d, cen, rot, inv)
                    mt[m] = r2 if void else r1
            t = mt[m]
            if t > 0.0 and t >= t_in and t <= t_out:
                # insertion into the sorted candidates of this cell
                at = nb
                while at > 0 and buf_t[at - 1] > t:
                    buf_t[at] = buf_t[at - 1]
                    buf_m[at] = buf_m[at - 1]
                    at -= 1
                buf_t[at] = t
                buf_m[at] = m
                nb += 1
        for c in range(nb):
            if not void:
                return buf_t[c], buf_m[c]
            for k in range(3):
                x[k] = o[k] + buf_t[c] * d[k]
            if not inside_other(x, buf_m[c], cen, rot, inv, rb2, start, items, h, ng, tx):
                return buf_t[c], buf_m[c]
        if t_out >= texit:
            return np.inf, -1
        a = 0 if tmax[0] <= tmax[1] and tmax[0] <= tmax[2] else (1 if tmax[1] <= tmax[2] else 2)
        i[a] += step[a]
        if i[a] < 0 or i[a] >= ng[a]:
            return np.inf, -1
        t_in = tmax[a]
        tmax[a] += tdel[a]
