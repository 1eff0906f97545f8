"""Richardson extrapolation of a lattice conductivity and its discretisation error.

With ``k_1 = k(dx)``, ``k_2 = k(2 dx)`` and a lattice error ``k(dx) - k_inf ~ C dx^p``
(Richardson 1911; Roache, "Quantification of uncertainty in computational fluid dynamics",
Annu. Rev. Fluid Mech. 29 (1997) 123-160):

.. math::

    k_\\infty = k_1 + \\frac{k_1 - k_2}{2^p - 1}, \\qquad
    \\varepsilon = \\frac{|k_1 - k_2|}{2^p - 1},

``p`` the particles' order (:data:`ORDERS`): 2 for arithmetic composite particles around
pores less conducting than the matrix, 1 around more conducting ones
(:func:`optiporous.solver.job.particle_rule`), 1 for particles with the phase of their centre
and for the laminate.  ``epsilon``, the size of the correction itself, is the error bar
reported with the extrapolated value.  Where the true order is below ``p`` the bar is too
small by about ``(2^p - 1)/(2^p_true - 1)``, so the order is the one observed in the regime
of the study spacings; the observed orders and the remaining errors against fine references
are in ``benchmarks/README.md`` ("Convergence"), including the finer ladders where a second,
opposite-sign first-order error makes the bar too small.

With a third level ``k_4 = k(4 dx)`` the observed order ``p_obs = log2((k_2 - k_4)/(k_1 -
k_2))`` is reported (monotone ladders only).  It is not used to extrapolate: on the study
lattices the coarsest level (4 dx = 100 um, about one particle per mean pore diameter) is
outside the asymptotic range (p_obs 1.2 there, 2.2 one level finer), and an order taken from
it would move the value away from the continuum.
"""

from __future__ import annotations

import math

#: Nominal lattice order of each particle rule (arithmetic: around insulating pores).
ORDERS = {"arithmetic": 2.0, "laminate": 1.0, "centre": 1.0}


def richardson(k_fine: float, k_coarse: float, order: float) -> tuple[float, float]:
    """Extrapolated value and its error bar from levels ``dx`` and ``2 dx``."""
    step = (k_fine - k_coarse) / (2.0**order - 1.0)
    return k_fine + step, abs(step)


def observed_order(k_fine: float, k_mid: float, k_coarse: float) -> float | None:
    """``log2((k_mid - k_coarse)/(k_fine - k_mid))`` for levels ``dx, 2 dx, 4 dx``, or None
    where the ladder is not monotone (or does not move)."""
    d1, d2 = k_fine - k_mid, k_mid - k_coarse
    if d1 == 0.0 or d2 == 0.0 or (d1 > 0.0) != (d2 > 0.0):
        return None
    return math.log2(d2 / d1)
