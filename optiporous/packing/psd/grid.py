"""Quadrature of a number density: :class:`NumberGrid` (CDF, partial moments and inverse CDF
by adaptive Gauss--Legendre), and :class:`GriddedPSD`, the base of the continuous
distributions whose defining density has a closed-form CDF in its own basis only."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from optiporous import fixedmath as fm
from optiporous.packing.psd.base import EPS, PoreSizeDistribution, PSDError, like_input

#: 8-point Gauss--Legendre nodes and weights on [-1, 1] (numpy's ``leggauss(8)``, stored: its
#: eigenvalue solver runs in LAPACK, whose kernels differ between CPUs in the last bit).
GAUSS_NODES = np.array(
    [
        -0.9602898564975362,
        -0.7966664774136267,
        -0.525532409916329,
        -0.18343464249564978,
        0.18343464249564978,
        0.525532409916329,
        0.7966664774136267,
        0.9602898564975362,
    ]
)
GAUSS_WEIGHTS = np.array(
    [
        0.10122853629037706,
        0.22238103445337443,
        0.3137066458778869,
        0.36268378337836166,
        0.36268378337836166,
        0.3137066458778869,
        0.22238103445337443,
        0.10122853629037706,
    ]
)


def _weighted_sum(f: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``f @ w`` over the last axis, term by term in a fixed order (``@`` is BLAS)."""
    out = f[..., 0] * w[0]
    for j in range(1, w.shape[0]):
        out = out + f[..., j] * w[j]
    return out


class NumberGrid:
    r"""CDF, partial moments and inverse CDF of an unnormalised density :math:`w(d)` on [a, b].

    The cells are the union of a linear grid on [a, b], a logarithmic grid (when a > 0) and a
    linear grid over each ``(lo, hi)`` of ``scales`` (where the density varies fastest); each
    cell is integrated by 8-point Gauss--Legendre.  ``logw`` must be vectorised and
    finite on [a, b] (apart from an integrable log singularity at d = 0, where it is never
    evaluated).
    """

    def __init__(
        self,
        logw,
        a: float,
        b: float,
        scales: Sequence[tuple[float, float]] = (),
        n: int = 1024,
    ):
        self._logw = logw
        self.a, self.b = float(a), float(b)
        sets = [np.linspace(a, b, n + 1)]
        if a > 0.0:
            sets.append(fm.geomspace(a, b, n + 1))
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
        self._x, self._wt = GAUSS_NODES, GAUSS_WEIGHTS
        half = 0.5 * np.diff(edges)
        mid = 0.5 * (edges[:-1] + edges[1:])
        nodes = mid[:, None] + half[:, None] * self._x
        lw = logw(nodes)
        self._shift = float(np.max(lw))
        self._nodes = nodes
        self._qw = half[:, None] * self._wt * fm.exp(lw - self._shift)  # weight * w(node)
        self._cums: dict[int, np.ndarray] = {}
        self.total = float(self._cum(0)[-1])
        if not (self.total > 0.0 and math.isfinite(self.total)):
            raise PSDError("the size distribution has no mass on its support (numerically)")

    def w(self, d: np.ndarray) -> np.ndarray:
        return fm.exp(self._logw(d) - self._shift)

    def _cum(self, k: int) -> np.ndarray:
        c = self._cums.get(k)
        if c is None:
            f = self._qw * fm.power_int(self._nodes, k) if k else self._qw
            c = np.concatenate([[0.0], np.cumsum(f.sum(axis=1))])
            self._cums[k] = c
        return c

    def _gl(self, lo: np.ndarray, hi: np.ndarray, k: int = 0) -> np.ndarray:
        r""":math:`\int_{lo}^{hi} w(t)\, t^k\, dt` (lo, hi inside one cell)."""
        half = 0.5 * (hi - lo)
        t = (0.5 * (hi + lo))[..., None] + half[..., None] * self._x
        f = self.w(t)
        if k:
            f = f * fm.power_int(t, k)
        return half * _weighted_sum(f, self._wt)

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
            done = np.abs(xn - x) <= 4.0 * EPS * np.abs(x) + 1e-300
            x = xn
            if done.all():
                break
        x = np.where(u <= 0.0, self.a, x)  # F^{-1}(0) = a even where the density underflows
        return np.clip(x, self.a, self.b)


def basis_log_weight(
    log_g: Callable[[np.ndarray], np.ndarray], basis: str, a: float
) -> Callable[[np.ndarray], np.ndarray]:
    r"""The logarithm of the (unnormalised) number density for a :class:`NumberGrid`.

    ``log_g`` is :math:`\ln g` of the defining density; in the number basis that is the number
    density, in the volume basis the number density is :math:`g(d)\,d^{-3}`, taken as
    :math:`\ln g(d) - 3 \ln(d / a)` (``a`` the lower end of the support, or 1 m for a = 0, so
    that the logarithm stays small where the mass is).
    """
    if basis != "volume":
        return log_g
    scale_a = a if a > 0 else 1.0

    def logw(d):
        return log_g(d) - 3.0 * fm.log(d / scale_a)

    return logw


class GriddedPSD(PoreSizeDistribution):
    r"""A continuous PSD whose defining density :math:`g` has a closed-form CDF and inverse
    (:meth:`_g_cdf`, :meth:`_g_ppf`, provided by the subclass) and a :class:`NumberGrid` of
    the number density in ``self._grid``.

    In the number basis :math:`F_N` and its inverse are the closed forms and :math:`F_V` comes
    from the grid; in the volume basis :math:`F_V` is the closed form and :math:`F_N` and its
    inverse come from the grid.  The moments come from the grid in both bases.
    """

    _grid: NumberGrid

    def _g_cdf(self, x: np.ndarray) -> np.ndarray:
        """The CDF of :math:`g` at ``x`` (m)."""
        raise NotImplementedError

    def _g_ppf(self, u: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`_g_cdf` at ``u`` in [0, 1]."""
        raise NotImplementedError

    def number_cdf(self, d: Any) -> np.ndarray | float:
        x = np.asarray(d, dtype=float)
        r = self._g_cdf(x) if self.basis == "number" else self._grid.partial(x, 0)
        return like_input(np.asarray(r, dtype=float), d)

    def number_ppf(self, q: Any) -> np.ndarray | float:
        u = np.clip(np.asarray(q, dtype=float), 0.0, 1.0)
        r = self._g_ppf(u) if self.basis == "number" else self._grid.ppf(u)
        return like_input(np.clip(r, self._d_min, self._d_max), q)

    def volume_cdf(self, d: Any) -> np.ndarray | float:
        x = np.asarray(d, dtype=float)
        r = self._g_cdf(x) if self.basis == "volume" else self._grid.partial(x, 3)
        return like_input(np.asarray(r, dtype=float), d)

    def number_moment(self, k: int) -> float:
        return self._grid.moment(k)
