"""Invariants of the event-driven LS packing, checked independently of the engine."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from optiporous.errors import JammingError, OptiporousError
from optiporous.packing import (
    Compression,
    ExponentialPSD,
    LognormalPSD,
    MonodispersePSD,
    NormalPSD,
    PackingSettings,
    TablePSD,
    pack,
)


def _box_for(psd, n, phi):
    L = (n * psd.mean_volume_number() / phi) ** (1.0 / 3.0)
    return np.array([L, 1.1 * L, 0.9 * L])  # a non-cubic cuboid


def _min_gap_kdtree(p):
    """Smallest |r_ij| - (r_i + r_j) over all pairs, periodic minimum image (scipy)."""
    tree = cKDTree(p.centres, boxsize=p.box)
    pairs = tree.query_pairs(2.0 * p.radii.max(), output_type="ndarray")
    if len(pairs) == 0:
        return np.inf
    d = p.centres[pairs[:, 0]] - p.centres[pairs[:, 1]]
    d -= p.box * np.round(d / p.box)
    return float(np.min(np.linalg.norm(d, axis=1) - p.radii[pairs].sum(axis=1)))


PSDS = {
    "monodisperse": MonodispersePSD(50e-6),
    "exponential_10": ExponentialPSD(50e-6, 20e-6, 200e-6),
    "exponential_20": ExponentialPSD(75e-6, 20e-6, 400e-6),
    "lognormal": LognormalPSD(60e-6, 0.4, 20e-6, 300e-6),
    "normal": NormalPSD(60e-6, 15e-6, 20e-6, 120e-6),
    "table": TablePSD((30e-6, 60e-6, 120e-6), (0.2, 0.3, 0.5)),
}


@pytest.fixture(scope="module")
def packings():
    out = {}
    for name, psd in PSDS.items():
        phi = 0.55
        out[name] = pack(_box_for(psd, 600, phi), psd, phi, seed=11, n_spheres=600)
    return out


@pytest.mark.parametrize("name", list(PSDS))
def test_no_overlap_and_exact_fraction(packings, name):
    p = packings[name]
    assert _min_gap_kdtree(p) > 0.0
    assert p.stats["min_gap_relative"] > 0.0
    assert abs(p.packing_fraction / 0.55 - 1.0) < 1e-9
    assert np.all(p.centres >= 0.0) and np.all(p.centres < p.box)


@pytest.mark.parametrize("name", list(PSDS))
def test_momentum_conserved(packings, name):
    # Maxwell-Boltzmann start with zero total momentum; collisions and rescaling keep it
    assert packings[name].stats["momentum_relative"] < 1e-10


def test_final_radii_proportional_to_drawn():
    rng = np.random.default_rng(5)
    d = ExponentialPSD(50e-6, 20e-6, 200e-6).sample(400, rng)
    L = (400 * np.mean(np.pi / 6 * d**3) / 0.5) ** (1 / 3)
    p = pack([L, L, L], diameters=d, packing_fraction=0.5, seed=2)
    ratio = np.sort(2.0 * p.radii) / np.sort(d)
    assert np.ptp(ratio) / ratio.mean() < 1e-12


def test_number_of_spheres_from_psd():
    psd = ExponentialPSD(50e-6, 20e-6, 200e-6)
    box = np.array([0.6e-3] * 3)
    p = pack(box, psd, 0.4, seed=3)
    expected = 0.4 * np.prod(box) / psd.mean_volume_number()
    assert abs(p.n - expected) <= 1
    # realised diameters follow the PSD up to the common scale factor (close to 1)
    scale = np.mean(2 * p.radii) / psd.mean_diameter_number()
    assert abs(scale - 1.0) < 0.15


def test_reproducible_and_seed_dependent():
    psd = MonodispersePSD(1e-4)
    box = _box_for(psd, 300, 0.5)
    a = pack(box, psd, 0.5, seed=7, n_spheres=300)
    b = pack(box, psd, 0.5, seed=7, n_spheres=300)
    c = pack(box, psd, 0.5, seed=8, n_spheres=300)
    assert np.array_equal(a.centres, b.centres) and np.array_equal(a.radii, b.radii)
    assert a.stats["collisions"] == b.stats["collisions"]
    assert not np.allclose(a.centres, c.centres)


def test_equilibrium_pressure_matches_carnahan_starling():
    """Slow compression stays close to equilibrium: the collision virial gives the hard-sphere
    fluid's equation of state, Carnahan & Starling (1969): Z = (1+f+f^2-f^3)/(1-f)^3."""
    n, phi = 1000, 0.4
    L = (n * np.pi / 6 / phi) ** (1 / 3)
    p = pack([L, L, L], diameters=np.ones(n), packing_fraction=phi, seed=3, growth_rate=0.01)
    z_cs = (1 + phi + phi**2 - phi**3) / (1 - phi) ** 3
    assert p.stats["reduced_pressure"] == pytest.approx(z_cs, rel=0.03)


def test_collision_counts_reported():
    n = 300
    L = (n * np.pi / 6 / 0.5) ** (1 / 3)
    p = pack(
        [L] * 3, diameters=np.ones(n), packing_fraction=0.5, seed=1, equilibration_collisions=20
    )
    s = p.stats
    assert s["collisions_equilibration"] == 20 * n
    # every processed event is a collision, a bounding-sphere rebuild or a stale prediction
    # (three counters kept by separate code paths)
    assert s["events"] == s["collisions"] + s["neighbour_rebuilds"] + s["stale_predictions"]
    assert s["events_per_s"] > 0 and s["reduced_pressure"] > 1


def test_jamming_fails_with_reached_fraction_and_advice():
    n = 200
    L = (n * np.pi / 6 / 0.7) ** (1 / 3)
    with pytest.raises(JammingError, match=r"expansion > 1") as ei:
        pack([L] * 3, diameters=np.ones(n), packing_fraction=0.7, seed=3, growth_rate=0.05)
    assert 0.60 < ei.value.reached < 0.68
    assert ei.value.target == 0.7


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(packing_fraction=1.2), r"0 < phi < 1"),
        (dict(packing_fraction=0.0), r"0 < phi < 1"),
        (dict(growth_rate=0.0), r"growth_rate"),
        (dict(equilibration_collisions=-1), r"equilibration_collisions"),
        (dict(box=[1e-3, -1e-3, 1e-3]), r"three positive lengths"),
        (dict(box=[1.5e-4, 1e-3, 1e-3]), r"box is too small"),
    ],
)
def test_bad_arguments(kwargs, match):
    args = dict(box=[1e-3] * 3, psd=MonodispersePSD(1e-4), packing_fraction=0.3, seed=0)
    args.update(kwargs)
    with pytest.raises(OptiporousError, match=match):
        pack(**args)


def test_compression_stops_are_exact_non_overlapping_packings():
    psd = ExponentialPSD(50e-6, 20e-6, 200e-6)
    box = _box_for(psd, 500, 0.5)
    settings = PackingSettings(n_spheres=500, phi_equilibration=0.15)
    comp = Compression(box, psd, 0.5, seed=4, settings=settings)
    got = list(comp.stops([0.2, 0.35, 0.45]))
    assert [g[0] for g in got] == [0.2, 0.35, 0.45]
    for phi_k, pk in got:
        assert abs(pk.packing_fraction / phi_k - 1) < 1e-9
        assert _min_gap_kdtree(pk) > 0.0
    final = comp.finish()
    assert abs(final.packing_fraction / 0.5 - 1) < 1e-9
    # a fraction at or below the current one is taken at once; the fractions are read lazily
    comp = Compression(box, psd, 0.5, seed=4, settings=settings)

    def fractions():
        yield 0.15
        yield 0.3

    (phi0, p0), (phi1, p1) = comp.stops(fractions())
    assert abs(phi0 / 0.15 - 1) < 1e-12 and phi1 == 0.3 and p1.stats["collisions"] > 0
    with pytest.raises(OptiporousError, match="below the target"):
        list(comp.stops([0.5]))


def test_settings_take_the_config_defaults_and_rules():
    from optiporous.config.schema import PackingConfig

    assert PackingSettings.from_config(PackingConfig()) == PackingSettings()
    assert PackingSettings().growth_rate == PackingConfig().growth_rate
    with pytest.raises(OptiporousError, match=r"growth_rate: must satisfy 0 < growth_rate <= 1"):
        PackingSettings(growth_rate=2.0)
