"""Surface texture of a pore: a smooth random field on the unit sphere (numba kernel).

``n(u) = sqrt(2 / M) * sum_m cos(k_m . (u + s_i) + phi_m)`` for a unit direction ``u`` in the
pore's local frame, with M random wave vectors ``k_m ~ N(0, I / l^2)`` and phases
``phi_m ~ U(0, 2 pi)`` shared by all pores, and a per-pore shift ``s_i`` (so every pore has its
own pattern). This is a random-Fourier-feature approximation of a Gaussian random field with
zero mean, unit variance and correlation ``exp(-|u - u'|^2 / (2 l^2))`` (Rahimi & Recht 2007),
``l`` = ``texture.correlation`` (relative to the radius: chord length on the unit sphere).

n is clipped to +-3 (3 standard deviations). The textured surface in local coordinates is ``r(u) = r_0(u) (1 + A n(u))``, ``r_0`` the
ellipsoid's radius in direction u, A = ``texture.amplitude``. Mesh and implicit test both call
:func:`texture_value`, so they describe the same surface.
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
    """Wave vectors (M, 3) and phases (M,) of the texture field."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7E87]))
    k = fm.standard_normal(rng, (n_modes, 3)) / float(correlation)
    ph = rng.uniform(0.0, 2.0 * np.pi, n_modes)
    return k, ph


@njit(cache=True)
def texture_value(ux, uy, uz, sx, sy, sz, k, ph):
    """Field value n at unit direction (ux, uy, uz) with pore shift (sx, sy, sz)."""
    m = k.shape[0]
    acc = 0.0
    x = ux + sx
    y = uy + sy
    z = uz + sz
    for q in range(m):
        acc += fm.cos_scalar(k[q, 0] * x + k[q, 1] * y + k[q, 2] * z + ph[q])
    v = acc * np.sqrt(2.0 / m)
    if v > N_CLIP:
        return N_CLIP
    if v < -N_CLIP:
        return -N_CLIP
    return v


@njit(cache=True)
def texture_values(u, s, k, ph):
    """Vectorised :func:`texture_value`: u (P, 3) unit directions, s (3,) shift -> (P,)."""
    out = np.empty(u.shape[0])
    for p in range(u.shape[0]):
        out[p] = texture_value(u[p, 0], u[p, 1], u[p, 2], s[0], s[1], s[2], k, ph)
    return out
