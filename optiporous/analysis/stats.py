r"""Statistics of a set of fitted spheres: porosity, PSD, fits, overlap, open cells.

Definitions (the same as :mod:`optiporous.geometry.metrics`, so an image and a generated
geometry are measured alike):

* **PSD**, pore volume per diameter: sphere ``i`` (diameter :math:`d_i`) adds its volume
  :math:`\pi d_i^3/6` to its diameter bin, :math:`\Delta V_j = \sum_{i \in j} d_i^3 / \sum_i
  d_i^3` (:func:`volume_per_diameter`, equal to
  :func:`optiporous.packing.psd.volume_per_diameter` for unit weights; overlapping spheres
  count fully); **number per diameter**: :math:`\Delta N_j = n_j / n`.  Bins are logarithmic
  (``statistics.bins``) between the smallest and the largest diameter, or given.
* **Moments**: number mean :math:`\bar d = E_N[d]`, standard deviation, median, volume-weighted
  mean :math:`D_{4,3} = \sum d^4 / \sum d^3`, Sauter mean :math:`D_{3,2} = \sum d^3 / \sum d^2`
  and the volume quantiles ``d10, d50, d90``.
* **Fits** of the number distribution of the diameters on :math:`[d_\min, d_\max]` (the
  observed range) by maximum likelihood:

  - truncated exponential, :math:`f(d) = \lambda e^{-\lambda (d - a)} / (1 - e^{-\lambda (b -
    a)})`: the MLE of :math:`(a, b)` is the sample range and that of :math:`\lambda` equates
    the model mean to the sample mean — exactly
    ``ExponentialPSD(mean_diameter=d̄, min_diameter=a, max_diameter=b)``;
  - truncated lognormal, :math:`\ln d \sim \mathcal N(\mu, \sigma^2)` restricted to
    :math:`[a, b]`: :math:`(\mu, \sigma)` by Nelder-Mead on the log-likelihood from the
    untruncated estimates (mean and standard deviation of :math:`\ln d`).

  Goodness of fit: the Kolmogorov-Smirnov statistic :math:`D_n = \sup_d |F_n(d) - F(d)|`
  with its p-value (nominal: the parameters were estimated from the same data, so it is
  optimistic — Lilliefors), the log-likelihood and :math:`\mathrm{AIC} = 2k - 2 \ln L`
  (:math:`k = 2` for both); ``best`` is the fit of lower AIC.
* **Overlap** of two spheres with radii :math:`r_i, r_j` whose centres are :math:`d_{ij}`
  apart, :math:`d_{ij} < r_i + r_j`:

  .. math:: o_{ij} = \frac{r_i + r_j - d_{ij}}{2 \min(r_i, r_j)} \in (0, 1]

  (the paper's overlap between neighbouring pores); a sphere's overlap is the mean over its
  overlapping neighbours, ``mean_overlap`` the mean over the spheres that have one, and the
  **open-cell fraction** the fraction of spheres with at least one overlapping neighbour.
  Fitted spheres of an image are not periodic (plain distances); a generated geometry is
  (minimum image in its cell).
* **Border** (images only, ``statistics.border: weighted``, the default): an image is a window
  into a larger material, and a pore cut by its faces is seen, and fitted, smaller than it is.
  The statistics therefore use the *interior* spheres (the ball lies inside the image box),
  each with the Miles-Lantuéjoul edge-correction weight

  .. math:: w_i = \prod_a \frac{L_a}{L_a - d_i},

  the inverse probability that a sphere of diameter :math:`d_i` placed at random lies inside
  the window (minus-sampling with the Miles-Lantuéjoul correction, R. E. Miles 1974,
  C. Lantuéjoul 1980; see S. N. Chiu, D. Stoyan, W. S. Kendall & J. Mecke, *Stochastic
  Geometry and its Applications*, 3rd ed., Wiley 2013); every weighted quantity (PSD, number PSD,
  moments, fits, mean overlap, open-cell fraction, number per volume) is then unbiased for the
  population of the whole material.  The cut spheres still count as neighbours in the overlap
  and in the coverage.  ``include``: every sphere, weight 1 (and so does a periodic geometry).
  With fewer than 3 interior spheres the statistics fall back to ``include``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import optimize, special, stats

from optiporous.geometry.metrics import overlap_statistics, pair_overlaps
from optiporous.packing.psd import ExponentialPSD

__all__ = [
    "border_weights",
    "diameter_bins",
    "fit_exponential",
    "fit_lognormal",
    "fit_size_distributions",
    "number_per_diameter",
    "overlap_statistics",
    "pair_overlaps",
    "psd_moments",
    "sphere_statistics",
    "volume_per_diameter",
]


def _w(d: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
    return np.ones_like(d) if weights is None else np.asarray(weights, dtype=np.float64)


def border_weights(
    centres: np.ndarray, radii: np.ndarray, box: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    r"""Interior spheres of an image window and their Miles-Lantuéjoul weights.

    Parameters
    ----------
    centres : ndarray, shape (N, 3)
    radii : ndarray, shape (N,)
    box : ndarray, shape (3,)
        The window ``[0, L_x] x [0, L_y] x [0, L_z]`` (m).

    Returns
    -------
    interior : ndarray of bool, shape (N,)
        The ball lies inside the window: ``r <= c_a <= L_a - r`` on every axis.
    weights : ndarray, shape (N,)
        :math:`\prod_a L_a / (L_a - d)` for interior spheres, 0 for the others.
    """
    c = np.asarray(centres, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    L = np.asarray(box, dtype=np.float64)
    interior = np.all((c >= r[:, None]) & (c <= L[None, :] - r[:, None]), axis=1)
    free = L[None, :] - 2.0 * r[:, None]
    interior &= np.all(free > 0, axis=1)
    w = np.zeros(r.size)
    w[interior] = np.prod(L[None, :] / free[interior], axis=1)
    return interior, w


def diameter_bins(diameters: np.ndarray, bins: int = 20) -> np.ndarray:
    """Logarithmic bin edges (m) from the smallest to the largest diameter (``bins`` bins)."""
    d = np.asarray(diameters, dtype=np.float64)
    lo, hi = float(d.min()), float(d.max())
    if hi <= lo * (1 + 1e-9):
        return np.array([lo * 0.995, lo * 1.005])
    edges = np.geomspace(lo, hi, int(bins) + 1)
    edges[0], edges[-1] = lo * (1 - 1e-9), hi * (1 + 1e-9)
    return edges


def number_per_diameter(
    diameters: np.ndarray, edges: np.ndarray, weights: np.ndarray | None = None
) -> dict[str, Any]:
    """Number fraction and number density (1/m) per diameter bin (``count``: spheres)."""
    d = np.asarray(diameters, dtype=np.float64)
    w = _w(d, weights)
    counts, _ = np.histogram(d, edges)
    wh, _ = np.histogram(d, edges, weights=w)
    frac = wh / max(float(w.sum()), 1e-300)
    return {
        "bin_edges_m": np.asarray(edges).tolist(),
        "count": counts.astype(int).tolist(),
        "number_fraction": frac.tolist(),
        "number_density_per_m": (frac / np.diff(edges)).tolist(),
    }


def _wquantile(x: np.ndarray, w: np.ndarray, q: float) -> float:
    """Smallest x_i such that the weights of x <= x_i reach q of the total."""
    order = np.argsort(x, kind="stable")
    cw = np.cumsum(w[order])
    cw /= cw[-1]
    return float(x[order][min(int(np.searchsorted(cw, q - 1e-12)), x.size - 1)])


def psd_moments(diameters: np.ndarray, weights: np.ndarray | None = None) -> dict[str, float]:
    """Moments and quantiles of a set of diameters (m), optionally weighted (number weights)."""
    d = np.asarray(diameters, dtype=np.float64)
    w = _w(d, weights)
    wv = w * (d / d.max()) ** 3
    mean = float(np.sum(w * d) / np.sum(w))
    return {
        "n": int(d.size),
        "number_mean_diameter_m": mean,
        "number_std_diameter_m": float(np.sqrt(np.sum(w * (d - mean) ** 2) / np.sum(w))),
        "number_median_diameter_m": _wquantile(d, w, 0.5),
        "volume_mean_diameter_m": float(np.sum(wv * d) / np.sum(wv)),
        "sauter_mean_diameter_m": float(np.sum(w * d**3) / np.sum(w * d**2)),
        "min_diameter_m": float(d.min()),
        "max_diameter_m": float(d.max()),
        "d10_m": _wquantile(d, wv, 0.1),
        "d50_m": _wquantile(d, wv, 0.5),
        "d90_m": _wquantile(d, wv, 0.9),
    }


def volume_per_diameter(
    diameters: np.ndarray, edges: np.ndarray, weights: np.ndarray | None = None
) -> dict[str, Any]:
    r"""Pore volume per diameter bin, optionally weighted.

    :math:`\Delta V_j = \sum_{i \in j} w_i d_i^3 / \sum_i w_i d_i^3`; the keys of
    :func:`optiporous.packing.psd.volume_per_diameter` (which it equals for unit weights).
    """
    d = np.asarray(diameters, dtype=np.float64)
    w = _w(d, weights)
    scale = float(d.max())
    wv = w * (d / scale) ** 3
    counts, _ = np.histogram(d, edges)
    wh, _ = np.histogram(d, edges, weights=wv)
    frac = wh / float(wv.sum())
    edges = np.asarray(edges, dtype=np.float64)
    return {
        "bin_edges_m": edges.tolist(),
        "bin_centres_m": np.sqrt(edges[:-1] * edges[1:]).tolist(),
        "volume_fraction": frac.tolist(),
        "volume_density_per_m": (frac / np.diff(edges)).tolist(),
        "count": counts.astype(int).tolist(),
        "n": int(d.size),
        "total_volume_m3": float(np.pi / 6.0 * np.sum(w * d**3)),
        "volume_fraction_outside": float(max(0.0, 1.0 - frac.sum())),
        "d10_m": _wquantile(d, wv, 0.1),
        "d50_m": _wquantile(d, wv, 0.5),
        "d90_m": _wquantile(d, wv, 0.9),
        "number_mean_diameter_m": float(np.sum(w * d) / np.sum(w)),
        "volume_mean_diameter_m": float(np.sum(wv * d) / np.sum(wv)),
    }


# ---------------------------------------------------------------- fits
def _gof(d: np.ndarray, w: np.ndarray, cdf, loglik: float, k: int = 2) -> dict[str, float]:
    """KS statistic of the weighted empirical CDF, nominal p-value at the effective n."""
    order = np.argsort(d, kind="stable")
    x, ww = d[order], w[order]
    cw = np.cumsum(ww) / ww.sum()
    f = np.asarray(cdf(x), dtype=np.float64)
    ks = float(max(np.max(cw - f), np.max(f - np.concatenate([[0.0], cw[:-1]]))))
    n_eff = float(w.sum() ** 2 / np.sum(w * w))
    p = float(stats.kstwo.sf(ks, max(int(round(n_eff)), 1)))
    return {
        "log_likelihood": float(loglik),
        "aic": float(2 * k - 2 * loglik),
        "ks_statistic": ks,
        "ks_pvalue": p,
        "n_effective": n_eff,
    }


def _norm_weights(d: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
    """Weights scaled to mean 1 (the log-likelihood keeps the scale of n)."""
    w = _w(d, weights)
    return w / w.mean()


def fit_exponential(
    diameters: np.ndarray, weights: np.ndarray | None = None
) -> dict[str, Any] | None:
    r"""Maximum-likelihood truncated exponential of the diameters (m), or None.

    Parameters
    ----------
    diameters : ndarray
    weights : ndarray, optional
        Number weights (Miles-Lantuéjoul); the weighted log-likelihood
        :math:`\sum_i w_i \ln f(d_i)` with :math:`\bar w = 1` is maximised.

    Returns
    -------
    dict or None
        ``kind``, ``mean_diameter_m``, ``min_diameter_m``, ``max_diameter_m``, ``rate_per_m``,
        ``log_likelihood``, ``aic``, ``ks_statistic``, ``ks_pvalue``, ``n``, ``n_effective``;
        None for fewer than 3 distinct diameters.
    """
    d = np.asarray(diameters, dtype=np.float64)
    w = _norm_weights(d, weights)
    a, b, m = float(d.min()), float(d.max()), float(np.sum(w * d) / np.sum(w))
    if np.unique(d).size < 3 or not a < m < b:
        return None
    psd = ExponentialPSD(m, a, b, basis="number")
    lam, L = psd.rate, b - a
    n = float(w.sum())
    if lam == 0.0:
        loglik = -n * math.log(L)
    elif lam > 0:
        loglik = float(
            np.sum(w * (math.log(lam) - lam * (d - a))) - n * math.log(-math.expm1(-lam * L))
        )
    else:  # growing exponential: f = |lam| e^{-lam (d - b)} / (1 - e^{lam L})
        loglik = float(
            np.sum(w * (math.log(-lam) - lam * (d - b))) - n * math.log(-math.expm1(lam * L))
        )
    return {
        "kind": "exponential",
        "mean_diameter_m": m,
        "min_diameter_m": a,
        "max_diameter_m": b,
        "rate_per_m": float(lam),
        "n": int(d.size),
        **_gof(d, w, psd.number_cdf, loglik),
    }


def _lognormal_loglik(
    mu: float, sigma: float, logd: np.ndarray, w: np.ndarray, la: float, lb: float
) -> float:
    za, zb = (la - mu) / sigma, (lb - mu) / sigma
    mass = special.ndtr(zb) - special.ndtr(za)
    if not mass > 0:
        return -np.inf
    z = (logd - mu) / sigma
    return float(
        np.sum(w * (-0.5 * z * z - logd))
        - w.sum() * (math.log(sigma * math.sqrt(2 * math.pi)) + math.log(mass))
    )


def fit_lognormal(
    diameters: np.ndarray, weights: np.ndarray | None = None
) -> dict[str, Any] | None:
    r"""Maximum-likelihood lognormal truncated to the observed range, or None.

    Returns
    -------
    dict or None
        ``kind``, ``median_diameter_m`` (:math:`e^\mu`), ``sigma``, ``min_diameter_m``,
        ``max_diameter_m``, goodness of fit as for :func:`fit_exponential`; None for fewer than 3
        distinct diameters.
    """
    d = np.asarray(diameters, dtype=np.float64)
    if np.unique(d).size < 3:
        return None
    w = _norm_weights(d, weights)
    logd = np.log(d)
    la, lb = float(logd.min()), float(logd.max())
    mu0 = float(np.sum(w * logd) / w.sum())
    s0 = max(float(np.sqrt(np.sum(w * (logd - mu0) ** 2) / w.sum())), 1e-6)

    def nll(p: np.ndarray) -> float:
        if not abs(p[1]) < 700.0:  # exp(log sigma) would overflow
            return 1e300
        v = _lognormal_loglik(p[0], math.exp(p[1]), logd, w, la, lb)
        return -v if np.isfinite(v) else 1e300

    res = optimize.minimize(
        nll,
        np.array([mu0, math.log(s0)]),
        method="Nelder-Mead",
        options={"xatol": 1e-9, "fatol": 1e-9, "maxiter": 4000},
    )
    mu, log_sigma = float(res.x[0]), float(res.x[1])
    # the truncated MLE can run away (mu -> -inf with a large sigma: a power law, e.g. nearly
    # uniform diameters); keep the median within a factor 1e3 of the observed range (compared
    # in logs: exp of a runaway mu overflowed) so the PSD stays usable
    span = math.log(1e3)
    if not (la - span < mu < lb + span and abs(log_sigma) < 50.0) or not res.success:
        mu, sigma = mu0, s0
    else:
        sigma = math.exp(log_sigma)
    a, b = float(d.min()), float(d.max())
    za, zb = (la - mu) / sigma, (lb - mu) / sigma

    def cdf(x):
        z = (np.log(x) - mu) / sigma
        return np.clip(
            (special.ndtr(z) - special.ndtr(za)) / (special.ndtr(zb) - special.ndtr(za)), 0.0, 1.0
        )

    return {
        "kind": "lognormal",
        "median_diameter_m": math.exp(mu),
        "sigma": sigma,
        "min_diameter_m": a,
        "max_diameter_m": b,
        "n": int(d.size),
        **_gof(d, w, cdf, _lognormal_loglik(mu, sigma, logd, w, la, lb)),
    }


def fit_size_distributions(
    diameters: np.ndarray, weights: np.ndarray | None = None
) -> dict[str, Any]:
    """Both fits and ``best`` (the kind of lower AIC, or None)."""
    out: dict[str, Any] = {
        "exponential": fit_exponential(diameters, weights),
        "lognormal": fit_lognormal(diameters, weights),
        "basis": "number",
    }
    fits = [f for f in (out["exponential"], out["lognormal"]) if f is not None]
    out["best"] = min(fits, key=lambda f: f["aic"])["kind"] if fits else None
    return out


# ---------------------------------------------------------------- all together
def sphere_statistics(
    centres: np.ndarray,
    radii: np.ndarray,
    porosity: float,
    *,
    bins: int = 20,
    edges: np.ndarray | None = None,
    cell: np.ndarray | None = None,
    window: np.ndarray | None = None,
    border: str = "weighted",
    fits: bool = True,
) -> dict[str, Any]:
    """PSD, moments, fits and overlap of spheres in a sample of the given porosity.

    Parameters
    ----------
    centres, radii
        Spheres (m).
    porosity : float
        Void fraction of the sample (voxel fraction of an image, union porosity of a geometry).
    bins : int
        Logarithmic diameter bins when ``edges`` is None.
    edges : ndarray, optional
        Diameter bin edges (m) — pass the image's to compare a replica bin by bin.
    cell : ndarray, optional
        Periodic cell of a generated geometry (minimum-image overlaps, no border).
    window : ndarray, optional
        Box of an image (m): with ``border="weighted"`` only the interior spheres count, with
        Miles-Lantuéjoul weights (module docstring).
    border : {"weighted", "include"}
    fits : bool
        Whether to fit the exponential and lognormal distributions.

    Returns
    -------
    dict
        ``porosity``, ``n_spheres``, ``n_interior``, ``border``, ``number_per_m3``,
        ``moments``, ``psd`` (volume per diameter), ``number_psd``, ``fits`` (if asked) and
        the keys of :func:`overlap_statistics`.
    """
    c = np.asarray(centres, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    d_all = 2.0 * r
    mode = "include"
    w = np.ones_like(r)
    volume = float(np.prod(cell)) if cell is not None else None
    if window is not None and cell is None:
        volume = float(np.prod(window))
        if border == "weighted":
            interior, wb = border_weights(c, r, window)
            if interior.sum() >= 3:
                w, mode = wb, "weighted"
            else:
                mode = "include (fewer than 3 interior spheres)"
    sel = w > 0
    d, ws = d_all[sel], w[sel]
    if edges is None:
        edges = diameter_bins(d, bins)
    out: dict[str, Any] = {
        "porosity": float(porosity),
        "n_spheres": int(r.size),
        "n_interior": int(sel.sum()),
        "border": mode,
        "number_per_m3": float(ws.sum() / volume) if volume else None,
        "moments": psd_moments(d, ws),
        "psd": volume_per_diameter(d, edges, ws),
        "number_psd": number_per_diameter(d, edges, ws),
    }
    if fits:
        out["fits"] = fit_size_distributions(d, ws)
    out.update(overlap_statistics(c, r, edges, cell, weights=w))
    return out
