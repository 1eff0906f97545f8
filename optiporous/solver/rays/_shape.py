r"""Numba kernels of one ellipsoid the mesh-free tracer sees, smooth or textured: its local
coordinates, where a line crosses it, whether it contains a point, its normal and its area
element (the union of many: :mod:`._union`).

Private: no validation, plain arrays.  Ellipsoid ``m``: centre ``C_m``, rotation ``R_m``
(columns = local axes), semi-axes ``(a, b, c)``, inverse semi-axes ``inv``; a point ``x`` has
local coordinates ``q = R_m^T (x - C_m)``, scaled ones ``s = q / (a, b, c)`` and
``rho = |s|``.

Texture (:mod:`optiporous.texture`), the tuple :class:`Texture`: with ``u = q / |q|`` the
surface is ``F(q) = rho - 1 - A n(u) = 0`` and the pore is ``F < 0``; ``A = 0`` is the smooth
ellipsoid ``rho = 1``.  As ``|n| <= N_CLIP``, the surface lies in the shell
``1 - N_CLIP A <= rho <= 1 + N_CLIP A`` (star-shaped for ``A < 1 / N_CLIP``), so

* containment is decided without the field outside the shell;
* a line's crossings lie where it is inside the outer ellipsoid and outside the inner one:
  those intervals are scanned for a change of sign of ``F`` in steps of ``Texture.step``
  times the smallest semi-axis (features of the texture below that step are missed, as a mesh
  of that edge would miss them) and the change is refined by the Illinois variant of regula
  falsi (Dowell & Jarratt, BIT 11 (1971) 168) to 1e-9 of the bracket or |F| < F_TOL;
* the outward normal is ``grad F = s / (a, b, c) / rho - A (I - u u^T) grad n / |q|``;
* the area element: a star-shaped surface ``r(u)`` has ``dA = r^2 dOmega / (u . N)``, so the
  textured surface has ``(1 + A n)^2 (u . N_0) / (u . N)`` times the area of the smooth one
  in the same solid angle (``N_0`` the smooth ellipsoid's normal in the direction ``u``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from optiporous.texture import N_CLIP, texture_gradient_in, texture_value_in

#: Steps of the refinement of a crossing (Illinois converges superlinearly: ~8 suffice).
MAX_REFINE = 60
#: The refinement stops where ``|F|`` (a relative distance from the surface) is below this:
#: 1e-6 of the rays' nudge off a surface, for a pore of 1 % of the box.
F_TOL = 1e-12


class Texture(NamedTuple):
    """The texture of the ellipsoids: ``amp`` = A (0: smooth), ``shifts`` (M, 3) each
    ellipsoid's shift of the field, the field's wave vectors ``k`` (3, Q) and phases ``ph``
    (Q,), ``step`` the scan step in smallest semi-axes, ``work`` (2, Q) the field's work
    array (written: one per thread, :func:`with_work`)."""

    amp: float
    shifts: np.ndarray
    k: np.ndarray
    ph: np.ndarray
    step: float
    work: np.ndarray


@njit(cache=True, nogil=True)
def with_work(tx):
    """``tx`` with a work array of its own (allocated here: for one thread's kernel)."""
    return Texture(tx.amp, tx.shifts, tx.k, tx.ph, tx.step, np.empty((2, tx.k.shape[1])))


@njit(cache=True, nogil=True, inline="always")
def scaled(m, x0, x1, x2, cen, rot, inv):
    """Local scaled coordinates ``diag(1/a, 1/b, 1/c) R_m^T x`` of an offset (or a
    direction) ``x`` (``cen`` unused: the caller subtracts the centre)."""
    s0 = (rot[m, 0, 0] * x0 + rot[m, 1, 0] * x1 + rot[m, 2, 0] * x2) * inv[m, 0]
    s1 = (rot[m, 0, 1] * x0 + rot[m, 1, 1] * x1 + rot[m, 2, 1] * x2) * inv[m, 1]
    s2 = (rot[m, 0, 2] * x0 + rot[m, 1, 2] * x1 + rot[m, 2, 2] * x2) * inv[m, 2]
    return s0, s1, s2


@njit(cache=True, nogil=True, inline="always")
def roots_at(m, o, d, cen, rot, inv, level):
    """The two crossings ``t1 <= t2`` of the line ``o + t d`` with the ellipsoid ``rho =
    level`` of ``m`` (``inf, -inf`` if it misses), by the cancellation-free quadratic
    formula."""
    p0, p1, p2 = scaled(m, o[0] - cen[m, 0], o[1] - cen[m, 1], o[2] - cen[m, 2], cen, rot, inv)
    e0, e1, e2 = scaled(m, d[0], d[1], d[2], cen, rot, inv)
    a = e0 * e0 + e1 * e1 + e2 * e2
    b = p0 * e0 + p1 * e1 + p2 * e2
    c = p0 * p0 + p1 * p1 + p2 * p2 - level * level
    disc = b * b - a * c
    if disc < 0.0:
        return np.inf, -np.inf
    s = math.sqrt(disc)
    q = -(b + s) if b >= 0.0 else -b + s
    if q == 0.0:
        return 0.0, 0.0
    r1 = q / a
    r2 = c / q
    return (r1, r2) if r1 <= r2 else (r2, r1)


@njit(cache=True, nogil=True, inline="always")
def roots(m, o, d, cen, rot, inv):
    """The crossings of the line ``o + t d`` with the smooth ellipsoid ``m``
    (:func:`roots_at` of ``rho = 1``)."""
    return roots_at(m, o, d, cen, rot, inv, 1.0)


@njit(cache=True, nogil=True, inline="always")
def field(m, q0, q1, q2, tx):
    """``n(u)`` of ellipsoid ``m`` at the local point ``q``."""
    qn = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    s = tx.shifts
    return texture_value_in(
        q0 / qn, q1 / qn, q2 / qn, s[m, 0], s[m, 1], s[m, 2], tx.k, tx.ph, tx.work[0]
    )


@njit(cache=True, nogil=True, inline="always")
def rough_inside(m, p0, p1, p2, r2, rot, tx):
    """Whether the offset ``p = x - C_m`` (with ``r2 = rho^2``) is inside textured ``m``: the
    field is evaluated only in the shell."""
    lo = 1.0 - N_CLIP * tx.amp
    hi = 1.0 + N_CLIP * tx.amp
    if r2 < lo * lo:
        return True
    if r2 >= hi * hi:
        return False
    q0 = rot[m, 0, 0] * p0 + rot[m, 1, 0] * p1 + rot[m, 2, 0] * p2
    q1 = rot[m, 0, 1] * p0 + rot[m, 1, 1] * p1 + rot[m, 2, 1] * p2
    q2 = rot[m, 0, 2] * p0 + rot[m, 1, 2] * p1 + rot[m, 2, 2] * p2
    return math.sqrt(r2) < 1.0 + tx.amp * field(m, q0, q1, q2, tx)


@njit(cache=True, nogil=True, inline="always")
def _level(m, o, d, t, cen, rot, inv, tx):
    """``F`` of textured ``m`` at ``o + t d``."""
    p0 = o[0] + t * d[0] - cen[m, 0]
    p1 = o[1] + t * d[1] - cen[m, 1]
    p2 = o[2] + t * d[2] - cen[m, 2]
    q0 = rot[m, 0, 0] * p0 + rot[m, 1, 0] * p1 + rot[m, 2, 0] * p2
    q1 = rot[m, 0, 1] * p0 + rot[m, 1, 1] * p1 + rot[m, 2, 1] * p2
    q2 = rot[m, 0, 2] * p0 + rot[m, 1, 2] * p1 + rot[m, 2, 2] * p2
    s0, s1, s2 = q0 * inv[m, 0], q1 * inv[m, 1], q2 * inv[m, 2]
    rho = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    return rho - 1.0 - tx.amp * field(m, q0, q1, q2, tx)


@njit(cache=True, nogil=True)
def _refine(m, o, d, a, b, fa, fb, cen, rot, inv, tx):
    """A crossing of ``F`` in ``[a, b]`` (``fa``, ``fb`` of opposite signs; Illinois): the
    end of the final bracket on ``b``'s side."""
    tol = 1e-9 * (b - a)
    side = 0
    for _ in range(MAX_REFINE):
        if b - a <= tol:
            break
        c = b - fb * (b - a) / (fb - fa)
        if not a < c < b:
            c = 0.5 * (a + b)
        fc = _level(m, o, d, c, cen, rot, inv, tx)
        if abs(fc) < F_TOL:
            return c
        if (fc < 0.0) == (fb < 0.0):
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
    return b


@njit(cache=True, nogil=True)
def _scan(m, o, d, a, end, skip0, skip1, outward, cen, rot, inv, tx):
    """The first crossing after ``a`` and before ``end`` where ``F`` turns non-negative
    (``outward``) or negative, skipping ``[skip0, skip1]`` (inside the inner ellipsoid, where
    ``F < 0``); ``inf`` if none."""
    h = tx.step / max(inv[m, 0], inv[m, 1], inv[m, 2])
    t = a
    ft = _level(m, o, d, t, cen, rot, inv, tx)
    while t < end:
        tn = min(t + h, end)
        if t < skip0 < tn:
            tn = skip0
        fn = _level(m, o, d, tn, cen, rot, inv, tx)
        if (fn >= 0.0) == outward and (ft >= 0.0) != outward:
            return _refine(m, o, d, t, tn, ft, fn, cen, rot, inv, tx)
        if tn == skip0 and skip1 > tn:
            tn = skip1
            fn = _level(m, o, d, tn, cen, rot, inv, tx)
        t, ft = tn, fn
    return np.inf


@njit(cache=True, nogil=True)
def rough_exit(m, o, d, a, cen, rot, inv, tx):
    """Where the ray ``o + t d``, inside textured ``m`` at ``t = a``, first leaves it: at the
    latest where it leaves the outer ellipsoid (``F >= 0`` there)."""
    lo = 1.0 - N_CLIP * tx.amp
    hi = 1.0 + N_CLIP * tx.amp
    end = roots_at(m, o, d, cen, rot, inv, hi)[1]
    i1, i2 = roots_at(m, o, d, cen, rot, inv, lo)
    if i1 <= a < i2:
        a = i2
    if a >= end:
        return end
    t = _scan(m, o, d, a, end, i1, i2, True, cen, rot, inv, tx)
    return end if t == np.inf else t


@njit(cache=True, nogil=True)
def rough_entry(m, o, d, cen, rot, inv, tx):
    """Where the ray ``o + t d`` (``t > 0``, outside textured ``m`` at ``t = 0``) first
    enters it, or ``inf``: at the latest where it meets the inner ellipsoid."""
    lo = 1.0 - N_CLIP * tx.amp
    hi = 1.0 + N_CLIP * tx.amp
    o1, o2 = roots_at(m, o, d, cen, rot, inv, hi)
    if o2 <= 0.0:
        return np.inf
    i1, i2 = roots_at(m, o, d, cen, rot, inv, lo)
    a = max(o1, 0.0)
    if i1 <= a < i2:
        return a
    end = i1 if a < i1 < o2 else o2  # i1 = inf: the line misses the inner ellipsoid
    return _scan(m, o, d, a, end, np.inf, np.inf, False, cen, rot, inv, tx)


@njit(cache=True, nogil=True)
def rough_normal(m, x, cen, rot, inv, tx, out):
    """The outward unit normal ``grad F / |grad F|`` of textured ``m`` at ``x`` (into
    ``out``, global) and the ratio of its area element to the smooth ellipsoid's in the same
    solid angle, ``(1 + A n)^2 (u . N_0) / (u . N)``."""
    p0 = x[0] - cen[m, 0]
    p1 = x[1] - cen[m, 1]
    p2 = x[2] - cen[m, 2]
    q0 = rot[m, 0, 0] * p0 + rot[m, 1, 0] * p1 + rot[m, 2, 0] * p2
    q1 = rot[m, 0, 1] * p0 + rot[m, 1, 1] * p1 + rot[m, 2, 1] * p2
    q2 = rot[m, 0, 2] * p0 + rot[m, 1, 2] * p1 + rot[m, 2, 2] * p2
    qn = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    u0, u1, u2 = q0 / qn, q1 / qn, q2 / qn
    s = tx.shifts
    n, g0, g1, g2 = texture_gradient_in(u0, u1, u2, s[m, 0], s[m, 1], s[m, 2], tx.k, tx.ph, tx.work)
    ug = u0 * g0 + u1 * g1 + u2 * g2
    # smooth: grad rho = s / (a, b, c) / rho (its direction is the same at every scale)
    w0, w1, w2 = q0 * inv[m, 0] ** 2, q1 * inv[m, 1] ** 2, q2 * inv[m, 2] ** 2
    wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    s0, s1, s2 = q0 * inv[m, 0], q1 * inv[m, 1], q2 * inv[m, 2]
    rho = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    f = tx.amp / qn
    a0 = w0 / rho - f * (g0 - ug * u0)
    a1 = w1 / rho - f * (g1 - ug * u1)
    a2 = w2 / rho - f * (g2 - ug * u2)
    an = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    for k in range(3):
        out[k] = (rot[m, k, 0] * a0 + rot[m, k, 1] * a1 + rot[m, k, 2] * a2) / an
    un0 = (u0 * w0 + u1 * w1 + u2 * w2) / wn
    un = (u0 * a0 + u1 * a1 + u2 * a2) / an
    r = 1.0 + tx.amp * n
    return r * r * un0 / un
