"""Statistics: fits, overlap (as in geometry.metrics), border weights, PSD and porosity."""

from __future__ import annotations

import numpy as np
import pytest
from analysis_scans import grey_scan, paint, separated_spheres, write_config

from optiporous.analysis.stats import (
    border_weights,
    fit_exponential,
    fit_lognormal,
    fit_size_distributions,
    overlap_statistics,
    psd_moments,
    sphere_statistics,
    volume_per_diameter,
)
from optiporous.packing.psd import ExponentialPSD, LognormalPSD
from optiporous.packing.psd import volume_per_diameter as psd_volume_per_diameter


def test_fits_recover_their_parameters_and_pick_the_right_kind():
    rng = np.random.default_rng(0)
    d = ExponentialPSD(60e-6, 30e-6, 200e-6).sample(4000, rng)
    ex = fit_exponential(d)
    assert ex["mean_diameter_m"] == pytest.approx(60e-6, rel=0.02)
    assert ex["min_diameter_m"] == pytest.approx(30e-6, rel=0.01)
    assert ex["ks_statistic"] < 0.03 and ex["ks_pvalue"] > 0.01
    d = LognormalPSD(50e-6, 0.4, 20e-6, 200e-6).sample(4000, rng)
    ln = fit_lognormal(d)
    assert ln["median_diameter_m"] == pytest.approx(50e-6, rel=0.03)
    assert ln["sigma"] == pytest.approx(0.4, rel=0.05)
    fits = fit_size_distributions(d)
    assert fits["best"] == "lognormal"
    assert fits["exponential"]["ks_statistic"] > 5 * fits["lognormal"]["ks_statistic"]
    assert fit_exponential(np.array([1.0, 1.0, 2.0])) is None


def test_weighted_statistics_equal_repeated_samples():
    rng = np.random.default_rng(1)
    d = rng.uniform(10e-6, 80e-6, 300)
    k = rng.integers(1, 4, 300)
    rep = np.repeat(d, k)
    a, b = psd_moments(d, k.astype(float)), psd_moments(rep)
    for key in (
        "number_mean_diameter_m",
        "number_std_diameter_m",
        "number_median_diameter_m",
        "volume_mean_diameter_m",
        "sauter_mean_diameter_m",
        "d10_m",
        "d90_m",
    ):
        assert a[key] == pytest.approx(b[key], rel=1e-12), key
    fa, fb = fit_exponential(d, k.astype(float)), fit_exponential(rep)
    assert fa["mean_diameter_m"] == pytest.approx(fb["mean_diameter_m"], rel=1e-12)
    edges = np.geomspace(9e-6, 81e-6, 9)
    ours, theirs = volume_per_diameter(rep, edges), psd_volume_per_diameter(rep, edges)
    for key in ("volume_fraction", "count", "d50_m", "volume_mean_diameter_m"):
        np.testing.assert_allclose(ours[key], theirs[key], rtol=1e-12)


def _brute_overlaps(c, r, cell, w, edges):
    """The overlap metric by an O(N^2) loop over all pairs (minimum image), independent of
    the KD-tree route."""
    n = len(r)
    per, has = np.zeros(n), np.zeros(n, bool)
    for i in range(n):
        d = c - c[i]
        d -= cell * np.round(d / cell)
        dist = np.linalg.norm(d, axis=1)
        nb = (dist < r + r[i]) & (np.arange(n) != i)
        if nb.any():
            has[i] = True
            per[i] = np.mean((r[nb] + r[i] - dist[nb]) / (2 * np.minimum(r[nb], r[i])))
    k = np.clip(np.searchsorted(edges, 2 * r, side="right") - 1, 0, len(edges) - 2)
    counts = [int(np.sum((k == b) & has & (w > 0))) for b in range(len(edges) - 1)]
    return (np.sum(w * has * per) / np.sum(w * has), np.sum(w * has) / np.sum(w), counts)


def test_overlap_statistics_equal_a_brute_force_loop_on_a_generated_foam():
    from optiporous.config import job_config_from_dict
    from optiporous.geometry.metrics import overlap_metrics
    from optiporous.geometry.porosity import generate_pores

    g = job_config_from_dict(
        {
            "geometry": {
                "box": ["0.5 mm"] * 3,
                "seed": 4,
                "pores": {
                    "size_distribution": {
                        "kind": "exponential",
                        "mean_diameter": "70 um",
                        "min_diameter": "40 um",
                        "max_diameter": "160 um",
                    },
                    "porosity": 0.6,
                    "expansion": 1.3,
                },
                "packing": {"equilibration_collisions": 10, "growth_rate": 0.05},
            }
        }
    ).geometry
    p = generate_pores(g).pores
    r = 0.5 * p.equivalent_diameters()
    ref = overlap_metrics(p)  # metrics.json: unit weights, 12 bins
    edges = np.asarray(ref["overlap_vs_diameter"]["bin_edges_m"])
    mean, frac, counts = _brute_overlaps(p.centres, r, p.cell, np.ones(p.n), edges)
    assert 0.0 < frac < 1.0 and len(edges) == 13
    assert ref["mean_overlap"] == pytest.approx(mean, rel=1e-12)
    assert ref["open_cell_fraction"] == pytest.approx(frac, rel=1e-12)
    assert ref["overlap_vs_diameter"]["count"] == counts
    w = np.random.default_rng(2).random(p.n) * (np.arange(p.n) % 5 != 0)  # some weights 0
    ours = overlap_statistics(p.centres, r, edges, cell=p.cell, weights=w)
    mean, frac, counts = _brute_overlaps(p.centres, r, p.cell, w, edges)
    assert ours["mean_overlap"] == pytest.approx(mean, rel=1e-12)
    assert ours["open_cell_fraction"] == pytest.approx(frac, rel=1e-12)
    assert ours["overlap_vs_diameter"]["count"] == counts


def test_border_weights_are_unbiased():
    """Spheres of two sizes placed at random around a window: the Miles-Lantuejoul weighted
    counts of the interior ones estimate the numbers per volume of both sizes."""
    rng = np.random.default_rng(5)
    L = np.array([100.0, 80.0, 120.0])
    big = 40.0
    n_small = n_big = 20000
    lo, hi = -big, L + big  # sample a larger region
    vol = np.prod(hi - lo)
    c = rng.uniform(lo, hi, (n_small + n_big, 3))
    r = np.r_[np.full(n_small, 4.0), np.full(n_big, big / 2)]
    inside, w = border_weights(c, r, L)
    est_small = w[:n_small].sum() / np.prod(L)
    est_big = w[n_small:].sum() / np.prod(L)
    assert est_small == pytest.approx(n_small / vol, rel=0.05)
    assert est_big == pytest.approx(n_big / vol, rel=0.08)
    plain = inside[n_small:].sum() / inside[:n_small].sum()  # unweighted: big ones too rare
    assert plain < 0.5


def test_psd_and_porosity_recovered_from_a_scan(tmp_path):
    """Non-overlapping polydisperse spheres in a blurred, noisy scan: porosity and PSD."""
    from optiporous.analysis.commands import analyze

    n = 96
    cs, rs = separated_spheres(n, 50, 5.0, 12.0, gap=1.5, seed=21)
    pore = paint((n, n, n), cs, rs)
    np.save(tmp_path / "g.npy", grey_scan(pore, seed=3, blur=0.7))
    cfg = write_config(
        tmp_path,
        "image:\n  path: g.npy\n  voxel_size: 3 um\n  pore: dark\n"
        "  threshold: 120\nspheres: {coverage: 1.0}\n"
        "statistics: {border: include}\n",
    )
    assert analyze(cfg, tmp_path / "out", quiet=True) == 0
    import json

    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["porosity"] == pytest.approx(pore.mean(), rel=0.03)  # blur shrinks pores ~3 s^2/r^2
    truth = sphere_statistics(
        cs * 3e-6, rs * 3e-6, pore.mean(), edges=np.asarray(m["psd"]["bin_edges_m"]), fits=False
    )
    assert m["n_spheres"] == len(rs)
    for key in ("number_mean_diameter_m", "volume_mean_diameter_m", "d50_m", "d90_m"):
        assert m["moments"][key] == pytest.approx(truth["moments"][key], rel=0.05), key
    # volume per diameter bin: the same up to the spheres that move to a neighbouring bin
    a = np.cumsum(m["psd"]["volume_fraction"])
    b = np.cumsum(truth["psd"]["volume_fraction"])
    assert np.abs(a - b).max() < 0.08
    assert m["mean_overlap"] == 0.0 and m["open_cell_fraction"] == 0.0


@pytest.mark.parametrize("seed", range(6))
def test_a_runaway_lognormal_fit_falls_back_instead_of_overflowing(seed):
    """Nearly uniform diameters drive the truncated MLE to mu -> -inf, sigma -> inf (a power
    law); exp of that median raised OverflowError (a traceback from `analyze`).  The fit now
    falls back to the moments of log d, a usable PSD within the observed range."""
    rng = np.random.default_rng(seed)
    d = np.sort(rng.uniform(10, 22, 34) * 1e-6) ** 1.6  # 2.7-9.5 nm, flat in log d
    f = fit_lognormal(d)
    assert f is not None and np.isfinite(f["sigma"]) and f["sigma"] > 0
    assert d.min() / 1e3 < f["median_diameter_m"] < d.max() * 1e3
