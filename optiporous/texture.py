"""Surface texture of a pore: a smooth random field on the unit sphere (numba kernels).

``n(u) = sqrt(2 / M) * sum_m cos(k_m . (u + s_i) + phi_m)`` for a unit direction ``u`` in the
pore's local frame, with M random wave vectors ``k_m ~ N(0, I / l^2)`` and phases
``phi_m ~ U(0, 2 pi)`` shared by all pores, and a per-pore shift ``s_i`` (so every pore has its
own pattern). This is a random-Fourier-feature approximation of a Gaussian random field with
zero mean, unit variance and correlation ``exp(-|u - u'|^2 / (2 l^2))`` (Rahimi & Recht 2007),
``l`` = ``texture.correlation`` (relative to the radius: chord length on the unit sphere).

n is clipped to +-3 (3 standard deviations). The textured surface in local coordinates is
``r(u) = r_0(u) (1 + A n(u))``, ``r_0`` the ellipsoid's radius in direction u, A =
``texture.amplitude``. Mesh, implicit test and the mesh-free rays
(:mod:`optiporous.solver.rays`) all call :func:`texture_value` (the rays also the gradient,
:func:`texture_gradient`; both through their ``_in`` variants, which take their work array),
so they describe the same surface.

The wave vectors are stored one row per component, ``k`` of shape (3, M), so that the loop
over the modes reads contiguous memory and vectorises (the cosines by
:func:`optiporous.fixedmath.cos_sin_scalar`: the same bits at any vector width); the sum is
then taken in the modes' order.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from optiporous import fixedmath as fm

N_MODES = 64
#: n is clipped to [-N_CLIP, N_CLIP] (3 standard deviations): the surface then lies between
#: r_0 (1 - 3A) and r_0 (1 + 3A), and A < 1/3 keeps it star-shaped around the centre.
N_CLIP = 3.0


def texture_modes(correlation: float, seed: int, n_modes: int = N_MODES):
    """Wave vectors (3, M) (one row per component) and phases (M,) of the texture field."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7E87]))
    k = fm.standard_normal(rng, (n_modes, 3)) / float(correlation)
    ph = rng.uniform(0.0, 2.0 * np.pi, n_modes)
    return np.ascontiguousarray(k.T), ph


@njit(cache=True, nogil=True)
def texture_value(ux, uy, uz, sx, sy, sz, k, ph):
    """Field value n at unit direction (ux, uy, uz) with pore shift (sx, sy, sz); ``k`` (3, M)."""
    return texture_value_in(ux, uy, uz, sx, sy, sz, k, ph, np.empty(k.shape[1]))


@njit(cache=True, nogil=True)
def texture_value_in(ux, uy, uz, sx, sy, sz, k, ph, c):
    """:func:`texture_value` with its work array ``c`` (M,) given: no allocation, so kernels
    compiled without numba's runtime (the mesh-free rays) can call it."""
    m = k.shape[1]
    x = ux + sx
    y = uy + sy
    z = uz + sz
    for q in range(m):  # vectorised
        c[q] = fm.cos_sin_scalar(k[0, q] * x + k[1, q] * y + k[2, q] * z + ph[q])[0]
    acc = 0.0
    for q in range(m):
        acc += c[q]
    v = acc * np.sqrt(2.0 / m)
    if v > N_CLIP:
        return N_CLIP
    if v < -N_CLIP:
        return -N_CLIP
    return v


@njit(cache=True, nogil=True)
def texture_values(u, s, k, ph):
    """Vectorised :func:`texture_value`: u (P, 3) unit directions, s (3,) shift -> (P,)."""
    out = np.empty(u.shape[0])
    for p in range(u.shape[0]):
        out[p] = texture_value(u[p, 0], u[p, 1], u[p, 2], s[0], s[1], s[2], k, ph)
    return out


@njit(cache=True, nogil=True)
def texture_gradient(ux, uy, uz, sx, sy, sz, k, ph):
    """Field value n at (ux, uy, uz) with pore shift (sx, sy, sz), as :func:`texture_value`,
    and its gradient ``dn/dx = -sqrt(2 / M) sum_m sin(k_m . x + phi_m) k_m`` at
    ``x = u + s`` (the 3-D field, not yet restricted to the sphere; zero where n is clipped):
    ``(n, g0, g1, g2)``."""
    return texture_gradient_in(ux, uy, uz, sx, sy, sz, k, ph, np.empty((2, k.shape[1])))


@njit(cache=True, nogil=True)
def texture_gradient_in(ux, uy, uz, sx, sy, sz, k, ph, work):
    """:func:`texture_gradient` with its work array (2, M) given (as :func:`texture_value_in`)."""
    m = k.shape[1]
    x = ux + sx
    y = uy + sy
    z = uz + sz
    c = work[0]
    sn = work[1]
    for q in range(m):  # vectorised
        c[q], sn[q] = fm.cos_sin_scalar(k[0, q] * x + k[1, q] * y + k[2, q] * z + ph[q])
    acc = 0.0
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    for q in range(m):
        acc += c[q]
        g0 -= sn[q] * k[0, q]
        g1 -= sn[q] * k[1, q]
        g2 -= sn[q] * k[2, q]
    f = np.sqrt(2.0 / m)
    v = acc * f
    if v > N_CLIP:
        return N_CLIP, 0.0, 0.0, 0.0
    if v < -N_CLIP:
        return -N_CLIP, 0.0, 0.0, 0.0
    return v, g0 * f, g1 * f, g2 * f
