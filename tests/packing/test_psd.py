"""Tests of optiporous.packing.psd (pore size distributions).

Reference values come from the *specified* densities integrated independently with
scipy.integrate.quad (or scipy.stats closed forms), never from the module's own grid.
"""

from __future__ import annotations

import dataclasses
import json
import math
from types import SimpleNamespace
from typing import ClassVar

import numpy as np
import pytest
from scipy import integrate, stats

from optiporous.errors import OptiporousError
from optiporous.packing.psd import (
    PSD_CLASSES,
    ExponentialPSD,
    LognormalPSD,
    MonodispersePSD,
    NormalPSD,
    PSDError,
    TablePSD,
    psd_from_config,
    volume_per_diameter,
)

UM = 1e-6
N_KS = 20000
SEED = 20240607


# --------------------------------------------------------------------------------------------
# continuous cases: a factory plus the *specified* (unnormalised) density g of its basis
# --------------------------------------------------------------------------------------------
def _exp_g(p):
    if math.isinf(p.beta):
        return lambda d: 1.0
    lam, anchor = p.rate, (p.min_diameter if p.rate > 0 else p.max_diameter)
    return lambda d: math.exp(-lam * (d - anchor))


def _logn_g(p):
    mu, s = math.log(p.median_diameter), p.sigma
    return lambda d: math.exp(-0.5 * ((math.log(d) - mu) / s) ** 2) / d


def _norm_g(p):
    m, s = p.mean_diameter, p.std_diameter
    return lambda d: math.exp(-0.5 * ((d - m) / s) ** 2)


CASES = {
    "exponential-number": lambda: ExponentialPSD(75 * UM, 20 * UM, 400 * UM, "number"),
    "exponential-volume": lambda: ExponentialPSD(75 * UM, 20 * UM, 400 * UM, "volume"),
    "exponential-growing-number": lambda: ExponentialPSD(300 * UM, 20 * UM, 400 * UM, "number"),
    "exponential-growing-volume": lambda: ExponentialPSD(300 * UM, 20 * UM, 400 * UM, "volume"),
    "lognormal-number": lambda: LognormalPSD(50 * UM, 0.5, None, None, "number"),
    "lognormal-volume": lambda: LognormalPSD(50 * UM, 0.5, None, None, "volume"),
    "lognormal-truncated-number": lambda: LognormalPSD(50 * UM, 0.5, 20 * UM, 150 * UM, "number"),
    "lognormal-truncated-volume": lambda: LognormalPSD(50 * UM, 0.5, 20 * UM, 150 * UM, "volume"),
    "normal-number": lambda: NormalPSD(50 * UM, 20 * UM, None, None, "number"),
    "normal-truncated-number": lambda: NormalPSD(50 * UM, 15 * UM, 30 * UM, 80 * UM, "number"),
    "normal-volume": lambda: NormalPSD(50 * UM, 20 * UM, 10 * UM, None, "volume"),
    "normal-truncated-volume": lambda: NormalPSD(50 * UM, 15 * UM, 30 * UM, 80 * UM, "volume"),
}
VOLUME_CASES = [k for k in CASES if k.endswith("volume")]


def _spec(p):
    """(g, lo, hi): the specified density and a finite integration range holding all mass."""
    if isinstance(p, ExponentialPSD):
        return _exp_g(p), p.min_diameter, p.max_diameter
    if isinstance(p, LognormalPSD):
        lo = p.min_diameter or p.median_diameter * math.exp(-14 * p.sigma)
        hi = p.max_diameter or p.median_diameter * math.exp(14 * p.sigma)
        return _logn_g(p), lo, hi
    lo = p.min_diameter or 0.0
    hi = p.max_diameter or p.mean_diameter + 14 * p.std_diameter
    return _norm_g(p), lo, hi


def _quad(f, lo, hi):
    pts = np.geomspace(lo, hi, 12)[1:-1] if lo > 0 else np.linspace(lo, hi, 12)[1:-1]
    return integrate.quad(f, lo, hi, points=pts, epsabs=0.0, epsrel=1e-12, limit=500)[0]


def _number_density(p):
    """Unnormalised f_N from the specification: g (number basis) or g / d**3 (volume basis)."""
    g, lo, hi = _spec(p)
    if p.basis == "number":
        return g, lo, hi
    return (lambda d: g(d) / d**3), lo, hi


@pytest.fixture(scope="module")
def samples():
    cache = {}

    def get(name, n=N_KS, seed=SEED):
        key = (name, n, seed)
        if key not in cache:
            p = CASES[name]()
            cache[key] = (p, p.sample(n, seed))
        return cache[key]

    return get


# --------------------------------------------------------------------------------------------
# sampling vs number_cdf, number_cdf vs the specification
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(CASES))
def test_ks_samples_against_number_cdf(samples, name):
    # With exact inverse-CDF sampling, F_N(x_i) are the generator's uniforms, so this KS
    # statistic is the same for every case (it checks ppf/cdf consistency and the uniforms);
    # the comparisons with the specified densities below are the independent checks.
    p, x = samples(name)
    assert x.shape == (N_KS,) and x.dtype == np.float64
    assert stats.kstest(x, p.number_cdf).pvalue > 0.01


@pytest.mark.parametrize("name", list(CASES))
def test_number_cdf_matches_specified_density(name):
    p = CASES[name]()
    f, lo, hi = _number_density(p)
    total = _quad(f, lo, hi)
    for q in (0.02, 0.1, 0.3, 0.5, 0.7, 0.9, 0.98):
        d = lo * (hi / lo) ** q if lo > 0 else lo + q * (hi - lo)
        assert p.number_cdf(d) == pytest.approx(_quad(f, lo, d) / total, abs=1e-9)
    assert p.number_cdf(p.d_min) == pytest.approx(0.0, abs=1e-12)
    assert p.number_cdf(hi) == pytest.approx(1.0, abs=1e-12)
    # vectorised, monotone, and ppf inverts it
    grid = np.linspace(lo, hi, 101)
    cdf = p.number_cdf(grid)
    assert cdf.shape == grid.shape and np.all(np.diff(cdf) >= -1e-15)
    u = np.linspace(0.001, 0.999, 57)
    assert np.allclose(p.number_cdf(p.number_ppf(u)), u, rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", list(CASES))
def test_volume_cdf_and_moments_match_specification(name):
    p = CASES[name]()
    f, lo, hi = _number_density(p)
    m = [_quad(lambda d, k=k: f(d) * d**k, lo, hi) for k in range(5)]
    assert p.mean_diameter_number() == pytest.approx(m[1] / m[0], rel=1e-9)
    assert p.mean_volume_number() == pytest.approx(math.pi / 6 * m[3] / m[0], rel=1e-9)
    assert p.mean_diameter_volume() == pytest.approx(m[4] / m[3], rel=1e-9)
    for q in (0.1, 0.5, 0.9):
        d = lo * (hi / lo) ** q if lo > 0 else lo + q * (hi - lo)
        ref = _quad(lambda t: f(t) * t**3, lo, d) / m[3]
        assert p.volume_cdf(d) == pytest.approx(ref, abs=1e-9)


@pytest.mark.parametrize("name", VOLUME_CASES)
def test_volume_weighted_samples_match_specified_volume_density(samples, name):
    """Independent check of the volume basis: the pore volume of the drawn spheres, binned by
    diameter, follows the specified f_V (bin masses by quad) within sampling error."""
    p, x = samples(name, n=200000, seed=SEED + 1)
    g, lo, hi = _spec(p)
    hi_eff = min(hi, float(x.max()) * 1.0000001)
    edges = np.geomspace(lo if lo > 0 else float(x.min()), hi_eff, 9)
    total = _quad(g, lo, hi)
    ref = np.array([_quad(g, a, b) for a, b in zip(edges[:-1], edges[1:])]) / total
    w = x**3
    W = w.sum()
    for j, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        ind = ((x >= a) & (x < b)) if j < len(ref) - 1 else ((x >= a) & (x <= b))
        r = w[ind].sum() / W
        se = math.sqrt(np.sum(w**2 * (ind - r) ** 2)) / W
        assert abs(r - ref[j]) <= 4.5 * se + 1e-4, (j, r, ref[j], se)


# --------------------------------------------------------------------------------------------
# support, moments by Monte Carlo, exponential mean
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(CASES))
def test_samples_inside_support_and_moments_by_monte_carlo(samples, name):
    p, x = samples(name)
    assert np.all(x >= p.d_min) and np.all(x <= p.d_max) and np.all(x > 0)
    for attr in ("min_diameter", "max_diameter"):
        bound = getattr(p, attr)
        if bound is not None and bound > 0:
            assert (p.d_min if attr == "min_diameter" else p.d_max) == bound
    v = math.pi / 6 * x**3
    assert abs(v.mean() - p.mean_volume_number()) < 4 * v.std() / math.sqrt(x.size)
    assert abs(x.mean() - p.mean_diameter_number()) < 4 * x.std() / math.sqrt(x.size)


@pytest.mark.parametrize("name", [k for k in CASES if k.startswith("exponential")])
def test_exponential_sample_mean_is_mean_diameter(samples, name):
    p, x = samples(name)
    n = x.size
    if p.basis == "number":
        assert abs(x.mean() - p.mean_diameter) < 3 * x.std(ddof=1) / math.sqrt(n)
    else:  # the volume-weighted mean sum d^4 / sum d^3 (delta-method standard error)
        w = x**3
        r = np.sum(w * x) / w.sum()
        se = math.sqrt(np.sum(w**2 * (x - r) ** 2)) / w.sum()
        assert abs(r - p.mean_diameter) < 3 * se
        assert p.mean_diameter_volume() == pytest.approx(p.mean_diameter, rel=1e-12)


@pytest.mark.parametrize("mean_um", [20.5, 40.0, 75.0, 209.0, 210.0, 211.0, 300.0, 399.0])
@pytest.mark.parametrize("basis", ["number", "volume"])
def test_exponential_beta_fit(mean_um, basis):
    a, b = 20 * UM, 400 * UM
    p = ExponentialPSD(mean_um * UM, a, b, basis)
    if mean_um == 210.0:
        assert math.isinf(p.beta) and p.rate == 0.0
    else:
        assert (p.beta > 0) == (mean_um < 210.0)
    g = _exp_g(p)
    mean = _quad(lambda d: d * g(d), a, b) / _quad(g, a, b)
    assert mean == pytest.approx(mean_um * UM, rel=1e-11)
    # the specified density in the chosen basis has that mean
    if basis == "number":
        assert p.mean_diameter_number() == pytest.approx(mean_um * UM, rel=1e-12)
    else:
        assert p.mean_diameter_volume() == pytest.approx(mean_um * UM, rel=1e-11)


def test_exponential_extreme_means_stay_inside():
    for m in (20.0 + 1e-6, 400.0 - 1e-6):
        for basis in ("number", "volume"):
            p = ExponentialPSD(m * UM, 20 * UM, 400 * UM, basis)
            x = p.sample(1000, 1)
            assert np.all((x >= 20 * UM) & (x <= 400 * UM))
            assert np.isfinite(p.describe()["number_mean_diameter_m"])


def test_lognormal_volume_basis_is_hatch_choate():
    p = LognormalPSD(50 * UM, 0.4, basis="volume")
    q = LognormalPSD(50 * UM * math.exp(-3 * 0.4**2), 0.4, basis="number")
    d = np.geomspace(5, 500, 50) * UM
    assert np.allclose(p.number_cdf(d), q.number_cdf(d), atol=1e-14)
    assert np.allclose(p.volume_cdf(d), stats.lognorm.cdf(d, 0.4, scale=50 * UM), atol=1e-14)
    assert math.isinf(p.d_max) and p.d_min == 0.0


# --------------------------------------------------------------------------------------------
# discrete kinds
# --------------------------------------------------------------------------------------------
def test_table_draws_listed_diameters_with_given_volume_fractions():
    d = np.array([80.0, 10.0, 20.0, 40.0, 30.0]) * UM
    v = np.array([0.3, 0.1, 0.2, 0.4, 0.0])
    p = TablePSD(tuple(d), tuple(v))
    order = np.argsort(d)
    ds, vs = d[order], v[order]
    expected_p = vs / ds**3 / np.sum(vs / ds**3)
    assert np.allclose(p.diameters, ds) and np.allclose(p.number_fractions, expected_p)
    assert p.d_min == 10 * UM and p.d_max == 80 * UM
    x = p.sample(N_KS, SEED)
    assert set(np.unique(x)) <= set(ds[vs > 0])  # never the zero-fraction 30 um
    counts = np.array([np.sum(x == di) for di in ds])
    keep = expected_p > 0
    assert stats.chisquare(counts[keep], N_KS * expected_p[keep]).pvalue > 0.01
    # volume fractions of the drawn spheres match the given ones (delta-method error)
    w = x**3
    for di, vi in zip(ds, vs):
        ind = x == di
        r = w[ind].sum() / w.sum()
        se = math.sqrt(np.sum(w**2 * (ind - r) ** 2)) / w.sum()
        assert abs(r - vi) <= 4 * se + 1e-12
    # cdfs and moments
    assert p.number_cdf(25 * UM) == pytest.approx(expected_p[:2].sum())
    assert p.volume_cdf(25 * UM) == pytest.approx(0.3)
    assert p.mean_volume_number() == pytest.approx(np.sum(expected_p * math.pi / 6 * ds**3))
    v_mc = math.pi / 6 * x**3
    assert abs(v_mc.mean() - p.mean_volume_number()) < 4 * v_mc.std() / math.sqrt(N_KS)


def test_table_normalises_and_validates():
    p = TablePSD((1e-5, 2e-5), (2.0, 2.0))
    assert np.allclose(p.volume_fractions, [0.5, 0.5])
    assert np.allclose(p.number_fractions, [8 / 9, 1 / 9])
    for bad in [
        ((1e-5, 1e-5), (0.5, 0.5)),
        ((1e-5,), (0.5, 0.5)),
        ((-1e-5,), (1.0,)),
        ((1e-5,), (0.0,)),
    ]:
        with pytest.raises(PSDError):
            TablePSD(*bad)


def test_monodisperse():
    p = MonodispersePSD(42 * UM)
    x = p.sample(100, 3)
    assert np.all(x == 42 * UM) and x.shape == (100,)
    assert p.d_min == p.d_max == 42 * UM
    assert p.mean_volume_number() == pytest.approx(math.pi / 6 * (42 * UM) ** 3)
    assert p.number_cdf(41 * UM) == 0.0 and p.number_cdf(42 * UM) == 1.0
    assert p.mean_diameter_number() == 42 * UM


# --------------------------------------------------------------------------------------------
# reproducibility, describe, factory, validation
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(CASES) + ["table"])
def test_reproducible(name):
    p = TablePSD((1e-5, 2e-5), (0.5, 0.5)) if name == "table" else CASES[name]()
    a = p.sample(500, 7)
    assert np.array_equal(a, p.sample(500, 7))
    assert np.array_equal(a, p.sample(500, np.random.default_rng(7)))
    assert not np.array_equal(a, p.sample(500, 8))
    assert p.sample(0, 7).shape == (0,)


@pytest.mark.parametrize("name", list(CASES))
def test_describe_is_json(name):
    p = CASES[name]()
    desc = p.describe()
    text = json.dumps(desc, allow_nan=False)
    assert json.loads(text)["kind"] == p.kind and desc["basis"] == p.basis
    assert desc["mean_volume_number_m3"] == pytest.approx(p.mean_volume_number())
    for k in ("d_min_m", "number_mean_diameter_m", "volume_mean_diameter_m"):
        assert k in desc
    if isinstance(p, ExponentialPSD):
        assert desc["beta_m"] == pytest.approx(p.beta)
    for q in (
        MonodispersePSD(1e-5),
        TablePSD((1e-5, 2e-5), (0.5, 0.5)),
        ExponentialPSD(210 * UM, 20 * UM, 400 * UM),
    ):
        json.dumps(q.describe(), allow_nan=False)


@dataclasses.dataclass
class ExponentialSizeDistribution:  # stands in for the config dataclass (declares its kind)
    mean_diameter: float
    min_diameter: float
    max_diameter: float
    basis: str = "volume"
    kind: ClassVar[str] = "exponential"


def test_psd_from_config():
    p = psd_from_config(ExponentialSizeDistribution(75 * UM, 20 * UM, 400 * UM))
    assert isinstance(p, ExponentialPSD) and p.basis == "volume"
    p = psd_from_config({"kind": "lognormal", "median_diameter": 5e-5, "sigma": 0.3})
    assert isinstance(p, LognormalPSD) and p.basis == "number" and p.max_diameter is None
    p = psd_from_config(
        SimpleNamespace(
            kind="normal",
            mean_diameter=5e-5,
            std_diameter=1e-5,
            min_diameter=1e-5,
            max_diameter=None,
            basis="volume",
        )
    )
    assert isinstance(p, NormalPSD) and p.basis == "volume" and p.d_min == 1e-5
    p = psd_from_config(SimpleNamespace(kind="monodisperse", diameter=3e-5))
    assert isinstance(p, MonodispersePSD)
    p = psd_from_config(
        {"kind": "table", "diameters": (1e-5, 2e-5), "volume_fractions": (0.25, 0.75)}
    )
    assert isinstance(p, TablePSD) and np.allclose(p.volume_fractions, [0.25, 0.75])
    assert psd_from_config(p) is p
    with pytest.raises(PSDError, match="max_diameter"):
        psd_from_config({"kind": "exponential", "mean_diameter": 1e-5, "min_diameter": 0.0})
    with pytest.raises(PSDError, match="kind"):
        psd_from_config({"kind": "weibull"})
    with pytest.raises(PSDError, match="declares no 'kind'"):  # the kind is never guessed
        psd_from_config(SimpleNamespace(mean_diameter=5e-5, std_diameter=1e-5))


def test_every_config_kind_has_a_distribution_class():
    from optiporous.config.schema import PSD_KINDS

    assert set(PSD_CLASSES) == set(PSD_KINDS)
    assert all(cls.kind == kind for kind, cls in PSD_CLASSES.items())


@pytest.mark.parametrize(
    "args",
    [
        (ExponentialPSD, (20e-6, 20e-6, 400e-6, "number")),
        (ExponentialPSD, (500e-6, 20e-6, 400e-6, "number")),
        (ExponentialPSD, (75e-6, 0.0, 400e-6, "volume")),
        (ExponentialPSD, (75e-6, 20e-6, 400e-6, "mass")),
        (LognormalPSD, (50e-6, 0.0)),
        (LognormalPSD, (50e-6, 0.5, 100e-6, 50e-6)),
        (NormalPSD, (50e-6, 10e-6, None, None, "volume")),
        (NormalPSD, (50e-6, -1e-6)),
        (MonodispersePSD, (0.0,)),
    ],
)
def test_invalid_parameters(args):
    cls, a = args
    with pytest.raises(PSDError) as err:
        cls(*a)
    assert isinstance(err.value, OptiporousError) and isinstance(err.value, ValueError)


def test_exponential_number_basis_allows_zero_min():
    p = ExponentialPSD(30e-6, 0.0, 400e-6)
    assert p.d_min == 0.0 and np.all(p.sample(1000, 1) >= 0)


# --------------------------------------------------------------------------------------------
# volume_per_diameter
# --------------------------------------------------------------------------------------------
def test_volume_per_diameter_hand_computed():
    d = np.array([1.0, 2.0, 2.0, 4.0]) * UM  # volumes proportional to 1, 8, 8, 64 (sum 81)
    r = volume_per_diameter(d, bins=np.array([0.5, 1.5, 3.0, 5.0]) * UM)
    json.dumps(r, allow_nan=False)
    assert np.allclose(r["volume_fraction"], [1 / 81, 16 / 81, 64 / 81])
    assert np.allclose(
        r["volume_density_per_m"], np.array([1 / 81 / 1.0, 16 / 81 / 1.5, 64 / 81 / 2.0]) / UM
    )
    assert r["count"] == [1, 2, 1] and r["n"] == 4
    assert r["d10_m"] == pytest.approx(2 * UM)  # cumulative 1/81, 9/81, 17/81, 1
    assert r["d50_m"] == pytest.approx(4 * UM) and r["d90_m"] == pytest.approx(4 * UM)
    assert r["number_mean_diameter_m"] == pytest.approx(2.25 * UM)
    assert r["volume_mean_diameter_m"] == pytest.approx(289 / 81 * UM)
    assert r["total_volume_m3"] == pytest.approx(math.pi / 6 * 81 * UM**3)
    assert r["volume_fraction_outside"] == pytest.approx(0.0, abs=1e-15)


def test_volume_per_diameter_default_bins():
    x = ExponentialPSD(75 * UM, 20 * UM, 400 * UM).sample(5000, 1)
    r = volume_per_diameter(x)
    json.dumps(r, allow_nan=False)
    assert len(r["bin_edges_m"]) == 21 and len(r["volume_fraction"]) == 20
    assert r["bin_edges_m"][0] == x.min() and r["bin_edges_m"][-1] == x.max()
    assert math.isclose(sum(r["volume_fraction"]), 1.0, rel_tol=1e-12)
    assert sum(r["count"]) == x.size
    widths = np.diff(r["bin_edges_m"])
    assert math.isclose(
        float(np.sum(np.array(r["volume_density_per_m"]) * widths)), 1.0, rel_tol=1e-12
    )
    assert np.allclose(np.diff(np.log(r["bin_edges_m"])), np.log(x.max() / x.min()) / 20)
    assert r["d10_m"] <= r["d50_m"] <= r["d90_m"]


def test_volume_per_diameter_monodisperse_and_errors():
    r = volume_per_diameter([3e-6] * 5)
    assert len(r["volume_fraction"]) == 1 and r["volume_fraction"] == [1.0]
    assert r["count"] == [5]
    assert r["bin_edges_m"][0] < 3e-6 < r["bin_edges_m"][1]
    assert r["d10_m"] == r["d50_m"] == r["d90_m"] == 3e-6
    json.dumps(r, allow_nan=False)
    for bad in ([], [1e-6, -1e-6], [np.nan]):
        with pytest.raises(PSDError):
            volume_per_diameter(bad)
