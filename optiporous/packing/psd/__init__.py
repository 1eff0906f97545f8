r"""Pore size distributions (PSDs) for the packing stage.

Every distribution describes the *diameter* :math:`d` of a pore (a sphere), in metres.  Sphere
packings draw their radii from a PSD: :meth:`PoreSizeDistribution.sample` draws diameters
i.i.d. **by number** (each draw is one pore), :meth:`PoreSizeDistribution.mean_volume_number`
gives :math:`E_N[\pi d^3/6]`, from which the number of spheres that fill a box at a packing
fraction :math:`\phi` follows as :math:`N = \phi V_\mathrm{box} / E_N[\pi d^3/6]`.

Number basis and volume basis
-----------------------------
A continuous distribution is defined by a density :math:`g(d)` on its support
:math:`[d_\mathrm{min}, d_\mathrm{max}]`.  Its ``basis`` says what :math:`g` is:

``basis="number"``
    :math:`g` is the number density :math:`f_N(d)`: the fraction of *pores* with a diameter
    in :math:`[d, d + \mathrm{d}d]` is :math:`f_N(d)\,\mathrm{d}d`.
``basis="volume"``
    :math:`g` is the pore-volume density :math:`f_V(d)`: the fraction of the *pore volume*
    held by pores with a diameter in :math:`[d, d + \mathrm{d}d]` is :math:`f_V(d)\,\mathrm{d}d`
    (what a CT scan's "pore volume per diameter" shows).  The number density used for drawing
    follows from :math:`f_V(d) \propto d^3 f_N(d)`:

    .. math:: f_N(d) = \frac{f_V(d)\, d^{-3}}{\int f_V(t)\, t^{-3}\, \mathrm{d}t}.

    A volume basis therefore needs :math:`d_\mathrm{min} > 0` unless :math:`f_V` vanishes fast
    enough at zero (the lognormal does).

In either basis the two densities are linked by :math:`f_V(d) = d^3 f_N(d) / E_N[d^3]`, and
:meth:`~PoreSizeDistribution.number_cdf` / :meth:`~PoreSizeDistribution.volume_cdf` are their
cumulative distribution functions.

Kinds
-----
* :class:`ExponentialPSD` -- :math:`g(d) \propto e^{-d/\beta}` on ``[min, max]``, with
  :math:`\beta` fitted so that the mean of :math:`g` equals ``mean_diameter``.
* :class:`LognormalPSD` -- :math:`\ln d \sim \mathcal N(\ln d_{50}, \sigma^2)` for :math:`g`,
  optionally truncated.
* :class:`NormalPSD` -- :math:`g` is a normal density truncated to :math:`d > 0` and optionally
  to ``[min, max]``.
* :class:`MonodispersePSD` -- all pores have the same diameter.
* :class:`TablePSD` -- discrete diameters with *volume* fractions (e.g. from CT).

:func:`psd_from_config` builds one from a configuration by its declared ``kind``, and
:func:`volume_per_diameter` reports the PSD of a finished set of spheres.

Modules
-------
:mod:`.base` the base class :class:`PoreSizeDistribution` (sampling, moments, summary) and
:class:`PSDError`; :mod:`.grid` the quadrature of a number density and :class:`GriddedPSD`;
:mod:`.continuous` the exponential, lognormal and normal; :mod:`.discrete` the monodisperse and
table; :mod:`.factory` the registry :data:`PSD_CLASSES` (kind -> class) and
:func:`psd_from_config`; :mod:`.realised` :func:`volume_per_diameter`.

Numerics
--------
Closed forms are used where they exist (truncated exponential in its own basis, lognormal in
both bases -- a lognormal volume density is a lognormal number density with
:math:`\mu_N = \mu_V - 3\sigma^2` --, truncated normal in the number basis).  Elsewhere
(exponential and normal in the volume basis, and the moments of the exponential and normal) an
adaptive grid of a few thousand cells with 8-point Gauss--Legendre quadrature per cell gives the
CDF and the moments to about machine precision, and the inverse CDF is solved per draw by a
safeguarded Newton iteration on that CDF (error far below :math:`10^{-6}` in CDF).
"""

from __future__ import annotations

from optiporous.packing.psd.base import BASES, PoreSizeDistribution, PSDError
from optiporous.packing.psd.continuous import ExponentialPSD, LognormalPSD, NormalPSD
from optiporous.packing.psd.discrete import MonodispersePSD, TablePSD
from optiporous.packing.psd.factory import PSD_CLASSES, psd_from_config
from optiporous.packing.psd.realised import volume_per_diameter

__all__ = [
    "BASES",
    "ExponentialPSD",
    "LognormalPSD",
    "MonodispersePSD",
    "NormalPSD",
    "PSDError",
    "PSD_CLASSES",
    "PoreSizeDistribution",
    "TablePSD",
    "psd_from_config",
    "volume_per_diameter",
]
