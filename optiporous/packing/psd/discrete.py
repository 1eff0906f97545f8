"""The discrete pore size distributions: one diameter (monodisperse) and a table of diameters
with volume fractions."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from optiporous import fixedmath as fm
from optiporous.packing.psd.base import PoreSizeDistribution, PSDError, check_positive, like_input


class MonodispersePSD(PoreSizeDistribution):
    r"""All pores have the same diameter :math:`d_0`: :math:`f_N = f_V = \delta(d - d_0)`.

    The basis is irrelevant (reported as ``"number"``); :meth:`sample` returns ``n`` copies of
    :math:`d_0` (drawn, like every distribution's, from ``n`` uniforms of the generator, so the
    generator advances as for any other PSD).

    Parameters
    ----------
    diameter : float
        :math:`d_0` (m), > 0.
    """

    kind = "monodisperse"
    basis = "number"

    def __init__(self, diameter: float):
        self.diameter = check_positive("diameter", diameter)
        self._d_min = self._d_max = self.diameter

    def number_cdf(self, d: Any) -> np.ndarray | float:
        return like_input((np.asarray(d, dtype=float) >= self.diameter).astype(float), d)

    volume_cdf = number_cdf

    def number_ppf(self, q: Any) -> np.ndarray | float:
        return like_input(np.full(np.shape(q), self.diameter), q)

    def number_moment(self, k: int) -> float:
        return fm.power_int(self.diameter, k)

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
            raise PSDError(
                "table diameters and volume_fractions must be lists of numbers, "
                f"but got {diameters!r}, {volume_fractions!r}"
            ) from None
        if d.size == 0 or d.size != v.size:
            raise PSDError(
                "table diameters and volume_fractions must be non-empty lists of the"
                f" same length, but got lengths {d.size} and {v.size}"
            )
        if not (np.all(np.isfinite(d)) and np.all(d > 0)):
            raise PSDError(f"table diameters must be finite and > 0, but got {d.tolist()!r}")
        if not (np.all(np.isfinite(v)) and np.all(v >= 0) and v.sum() > 0):
            raise PSDError(
                f"table volume_fractions must be finite, >= 0 and not all 0, but got {v.tolist()!r}"
            )
        order = np.argsort(d, kind="stable")
        d, v = d[order], v[order]
        if np.any(np.diff(d) == 0):
            raise PSDError(f"table diameters must be distinct, but got {d.tolist()!r}")
        self.diameters = d
        self.volume_fractions = v / v.sum()
        p = self.volume_fractions / fm.power_int(d / d[-1], 3)
        self.number_fractions = p / p.sum()
        self._cum_n = np.cumsum(self.number_fractions)
        self._cum_n[-1] = 1.0
        self._cum_v = np.cumsum(self.volume_fractions)
        self._cum_v[-1] = 1.0
        present = d[self.volume_fractions > 0]
        self._d_min, self._d_max = float(present[0]), float(present[-1])

    def _step(self, cum: np.ndarray, d: Any) -> np.ndarray | float:
        idx = np.searchsorted(self.diameters, np.asarray(d, dtype=float), side="right")
        return like_input(np.concatenate([[0.0], cum])[idx], d)

    def number_cdf(self, d: Any) -> np.ndarray | float:
        return self._step(self._cum_n, d)

    def volume_cdf(self, d: Any) -> np.ndarray | float:
        return self._step(self._cum_v, d)

    def number_ppf(self, q: Any) -> np.ndarray | float:
        u = np.asarray(q, dtype=float)
        idx = np.clip(np.searchsorted(self._cum_n, u, side="right"), 0, len(self.diameters) - 1)
        return like_input(self.diameters[idx], q)

    def number_moment(self, k: int) -> float:
        return float(np.sum(self.number_fractions * fm.power_int(self.diameters, k)))

    def parameters(self) -> dict[str, Any]:
        return {
            "diameters_m": self.diameters.tolist(),
            "volume_fractions": self.volume_fractions.tolist(),
            "number_fractions": self.number_fractions.tolist(),
        }

    def __repr__(self) -> str:
        return (
            f"TablePSD(diameters={tuple(self.diameters.tolist())!r}, "
            f"volume_fractions={tuple(self.volume_fractions.tolist())!r})"
        )
