"""The base of the pore size distributions: :class:`PoreSizeDistribution` (sampling, moments,
summary), :class:`PSDError`, and the argument checks and small numerical helpers that the
distributions in :mod:`.continuous` and :mod:`.discrete` share."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import special

from optiporous import fixedmath as fm
from optiporous.errors import OptiporousError

#: The accepted values of ``basis``.
BASES = ("number", "volume")

EPS = np.finfo(float).eps
TAIL_SIGMAS = 40.0  # exp(-40**2/2) ~ 1e-348: a normal tail beyond this holds no mass


def truncnorm():
    """``scipy.stats.truncnorm``, imported when a (log)normal PSD first needs it: importing
    ``scipy.stats`` is slow (see benchmarks/README.md), and the other PSDs do not need it."""
    from scipy.stats import truncnorm

    return truncnorm


class PSDError(OptiporousError, ValueError):
    """Invalid parameters of a pore size distribution (user-facing, see :mod:`optiporous.errors`)."""


# --------------------------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------------------------
def check_number(name: str, value: Any) -> float:
    if isinstance(value, bool) or value is None:
        raise PSDError(f"{name} must be a number in metres, but got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise PSDError(f"{name} must be a number in metres, but got {value!r}") from None
    if not math.isfinite(x):
        raise PSDError(f"{name} must be finite, but got {value!r}")
    return x


def check_positive(name: str, value: Any) -> float:
    x = check_number(name, value)
    if x <= 0.0:
        raise PSDError(f"{name} must be > 0, but got {value!r}")
    return x


def check_bounds(min_diameter: Any, max_diameter: Any):
    """Validated optional truncation: (min or None, max or None, lo, hi) with 0 <= lo < hi."""
    mn = None if min_diameter is None else check_number("min_diameter", min_diameter)
    mx = None if max_diameter is None else check_positive("max_diameter", max_diameter)
    lo = 0.0 if mn is None else mn
    hi = math.inf if mx is None else mx
    if lo < 0.0:
        raise PSDError(f"min_diameter must be >= 0, but got {lo!r}")
    if not lo < hi:
        raise PSDError(f"min_diameter must be < max_diameter, but got {lo!r}, {hi!r}")
    return mn, mx, lo, hi


def check_basis(basis: Any) -> str:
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


def like_input(x: np.ndarray, like: Any) -> np.ndarray | float:
    """Return a float for scalar input, else an array of the input's shape."""
    return float(x) if np.ndim(like) == 0 else x


def json_float(x: float) -> float | None:
    """A JSON-safe float: ``None`` stands for an infinite (or undefined) value."""
    x = float(x)
    return x if math.isfinite(x) else None


def log_norm_interval(p: float, q: float) -> float:
    r""":math:`\ln(\Phi(q) - \Phi(p))` for :math:`p < q`, accurate in both tails."""
    if p + q > 0.0:  # upper tail: Phi(q) - Phi(p) = Phi(-p) - Phi(-q)
        p, q = -q, -p
    lq = float(special.log_ndtr(q))
    lp = float(special.log_ndtr(p))
    if lp == -math.inf:
        return lq
    return lq + fm.log1p_scalar(-fm.exp_scalar(lp - lq))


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
        out.update(
            {
                "d_min_m": json_float(self.d_min),
                "d_max_m": json_float(self.d_max),
                "number_mean_diameter_m": json_float(self.mean_diameter_number()),
                "number_median_diameter_m": json_float(self.number_ppf(0.5)),
                "volume_mean_diameter_m": json_float(self.mean_diameter_volume()),
                "sauter_mean_diameter_m": json_float(self.number_moment(3) / self.number_moment(2)),
                "mean_volume_number_m3": json_float(self.mean_volume_number()),
            }
        )
        return out

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.parameters().items())
        return f"{type(self).__name__}({args}, basis={self.basis!r})"
