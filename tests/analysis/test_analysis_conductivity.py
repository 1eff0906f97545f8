"""Conductivity of an image: the same as the solver on the same pores; axes; high contrast."""

from __future__ import annotations

import json

import numpy as np
import pytest
from analysis_scans import grey_scan, paint, separated_spheres, write_config

from optiporous.analysis.commands import analyze
from optiporous.config.schema import RadiationConfig, SolverConfig
from optiporous.job import conductivity

DX = 10e-6


@pytest.fixture(scope="module")
def foam():
    from optiporous.config import job_config_from_dict
    from optiporous.geometry.porosity import generate_pores

    g = job_config_from_dict(
        {
            "geometry": {
                "box": ["0.4 mm"] * 3,
                "seed": 2,
                "pores": {
                    "size_distribution": {"kind": "monodisperse", "diameter": "100 um"},
                    "porosity": 0.55,
                    "expansion": 1.2,
                },
                "packing": {"equilibration_collisions": 10, "growth_rate": 0.05},
            }
        }
    ).geometry
    return generate_pores(g).pores


def _solver(**kw) -> SolverConfig:
    return SolverConfig(resolution=DX, radiation=RadiationConfig(enabled=False), **kw)


@pytest.mark.parametrize("extrapolation", ["richardson", "none"])
def test_image_of_a_voxelised_geometry_matches_solve_pores(tmp_path, foam, extrapolation):
    """Like with like: the same resolution (one particle per voxel, the voxel centres are the
    solver's particle centres) and the same extrapolation."""
    from optiporous.geometry.implicit import voxelize

    pore = voxelize(foam, DX)
    np.save(tmp_path / "foam.npy", pore.transpose(2, 1, 0))  # file order [z, y, x]
    cfg = write_config(
        tmp_path,
        "image:\n  path: foam.npy\n  voxel_size: 10 um\n  pore: bright\n"
        f"solver:\n  direction: z\n  extrapolation: {extrapolation}\n"
        "  radiation: {enabled: false}\n",
    )
    assert analyze(cfg, tmp_path / "out", quiet=True) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    # an image's particles are voxels: compare with the pores' centre particles
    ref = conductivity(foam, _solver(extrapolation=extrapolation, particles="centre"))
    assert m["conductivity"]["extrapolation"] == extrapolation
    assert m["k_eff_W_mK"] == pytest.approx(ref["k_eff_W_mK"], rel=0.02)
    assert m["conductivity"]["resolution_m"] == pytest.approx(DX)
    assert m["conductivity"]["coarsening"] == 1


def test_coarsening_to_the_solver_resolution_keeps_the_solid_fraction(foam):
    from optiporous.analysis.image import coarsen_solid
    from optiporous.geometry.implicit import voxelize

    solid = ~voxelize(foam, DX / 2)
    for n in (2, 3, 4):
        c = coarsen_solid(solid, n)
        assert c.shape == tuple(d // n for d in solid.shape)
        crop = solid[: c.shape[0] * n, : c.shape[1] * n, : c.shape[2] * n]
        assert abs(c.mean() - crop.mean()) <= 0.5 / c.size + 1e-12
    # against the analytic lattice at the coarse spacing: nearly the same particles
    coarse = ~voxelize(foam, DX)
    assert np.mean(coarsen_solid(solid, 2) != coarse) < 0.03


def test_layers_give_the_diagonal_on_the_right_axes(tmp_path):
    """Solid and gas layers stacked along the file's axis 0 (z): series along z, parallel
    along x and y — the file axes map to x, y, z as documented."""
    zyx = np.zeros((24, 12, 12), np.uint8)
    for k0 in (6, 18):
        zyx[k0 : k0 + 6] = 1  # pore layers (value 1)
    np.save(tmp_path / "layers.npy", zyx)
    cfg = write_config(
        tmp_path,
        "image:\n  path: layers.npy\n  voxel_size: 5 um\n"
        "  pore: {value: 1}\nspheres: {min_radius: 2 um}\n"
        "solver:\n  direction: [x, y, z]\n  k_solid: 1 W/m/K\n"
        "  k_gas: 0.1 W/m/K\n  extrapolation: none\n"
        "  radiation: {enabled: false}\n",
    )
    assert analyze(cfg, tmp_path / "out", quiet=True) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    parallel, series = 0.55, 2.0 / (1.0 + 10.0)
    assert m["k_eff_xx_W_mK"] == pytest.approx(parallel, rel=0.01)
    assert m["k_eff_yy_W_mK"] == pytest.approx(parallel, rel=0.01)
    assert m["k_eff_zz_W_mK"] == pytest.approx(series, rel=0.02)
    diagonal = [m[f"k_eff_{a}{a}_W_mK"] for a in "xyz"]
    assert m["k_eff_W_mK"] == pytest.approx(sum(diagonal) / 3, rel=1e-12)  # a third of the trace


def test_insulating_pores_contrast_1e6_converge(tmp_path):
    n = 40
    cs, rs = separated_spheres(n, 12, 4.0, 8.0, gap=1.0, seed=8)
    np.save(tmp_path / "g.npy", grey_scan(paint((n, n, n), cs, rs), seed=1))
    cfg = write_config(
        tmp_path,
        "image:\n  path: g.npy\n  voxel_size: 5 um\n  pore: dark\n"
        "  threshold: otsu\nsolver:\n  resolution: 10 um\n"
        "  k_solid: 1 W/m/K\n  k_gas: 1e-6 W/m/K\n"
        "  radiation: {enabled: false}\n",
    )
    assert analyze(cfg, tmp_path / "out", quiet=True) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    c = m["conductivity"]
    assert c["coarsening"] == 2 and c["solved_shape_xyz"] == [20, 20, 20]
    phi = c["solved_porosity"]
    # closed insulating pores in a solid matrix: below the Hashin-Shtrikman upper bound, which
    # for k_gas -> 0 is the Maxwell form 2 (1 - phi) / (2 + phi) k_solid
    assert 0.7 < m["k_eff_W_mK"] < 2 * (1 - phi) / (2 + phi) * 1.01
    assert c["heat_balance_error"] < 1e-5
