"""`optiporous solve`: outputs of a small foam and bad input (exit code 2, key named)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from optiporous.cli import main

pytestmark = pytest.mark.slow  # whole jobs / worker processes

GOOD = """\
geometry:
  box: [0.6 mm, 0.6 mm, 0.6 mm]
  seed: 2
  pores:
    size_distribution: {kind: monodisperse, diameter: 150 um}
    porosity: 0.6
    expansion: 1.2
  packing: {equilibration_collisions: 20, growth_rate: 0.05}
solver:
  resolution: 30 um
  radiation: {enabled: true, rays_per_element: 16}
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "job.yaml"
    p.write_text(text)
    return p


def test_solve_writes_result_and_picture(tmp_path):
    out = tmp_path / "out"
    assert main(["solve", str(_write(tmp_path, GOOD)), "--out", str(out), "--quiet"]) == 0
    r = json.loads((out / "result.json").read_text())
    for f in ("temperature.png", "slices.png", "pores.csv", "metrics.json"):
        assert (out / f).stat().st_size > 0
    # the rays are traced on the exact pore surfaces: no mesh is built unless exported
    assert not (out / "mesh.png").exists() and "mesh" not in json.loads(
        (out / "metrics.json").read_text()
    )
    ks, kg, phi = 0.3952, 0.0262, r["porosity"]
    upper = ks + phi / (1 / (kg - ks) + (1 - phi) / (3 * ks))
    lower = kg + (1 - phi) / (1 / (ks - kg) + phi / (3 * kg))
    assert lower < r["k_conduction_W_mK"] < upper
    assert r["k_eff_W_mK"] > r["k_conduction_W_mK"]  # radiation adds heat flow
    assert r["k_eff_W_mK"] == pytest.approx(r["k_conduction_W_mK"] + r["k_radiation_W_mK"])
    assert r["heat_balance_error"] <= 1e-6
    assert r["n_particles"] == 20**3 and r["extrapolation"] == "richardson"
    rad = r["directions"]["z"]["radiation"]
    assert rad["surface"] == "implicit" and rad["n_elements"] > 0 and rad["n_backface"] == 0


def test_rays_use_the_exact_surface_whatever_mesh_is_exported(tmp_path):
    # an exported contour mesh (the default engine) is not what the rays see: they are
    # traced on the exact pore surfaces in both runs, so k_radiation is the same
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["solve", str(_write(tmp_path, GOOD)), "--out", str(a), "--quiet"]) == 0
    exported = GOOD + "mesh: {export: sample.stl, engine: contour}\n"
    assert main(["solve", str(_write(tmp_path, exported)), "--out", str(b), "--quiet"]) == 0
    ra, rb = (json.loads((d / "result.json").read_text()) for d in (a, b))
    assert (b / "sample.stl").stat().st_size > 0 and (b / "mesh.png").stat().st_size > 0
    assert ra["k_radiation_W_mK"] > 0 and rb["k_radiation_W_mK"] == ra["k_radiation_W_mK"]


@pytest.mark.parametrize(
    "edit, key, rule",
    [
        ("  resolution: 30 um", "solver.resolution", "must be < min"),
        ("  resolution: 0.7 mm", "job.yaml:10: solver.resolution", "must be < min(geometry.box)"),
        ("  resolution: 35 um", "job.yaml:10: solver.resolution", "whole spacings"),
        ("  resolution: 30 um\n  k_gas: -1 mW/m/K", "solver.k_gas", ">= 0"),
        ("  resolution: 30 um\n  T_hot: 5 degC", "solver.T_hot", "T_hot > T_cold"),
        ("  resolution: 30 um\n  method: magic", "solver.method", "amg"),
    ],
)
def test_bad_solver_input_exits_2(tmp_path, capsys, edit, key, rule):
    if rule == "must be < min":
        edit = "  resolution: 30 um\n  k_solid: 0 W/m/K"
        key, rule = "solver.k_solid", "> 0"
    text = GOOD.replace("  resolution: 30 um", edit)
    code = main(["solve", str(_write(tmp_path, text)), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert key in err and rule in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "o" / "result.json").exists()
