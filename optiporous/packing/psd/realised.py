"""The PSD of a finished set of spheres: :func:`volume_per_diameter` (pore volume per
diameter, the paper's PSD figure)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from optiporous.packing.psd.base import PSDError

_MONO_HALF_WIDTH = 0.005  # relative half-width of the single bin of equal diameters


def _bin_edges(dmin: float, dmax: float, bins: int | Sequence[float] | None) -> np.ndarray:
    """The bin edges (m) of :func:`volume_per_diameter` for diameters in [dmin, dmax]."""
    if bins is None or (isinstance(bins, (int, np.integer)) and not isinstance(bins, bool)):
        nb = 20 if bins is None else int(bins)
        if nb < 1:
            raise PSDError(f"bins must be >= 1, but got {bins!r}")
        if dmin == dmax:
            return np.array([dmin * (1 - _MONO_HALF_WIDTH), dmin * (1 + _MONO_HALF_WIDTH)])
        edges = np.geomspace(dmin, dmax, nb + 1)
        edges[0], edges[-1] = dmin, dmax
        return edges
    edges = np.asarray(bins, dtype=float).ravel()
    if edges.size < 2 or not np.all(np.isfinite(edges)) or np.any(np.diff(edges) <= 0):
        raise PSDError("bin edges must be at least two finite, strictly increasing values")
    return edges


def _volume_quantiles(d: np.ndarray, w: np.ndarray) -> dict[str, float]:
    """``d10_m``, ``d50_m``, ``d90_m``: the smallest diameter such that the spheres no larger
    hold at least 10 / 50 / 90 % of the volume (``w`` the volumes up to a common factor)."""
    order = np.argsort(d, kind="stable")
    ds = d[order]
    cv = np.cumsum(w[order])
    cv /= cv[-1]

    def vq(q):
        return float(ds[min(int(np.searchsorted(cv, q - 1e-12, side="left")), ds.size - 1)])

    return {"d10_m": vq(0.1), "d50_m": vq(0.5), "d90_m": vq(0.9)}


def volume_per_diameter(
    diameters: Any, bins: int | Sequence[float] | None = None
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
    edges = _bin_edges(dmin, dmax, bins)
    scale = dmax
    w = (d / scale) ** 3
    wsum = float(w.sum())
    counts, _ = np.histogram(d, edges)
    wh, _ = np.histogram(d, edges, weights=w)
    frac = wh / wsum
    density = frac / np.diff(edges)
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
        **_volume_quantiles(d, w),
        "number_mean_diameter_m": float(d.mean()),
        "volume_mean_diameter_m": float(np.sum(w * d) / wsum),
    }
