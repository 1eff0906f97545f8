"""Composite particles: exact layered cases, homogeneity, and the error bar against a ladder.

References: series and parallel means of plane layers (exact), whatever the layer's thickness
against the spacing and its tilt about the flow axis; a finer lattice of the same foam.
"""

from __future__ import annotations

import numpy as np
import pytest

from optiporous.config.schema import RadiationConfig, SolverConfig
from optiporous.job import conductivity
from optiporous.solver.composite import Conductivity, composite_conductivity
from optiporous.solver.conduction import assemble, solve
from optiporous.solver.job import particle_rule

KS, KG = 0.3952, 0.0262


def _layer_fraction(shape, normal, centre, thickness, sub=10):
    """Solid fraction of each unit cell of a slab |(x - centre) . n| < t/2 (gas elsewhere),
    by sub-sampling in the test itself (not through optiporous.geometry)."""
    s = (np.arange(sub) + 0.5) / sub
    frac = np.zeros(shape)
    for a in s:
        for b in s:
            for c in s:
                X, Y, Z = np.meshgrid(
                    np.arange(shape[0]) + a,
                    np.arange(shape[1]) + b,
                    np.arange(shape[2]) + c,
                    indexing="ij",
                )
                d = (
                    (X - centre[0]) * normal[0]
                    + (Y - centre[1]) * normal[1]
                    + (Z - centre[2]) * normal[2]
                )
                frac += np.abs(d) < thickness / 2
    return frac / sub**3


@pytest.mark.parametrize("thickness", [0.3, 1.0, 3.0])
@pytest.mark.parametrize("tilt", [0.0, 30.0, 45.0])
@pytest.mark.parametrize("rule", ["laminate", "arithmetic"])
def test_a_layer_along_the_flow_gives_the_parallel_mean(thickness, tilt, rule):
    """A solid slab containing the flow axis (x here), its normal tilted in the y-z plane: the
    exact k is the parallel (volume) mean, whatever the slab's thickness in spacings."""
    n = (8, 24, 24)
    t = np.radians(tilt)
    normal = np.array([0.0, np.cos(t), np.sin(t)])
    phi = _layer_fraction(n, normal, (0, 11.3, 12.1), thickness)
    c = composite_conductivity(phi, np.broadcast_to(normal, n + (3,)), KS, KG, rule)
    k = solve(assemble(c, 1.0), tol=1e-10).k_eff
    exact = phi.mean() * KS + (1 - phi.mean()) * KG
    assert k == pytest.approx(exact, rel=0.01)


@pytest.mark.parametrize("thickness", [0.3, 1.0, 3.0])
@pytest.mark.parametrize("offset", [0.0, 0.37])
def test_a_layer_across_the_flow_gives_the_series_mean_with_the_laminate(thickness, offset):
    """A gas slab across the flow in a solid, at any position within a particle: the laminate
    is exact (the harmonic mix across a cut particle is the cube's series resistance)."""
    n = (20, 6, 6)
    lo, hi = 9.5 + offset - thickness / 2, 9.5 + offset + thickness / 2
    cells = np.arange(n[0])
    gas_1d = np.clip(np.minimum(cells + 1, hi) - np.maximum(cells, lo), 0, 1)  # exact overlap
    phi = np.broadcast_to(1.0 - gas_1d[:, None, None], n)
    normal = np.broadcast_to(np.array([1.0, 0, 0]), n + (3,))
    k = solve(
        assemble(composite_conductivity(phi, normal, KS, KG, "laminate"), 1.0), tol=1e-11
    ).k_eff
    gas = (1 - phi).sum(axis=0).mean()  # gas thickness in spacings
    assert k == pytest.approx(n[0] / (gas / KG + (n[0] - gas) / KS), rel=1e-3)


@pytest.mark.parametrize("rule", ["laminate", "arithmetic", "centre"])
def test_a_homogeneous_sample_is_exact_and_the_tensor_follows_the_flow_axis(rule):
    phi = np.ones((6, 7, 8))
    normal = np.zeros((6, 7, 8, 3), dtype=np.float32)
    c = composite_conductivity(phi, normal, KS, KG, rule)
    for axis in range(3):
        assert solve(assemble(c.along(axis), 1e-5)).k_eff == pytest.approx(KS, rel=1e-9)
    # a tensor field moved to another flow axis keeps each particle's own tensor
    rng = np.random.default_rng(1)
    nrm = rng.standard_normal((3, 4, 5, 3)).astype(np.float32)
    c = Conductivity(rng.random((3, 4, 5)), rng.random((3, 4, 5)), nrm)
    moved = c.along(1)
    assert moved.k.shape == (4, 3, 5)
    assert np.array_equal(moved.normal[2, 1, 3], nrm[1, 2, 3][[1, 0, 2]])


def test_auto_picks_arithmetic_for_foams_and_centre_around_conducting_inclusions():
    assert particle_rule("auto", "void", KS, KG) == ("arithmetic", 2.0)
    assert particle_rule("auto", "solid", KS, KG) == ("centre", 1.0)
    assert particle_rule("auto", "void", 1.0, 15.0) == ("centre", 1.0)
    assert particle_rule("laminate", "solid", KS, KG) == ("laminate", 1.0)
    # arithmetic around conducting inclusions converges at first order only
    assert particle_rule("arithmetic", "solid", KS, KG) == ("arithmetic", 1.0)


def test_laminate_needs_the_six_neighbour_stencil():
    from optiporous.config import job_config_from_dict
    from optiporous.errors import ConfigError

    base = {
        "geometry": {
            "box": ["1 mm"] * 3,
            "pores": {
                "size_distribution": {"kind": "monodisperse", "diameter": "100 um"},
                "porosity": 0.5,
            },
        }
    }
    job_config_from_dict({**base, "solver": {"particles": "laminate"}})
    with pytest.raises(ConfigError, match="solver.particles.*6-neighbour stencil"):
        job_config_from_dict(
            {**base, "solver": {"particles": "laminate", "smoothing_length": 0.85}}
        )


@pytest.mark.parametrize(
    "shape, h, want, levels",
    [
        ((16, 8, 8), 0.6, "richardson", 3),  # 2 dx and 4 dx
        ((12, 8, 8), 2.0, "richardson", 2),  # 4 dx would be thinner than the reach (3)
        ((8, 4, 4), 2.0, "none (lattice too coarse for 2 dx)", 1),
    ],
)
def test_tiny_lattices_skip_the_levels_the_stencil_cannot_hold(shape, h, want, levels):
    """Extrapolation levels thinner than the stencil's reach are skipped (their mirror ghosts
    would not be images of sample particles: out-of-bounds reads before)."""
    from optiporous.solver.job import solve_image

    solid = np.random.default_rng(0).random(shape) < 0.6
    r = solve_image(solid, 1e-5, _cfg(10, direction=("x", "y"), smoothing_length=h))
    assert r["extrapolation"] == want and r["heat_balance_error"] < 1e-6
    assert ("observed_order" in r) == (levels == 3)
    assert ("k_conduction_coarse_W_mK" in r["directions"]["y"]) == (levels >= 2)


@pytest.fixture(scope="module")
def small_foam():
    from optiporous.config import job_config_from_dict
    from optiporous.geometry.porosity import generate_pores

    g = job_config_from_dict(
        {
            "geometry": {
                "box": ["0.4 mm"] * 3,
                "seed": 4,
                "pores": {
                    "size_distribution": {"kind": "monodisperse", "diameter": "100 um"},
                    "porosity": 0.75,
                    "expansion": 1.3,
                },
                "packing": {"equilibration_collisions": 10, "growth_rate": 0.05},
            }
        }
    ).geometry
    return generate_pores(g).pores


def _cfg(um, **kw):
    return SolverConfig(resolution=um * 1e-6, radiation=RadiationConfig(enabled=False), **kw)


def test_the_error_bar_brackets_the_continuum_of_a_finer_ladder(small_foam):
    """The default job (arithmetic particles, Richardson from 20/40 um) is within its error
    bar of the continuum from a 4x finer ladder (10 and 5 um), and closer to it than the
    centre particles of the old default are."""
    res = conductivity(small_foam, _cfg(20))
    k, err = res["k_conduction_W_mK"], res["k_eff_error_W_mK"]
    assert res["particles"] == "arithmetic" and err > 0
    fine = [
        conductivity(small_foam, _cfg(um, extrapolation="none"))["k_conduction_W_mK"]
        for um in (10, 5)
    ]
    ref, unc = fine[1], abs(fine[1] - fine[0])
    assert abs(k - ref) <= err + unc
    assert abs(k - ref) < 0.02 * ref
    old = conductivity(small_foam, _cfg(20, particles="centre"))["k_conduction_W_mK"]
    assert abs(k - ref) < abs(old - ref)
