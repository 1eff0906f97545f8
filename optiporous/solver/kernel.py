"""SPH smoothing kernel and its pair weights on a cubic particle lattice.

Cleary & Monaghan (1999) write SPH heat conduction between particles i and j as

.. math::

    \\rho_i c_i \\frac{dT_i}{dt} = \\sum_j V_j \\, \\frac{4 k_i k_j}{k_i + k_j}
        \\, (T_j - T_i) \\, F(r_{ij}),
    \\qquad F(r) = -\\frac{1}{r}\\frac{dW}{dr} \\ge 0,

(their ``r . grad W / (r^2 + eta^2)``; ``eta`` only guards ``r -> 0``, which a lattice never
has).  For equal conductivities the factor ``4 k k / (k + k) = 2 k`` is the usual SPH
Laplacian ``2 sum_j V_j (T_j - T_i) F(r_ij)``.  On a cubic lattice of spacing ``dx`` the
volume ``V_j = dx^3`` and ``F`` depend only on the integer offset ``n = (r_j - r_i)/dx``, so
the operator is a graph Laplacian with pair conductances (W/K)

.. math::

    g_{ij} = k_{ij} \\, c(n) \\, dx, \\qquad k_{ij} = \\frac{2 k_i k_j}{k_i + k_j},

where ``k_ij`` is the harmonic mean (Cleary & Monaghan's ``4 k_i k_j/(k_i+k_j)`` with their
factor 2 moved into ``c``) and ``c(n) ∝ F(|n| dx)``.

Kernel
------
Wendland C2 in 3-D (Wendland 1995; Dehnen & Aly 2012), support radius ``2h``::

    W(q) = 21 / (16 pi h^3) (1 - q/2)^4 (1 + 2 q),   q = r/h < 2
    F(r) = 105 / (16 pi h^5) (1 - q/2)^3

Smoothing length ``h = 0.6 dx`` by default (:data:`H_RATIO`; ``solver.smoothing_length``):
the support ``1.2 dx`` holds the six face neighbours only, and the pair form becomes the
7-point finite-volume scheme with harmonic face conductivities — the most compact consistent
SPH operator.  Wider kernels are available: ``h = 0.85 dx`` (support 1.7 dx: 6 face + 12 edge
neighbours, edge weight 0.068 of a face weight), ``h = 1.0 dx`` (26 neighbours).  On
simple-cubic arrays of spheres the three are equally accurate, while an SPH operator costs
memory, multigrid set-up and iterations in proportion to its non-zeros, so the compact one
is the default (the figures: ``benchmarks/README.md``, "Solver").

Normalisation
-------------
The continuum identity ``sum_j V_j F(r_ij) x_ij^2 = 2`` (which makes the Laplacian of
``x^2/2`` equal 1) holds on the lattice only approximately.  The weights are therefore
normalised on the lattice itself, ``sum_n c(n) n_x^2 = 2``: then the heat flux through any
lattice plane of a linear temperature field is exactly ``k dT/dx`` (each pair ``(i, j)`` with
offset ``n_x > 0`` crosses a plane ``n_x`` times per column), so a homogeneous sample between
antisymmetric mirror plates reproduces ``k`` to rounding.  By cubic symmetry the same holds for
y and z.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from optiporous import fixedmath as fm

#: Smoothing length in units of the lattice spacing.
H_RATIO = 0.6
#: Support radius of the Wendland C2 kernel in units of h.
SUPPORT = 2.0


def wendland_c2_f(r: np.ndarray, h: float) -> np.ndarray:
    """``F(r) = -W'(r)/r`` of the 3-D Wendland C2 kernel (1/m^5), zero for ``r >= 2h``."""
    q = np.asarray(r, dtype=np.float64) / h
    out = (
        105.0
        / (16.0 * math.pi * fm.power_int(h, 5))
        * fm.power_int(np.clip(1.0 - q / 2.0, 0.0, None), 3)
    )
    return out


def stencil(h_ratio: float = H_RATIO) -> tuple[np.ndarray, np.ndarray]:
    """Integer offsets and normalised pair weights of the lattice SPH operator.

    Parameters
    ----------
    h_ratio : float
        Smoothing length over lattice spacing, ``h/dx`` (> 0.5, so that the face neighbours are
        inside the support).

    Returns
    -------
    offsets : (M, 3) int64
        Offsets ``n`` with ``0 < |n| < 2 h/dx``, lexicographically sorted.
    weights : (M,) float64
        ``c(n)`` with ``sum c(n) n_x^2 = 2`` (dimensionless; the pair conductance is
        ``k_ij c(n) dx``).
    """
    if not h_ratio > 0.5:
        raise ValueError(
            f"h/dx > 0.5 must hold so that the face neighbours interact, but got h/dx={h_ratio!r}"
        )
    reach = int(math.ceil(SUPPORT * h_ratio))
    offs = []
    for n in itertools.product(range(-reach, reach + 1), repeat=3):
        r = math.sqrt(n[0] ** 2 + n[1] ** 2 + n[2] ** 2)
        if 0.0 < r < SUPPORT * h_ratio:
            offs.append(n)
    offsets = np.array(sorted(offs), dtype=np.int64)
    f = wendland_c2_f(np.sqrt((offsets.astype(np.float64) ** 2).sum(1)), h_ratio)
    weights = 2.0 * f / float((f * offsets[:, 0] ** 2).sum())
    return offsets, weights
