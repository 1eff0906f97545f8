"""The continuous pore size distributions: truncated exponential, lognormal and normal."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import optimize

from optiporous import fixedmath as fm
from optiporous.packing.psd.base import (
    EPS,
    TAIL_SIGMAS,
    PoreSizeDistribution,
    PSDError,
    check_basis,
    check_bounds,
    check_number,
    check_positive,
    json_float,
    like_input,
    log_norm_interval,
    truncnorm,
)
from optiporous.packing.psd.grid import GriddedPSD, NumberGrid, basis_log_weight


# --------------------------------------------------------------------------------------------
# exponential
# --------------------------------------------------------------------------------------------
def _exp_mean_fraction(x: float) -> float:
    r""":math:`H(x) = 1/x - 1/(e^x - 1)`: mean of :math:`e^{-x t}` on [0, 1] (H(0) = 1/2)."""
    if abs(x) < 0.1:  # series: 1/2 - x/12 + x^3/720 - x^5/30240 + x^7/1209600
        x2 = x * x
        return 0.5 - x / 12.0 + x * x2 * (1.0 / 720.0 - x2 * (1.0 / 30240.0 - x2 / 1209600.0))
    if x > 700.0:
        return 1.0 / x
    return 1.0 / x - 1.0 / fm.expm1_scalar(x)


def _fit_exponential_rate(mean: float, a: float, b: float) -> float:
    r"""The rate :math:`\lambda = 1/\beta` (1/m) whose density :math:`e^{-\lambda d}` on
    [a, b] has mean ``mean``; solved by :func:`scipy.optimize.brentq` in :math:`x = \lambda L`."""
    L = b - a
    r = (mean - a) / L
    if r == 0.5:
        return 0.0
    # H decreases from 1 (x -> -inf) to 0 (x -> inf); H(x) ~ 1/x and 1 + 1/x in the tails.
    lo = -2.0 / (1.0 - r) - 2.0
    hi = 2.0 / r + 2.0
    x = optimize.brentq(
        lambda t: _exp_mean_fraction(t) - r, lo, hi, xtol=1e-15, rtol=4.0 * EPS, maxiter=1000
    )
    return x / L


class ExponentialPSD(GriddedPSD):
    r"""Truncated exponential pore size distribution.

    .. math:: g(d) = \frac{e^{-d/\beta}}{\int_{d_\mathrm{min}}^{d_\mathrm{max}} e^{-t/\beta}\,dt},
              \qquad d_\mathrm{min} \le d \le d_\mathrm{max},

    where :math:`g` is :math:`f_N` (``basis="number"``) or :math:`f_V` (``basis="volume"``;
    then :math:`f_N(d) \propto e^{-d/\beta} d^{-3}`).  The scale :math:`\beta` is not a
    parameter: it is solved so that the mean of :math:`g` equals ``mean_diameter``,

    .. math:: \int d\, g(d)\, \mathrm dd = d_\mathrm{min} + L\,H(L/\beta) = \bar d,
              \qquad H(x) = \frac1x - \frac1{e^x - 1},\quad L = d_\mathrm{max} - d_\mathrm{min},

    by Brent's method on :math:`x = L/\beta` (:math:`H` falls monotonically from 1 to 0).  So
    ``mean_diameter`` is the number-mean diameter in the number basis and the volume-weighted
    mean diameter :math:`E_N[D^4]/E_N[D^3]` in the volume basis.  A mean above the midpoint
    gives :math:`\beta < 0` (a growing exponential), the midpoint gives :math:`\beta = \infty`
    (uniform).

    Parameters
    ----------
    mean_diameter, min_diameter, max_diameter : float
        Metres; ``0 <= min_diameter < mean_diameter < max_diameter < inf`` (``min_diameter > 0``
        in the volume basis).
    basis : {"number", "volume"}

    Attributes
    ----------
    beta : float
        Fitted scale :math:`\beta` (m); negative for a growing exponential, ``inf`` for uniform.
    rate : float
        :math:`1/\beta` (1/m), 0 for uniform.

    Notes
    -----
    The CDF of :math:`g` is closed-form, with :math:`\lambda = 1/\beta > 0`:
    :math:`G(d) = (1 - e^{-\lambda (d - d_\mathrm{min})}) / (1 - e^{-\lambda L})` (mirrored
    about :math:`d_\mathrm{max}` for :math:`\lambda < 0`).  Number basis: exact inverse-CDF
    sampling.  Volume basis: :math:`F_N` by Gauss--Legendre quadrature, sampling by Newton on it.
    Moments by quadrature (relative error ~1e-14).
    """

    kind = "exponential"

    def __init__(
        self, mean_diameter: float, min_diameter: float, max_diameter: float, basis: str = "number"
    ):
        self.basis = check_basis(basis)
        self.mean_diameter = check_positive("mean_diameter", mean_diameter)
        self.min_diameter = check_number("min_diameter", min_diameter)
        self.max_diameter = check_positive("max_diameter", max_diameter)
        a, m, b = self.min_diameter, self.mean_diameter, self.max_diameter
        if a < 0.0:
            raise PSDError(f"min_diameter must be >= 0, but got {a!r}")
        if not a < m < b:
            raise PSDError(
                "an exponential size distribution needs min_diameter < mean_diameter"
                f" < max_diameter, but got {a!r}, {m!r}, {b!r}"
            )
        if self.basis == "volume" and a <= 0.0:
            raise PSDError(
                "an exponential size distribution with basis 'volume' needs"
                " min_diameter > 0 (the number density ~ d**-3 is not integrable at 0)"
            )
        self._d_min, self._d_max = a, b
        self.rate = float(_fit_exponential_rate(m, a, b))
        self.beta = math.inf if self.rate == 0.0 else 1.0 / self.rate
        lam = self.rate
        anchor = a if lam >= 0.0 else b  # keeps -lam*(d - anchor) small where the mass is

        def log_g(d):
            return -lam * (d - anchor)

        scales = []
        if lam > 0:
            scales.append((a, a + TAIL_SIGMAS / lam))
        elif lam < 0:
            scales.append((b + TAIL_SIGMAS / lam, b))
        self._grid = NumberGrid(basis_log_weight(log_g, self.basis, a), a, b, scales)

    # closed-form CDF / inverse CDF of g (the density in the chosen basis)
    def _g_cdf(self, x: np.ndarray) -> np.ndarray:
        a, b, lam = self.min_diameter, self.max_diameter, self.rate
        x = np.clip(x, a, b)
        L = b - a
        if lam == 0.0:
            return (x - a) / L
        if lam > 0.0:
            return np.clip(fm.expm1(-lam * (x - a)) / fm.expm1_scalar(-lam * L), 0.0, 1.0)
        return np.clip(1.0 - fm.expm1(lam * (b - x)) / fm.expm1_scalar(lam * L), 0.0, 1.0)

    def _g_ppf(self, u: np.ndarray) -> np.ndarray:
        a, b, lam = self.min_diameter, self.max_diameter, self.rate
        L = b - a
        with np.errstate(divide="ignore"):  # log1p(-1) = -inf at u = 1 (resp. 0): clipped
            if lam == 0.0:
                x = a + u * L
            elif lam > 0.0:
                x = a - fm.log1p(u * fm.expm1_scalar(-lam * L)) / lam
            else:
                x = b - fm.log1p((1.0 - u) * fm.expm1_scalar(lam * L)) / lam
        return np.clip(x, a, b)

    def number_pdf(self, d: Any) -> np.ndarray | float:
        """Normalised number density :math:`f_N(d)` (1/m)."""
        return like_input(self._grid.pdf(d), d)

    def number_moment(self, k: int) -> float:
        if k == 1 and self.basis == "number":
            return self.mean_diameter
        return self._grid.moment(k)

    def parameters(self) -> dict[str, Any]:
        return {
            "mean_diameter_m": self.mean_diameter,
            "min_diameter_m": self.min_diameter,
            "max_diameter_m": self.max_diameter,
            "beta_m": json_float(self.beta),
            "rate_per_m": self.rate,
        }

    def __repr__(self) -> str:
        return (
            f"ExponentialPSD(mean_diameter={self.mean_diameter!r}, min_diameter="
            f"{self.min_diameter!r}, max_diameter={self.max_diameter!r}, "
            f"basis={self.basis!r})"
        )


# --------------------------------------------------------------------------------------------
# lognormal
# --------------------------------------------------------------------------------------------
class LognormalPSD(PoreSizeDistribution):
    r"""(Optionally truncated) lognormal pore size distribution.

    The density :math:`g` of the chosen basis is that of :math:`\ln d \sim
    \mathcal N(\mu, \sigma^2)`, :math:`\mu = \ln d_{50}`, restricted to
    :math:`[d_\mathrm{min}, d_\mathrm{max}]` and renormalised:

    .. math:: g(d) \propto \frac{1}{d\,\sigma\sqrt{2\pi}}
              \exp\!\left(-\frac{(\ln d - \mu)^2}{2\sigma^2}\right).

    ``median_diameter`` :math:`d_{50}` and ``sigma`` are those of the untruncated lognormal (the
    median of the truncated one differs when the truncation is asymmetric).  In the volume
    basis (:math:`g = f_V`) the number density is again a lognormal with the same
    :math:`\sigma` and truncation and :math:`\mu_N = \mu - 3\sigma^2` (Hatch--Choate), so
    everything stays closed-form:

    .. math:: E_N[D^k] = e^{k\mu_N + k^2\sigma^2/2}\,
              \frac{\Phi(z_b - k\sigma) - \Phi(z_a - k\sigma)}{\Phi(z_b) - \Phi(z_a)},\qquad
              z_{a,b} = \frac{\ln d_{\min,\max} - \mu_N}{\sigma}.

    Parameters
    ----------
    median_diameter : float
        :math:`d_{50} = e^\mu` (m), > 0.
    sigma : float
        Standard deviation of :math:`\ln d`, > 0.
    min_diameter, max_diameter : float or None
        Truncation (m); ``None`` (or ``min_diameter = 0``) means none: support (0, inf).
    basis : {"number", "volume"}

    Attributes
    ----------
    mu_number, mu_volume : float
        :math:`\mu` of :math:`\ln d` by number and by volume (:math:`\mu_V = \mu_N + 3\sigma^2`).
    """

    kind = "lognormal"

    def __init__(
        self,
        median_diameter: float,
        sigma: float,
        min_diameter: float | None = None,
        max_diameter: float | None = None,
        basis: str = "number",
    ):
        self.basis = check_basis(basis)
        self.median_diameter = check_positive("median_diameter", median_diameter)
        self.sigma = check_positive("sigma", sigma)
        self.min_diameter, self.max_diameter, lo, hi = check_bounds(min_diameter, max_diameter)
        self._d_min, self._d_max = lo, hi
        mu = fm.log_scalar(self.median_diameter)
        s2 = self.sigma**2
        self.mu_number = mu - 3.0 * s2 if self.basis == "volume" else mu
        self.mu_volume = self.mu_number + 3.0 * s2
        self._za = -math.inf if lo == 0.0 else (fm.log_scalar(lo) - self.mu_number) / self.sigma
        self._zb = math.inf if hi == math.inf else (fm.log_scalar(hi) - self.mu_number) / self.sigma
        self._logz = log_norm_interval(self._za, self._zb)
        if not math.isfinite(self._logz):
            raise PSDError("the truncation interval of the lognormal holds no mass (numerically)")

    def _cdf_log(self, d: Any, shift: float) -> np.ndarray:
        x = np.asarray(d, dtype=float)
        with np.errstate(divide="ignore"):
            z = (fm.log(np.maximum(x, 0.0)) - self.mu_number) / self.sigma - shift
        return truncnorm().cdf(z, self._za - shift, self._zb - shift)

    def number_pdf(self, d: Any) -> np.ndarray | float:
        """Normalised number density :math:`f_N(d)` (1/m)."""
        x = np.asarray(d, dtype=float)
        inside = (x > 0) & (x >= self._d_min) & (x <= self._d_max)
        xs = np.where(inside, x, 1.0)
        z = (fm.log(xs) - self.mu_number) / self.sigma
        p = fm.exp(-0.5 * z * z - self._logz) / (xs * self.sigma * math.sqrt(2.0 * math.pi))
        return like_input(np.where(inside, p, 0.0), d)

    def number_cdf(self, d: Any) -> np.ndarray | float:
        return like_input(self._cdf_log(d, 0.0), d)

    def volume_cdf(self, d: Any) -> np.ndarray | float:
        return like_input(self._cdf_log(d, 3.0 * self.sigma), d)

    def number_ppf(self, q: Any) -> np.ndarray | float:
        u = np.clip(np.asarray(q, dtype=float), 0.0, 1.0)
        z = truncnorm().ppf(u, self._za, self._zb)
        x = np.clip(fm.exp(self.mu_number + self.sigma * z), self._d_min, self._d_max)
        return like_input(x, q)

    def number_moment(self, k: int) -> float:
        s = self.sigma
        return fm.exp_scalar(
            k * self.mu_number
            + 0.5 * (k * s) ** 2
            + log_norm_interval(self._za - k * s, self._zb - k * s)
            - self._logz
        )

    def parameters(self) -> dict[str, Any]:
        return {
            "median_diameter_m": self.median_diameter,
            "sigma": self.sigma,
            "min_diameter_m": self.min_diameter,
            "max_diameter_m": self.max_diameter,
        }


# --------------------------------------------------------------------------------------------
# normal
# --------------------------------------------------------------------------------------------
class NormalPSD(GriddedPSD):
    r"""Normal pore size distribution, truncated to :math:`d > 0` (and optionally [min, max]).

    .. math:: g(d) \propto \exp\!\left(-\frac{(d - m)^2}{2 s^2}\right),\qquad
              \max(0, d_\mathrm{min}) \le d \le d_\mathrm{max},

    with :math:`g = f_N` (``basis="number"``) or :math:`g = f_V` (``basis="volume"``; then
    :math:`f_N \propto g(d)\,d^{-3}`).  ``mean_diameter`` :math:`m` and ``std_diameter``
    :math:`s` are the mean and standard deviation of the **untruncated** normal; the truncated
    distribution's mean and spread differ from them whenever the truncation cuts off mass
    (always somewhat, since :math:`d > 0`; negligibly when :math:`m \gg s`).  Use
    :meth:`mean_diameter_number` for the actual number mean.

    Parameters
    ----------
    mean_diameter, std_diameter : float
        :math:`m` and :math:`s` (m), both > 0.
    min_diameter, max_diameter : float or None
        Truncation (m); ``None``: 0 and inf.  The volume basis needs ``min_diameter > 0``.
    basis : {"number", "volume"}

    Notes
    -----
    Number basis: exact CDF and inverse-CDF sampling by :func:`scipy.stats.truncnorm`.  Volume
    basis: :math:`F_N` by Gauss--Legendre quadrature and sampling by Newton on it, with
    :math:`F_V` closed-form.  Moments by quadrature.  An unbounded upper tail is integrated to
    :math:`\max(d_\mathrm{min}, m) + 40 s`, beyond which the mass is below 1e-300.
    """

    kind = "normal"

    def __init__(
        self,
        mean_diameter: float,
        std_diameter: float,
        min_diameter: float | None = None,
        max_diameter: float | None = None,
        basis: str = "number",
    ):
        self.basis = check_basis(basis)
        self.mean_diameter = check_positive("mean_diameter", mean_diameter)
        self.std_diameter = check_positive("std_diameter", std_diameter)
        self.min_diameter, self.max_diameter, lo, hi = check_bounds(min_diameter, max_diameter)
        if self.basis == "volume" and lo <= 0.0:
            raise PSDError(
                "a normal size distribution with basis 'volume' needs min_diameter > 0"
                " (the number density ~ d**-3 is not integrable at 0)"
            )
        self._d_min, self._d_max = lo, hi
        m, s = self.mean_diameter, self.std_diameter
        self._za = (lo - m) / s
        self._zb = (hi - m) / s
        if not math.isfinite(log_norm_interval(self._za, self._zb)):
            raise PSDError("the truncation interval of the normal holds no mass (numerically)")
        b_eff = min(hi, max(lo, m) + TAIL_SIGMAS * s)

        def log_g(d):
            z = (d - m) / s
            return -0.5 * z * z

        self._grid = NumberGrid(
            basis_log_weight(log_g, self.basis, lo),
            lo,
            b_eff,
            [(m - TAIL_SIGMAS * s, m + TAIL_SIGMAS * s), (lo, lo + 10.0 * s)],
        )

    def _g_cdf(self, d: Any) -> np.ndarray:
        x = np.asarray(d, dtype=float)
        return truncnorm().cdf(
            x, self._za, self._zb, loc=self.mean_diameter, scale=self.std_diameter
        )

    def _g_ppf(self, u: np.ndarray) -> np.ndarray:
        return truncnorm().ppf(
            u, self._za, self._zb, loc=self.mean_diameter, scale=self.std_diameter
        )

    def number_pdf(self, d: Any) -> np.ndarray | float:
        """Normalised number density :math:`f_N(d)` (1/m)."""
        x = np.asarray(d, dtype=float)
        if self.basis == "number":
            r = truncnorm().pdf(
                x, self._za, self._zb, loc=self.mean_diameter, scale=self.std_diameter
            )
        else:
            r = self._grid.pdf(x)
        return like_input(r, d)

    def parameters(self) -> dict[str, Any]:
        return {
            "mean_diameter_m": self.mean_diameter,
            "std_diameter_m": self.std_diameter,
            "min_diameter_m": self.min_diameter,
            "max_diameter_m": self.max_diameter,
        }
