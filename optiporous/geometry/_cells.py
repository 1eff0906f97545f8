"""numba kernel: pore fraction and surface normal of every lattice cell (no checks; see cells.py).

Cell ``(i, j, m)`` is the cube of edge ``dx`` around ``c = ((i + 1/2) dx, (j + 1/2) dx,
(m + 1/2) dx)``; every point of it lies within ``L = sqrt(3)/2 dx`` of ``c``.  The ellipsoidal
radius ``rho_p`` of pore ``p`` is Lipschitz with constant ``1/a_min,p`` (its smallest semi-axis),
and a textured surface lies between ``rho_p = 1 - N_CLIP A`` and ``1 + N_CLIP A``, so

* ``rho_p(c) + L/a_min,p < 1 - N_CLIP A``: the cube lies inside pore p (pore fraction 1);
* ``rho_p(c) - L/a_min,p >= 1 + N_CLIP A`` for every pore p: the cube misses every pore (0);
* otherwise the cube is *cut*: the pores not ruled out are its candidates, and ``sub^3``
  points at the centres of a regular sub-grid are tested against them alone (the implicit
  test's arithmetic: inside iff ``min_p rho_p / (1 + A n_p) < 1``).

The hash holds every pore in every hash cell its bounding sphere *inflated by L* overlaps, so
the hash cell of ``c`` lists every pore that can reach the cube.

Normal: each sub-point contributes the unit gradient ``u = grad rho_q / |grad rho_q|`` of the
pore ``q`` that attains the minimum there (the normal of the nearest surface), ``grad rho_q =
R_q diag(1/s^2) q_local / rho_q``; the cell normal is the dominant eigenvector of the structure
tensor ``sum u u^T``, which is blind to the sign of ``u``: on the two sides of a thin wall
between two pores the gradients are opposite and their sum would cancel, the tensor does not.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from optiporous.geometry._implicit import grid_index, min_image, to_local, wrap
from optiporous.texture import N_CLIP, texture_value


@njit(cache=True, nogil=True, inline="always")
def _f(x, y, z, p, cell, centres, rot, semi, amp, shifts, k, ph):
    """``rho_p / (1 + A n_p)`` at the wrapped point and the local coordinates."""
    _, q0, q1, q2, rho = to_local(x, y, z, p, cell, centres, rot, semi)
    if amp > 0.0:
        qn = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        if qn > 0.0:
            rho /= 1.0 + amp * texture_value(
                q0 / qn, q1 / qn, q2 / qn, shifts[p, 0], shifts[p, 1], shifts[p, 2], k, ph
            )
    return rho, q0, q1, q2


@njit(cache=True, nogil=True)
def _smooth_hits(cx, cy, cz, dx, sub, nc, cand, cell, centres, semi, rot, s0, ex, ey, ez):
    """Sub-points of the cell around (cx, cy, cz) inside a smooth candidate pore.

    In pore ``p``'s scaled frame ``s = D^-1 R^T d`` a point is inside iff ``|s|^2 < 1``, and
    ``s`` is affine along the sub-grid: ``s = s_0 + dx_a e_x + dy_b e_y + dz_c e_z`` with the
    cell centre's ``s_0`` (its nearest image: no other image reaches the cell, see
    ``cells.max_spacing``) and the columns ``e`` of ``D^-1 R^T``, so a point costs 9
    multiply-adds per pore and no wrap, division or square root (the general path: ~3x)."""
    for t in range(nc):
        p = cand[t]
        d0 = min_image(cx - centres[p, 0], cell[0])
        d1 = min_image(cy - centres[p, 1], cell[1])
        d2 = min_image(cz - centres[p, 2], cell[2])
        for a in range(3):
            inv = 1.0 / semi[p, a]
            s0[t, a] = (rot[p, 0, a] * d0 + rot[p, 1, a] * d1 + rot[p, 2, a] * d2) * inv
            ex[t, a] = rot[p, 0, a] * inv
            ey[t, a] = rot[p, 1, a] * inv
            ez[t, a] = rot[p, 2, a] * inv
    hits = 0
    for a in range(sub):
        fa = ((a + 0.5) / sub - 0.5) * dx
        for b in range(sub):
            fb = ((b + 0.5) / sub - 0.5) * dx
            for c in range(sub):
                fc = ((c + 0.5) / sub - 0.5) * dx
                for t in range(nc):
                    q0 = s0[t, 0] + fa * ex[t, 0] + fb * ey[t, 0] + fc * ez[t, 0]
                    q1 = s0[t, 1] + fa * ex[t, 1] + fb * ey[t, 1] + fc * ez[t, 1]
                    q2 = s0[t, 2] + fa * ex[t, 2] + fb * ey[t, 2] + fc * ez[t, 2]
                    if q0 * q0 + q1 * q1 + q2 * q2 < 1.0:
                        hits += 1
                        break
    return hits


@njit(cache=True, nogil=True)
def _dominant(m):
    """Unit eigenvector of the largest eigenvalue of the symmetric 3x3 matrix ``m``."""
    w, v = np.linalg.eigh(m)
    return v[:, 2]


@njit(cache=True, nogil=True)
def cell_fractions(
    shape,
    dx,
    sub,
    cell,
    h,
    ngrid,
    offsets,
    items,
    centres,
    semi,
    rot,
    reach2,
    amin,
    amp,
    shifts,
    k,
    ph,
    frac,
    normal,
    with_normal,
):
    """Fill ``frac`` (n0, n1, n2) with the pore fraction of every cell and, ``with_normal``,
    ``normal`` (n0, n1, n2, 3; zeros on entry) with its unit surface normal where the cell is
    cut (without it a sub-point's test stops at the first pore that holds it).  ``reach2`` (N,):
    squared bounding radius plus L of each pore; ``amin`` (N,): smallest semi-axis.  Returns the
    number of cut cells."""
    n0, n1, n2 = shape[0], shape[1], shape[2]
    half = 0.5 * np.sqrt(3.0) * dx
    lo_band = 1.0 - N_CLIP * amp
    hi_band = 1.0 + N_CLIP * amp
    occ = 0
    for g in range(offsets.shape[0] - 1):
        occ = max(occ, offsets[g + 1] - offsets[g])
    cand = np.empty(max(occ, 1), np.int64)
    s0b = np.empty((max(occ, 1), 3))  # scratch of _smooth_hits
    cxb = np.empty((max(occ, 1), 3))
    cyb = np.empty((max(occ, 1), 3))
    czb = np.empty((max(occ, 1), 3))
    tens = np.zeros((3, 3))
    inv = 1.0 / sub
    total = sub * sub * sub
    cut = 0
    for i in range(n0):
        cx = wrap((i + 0.5) * dx, cell[0])
        for j in range(n1):
            cy = wrap((j + 0.5) * dx, cell[1])
            for m in range(n2):
                cz = wrap((m + 0.5) * dx, cell[2])
                g = (
                    grid_index(cx, h[0], ngrid[0]) * ngrid[1] + grid_index(cy, h[1], ngrid[1])
                ) * ngrid[2] + grid_index(cz, h[2], ngrid[2])
                nc = 0
                full = False
                for t in range(offsets[g], offsets[g + 1]):
                    p = items[t]
                    d2, _, _, _, rho = to_local(cx, cy, cz, p, cell, centres, rot, semi)
                    if d2 >= reach2[p]:
                        continue
                    slack = half / amin[p]
                    if rho + slack < lo_band:
                        full = True
                        break
                    if rho - slack < hi_band:
                        cand[nc] = p
                        nc += 1
                if full:
                    frac[i, j, m] = 1.0
                    continue
                if nc == 0:
                    frac[i, j, m] = 0.0
                    continue
                cut += 1
                if amp == 0.0 and not with_normal:
                    frac[i, j, m] = (
                        _smooth_hits(
                            cx,
                            cy,
                            cz,
                            dx,
                            sub,
                            nc,
                            cand,
                            cell,
                            centres,
                            semi,
                            rot,
                            s0b,
                            cxb,
                            cyb,
                            czb,
                        )
                        / total
                    )
                    continue
                tens[:, :] = 0.0
                hits = 0
                for a in range(sub):
                    x = wrap((i + (a + 0.5) * inv) * dx, cell[0])
                    for b in range(sub):
                        y = wrap((j + (b + 0.5) * inv) * dx, cell[1])
                        for c in range(sub):
                            z = wrap((m + (c + 0.5) * inv) * dx, cell[2])
                            best = 1e300
                            bp = -1
                            b0 = 0.0
                            b1 = 0.0
                            b2 = 0.0
                            for s in range(nc):
                                p = cand[s]
                                f, q0, q1, q2 = _f(
                                    x, y, z, p, cell, centres, rot, semi, amp, shifts, k, ph
                                )
                                if f < best:
                                    best, bp, b0, b1, b2 = f, p, q0, q1, q2
                                    if best < 1.0 and not with_normal:
                                        break
                            if best < 1.0:
                                hits += 1
                            if not with_normal:
                                continue
                            # grad rho of the attaining pore (texture's own gradient left out)
                            l0 = b0 / (semi[bp, 0] * semi[bp, 0])
                            l1 = b1 / (semi[bp, 1] * semi[bp, 1])
                            l2 = b2 / (semi[bp, 2] * semi[bp, 2])
                            gx = rot[bp, 0, 0] * l0 + rot[bp, 0, 1] * l1 + rot[bp, 0, 2] * l2
                            gy = rot[bp, 1, 0] * l0 + rot[bp, 1, 1] * l1 + rot[bp, 1, 2] * l2
                            gz = rot[bp, 2, 0] * l0 + rot[bp, 2, 1] * l1 + rot[bp, 2, 2] * l2
                            gn = gx * gx + gy * gy + gz * gz
                            if gn > 0.0:
                                tens[0, 0] += gx * gx / gn
                                tens[0, 1] += gx * gy / gn
                                tens[0, 2] += gx * gz / gn
                                tens[1, 1] += gy * gy / gn
                                tens[1, 2] += gy * gz / gn
                                tens[2, 2] += gz * gz / gn
                frac[i, j, m] = hits / total
                if with_normal and 0 < hits < total:
                    tens[1, 0] = tens[0, 1]
                    tens[2, 0] = tens[0, 2]
                    tens[2, 1] = tens[1, 2]
                    v = _dominant(tens)
                    normal[i, j, m, 0] = v[0]
                    normal[i, j, m, 1] = v[1]
                    normal[i, j, m, 2] = v[2]
    return cut
