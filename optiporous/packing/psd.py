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

:func:`psd_from_config` builds one from a configuration object (duck-typed), and
:func:`volume_per_diameter` reports the PSD of a finished set of spheres.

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

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.polynomial.legendre import leggauss
from scipy import optimize, special

from optiporous.errors import OptiporousError

__all__ = [
    "BASES",
    "ExponentialPSD",
    "LognormalPSD",
    "MonodispersePSD",
    "NormalPSD",
    "PSDError",
    "PoreSizeDistribution",
    "TablePSD",
    "psd_from_config",
    "volume_per_diameter",
]


def _truncnorm():
    """``scipy.stats.truncnorm``, imported when a (log)normal PSD first needs it: importing
    ``scipy.stats`` takes ~1.4 s, which every job and worker paid for the other PSDs too."""
    from scipy.stats import truncnorm

    return truncnorm


#: The accepted values of ``basis``.
BASES = ("number", "volume")

_EPS = np.finfo(float).eps
_TAIL_SIGMAS = 40.0  # exp(-40**2/2) ~ 1e-348: a normal tail beyond this holds no mass


class PSDError(OptiporousError, ValueError):
    """Invalid parameters of a pore size distribution (user-facing, see :mod:`optiporous.errors`)."""


# --------------------------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------------------------
def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or value is None:
        raise PSDError(f"{name} must be a number in metres, but got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise PSDError(f"{name} must be a number in metres, but got {value!r}") from None
    if not math.isfinite(x):
        raise PSDError(f"{name} must be finite, but got {value!r}")
    return x


def _positive(name: str, value: Any) -> float:
    x = _number(name, value)
    if x <= 0.0:
        raise PSDError(f"{name} must be > 0, but got {value!r}")
    return x


def _optional_bounds(min_diameter: Any, max_diameter: Any):
    """Validated optional truncation: (min or None, max or None, lo, hi) with 0 <= lo < hi."""
    mn = None if min_diameter is None else _number("min_diameter", min_diameter)
    mx = None if max_diameter is None else _positive("max_diameter", max_diameter)
    lo = 0.0 if mn is None else mn
    hi = math.inf if mx is None else mx
    if lo < 0.0:
        raise PSDError(f"min_diameter must be >= 0, but got {lo!r}")
    if not lo < hi:
        raise PSDError(f"min_diameter must be < max_diameter, but got {lo!r}, {hi!r}")
    return mn, mx, lo, hi


def _check_basis(basis: Any) -> str:
    if basis not in BASES:
        raise PSDError(f"basis must be one of {', '.join(BASES)}, but got {basis!r}")
    return str(basis)


def _check_n(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise PSDError(f"the number of samples must be an integer >= 0, but got {n!r}")
    return int(n)


def _uniforms(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uniforms in (0, 1): ``Generator.random`` with its (probability 2**-53) zero lifted."""
    u = rng.random(n)
    np.maximum(u, 2.0**-54, out=u)
    return u


def _out(x: np.ndarray, like: Any) -> np.ndarray | float:
    """Return a float for scalar input, else an array of the input's shape."""
    return float(x) if np.ndim(like) == 0 else x


def _json_float(x: float) -> float | None:
    """A JSON-safe float: ``None`` stands for an infinite (or undefined) value."""
    x = float(x)
    return x if math.isfinite(x) else None


def _log_norm_interval(p: float, q: float) -> float:
    r""":math:`\ln(\Phi(q) - \Phi(p))` for :math:`p < q`, accurate in both tails."""
    if p + q > 0.0:  # upper tail: Phi(q) - Phi(p) = Phi(-p) - Phi(-q)
        p, q = -q, -p
    lq = float(special.log_ndtr(q))
    lp = float(special.log_ndtr(p))
    if lp == -math.inf:
        return lq
    return lq + math.log1p(-math.exp(lp - lq))


# --------------------------------------------------------------------------------------------
# adaptive quadrature grid for a number density given by its logarithm
# --------------------------------------------------------------------------------------------
class _NumberGrid:
    r"""CDF, partial moments and inverse CDF of an unnormalised density :math:`w(d)` on [a, b].

    The cells are the union of a linear grid on [a, b], a logarithmic grid (when a > 0) and a
    linear grid over each ``(lo, hi)`` of ``scales`` (where the density varies fastest); each
    cell is integrated by ``order``-point Gauss--Legendre.  ``logw`` must be vectorised and
    finite on [a, b] (apart from an integrable log singularity at d = 0, where it is never
    evaluated).
    """

    def __init__(self, logw, a: float, b: float, scales: Sequence[tuple[float, float]] = (),
                 n: int = 1024, order: int = 8):
        self._logw = logw
        self.a, self.b = float(a), float(b)
        sets = [np.linspace(a, b, n + 1)]
        if a > 0.0:
            sets.append(np.geomspace(a, b, n + 1))
        for lo, hi in scales:
            lo, hi = max(a, lo), min(b, hi)
            if hi > lo:
                sets.append(np.linspace(lo, hi, n + 1))
        edges = np.unique(np.concatenate(sets))
        edges = edges[(edges >= a) & (edges <= b)]
        keep = np.concatenate([[True], np.diff(edges) > 1e-13 * (b - a)])
        edges = edges[keep]
        edges[0], edges[-1] = a, b
        self.edges = edges
        self._x, self._wt = leggauss(order)
        half = 0.5 * np.diff(edges)
        mid = 0.5 * (edges[:-1] + edges[1:])
        nodes = mid[:, None] + half[:, None] * self._x
        lw = logw(nodes)
        self._shift = float(np.max(lw))
        self._nodes = nodes
        self._qw = half[:, None] * self._wt * np.exp(lw - self._shift)  # weight * w(node)
        self._cums: dict[int, np.ndarray] = {}
        self.total = float(self._cum(0)[-1])
        if not (self.total > 0.0 and math.isfinite(self.total)):
            raise PSDError("the size distribution has no mass on its support (numerically)")

    def w(self, d: np.ndarray) -> np.ndarray:
        return np.exp(self._logw(d) - self._shift)

    def _cum(self, k: int) -> np.ndarray:
        c = self._cums.get(k)
        if c is None:
            f = self._qw * self._nodes**k if k else self._qw
            c = np.concatenate([[0.0], np.cumsum(f.sum(axis=1))])
            self._cums[k] = c
        return c

    def _gl(self, lo: np.ndarray, hi: np.ndarray, k: int = 0) -> np.ndarray:
        r""":math:`\int_{lo}^{hi} w(t)\, t^k\, dt` (lo, hi inside one cell)."""
        half = 0.5 * (hi - lo)
        t = (0.5 * (hi + lo))[..., None] + half[..., None] * self._x
        f = self.w(t)
        if k:
            f = f * t**k
        return half * (f @ self._wt)

    def moment(self, k: int) -> float:
        r""":math:`\int w\, d^k / \int w`."""
        return float(self._cum(k)[-1] / self.total)

    def partial(self, x: Any, k: int = 0) -> np.ndarray:
        r""":math:`\int_a^x w\, t^k\, dt / \int_a^b w\, t^k\, dt` (the CDF for k = 0)."""
        x = np.clip(np.asarray(x, dtype=float), self.a, self.b)
        idx = np.clip(np.searchsorted(self.edges, x, side="right") - 1, 0, len(self.edges) - 2)
        c = self._cum(k)
        return np.clip((c[idx] + self._gl(self.edges[idx], x, k)) / c[-1], 0.0, 1.0)

    def pdf(self, x: Any) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        inside = (x >= self.a) & (x <= self.b)
        xc = np.clip(x, self.a, self.b)
        return np.where(inside, self.w(xc) / self.total, 0.0)

    def ppf(self, u: Any) -> np.ndarray:
        """Inverse CDF: cell by bisection of the cumulative masses, then safeguarded Newton."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        cum = self._cum(0)
        ncell = len(self.edges) - 1
        t = u * self.total
        k = np.clip(np.searchsorted(cum, t, side="right") - 1, 0, ncell - 1)
        lo, hi = self.edges[k], self.edges[k + 1]
        target = t - cum[k]
        mass = cum[k + 1] - cum[k]
        frac = np.divide(target, mass, out=np.zeros_like(target), where=mass > 0)
        x = lo + (hi - lo) * np.clip(frac, 0.0, 1.0)
        blo, bhi = lo.copy(), hi.copy()
        for _ in range(100):
            g = self._gl(lo, x) - target
            bhi = np.where(g > 0, x, bhi)
            blo = np.where(g <= 0, x, blo)
            f = self.w(x)
            with np.errstate(divide="ignore", invalid="ignore"):
                xn = x - g / f
            bad = ~np.isfinite(xn) | (xn < blo) | (xn > bhi)
            xn = np.where(bad, 0.5 * (blo + bhi), xn)
            done = np.abs(xn - x) <= 4.0 * _EPS * np.abs(x) + 1e-300
            x = xn
            if done.all():
                break
        x = np.where(u <= 0.0, self.a, x)  # F^{-1}(0) = a even where the density underflows
        return np.clip(x, self.a, self.b)


# --------------------------------------------------------------------------------------------
# base class
# --------------------------------------------------------------------------------------------
class PoreSizeDistribution:
    r"""Base class of the pore size distributions (diameters in metres).

    Attributes
    ----------
    kind : str
        ``"exponential"``, ``"lognormal"``, ``"normal"``, ``"monodisperse"`` or ``"table"``.
    basis : str
        ``"number"`` or ``"volume"``: what the defining density is (see the module docstring).

    Notes
    -----
    All distributions share:

    * :meth:`sample` -- i.i.d. diameters by number;
    * :meth:`number_cdf` :math:`F_N(d) = P_N(D \le d)`, :meth:`number_ppf` its inverse, and
      :meth:`volume_cdf` :math:`F_V(d) = E_N[D^3 \mathbf 1_{D \le d}] / E_N[D^3]`, the fraction
      of the pore volume in pores no larger than :math:`d`;
    * :meth:`number_moment` :math:`E_N[D^k]`, :meth:`mean_diameter_number` :math:`E_N[D]`,
      :meth:`mean_volume_number` :math:`E_N[\pi D^3/6]`, :meth:`mean_diameter_volume`
      :math:`E_N[D^4]/E_N[D^3]` (volume-weighted mean diameter);
    * :attr:`d_min`, :attr:`d_max` -- the support;
    * :meth:`describe` -- a JSON-serialisable summary.
    """

    kind: str = ""
    basis: str = "number"

    # -- to be provided by subclasses --------------------------------------------------------
    @property
    def d_min(self) -> float:
        """Smallest diameter of the support (m)."""
        return self._d_min

    @property
    def d_max(self) -> float:
        """Largest diameter of the support (m); ``inf`` for an unbounded support."""
        return self._d_max

    def number_cdf(self, d: Any) -> np.ndarray | float:
        """Number CDF :math:`F_N(d)`, vectorised over ``d`` (metres)."""
        raise NotImplementedError

    def number_ppf(self, q: Any) -> np.ndarray | float:
        """Inverse of :meth:`number_cdf` (the number quantile), vectorised over ``q``."""
        raise NotImplementedError

    def volume_cdf(self, d: Any) -> np.ndarray | float:
        """Volume CDF :math:`F_V(d)`: pore-volume fraction in pores of diameter :math:`\\le d`."""
        raise NotImplementedError

    def number_moment(self, k: int) -> float:
        """Raw number moment :math:`E_N[D^k]` (m**k)."""
        raise NotImplementedError

    def parameters(self) -> dict[str, Any]:
        """The defining parameters (lengths in metres, keys ending in ``_m``)."""
        raise NotImplementedError

    # -- shared ------------------------------------------------------------------------------
    def sample(self, n: int, rng: int | np.random.Generator | None) -> np.ndarray:
        """Draw ``n`` diameters (m) i.i.d. by number.

        Parameters
        ----------
        n : int
            Number of pores (>= 0).
        rng : int, numpy.random.Generator or None
            Seed or generator, normalised by :func:`numpy.random.default_rng` (a Generator is
            used, and advanced, in place).

        Returns
        -------
        numpy.ndarray
            Shape ``(n,)``, float64, every value in ``[d_min, d_max]``.

        Notes
        -----
        Inverse-CDF sampling: :math:`d_i = F_N^{-1}(u_i)` with :math:`u_i \\sim U(0, 1)`, so a
        given seed gives the same diameters on every platform.
        """
        n = _check_n(n)
        gen = np.random.default_rng(rng)
        return np.asarray(self.number_ppf(_uniforms(gen, n)), dtype=float).reshape(n)

    def mean_diameter_number(self) -> float:
        """Number-mean diameter :math:`E_N[D]` (m)."""
        return self.number_moment(1)

    def mean_volume_number(self) -> float:
        r"""Mean pore volume per pore :math:`E_N[\pi D^3 / 6]` (m³).

        The number of spheres that fill a box of volume :math:`V` at packing fraction
        :math:`\phi` is :math:`\phi V / E_N[\pi D^3/6]`.
        """
        return math.pi / 6.0 * self.number_moment(3)

    def mean_diameter_volume(self) -> float:
        r"""Volume-weighted mean diameter :math:`E_N[D^4] / E_N[D^3] = \int d\, f_V(d)\, dd` (m)."""
        return self.number_moment(4) / self.number_moment(3)

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable summary: kind, basis, parameters (m) and derived numbers.

        Infinite values (an unbounded ``d_max``, an infinite exponential ``beta``) are ``None``.
        Derived keys: ``d_min_m``, ``d_max_m``, ``number_mean_diameter_m``,
        ``number_median_diameter_m``, ``volume_mean_diameter_m``, ``sauter_mean_diameter_m``
        (:math:`E_N[D^3]/E_N[D^2]`) and ``mean_volume_number_m3``.
        """
        out: dict[str, Any] = {"kind": self.kind, "basis": self.basis}
        out.update(self.parameters())
        out.update({
            "d_min_m": _json_float(self.d_min),
            "d_max_m": _json_float(self.d_max),
            "number_mean_diameter_m": _json_float(self.mean_diameter_number()),
            "number_median_diameter_m": _json_float(self.number_ppf(0.5)),
            "volume_mean_diameter_m": _json_float(self.mean_diameter_volume()),
            "sauter_mean_diameter_m": _json_float(self.number_moment(3) / self.number_moment(2)),
            "mean_volume_number_m3": _json_float(self.mean_volume_number()),
        })
        return out

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.parameters().items())
        return f"{type(self).__name__}({args}, basis={self.basis!r})"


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
    return 1.0 / x - 1.0 / math.expm1(x)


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
    x = optimize.brentq(lambda t: _exp_mean_fraction(t) - r, lo, hi,
                        xtol=1e-15, rtol=4.0 * _EPS, maxiter=1000)
    return x / L


class ExponentialPSD(PoreSizeDistribution):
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

    def __init__(self, mean_diameter: float, min_diameter: float, max_diameter: float,
                 basis: str = "number"):
        self.basis = _check_basis(basis)
        self.mean_diameter = _positive("mean_diameter", mean_diameter)
        self.min_diameter = _number("min_diameter", min_diameter)
        self.max_diameter = _positive("max_diameter", max_diameter)
        a, m, b = self.min_diameter, self.mean_diameter, self.max_diameter
        if a < 0.0:
            raise PSDError(f"min_diameter must be >= 0, but got {a!r}")
        if not a < m < b:
            raise PSDError("an exponential size distribution needs min_diameter < mean_diameter"
                           f" < max_diameter, but got {a!r}, {m!r}, {b!r}")
        if self.basis == "volume" and a <= 0.0:
            raise PSDError("an exponential size distribution with basis 'volume' needs"
                           " min_diameter > 0 (the number density ~ d**-3 is not integrable at 0)")
        self._d_min, self._d_max = a, b
        self.rate = float(_fit_exponential_rate(m, a, b))
        self.beta = math.inf if self.rate == 0.0 else 1.0 / self.rate
        lam = self.rate
        anchor = a if lam >= 0.0 else b  # keeps -lam*(d - anchor) small where the mass is
        vol = self.basis == "volume"
        scale_a = a if a > 0 else 1.0

        def logw(d):
            out = -lam * (d - anchor)
            if vol:
                out = out - 3.0 * np.log(d / scale_a)
            return out

        scales = []
        if lam > 0:
            scales.append((a, a + _TAIL_SIGMAS / lam))
        elif lam < 0:
            scales.append((b + _TAIL_SIGMAS / lam, b))
        self._grid = _NumberGrid(logw, a, b, scales)

    # closed-form CDF / inverse CDF of g (the density in the chosen basis)
    def _g_cdf(self, x: np.ndarray) -> np.ndarray:
        a, b, lam = self.min_diameter, self.max_diameter, self.rate
        x = np.clip(x, a, b)
        L = b - a
        if lam == 0.0:
            return (x - a) / L
        if lam > 0.0:
            return np.clip(np.expm1(-lam * (x - a)) / math.expm1(-lam * L), 0.0, 1.0)
        return np.clip(1.0 - np.expm1(lam * (b - x)) / math.expm1(lam * L), 0.0, 1.0)

    def _g_ppf(self, u: np.ndarray) -> np.ndarray:
        a, b, lam = self.min_diameter, self.max_diameter, self.rate
        L = b - a
        with np.errstate(divide="ignore"):  # log1p(-1) = -inf at u = 1 (resp. 0): clipped
            if lam == 0.0:
                x = a + u * L
            elif lam > 0.0:
                x = a - np.log1p(u * math.expm1(-lam * L)) / lam
            else:
                x = b - np.log1p((1.0 - u) * math.expm1(lam * L)) / lam
        return np.clip(x, a, b)

    def number_pdf(self, d: Any) -> np.ndarray | float:
        """Normalised number density :math:`f_N(d)` (1/m)."""
        return _out(self._grid.pdf(d), d)

    def number_cdf(self, d: Any) -> np.ndarray | float:
        x = np.asarray(d, dtype=float)
        r = self._g_cdf(x) if self.basis == "number" else self._grid.partial(x, 0)
        return _out(r, d)

    def number_ppf(self, q: Any) -> np.ndarray | float:
        u = np.clip(np.asarray(q, dtype=float), 0.0, 1.0)
        r = self._g_ppf(u) if self.basis == "number" else self._grid.ppf(u)
        return _out(r, q)

    def volume_cdf(self, d: Any) -> np.ndarray | float:
        x = np.asarray(d, dtype=float)
        r = self._g_cdf(x) if self.basis == "volume" else self._grid.partial(x, 3)
        return _out(r, d)

    def number_moment(self, k: int) -> float:
        if k == 1 and self.basis == "number":
            return self.mean_diameter
        return self._grid.moment(k)

    def parameters(self) -> dict[str, Any]:
        return {"mean_diameter_m": self.mean_diameter, "min_diameter_m": self.min_diameter,
                "max_diameter_m": self.max_diameter, "beta_m": _json_float(self.beta),
                "rate_per_m": self.rate}

    def __repr__(self) -> str:
        return (f"ExponentialPSD(mean_diameter={self.mean_diameter!r}, min_diameter="
                f"{self.min_diameter!r}, max_diameter={self.max_diameter!r}, "
                f"basis={self.basis!r})")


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

    def __init__(self, median_diameter: float, sigma: float, min_diameter: float | None = None,
                 max_diameter: float | None = None, basis: str = "number"):
        self.basis = _check_basis(basis)
        self.median_diameter = _positive("median_diameter", median_diameter)
        self.sigma = _positive("sigma", sigma)
        self.min_diameter, self.max_diameter, lo, hi = _optional_bounds(min_diameter,
                                                                          max_diameter)
        self._d_min, self._d_max = lo, hi
        mu = math.log(self.median_diameter)
        s2 = self.sigma**2
        self.mu_number = mu - 3.0 * s2 if self.basis == "volume" else mu
        self.mu_volume = self.mu_number + 3.0 * s2
        self._za = -math.inf if lo == 0.0 else (math.log(lo) - self.mu_number) / self.sigma
        self._zb = math.inf if hi == math.inf else (math.log(hi) - self.mu_number) / self.sigma
        self._logz = _log_norm_interval(self._za, self._zb)
        if not math.isfinite(self._logz):
            raise PSDError("the truncation interval of the lognormal holds no mass (numerically)")

    def _cdf_log(self, d: Any, shift: float) -> np.ndarray:
        x = np.asarray(d, dtype=float)
        with np.errstate(divide="ignore"):
            z = (np.log(np.maximum(x, 0.0)) - self.mu_number) / self.sigma - shift
        return _truncnorm().cdf(z, self._za - shift, self._zb - shift)

    def number_pdf(self, d: Any) -> np.ndarray | float:
        """Normalised number density :math:`f_N(d)` (1/m)."""
        x = np.asarray(d, dtype=float)
        inside = (x > 0) & (x >= self._d_min) & (x <= self._d_max)
        xs = np.where(inside, x, 1.0)
        z = (np.log(xs) - self.mu_number) / self.sigma
        p = np.exp(-0.5 * z * z - self._logz) / (xs * self.sigma * math.sqrt(2.0 * math.pi))
        return _out(np.where(inside, p, 0.0), d)

    def number_cdf(self, d: Any) -> np.ndarray | float:
        return _out(self._cdf_log(d, 0.0), d)

    def volume_cdf(self, d: Any) -> np.ndarray | float:
        return _out(self._cdf_log(d, 3.0 * self.sigma), d)

    def number_ppf(self, q: Any) -> np.ndarray | float:
        u = np.clip(np.asarray(q, dtype=float), 0.0, 1.0)
        z = _truncnorm().ppf(u, self._za, self._zb)
        x = np.clip(np.exp(self.mu_number + self.sigma * z), self._d_min, self._d_max)
        return _out(x, q)

    def number_moment(self, k: int) -> float:
        s = self.sigma
        return math.exp(k * self.mu_number + 0.5 * (k * s) ** 2
                        + _log_norm_interval(self._za - k * s, self._zb - k * s) - self._logz)

    def parameters(self) -> dict[str, Any]:
        return {"median_diameter_m": self.median_diameter, "sigma": self.sigma,
                "min_diameter_m": self.min_diameter, "max_diameter_m": self.max_diameter}


# --------------------------------------------------------------------------------------------
# normal
# --------------------------------------------------------------------------------------------
class NormalPSD(PoreSizeDistribution):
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

    def __init__(self, mean_diameter: float, std_diameter: float,
                 min_diameter: float | None = None, max_diameter: float | None = None,
                 basis: str = "number"):
        self.basis = _check_basis(basis)
        self.mean_diameter = _positive("mean_diameter", mean_diameter)
        self.std_diameter = _positive("std_diameter", std_diameter)
        self.min_diameter, self.max_diameter, lo, hi = _optional_bounds(min_diameter,
                                                                          max_diameter)
        if self.basis == "volume" and lo <= 0.0:
            raise PSDError("a normal size distribution with basis 'volume' needs min_diameter > 0"
                           " (the number density ~ d**-3 is not integrable at 0)")
        self._d_min, self._d_max = lo, hi
        m, s = self.mean_diameter, self.std_diameter
        self._za = (lo - m) / s
        self._zb = (hi - m) / s
        if not math.isfinite(_log_norm_interval(self._za, self._zb)):
            raise PSDError("the truncation interval of the normal holds no mass (numerically)")
        b_eff = min(hi, max(lo, m) + _TAIL_SIGMAS * s)
        vol = self.basis == "volume"
        scale_a = lo if lo > 0 else 1.0

        def logw(d):
            z = (d - m) / s
            out = -0.5 * z * z
            if vol:
                out = out - 3.0 * np.log(d / scale_a)
            return out

        self._grid = _NumberGrid(logw, lo, b_eff, [(m - _TAIL_SIGMAS * s, m + _TAIL_SIGMAS * s),
                                                    (lo, lo + 10.0 * s)])

    def _g_cdf(self, d: Any) -> np.ndarray:
        x = np.asarray(d, dtype=float)
        return _truncnorm().cdf(x, self._za, self._zb, loc=self.mean_diameter,
                                   scale=self.std_diameter)

    def number_pdf(self, d: Any) -> np.ndarray | float:
        """Normalised number density :math:`f_N(d)` (1/m)."""
        x = np.asarray(d, dtype=float)
        if self.basis == "number":
            r = _truncnorm().pdf(x, self._za, self._zb, loc=self.mean_diameter,
                                    scale=self.std_diameter)
        else:
            r = self._grid.pdf(x)
        return _out(r, d)

    def number_cdf(self, d: Any) -> np.ndarray | float:
        r = self._g_cdf(d) if self.basis == "number" else self._grid.partial(d, 0)
        return _out(np.asarray(r, dtype=float), d)

    def number_ppf(self, q: Any) -> np.ndarray | float:
        u = np.clip(np.asarray(q, dtype=float), 0.0, 1.0)
        if self.basis == "number":
            r = _truncnorm().ppf(u, self._za, self._zb, loc=self.mean_diameter,
                                    scale=self.std_diameter)
        else:
            r = self._grid.ppf(u)
        return _out(np.clip(r, self._d_min, self._d_max), q)

    def volume_cdf(self, d: Any) -> np.ndarray | float:
        r = self._g_cdf(d) if self.basis == "volume" else self._grid.partial(d, 3)
        return _out(np.asarray(r, dtype=float), d)

    def number_moment(self, k: int) -> float:
        return self._grid.moment(k)

    def parameters(self) -> dict[str, Any]:
        return {"mean_diameter_m": self.mean_diameter, "std_diameter_m": self.std_diameter,
                "min_diameter_m": self.min_diameter, "max_diameter_m": self.max_diameter}


# --------------------------------------------------------------------------------------------
# monodisperse and table
# --------------------------------------------------------------------------------------------
class MonodispersePSD(PoreSizeDistribution):
    r"""All pores have the same diameter :math:`d_0`: :math:`f_N = f_V = \delta(d - d_0)`.

    The basis is irrelevant (reported as ``"number"``); :meth:`sample` returns ``n`` copies of
    :math:`d_0` (the generator is not advanced).

    Parameters
    ----------
    diameter : float
        :math:`d_0` (m), > 0.
    """

    kind = "monodisperse"
    basis = "number"

    def __init__(self, diameter: float):
        self.diameter = _positive("diameter", diameter)
        self._d_min = self._d_max = self.diameter

    def number_cdf(self, d: Any) -> np.ndarray | float:
        return _out((np.asarray(d, dtype=float) >= self.diameter).astype(float), d)

    volume_cdf = number_cdf

    def number_ppf(self, q: Any) -> np.ndarray | float:
        return _out(np.full(np.shape(q), self.diameter), q)

    def number_moment(self, k: int) -> float:
        return self.diameter**k

    def parameters(self) -> dict[str, Any]:
        return {"diameter_m": self.diameter}

    def __repr__(self) -> str:
        return f"MonodispersePSD(diameter={self.diameter!r})"


class TablePSD(PoreSizeDistribution):
    r"""Tabulated PSD: discrete diameters :math:`d_k` with **volume** fractions :math:`v_k`.

    This is how a CT scan reports a PSD (pore volume per diameter class).  The number
    probabilities used for drawing are

    .. math:: p_k = \frac{v_k\, d_k^{-3}}{\sum_j v_j\, d_j^{-3}},

    so that the expected pore-volume fraction of class :math:`k` in a sample is :math:`v_k`.
    Only the listed diameters are drawn.

    Parameters
    ----------
    diameters : sequence of float
        Distinct diameters (m), > 0, any order (stored sorted ascending).
    volume_fractions : sequence of float
        :math:`v_k \ge 0`, same length, positive sum; renormalised to sum 1.

    Attributes
    ----------
    diameters, volume_fractions, number_fractions : numpy.ndarray
        Sorted by diameter; the latter two sum to 1.
    """

    kind = "table"
    basis = "volume"

    def __init__(self, diameters: Sequence[float], volume_fractions: Sequence[float]):
        try:
            d = np.array(diameters, dtype=float).ravel()
            v = np.array(volume_fractions, dtype=float).ravel()
        except (TypeError, ValueError):
            raise PSDError("table diameters and volume_fractions must be lists of numbers, "
                           f"but got {diameters!r}, {volume_fractions!r}") from None
        if d.size == 0 or d.size != v.size:
            raise PSDError("table diameters and volume_fractions must be non-empty lists of the"
                           f" same length, but got lengths {d.size} and {v.size}")
        if not (np.all(np.isfinite(d)) and np.all(d > 0)):
            raise PSDError(f"table diameters must be finite and > 0, but got {d.tolist()!r}")
        if not (np.all(np.isfinite(v)) and np.all(v >= 0) and v.sum() > 0):
            raise PSDError("table volume_fractions must be finite, >= 0 and not all 0, but got "
                           f"{v.tolist()!r}")
        order = np.argsort(d, kind="stable")
        d, v = d[order], v[order]
        if np.any(np.diff(d) == 0):
            raise PSDError(f"table diameters must be distinct, but got {d.tolist()!r}")
        self.diameters = d
        self.volume_fractions = v / v.sum()
        p = self.volume_fractions / (d / d[-1]) ** 3
        self.number_fractions = p / p.sum()
        self._cum_n = np.cumsum(self.number_fractions)
        self._cum_n[-1] = 1.0
        self._cum_v = np.cumsum(self.volume_fractions)
        self._cum_v[-1] = 1.0
        present = d[self.volume_fractions > 0]
        self._d_min, self._d_max = float(present[0]), float(present[-1])

    def _step(self, cum: np.ndarray, d: Any) -> np.ndarray | float:
        idx = np.searchsorted(self.diameters, np.asarray(d, dtype=float), side="right")
        return _out(np.concatenate([[0.0], cum])[idx], d)

    def number_cdf(self, d: Any) -> np.ndarray | float:
        return self._step(self._cum_n, d)

    def volume_cdf(self, d: Any) -> np.ndarray | float:
        return self._step(self._cum_v, d)

    def number_ppf(self, q: Any) -> np.ndarray | float:
        u = np.asarray(q, dtype=float)
        idx = np.clip(np.searchsorted(self._cum_n, u, side="right"), 0, len(self.diameters) - 1)
        return _out(self.diameters[idx], q)

    def number_moment(self, k: int) -> float:
        return float(np.sum(self.number_fractions * self.diameters**k))

    def parameters(self) -> dict[str, Any]:
        return {"diameters_m": self.diameters.tolist(),
                "volume_fractions": self.volume_fractions.tolist(),
                "number_fractions": self.number_fractions.tolist()}

    def __repr__(self) -> str:
        return (f"TablePSD(diameters={tuple(self.diameters.tolist())!r}, "
                f"volume_fractions={tuple(self.volume_fractions.tolist())!r})")


# --------------------------------------------------------------------------------------------
# factory
# --------------------------------------------------------------------------------------------
_MISSING = object()


def _kind_of(cfg: Any, get) -> str:
    kind = get("kind", None)
    if kind is not None:
        kind = getattr(kind, "value", kind)  # an Enum
        return str(kind).strip().lower()
    name = type(cfg).__name__.lower()
    for key, kind in (("lognormal", "lognormal"), ("exponential", "exponential"),
                      ("mono", "monodisperse"), ("table", "table"), ("tabul", "table"),
                      ("normal", "normal")):
        if key in name:
            return kind
    raise PSDError(f"cannot tell the kind of size distribution from {cfg!r} (no 'kind' and an "
                   "unrecognised type name)")


def psd_from_config(cfg: Any) -> PoreSizeDistribution:
    """Build a PSD from a configuration object (duck-typed).

    Parameters
    ----------
    cfg : object or Mapping or PoreSizeDistribution
        Anything with the attributes (or, for a mapping, keys) of one size distribution, in
        metres: ``kind`` (optional when the type name contains ``Exponential``, ``Lognormal``,
        ``Normal``, ``Mono(disperse)`` or ``Table``) and

        * exponential: ``mean_diameter, min_diameter, max_diameter[, basis]``;
        * lognormal: ``median_diameter, sigma[, min_diameter, max_diameter, basis]``;
        * normal: ``mean_diameter, std_diameter[, min_diameter, max_diameter, basis]``;
        * monodisperse: ``diameter``;
        * table: ``diameters, volume_fractions``.

        A missing (or ``None``) ``basis`` means ``"number"``; a missing min/max means none.
        A PoreSizeDistribution is returned as is.

    Returns
    -------
    PoreSizeDistribution

    Raises
    ------
    PSDError
        Unknown kind, a missing required field, or invalid values.
    """
    if isinstance(cfg, PoreSizeDistribution):
        return cfg
    if isinstance(cfg, Mapping):
        def get(key, default=_MISSING):
            return cfg.get(key, default)
    else:
        def get(key, default=_MISSING):
            return getattr(cfg, key, default)

    kind = _kind_of(cfg, get)

    def req(key):
        v = get(key)
        if v is _MISSING or v is None:
            raise PSDError(f"size_distribution of kind {kind!r} needs {key!r}")
        return v

    def opt(key):
        v = get(key, None)
        return None if v is _MISSING else v

    def basis():
        b = opt("basis")
        b = getattr(b, "value", b)
        return "number" if b is None else str(b).strip().lower()

    if kind == "exponential":
        return ExponentialPSD(req("mean_diameter"), req("min_diameter"), req("max_diameter"),
                              basis())
    if kind == "lognormal":
        return LognormalPSD(req("median_diameter"), req("sigma"), opt("min_diameter"),
                            opt("max_diameter"), basis())
    if kind == "normal":
        return NormalPSD(req("mean_diameter"), req("std_diameter"), opt("min_diameter"),
                         opt("max_diameter"), basis())
    if kind == "monodisperse":
        return MonodispersePSD(req("diameter"))
    if kind == "table":
        return TablePSD(req("diameters"), req("volume_fractions"))
    raise PSDError("size_distribution kind must be one of exponential, lognormal, normal, "
                   f"monodisperse, table, but got {kind!r}")


# --------------------------------------------------------------------------------------------
# PSD of a set of spheres
# --------------------------------------------------------------------------------------------
_MONO_HALF_WIDTH = 0.005  # relative half-width of the single bin of equal diameters


def volume_per_diameter(diameters: Any, bins: int | Sequence[float] | None = None
                        ) -> dict[str, Any]:
    r"""Pore volume per diameter of a set of spheres (the paper's PSD figure).

    Each sphere contributes its volume :math:`\pi d_i^3/6` to the bin holding :math:`d_i`:

    .. math:: \Delta V_j = \frac{\sum_{i \in j} d_i^3}{\sum_i d_i^3},\qquad
              \rho_j = \frac{\Delta V_j}{e_{j+1} - e_j}.

    Parameters
    ----------
    diameters : array_like
        Sphere diameters (m), finite and > 0.
    bins : None, int or sequence of float
        ``None``: 20 logarithmic bins from the smallest to the largest diameter; an int: that
        many logarithmic bins; a sequence: the bin edges (m, strictly increasing; spheres
        outside them are not binned, see ``volume_fraction_outside``).  With all diameters equal
        and no explicit edges there is one bin, :math:`d(1 \pm 0.005)`.

    Returns
    -------
    dict
        JSON-serialisable: ``bin_edges_m`` (nb + 1), ``bin_centres_m`` (geometric), and per bin
        ``volume_fraction`` (:math:`\Delta V_j`; sums to 1 when every sphere is binned),
        ``volume_density_per_m`` (:math:`\rho_j`, 1/m), ``count``; plus ``n``,
        ``total_volume_m3``, ``volume_fraction_outside``, ``d10_m``, ``d50_m``, ``d90_m``
        (volume quantiles: the smallest diameter :math:`d_i` such that spheres no larger than
        :math:`d_i` hold at least 10 / 50 / 90 % of the volume), ``number_mean_diameter_m``
        and ``volume_mean_diameter_m`` (:math:`\sum d^4 / \sum d^3`).
    """
    d = np.asarray(diameters, dtype=float).ravel()
    if d.size == 0:
        raise PSDError("volume_per_diameter needs at least one diameter")
    if not (np.all(np.isfinite(d)) and np.all(d > 0)):
        raise PSDError("diameters must be finite and > 0")
    dmin, dmax = float(d.min()), float(d.max())
    if bins is None or (isinstance(bins, (int, np.integer)) and not isinstance(bins, bool)):
        nb = 20 if bins is None else int(bins)
        if nb < 1:
            raise PSDError(f"bins must be >= 1, but got {bins!r}")
        if dmin == dmax:
            edges = np.array([dmin * (1 - _MONO_HALF_WIDTH), dmin * (1 + _MONO_HALF_WIDTH)])
        else:
            edges = np.geomspace(dmin, dmax, nb + 1)
            edges[0], edges[-1] = dmin, dmax
    else:
        edges = np.asarray(bins, dtype=float).ravel()
        if edges.size < 2 or not np.all(np.isfinite(edges)) or np.any(np.diff(edges) <= 0):
            raise PSDError("bin edges must be at least two finite, strictly increasing values")
    scale = dmax
    w = (d / scale) ** 3
    wsum = float(w.sum())
    counts, _ = np.histogram(d, edges)
    wh, _ = np.histogram(d, edges, weights=w)
    frac = wh / wsum
    density = frac / np.diff(edges)
    order = np.argsort(d, kind="stable")
    ds = d[order]
    cv = np.cumsum(w[order])
    cv /= cv[-1]

    def vq(q):
        return float(ds[min(int(np.searchsorted(cv, q - 1e-12, side="left")), ds.size - 1)])

    with np.errstate(invalid="ignore", divide="ignore"):
        centres = np.sqrt(edges[:-1] * edges[1:])
    return {
        "bin_edges_m": edges.tolist(),
        "bin_centres_m": [float(c) if np.isfinite(c) else None for c in centres],
        "volume_fraction": frac.tolist(),
        "volume_density_per_m": density.tolist(),
        "count": [int(c) for c in counts],
        "n": int(d.size),
        "total_volume_m3": float(math.pi / 6.0 * wsum * scale**3),
        "volume_fraction_outside": float(max(0.0, 1.0 - frac.sum())),
        "d10_m": vq(0.1),
        "d50_m": vq(0.5),
        "d90_m": vq(0.9),
        "number_mean_diameter_m": float(d.mean()),
        "volume_mean_diameter_m": float(np.sum(w * d) / wsum),
    }
