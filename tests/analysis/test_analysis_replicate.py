"""Replication of a synthetic scan of a known foam: the paper's tolerances (±3 % porosity,
±5 % overlap) and the expansion it was made with."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from analysis_scans import grey_scan, run_cli, write_config

from optiporous.analysis import commands

TRUE_EXPANSION = 1.3


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    """A foam generated with expansion 1.3 (exponential PSD 36-150 um, mean 60 um, porosity
    0.6), voxelised at 4 um (120^3), blurred, noisy, grey."""
    from optiporous.config import job_config_from_dict
    from optiporous.geometry.implicit import voxelize
    from optiporous.geometry.porosity import generate_pores

    g = job_config_from_dict(
        {
            "geometry": {
                "box": ["0.48 mm"] * 3,
                "seed": 5,
                "pores": {
                    "size_distribution": {
                        "kind": "exponential",
                        "mean_diameter": "60 um",
                        "min_diameter": "36 um",
                        "max_diameter": "150 um",
                    },
                    "porosity": 0.6,
                    "expansion": TRUE_EXPANSION,
                },
                "packing": {"equilibration_collisions": 20, "growth_rate": 0.05},
            }
        }
    ).geometry
    pores = generate_pores(g).pores
    folder = tmp_path_factory.mktemp("scan")
    np.save(folder / "scan.npy", grey_scan(voxelize(pores, 4e-6), seed=0))
    return folder


def _rows(out):
    with open(out / "comparison.csv") as f:
        return {r["quantity"]: r for r in csv.DictReader(f)}


@pytest.mark.slow
def test_replicate_reaches_the_papers_tolerances(scan, capsys):
    cfg = write_config(
        scan,
        "image:\n  path: scan.npy\n  voxel_size: 4 um\n  pore: dark\n"
        "  threshold: otsu\nreplicate:\n  size_distribution: table\n"
        "  seed: 3\n",
        name="rep.yaml",
    )
    out = scan / "out"
    assert run_cli(["replicate", str(cfg), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "mean_overlap" in printed and "replica (analysis)" in printed
    rows = _rows(out)
    assert abs(float(rows["porosity"]["relative_difference"])) <= 0.03
    assert abs(float(rows["mean_overlap"]["relative_difference"])) <= 0.05
    assert abs(float(rows["volume_mean_diameter_m"]["relative_difference"])) <= 0.10
    m = json.loads((out / "metrics.json").read_text())
    rep = m["replica"]
    assert rep["expansion"] == pytest.approx(TRUE_EXPANSION, abs=0.1)  # recovered
    assert rep["size_distribution"]["kind"] == "table"
    assert 1 <= len(rep["search"]) <= 6
    for f in ("pores.csv", "replica_pores.csv", "slices.png", "psd.png", "comparison.csv"):
        assert (out / f).stat().st_size > 0, f
    assert {r["quantity"] for r in m["comparison"]} == set(rows)


def test_replicate_with_a_fit_fixed_expansion_and_conductivity(scan, capsys):
    cfg = write_config(
        scan,
        "image:\n  path: scan.npy\n  voxel_size: 4 um\n  pore: dark\n"
        "  threshold: otsu\nsolver:\n  resolution: 24 um\n"
        "  radiation: {enabled: false}\nreplicate:\n"
        "  size_distribution: exponential\n  expansion: 1.3\n"
        "  measure: pores\n",
        name="fixed.yaml",
    )
    out = scan / "fixed"
    assert commands.replicate(cfg, out, quiet=True) == 0
    rows = _rows(out)
    m = json.loads((out / "metrics.json").read_text())
    rep = m["replica"]
    assert rep["expansion"] == 1.3 and len(rep["search"]) == 1
    assert rep["size_distribution"]["kind"] == "exponential"
    assert rep["size_distribution"]["mean_diameter"] == pytest.approx(
        m["fits"]["exponential"]["mean_diameter_m"]
    )
    assert abs(float(rows["porosity"]["relative_difference"])) <= 0.03
    # the image (coarsened 6 x 6 x 6 to the 24 um lattice) and the replica, both conduction
    assert m["conductivity"]["coarsening"] == 6
    assert m["conductivity"]["solved_shape_xyz"] == [20, 20, 20]
    k = rows["k_conduction_W_mK"]
    assert abs(float(k["relative_difference"])) < 0.15
    assert "k_eff_W_mK" in rows and m["k_eff_W_mK"] == pytest.approx(float(k["image"]))


def test_replicate_with_radiation_on_both_sides(scan):
    """At 1000 K the image's rays are traced on its contour and the replica's on its mesh:
    both rows are filled, and the two k_radiation are of one size."""
    cfg = write_config(
        scan,
        "image:\n  path: scan.npy\n  voxel_size: 4 um\n  pore: dark\n"
        "  threshold: otsu\nsolver:\n  resolution: 24 um\n  k_gas: air\n"
        "  T_hot: 1005 K\n  T_cold: 995 K\n"
        "  radiation: {enabled: true, model: paper, emissivity: 0.9}\nreplicate:\n"
        "  size_distribution: exponential\n  expansion: 1.3\n  measure: pores\n",
        name="hot.yaml",
    )
    out = scan / "hot"
    assert commands.replicate(cfg, out, quiet=True) == 0
    rows = _rows(out)
    rad = rows["k_radiation_W_mK"]
    assert float(rad["image"]) > 0 and float(rad["replica"]) > 0
    assert abs(float(rad["relative_difference"])) < 0.3
    assert float(rows["k_eff_W_mK"]["image"]) > float(rows["k_conduction_W_mK"]["image"])


def test_replicate_box_too_small_for_the_pores(scan):
    cfg = write_config(
        scan,
        "image:\n  path: scan.npy\n  voxel_size: 4 um\n  pore: dark\n"
        "  threshold: otsu\nreplicate:\n  box: [0.1 mm, 0.1 mm, 0.1 mm]\n",
        name="small.yaml",
    )
    assert run_cli(["replicate", str(cfg), "--out", str(scan / "small"), "--quiet"]) == 2
